//! The resistance–capacitance network: zone air nodes, inside surface faces, a radiant star node
//! per zone, and the mass nodes of the constructions.
//!
//! # Topology
//! - Each zone has an **air node** (capacity ρ·c_p·V) and a massless **radiant star node** that
//!   exchanges long-wave radiation with every inside face of the zone (Walton's mean-radiant-
//!   temperature network, h_r = 4σT³ linearised at 20 °C; see `star_conductances`). The star
//!   replaces EnergyPlus's surface-to-surface exchange (ScriptF with approximate view factors).
//! - Each inside surface (walls, floors, ceilings, windows) is a massless **face** node, coupled to
//!   the air by convection (EnergyPlus's "Simple" interior coefficients, whose value depends on
//!   orientation and on the sign of the surface–air difference), to the star, and to what lies
//!   behind it: the first mass node of its construction, or directly the outdoor air (windows and
//!   massless constructions), the ground, or another zone's face (massless partitions).
//! - Opaque constructions with mass become **chains** of mass nodes (one per massive sublayer, see
//!   `constructions::discretise`). Exterior chains end in a massless outer surface with the
//!   `SimpleCombined` film (which includes sky and ground long-wave) and absorbed solar; ground
//!   chains end on the ground temperature; interior partitions join faces of two zones.
//! - Surfaces of one zone with the same construction and boundary are kept separate: they differ in
//!   orientation (solar), and the cost is small.
//!
//! # Integration (per sub-step; 4 per 15-minute step by default)
//! 1. Faces and the star are algebraic: given the mass-node temperatures at the start of the
//!    sub-step, each face temperature is an affine function of the zone air and star temperatures;
//!    the star is eliminated too, leaving each zone's air balance as one linear equation
//!    `A·T_air = R + Q_hvac` — solved implicitly, so the stiff air node (time constant ~1 min at full
//!    airflow) is unconditionally stable, and the thermostat can be solved exactly (see `hvac`).
//! 2. Mass nodes step explicitly with the fluxes found in 1. Every sub-step is checked at build time
//!    to be shorter than the smallest mass-node time constant.
//! 3. A massless partition between two zones (the ceilings under the plenum) carries the flux its
//!    first-solved side computes into the other side as a source, so energy is conserved exactly;
//!    that side's face sees the lag of one sub-step (a contraction, checked at build time).
//!
//! Every flux is applied with the same value on both sides, so the energy balance closes to rounding.

use super::building::{Boundary, Building, Surface, SurfaceType, Window, ZoneKind};
use super::constructions::{Construction, Opaque, Roughness};
use super::epjson::BuildingError;

/// Linearised interior long-wave coefficient per unit emissivity, 4σT³ at 20 °C (W/m²K).
pub const H_RADIATIVE: f64 = 4.0 * 5.670374419e-8 * 293.15 * 293.15 * 293.15;

/// EnergyPlus "Simple" interior convection class of a face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConvClass {
    Vertical,
    /// Horizontal (|cos tilt| ≥ 0.9239) or tilted, with the surface's cos(tilt).
    Inclined {
        cos_tilt: f64,
        horizontal: bool,
    },
}

impl ConvClass {
    fn of(cos_tilt: f64) -> Self {
        let a = cos_tilt.abs();
        if a >= 0.9239 {
            Self::Inclined { cos_tilt, horizontal: true }
        } else if a > 0.3827 {
            Self::Inclined { cos_tilt, horizontal: false }
        } else {
            Self::Vertical
        }
    }

    /// h_c (W/m²K) for surface minus air temperature `dt`, as EnergyPlus's
    /// `CalcASHRAESimpleIntConvCoeff`: enhanced when heat flows upwards (a floor warmer than the
    /// air, a ceiling colder), reduced when it flows downwards. `cos_tilt` is of the outward normal,
    /// so the room-side normal is its opposite.
    pub fn coefficient(self, dt: f64) -> f64 {
        match self {
            Self::Vertical => 3.076,
            Self::Inclined { cos_tilt, horizontal } => {
                let p = -dt * cos_tilt;
                match (horizontal, p < 0.0, p > 0.0) {
                    (true, true, _) => 0.948,
                    (true, _, true) => 4.040,
                    (false, true, _) => 2.281,
                    (false, _, true) => 3.870,
                    _ => 3.076,
                }
            }
        }
    }
}

