//! Solar gains: irradiance on every exterior surface and window, shading by the building's shading
//! surfaces (the south overhangs), transmission and absorption in the glazing, and the distribution
//! of the transmitted light inside each zone.
//!
//! - Irradiance per surface: beam, Perez sky diffuse and ground-reflected diffuse (`mb2c-weather`).
//! - Beam shading: each shade polygon is projected along the sun onto the receiving surface's plane
//!   and clipped with it (Sutherland–Hodgman), as EnergyPlus's polygon clipping does; the shaded
//!   area is reduced by the shade's transmittance. Overlaps between shadows of different shades on
//!   the same receiver are not removed (the two overhangs here never overlap).
//! - Diffuse shading: the isotropic-sky and horizon parts of the sky diffuse are reduced by view
//!   ratios computed once by sampling the sky vault (EnergyPlus's `DifShdgRatioIsoSky` and
//!   `DifShdgRatioHoriz`); the circumsolar part is shaded like the beam.
//! - Windows: transmitted beam τ(θ) and diffuse τ_dif; absorbed heat flowing inwards
//!   (Σ N_j·A_j) enters the zone half by convection and radiation (per the window's inside film).
//! - Inside ("FullExterior" distribution as in the building file): transmitted beam lands on the
//!   floor, which absorbs its share; the rest and the transmitted diffuse are spread over all faces
//!   by area × short-wave absorptance (what reaches a window is absorbed there or lost outdoors).
//! - Opaque exterior surfaces absorb α·I at their outer face.

use super::building::Building;
use super::calendar::SimDay;
use super::constructions::Construction;
use super::geometry::{self, PlaneFrame, Vec3};
use super::schedules::{ScheduleId, ScheduleSet};
use super::zone::{Exterior, Network, StepInputs, ZoneAir};
use mb2c_weather::solar::PerezSky;
use mb2c_weather::{SunPosition, SurfaceIrradiance, WeatherSample};

#[derive(Debug, Clone, PartialEq)]
struct ShadePoly {
    polygon: Vec<Vec3>,
    transmittance: Option<ScheduleId>,
}

/// Shading data of one exterior element.
#[derive(Debug, Clone, PartialEq)]
struct Receiver {
    frame: PlaneFrame,
    /// Shades that can cast a shadow on it.
    shades: Vec<usize>,
    /// Exterior indices of windows inside this (opaque) surface: their shaded area is not the wall's.
    holes: Vec<usize>,
    iso_ratio: f64,
    horizon_ratio: f64,
}

/// How a window face turns incident solar into gains.
#[derive(Debug, Clone, PartialEq)]
struct WindowOptics {
    exterior: usize,
    zone: usize,
    glazing: usize,
    /// Share of inward-absorbed heat entering by convection (the rest radiates to the star).
    convective_share: f64,
}

/// Per zone: faces and their shares of beam (floors) and diffuse light.
#[derive(Debug, Clone, PartialEq)]
struct InteriorDistribution {
    /// (face, share of the zone's beam, absorptance).
    floors: Vec<(usize, f64, f64)>,
    /// (face, share of the zone's diffuse pool absorbed by it).
    diffuse: Vec<(usize, f64)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SolarModel {
    shades: Vec<ShadePoly>,
    receivers: Vec<Option<Receiver>>,
    windows: Vec<WindowOptics>,
    interior: Vec<InteriorDistribution>,
    /// Per exterior: outward unit normal and view factor to the ground, (1 − cos tilt)/2.
    normals: Vec<Vec3>,
    ground_view: Vec<f64>,
    pub elevation_m: f64,
}

/// Buffers for the shading calculation (so that a step allocates nothing).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SolarScratch {
    proj: Vec<[f64; 2]>,
    clip_a: Vec<[f64; 2]>,
    clip_b: Vec<[f64; 2]>,
    outline: Vec<[f64; 2]>,
    pub sunlit: Vec<f64>,
    /// Shaded area of each receiver's whole polygon this step (m²).
    shaded: Vec<f64>,
    /// Transmitted solar per zone this step (W), beam + diffuse.
    pub transmitted: Vec<f64>,
    /// Everything the building absorbs from the sun this step (W).
    pub absorbed_total: f64,
}

