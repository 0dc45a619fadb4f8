//! epJSON → a typed description of the building: zones, surfaces, windows, shades, constructions,
//! internal gains, infiltration, schedules and the air loop with its sizing values.
//!
//! The built-in building is the 5-zone office `data/energyplus/5ZoneAutoDXVAV_25.2.epJSON`; its
//! autosized HVAC fields are resolved from the hard-sized companion
//! `data/energyplus/5ZoneAutoDXVAV_25.2_hardsized_nosizing.epJSON` (the values a Chicago sizing run
//! produced). Any other file with the same kinds of objects can be read instead; anything this model
//! does not represent is an error naming the object, never silently dropped.

use super::constructions::{Construction, read_construction};
use super::epjson::{BuildingError, Document, Obj};
use super::geometry::{self, Vec3};
use super::schedules::{ScheduleId, ScheduleSet};
use std::path::Path;

/// The built-in building file (the reference building of the project).
pub const BUILTIN_BUILDING: &str = include_str!("../../../data/energyplus/5ZoneAutoDXVAV_25.2.epJSON");
pub const BUILTIN_BUILDING_NAME: &str = "5ZoneAutoDXVAV_25.2.epJSON";
/// Its hard-sized companion (sizing values of the autosized fields).
pub const BUILTIN_SIZING: &str = include_str!("../../../data/energyplus/5ZoneAutoDXVAV_25.2_hardsized_nosizing.epJSON");
pub const BUILTIN_SIZING_NAME: &str = "5ZoneAutoDXVAV_25.2_hardsized_nosizing.epJSON";