/// What lies behind an inside face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Behind {
    /// The last mass node of a chain.
    Node(usize),
    /// Outdoor air through a massless layer (window or massless construction) and the exterior film
    /// of exterior surface `exterior`.
    Outdoor {
        exterior: usize,
    },
    Ground,
    /// A massless partition to another zone's face, solved first.
    Primary {
        other: usize,
    },
    /// The other side of a `Primary` face: receives its flux as a source.
    Secondary {
        other: usize,
    },
    Adiabatic,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    pub name: String,
    pub zone: usize,
    pub area: f64,
    pub emissivity: f64,
    /// Long-wave conductance to the zone's star node (W/K), see `star_conductances`.
    pub g_rad: f64,
    /// Outward normal of the surface (world frame), for grouping coplanar faces.
    pub normal: super::geometry::Vec3,
    pub conv: ConvClass,
    pub behind: Behind,
    /// Conductance to what lies behind, films excluded (W/K).
    pub k: f64,
    /// Inside short-wave absorptance (interior solar and visible light).
    pub solar_absorptance: f64,
    /// Index into `Building::windows` when the face is a window.
    pub window: Option<usize>,
    pub is_floor: bool,
}

/// An outdoor-facing element (opaque surface or window) with its exterior film.
#[derive(Debug, Clone, PartialEq)]
pub struct Exterior {
    pub name: String,
    pub area: f64,
    pub roughness: Roughness,
    pub height_m: f64,
    pub wind_exposed: bool,
    pub sun_exposed: bool,
    /// Outside solar absorptance (opaque) — windows handle their own optics.
    pub solar_absorptance: f64,
    pub tilt_deg: f64,
    pub azimuth_deg: f64,
    /// Building surface index (opaque) or window index.
    pub surface: Option<usize>,
    pub window: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outer {
    Exterior { exterior: usize, g: f64 },
    Ground { g: f64 },
    Face { face: usize, g: f64 },
    Adiabatic,
}

/// A construction instance with mass: nodes `first .. first + len`, outside → inside.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    pub first: usize,
    pub len: usize,
    /// Conductances between consecutive nodes start here in `Network::g_internal` (len − 1 values).
    pub g_offset: usize,
    pub inner_face: usize,
    pub g_inner: f64,
    pub outer: Outer,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ZoneAir {
    pub name: String,
    pub kind: ZoneKind,
    pub volume_m3: f64,
    pub floor_area_m2: f64,
    pub faces: std::ops::Range<usize>,
}

/// The static network.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    pub zones: Vec<ZoneAir>,
    pub faces: Vec<Face>,
    pub exteriors: Vec<Exterior>,
    pub chains: Vec<Chain>,
    pub node_capacity: Vec<f64>,
    pub g_internal: Vec<f64>,
    /// Zones in the order they are solved in a sub-step: conditioned (in `Building::conditioned`
    /// order), then the return plenum, then any others.
    pub solve_order: Vec<usize>,
    /// Hot-path copies: each face's A·ε·h_r, the primary face feeding it (`usize::MAX` if none),
    /// and the massless faces open to the outdoors (with their exterior) or the ground.
    face_g: Vec<f64>,
    face_fed_by: Vec<usize>,
    outdoor_faces: Vec<(usize, usize)>,
    ground_faces: Vec<usize>,
    inv_capacity: Vec<f64>,
    /// The chains flattened for the mass step: internal links (node, node, conductance), and the
    /// ends — inner (node, face), exterior (node, exterior, conductance), ground (node,
    /// conductance), partition outer side (node, face).
    links: Vec<(usize, usize, f64)>,
    inner_ends: Vec<(usize, usize)>,
    exterior_ends: Vec<(usize, usize, f64)>,
    ground_ends: Vec<(usize, f64)>,
    face_ends: Vec<(usize, usize)>,
}