/// Solar results of one step that the observation reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolarSummary {
    pub altitude_deg: f64,
    pub direct_normal_w_m2: f64,
    pub diffuse_horizontal_w_m2: f64,
}

impl SolarModel {
    pub fn new(b: &Building, net: &Network, elevation_m: f64) -> Self {
        let shades: Vec<ShadePoly> =
            b.shades.iter().map(|s| ShadePoly { polygon: s.polygon.clone(), transmittance: s.transmittance }).collect();
        let receivers = net.exteriors.iter().map(|e| receiver(b, net, e, &shades)).collect();
        let windows = window_optics(b, net);
        let interior = net.zones.iter().map(|z| interior_distribution(b, net, z)).collect();
        let normals = net
            .exteriors
            .iter()
            .map(|e| match (e.surface, e.window) {
                (Some(s), _) => b.surfaces[s].normal,
                (None, Some(w)) => b.windows[w].normal,
                _ => Vec3::default(),
            })
            .collect();
        let ground_view = net
            .exteriors
            .iter()
            .map(|e| match e.window {
                Some(w) => b.windows[w].view_factor_to_ground,
                None => (1.0 - e.tilt_deg.to_radians().cos()) / 2.0,
            })
            .collect();
        Self { shades, receivers, windows, interior, normals, ground_view, elevation_m }
    }

    pub fn new_scratch(&self, net: &Network) -> SolarScratch {
        SolarScratch {
            sunlit: vec![1.0; net.exteriors.len()],
            shaded: vec![0.0; net.exteriors.len()],
            transmitted: vec![0.0; net.zones.len()],
            ..SolarScratch::default()
        }
    }

    /// Sunlit fraction of exterior `e` (beam), from the shaded areas of this step.
    fn sunlit(&self, net: &Network, e: usize, sc: &SolarScratch) -> f64 {
        let Some(r) = &self.receivers[e] else {
            return 1.0;
        };
        // An opaque surface's own shadow excludes the shadow on its windows.
        let own = sc.shaded[e] - r.holes.iter().map(|&h| sc.shaded[h]).sum::<f64>();
        let area = r.frame.area - r.holes.iter().map(|&h| net.exteriors[h].area).sum::<f64>();
        (1.0 - own / area).clamp(0.0, 1.0)
    }

    fn shade_transmittance(&self, s: usize, schedules: &ScheduleSet, day: &SimDay, minute: f64) -> f64 {
        self.shades[s].transmittance.map_or(0.0, |id| schedules.value(id, day, minute).clamp(0.0, 1.0))
    }

    /// Each receiver's shaded area this step into `sc.shaded` (none unless `beam`): once per
    /// step, as walls and the windows in them share shades.
    #[allow(clippy::too_many_arguments)]
    fn shadows(
        &self,
        net: &Network,
        schedules: &ScheduleSet,
        beam: bool,
        sun_vec: Vec3,
        day: &SimDay,
        minute: f64,
        sc: &mut SolarScratch,
    ) {
        for e in 0..net.exteriors.len() {
            sc.shaded[e] = 0.0;
            if let Some(r) = &self.receivers[e]
                && beam
            {
                let (mut proj, mut a, mut bb, mut outline) = (
                    std::mem::take(&mut sc.proj),
                    std::mem::take(&mut sc.clip_a),
                    std::mem::take(&mut sc.clip_b),
                    std::mem::take(&mut sc.outline),
                );
                sc.shaded[e] = shaded_area(
                    r,
                    &self.shades,
                    sun_vec,
                    |s| self.shade_transmittance(s, schedules, day, minute),
                    &mut proj,
                    &mut a,
                    &mut bb,
                    &mut outline,
                );
                (sc.proj, sc.clip_a, sc.clip_b, sc.outline) = (proj, a, bb, outline);
            }
        }
    }

