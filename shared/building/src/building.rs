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
pub const BUILTIN_BUILDING: &str =
    include_str!("../../../data/energyplus/5ZoneAutoDXVAV_25.2.epJSON");
pub const BUILTIN_BUILDING_NAME: &str = "5ZoneAutoDXVAV_25.2.epJSON";
/// Its hard-sized companion (sizing values of the autosized fields).
pub const BUILTIN_SIZING: &str =
    include_str!("../../../data/energyplus/5ZoneAutoDXVAV_25.2_hardsized_nosizing.epJSON");
pub const BUILTIN_SIZING_NAME: &str = "5ZoneAutoDXVAV_25.2_hardsized_nosizing.epJSON";

/// Where the building comes from.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum BuildingSource {
    /// The built-in 5-zone office with its built-in sizing file.
    #[default]
    Builtin,
    /// A building file on disk and, optionally, a hard-sized companion for its autosized fields.
    Files {
        building: std::path::PathBuf,
        sizing: Option<std::path::PathBuf>,
    },
    /// Building (and sizing) text in memory, with names for error messages.
    Text {
        name: String,
        text: String,
        sizing: Option<(String, String)>,
    },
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
    Quadratic {
        c: [f64; 3],
        x: (f64, f64),
    },
    Cubic {
        c: [f64; 4],
        x: (f64, f64),
    },
    Biquadratic {
        c: [f64; 6],
        x: (f64, f64),
        y: (f64, f64),
    },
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
            Self::Biquadratic {
                c,
                x: (xl, xh),
                y: (yl, yh),
            } => {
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
        Self::from_text(
            BUILTIN_BUILDING_NAME,
            BUILTIN_BUILDING,
            Some((BUILTIN_SIZING_NAME, BUILTIN_SIZING)),
        )
    }

    pub fn load(source: &BuildingSource) -> Result<Self, BuildingError> {
        match source {
            BuildingSource::Builtin => Self::builtin(),
            BuildingSource::Files { building, sizing } => {
                let read = |p: &Path| {
                    std::fs::read_to_string(p).map_err(|e| BuildingError::Io {
                        file: p.display().to_string(),
                        message: e.to_string(),
                    })
                };
                let text = read(building)?;
                let sizing_text = match sizing {
                    Some(p) => Some((p.display().to_string(), read(p)?)),
                    None => None,
                };
                let name = building.file_name().map_or_else(
                    || building.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                Self::from_text(
                    &name,
                    &text,
                    sizing_text.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
                )
            }
            BuildingSource::Text { name, text, sizing } => Self::from_text(
                name,
                text,
                sizing.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
            ),
        }
    }

    pub fn from_text(
        file: &str,
        text: &str,
        sizing: Option<(&str, &str)>,
    ) -> Result<Self, BuildingError> {
        let doc = Document::parse(file, text, sizing)?;
        read(&doc)
    }

    pub fn conditioned_names(&self) -> Vec<String> {
        self.conditioned
            .iter()
            .map(|&z| self.zones[z].name.clone())
            .collect()
    }

    pub fn zone_index(&self, name: &str) -> Option<usize> {
        self.zones
            .iter()
            .position(|z| z.name.eq_ignore_ascii_case(name))
    }

    /// Design occupants of a zone (sum of its People objects).
    pub fn design_occupants(&self, zone: usize) -> f64 {
        self.people
            .iter()
            .filter(|p| p.zone == zone)
            .map(|p| p.design_count)
            .sum()
    }
}