/// Where the building comes from.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum BuildingSource {
    /// The built-in 5-zone office with its built-in sizing file.
    #[default]
    Builtin,
    /// A building file on disk and, optionally, a hard-sized companion for its autosized fields.
    Files { building: std::path::PathBuf, sizing: Option<std::path::PathBuf> },
    /// Building (and sizing) text in memory, with names for error messages.
    Text { name: String, text: String, sizing: Option<(String, String)> },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZoneKind {
    /// Served by a terminal unit under a thermostat: one of the controlled zones.
    Conditioned,
    /// The return plenum of the air loop.
    ReturnPlenum,
    /// Neither: floats.
    Unconditioned,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    pub name: String,
    pub kind: ZoneKind,
    pub floor_area_m2: f64,
    pub volume_m3: f64,
    pub multiplier: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SurfaceType {
    Wall,
    Floor,
    Ceiling,
    Roof,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    Outdoors,
    Ground,
    Adiabatic,
    /// The other side is surface `index` (in another zone).
    Surface(usize),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    pub name: String,
    pub zone: usize,
    pub surface_type: SurfaceType,
    pub construction: usize,
    pub boundary: Boundary,
    pub sun_exposed: bool,
    pub wind_exposed: bool,
    /// World coordinates (m), counter-clockwise seen from outside.
    pub polygon: Vec<Vec3>,
    pub gross_area_m2: f64,
    /// Gross area minus the windows in it.
    pub net_area_m2: f64,
    pub normal: Vec3,
    pub tilt_deg: f64,
    pub azimuth_deg: f64,
    pub centroid: Vec3,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub name: String,
    pub parent: usize,
    pub zone: usize,
    pub construction: usize,
    /// Glazed area × multiplier (m²).
    pub area_m2: f64,
    pub polygon: Vec<Vec3>,
    pub normal: Vec3,
    pub tilt_deg: f64,
    pub azimuth_deg: f64,
    pub centroid: Vec3,
    pub view_factor_to_ground: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Shade {
    pub name: String,
    pub polygon: Vec<Vec3>,
    /// Solar transmittance schedule (none: opaque).
    pub transmittance: Option<ScheduleId>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clothing {
    /// ASHRAE 55 dynamic clothing from the 06:00 outdoor temperature.
    DynamicAshrae55,
    Schedule(ScheduleId),
}

#[derive(Debug, Clone, PartialEq)]
pub struct People {
    pub name: String,
    pub zone: usize,
    pub design_count: f64,
    pub schedule: ScheduleId,
    /// Total metabolic heat per person (W).
    pub activity: ScheduleId,
    pub fraction_radiant: f64,
    /// `None`: EnergyPlus's temperature- and activity-dependent sensible fraction.
    pub sensible_fraction: Option<f64>,
    pub clothing: Clothing,
    pub air_velocity: Option<ScheduleId>,
    pub work_efficiency: Option<ScheduleId>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Lights {
    pub name: String,
    pub zone: usize,
    pub design_w: f64,
    pub schedule: ScheduleId,
    pub fraction_radiant: f64,
    pub fraction_visible: f64,
    pub fraction_return_air: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Equipment {
    pub name: String,
    pub zone: usize,
    pub design_w: f64,
    pub schedule: ScheduleId,
    pub fraction_radiant: f64,
    pub fraction_latent: f64,
    pub fraction_lost: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Infiltration {
    pub name: String,
    pub zone: usize,
    pub design_flow_m3_s: f64,
    pub schedule: ScheduleId,
    /// A + B|ΔT| + C·V + D·V².
    pub coefficients: [f64; 4],
}

/// A performance curve; inputs are clamped to the curve's limits, as in EnergyPlus.
#[derive(Debug, Clone, PartialEq)]
pub enum Curve {
    Quadratic { c: [f64; 3], x: (f64, f64) },
    Cubic { c: [f64; 4], x: (f64, f64) },
    Biquadratic { c: [f64; 6], x: (f64, f64), y: (f64, f64) },
}

impl Curve {
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        match self {
            Self::Quadratic { c, x: (lo, hi) } => {
                let x = x.clamp(*lo, *hi);
                c[0] + x * (c[1] + x * c[2])
            }
            Self::Cubic { c, x: (lo, hi) } => {
                let x = x.clamp(*lo, *hi);
                c[0] + x * (c[1] + x * (c[2] + x * c[3]))
            }
            Self::Biquadratic { c, x: (xl, xh), y: (yl, yh) } => {
                let x = x.clamp(*xl, *xh);
                let y = y.clamp(*yl, *yh);
                c[0] + c[1] * x + c[2] * x * x + c[3] * y + c[4] * y * y + c[5] * x * y
            }
        }
    }
}

/// One speed of a DX coil at rated conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct DxSpeed {
    pub capacity_w: f64,
    pub sensible_heat_ratio: f64,
    pub cop: f64,
    pub air_flow_m3_s: f64,
    pub capacity_ft: Curve,
    pub eir_ft: Curve,
    pub evaporative_effectiveness: f64,
    /// Evaporative condenser pump power (W) while the compressor runs.
    pub pump_w: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DxCoil {
    pub name: String,
    pub high: DxSpeed,
    pub low: Option<DxSpeed>,
    pub capacity_fff: Curve,
    pub eir_fff: Curve,
    pub part_load: Curve,
    pub evaporative_condenser: bool,
    /// Basin heater (W/K below its setpoint) and setpoint (°C), when the compressor is off.
    pub basin_heater_w_per_k: f64,
    pub basin_heater_setpoint_c: f64,
    pub basin_heater_schedule: Option<ScheduleId>,
    pub availability: Option<ScheduleId>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ElectricCoil {
    pub name: String,
    pub capacity_w: f64,
    pub efficiency: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Fan {
    pub name: String,
    pub max_flow_m3_s: f64,
    pub pressure_rise_pa: f64,
    pub total_efficiency: f64,
    pub motor_efficiency: f64,
    pub motor_in_airstream_fraction: f64,
    /// Part-load power coefficients c1…c5 of the flow fraction.
    pub coefficients: [f64; 5],
    pub min_flow_fraction_for_power: f64,
    pub availability: Option<ScheduleId>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct OutdoorAir {
    pub min_flow_m3_s: f64,
    pub max_flow_m3_s: f64,
    pub min_schedule: Option<ScheduleId>,
    /// Minimum as a fixed share of the design flow scaled by the current flow (`ProportionalMinimum`)
    /// rather than a fixed flow (`FixedMinimum`).
    pub proportional_minimum: bool,
    /// Fixed dry-bulb economiser: (maximum, minimum) outdoor dry-bulb limits (°C).
    pub economizer: Option<(f64, f64)>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum SupplySetpoint {
    /// `SetpointManager:Warmest` (maximum-temperature strategy) between these limits.
    Warmest {
        min_c: f64,
        max_c: f64,
    },
    Scheduled(ScheduleId),
}

/// Outdoor air a terminal must deliver (`DesignSpecification:OutdoorAir`).
#[derive(Debug, Clone, PartialEq)]
pub struct OutdoorAirSpec {
    pub per_person_m3_s: f64,
    pub per_area_m3_s_m2: f64,
    pub per_zone_m3_s: f64,
    /// `Sum` (true) or `Maximum` of the components.
    pub sum: bool,
    pub schedule: Option<ScheduleId>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Terminal {
    pub name: String,
    pub zone: usize,
    pub max_flow_m3_s: f64,
    pub min_flow_fraction: f64,
    pub reheat: ElectricCoil,
    pub outdoor_air: Option<OutdoorAirSpec>,
    pub availability: Option<ScheduleId>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AirLoop {
    pub name: String,
    pub design_supply_flow_m3_s: f64,
    pub fan: Fan,
    pub cooling_coil: Option<DxCoil>,
    pub heating_coil: Option<ElectricCoil>,
    pub outdoor_air: Option<OutdoorAir>,
    pub supply_setpoint: SupplySetpoint,
    /// One per conditioned zone, in the order of [`Building::conditioned`].
    pub terminals: Vec<Terminal>,
    pub return_plenum: Option<usize>,
}

/// Wind speed profile of the site terrain (EnergyPlus `Building` terrain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terrain {
    pub exponent: f64,
    pub boundary_layer_m: f64,
}

impl Terrain {
    /// Local wind speed at `height_m` from the weather-station speed (10 m, open country),
    /// EnergyPlus's `DataEnvironment::WindSpeedAt`.
    pub fn wind_at(&self, station_m_s: f64, height_m: f64) -> f64 {
        const STATION_EXPONENT: f64 = 0.14;
        const STATION_BOUNDARY_LAYER: f64 = 270.0;
        const STATION_HEIGHT: f64 = 10.0;
        if height_m <= 0.0 {
            return 0.0;
        }
        station_m_s
            * (STATION_BOUNDARY_LAYER / STATION_HEIGHT).powf(STATION_EXPONENT)
            * (height_m / self.boundary_layer_m).powf(self.exponent)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Building {
    /// File name of the building (e.g. `5ZoneAutoDXVAV_25.2.epJSON`).
    pub file: String,
    pub north_axis_deg: f64,
    pub terrain: Terrain,
    pub zones: Vec<Zone>,
    /// Indices (into `zones`) of the controlled zones, in file order.
    pub conditioned: Vec<usize>,
    pub surfaces: Vec<Surface>,
    pub windows: Vec<Window>,
    pub shades: Vec<Shade>,
    pub constructions: Vec<Construction>,
    pub construction_names: Vec<String>,
    pub people: Vec<People>,
    pub lights: Vec<Lights>,
    pub equipment: Vec<Equipment>,
    pub infiltration: Vec<Infiltration>,
    pub schedules: ScheduleSet,
    pub ground_temperature_c: [f64; 12],
    pub ground_reflectance: [f64; 12],
    pub air_loop: AirLoop,
}

/// Object types this model reads, or knowingly ignores (reporting, sizing, simulation control and
/// the node/branch plumbing whose meaning is captured by the air loop description).
const KNOWN_TYPES: &[&str] = &[
    "AirLoopHVAC",
    "AirLoopHVAC:ControllerList",
    "AirLoopHVAC:OutdoorAirSystem",
    "AirLoopHVAC:OutdoorAirSystem:EquipmentList",
    "AirLoopHVAC:ReturnPath",
    "AirLoopHVAC:ReturnPlenum",
    "AirLoopHVAC:SupplyPath",
    "AirLoopHVAC:ZoneSplitter",
    "AirTerminal:SingleDuct:VAV:Reheat",
    "AvailabilityManager:Scheduled",
    "AvailabilityManagerAssignmentList",
    "Branch",
    "BranchList",
    "Building",
    "BuildingSurface:Detailed",
    "Coil:Cooling:DX:TwoSpeed",
    "Coil:Cooling:DX:SingleSpeed",
    "Coil:Heating:Electric",
    "CoilSystem:Cooling:DX",
    "Construction",
    "Controller:OutdoorAir",
    "Curve:Biquadratic",
    "Curve:Cubic",
    "Curve:Quadratic",
    "DesignSpecification:OutdoorAir",
    "ElectricEquipment",
    "Fan:VariableVolume",
    "FenestrationSurface:Detailed",
    "GlobalGeometryRules",
    "HeatBalanceAlgorithm",
    "Lights",
    "Material",
    "Material:AirGap",
    "Material:NoMass",
    "NodeList",
    "OutdoorAir:Mixer",
    "OutdoorAir:Node",
    "OutdoorAir:NodeList",
    "Output:Surfaces:Drawing",
    "Output:Table:SummaryReports",
    "Output:VariableDictionary",
    "Output:Variable",
    "Output:Meter",
    "Output:SQLite",
    "OutputControl:Table:Style",
    "People",
    "RunPeriod",
    "Schedule:Compact",
    "Schedule:Constant",
    "ScheduleTypeLimits",
    "SetpointManager:MixedAir",
    "SetpointManager:Warmest",
    "SetpointManager:Scheduled",
    "Shading:Zone:Detailed",
    "Shading:Building:Detailed",
    "Shading:Site:Detailed",
    "SimulationControl",
    "Site:GroundTemperature:BuildingSurface",
    "Site:GroundReflectance",
    "Site:Location",
    "Sizing:Parameters",
    "Sizing:System",
    "Sizing:Zone",
    "SizingPeriod:DesignDay",
    "SurfaceConvectionAlgorithm:Inside",
    "SurfaceConvectionAlgorithm:Outside",
    "ThermostatSetpoint:DualSetpoint",
    "ThermostatSetpoint:SingleCooling",
    "ThermostatSetpoint:SingleHeating",
    "Timestep",
    "Version",
    "WindowMaterial:Gas",
    "WindowMaterial:Glazing",
    "WindowMaterial:SimpleGlazingSystem",
    "Zone",
    "ZoneControl:Thermostat",
    "ZoneHVAC:AirDistributionUnit",
    "ZoneHVAC:EquipmentConnections",
    "ZoneHVAC:EquipmentList",
    "ZoneInfiltration:DesignFlowRate",
];

impl Building {
    /// The built-in 5-zone office.
    pub fn builtin() -> Result<Self, BuildingError> {
        Self::from_text(BUILTIN_BUILDING_NAME, BUILTIN_BUILDING, Some((BUILTIN_SIZING_NAME, BUILTIN_SIZING)))
    }

    pub fn load(source: &BuildingSource) -> Result<Self, BuildingError> {
        match source {
            BuildingSource::Builtin => Self::builtin(),
            BuildingSource::Files { building, sizing } => {
                let read = |p: &Path| {
                    std::fs::read_to_string(p)
                        .map_err(|e| BuildingError::Io { file: p.display().to_string(), message: e.to_string() })
                };
                let text = read(building)?;
                let sizing_text = match sizing {
                    Some(p) => Some((p.display().to_string(), read(p)?)),
                    None => None,
                };
                let name = building
                    .file_name()
                    .map_or_else(|| building.display().to_string(), |n| n.to_string_lossy().into_owned());
                Self::from_text(&name, &text, sizing_text.as_ref().map(|(n, t)| (n.as_str(), t.as_str())))
            }
            BuildingSource::Text { name, text, sizing } => {
                Self::from_text(name, text, sizing.as_ref().map(|(n, t)| (n.as_str(), t.as_str())))
            }
        }
    }

    pub fn from_text(file: &str, text: &str, sizing: Option<(&str, &str)>) -> Result<Self, BuildingError> {
        let doc = Document::parse(file, text, sizing)?;
        read(&doc)
    }

    pub fn conditioned_names(&self) -> Vec<String> {
        self.conditioned.iter().map(|&z| self.zones[z].name.clone()).collect()
    }

    pub fn zone_index(&self, name: &str) -> Option<usize> {
        self.zones.iter().position(|z| z.name.eq_ignore_ascii_case(name))
    }

    /// Design occupants of a zone (sum of its People objects).
    pub fn design_occupants(&self, zone: usize) -> f64 {
        self.people.iter().filter(|p| p.zone == zone).map(|p| p.design_count).sum()
    }
}

/// The whole file, one object family after another. The order matters beyond the data each step
/// needs: constructions and schedules are numbered in the order they are first referenced.
fn read(doc: &Document) -> Result<Building, BuildingError> {
    check_object_types(doc)?;
    let building_obj = doc.single("Building");
    let north_axis_deg = building_obj.as_ref().map_or(Ok(0.0), |b| b.num_or("north_axis", 0.0))?;
    let terrain = read_terrain(doc, building_obj.as_ref())?;
    let relative = read_geometry_rules(doc)?;
    let mut schedules = ScheduleSet::default();
    let (mut zones, frames) = read_zones(doc)?;
    let place = Placement { relative, north_axis_deg, frames };
    // Constructions, read on first use.
    let mut constructions = Constructions::default();
    let mut surfaces = read_surfaces(doc, &zones, &place, &mut constructions)?;
    let windows = read_windows(doc, &mut surfaces, &place, &mut constructions)?;
    let shades = read_shades(doc, &surfaces, &place, &mut schedules)?;
    complete_zone_sizes(doc, &mut zones, &surfaces)?;

    // Internal gains and infiltration: lights and equipment per person need the people first.
    let mut basis = GainBasis { zones: &zones, surfaces: &surfaces, people: &[] };
    let people = read_people(doc, &basis, &mut schedules)?;
    basis.people = &people;
    let lights = read_lights(doc, &basis, &mut schedules)?;
    let equipment = read_equipment(doc, &basis, &mut schedules)?;
    let infiltration = read_infiltration(doc, &basis, &mut schedules)?;

    let ground_temperature_c = read_monthly(doc, "Site:GroundTemperature:BuildingSurface", "ground_temperature", 18.0)?;
    let ground_reflectance = read_monthly(doc, "Site:GroundReflectance", "ground_reflectance", 0.2)?;

    let conditioned: Vec<usize> =
        zones.iter().enumerate().filter(|(_, z)| z.kind == ZoneKind::Conditioned).map(|(i, _)| i).collect();
    if conditioned.is_empty() {
        return Err(doc.model_error("no conditioned zone (no ZoneControl:Thermostat)"));
    }
    let air_loop = read_air_loop(doc, &zones, &conditioned, &mut schedules)?;

    Ok(Building {
        file: doc.file.clone(),
        north_axis_deg,
        terrain,
        zones,
        conditioned,
        surfaces,
        windows,
        shades,
        constructions: constructions.list,
        construction_names: constructions.names,
        people,
        lights,
        equipment,
        infiltration,
        schedules,
        ground_temperature_c,
        ground_reflectance,
        air_loop,
    })
}

/// The site terrain of the `Building` object (EnergyPlus's default: suburbs).
fn read_terrain(doc: &Document, building: Option<&Obj>) -> Result<Terrain, BuildingError> {
    let (exponent, boundary_layer_m) = match building.map_or(Ok(None), |b| b.str_opt("terrain"))? {
        None => (0.22, 370.0),
        Some(t) => match t.to_ascii_lowercase().as_str() {
            "country" => (0.14, 270.0),
            "suburbs" => (0.22, 370.0),
            "city" => (0.33, 460.0),
            "ocean" => (0.10, 210.0),
            "urban" => (0.22, 370.0),
            other => {
                let b = building.map(|b| b.field_error("terrain", format!("unknown terrain \"{other}\"")));
                return Err(b.unwrap_or_else(|| doc.model_error("unknown terrain")));
            }
        },
    };
    Ok(Terrain { exponent, boundary_layer_m })
}

/// Checks `GlobalGeometryRules`; true when zone coordinates are relative to each zone's origin.
fn read_geometry_rules(doc: &Document) -> Result<bool, BuildingError> {
    if let Some(g) = doc.single("GlobalGeometryRules") {
        for (field, expected) in
            [("starting_vertex_position", "UpperLeftCorner"), ("vertex_entry_direction", "Counterclockwise")]
        {
            if let Some(v) = g.str_opt(field)?
                && !v.eq_ignore_ascii_case(expected)
            {
                // The vertex order only matters for the outward normal, which must be counter-clockwise.
                if field == "vertex_entry_direction" {
                    return Err(g.field_error(field, format!("only {expected} is supported, found \"{v}\"")));
                }
            }
        }
    }
    Ok(doc
        .single("GlobalGeometryRules")
        .map_or(Ok(None), |g| g.str_opt("coordinate_system"))?
        .is_none_or(|c| c.eq_ignore_ascii_case("Relative")))
}

/// A zone's local coordinate frame.
struct ZoneFrame {
    origin: Vec3,
    rotation_deg: f64,
}

/// How the file's coordinates become world coordinates.
struct Placement {
    /// Zone coordinates relative to each zone's frame (else already in building coordinates).
    relative: bool,
    north_axis_deg: f64,
    frames: Vec<ZoneFrame>,
}

impl Placement {
    fn to_world(&self, zone: usize, p: Vec3) -> Vec3 {
        let local = if self.relative {
            p.rotate_north_axis(-self.frames[zone].rotation_deg).plus(self.frames[zone].origin)
        } else {
            p
        };
        local.rotate_north_axis(self.north_axis_deg)
    }
}

/// Zones, which are conditioned (under a thermostat) or the return plenum, and their frames.
fn read_zones(doc: &Document) -> Result<(Vec<Zone>, Vec<ZoneFrame>), BuildingError> {
    let thermostat_zones: Vec<String> = doc
        .objects("ZoneControl:Thermostat")
        .map(|t| t.str("zone_or_zonelist_name").map(str::to_string))
        .collect::<Result<_, _>>()?;
    let plenum_zone = match doc.single("AirLoopHVAC:ReturnPlenum") {
        Some(p) => Some(p.str("zone_name")?.to_string()),
        None => None,
    };
    if doc.count("AirLoopHVAC:ReturnPlenum") > 1 {
        return Err(doc.model_error("more than one AirLoopHVAC:ReturnPlenum is not supported"));
    }
    let mut zones = Vec::new();
    let mut frames = Vec::new();
    for z in doc.objects("Zone") {
        let kind = if thermostat_zones.iter().any(|t| t.eq_ignore_ascii_case(z.name)) {
            ZoneKind::Conditioned
        } else if plenum_zone.as_deref().is_some_and(|p| p.eq_ignore_ascii_case(z.name)) {
            ZoneKind::ReturnPlenum
        } else {
            ZoneKind::Unconditioned
        };
        frames.push(ZoneFrame {
            origin: Vec3::new(z.num_or("x_origin", 0.0)?, z.num_or("y_origin", 0.0)?, z.num_or("z_origin", 0.0)?),
            rotation_deg: z.num_or("direction_of_relative_north", 0.0)?,
        });
        zones.push(Zone {
            name: z.name.to_string(),
            kind,
            floor_area_m2: z.sized_opt("floor_area")?.unwrap_or(0.0),
            volume_m3: z.sized_opt("volume")?.unwrap_or(0.0),
            multiplier: z.num_or("multiplier", 1.0)?,
        });
    }
    if zones.is_empty() {
        return Err(doc.model_error("no Zone objects"));
    }
    Ok((zones, frames))
}

/// The polygon of an object's `vertices` array, each vertex mapped by `to_world`.
fn read_vertices(obj: &Obj, to_world: impl Fn(Vec3) -> Vec3) -> Result<Vec<Vec3>, BuildingError> {
    let n = obj.array("vertices")?.len();
    let mut polygon = Vec::with_capacity(n);
    for i in 0..n {
        let p = Vec3::new(
            obj.array_num("vertices", i, "vertex_x_coordinate")?,
            obj.array_num("vertices", i, "vertex_y_coordinate")?,
            obj.array_num("vertices", i, "vertex_z_coordinate")?,
        );
        polygon.push(to_world(p));
    }
    Ok(polygon)
}

/// The index of the surface that `obj.field` names.
fn surface_named(surfaces: &[Surface], obj: &Obj, field: &str) -> Result<usize, BuildingError> {
    let name = obj.str(field)?;
    surfaces
        .iter()
        .position(|t| t.name.eq_ignore_ascii_case(name))
        .ok_or_else(|| obj.field_error(field, format!("surface \"{name}\" does not exist")))
}

/// The opaque surfaces, with the two sides of each interzone partition linked.
fn read_surfaces(
    doc: &Document,
    zones: &[Zone],
    place: &Placement,
    constructions: &mut Constructions,
) -> Result<Vec<Surface>, BuildingError> {
    let mut surfaces = Vec::new();
    // Each surface's object and, for a partition, the name of its other side.
    let mut sides = Vec::new();
    for s in doc.objects("BuildingSurface:Detailed") {
        let (surface, other) = read_surface(doc, &s, zones, place, constructions)?;
        surfaces.push(surface);
        sides.push((s, other));
    }
    link_partitions(&mut surfaces, &sides)?;
    Ok(surfaces)
}

/// One opaque surface; a partition's boundary stays adiabatic until [`link_partitions`], which
/// gets the name of its other side.
fn read_surface<'a>(
    doc: &Document,
    s: &Obj<'a>,
    zones: &[Zone],
    place: &Placement,
    constructions: &mut Constructions,
) -> Result<(Surface, Option<&'a str>), BuildingError> {
    let zone = zone_of(zones, s, "zone_name")?;
    let surface_type = match s.str("surface_type")?.to_ascii_lowercase().as_str() {
        "wall" => SurfaceType::Wall,
        "floor" => SurfaceType::Floor,
        "ceiling" => SurfaceType::Ceiling,
        "roof" => SurfaceType::Roof,
        other => {
            return Err(s.field_error("surface_type", format!("unknown surface type \"{other}\"")));
        }
    };
    let construction = constructions.of(doc, s)?;
    if !matches!(constructions.list[construction], Construction::Opaque(_)) {
        return Err(s.field_error("construction_name", "an opaque surface needs an opaque construction"));
    }
    let bc = s.str("outside_boundary_condition")?;
    let (boundary, other) = match bc.to_ascii_lowercase().as_str() {
        "outdoors" => (Boundary::Outdoors, None),
        "ground" => (Boundary::Ground, None),
        "adiabatic" => (Boundary::Adiabatic, None),
        "surface" => (Boundary::Adiabatic, Some(s.str("outside_boundary_condition_object")?)),
        other => {
            return Err(s.field_error(
                "outside_boundary_condition",
                format!("boundary condition \"{other}\" is not supported"),
            ));
        }
    };
    if s.array("vertices")?.len() < 3 {
        return Err(s.field_error("vertices", "a surface needs at least 3 vertices"));
    }
    let polygon = read_vertices(s, |p| place.to_world(zone, p))?;
    let area_vec = geometry::area_vector(&polygon);
    let gross = area_vec.norm();
    if gross <= 0.0 {
        return Err(s.field_error("vertices", "the polygon has no area"));
    }
    let normal = area_vec.normalized();
    let (tilt_deg, azimuth_deg) = geometry::tilt_azimuth(normal);
    let sun_exposed = s.str_opt("sun_exposure")?.is_some_and(|v| v.eq_ignore_ascii_case("SunExposed"));
    let wind_exposed = s.str_opt("wind_exposure")?.is_some_and(|v| v.eq_ignore_ascii_case("WindExposed"));
    let surface = Surface {
        name: s.name.to_string(),
        zone,
        surface_type,
        construction,
        boundary,
        sun_exposed,
        wind_exposed,
        centroid: geometry::centroid(&polygon),
        polygon,
        gross_area_m2: gross,
        net_area_m2: gross,
        normal,
        tilt_deg,
        azimuth_deg,
    };
    Ok((surface, other))
}

/// Points each partition at its other side, which must point back, lie in another zone and have
/// the same area.
fn link_partitions(surfaces: &mut [Surface], sides: &[(Obj, Option<&str>)]) -> Result<(), BuildingError> {
    const FIELD: &str = "outside_boundary_condition_object";
    for (i, (s, other)) in sides.iter().enumerate() {
        if let Some(name) = other {
            let j = surface_named(surfaces, s, FIELD)?;
            if j == i || surfaces[j].zone == surfaces[i].zone {
                return Err(s.field_error(FIELD, "must be a surface of another zone"));
            }
            if (surfaces[j].gross_area_m2 - surfaces[i].gross_area_m2).abs() > 0.01 * surfaces[i].gross_area_m2 {
                return Err(s.field_error(FIELD, format!("its area differs from that of \"{name}\"")));
            }
            surfaces[i].boundary = Boundary::Surface(j);
        }
    }
    for (i, s) in surfaces.iter().enumerate() {
        if let Boundary::Surface(j) = s.boundary
            && surfaces[j].boundary != Boundary::Surface(i)
        {
            return Err(sides[i]
                .0
                .field_error(FIELD, format!("\"{}\" does not point back to this surface", surfaces[j].name)));
        }
    }
    Ok(())
}

/// Windows and glass doors, each taking its area out of its parent surface.
fn read_windows(
    doc: &Document,
    surfaces: &mut [Surface],
    place: &Placement,
    constructions: &mut Constructions,
) -> Result<Vec<Window>, BuildingError> {
    doc.objects("FenestrationSurface:Detailed").map(|w| read_window(doc, &w, surfaces, place, constructions)).collect()
}

fn read_window(
    doc: &Document,
    w: &Obj,
    surfaces: &mut [Surface],
    place: &Placement,
    constructions: &mut Constructions,
) -> Result<Window, BuildingError> {
    let st = w.str("surface_type")?;
    if !st.eq_ignore_ascii_case("Window") && !st.eq_ignore_ascii_case("GlassDoor") {
        return Err(w.field_error("surface_type", format!("only Window and GlassDoor are supported, found \"{st}\"")));
    }
    let parent_name = w.str("building_surface_name")?;
    let parent = surface_named(surfaces, w, "building_surface_name")?;
    if surfaces[parent].boundary != Boundary::Outdoors {
        return Err(w.field_error("building_surface_name", "only windows in outdoor surfaces are supported"));
    }
    let construction = constructions.of(doc, w)?;
    if !matches!(constructions.list[construction], Construction::Glazing(_)) {
        return Err(w.field_error("construction_name", "a window needs a glazing construction"));
    }
    let n = w.num_or("number_of_vertices", 4.0)? as usize;
    if !(3..=4).contains(&n) {
        return Err(w.field_error("number_of_vertices", "must be 3 or 4"));
    }
    let zone = surfaces[parent].zone;
    let mut polygon = Vec::with_capacity(n);
    for i in 1..=n {
        let p = Vec3::new(
            w.num(&format!("vertex_{i}_x_coordinate"))?,
            w.num(&format!("vertex_{i}_y_coordinate"))?,
            w.num(&format!("vertex_{i}_z_coordinate"))?,
        );
        polygon.push(place.to_world(zone, p));
    }
    let area_vec = geometry::area_vector(&polygon);
    let normal = area_vec.normalized();
    if normal.dot(surfaces[parent].normal) < 0.99 {
        return Err(w.error("the window does not face the same way as its parent surface"));
    }
    let multiplier = w.num_or("multiplier", 1.0)?;
    let area_m2 = area_vec.norm() * multiplier;
    surfaces[parent].net_area_m2 -= area_m2;
    if surfaces[parent].net_area_m2 <= 0.0 {
        return Err(w.error(format!("the windows of \"{parent_name}\" are larger than the surface")));
    }
    let (tilt_deg, azimuth_deg) = geometry::tilt_azimuth(normal);
    let view_factor_to_ground = match w.raw("view_factor_to_ground") {
        Some(v) if v.is_number() => w.num("view_factor_to_ground")?,
        _ => (1.0 - tilt_deg.to_radians().cos()) / 2.0,
    };
    Ok(Window {
        name: w.name.to_string(),
        parent,
        zone,
        construction,
        area_m2,
        centroid: geometry::centroid(&polygon),
        polygon,
        normal,
        tilt_deg,
        azimuth_deg,
        view_factor_to_ground,
    })
}

/// Shading surfaces: attached to a zone's surface (zone coordinates), to the building (building
/// coordinates) or to the site (world coordinates).
fn read_shades(
    doc: &Document,
    surfaces: &[Surface],
    place: &Placement,
    schedules: &mut ScheduleSet,
) -> Result<Vec<Shade>, BuildingError> {
    let mut shades = Vec::new();
    for (ty, attached) in
        [("Shading:Zone:Detailed", true), ("Shading:Building:Detailed", false), ("Shading:Site:Detailed", false)]
    {
        for s in doc.objects(ty) {
            // A missing vertex list is reported before a bad base surface.
            s.array("vertices")?;
            let zone =
                if attached { Some(surfaces[surface_named(surfaces, &s, "base_surface_name")?].zone) } else { None };
            let polygon = read_vertices(&s, |p| match zone {
                Some(z) => place.to_world(z, p),
                None if ty == "Shading:Site:Detailed" => p,
                None => p.rotate_north_axis(place.north_axis_deg),
            })?;
            let transmittance = schedules.optional(doc, &s, "transmittance_schedule_name")?;
            shades.push(Shade { name: s.name.to_string(), polygon, transmittance });
        }
    }
    Ok(shades)
}

/// Zone floor areas and volumes from geometry where the Zone object leaves them out.
fn complete_zone_sizes(doc: &Document, zones: &mut [Zone], surfaces: &[Surface]) -> Result<(), BuildingError> {
    for ((zi, z), zo) in zones.iter_mut().enumerate().zip(doc.objects("Zone")) {
        if z.floor_area_m2 <= 0.0 {
            z.floor_area_m2 = surfaces
                .iter()
                .filter(|s| s.zone == zi && s.surface_type == SurfaceType::Floor)
                .map(|s| s.gross_area_m2)
                .sum();
        }
        if z.volume_m3 <= 0.0 {
            let height = zo.sized_opt("ceiling_height")?.unwrap_or(0.0);
            let height = if height > 0.0 {
                height
            } else {
                let (lo, hi) = surfaces
                    .iter()
                    .filter(|s| s.zone == zi)
                    .flat_map(|s| &s.polygon)
                    .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.z), hi.max(p.z)));
                hi - lo
            };
            z.volume_m3 = z.floor_area_m2 * height;
        }
        if z.floor_area_m2 <= 0.0 || z.volume_m3 <= 0.0 {
            return Err(zo.error("has no floor area or volume (no floor surfaces and no floor_area/volume field)"));
        }
    }
    Ok(())
}

/// What a design level in a gain object's `…_calculation_method` is given per.
#[derive(Debug, Clone, Copy)]
enum Per {
    /// The number itself (per zone).
    Zone,
    FloorArea,
    /// Per design occupant of the zone (the sum of its People objects).
    Person,
    /// Floor area per person: the zone's floor area divided by the number.
    AreaPerPerson,
    ExteriorArea,
    ExteriorWallArea,
    /// Air changes per hour of the zone's volume.
    AirChangesPerHour,
}

/// An internal-gain (or infiltration) object type: the field naming how its design level is
/// given, and each method with the field holding the number and what it is per (the first is
/// the default). Every such family is read by [`gain_objects`].
struct GainFamily {
    object_type: &'static str,
    method_field: &'static str,
    methods: &'static [(&'static str, &'static str, Per)],
}

const PEOPLE: GainFamily = GainFamily {
    object_type: "People",
    method_field: "number_of_people_calculation_method",
    methods: &[
        ("People", "number_of_people", Per::Zone),
        ("People/Area", "people_per_floor_area", Per::FloorArea),
        ("Area/Person", "floor_area_per_person", Per::AreaPerPerson),
    ],
};

const LIGHTS: GainFamily = GainFamily {
    object_type: "Lights",
    method_field: "design_level_calculation_method",
    methods: &[
        ("LightingLevel", "lighting_level", Per::Zone),
        ("Watts/Area", "watts_per_floor_area", Per::FloorArea),
        ("Watts/Person", "watts_per_person", Per::Person),
    ],
};

const EQUIPMENT: GainFamily = GainFamily {
    object_type: "ElectricEquipment",
    method_field: "design_level_calculation_method",
    methods: &[
        ("EquipmentLevel", "design_level", Per::Zone),
        ("Watts/Area", "watts_per_floor_area", Per::FloorArea),
        ("Watts/Person", "watts_per_person", Per::Person),
    ],
};

const INFILTRATION: GainFamily = GainFamily {
    object_type: "ZoneInfiltration:DesignFlowRate",
    method_field: "design_flow_rate_calculation_method",
    methods: &[
        ("Flow/Zone", "design_flow_rate", Per::Zone),
        ("Flow/Area", "flow_rate_per_floor_area", Per::FloorArea),
        ("Flow/ExteriorArea", "flow_rate_per_exterior_surface_area", Per::ExteriorArea),
        ("Flow/ExteriorWallArea", "flow_rate_per_exterior_surface_area", Per::ExteriorWallArea),
        ("AirChanges/Hour", "air_changes_per_hour", Per::AirChangesPerHour),
    ],
};

/// What design levels per unit scale with.
struct GainBasis<'a> {
    zones: &'a [Zone],
    surfaces: &'a [Surface],
    /// Empty while the People objects themselves are read (none of them is per person).
    people: &'a [People],
}

impl GainBasis<'_> {
    /// The design level of `x` given per `per` in zone `zone`.
    fn level(&self, zone: usize, per: Per, x: f64) -> f64 {
        let exterior = |walls_only: bool| -> f64 {
            self.surfaces
                .iter()
                .filter(|s| {
                    s.zone == zone
                        && s.boundary == Boundary::Outdoors
                        && (!walls_only || s.surface_type == SurfaceType::Wall)
                })
                .map(|s| s.gross_area_m2)
                .sum()
        };
        let z = &self.zones[zone];
        match per {
            Per::Zone => x,
            Per::FloorArea => x * z.floor_area_m2,
            Per::Person => {
                let occupants: f64 = self.people.iter().filter(|p| p.zone == zone).map(|p| p.design_count).sum();
                x * occupants
            }
            Per::AreaPerPerson => z.floor_area_m2 / x,
            Per::ExteriorArea => x * exterior(false),
            Per::ExteriorWallArea => x * exterior(true),
            Per::AirChangesPerHour => x * z.volume_m3 / 3600.0,
        }
    }
}

/// Every object of a gain family in file order, with its zone and design level.
fn gain_objects<'a>(
    doc: &'a Document,
    family: &'a GainFamily,
    basis: &'a GainBasis<'a>,
) -> impl Iterator<Item = Result<(Obj<'a>, usize, f64), BuildingError>> + 'a {
    doc.objects(family.object_type).map(move |o| {
        let zone = zone_of(basis.zones, &o, "zone_or_zonelist_or_space_or_spacelist_name")?;
        let method = o.str_opt(family.method_field)?.unwrap_or(family.methods[0].0);
        let &(_, field, per) = family
            .methods
            .iter()
            .find(|(name, ..)| name.eq_ignore_ascii_case(method))
            .ok_or_else(|| o.field_error(family.method_field, format!("unknown method \"{method}\"")))?;
        Ok((o, zone, basis.level(zone, per, o.num(field)?)))
    })
}

/// Three fractions of a gain's heat (default 0; the rest is convective), which must not add up
/// to more than 1.
fn read_fractions(o: &Obj, fields: [&str; 3], too_large: &str) -> Result<[f64; 3], BuildingError> {
    let f = [o.num_or(fields[0], 0.0)?, o.num_or(fields[1], 0.0)?, o.num_or(fields[2], 0.0)?];
    if f[0] + f[1] + f[2] > 1.0 + 1e-9 {
        return Err(o.error(too_large));
    }
    Ok(f)
}

fn read_people(doc: &Document, basis: &GainBasis, schedules: &mut ScheduleSet) -> Result<Vec<People>, BuildingError> {
    gain_objects(doc, &PEOPLE, basis)
        .map(|g| {
            let (p, zone, design_count) = g?;
            let clothing = match p
                .str_opt("clothing_insulation_calculation_method")?
                .unwrap_or("ClothingInsulationSchedule")
                .to_ascii_lowercase()
                .as_str()
            {
                "dynamicclothingmodelashrae55" => Clothing::DynamicAshrae55,
                "clothinginsulationschedule" => {
                    Clothing::Schedule(schedules.resolve(doc, &p, "clothing_insulation_schedule_name")?)
                }
                other => {
                    return Err(p.field_error(
                        "clothing_insulation_calculation_method",
                        format!("unsupported method \"{other}\""),
                    ));
                }
            };
            let sensible_fraction = match p.raw("sensible_heat_fraction") {
                Some(v) if v.is_number() => Some(p.num("sensible_heat_fraction")?),
                _ => None,
            };
            Ok(People {
                name: p.name.to_string(),
                zone,
                design_count,
                schedule: schedules.resolve(doc, &p, "number_of_people_schedule_name")?,
                activity: schedules.resolve(doc, &p, "activity_level_schedule_name")?,
                fraction_radiant: p.num_or("fraction_radiant", 0.3)?,
                sensible_fraction,
                clothing,
                air_velocity: schedules.optional(doc, &p, "air_velocity_schedule_name")?,
                work_efficiency: schedules.optional(doc, &p, "work_efficiency_schedule_name")?,
            })
        })
        .collect()
}

fn read_lights(doc: &Document, basis: &GainBasis, schedules: &mut ScheduleSet) -> Result<Vec<Lights>, BuildingError> {
    gain_objects(doc, &LIGHTS, basis)
        .map(|g| {
            let (l, zone, design_w) = g?;
            let schedule = schedules.resolve(doc, &l, "schedule_name")?;
            let [fraction_radiant, fraction_visible, fraction_return_air] = read_fractions(
                &l,
                ["fraction_radiant", "fraction_visible", "return_air_fraction"],
                "return-air, radiant and visible fractions add up to more than 1",
            )?;
            Ok(Lights {
                name: l.name.to_string(),
                zone,
                design_w,
                schedule,
                fraction_radiant,
                fraction_visible,
                fraction_return_air,
            })
        })
        .collect()
}

fn read_equipment(
    doc: &Document,
    basis: &GainBasis,
    schedules: &mut ScheduleSet,
) -> Result<Vec<Equipment>, BuildingError> {
    gain_objects(doc, &EQUIPMENT, basis)
        .map(|g| {
            let (e, zone, design_w) = g?;
            let schedule = schedules.resolve(doc, &e, "schedule_name")?;
            let [fraction_radiant, fraction_latent, fraction_lost] = read_fractions(
                &e,
                ["fraction_radiant", "fraction_latent", "fraction_lost"],
                "latent, radiant and lost fractions add up to more than 1",
            )?;
            Ok(Equipment {
                name: e.name.to_string(),
                zone,
                design_w,
                schedule,
                fraction_radiant,
                fraction_latent,
                fraction_lost,
            })
        })
        .collect()
}

fn read_infiltration(
    doc: &Document,
    basis: &GainBasis,
    schedules: &mut ScheduleSet,
) -> Result<Vec<Infiltration>, BuildingError> {
    gain_objects(doc, &INFILTRATION, basis)
        .map(|g| {
            let (i, zone, design_flow_m3_s) = g?;
            Ok(Infiltration {
                name: i.name.to_string(),
                zone,
                design_flow_m3_s,
                schedule: schedules.resolve(doc, &i, "schedule_name")?,
                coefficients: [
                    i.num_or("constant_term_coefficient", 1.0)?,
                    i.num_or("temperature_term_coefficient", 0.0)?,
                    i.num_or("velocity_term_coefficient", 0.0)?,
                    i.num_or("velocity_squared_term_coefficient", 0.0)?,
                ],
            })
        })
        .collect()
}

/// Twelve monthly values `<month>_<suffix>` of a single site object (ground temperatures,
/// reflectances), `default` where the object or a month is missing.
fn read_monthly(doc: &Document, object_type: &str, suffix: &str, default: f64) -> Result<[f64; 12], BuildingError> {
    const MONTHS: [&str; 12] = [
        "january",
        "february",
        "march",
        "april",
        "may",
        "june",
        "july",
        "august",
        "september",
        "october",
        "november",
        "december",
    ];
    let mut values = [default; 12];
    if let Some(g) = doc.single(object_type) {
        for (m, month) in MONTHS.iter().enumerate() {
            values[m] = g.num_or(&format!("{month}_{suffix}"), default)?;
        }
    }
    Ok(values)
}

fn zone_of(zones: &[Zone], obj: &Obj, field: &str) -> Result<usize, BuildingError> {
    let name = obj.str(field)?;
    zones
        .iter()
        .position(|z| z.name.eq_ignore_ascii_case(name))
        .ok_or_else(|| obj.field_error(field, format!("zone \"{name}\" does not exist")))
}

/// The constructions read so far, in the order surfaces and windows first name them.
#[derive(Default)]
struct Constructions {
    list: Vec<Construction>,
    names: Vec<String>,
}

impl Constructions {
    /// The index of the construction `obj` names in `construction_name`, read on first use.
    fn of(&mut self, doc: &Document, obj: &Obj) -> Result<usize, BuildingError> {
        let name = obj.str("construction_name")?;
        if let Some(i) = self.names.iter().position(|n| n.eq_ignore_ascii_case(name)) {
            return Ok(i);
        }
        let c = read_construction(doc, name).map_err(|e| match e {
            BuildingError::Model { message, .. } => obj.field_error("construction_name", message),
            other => other,
        })?;
        self.list.push(c);
        self.names.push(name.to_string());
        Ok(self.list.len() - 1)
    }
}

fn check_object_types(doc: &Document) -> Result<(), BuildingError> {
    // Reject what the model cannot represent rather than simulating a different building.
    let unknown: Vec<&str> =
        doc.object_types().filter(|t| !KNOWN_TYPES.iter().any(|k| k.eq_ignore_ascii_case(t))).collect();
    if unknown.is_empty() {
        Ok(())
    } else {
        Err(doc.model_error(format!("object types the embedded model does not represent: {}", unknown.join(", "))))
    }
}

fn find_required<'a>(
    doc: &'a Document,
    referrer: &Obj,
    field: &str,
    types: &[&'a str],
) -> Result<Obj<'a>, BuildingError> {
    let name = referrer.str(field)?;
    types
        .iter()
        .find_map(|t| doc.find(t, name))
        .ok_or_else(|| referrer.field_error(field, format!("\"{name}\" is not a {} in the file", types.join(" or "))))
}

fn read_curve(doc: &Document, referrer: &Obj, field: &str) -> Result<Curve, BuildingError> {
    let c = find_required(doc, referrer, field, &["Curve:Biquadratic", "Curve:Cubic", "Curve:Quadratic"])?;
    let range = |lo: &str, hi: &str| -> Result<(f64, f64), BuildingError> {
        Ok((c.num_or(lo, f64::MIN)?, c.num_or(hi, f64::MAX)?))
    };
    Ok(match c.object_type {
        "Curve:Biquadratic" => Curve::Biquadratic {
            c: [
                c.num("coefficient1_constant")?,
                c.num_or("coefficient2_x", 0.0)?,
                c.num_or("coefficient3_x_2", 0.0)?,
                c.num_or("coefficient4_y", 0.0)?,
                c.num_or("coefficient5_y_2", 0.0)?,
                c.num_or("coefficient6_x_y", 0.0)?,
            ],
            x: range("minimum_value_of_x", "maximum_value_of_x")?,
            y: range("minimum_value_of_y", "maximum_value_of_y")?,
        },
        "Curve:Cubic" => Curve::Cubic {
            c: [
                c.num("coefficient1_constant")?,
                c.num_or("coefficient2_x", 0.0)?,
                c.num_or("coefficient3_x_2", 0.0)?,
                c.num_or("coefficient4_x_3", 0.0)?,
            ],
            x: range("minimum_value_of_x", "maximum_value_of_x")?,
        },
        _ => Curve::Quadratic {
            c: [c.num("coefficient1_constant")?, c.num_or("coefficient2_x", 0.0)?, c.num_or("coefficient3_x_2", 0.0)?],
            x: range("minimum_value_of_x", "maximum_value_of_x")?,
        },
    })
}

fn read_electric_coil(c: &Obj) -> Result<ElectricCoil, BuildingError> {
    let efficiency = c.num_or("efficiency", 1.0)?;
    let capacity_w = c.sized("nominal_capacity")?;
    if efficiency <= 0.0 || capacity_w < 0.0 {
        return Err(c.error("efficiency must be positive and capacity non-negative"));
    }
    Ok(ElectricCoil { name: c.name.to_string(), capacity_w, efficiency })
}

/// The fields of one speed of a DX coil: the two-speed coil's high and low speeds and the
/// single-speed coil name the same quantities differently.
struct DxSpeedFields {
    capacity: &'static str,
    sensible_heat_ratio: &'static str,
    cop: &'static str,
    air_flow: &'static str,
    capacity_ft: &'static str,
    eir_ft: &'static str,
    evaporative_effectiveness: &'static str,
    pump: &'static str,
}

const DX_HIGH_SPEED: DxSpeedFields = DxSpeedFields {
    capacity: "high_speed_gross_rated_total_cooling_capacity",
    sensible_heat_ratio: "high_speed_rated_sensible_heat_ratio",
    cop: "high_speed_gross_rated_cooling_cop",
    air_flow: "high_speed_rated_air_flow_rate",
    capacity_ft: "total_cooling_capacity_function_of_temperature_curve_name",
    eir_ft: "energy_input_ratio_function_of_temperature_curve_name",
    evaporative_effectiveness: "high_speed_evaporative_condenser_effectiveness",
    pump: "high_speed_evaporative_condenser_pump_rated_power_consumption",
};

const DX_LOW_SPEED: DxSpeedFields = DxSpeedFields {
    capacity: "low_speed_gross_rated_total_cooling_capacity",
    sensible_heat_ratio: "low_speed_gross_rated_sensible_heat_ratio",
    cop: "low_speed_gross_rated_cooling_cop",
    air_flow: "low_speed_rated_air_flow_rate",
    capacity_ft: "low_speed_total_cooling_capacity_function_of_temperature_curve_name",
    eir_ft: "low_speed_energy_input_ratio_function_of_temperature_curve_name",
    evaporative_effectiveness: "low_speed_evaporative_condenser_effectiveness",
    pump: "low_speed_evaporative_condenser_pump_rated_power_consumption",
};

const DX_SINGLE_SPEED: DxSpeedFields = DxSpeedFields {
    capacity: "gross_rated_total_cooling_capacity",
    sensible_heat_ratio: "gross_rated_sensible_heat_ratio",
    cop: "gross_rated_cooling_cop",
    air_flow: "rated_air_flow_rate",
    capacity_ft: "total_cooling_capacity_function_of_temperature_curve_name",
    eir_ft: "energy_input_ratio_function_of_temperature_curve_name",
    evaporative_effectiveness: "evaporative_condenser_effectiveness",
    pump: "evaporative_condenser_pump_rated_power_consumption",
};

fn read_dx_speed(doc: &Document, c: &Obj, f: &DxSpeedFields, evaporative: bool) -> Result<DxSpeed, BuildingError> {
    let capacity_w = c.sized(f.capacity)?;
    Ok(DxSpeed {
        capacity_w,
        sensible_heat_ratio: c.sized(f.sensible_heat_ratio)?,
        cop: c.num_or(f.cop, 3.0)?,
        air_flow_m3_s: c.sized(f.air_flow)?,
        capacity_ft: read_curve(doc, c, f.capacity_ft)?,
        eir_ft: read_curve(doc, c, f.eir_ft)?,
        evaporative_effectiveness: c.num_or(f.evaporative_effectiveness, 0.9)?,
        // Blank: no pump power (EnergyPlus's default 0); `Autosize`: 0.004266 W per W of capacity.
        pump_w: match c.raw(f.pump) {
            _ if !evaporative => 0.0,
            None => 0.0,
            Some(_) => c.sized_opt(f.pump)?.unwrap_or(0.004266 * capacity_w),
        },
    })
}

fn read_dx(doc: &Document, c: &Obj, schedules: &mut ScheduleSet) -> Result<DxCoil, BuildingError> {
    let evaporative = c.str_opt("condenser_type")?.is_some_and(|t| t.eq_ignore_ascii_case("EvaporativelyCooled"));
    let (high, low) = if c.object_type == "Coil:Cooling:DX:TwoSpeed" {
        let high = read_dx_speed(doc, c, &DX_HIGH_SPEED, evaporative)?;
        (high, Some(read_dx_speed(doc, c, &DX_LOW_SPEED, evaporative)?))
    } else {
        (read_dx_speed(doc, c, &DX_SINGLE_SPEED, evaporative)?, None)
    };
    for s in std::iter::once(&high).chain(low.as_ref()) {
        if s.capacity_w <= 0.0
            || s.cop <= 0.0
            || s.air_flow_m3_s <= 0.0
            || !(0.5..=1.0).contains(&s.sensible_heat_ratio)
        {
            return Err(
                c.error("rated capacity, COP and air flow must be positive and the sensible heat ratio within 0.5–1")
            );
        }
    }
    Ok(DxCoil {
        name: c.name.to_string(),
        high,
        low,
        capacity_fff: read_curve(doc, c, "total_cooling_capacity_function_of_flow_fraction_curve_name")?,
        eir_fff: read_curve(doc, c, "energy_input_ratio_function_of_flow_fraction_curve_name")?,
        part_load: read_curve(doc, c, "part_load_fraction_correlation_curve_name")?,
        evaporative_condenser: evaporative,
        basin_heater_w_per_k: if evaporative { c.num_or("basin_heater_capacity", 0.0)? } else { 0.0 },
        basin_heater_setpoint_c: c.num_or("basin_heater_setpoint_temperature", 2.0)?,
        basin_heater_schedule: schedules.optional(doc, c, "basin_heater_operating_schedule_name")?,
        availability: schedules.optional(doc, c, "availability_schedule_name")?,
    })
}

/// The central VAV system: the components of its main branch, its availability, the supply-air
/// setpoint and a terminal per conditioned zone.
fn read_air_loop(
    doc: &Document,
    zones: &[Zone],
    conditioned: &[usize],
    schedules: &mut ScheduleSet,
) -> Result<AirLoop, BuildingError> {
    let mut loops = doc.objects("AirLoopHVAC");
    let air = loops
        .next()
        .ok_or_else(|| doc.model_error("no AirLoopHVAC: the embedded model needs the central VAV system"))?;
    if loops.next().is_some() {
        return Err(doc.model_error("more than one AirLoopHVAC is not supported"));
    }
    let design_supply_flow_m3_s = air.sized("design_supply_air_flow_rate")?;
    let branch = main_branch(doc, &air)?;
    let supply = read_supply_components(doc, &branch, schedules)?;
    let mut fan = supply.fan.ok_or_else(|| branch.error("the main branch has no Fan:VariableVolume"))?;
    if let Some(availability) = read_loop_availability(doc, &air, schedules)? {
        // The scheduled manager switches the whole loop; the fan stops with it.
        fan.availability = Some(availability);
    }
    let supply_setpoint = read_supply_setpoint(doc, schedules)?;
    let terminals = conditioned.iter().map(|&z| read_terminal(doc, zones, z, schedules)).collect::<Result<_, _>>()?;
    let return_plenum = zones.iter().position(|z| z.kind == ZoneKind::ReturnPlenum);
    Ok(AirLoop {
        name: air.name.to_string(),
        design_supply_flow_m3_s,
        fan,
        cooling_coil: supply.cooling_coil,
        heating_coil: supply.heating_coil,
        outdoor_air: supply.outdoor_air,
        supply_setpoint,
        terminals,
        return_plenum,
    })
}

/// The one branch of the loop's branch list.
fn main_branch<'a>(doc: &'a Document, air: &Obj) -> Result<Obj<'a>, BuildingError> {
    let branch_list = find_required(doc, air, "branch_list_name", &["BranchList"])?;
    if branch_list.array("branches")?.len() != 1 {
        return Err(branch_list.field_error("branches", "exactly one (main) branch is supported"));
    }
    let branch_name = branch_list.array_str("branches", 0, "branch_name")?;
    doc.find("Branch", branch_name)
        .ok_or_else(|| branch_list.field_error("branches", format!("branch \"{branch_name}\" does not exist")))
}

/// What the main branch holds, in any order.
#[derive(Default)]
struct SupplyComponents {
    fan: Option<Fan>,
    cooling_coil: Option<DxCoil>,
    heating_coil: Option<ElectricCoil>,
    outdoor_air: Option<OutdoorAir>,
}

fn read_supply_components(
    doc: &Document,
    branch: &Obj,
    schedules: &mut ScheduleSet,
) -> Result<SupplyComponents, BuildingError> {
    let mut supply = SupplyComponents::default();
    for i in 0..branch.array("components")?.len() {
        let ty = branch.array_str("components", i, "component_object_type")?;
        let name = branch.array_str("components", i, "component_name")?;
        let component = || {
            doc.find(ty, name).ok_or_else(|| {
                branch.field_error(&format!("components[{i}]"), format!("{ty} \"{name}\" does not exist"))
            })
        };
        match ty {
            "Fan:VariableVolume" => {
                supply.fan = Some(read_fan(doc, &component()?, schedules)?);
            }
            "CoilSystem:Cooling:DX" => {
                let coil = find_required(
                    doc,
                    &component()?,
                    "cooling_coil_name",
                    &["Coil:Cooling:DX:TwoSpeed", "Coil:Cooling:DX:SingleSpeed"],
                )?;
                supply.cooling_coil = Some(read_dx(doc, &coil, schedules)?);
            }
            "Coil:Heating:Electric" => {
                supply.heating_coil = Some(read_electric_coil(&component()?)?);
            }
            "AirLoopHVAC:OutdoorAirSystem" => {
                supply.outdoor_air = Some(read_outdoor_air_system(doc, &component()?, schedules)?);
            }
            other => {
                return Err(branch
                    .field_error(&format!("components[{i}]"), format!("component type \"{other}\" is not supported")));
            }
        }
    }
    Ok(supply)
}

fn read_fan(doc: &Document, f: &Obj, schedules: &mut ScheduleSet) -> Result<Fan, BuildingError> {
    let method = f.str_opt("fan_power_minimum_flow_rate_input_method")?.unwrap_or("Fraction");
    let max_flow = f.sized("maximum_flow_rate")?;
    let min_fraction = if method.eq_ignore_ascii_case("Fraction") {
        f.num_or("fan_power_minimum_flow_fraction", 0.25)?
    } else {
        f.num_or("fan_power_minimum_air_flow_rate", 0.0)? / max_flow
    };
    Ok(Fan {
        name: f.name.to_string(),
        max_flow_m3_s: max_flow,
        pressure_rise_pa: f.num("pressure_rise")?,
        total_efficiency: f.num_or("fan_total_efficiency", 0.7)?,
        motor_efficiency: f.num_or("motor_efficiency", 0.9)?,
        motor_in_airstream_fraction: f.num_or("motor_in_airstream_fraction", 1.0)?,
        coefficients: [
            f.num_or("fan_power_coefficient_1", 0.0)?,
            f.num_or("fan_power_coefficient_2", 0.0)?,
            f.num_or("fan_power_coefficient_3", 0.0)?,
            f.num_or("fan_power_coefficient_4", 0.0)?,
            f.num_or("fan_power_coefficient_5", 0.0)?,
        ],
        min_flow_fraction_for_power: min_fraction,
        availability: schedules.optional(doc, f, "availability_schedule_name")?,
    })
}

/// The outdoor-air system through its controller: minimum and maximum flows, the minimum's
/// kind and schedule, and the economiser.
fn read_outdoor_air_system(
    doc: &Document,
    oas: &Obj,
    schedules: &mut ScheduleSet,
) -> Result<OutdoorAir, BuildingError> {
    let list = find_required(doc, oas, "controller_list_name", &["AirLoopHVAC:ControllerList"])?;
    let ctrl = find_required(doc, &list, "controller_1_name", &["Controller:OutdoorAir"])?;
    let economizer = read_economizer(&ctrl)?;
    let proportional_minimum =
        match ctrl.str_opt("minimum_limit_type")?.unwrap_or("ProportionalMinimum").to_ascii_lowercase().as_str() {
            "proportionalminimum" => true,
            "fixedminimum" => false,
            other => {
                return Err(ctrl.field_error("minimum_limit_type", format!("unknown type \"{other}\"")));
            }
        };
    Ok(OutdoorAir {
        min_flow_m3_s: ctrl.sized("minimum_outdoor_air_flow_rate")?,
        max_flow_m3_s: ctrl.sized("maximum_outdoor_air_flow_rate")?,
        min_schedule: schedules.optional(doc, &ctrl, "minimum_outdoor_air_schedule_name")?,
        proportional_minimum,
        economizer,
    })
}

/// The fixed dry-bulb economiser's (maximum, minimum) outdoor limits, or none.
fn read_economizer(ctrl: &Obj) -> Result<Option<(f64, f64)>, BuildingError> {
    match ctrl.str_opt("economizer_control_type")?.unwrap_or("NoEconomizer").to_ascii_lowercase().as_str() {
        "noeconomizer" => Ok(None),
        "fixeddrybulb" => {
            if let Some(a) = ctrl.str_opt("economizer_control_action_type")?
                && !a.eq_ignore_ascii_case("ModulateFlow")
            {
                return Err(ctrl.field_error(
                    "economizer_control_action_type",
                    format!("only ModulateFlow is supported, found \"{a}\""),
                ));
            }
            Ok(Some((
                ctrl.num_or("economizer_maximum_limit_dry_bulb_temperature", 100.0)?,
                ctrl.num_or("economizer_minimum_limit_dry_bulb_temperature", -100.0)?,
            )))
        }
        other => Err(ctrl.field_error(
            "economizer_control_type",
            format!("economiser \"{other}\" is not supported (FixedDryBulb or NoEconomizer)"),
        )),
    }
}

/// The schedule of the loop's scheduled availability manager, if it has one (the last, if several).
fn read_loop_availability(
    doc: &Document,
    air: &Obj,
    schedules: &mut ScheduleSet,
) -> Result<Option<ScheduleId>, BuildingError> {
    let Some(m) = air.str_opt("availability_manager_list_name")? else {
        return Ok(None);
    };
    let Some(list) = doc.find("AvailabilityManagerAssignmentList", m) else {
        return Ok(None);
    };
    let mut availability = None;
    for i in 0..list.array("managers")?.len() {
        let ty = list.array_str("managers", i, "availability_manager_object_type")?;
        let name = list.array_str("managers", i, "availability_manager_name")?;
        if !ty.eq_ignore_ascii_case("AvailabilityManager:Scheduled") {
            return Err(
                list.field_error(&format!("managers[{i}]"), format!("availability manager \"{ty}\" is not supported"))
            );
        }
        let am = doc
            .find(ty, name)
            .ok_or_else(|| list.field_error(&format!("managers[{i}]"), format!("\"{name}\" does not exist")))?;
        availability = Some(schedules.resolve(doc, &am, "schedule_name")?);
    }
    Ok(availability)
}

fn read_supply_setpoint(doc: &Document, schedules: &mut ScheduleSet) -> Result<SupplySetpoint, BuildingError> {
    if let Some(w) = doc.single("SetpointManager:Warmest") {
        if let Some(s) = w.str_opt("strategy")?
            && !s.eq_ignore_ascii_case("MaximumTemperature")
        {
            return Err(w.field_error("strategy", format!("only MaximumTemperature is supported, found \"{s}\"")));
        }
        Ok(SupplySetpoint::Warmest {
            min_c: w.num_or("minimum_setpoint_temperature", 12.0)?,
            max_c: w.num_or("maximum_setpoint_temperature", 18.0)?,
        })
    } else if let Some(s) = doc.single("SetpointManager:Scheduled") {
        Ok(SupplySetpoint::Scheduled(schedules.resolve(doc, &s, "schedule_name")?))
    } else {
        Err(doc.model_error(
            "no supply-air temperature setpoint manager (SetpointManager:Warmest or SetpointManager:Scheduled)",
        ))
    }
}

/// The VAV reheat terminal of conditioned zone `z`, found through its equipment connections,
/// equipment list and air distribution unit.
fn read_terminal(
    doc: &Document,
    zones: &[Zone],
    z: usize,
    schedules: &mut ScheduleSet,
) -> Result<Terminal, BuildingError> {
    let t = terminal_object(doc, &zones[z].name)?;
    let method = t.str_opt("zone_minimum_air_flow_input_method")?.unwrap_or("Constant");
    let max_flow_m3_s = t.sized("maximum_air_flow_rate")?;
    let min_flow_fraction = match method.to_ascii_lowercase().as_str() {
        "constant" => t.sized("constant_minimum_air_flow_fraction")?,
        "fixedflowrate" => t.sized("fixed_minimum_air_flow_rate")? / max_flow_m3_s,
        other => {
            return Err(
                t.field_error("zone_minimum_air_flow_input_method", format!("method \"{other}\" is not supported"))
            );
        }
    };
    let rty = t.str("reheat_coil_object_type")?;
    if !rty.eq_ignore_ascii_case("Coil:Heating:Electric") {
        return Err(t.field_error(
            "reheat_coil_object_type",
            format!("reheat coil \"{rty}\" is not supported (Coil:Heating:Electric)"),
        ));
    }
    let reheat = read_electric_coil(&find_required(doc, &t, "reheat_coil_name", &["Coil:Heating:Electric"])?)?;
    let outdoor_air = match t.str_opt("design_specification_outdoor_air_object_name")? {
        None => None,
        Some(_) => Some(read_outdoor_air_spec(doc, &t, schedules)?),
    };
    if max_flow_m3_s <= 0.0 || !(0.0..=1.0).contains(&min_flow_fraction) {
        return Err(t.error("maximum flow must be positive and the minimum flow fraction within 0–1"));
    }
    Ok(Terminal {
        name: t.name.to_string(),
        zone: z,
        max_flow_m3_s,
        min_flow_fraction,
        reheat,
        outdoor_air,
        availability: schedules.optional(doc, &t, "availability_schedule_name")?,
    })
}

/// The `AirTerminal:SingleDuct:VAV:Reheat` serving the zone named `zname`.
fn terminal_object<'a>(doc: &'a Document, zname: &str) -> Result<Obj<'a>, BuildingError> {
    let conn = doc
        .objects("ZoneHVAC:EquipmentConnections")
        .find(|c| c.str("zone_name").is_ok_and(|n| n.eq_ignore_ascii_case(zname)))
        .ok_or_else(|| doc.model_error(format!("conditioned zone \"{zname}\" has no ZoneHVAC:EquipmentConnections")))?;
    let list = find_required(doc, &conn, "zone_conditioning_equipment_list_name", &["ZoneHVAC:EquipmentList"])?;
    if list.array("equipment")?.len() != 1 {
        return Err(
            list.field_error("equipment", "exactly one piece of equipment (the air distribution unit) is supported")
        );
    }
    let ty = list.array_str("equipment", 0, "zone_equipment_object_type")?;
    let name = list.array_str("equipment", 0, "zone_equipment_name")?;
    if !ty.eq_ignore_ascii_case("ZoneHVAC:AirDistributionUnit") {
        return Err(list.field_error("equipment[0]", format!("equipment type \"{ty}\" is not supported")));
    }
    let adu =
        doc.find(ty, name).ok_or_else(|| list.field_error("equipment[0]", format!("\"{name}\" does not exist")))?;
    let tty = adu.str("air_terminal_object_type")?;
    if !tty.eq_ignore_ascii_case("AirTerminal:SingleDuct:VAV:Reheat") {
        return Err(adu.field_error("air_terminal_object_type", format!("terminal type \"{tty}\" is not supported")));
    }
    find_required(doc, &adu, "air_terminal_name", &["AirTerminal:SingleDuct:VAV:Reheat"])
}

/// The outdoor air terminal `t` must deliver (`DesignSpecification:OutdoorAir`).
fn read_outdoor_air_spec(
    doc: &Document,
    t: &Obj,
    schedules: &mut ScheduleSet,
) -> Result<OutdoorAirSpec, BuildingError> {
    let o = find_required(doc, t, "design_specification_outdoor_air_object_name", &["DesignSpecification:OutdoorAir"])?;
    let method = o.str_opt("outdoor_air_method")?.unwrap_or("Flow/Person");
    let (pp, pa, pz) = (
        o.num_or("outdoor_air_flow_per_person", 0.00944)?,
        o.num_or("outdoor_air_flow_per_zone_floor_area", 0.0)?,
        o.num_or("outdoor_air_flow_per_zone", 0.0)?,
    );
    let (pp, pa, pz, sum) = match method.to_ascii_lowercase().as_str() {
        "sum" => (pp, pa, pz, true),
        "maximum" => (pp, pa, pz, false),
        "flow/person" => (pp, 0.0, 0.0, true),
        "flow/area" => (0.0, pa, 0.0, true),
        "flow/zone" => (0.0, 0.0, pz, true),
        other => {
            return Err(o.field_error("outdoor_air_method", format!("method \"{other}\" is not supported")));
        }
    };
    Ok(OutdoorAirSpec {
        per_person_m3_s: pp,
        per_area_m3_s_m2: pa,
        per_zone_m3_s: pz,
        sum,
        schedule: schedules.optional(doc, &o, "outdoor_air_schedule_name")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_building_has_five_controlled_zones_and_a_plenum() {
        let b = Building::builtin().unwrap();
        assert_eq!(b.conditioned_names(), ["SPACE1-1", "SPACE2-1", "SPACE3-1", "SPACE4-1", "SPACE5-1"]);
        let plenum = b.air_loop.return_plenum.unwrap();
        assert_eq!(b.zones[plenum].name, "PLENUM-1");
        // Floor areas as EnergyPlus reports them (Zone Information, eplusout.eio).
        let areas: Vec<f64> = b.conditioned.iter().map(|&z| b.zones[z].floor_area_m2).collect();
        for (a, e) in areas.iter().zip([99.16, 42.74, 96.48, 42.74, 182.49]) {
            assert!((a - e).abs() < 0.02, "{areas:?}");
        }
        assert!((b.zones[plenum].floor_area_m2 - 463.6).abs() < 0.1);
        assert_eq!(b.surfaces.len(), 40);
        assert_eq!(b.windows.len(), 6);
        assert_eq!(b.shades.len(), 2);
        assert_eq!(b.people.iter().map(|p| p.design_count).sum::<f64>(), 52.0);
    }

    #[test]
    fn surfaces_face_the_right_way() {
        let b = Building::builtin().unwrap();
        let s = |n: &str| b.surfaces.iter().find(|s| s.name == n).unwrap();
        // EnergyPlus envelope summary: FRONT-1 azimuth 210°, net area 51.39 m² (73.20 gross).
        assert!((s("FRONT-1").azimuth_deg - 210.0).abs() < 1e-6);
        assert!((s("FRONT-1").net_area_m2 - 51.39).abs() < 0.01);
        assert!((s("BACK-1").azimuth_deg - 30.0).abs() < 1e-6);
        assert!((s("TOP-1").tilt_deg).abs() < 1e-6);
        assert!((s("F1-1").tilt_deg - 180.0).abs() < 1e-6);
        assert_eq!(s("SB12").boundary, Boundary::Surface(b.surfaces.iter().position(|t| t.name == "SB21").unwrap()));
        assert_eq!(s("F1-1").boundary, Boundary::Ground);
        let wf = b.windows.iter().find(|w| w.name == "WF-1").unwrap();
        assert!((wf.area_m2 - 16.56).abs() < 0.01);
    }

    #[test]
    fn hvac_sizing_comes_from_the_hard_sized_file() {
        let b = Building::builtin().unwrap();
        let a = &b.air_loop;
        assert!((a.design_supply_flow_m3_s - 2.95742).abs() < 1e-9);
        assert!((a.terminals[0].max_flow_m3_s - 0.60755).abs() < 1e-9);
        assert!((a.terminals[0].reheat.capacity_w - 5666.7959).abs() < 1e-6);
        assert_eq!(a.terminals[0].min_flow_fraction, 0.1);
        assert_eq!(a.supply_setpoint, SupplySetpoint::Warmest { min_c: 12.0, max_c: 18.0 });
        let oa = a.outdoor_air.as_ref().unwrap();
        assert!((oa.min_flow_m3_s - 0.48095).abs() < 1e-9);
        assert_eq!(oa.economizer, Some((19.0, 4.0)));
        let dx = a.cooling_coil.as_ref().unwrap();
        assert!((dx.high.capacity_w - 60839.98214).abs() < 1e-6);
        assert!(dx.low.is_some() && dx.evaporative_condenser);
        // Without the sizing file the autosized fields are errors that name the field.
        let e = Building::from_text("a.epJSON", BUILTIN_BUILDING, None).unwrap_err().to_string();
        assert!(e.contains("a.epJSON") && e.contains("autosized") && e.contains("`"), "{e}");
    }

    #[test]
    fn unknown_objects_and_bad_references_are_errors() {
        let mut v: serde_json::Value = serde_json::from_str(BUILTIN_BUILDING).unwrap();
        v["ZoneMixing"] = serde_json::json!({"M": {}});
        let e = Building::from_text("m.epJSON", &v.to_string(), Some((BUILTIN_SIZING_NAME, BUILTIN_SIZING)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("ZoneMixing"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(BUILTIN_BUILDING).unwrap();
        v["BuildingSurface:Detailed"]["FRONT-1"]["construction_name"] = serde_json::json!("NO-SUCH");
        let e = Building::from_text("m.epJSON", &v.to_string(), Some((BUILTIN_SIZING_NAME, BUILTIN_SIZING)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("FRONT-1") && e.contains("construction_name") && e.contains("NO-SUCH"), "{e}");
    }

    #[test]
    fn wind_profile_matches_energyplus() {
        // EnergyPlus: FRONT-1 (centroid 1.2 m, City terrain) sees 0.2227 × the station wind speed.
        let t = Terrain { exponent: 0.33, boundary_layer_m: 460.0 };
        assert!((t.wind_at(1.0, 1.2) - 0.2227).abs() < 5e-4);
    }
}