    /// Fills the solar terms of `inp` (outer absorbed solar per exterior, face and star sources,
    /// convective gains) for one step. Adds to `face_source`, `star_source` and `convective`.
    #[allow(clippy::too_many_arguments)]
    pub fn apply(
        &self,
        b: &Building,
        net: &Network,
        schedules: &ScheduleSet,
        w: &WeatherSample,
        day: &SimDay,
        minute: f64,
        inp: &mut StepInputs,
        sc: &mut SolarScratch,
    ) -> SolarSummary {
        let sun: &SunPosition = &w.sun;
        let dni = w.direct_normal_w_m2.max(0.0);
        let dhi = w.diffuse_horizontal_w_m2.max(0.0);
        let ghi = w.global_horizontal_w_m2.max(0.0);
        let albedo = b.ground_reflectance[(day.month - 1) as usize];
        let sky = PerezSky::new(sun, dni, dhi, self.elevation_m);
        let sun_vec = Vec3::new(sun.direction[0], sun.direction[1], sun.direction[2]);
        sc.transmitted.iter_mut().for_each(|t| *t = 0.0);
        sc.absorbed_total = 0.0;
        self.shadows(net, schedules, sun.is_up() && dni > 0.0, sun_vec, day, minute, sc);
        // Irradiance on every exterior element.
        for (ei, e) in net.exteriors.iter().enumerate() {
            inp.outer_solar[ei] = 0.0;
            if !e.sun_exposed && e.window.is_none() {
                sc.sunlit[ei] = 0.0;
                continue;
            }
            // Beam and ground terms from the precomputed orientation; the Perez sky from mb2c-weather.
            let cos_i = self.normals[ei].dot(sun_vec);
            let beam = if sun.is_up() { dni * cos_i.max(0.0) } else { 0.0 };
            let irr = SurfaceIrradiance {
                beam_w_m2: beam,
                sky_diffuse_w_m2: sky.sky_diffuse(cos_i, e.tilt_deg),
                ground_diffuse_w_m2: ghi * albedo * self.ground_view[ei],
                total: 0.0,
            };
            let lit = if irr.beam_w_m2 > 0.0 { self.sunlit(net, ei, sc) } else { 1.0 };
            sc.sunlit[ei] = lit;
            let (iso_r, hor_r) = self.receivers[ei].as_ref().map_or((1.0, 1.0), |r| (r.iso_ratio, r.horizon_ratio));
            let sky_diffuse = if iso_r < 1.0 || hor_r < 1.0 {
                let (sin_t, cos_t) = e.tilt_deg.to_radians().sin_cos();
                let iso = dhi * (1.0 + cos_t) / 2.0 * (1.0 - sky.f1);
                let horizon = dhi * sky.f2 * sin_t;
                let circumsolar = irr.sky_diffuse_w_m2 - iso - horizon;
                (iso * iso_r + circumsolar * lit + horizon * hor_r).max(0.0)
            } else {
                irr.sky_diffuse_w_m2
            };
            if e.window.is_none() {
                let incident = irr.beam_w_m2 * lit + sky_diffuse + irr.ground_diffuse_w_m2;
                inp.outer_solar[ei] = e.solar_absorptance * incident * e.area;
                sc.absorbed_total += inp.outer_solar[ei];
            } else {
                self.window_gains(
                    b,
                    net,
                    ei,
                    irr.beam_w_m2 * lit,
                    sky_diffuse + irr.ground_diffuse_w_m2,
                    sun_vec,
                    inp,
                    sc,
                );
            }
        }
        SolarSummary { altitude_deg: sun.altitude_deg, direct_normal_w_m2: dni, diffuse_horizontal_w_m2: dhi }
    }