fn read(doc: &Document) -> Result<Building, BuildingError> {
    check_object_types(doc)?;
    let building_obj = doc.single("Building");
    let north_axis_deg = building_obj
        .as_ref()
        .map_or(Ok(0.0), |b| b.num_or("north_axis", 0.0))?;
    let terrain = match building_obj
        .as_ref()
        .map_or(Ok(None), |b| b.str_opt("terrain"))?
    {
        None => Terrain {
            exponent: 0.22,
            boundary_layer_m: 370.0,
        },
        Some(t) => match t.to_ascii_lowercase().as_str() {
            "country" => Terrain {
                exponent: 0.14,
                boundary_layer_m: 270.0,
            },
            "suburbs" => Terrain {
                exponent: 0.22,
                boundary_layer_m: 370.0,
            },
            "city" => Terrain {
                exponent: 0.33,
                boundary_layer_m: 460.0,
            },
            "ocean" => Terrain {
                exponent: 0.10,
                boundary_layer_m: 210.0,
            },
            "urban" => Terrain {
                exponent: 0.22,
                boundary_layer_m: 370.0,
            },
            other => {
                let b = building_obj
                    .as_ref()
                    .map(|b| b.field_error("terrain", format!("unknown terrain \"{other}\"")));
                return Err(b.unwrap_or_else(|| doc.model_error("unknown terrain")));
            }
        },
    };
    if let Some(g) = doc.single("GlobalGeometryRules") {
        for (field, expected) in [
            ("starting_vertex_position", "UpperLeftCorner"),
            ("vertex_entry_direction", "Counterclockwise"),
        ] {
            if let Some(v) = g.str_opt(field)?
                && !v.eq_ignore_ascii_case(expected)
            {
                // The vertex order only matters for the outward normal, which must be counter-clockwise.
                if field == "vertex_entry_direction" {
                    return Err(g.field_error(
                        field,
                        format!("only {expected} is supported, found \"{v}\""),
                    ));
                }
            }
        }
    }
    let relative = doc
        .single("GlobalGeometryRules")
        .map_or(Ok(None), |g| g.str_opt("coordinate_system"))?
        .is_none_or(|c| c.eq_ignore_ascii_case("Relative"));

    let mut schedules = ScheduleSet::default();

    // Zones and which of them are conditioned or the return plenum.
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
    struct ZoneFrame {
        origin: Vec3,
        rotation_deg: f64,
    }
    let mut zones = Vec::new();
    let mut frames = Vec::new();
    for z in doc.objects("Zone") {
        let kind = if thermostat_zones
            .iter()
            .any(|t| t.eq_ignore_ascii_case(z.name))
        {
            ZoneKind::Conditioned
        } else if plenum_zone
            .as_deref()
            .is_some_and(|p| p.eq_ignore_ascii_case(z.name))
        {
            ZoneKind::ReturnPlenum
        } else {
            ZoneKind::Unconditioned
        };
        frames.push(ZoneFrame {
            origin: Vec3::new(
                z.num_or("x_origin", 0.0)?,
                z.num_or("y_origin", 0.0)?,
                z.num_or("z_origin", 0.0)?,
            ),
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
    let to_world = |zone: usize, p: Vec3| -> Vec3 {
        let local = if relative {
            p.rotate_north_axis(-frames[zone].rotation_deg)
                .plus(frames[zone].origin)
        } else {
            p
        };
        local.rotate_north_axis(north_axis_deg)
    };

    // Constructions, read on first use.
    let mut constructions: Vec<Construction> = Vec::new();
    let mut construction_names: Vec<String> = Vec::new();

    // Opaque surfaces.
    let mut surfaces = Vec::new();
    let mut surface_objs = Vec::new();
    let mut other_side_names = Vec::new();
    for s in doc.objects("BuildingSurface:Detailed") {
        let zone = zone_of(&zones, &s, "zone_name")?;
        let surface_type = match s.str("surface_type")?.to_ascii_lowercase().as_str() {
            "wall" => SurfaceType::Wall,
            "floor" => SurfaceType::Floor,
            "ceiling" => SurfaceType::Ceiling,
            "roof" => SurfaceType::Roof,
            other => {
                return Err(
                    s.field_error("surface_type", format!("unknown surface type \"{other}\""))
                );
            }
        };
        let construction = construction_of(doc, &s, &mut constructions, &mut construction_names)?;
        if !matches!(constructions[construction], Construction::Opaque(_)) {
            return Err(s.field_error(
                "construction_name",
                "an opaque surface needs an opaque construction",
            ));
        }
        let bc = s.str("outside_boundary_condition")?;
        let (boundary, other) = match bc.to_ascii_lowercase().as_str() {
            "outdoors" => (Boundary::Outdoors, None),
            "ground" => (Boundary::Ground, None),
            "adiabatic" => (Boundary::Adiabatic, None),
            "surface" => (
                Boundary::Adiabatic,
                Some(s.str("outside_boundary_condition_object")?.to_string()),
            ),
            other => {
                return Err(s.field_error(
                    "outside_boundary_condition",
                    format!("boundary condition \"{other}\" is not supported"),
                ));
            }
        };
        let n = s.array("vertices")?.len();
        if n < 3 {
            return Err(s.field_error("vertices", "a surface needs at least 3 vertices"));
        }
        let mut polygon = Vec::with_capacity(n);
        for i in 0..n {
            let p = Vec3::new(
                s.array_num("vertices", i, "vertex_x_coordinate")?,
                s.array_num("vertices", i, "vertex_y_coordinate")?,
                s.array_num("vertices", i, "vertex_z_coordinate")?,
            );
            polygon.push(to_world(zone, p));
        }
        let area_vec = geometry::area_vector(&polygon);
        let gross = area_vec.norm();
        if gross <= 0.0 {
            return Err(s.field_error("vertices", "the polygon has no area"));
        }
        let normal = area_vec.normalized();
        let (tilt_deg, azimuth_deg) = geometry::tilt_azimuth(normal);
        let sun_exposed = s
            .str_opt("sun_exposure")?
            .is_some_and(|v| v.eq_ignore_ascii_case("SunExposed"));
        let wind_exposed = s
            .str_opt("wind_exposure")?
            .is_some_and(|v| v.eq_ignore_ascii_case("WindExposed"));
        surfaces.push(Surface {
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
        });
        other_side_names.push(other);
        surface_objs.push(s);
    }
    for (i, other) in other_side_names.iter().enumerate() {
        if let Some(name) = other {
            let s = surface_objs[i];
            let j = surfaces
                .iter()
                .position(|t| t.name.eq_ignore_ascii_case(name))
                .ok_or_else(|| {
                    s.field_error(
                        "outside_boundary_condition_object",
                        format!("surface \"{name}\" does not exist"),
                    )
                })?;
            if j == i || surfaces[j].zone == surfaces[i].zone {
                return Err(s.field_error(
                    "outside_boundary_condition_object",
                    "must be a surface of another zone",
                ));
            }
            if (surfaces[j].gross_area_m2 - surfaces[i].gross_area_m2).abs()
                > 0.01 * surfaces[i].gross_area_m2
            {
                return Err(s.field_error(
                    "outside_boundary_condition_object",
                    format!("its area differs from that of \"{name}\""),
                ));
            }
            surfaces[i].boundary = Boundary::Surface(j);
        }
    }
    for (i, s) in surfaces.iter().enumerate() {
        if let Boundary::Surface(j) = s.boundary
            && surfaces[j].boundary != Boundary::Surface(i)
        {
            return Err(surface_objs[i].field_error(
                "outside_boundary_condition_object",
                format!(
                    "\"{}\" does not point back to this surface",
                    surfaces[j].name
                ),
            ));
        }
    }

    // Windows and glass doors.
    let mut windows = Vec::new();
    for w in doc.objects("FenestrationSurface:Detailed") {
        let st = w.str("surface_type")?;
        if !st.eq_ignore_ascii_case("Window") && !st.eq_ignore_ascii_case("GlassDoor") {
            return Err(w.field_error(
                "surface_type",
                format!("only Window and GlassDoor are supported, found \"{st}\""),
            ));
        }
        let parent_name = w.str("building_surface_name")?;
        let parent = surfaces
            .iter()
            .position(|s| s.name.eq_ignore_ascii_case(parent_name))
            .ok_or_else(|| {
                w.field_error(
                    "building_surface_name",
                    format!("surface \"{parent_name}\" does not exist"),
                )
            })?;
        if surfaces[parent].boundary != Boundary::Outdoors {
            return Err(w.field_error(
                "building_surface_name",
                "only windows in outdoor surfaces are supported",
            ));
        }
        let construction = construction_of(doc, &w, &mut constructions, &mut construction_names)?;
        if !matches!(constructions[construction], Construction::Glazing(_)) {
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
            polygon.push(to_world(zone, p));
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
            return Err(w.error(format!(
                "the windows of \"{parent_name}\" are larger than the surface"
            )));
        }
        let (tilt_deg, azimuth_deg) = geometry::tilt_azimuth(normal);
        let view_factor_to_ground = match w.raw("view_factor_to_ground") {
            Some(v) if v.is_number() => w.num("view_factor_to_ground")?,
            _ => (1.0 - tilt_deg.to_radians().cos()) / 2.0,
        };
        windows.push(Window {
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
        });
    }

    // Shading surfaces.
    let mut shades = Vec::new();
    for (ty, attached) in [
        ("Shading:Zone:Detailed", true),
        ("Shading:Building:Detailed", false),
        ("Shading:Site:Detailed", false),
    ] {
        for s in doc.objects(ty) {
            let n = s.array("vertices")?.len();
            let zone = if attached {
                let base = s.str("base_surface_name")?;
                let i = surfaces
                    .iter()
                    .position(|t| t.name.eq_ignore_ascii_case(base))
                    .ok_or_else(|| {
                        s.field_error(
                            "base_surface_name",
                            format!("surface \"{base}\" does not exist"),
                        )
                    })?;
                Some(surfaces[i].zone)
            } else {
                None
            };
            let mut polygon = Vec::with_capacity(n);
            for i in 0..n {
                let p = Vec3::new(
                    s.array_num("vertices", i, "vertex_x_coordinate")?,
                    s.array_num("vertices", i, "vertex_y_coordinate")?,
                    s.array_num("vertices", i, "vertex_z_coordinate")?,
                );
                polygon.push(match zone {
                    Some(z) => to_world(z, p),
                    None if ty == "Shading:Site:Detailed" => p,
                    None => p.rotate_north_axis(north_axis_deg),
                });
            }
            let transmittance = schedules.optional(doc, &s, "transmittance_schedule_name")?;
            shades.push(Shade {
                name: s.name.to_string(),
                polygon,
                transmittance,
            });
        }
    }

    // Zone floor areas and volumes from geometry where the Zone object leaves them out.
    let zone_objs: Vec<Obj> = doc.objects("Zone").collect();
    for (zi, z) in zones.iter_mut().enumerate() {
        let zo = zone_objs[zi];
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
                    .fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                        (lo.min(p.z), hi.max(p.z))
                    });
                hi - lo
            };
            z.volume_m3 = z.floor_area_m2 * height;
        }
        if z.floor_area_m2 <= 0.0 || z.volume_m3 <= 0.0 {
            return Err(zo.error(
                "has no floor area or volume (no floor surfaces and no floor_area/volume field)",
            ));
        }
    }

    // Internal gains and infiltration.
    let mut people = Vec::new();
    for p in doc.objects("People") {
        let zone = zone_of(&zones, &p, "zone_or_zonelist_or_space_or_spacelist_name")?;
        let area = zones[zone].floor_area_m2;
        let design_count = match p
            .str_opt("number_of_people_calculation_method")?
            .unwrap_or("People")
            .to_ascii_lowercase()
            .as_str()
        {
            "people" => p.num("number_of_people")?,
            "people/area" => p.num("people_per_floor_area")? * area,
            "area/person" => area / p.num("floor_area_per_person")?,
            other => {
                return Err(p.field_error(
                    "number_of_people_calculation_method",
                    format!("unknown method \"{other}\""),
                ));
            }
        };
        let clothing = match p
            .str_opt("clothing_insulation_calculation_method")?
            .unwrap_or("ClothingInsulationSchedule")
            .to_ascii_lowercase()
            .as_str()
        {
            "dynamicclothingmodelashrae55" => Clothing::DynamicAshrae55,
            "clothinginsulationschedule" => Clothing::Schedule(schedules.resolve(
                doc,
                &p,
                "clothing_insulation_schedule_name",
            )?),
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
        people.push(People {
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
        });
    }
    let per_area_or_person = |o: &Obj,
                              zone: usize,
                              method_field: &str,
                              level: (&str, &str),
                              per_area: &str,
                              per_person: &str|
     -> Result<f64, BuildingError> {
        let area = zones[zone].floor_area_m2;
        let method = o.str_opt(method_field)?.unwrap_or(level.0);
        if method.eq_ignore_ascii_case(level.0) {
            o.num(level.1)
        } else if method.eq_ignore_ascii_case("Watts/Area") {
            Ok(o.num(per_area)? * area)
        } else if method.eq_ignore_ascii_case("Watts/Person") {
            let occupants: f64 = people
                .iter()
                .filter(|p| p.zone == zone)
                .map(|p| p.design_count)
                .sum();
            Ok(o.num(per_person)? * occupants)
        } else {
            Err(o.field_error(method_field, format!("unknown method \"{method}\"")))
        }
    };
    let mut lights = Vec::new();
    for l in doc.objects("Lights") {
        let zone = zone_of(&zones, &l, "zone_or_zonelist_or_space_or_spacelist_name")?;
        lights.push(Lights {
            name: l.name.to_string(),
            zone,
            design_w: per_area_or_person(
                &l,
                zone,
                "design_level_calculation_method",
                ("LightingLevel", "lighting_level"),
                "watts_per_floor_area",
                "watts_per_person",
            )?,
            schedule: schedules.resolve(doc, &l, "schedule_name")?,
            fraction_radiant: l.num_or("fraction_radiant", 0.0)?,
            fraction_visible: l.num_or("fraction_visible", 0.0)?,
            fraction_return_air: l.num_or("return_air_fraction", 0.0)?,
        });
        let f = &lights[lights.len() - 1];
        if f.fraction_radiant + f.fraction_visible + f.fraction_return_air > 1.0 + 1e-9 {
            return Err(l.error("return-air, radiant and visible fractions add up to more than 1"));
        }
    }
    let mut equipment = Vec::new();
    for e in doc.objects("ElectricEquipment") {
        let zone = zone_of(&zones, &e, "zone_or_zonelist_or_space_or_spacelist_name")?;
        equipment.push(Equipment {
            name: e.name.to_string(),
            zone,
            design_w: per_area_or_person(
                &e,
                zone,
                "design_level_calculation_method",
                ("EquipmentLevel", "design_level"),
                "watts_per_floor_area",
                "watts_per_person",
            )?,
            schedule: schedules.resolve(doc, &e, "schedule_name")?,
            fraction_radiant: e.num_or("fraction_radiant", 0.0)?,
            fraction_latent: e.num_or("fraction_latent", 0.0)?,
            fraction_lost: e.num_or("fraction_lost", 0.0)?,
        });
        let f = &equipment[equipment.len() - 1];
        if f.fraction_radiant + f.fraction_latent + f.fraction_lost > 1.0 + 1e-9 {
            return Err(e.error("latent, radiant and lost fractions add up to more than 1"));
        }
    }
    let mut infiltration = Vec::new();
    for i in doc.objects("ZoneInfiltration:DesignFlowRate") {
        let zone = zone_of(&zones, &i, "zone_or_zonelist_or_space_or_spacelist_name")?;
        let method = i
            .str_opt("design_flow_rate_calculation_method")?
            .unwrap_or("Flow/Zone");
        let exterior_area: f64 = surfaces
            .iter()
            .filter(|s| s.zone == zone && s.boundary == Boundary::Outdoors)
            .map(|s| s.gross_area_m2)
            .sum();
        let flow = match method.to_ascii_lowercase().as_str() {
            "flow/zone" => i.num("design_flow_rate")?,
            "flow/area" => i.num("flow_rate_per_floor_area")? * zones[zone].floor_area_m2,
            "flow/exteriorarea" => i.num("flow_rate_per_exterior_surface_area")? * exterior_area,
            "flow/exteriorwallarea" => {
                let walls: f64 = surfaces
                    .iter()
                    .filter(|s| {
                        s.zone == zone
                            && s.boundary == Boundary::Outdoors
                            && s.surface_type == SurfaceType::Wall
                    })
                    .map(|s| s.gross_area_m2)
                    .sum();
                i.num("flow_rate_per_exterior_surface_area")? * walls
            }
            "airchanges/hour" => i.num("air_changes_per_hour")? * zones[zone].volume_m3 / 3600.0,
            other => {
                return Err(i.field_error(
                    "design_flow_rate_calculation_method",
                    format!("unknown method \"{other}\""),
                ));
            }
        };
        infiltration.push(Infiltration {
            name: i.name.to_string(),
            zone,
            design_flow_m3_s: flow,
            schedule: schedules.resolve(doc, &i, "schedule_name")?,
            coefficients: [
                i.num_or("constant_term_coefficient", 1.0)?,
                i.num_or("temperature_term_coefficient", 0.0)?,
                i.num_or("velocity_term_coefficient", 0.0)?,
                i.num_or("velocity_squared_term_coefficient", 0.0)?,
            ],
        });
    }

    // Ground temperatures and reflectance.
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
    let mut ground_temperature_c = [18.0; 12];
    if let Some(g) = doc.single("Site:GroundTemperature:BuildingSurface") {
        for (m, month) in MONTHS.iter().enumerate() {
            ground_temperature_c[m] = g.num_or(&format!("{month}_ground_temperature"), 18.0)?;
        }
    }
    let mut ground_reflectance = [0.2; 12];
    if let Some(g) = doc.single("Site:GroundReflectance") {
        for (m, month) in MONTHS.iter().enumerate() {
            ground_reflectance[m] = g.num_or(&format!("{month}_ground_reflectance"), 0.2)?;
        }
    }

    let conditioned: Vec<usize> = zones
        .iter()
        .enumerate()
        .filter(|(_, z)| z.kind == ZoneKind::Conditioned)
        .map(|(i, _)| i)
        .collect();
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
        constructions,
        construction_names,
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

fn zone_of(zones: &[Zone], obj: &Obj, field: &str) -> Result<usize, BuildingError> {
    let name = obj.str(field)?;
    zones
        .iter()
        .position(|z| z.name.eq_ignore_ascii_case(name))
        .ok_or_else(|| obj.field_error(field, format!("zone \"{name}\" does not exist")))
}

fn construction_of(
    doc: &Document,
    obj: &Obj,
    constructions: &mut Vec<Construction>,
    names: &mut Vec<String>,
) -> Result<usize, BuildingError> {
    let name = obj.str("construction_name")?;
    if let Some(i) = names.iter().position(|n| n.eq_ignore_ascii_case(name)) {
        return Ok(i);
    }
    let c = read_construction(doc, name).map_err(|e| match e {
        BuildingError::Model { message, .. } => obj.field_error("construction_name", message),
        other => other,
    })?;
    constructions.push(c);
    names.push(name.to_string());
    Ok(constructions.len() - 1)
}

fn check_object_types(doc: &Document) -> Result<(), BuildingError> {
    // Reject what the model cannot represent rather than simulating a different building.
    let unknown: Vec<&str> = doc
        .object_types()
        .filter(|t| !KNOWN_TYPES.iter().any(|k| k.eq_ignore_ascii_case(t)))
        .collect();
    if unknown.is_empty() {
        Ok(())
    } else {
        Err(doc.model_error(format!(
            "object types the embedded model does not represent: {}",
            unknown.join(", ")
        )))
    }
}

fn find_required<'a>(
    doc: &'a Document,
    referrer: &Obj,
    field: &str,
    types: &[&'a str],
) -> Result<Obj<'a>, BuildingError> {
    let name = referrer.str(field)?;
    types.iter().find_map(|t| doc.find(t, name)).ok_or_else(|| {
        referrer.field_error(
            field,
            format!("\"{name}\" is not a {} in the file", types.join(" or ")),
        )
    })
}