/// Per-face and per-zone scratch of one sub-step (allocated once).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scratch {
    /// Temperature behind each face and conductance to it (W/K), for this sub-step.
    pub behind_t: Vec<f64>,
    pub behind_k: Vec<f64>,
    /// Convective conductance h_c·A (W/K) this sub-step.
    pub hc: Vec<f64>,
    /// Face affine coefficients: T_face = e + α·T_air + β·T_star.
    pub e: Vec<f64>,
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
    /// Flux from each face into what lies behind it (W), this sub-step.
    pub q_behind: Vec<f64>,
    /// Per zone: star coefficients T_star = s0 + s1·T_air.
    pub s0: Vec<f64>,
    pub s1: Vec<f64>,
}

/// The affine air balance of one zone: `a·T = r + Q_hvac` (W), without HVAC.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AirBalance {
    pub a: f64,
    pub r: f64,
}

/// Inputs that stay constant over a control step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepInputs {
    pub outdoor_c: f64,
    pub ground_c: f64,
    /// Exterior film conductance A·h_o (W/K) and absorbed outer solar (W) per exterior element.
    pub film: Vec<f64>,
    pub outer_solar: Vec<f64>,
    /// Short-wave and long-wave sources on each face (W).
    pub face_source: Vec<f64>,
    /// Per zone: source on the star (W), convective gains on the air (W), infiltration
    /// conductance (W/K).
    pub star_source: Vec<f64>,
    pub convective: Vec<f64>,
    pub infiltration: Vec<f64>,
}

/// The dynamic thermal state.
#[derive(Debug, Clone, PartialEq)]
pub struct Thermal {
    pub air: Vec<f64>,
    pub star: Vec<f64>,
    pub face: Vec<f64>,
    pub node: Vec<f64>,
}

impl Network {
    pub fn build(b: &Building) -> Result<Self, BuildingError> {
        let mut a = Assembly::default();
        // Faces grouped by zone: for each zone, its opaque surfaces then its windows.
        let mut face_of_surface = vec![usize::MAX; b.surfaces.len()];
        let mut zones = Vec::with_capacity(b.zones.len());
        for (zi, z) in b.zones.iter().enumerate() {
            if z.multiplier != 1.0 {
                return Err(model_error(b, format!("zone \"{}\": zone multipliers are not supported", z.name)));
            }
            zones.push(a.add_zone(b, zi, &mut face_of_surface));
        }
        let solve_order = solve_order(b, &zones);
        a.connect_surfaces(b, &face_of_surface, &solve_order)?;
        Ok(a.finish(zones, solve_order))
    }
}

fn model_error(b: &Building, message: String) -> BuildingError {
    BuildingError::Model { file: b.file.clone(), message }
}

/// Zones in the order a sub-step solves them: conditioned, the plenum, then the rest.
fn solve_order(b: &Building, zones: &[ZoneAir]) -> Vec<usize> {
    let mut solve_order: Vec<usize> = b.conditioned.clone();
    for kind in [ZoneKind::ReturnPlenum, ZoneKind::Unconditioned] {
        solve_order.extend(zones.iter().enumerate().filter(|(_, z)| z.kind == kind).map(|(i, _)| i));
    }
    solve_order
}

/// Star conductances of one zone's faces that reproduce the grey-body exchange of the zone
/// (Walton's MRT network): the surface resistance (1 − ε)/(A·ε) in series with a space
/// resistance that lets each face see the rest of the enclosure in proportion to area — except
/// the faces coplanar with it, which it cannot see (as EnergyPlus's approximate view factors).
fn star_conductances(faces: &mut [Face]) {
    let total_area: f64 = faces.iter().map(|f| f.area).sum();
    for i in 0..faces.len() {
        let coplanar: f64 = faces.iter().filter(|f| f.normal.dot(faces[i].normal) > 0.985).map(|f| f.area).sum();
        let (a, e) = (faces[i].area, faces[i].emissivity.clamp(0.01, 1.0));
        let space = (1.0 - coplanar / total_area).max(0.05);
        faces[i].g_rad = a * H_RADIATIVE / ((1.0 - e) / e + space);
    }
}

/// The network as it is put together: each zone's faces (and the windows' exteriors), then what
/// lies behind every opaque surface.
#[derive(Default)]
struct Assembly {
    faces: Vec<Face>,
    exteriors: Vec<Exterior>,
    chains: Vec<Chain>,
    node_capacity: Vec<f64>,
    g_internal: Vec<f64>,
}