    #[allow(clippy::too_many_arguments)]
    fn window_gains(
        &self,
        b: &Building,
        net: &Network,
        exterior: usize,
        beam: f64,
        diffuse: f64,
        sun: Vec3,
        inp: &mut StepInputs,
        sc: &mut SolarScratch,
    ) {
        let Some(opt) = self.windows.iter().find(|w| w.exterior == exterior) else {
            return;
        };
        let Construction::Glazing(g) = &b.constructions[opt.glazing] else {
            return;
        };
        let e = &net.exteriors[exterior];
        let w = e.window.map(|w| &b.windows[w]);
        let cos_i = w.map_or(0.0, |w| w.normal.dot(sun));
        let area = e.area;
        let t_beam = area * beam * g.at(&g.transmittance, cos_i);
        let t_diffuse = area * diffuse * g.diffuse_transmittance;
        let inward = area * (beam * g.at(&g.inward_absorbed, cos_i) + diffuse * g.diffuse_inward_absorbed);
        let z = opt.zone;
        inp.convective[z] += inward * opt.convective_share;
        inp.star_source[z] += inward * (1.0 - opt.convective_share);
        sc.absorbed_total += inward;
        sc.transmitted[z] += t_beam + t_diffuse;
        // Inside distribution.
        let dist = &self.interior[z];
        let mut pool = t_diffuse;
        if dist.floors.is_empty() {
            pool += t_beam;
        } else {
            for &(f, share, absorptance) in &dist.floors {
                let on_floor = t_beam * share;
                inp.face_source[f] += on_floor * absorptance;
                sc.absorbed_total += on_floor * absorptance;
                pool += on_floor * (1.0 - absorptance);
            }
        }
        for &(f, share) in &dist.diffuse {
            inp.face_source[f] += pool * share;
            sc.absorbed_total += pool * share;
        }
    }

    /// Spreads short-wave internal gains (visible light, W) over zone `z`'s faces as diffuse light.
    pub fn distribute_short_wave(&self, z: usize, watts: f64, inp: &mut StepInputs) -> f64 {
        let mut absorbed = 0.0;
        for &(f, share) in &self.interior[z].diffuse {
            inp.face_source[f] += watts * share;
            absorbed += watts * share;
        }
        absorbed
    }
}

/// The shading data of exterior element `e`, or none if no shade lies in front of its plane.
fn receiver(b: &Building, net: &Network, e: &Exterior, shades: &[ShadePoly]) -> Option<Receiver> {
    let polygon = match (e.surface, e.window) {
        (Some(s), _) => &b.surfaces[s].polygon,
        (None, Some(w)) => &b.windows[w].polygon,
        _ => unreachable!("an exterior is a surface or a window"),
    };
    let frame = PlaneFrame::new(polygon);
    // A shade can only shadow this plane if some of it lies in front of it.
    let candidates: Vec<usize> = shades
        .iter()
        .enumerate()
        .filter(|(_, s)| s.polygon.iter().any(|p| p.minus(frame.origin).dot(frame.normal) > 1e-6))
        .map(|(i, _)| i)
        .collect();
    if candidates.is_empty() {
        return None;
    }
    let holes = match e.surface {
        Some(s) => net
            .exteriors
            .iter()
            .enumerate()
            .filter(|(_, x)| x.window.is_some_and(|w| b.windows[w].parent == s))
            .map(|(i, _)| i)
            .collect(),
        None => Vec::new(),
    };
    let mut r = Receiver { frame, shades: candidates, holes, iso_ratio: 1.0, horizon_ratio: 1.0 };
    (r.iso_ratio, r.horizon_ratio) = diffuse_view_ratios(&r, shades);
    Some(r)
}

/// How each window face turns incident solar into gains.
fn window_optics(b: &Building, net: &Network) -> Vec<WindowOptics> {
    let mut windows = Vec::new();
    for f in &net.faces {
        if let (Some(w), super::zone::Behind::Outdoor { exterior }) = (f.window, f.behind) {
            // Vertical glass: EnergyPlus's "Simple" 3.076 W/m²K convection against its radiation.
            let hc = 3.076 * f.area;
            let hr = f.g_rad;
            windows.push(WindowOptics {
                exterior,
                zone: f.zone,
                glazing: b.windows[w].construction,
                convective_share: hc / (hc + hr),
            });
        }
    }
    windows
}