fn read_curve(doc: &Document, referrer: &Obj, field: &str) -> Result<Curve, BuildingError> {
    let c = find_required(
        doc,
        referrer,
        field,
        &["Curve:Biquadratic", "Curve:Cubic", "Curve:Quadratic"],
    )?;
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
            c: [
                c.num("coefficient1_constant")?,
                c.num_or("coefficient2_x", 0.0)?,
                c.num_or("coefficient3_x_2", 0.0)?,
            ],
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
    Ok(ElectricCoil {
        name: c.name.to_string(),
        capacity_w,
        efficiency,
    })
}

fn read_dx(doc: &Document, c: &Obj, schedules: &mut ScheduleSet) -> Result<DxCoil, BuildingError> {
    let evaporative = c
        .str_opt("condenser_type")?
        .is_some_and(|t| t.eq_ignore_ascii_case("EvaporativelyCooled"));
    let pump = |field: &str, capacity: f64| -> Result<f64, BuildingError> {
        // Blank: no pump power (EnergyPlus's default 0); `Autosize`: 0.004266 W per W of capacity.
        Ok(match c.raw(field) {
            _ if !evaporative => 0.0,
            None => 0.0,
            Some(_) => c.sized_opt(field)?.unwrap_or(0.004266 * capacity),
        })
    };
    let (high, low) = if c.object_type == "Coil:Cooling:DX:TwoSpeed" {
        let cap = c.sized("high_speed_gross_rated_total_cooling_capacity")?;
        let high = DxSpeed {
            capacity_w: cap,
            sensible_heat_ratio: c.sized("high_speed_rated_sensible_heat_ratio")?,
            cop: c.num_or("high_speed_gross_rated_cooling_cop", 3.0)?,
            air_flow_m3_s: c.sized("high_speed_rated_air_flow_rate")?,
            capacity_ft: read_curve(
                doc,
                c,
                "total_cooling_capacity_function_of_temperature_curve_name",
            )?,
            eir_ft: read_curve(
                doc,
                c,
                "energy_input_ratio_function_of_temperature_curve_name",
            )?,
            evaporative_effectiveness: c
                .num_or("high_speed_evaporative_condenser_effectiveness", 0.9)?,
            pump_w: pump(
                "high_speed_evaporative_condenser_pump_rated_power_consumption",
                cap,
            )?,
        };
        let lcap = c.sized("low_speed_gross_rated_total_cooling_capacity")?;
        let low = DxSpeed {
            capacity_w: lcap,
            sensible_heat_ratio: c.sized("low_speed_gross_rated_sensible_heat_ratio")?,
            cop: c.num_or("low_speed_gross_rated_cooling_cop", 3.0)?,
            air_flow_m3_s: c.sized("low_speed_rated_air_flow_rate")?,
            capacity_ft: read_curve(
                doc,
                c,
                "low_speed_total_cooling_capacity_function_of_temperature_curve_name",
            )?,
            eir_ft: read_curve(
                doc,
                c,
                "low_speed_energy_input_ratio_function_of_temperature_curve_name",
            )?,
            evaporative_effectiveness: c
                .num_or("low_speed_evaporative_condenser_effectiveness", 0.9)?,
            pump_w: pump(
                "low_speed_evaporative_condenser_pump_rated_power_consumption",
                lcap,
            )?,
        };
        (high, Some(low))
    } else {
        let cap = c.sized("gross_rated_total_cooling_capacity")?;
        let high = DxSpeed {
            capacity_w: cap,
            sensible_heat_ratio: c.sized("gross_rated_sensible_heat_ratio")?,
            cop: c.num_or("gross_rated_cooling_cop", 3.0)?,
            air_flow_m3_s: c.sized("rated_air_flow_rate")?,
            capacity_ft: read_curve(
                doc,
                c,
                "total_cooling_capacity_function_of_temperature_curve_name",
            )?,
            eir_ft: read_curve(
                doc,
                c,
                "energy_input_ratio_function_of_temperature_curve_name",
            )?,
            evaporative_effectiveness: c.num_or("evaporative_condenser_effectiveness", 0.9)?,
            pump_w: pump("evaporative_condenser_pump_rated_power_consumption", cap)?,
        };
        (high, None)
    };
    for s in std::iter::once(&high).chain(low.as_ref()) {
        if s.capacity_w <= 0.0
            || s.cop <= 0.0
            || s.air_flow_m3_s <= 0.0
            || !(0.5..=1.0).contains(&s.sensible_heat_ratio)
        {
            return Err(c.error("rated capacity, COP and air flow must be positive and the sensible heat ratio within 0.5–1"));
        }
    }
    Ok(DxCoil {
        name: c.name.to_string(),
        high,
        low,
        capacity_fff: read_curve(
            doc,
            c,
            "total_cooling_capacity_function_of_flow_fraction_curve_name",
        )?,
        eir_fff: read_curve(
            doc,
            c,
            "energy_input_ratio_function_of_flow_fraction_curve_name",
        )?,
        part_load: read_curve(doc, c, "part_load_fraction_correlation_curve_name")?,
        evaporative_condenser: evaporative,
        basin_heater_w_per_k: if evaporative {
            c.num_or("basin_heater_capacity", 0.0)?
        } else {
            0.0
        },
        basin_heater_setpoint_c: c.num_or("basin_heater_setpoint_temperature", 2.0)?,
        basin_heater_schedule: schedules.optional(
            doc,
            c,
            "basin_heater_operating_schedule_name",
        )?,
        availability: schedules.optional(doc, c, "availability_schedule_name")?,
    })
}