impl Assembly {
    /// Zone `zi`'s faces, its opaque surfaces then its windows, with their star conductances.
    fn add_zone(&mut self, b: &Building, zi: usize, face_of_surface: &mut [usize]) -> ZoneAir {
        let start = self.faces.len();
        for (si, s) in b.surfaces.iter().enumerate().filter(|(_, s)| s.zone == zi) {
            let Construction::Opaque(c) = &b.constructions[s.construction] else {
                unreachable!("checked when reading")
            };
            face_of_surface[si] = self.faces.len();
            self.faces.push(Face {
                name: s.name.clone(),
                zone: zi,
                area: s.net_area_m2,
                emissivity: c.inside.thermal_absorptance,
                g_rad: 0.0,
                normal: s.normal,
                conv: ConvClass::of(s.normal.z),
                behind: Behind::Adiabatic,
                k: 0.0,
                solar_absorptance: c.inside.solar_absorptance,
                window: None,
                is_floor: s.surface_type == SurfaceType::Floor,
            });
        }
        for (wi, w) in b.windows.iter().enumerate().filter(|(_, w)| w.zone == zi) {
            self.add_window(b, zi, wi, w);
        }
        star_conductances(&mut self.faces[start..]);
        let z = &b.zones[zi];
        ZoneAir {
            name: z.name.clone(),
            kind: z.kind,
            volume_m3: z.volume_m3,
            floor_area_m2: z.floor_area_m2,
            faces: start..self.faces.len(),
        }
    }

    /// A window: an exterior element outside and a face inside, with the glazing between.
    fn add_window(&mut self, b: &Building, zi: usize, wi: usize, w: &Window) {
        let Construction::Glazing(g) = &b.constructions[w.construction] else { unreachable!("checked when reading") };
        let parent = &b.surfaces[w.parent];
        self.exteriors.push(Exterior {
            name: w.name.clone(),
            area: w.area_m2,
            roughness: Roughness::VerySmooth,
            height_m: w.centroid.z,
            wind_exposed: parent.wind_exposed,
            sun_exposed: parent.sun_exposed,
            solar_absorptance: 0.0,
            tilt_deg: w.tilt_deg,
            azimuth_deg: w.azimuth_deg,
            surface: None,
            window: Some(wi),
        });
        self.faces.push(Face {
            name: w.name.clone(),
            zone: zi,
            area: w.area_m2,
            emissivity: g.inside_emissivity,
            g_rad: 0.0,
            normal: w.normal,
            conv: ConvClass::of(w.normal.z),
            behind: Behind::Outdoor { exterior: self.exteriors.len() - 1 },
            k: w.area_m2 / g.resistance,
            // Interior short wave reaching a window is either absorbed in it or lost outdoors.
            solar_absorptance: g.diffuse_back_absorptance + g.diffuse_transmittance,
            window: Some(wi),
            is_floor: false,
        });
    }

    /// What lies behind each opaque surface's face: a chain of mass nodes, or directly the
    /// outdoors, the ground or the other side of a massless partition. Each partition is handled
    /// once, from its first side in file order.
    fn connect_surfaces(
        &mut self,
        b: &Building,
        face_of_surface: &[usize],
        solve_order: &[usize],
    ) -> Result<(), BuildingError> {
        let rank = |z: usize| solve_order.iter().position(|&o| o == z).unwrap_or(usize::MAX);
        let mut done = vec![false; b.surfaces.len()];
        for (si, s) in b.surfaces.iter().enumerate() {
            if done[si] {
                continue;
            }
            done[si] = true;
            let Construction::Opaque(c) = &b.constructions[s.construction] else {
                unreachable!("checked when reading")
            };
            let area = s.net_area_m2;
            let fi = face_of_surface[si];
            let exterior = (s.boundary == Boundary::Outdoors).then(|| {
                self.exteriors.push(Exterior {
                    name: s.name.clone(),
                    area,
                    roughness: c.outside.roughness,
                    height_m: s.centroid.z,
                    wind_exposed: s.wind_exposed,
                    sun_exposed: s.sun_exposed,
                    solar_absorptance: c.outside.solar_absorptance,
                    tilt_deg: s.tilt_deg,
                    azimuth_deg: s.azimuth_deg,
                    surface: Some(si),
                    window: None,
                });
                self.exteriors.len() - 1
            });
            let other_face = match s.boundary {
                Boundary::Surface(j) => {
                    done[j] = true;
                    check_mirrored(b, si, j)?;
                    Some(face_of_surface[j])
                }
                _ => None,
            };
            if c.is_massless() {
                let k = area / c.resistance;
                match (s.boundary, exterior, other_face) {
                    (Boundary::Outdoors, Some(e), _) => self.faces[fi].behind = Behind::Outdoor { exterior: e },
                    (Boundary::Ground, ..) => self.faces[fi].behind = Behind::Ground,
                    (Boundary::Surface(_), _, Some(fj)) => {
                        // The side solved first computes the flux; the other receives it.
                        let (p, q) =
                            if rank(self.faces[fi].zone) <= rank(self.faces[fj].zone) { (fi, fj) } else { (fj, fi) };
                        self.faces[p].behind = Behind::Primary { other: q };
                        self.faces[q].behind = Behind::Secondary { other: p };
                        self.faces[q].k = k;
                    }
                    _ => self.faces[fi].behind = Behind::Adiabatic,
                }
                self.faces[fi].k = k;
            } else {
                self.add_chain(c, s, area, fi, exterior, other_face);
            }
        }
        Ok(())
    }