/// Where the light entering zone `z` lands: beam on the floors, diffuse on every face.
fn interior_distribution(b: &Building, net: &Network, z: &ZoneAir) -> InteriorDistribution {
    let floor_area: f64 = net.faces[z.faces.clone()].iter().filter(|f| f.is_floor).map(|f| f.area).sum();
    let floors = z
        .faces
        .clone()
        .filter(|&i| net.faces[i].is_floor)
        .map(|i| (i, net.faces[i].area / floor_area, net.faces[i].solar_absorptance))
        .collect();
    let total: f64 = net.faces[z.faces.clone()].iter().map(|f| f.area * f.solar_absorptance).sum();
    let diffuse = z
        .faces
        .clone()
        .map(|i| {
            let f = &net.faces[i];
            let mut share = f.area * f.solar_absorptance / total;
            // A window keeps only what it absorbs; what it transmits leaves the building.
            if let Some(w) = f.window
                && let Construction::Glazing(g) = &b.constructions[b.windows[w].construction]
            {
                share *= g.diffuse_back_absorptance / (g.diffuse_back_absorptance + g.diffuse_transmittance);
            }
            (i, share)
        })
        .collect();
    InteriorDistribution { floors, diffuse }
}

/// Area (m²) of receiver `r` shaded by the shades, for the sun direction `sun` (buffers passed in so
/// that nothing is allocated per step).
#[allow(clippy::too_many_arguments)]
fn shaded_area(
    r: &Receiver,
    shades: &[ShadePoly],
    sun: Vec3,
    transmittance: impl Fn(usize) -> f64,
    proj: &mut Vec<[f64; 2]>,
    clip_a: &mut Vec<[f64; 2]>,
    clip_b: &mut Vec<[f64; 2]>,
    outline: &mut Vec<[f64; 2]>,
) -> f64 {
    if sun.dot(r.frame.normal) <= 0.0 {
        return 0.0;
    }
    outline.clear();
    outline.extend_from_slice(&r.frame.outline);
    geometry::make_ccw(outline);
    let mut shaded = 0.0;
    for &s in &r.shades {
        if !r.frame.project_along(&shades[s].polygon, sun, proj) {
            continue;
        }
        geometry::make_ccw(proj);
        geometry::clip_convex(proj, outline, clip_a, clip_b);
        if clip_b.len() >= 3 {
            shaded += geometry::polygon_area_2d(clip_b).abs() * (1.0 - transmittance(s));
        }
    }
    shaded.min(r.frame.area)
}

/// View ratios of the isotropic sky and of the horizon band, seen past the shades (opaque), by
/// sampling directions over the half-space in front of the receiver, weighted by cos(incidence).
fn diffuse_view_ratios(r: &Receiver, shades: &[ShadePoly]) -> (f64, f64) {
    let (mut proj, mut a, mut b, mut outline) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let opaque = |_: usize| 0.0;
    let (mut iso_num, mut iso_den) = (0.0, 0.0);
    for ia in 0..36 {
        let az = (ia as f64 + 0.5) * 10.0;
        for ih in 0..18 {
            let alt = (ih as f64 + 0.5) * 5.0;
            let d = Vec3::from_azimuth_altitude(az, alt);
            let cos_i = d.dot(r.frame.normal);
            if cos_i <= 0.0 {
                continue;
            }
            // Solid-angle weight of the band (cos altitude) times the cosine on the surface.
            let w = alt.to_radians().cos() * cos_i;
            let lit = 1.0 - shaded_area(r, shades, d, opaque, &mut proj, &mut a, &mut b, &mut outline) / r.frame.area;
            iso_num += w * lit;
            iso_den += w;
        }
    }
    let (mut hor_num, mut hor_den) = (0.0, 0.0);
    for ia in 0..72 {
        let d = Vec3::from_azimuth_altitude((ia as f64 + 0.5) * 5.0, 3.0);
        let cos_i = d.dot(r.frame.normal);
        if cos_i <= 0.0 {
            continue;
        }
        let lit = 1.0 - shaded_area(r, shades, d, opaque, &mut proj, &mut a, &mut b, &mut outline) / r.frame.area;
        hor_num += cos_i * lit;
        hor_den += cos_i;
    }
    (if iso_den > 0.0 { iso_num / iso_den } else { 1.0 }, if hor_den > 0.0 { hor_num / hor_den } else { 1.0 })
}