fn read_air_loop(
    doc: &Document,
    zones: &[Zone],
    conditioned: &[usize],
    schedules: &mut ScheduleSet,
) -> Result<AirLoop, BuildingError> {
    let mut loops = doc.objects("AirLoopHVAC");
    let air = loops.next().ok_or_else(|| {
        doc.model_error("no AirLoopHVAC: the embedded model needs the central VAV system")
    })?;
    if loops.next().is_some() {
        return Err(doc.model_error("more than one AirLoopHVAC is not supported"));
    }
    let design_supply_flow_m3_s = air.sized("design_supply_air_flow_rate")?;

    // Supply-side components from the main branch.
    let branch_list = find_required(doc, &air, "branch_list_name", &["BranchList"])?;
    if branch_list.array("branches")?.len() != 1 {
        return Err(branch_list.field_error("branches", "exactly one (main) branch is supported"));
    }
    let branch_name = branch_list.array_str("branches", 0, "branch_name")?;
    let branch = doc.find("Branch", branch_name).ok_or_else(|| {
        branch_list.field_error(
            "branches",
            format!("branch \"{branch_name}\" does not exist"),
        )
    })?;
    let (mut fan, mut cooling_coil, mut heating_coil, mut outdoor_air) = (None, None, None, None);
    for i in 0..branch.array("components")?.len() {
        let ty = branch.array_str("components", i, "component_object_type")?;
        let name = branch.array_str("components", i, "component_name")?;
        let missing = || {
            branch.field_error(
                &format!("components[{i}]"),
                format!("{ty} \"{name}\" does not exist"),
            )
        };
        match ty {
            "Fan:VariableVolume" => {
                let f = doc.find(ty, name).ok_or_else(missing)?;
                let method = f
                    .str_opt("fan_power_minimum_flow_rate_input_method")?
                    .unwrap_or("Fraction");
                let max_flow = f.sized("maximum_flow_rate")?;
                let min_fraction = if method.eq_ignore_ascii_case("Fraction") {
                    f.num_or("fan_power_minimum_flow_fraction", 0.25)?
                } else {
                    f.num_or("fan_power_minimum_air_flow_rate", 0.0)? / max_flow
                };
                fan = Some(Fan {
                    name: name.to_string(),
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
                    availability: schedules.optional(doc, &f, "availability_schedule_name")?,
                });
            }
            "CoilSystem:Cooling:DX" => {
                let s = doc.find(ty, name).ok_or_else(missing)?;
                let coil = find_required(
                    doc,
                    &s,
                    "cooling_coil_name",
                    &["Coil:Cooling:DX:TwoSpeed", "Coil:Cooling:DX:SingleSpeed"],
                )?;
                cooling_coil = Some(read_dx(doc, &coil, schedules)?);
            }
            "Coil:Heating:Electric" => {
                heating_coil = Some(read_electric_coil(
                    &doc.find(ty, name).ok_or_else(missing)?,
                )?)
            }
            "AirLoopHVAC:OutdoorAirSystem" => {
                let oas = doc.find(ty, name).ok_or_else(missing)?;
                let list = find_required(
                    doc,
                    &oas,
                    "controller_list_name",
                    &["AirLoopHVAC:ControllerList"],
                )?;
                let ctrl =
                    find_required(doc, &list, "controller_1_name", &["Controller:OutdoorAir"])?;
                let economizer = match ctrl
                    .str_opt("economizer_control_type")?
                    .unwrap_or("NoEconomizer")
                    .to_ascii_lowercase()
                    .as_str()
                {
                    "noeconomizer" => None,
                    "fixeddrybulb" => {
                        if let Some(a) = ctrl.str_opt("economizer_control_action_type")?
                            && !a.eq_ignore_ascii_case("ModulateFlow")
                        {
                            return Err(ctrl.field_error(
                                "economizer_control_action_type",
                                format!("only ModulateFlow is supported, found \"{a}\""),
                            ));
                        }
                        Some((
                            ctrl.num_or("economizer_maximum_limit_dry_bulb_temperature", 100.0)?,
                            ctrl.num_or("economizer_minimum_limit_dry_bulb_temperature", -100.0)?,
                        ))
                    }
                    other => return Err(ctrl.field_error(
                        "economizer_control_type",
                        format!(
                            "economiser \"{other}\" is not supported (FixedDryBulb or NoEconomizer)"
                        ),
                    )),
                };
                let proportional_minimum = match ctrl
                    .str_opt("minimum_limit_type")?
                    .unwrap_or("ProportionalMinimum")
                    .to_ascii_lowercase()
                    .as_str()
                {
                    "proportionalminimum" => true,
                    "fixedminimum" => false,
                    other => {
                        return Err(ctrl.field_error(
                            "minimum_limit_type",
                            format!("unknown type \"{other}\""),
                        ));
                    }
                };
                outdoor_air = Some(OutdoorAir {
                    min_flow_m3_s: ctrl.sized("minimum_outdoor_air_flow_rate")?,
                    max_flow_m3_s: ctrl.sized("maximum_outdoor_air_flow_rate")?,
                    min_schedule: schedules.optional(
                        doc,
                        &ctrl,
                        "minimum_outdoor_air_schedule_name",
                    )?,
                    proportional_minimum,
                    economizer,
                });
            }
            other => {
                return Err(branch.field_error(
                    &format!("components[{i}]"),
                    format!("component type \"{other}\" is not supported"),
                ));
            }
        }
    }
    let mut fan = fan.ok_or_else(|| branch.error("the main branch has no Fan:VariableVolume"))?;
    if let Some(m) = air.str_opt("availability_manager_list_name")?
        && let Some(list) = doc.find("AvailabilityManagerAssignmentList", m)
    {
        let n = list.array("managers")?.len();
        for i in 0..n {
            let ty = list.array_str("managers", i, "availability_manager_object_type")?;
            let name = list.array_str("managers", i, "availability_manager_name")?;
            if !ty.eq_ignore_ascii_case("AvailabilityManager:Scheduled") {
                return Err(list.field_error(
                    &format!("managers[{i}]"),
                    format!("availability manager \"{ty}\" is not supported"),
                ));
            }
            let am = doc.find(ty, name).ok_or_else(|| {
                list.field_error(
                    &format!("managers[{i}]"),
                    format!("\"{name}\" does not exist"),
                )
            })?;
            // The scheduled manager switches the whole loop; the fan stops with it.
            fan.availability = Some(schedules.resolve(doc, &am, "schedule_name")?);
        }
    }

    let supply_setpoint = if let Some(w) = doc.single("SetpointManager:Warmest") {
        if let Some(s) = w.str_opt("strategy")?
            && !s.eq_ignore_ascii_case("MaximumTemperature")
        {
            return Err(w.field_error(
                "strategy",
                format!("only MaximumTemperature is supported, found \"{s}\""),
            ));
        }
        SupplySetpoint::Warmest {
            min_c: w.num_or("minimum_setpoint_temperature", 12.0)?,
            max_c: w.num_or("maximum_setpoint_temperature", 18.0)?,
        }
    } else if let Some(s) = doc.single("SetpointManager:Scheduled") {
        SupplySetpoint::Scheduled(schedules.resolve(doc, &s, "schedule_name")?)
    } else {
        return Err(doc.model_error("no supply-air temperature setpoint manager (SetpointManager:Warmest or SetpointManager:Scheduled)"));
    };

    // Terminals of the conditioned zones.
    let mut terminals = Vec::with_capacity(conditioned.len());
    for &z in conditioned {
        let zname = &zones[z].name;
        let conn = doc
            .objects("ZoneHVAC:EquipmentConnections")
            .find(|c| {
                c.str("zone_name")
                    .is_ok_and(|n| n.eq_ignore_ascii_case(zname))
            })
            .ok_or_else(|| {
                doc.model_error(format!(
                    "conditioned zone \"{zname}\" has no ZoneHVAC:EquipmentConnections"
                ))
            })?;
        let list = find_required(
            doc,
            &conn,
            "zone_conditioning_equipment_list_name",
            &["ZoneHVAC:EquipmentList"],
        )?;
        if list.array("equipment")?.len() != 1 {
            return Err(list.field_error(
                "equipment",
                "exactly one piece of equipment (the air distribution unit) is supported",
            ));
        }
        let ty = list.array_str("equipment", 0, "zone_equipment_object_type")?;
        let name = list.array_str("equipment", 0, "zone_equipment_name")?;
        if !ty.eq_ignore_ascii_case("ZoneHVAC:AirDistributionUnit") {
            return Err(list.field_error(
                "equipment[0]",
                format!("equipment type \"{ty}\" is not supported"),
            ));
        }
        let adu = doc.find(ty, name).ok_or_else(|| {
            list.field_error("equipment[0]", format!("\"{name}\" does not exist"))
        })?;
        let tty = adu.str("air_terminal_object_type")?;
        if !tty.eq_ignore_ascii_case("AirTerminal:SingleDuct:VAV:Reheat") {
            return Err(adu.field_error(
                "air_terminal_object_type",
                format!("terminal type \"{tty}\" is not supported"),
            ));
        }
        let t = find_required(
            doc,
            &adu,
            "air_terminal_name",
            &["AirTerminal:SingleDuct:VAV:Reheat"],
        )?;
        let method = t
            .str_opt("zone_minimum_air_flow_input_method")?
            .unwrap_or("Constant");
        let max_flow_m3_s = t.sized("maximum_air_flow_rate")?;
        let min_flow_fraction = match method.to_ascii_lowercase().as_str() {
            "constant" => t.sized("constant_minimum_air_flow_fraction")?,
            "fixedflowrate" => t.sized("fixed_minimum_air_flow_rate")? / max_flow_m3_s,
            other => {
                return Err(t.field_error(
                    "zone_minimum_air_flow_input_method",
                    format!("method \"{other}\" is not supported"),
                ));
            }
        };
        let rty = t.str("reheat_coil_object_type")?;
        if !rty.eq_ignore_ascii_case("Coil:Heating:Electric") {
            return Err(t.field_error(
                "reheat_coil_object_type",
                format!("reheat coil \"{rty}\" is not supported (Coil:Heating:Electric)"),
            ));
        }
        let reheat = read_electric_coil(&find_required(
            doc,
            &t,
            "reheat_coil_name",
            &["Coil:Heating:Electric"],
        )?)?;
        let outdoor_air = match t.str_opt("design_specification_outdoor_air_object_name")? {
            None => None,
            Some(_) => {
                let o = find_required(
                    doc,
                    &t,
                    "design_specification_outdoor_air_object_name",
                    &["DesignSpecification:OutdoorAir"],
                )?;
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
                        return Err(o.field_error(
                            "outdoor_air_method",
                            format!("method \"{other}\" is not supported"),
                        ));
                    }
                };
                Some(OutdoorAirSpec {
                    per_person_m3_s: pp,
                    per_area_m3_s_m2: pa,
                    per_zone_m3_s: pz,
                    sum,
                    schedule: schedules.optional(doc, &o, "outdoor_air_schedule_name")?,
                })
            }
        };
        if max_flow_m3_s <= 0.0 || !(0.0..=1.0).contains(&min_flow_fraction) {
            return Err(
                t.error("maximum flow must be positive and the minimum flow fraction within 0–1")
            );
        }
        terminals.push(Terminal {
            name: t.name.to_string(),
            zone: z,
            max_flow_m3_s,
            min_flow_fraction,
            reheat,
            outdoor_air,
            availability: schedules.optional(doc, &t, "availability_schedule_name")?,
        });
    }
    let return_plenum = zones.iter().position(|z| z.kind == ZoneKind::ReturnPlenum);
    Ok(AirLoop {
        name: air.name.to_string(),
        design_supply_flow_m3_s,
        fan,
        cooling_coil,
        heating_coil,
        outdoor_air,
        supply_setpoint,
        terminals,
        return_plenum,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_building_has_five_controlled_zones_and_a_plenum() {
        let b = Building::builtin().unwrap();
        assert_eq!(
            b.conditioned_names(),
            ["SPACE1-1", "SPACE2-1", "SPACE3-1", "SPACE4-1", "SPACE5-1"]
        );
        let plenum = b.air_loop.return_plenum.unwrap();
        assert_eq!(b.zones[plenum].name, "PLENUM-1");
        // Floor areas as EnergyPlus reports them (Zone Information, eplusout.eio).
        let areas: Vec<f64> = b
            .conditioned
            .iter()
            .map(|&z| b.zones[z].floor_area_m2)
            .collect();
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
        assert_eq!(
            s("SB12").boundary,
            Boundary::Surface(b.surfaces.iter().position(|t| t.name == "SB21").unwrap())
        );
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
        assert_eq!(
            a.supply_setpoint,
            SupplySetpoint::Warmest {
                min_c: 12.0,
                max_c: 18.0
            }
        );
        let oa = a.outdoor_air.as_ref().unwrap();
        assert!((oa.min_flow_m3_s - 0.48095).abs() < 1e-9);
        assert_eq!(oa.economizer, Some((19.0, 4.0)));
        let dx = a.cooling_coil.as_ref().unwrap();
        assert!((dx.high.capacity_w - 60839.98214).abs() < 1e-6);
        assert!(dx.low.is_some() && dx.evaporative_condenser);
        // Without the sizing file the autosized fields are errors that name the field.
        let e = Building::from_text("a.epJSON", BUILTIN_BUILDING, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a.epJSON") && e.contains("autosized") && e.contains("`"),
            "{e}"
        );
    }

    #[test]
    fn unknown_objects_and_bad_references_are_errors() {
        let mut v: serde_json::Value = serde_json::from_str(BUILTIN_BUILDING).unwrap();
        v["ZoneMixing"] = serde_json::json!({"M": {}});
        let e = Building::from_text(
            "m.epJSON",
            &v.to_string(),
            Some((BUILTIN_SIZING_NAME, BUILTIN_SIZING)),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("ZoneMixing"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(BUILTIN_BUILDING).unwrap();
        v["BuildingSurface:Detailed"]["FRONT-1"]["construction_name"] =
            serde_json::json!("NO-SUCH");
        let e = Building::from_text(
            "m.epJSON",
            &v.to_string(),
            Some((BUILTIN_SIZING_NAME, BUILTIN_SIZING)),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("FRONT-1") && e.contains("construction_name") && e.contains("NO-SUCH"),
            "{e}"
        );
    }

    #[test]
    fn wind_profile_matches_energyplus() {
        // EnergyPlus: FRONT-1 (centroid 1.2 m, City terrain) sees 0.2227 × the station wind speed.
        let t = Terrain {
            exponent: 0.33,
            boundary_layer_m: 460.0,
        };
        assert!((t.wind_at(1.0, 1.2) - 0.2227).abs() < 5e-4);
    }
}