    /// A construction with mass: its nodes outside → inside, the inner face this surface's face,
    /// the outer end the exterior, the ground or the other zone's face.
    fn add_chain(
        &mut self,
        c: &Opaque,
        s: &Surface,
        area: f64,
        fi: usize,
        exterior: Option<usize>,
        other_face: Option<usize>,
    ) {
        let first = self.node_capacity.len();
        let len = c.node_capacity.len();
        self.node_capacity.extend(c.node_capacity.iter().map(|cap| cap * area));
        let g_offset = self.g_internal.len();
        self.g_internal.extend(c.node_resistance[1..len].iter().map(|r| area / r));
        let g_outer = area / c.node_resistance[0];
        let g_inner = area / c.node_resistance[len];
        let outer = match (s.boundary, exterior, other_face) {
            (Boundary::Outdoors, Some(e), _) => Outer::Exterior { exterior: e, g: g_outer },
            (Boundary::Ground, ..) => Outer::Ground { g: g_outer },
            (Boundary::Surface(_), _, Some(fj)) => {
                self.faces[fj].behind = Behind::Node(first);
                self.faces[fj].k = g_outer;
                Outer::Face { face: fj, g: g_outer }
            }
            _ => Outer::Adiabatic,
        };
        self.faces[fi].behind = Behind::Node(first + len - 1);
        self.faces[fi].k = g_inner;
        self.chains.push(Chain { first, len, g_offset, inner_face: fi, g_inner, outer });
    }

    /// The network, with the hot-path copies the sub-steps read.
    fn finish(self, zones: Vec<ZoneAir>, solve_order: Vec<usize>) -> Network {
        let faces = self.faces;
        let face_g = faces.iter().map(|f| f.g_rad).collect();
        let face_fed_by =
            faces.iter().map(|f| if let Behind::Secondary { other } = f.behind { other } else { usize::MAX }).collect();
        let outdoor_faces = faces
            .iter()
            .enumerate()
            .filter_map(|(i, f)| if let Behind::Outdoor { exterior } = f.behind { Some((i, exterior)) } else { None })
            .collect();
        let ground_faces =
            faces.iter().enumerate().filter(|(_, f)| f.behind == Behind::Ground).map(|(i, _)| i).collect();
        let inv_capacity = self.node_capacity.iter().map(|c| 1.0 / c).collect();
        let mut links = Vec::new();
        let (mut inner_ends, mut exterior_ends, mut ground_ends, mut face_ends) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for ch in &self.chains {
            for k in 0..ch.len - 1 {
                links.push((ch.first + k, ch.first + k + 1, self.g_internal[ch.g_offset + k]));
            }
            inner_ends.push((ch.first + ch.len - 1, ch.inner_face));
            match ch.outer {
                Outer::Exterior { exterior, g } => exterior_ends.push((ch.first, exterior, g)),
                Outer::Ground { g } => ground_ends.push((ch.first, g)),
                Outer::Face { face, .. } => face_ends.push((ch.first, face)),
                Outer::Adiabatic => {}
            }
        }
        Network {
            zones,
            faces,
            exteriors: self.exteriors,
            chains: self.chains,
            node_capacity: self.node_capacity,
            g_internal: self.g_internal,
            solve_order,
            face_g,
            face_fed_by,
            outdoor_faces,
            ground_faces,
            inv_capacity,
            links,
            inner_ends,
            exterior_ends,
            ground_ends,
            face_ends,
        }
    }
}

/// The two sides `si`, `j` of a partition must have the same construction or mirror images.
fn check_mirrored(b: &Building, si: usize, j: usize) -> Result<(), BuildingError> {
    let (s, t) = (&b.surfaces[si], &b.surfaces[j]);
    let (Construction::Opaque(c), Construction::Opaque(cj)) =
        (&b.constructions[s.construction], &b.constructions[t.construction])
    else {
        unreachable!("checked when reading")
    };
    if cj.name != c.name && cj.layers.iter().rev().map(|l| &l.material).ne(c.layers.iter().map(|l| &l.material)) {
        return Err(model_error(
            b,
            format!(
                "surfaces \"{}\" and \"{}\" are two sides of one partition but their constructions are not mirror images",
                s.name, t.name
            ),
        ));
    }
    Ok(())
}

impl Network {
    /// The longest sub-step (s) that keeps every explicit mass node non-oscillating, for exterior
    /// films up to `max_film` W/m²K (the strongest wind of the weather file).
    pub fn max_stable_substep(&self, max_film: f64) -> f64 {
        let mut g_sum = vec![0.0; self.node_capacity.len()];
        for ch in &self.chains {
            for k in 0..ch.len.saturating_sub(1) {
                let g = self.g_internal[ch.g_offset + k];
                g_sum[ch.first + k] += g;
                g_sum[ch.first + k + 1] += g;
            }
            // Face-side couplings are bounded by the face conductance itself.
            g_sum[ch.first + ch.len - 1] += ch.g_inner;
            g_sum[ch.first] += match ch.outer {
                Outer::Exterior { exterior, g } => {
                    let film = self.exteriors[exterior].area * max_film;
                    g * film / (g + film)
                }
                Outer::Ground { g } | Outer::Face { g, .. } => g,
                Outer::Adiabatic => 0.0,
            };
        }
        self.node_capacity
            .iter()
            .zip(&g_sum)
            .map(|(c, g)| if *g > 0.0 { c / g } else { f64::INFINITY })
            .fold(f64::INFINITY, f64::min)
    }

    /// Largest gain of the lagged massless-partition coupling (must stay below 1).
    pub fn partition_lag_gain(&self) -> f64 {
        let mut worst: f64 = 0.0;
        for (i, f) in self.faces.iter().enumerate() {
            if let Behind::Primary { other } = f.behind {
                let hc_min = 0.948 * f.area;
                let d1 = f.k + hc_min + f.g_rad;
                let o = &self.faces[other];
                let gain = f.k * (1.0 - f.k / d1) / (0.948 * o.area + o.g_rad);
                worst = worst.max(gain);
                debug_assert_eq!(self.faces[other].behind, Behind::Secondary { other: i });
            }
        }
        worst
    }

    pub fn new_scratch(&self) -> Scratch {
        let nf = self.faces.len();
        let nz = self.zones.len();
        Scratch {
            behind_t: vec![0.0; nf],
            behind_k: vec![0.0; nf],
            hc: vec![0.0; nf],
            e: vec![0.0; nf],
            alpha: vec![0.0; nf],
            beta: vec![0.0; nf],
            q_behind: vec![0.0; nf],
            s0: vec![0.0; nz],
            s1: vec![0.0; nz],
        }
    }

    pub fn new_inputs(&self) -> StepInputs {
        StepInputs {
            film: vec![0.0; self.exteriors.len()],
            outer_solar: vec![0.0; self.exteriors.len()],
            face_source: vec![0.0; self.faces.len()],
            star_source: vec![0.0; self.zones.len()],
            convective: vec![0.0; self.zones.len()],
            infiltration: vec![0.0; self.zones.len()],
            ..StepInputs::default()
        }
    }

    pub fn new_thermal(&self, t0: f64) -> Thermal {
        Thermal {
            air: vec![t0; self.zones.len()],
            star: vec![t0; self.zones.len()],
            face: vec![t0; self.faces.len()],
            node: vec![t0; self.node_capacity.len()],
        }
    }

    /// Sub-step part 1: convection coefficients and what each face sees behind it. Secondary faces
    /// get their flux later, from their primary (see [`Network::aggregate`]).
    pub fn prepare_faces(&self, th: &Thermal, inp: &StepInputs, sc: &mut Scratch) {
        for (i, f) in self.faces.iter().enumerate() {
            sc.hc[i] = f.area * f.conv.coefficient(th.face[i] - th.air[f.zone]);
            let (t, k) = match f.behind {
                Behind::Node(n) => (th.node[n], f.k),
                Behind::Outdoor { exterior } => {
                    // Massless layer in series with the exterior film; absorbed outer solar enters
                    // as the sol-air temperature (exact for a massless layer).
                    let film = inp.film[exterior];
                    let k = f.k * film / (f.k + film);
                    (inp.outdoor_c + inp.outer_solar[exterior] / film, k)
                }
                Behind::Ground => (inp.ground_c, f.k),
                Behind::Primary { other } => (th.face[other], f.k),
                Behind::Secondary { .. } | Behind::Adiabatic => (0.0, 0.0),
            };
            sc.behind_t[i] = t;
            sc.behind_k[i] = k;
        }
    }

    /// Sub-step part 2: eliminates the faces and the star of zone `z`; returns its air balance
    /// without infiltration and HVAC: `a·T_air = r` (+ the caller's terms).
    pub fn aggregate(
        &self,
        z: usize,
        th: &Thermal,
        inp: &StepInputs,
        sc: &mut Scratch,
        dt: f64,
        air_capacity: f64,
    ) -> AirBalance {
        let range = self.zones[z].faces.clone();
        let n = range.len();
        // Zone-local slices of equal length: the loop runs without bounds checks.
        let source = &inp.face_source[range.clone()];
        let fed_by = &self.face_fed_by[range.clone()];
        let behind_k = &sc.behind_k[range.clone()];
        let behind_t = &sc.behind_t[range.clone()];
        let hc = &sc.hc[range.clone()];
        let g = &self.face_g[range.clone()];
        let e_out = &mut sc.e[range.clone()];
        let alpha_out = &mut sc.alpha[range.clone()];
        let beta_out = &mut sc.beta[range];
        let (source, fed_by, behind_k, behind_t, hc, g) =
            (&source[..n], &fed_by[..n], &behind_k[..n], &behind_t[..n], &hc[..n], &g[..n]);
        let (e_out, alpha_out, beta_out) = (&mut e_out[..n], &mut alpha_out[..n], &mut beta_out[..n]);
        let (mut sum_g, mut sgb, mut sge, mut sga) = (0.0, 0.0, 0.0, 0.0);
        let (mut sum_hc, mut she, mut sha, mut shb) = (0.0, 0.0, 0.0, 0.0);
        for j in 0..n {
            let mut q = source[j];
            if fed_by[j] != usize::MAX {
                q += sc.q_behind[fed_by[j]];
            }
            let (k, h, gg) = (behind_k[j], hc[j], g[j]);
            let inv = 1.0 / (k + h + gg);
            let e = (k * behind_t[j] + q) * inv;
            let (alpha, beta) = (h * inv, gg * inv);
            e_out[j] = e;
            alpha_out[j] = alpha;
            beta_out[j] = beta;
            sum_g += gg;
            sgb += gg * beta;
            sge += gg * e;
            sga += gg * alpha;
            sum_hc += h;
            she += h * e;
            sha += h * alpha;
            shb += h * beta;
        }
        let denom = sum_g - sgb;
        let (s0, s1) = if denom > 1e-12 { ((sge + inp.star_source[z]) / denom, sga / denom) } else { (0.0, 1.0) };
        sc.s0[z] = s0;
        sc.s1[z] = s1;
        let a0 = she + shb * s0;
        let a1 = sha + shb * s1 - sum_hc;
        let c = air_capacity / dt;
        let g_inf = inp.infiltration[z];
        AirBalance { a: c - a1 + g_inf, r: c * th.air[z] + a0 + g_inf * inp.outdoor_c + inp.convective[z] }
    }

    /// Sub-step part 3: with the zone's new air temperature, sets its star and face temperatures and
    /// the fluxes into what lies behind each face.
    pub fn finish_zone(&self, z: usize, t_air: f64, th: &mut Thermal, sc: &mut Scratch) {
        th.air[z] = t_air;
        let star = sc.s0[z] + sc.s1[z] * t_air;
        th.star[z] = star;
        let range = self.zones[z].faces.clone();
        let n = range.len();
        let face = &mut th.face[range.clone()][..n];
        let q = &mut sc.q_behind[range.clone()][..n];
        let (e, alpha, beta) = (&sc.e[range.clone()][..n], &sc.alpha[range.clone()][..n], &sc.beta[range.clone()][..n]);
        let (k, b) = (&sc.behind_k[range.clone()][..n], &sc.behind_t[range][..n]);
        for j in 0..n {
            let t = e[j] + alpha[j] * t_air + beta[j] * star;
            face[j] = t;
            q[j] = k[j] * (t - b[j]);
        }
    }

    /// Sub-step part 4: explicit step of the mass nodes with the face fluxes of this sub-step.
    /// Returns the heat leaving through exterior films to the outdoor air (W; absorbed outer solar
    /// counts as an input) and to the ground (W), for the energy balance. `flux` is a buffer.
    pub fn step_mass(
        &self,
        th: &mut Thermal,
        inp: &StepInputs,
        sc: &Scratch,
        dt: f64,
        flux: &mut Vec<f64>,
    ) -> (f64, f64) {
        let n = self.node_capacity.len();
        flux.resize(n, 0.0);
        flux.fill(0.0);
        let nodes = &th.node[..n];
        let f = &mut flux[..n];
        // Conduction between consecutive nodes of every chain (a flat list: one pass, no branching).
        for &(a, b, g) in &self.links {
            let q = g * (nodes[a] - nodes[b]);
            f[a] -= q;
            f[b] += q;
        }
        // What enters at the chains' ends.
        for &(node, face) in &self.inner_ends {
            f[node] += sc.q_behind[face];
        }
        let (mut to_outdoors, mut to_ground) = (0.0, 0.0);
        for &(node, exterior, g) in &self.exterior_ends {
            let film = inp.film[exterior];
            let t_surface = (film * inp.outdoor_c + inp.outer_solar[exterior] + g * nodes[node]) / (film + g);
            f[node] += g * (t_surface - nodes[node]);
            to_outdoors += film * (t_surface - inp.outdoor_c);
        }
        for &(node, g) in &self.ground_ends {
            let q = g * (inp.ground_c - nodes[node]);
            f[node] += q;
            to_ground -= q;
        }
        for &(node, face) in &self.face_ends {
            f[node] += sc.q_behind[face];
        }
        let (t, c) = (&mut th.node[..n], &self.inv_capacity[..n]);
        for i in 0..n {
            t[i] += dt * f[i] * c[i];
        }
        // Massless faces that open directly to the outdoors (through the outer surface leave the
        // conducted flux and the solar absorbed there) or the ground.
        for &(i, exterior) in &self.outdoor_faces {
            to_outdoors += sc.q_behind[i] + inp.outer_solar[exterior];
        }
        for &i in &self.ground_faces {
            to_ground += sc.q_behind[i];
        }
        (to_outdoors, to_ground)
    }

    /// Area- and emissivity-weighted mean inside surface temperature of a zone: EnergyPlus's
    /// "EnclosureAveraged" mean radiant temperature.
    pub fn mean_radiant(&self, z: usize, th: &Thermal) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for i in self.zones[z].faces.clone() {
            let w = self.faces[i].area * self.faces[i].emissivity;
            num += w * th.face[i];
            den += w;
        }
        if den > 0.0 { num / den } else { th.air[z] }
    }

    /// Stored sensible heat relative to 0 °C of mass nodes (J).
    pub fn stored_in_mass(&self, th: &Thermal) -> f64 {
        self.node_capacity.iter().zip(&th.node).map(|(c, t)| c * t).sum()
    }
}
