//! Materials and constructions: layer resistances and heat capacities of opaque constructions,
//! and the solar–optical and thermal properties of glazing systems.
//!
//! # Opaque constructions
//! `Material` (thickness, conductivity, density, specific heat), `Material:NoMass` and
//! `Material:AirGap` (a thermal resistance) are stacked outside → inside. The U-value is surface to
//! surface (no films), as EnergyPlus's "U-Factor no Film"; films are added by the zone model.
//!
//! # Glazing (`WindowMaterial:Glazing` with `SpectralAverage` data, `WindowMaterial:Gas`)
//! Angular properties follow EnergyPlus's treatment of spectral-average glass: each pane is taken
//! as an uncoated slab whose surface reflectance and internal transmittance are backed out of its
//! normal-incidence transmittance and reflectance; Fresnel's equations (both polarisations) and
//! Snell's law give the pane at any incidence angle, and the panes are combined with their
//! inter-reflections. Diffuse properties are the hemispherical (cos-weighted) averages.
//! Thermal: each gas gap conducts `k·Nu/d` (ISO 15099 vertical-cavity Nusselt number) plus the
//! linearised radiation between the panes. The centre-of-glass U-factor is reported at NFRC winter
//! conditions; SHGC = transmittance + inward-flowing fractions of the absorbed radiation.
//! `WindowMaterial:SimpleGlazingSystem` (U, SHGC given) is also accepted, with the clear-glass
//! angular shape scaled to its SHGC.

use super::epjson::{BuildingError, Document, Obj};

/// Layers with less heat capacity than this are treated as pure resistances (J/m²K): they store
/// nothing that matters at a 15-minute step and would only force shorter sub-steps.
pub const MIN_LAYER_CAPACITY_J_M2K: f64 = 500.0;

/// The stability/accuracy target for the discretisation: massive layers are split into sublayers no
/// thicker than the penetration depth of a one-hour temperature wave, sqrt(α · 3600 s).
const SUBLAYER_PERIOD_S: f64 = 3600.0;
const MAX_SUBLAYERS: usize = 4;

const SIGMA: f64 = 5.670374419e-8;

/// Surface roughness, which sets the SimpleCombined exterior coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Roughness {
    VeryRough,
    Rough,
    MediumRough,
    MediumSmooth,
    Smooth,
    VerySmooth,
}

impl Roughness {
    fn parse(s: &str) -> Option<Self> {
        Some(match s.to_ascii_lowercase().as_str() {
            "veryrough" => Self::VeryRough,
            "rough" => Self::Rough,
            "mediumrough" => Self::MediumRough,
            "mediumsmooth" => Self::MediumSmooth,
            "smooth" => Self::Smooth,
            "verysmooth" => Self::VerySmooth,
            _ => return None,
        })
    }

    /// EnergyPlus `SimpleCombined` exterior coefficient h = D + E·V + F·V² (W/m²K), with V the
    /// local wind speed at the surface (m/s). It includes long-wave exchange with sky, ground and
    /// air (ASHRAE Handbook of Fundamentals 1989 simple combined coefficients).
    pub fn simple_combined(self, wind_m_s: f64) -> f64 {
        let (d, e, f) = match self {
            Self::VeryRough => (11.58, 5.894, 0.0),
            Self::Rough => (12.49, 4.065, 0.028),
            Self::MediumRough => (10.79, 4.192, 0.0),
            Self::MediumSmooth => (8.23, 4.0, -0.057),
            Self::Smooth => (10.22, 3.1, 0.0),
            Self::VerySmooth => (8.23, 3.33, -0.036),
        };
        d + e * wind_m_s + f * wind_m_s * wind_m_s
    }
}

/// One layer of an opaque construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    pub material: String,
    /// m²K/W
    pub resistance: f64,
    /// J/m²K
    pub capacity: f64,
    /// m (0 for resistance-only layers)
    pub thickness: f64,
}

/// Face properties of an opaque construction (from its outermost and innermost layers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Face {
    pub solar_absorptance: f64,
    pub thermal_absorptance: f64,
    pub roughness: Roughness,
}

/// An opaque construction, discretised for the RC network.
#[derive(Debug, Clone, PartialEq)]
pub struct Opaque {
    pub name: String,
    pub layers: Vec<Layer>,
    pub outside: Face,
    pub inside: Face,
    /// Surface-to-surface resistance (m²K/W).
    pub resistance: f64,
    /// Total heat capacity (J/m²K).
    pub capacity: f64,
    /// Capacity of each mass node, outside → inside (J/m²K); empty for a massless construction.
    pub node_capacity: Vec<f64>,
    /// Resistances (m²K/W): outer face → node 0, node i → node i+1, last node → inner face.
    /// For a massless construction this holds the single face-to-face resistance.
    pub node_resistance: Vec<f64>,
}

impl Opaque {
    pub fn u_value(&self) -> f64 {
        1.0 / self.resistance
    }
    pub fn is_massless(&self) -> bool {
        self.node_capacity.is_empty()
    }
}

/// One glass pane's normal-incidence data.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pane {
    thickness: f64,
    conductivity: f64,
    tau0: f64,
    rho_front0: f64,
    rho_back0: f64,
    emissivity_front: f64,
    emissivity_back: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Gas {
    Air,
    Argon,
    Krypton,
    Xenon,
}

impl Gas {
    /// (conductivity a + bT, viscosity a + bT, specific heat a + bT, molar mass), ISO 15099 / EnergyPlus.
    fn props(self) -> ([f64; 2], [f64; 2], [f64; 2], f64) {
        match self {
            Self::Air => ([2.873e-3, 7.760e-5], [3.723e-6, 4.94e-8], [1002.737, 1.2324e-2], 28.97),
            Self::Argon => ([2.285e-3, 5.149e-5], [3.379e-6, 6.451e-8], [521.9285, 0.0], 39.948),
            Self::Krypton => ([9.443e-4, 2.826e-5], [2.213e-6, 7.777e-8], [248.0907, 0.0], 83.8),
            Self::Xenon => ([4.538e-4, 1.723e-5], [1.069e-6, 7.414e-8], [158.3397, 0.0], 131.3),
        }
    }

    /// Convective + conductive conductance of a vertical gap (W/m²K) at mean temperature `t_k`,
    /// pane temperature difference `dt` and gap height `height`.
    fn gap_conductance(self, gap: f64, t_k: f64, dt: f64, height: f64) -> f64 {
        let ([ka, kb], [ma, mb], [ca, cb], molar) = self.props();
        let k = ka + kb * t_k;
        let mu = ma + mb * t_k;
        let cp = ca + cb * t_k;
        let rho = 101_325.0 * molar * 1e-3 / (8.314_462_6 * t_k);
        let ra = rho * rho * gap.powi(3) * 9.81 * cp * dt.abs().max(0.1) / (mu * k * t_k);
        let nu1 = if ra > 5e4 {
            0.0673838 * ra.powf(1.0 / 3.0)
        } else if ra > 1e4 {
            0.028154 * ra.powf(0.4134)
        } else {
            1.0 + 1.7596678e-10 * ra.powf(2.2984755)
        };
        let nu2 = 0.242 * (ra / (height / gap)).powf(0.272);
        k / gap * nu1.max(nu2).max(1.0)
    }
}

/// Angular optics of a pane or a stack: transmittance, front and back reflectance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Optics {
    tau: f64,
    rho_f: f64,
    rho_b: f64,
}

/// Angles at which glazing properties are tabulated (degrees of incidence: 0, 10, …, 90).
pub const ANGLE_STEP_DEG: f64 = 10.0;
pub const ANGLES: usize = 10;

/// A glazing system as the zone model uses it.
#[derive(Debug, Clone, PartialEq)]
pub struct Glazing {
    pub name: String,
    /// Solar transmittance at incidence 0°, 10°, …, 90°.
    pub transmittance: [f64; ANGLES],
    /// Inward-flowing absorbed fraction (Σ N_j A_j) at the same angles.
    pub inward_absorbed: [f64; ANGLES],
    pub diffuse_transmittance: f64,
    pub diffuse_inward_absorbed: f64,
    /// Back-side (room-side) diffuse reflectance, for the interior solar distribution.
    pub diffuse_back_reflectance: f64,
    /// Back-side diffuse absorptance (all panes), for interior solar absorbed by the window.
    pub diffuse_back_absorptance: f64,
    /// Glass-to-glass resistance: panes + gaps, no films (m²K/W), at typical winter conditions.
    pub resistance: f64,
    /// Centre-of-glass U-factor at NFRC winter conditions, films included (W/m²K).
    pub u_factor_nfrc: f64,
    /// SHGC at normal incidence.
    pub shgc: f64,
    /// Room-side emissivity.
    pub inside_emissivity: f64,
}

impl Glazing {
    /// Linear interpolation in the angular tables; `cos_incidence` ≤ 0 gives 0.
    pub fn at(&self, table: &[f64; ANGLES], cos_incidence: f64) -> f64 {
        if cos_incidence <= 0.0 {
            return 0.0;
        }
        let deg = cos_incidence.min(1.0).acos().to_degrees();
        let x = deg / ANGLE_STEP_DEG;
        let i = (x.floor() as usize).min(ANGLES - 2);
        let f = x - i as f64;
        table[i] * (1.0 - f) + table[i + 1] * f
    }
}

/// A named construction, opaque or glazed.
#[derive(Debug, Clone, PartialEq)]
pub enum Construction {
    Opaque(Opaque),
    Glazing(Glazing),
}

fn construction_layers<'a>(c: &Obj<'a>) -> Result<Vec<&'a str>, BuildingError> {
    let mut layers = vec![c.str("outside_layer")?];
    for i in 2..=10 {
        if let Some(l) = c.str_opt(&format!("layer_{i}"))? {
            layers.push(l);
        }
    }
    Ok(layers)
}

/// Reads the construction `name` from the document.
pub fn read_construction(doc: &Document, name: &str) -> Result<Construction, BuildingError> {
    let c = doc
        .find("Construction", name)
        .ok_or_else(|| doc.model_error(format!("construction \"{name}\" is referenced but not defined")))?;
    let layers = construction_layers(&c)?;
    let glazing_layers = layers.iter().filter(|l| is_window_material(doc, l)).count();
    if glazing_layers == layers.len() {
        read_glazing(doc, &c, &layers).map(Construction::Glazing)
    } else if glazing_layers == 0 {
        read_opaque(doc, &c, &layers).map(Construction::Opaque)
    } else {
        Err(c.error("mixes window and opaque materials"))
    }
}

fn is_window_material(doc: &Document, name: &str) -> bool {
    ["WindowMaterial:Glazing", "WindowMaterial:Gas", "WindowMaterial:SimpleGlazingSystem"]
        .iter()
        .any(|t| doc.find(t, name).is_some())
}

fn face_of(o: &Obj) -> Result<Face, BuildingError> {
    let roughness = match o.str_opt("roughness")? {
        None => Roughness::MediumRough,
        Some(r) => {
            Roughness::parse(r).ok_or_else(|| o.field_error("roughness", format!("unknown roughness \"{r}\"")))?
        }
    };
    Ok(Face {
        solar_absorptance: o.num_or("solar_absorptance", 0.7)?,
        thermal_absorptance: o.num_or("thermal_absorptance", 0.9)?,
        roughness,
    })
}

fn read_opaque(doc: &Document, c: &Obj, names: &[&str]) -> Result<Opaque, BuildingError> {
    let mut layers = Vec::with_capacity(names.len());
    let mut faces = Vec::with_capacity(names.len());
    for (i, &lname) in names.iter().enumerate() {
        let field = if i == 0 { "outside_layer".to_string() } else { format!("layer_{}", i + 1) };
        if let Some(m) = doc.find("Material", lname) {
            let thickness = m.num("thickness")?;
            let k = m.num("conductivity")?;
            let rho = m.num("density")?;
            let cp = m.num("specific_heat")?;
            if thickness <= 0.0 || k <= 0.0 || rho <= 0.0 || cp <= 0.0 {
                return Err(m.error("thickness, conductivity, density and specific heat must be positive"));
            }
            layers.push(Layer {
                material: m.name.to_string(),
                resistance: thickness / k,
                capacity: rho * cp * thickness,
                thickness,
            });
            faces.push(Some(face_of(&m)?));
        } else if let Some(m) = doc.find("Material:NoMass", lname) {
            let r = m.num("thermal_resistance")?;
            if r <= 0.0 {
                return Err(m.field_error("thermal_resistance", "must be positive"));
            }
            layers.push(Layer { material: m.name.to_string(), resistance: r, capacity: 0.0, thickness: 0.0 });
            faces.push(Some(face_of(&m)?));
        } else if let Some(m) = doc.find("Material:AirGap", lname) {
            let r = m.num("thermal_resistance")?;
            if r <= 0.0 {
                return Err(m.field_error("thermal_resistance", "must be positive"));
            }
            layers.push(Layer { material: m.name.to_string(), resistance: r, capacity: 0.0, thickness: 0.0 });
            faces.push(None);
        } else {
            return Err(c.field_error(
                &field,
                format!("material \"{lname}\" is not a Material, Material:NoMass or Material:AirGap"),
            ));
        }
    }
    let outside = faces[0].ok_or_else(|| c.error("an air gap cannot be the outside layer"))?;
    let inside = faces[faces.len() - 1].ok_or_else(|| c.error("an air gap cannot be the inside layer"))?;
    let resistance: f64 = layers.iter().map(|l| l.resistance).sum();
    let capacity: f64 = layers.iter().map(|l| l.capacity).sum();
    let (node_capacity, node_resistance) = discretise(&layers);
    Ok(Opaque {
        name: c.name.to_string(),
        layers,
        outside,
        inside,
        resistance,
        capacity,
        node_capacity,
        node_resistance,
    })
}

/// Lumps the layers into mass nodes (one per sublayer of each massive layer) joined by resistances.
fn discretise(layers: &[Layer]) -> (Vec<f64>, Vec<f64>) {
    let mut caps = Vec::new();
    let mut res = Vec::new();
    let mut pending = 0.0; // resistance accumulated since the last node
    for l in layers {
        if l.capacity < MIN_LAYER_CAPACITY_J_M2K || l.thickness <= 0.0 {
            pending += l.resistance;
            continue;
        }
        let diffusivity = l.thickness / l.resistance / (l.capacity / l.thickness);
        let depth = (diffusivity * SUBLAYER_PERIOD_S).sqrt();
        let n = ((l.thickness / depth).ceil() as usize).clamp(1, MAX_SUBLAYERS);
        let (r, c) = (l.resistance / n as f64, l.capacity / n as f64);
        for _ in 0..n {
            res.push(pending + r / 2.0);
            caps.push(c);
            pending = r / 2.0;
        }
    }
    res.push(pending);
    (caps, res)
}

fn read_glazing(doc: &Document, c: &Obj, names: &[&str]) -> Result<Glazing, BuildingError> {
    if names.len() == 1
        && let Some(s) = doc.find("WindowMaterial:SimpleGlazingSystem", names[0])
    {
        return simple_glazing(c.name, &s);
    }
    let mut panes = Vec::new();
    let mut gases = Vec::new();
    for (i, &lname) in names.iter().enumerate() {
        let expect_pane = i % 2 == 0;
        if let Some(g) = doc.find("WindowMaterial:Glazing", lname) {
            if !expect_pane {
                return Err(c.error(format!("layer {} (\"{lname}\") should be a gas between two panes", i + 1)));
            }
            if let Some(t) = g.str_opt("optical_data_type")?
                && !t.eq_ignore_ascii_case("SpectralAverage")
            {
                return Err(
                    g.field_error("optical_data_type", format!("only SpectralAverage is supported, found \"{t}\""))
                );
            }
            let tau0 = g.num("solar_transmittance_at_normal_incidence")?;
            let rho_front0 = g.num("front_side_solar_reflectance_at_normal_incidence")?;
            let rho_back0 = g.num("back_side_solar_reflectance_at_normal_incidence")?;
            if !(0.0..1.0).contains(&tau0) || tau0 + rho_front0 >= 1.0 || tau0 + rho_back0 >= 1.0 {
                return Err(g.error("transmittance + reflectance must stay below 1"));
            }
            panes.push(Pane {
                thickness: g.num("thickness")?,
                conductivity: g.num_or("conductivity", 0.9)?,
                tau0,
                rho_front0,
                rho_back0,
                emissivity_front: g.num_or("front_side_infrared_hemispherical_emissivity", 0.84)?,
                emissivity_back: g.num_or("back_side_infrared_hemispherical_emissivity", 0.84)?,
            });
        } else if let Some(g) = doc.find("WindowMaterial:Gas", lname) {
            if expect_pane {
                return Err(c.error(format!("layer {} (\"{lname}\") should be a glass pane", i + 1)));
            }
            let gas = match g.str("gas_type")?.to_ascii_lowercase().as_str() {
                "air" => Gas::Air,
                "argon" => Gas::Argon,
                "krypton" => Gas::Krypton,
                "xenon" => Gas::Xenon,
                other => {
                    return Err(g.field_error("gas_type", format!("unsupported gas \"{other}\"")));
                }
            };
            gases.push((gas, g.num("thickness")?));
        } else {
            return Err(
                c.error(format!("window layer \"{lname}\" is not a WindowMaterial:Glazing or WindowMaterial:Gas"))
            );
        }
    }
    if panes.len() != gases.len() + 1 {
        return Err(c.error("a glazing system must start and end with a glass pane"));
    }
    Ok(glazing_system(c.name, &panes, &gases))
}

/// Surface reflectance r and internal transmittance x of an uncoated slab from its normal-incidence
/// transmittance and reflectance (EnergyPlus `TransAndReflAtPhi`).
fn slab_parameters(tau0: f64, rho0: f64) -> (f64, f64) {
    let beta = tau0 * tau0 - rho0 * rho0 + 2.0 * rho0 + 1.0;
    let r = (beta - (beta * beta - 4.0 * (2.0 - rho0) * rho0).max(0.0).sqrt()) / (2.0 * (2.0 - rho0));
    let x = if r > 0.0 && tau0 > 0.0 { ((rho0 - r) / (r * tau0)).clamp(1e-9, 1.0) } else { 1.0 };
    (r, x)
}

/// A slab at incidence angle `phi` (radians): (transmittance, reflectance), polarisation-averaged.
fn slab_at(tau0: f64, rho0: f64, phi: f64) -> (f64, f64) {
    if tau0 <= 0.0 {
        return (0.0, rho0);
    }
    let (r0, x0) = slab_parameters(tau0, rho0);
    let n = (1.0 + r0.sqrt()) / (1.0 - r0.sqrt());
    let (s, c) = phi.sin_cos();
    let sin_t = s / n;
    let cos_t = (1.0 - sin_t * sin_t).sqrt();
    let x = x0.powf(1.0 / cos_t);
    let rs = ((c - n * cos_t) / (c + n * cos_t)).powi(2);
    let rp = ((n * c - cos_t) / (n * c + cos_t)).powi(2);
    let slab = |r: f64| {
        let d = 1.0 - r * r * x * x;
        ((1.0 - r) * (1.0 - r) * x / d, r + r * (1.0 - r) * (1.0 - r) * x * x / d)
    };
    let (ts, rs_) = slab(rs);
    let (tp, rp_) = slab(rp);
    // Reflectance at normal incidence must reproduce the data; scale for coated (asymmetric) sides.
    (0.5 * (ts + tp), 0.5 * (rs_ + rp_))
}

fn pane_at(p: &Pane, phi: f64) -> Optics {
    let (tau, rho_f) = slab_at(p.tau0, p.rho_front0, phi);
    let (_, rho_b) = slab_at(p.tau0, p.rho_back0, phi);
    Optics { tau, rho_f, rho_b }
}

/// Transmittance and per-pane absorptance of a stack at angle `phi`.
fn stack_at(panes: &[Pane], phi: f64, absorbed: &mut [f64]) -> f64 {
    let optics: Vec<Optics> = panes.iter().map(|p| pane_at(p, phi)).collect();
    let combine = |a: Optics, b: Optics| {
        let d = 1.0 - a.rho_b * b.rho_f;
        Optics {
            tau: a.tau * b.tau / d,
            rho_f: a.rho_f + a.tau * a.tau * b.rho_f / d,
            rho_b: b.rho_b + b.tau * b.tau * a.rho_b / d,
        }
    };
    let identity = Optics { tau: 1.0, rho_f: 0.0, rho_b: 0.0 };
    let total = optics.iter().copied().fold(identity, combine);
    for j in 0..panes.len() {
        let outer = optics[..j].iter().copied().fold(identity, combine);
        let inner = optics[j + 1..].iter().copied().fold(identity, combine);
        let with_j = combine(optics[j], inner);
        let forward = outer.tau / (1.0 - outer.rho_b * with_j.rho_f);
        let backward = forward * optics[j].tau * inner.rho_f / (1.0 - optics[j].rho_b * inner.rho_f);
        let a_f = 1.0 - optics[j].tau - optics[j].rho_f;
        let a_b = 1.0 - optics[j].tau - optics[j].rho_b;
        absorbed[j] = forward * a_f + backward * a_b;
    }
    total.tau
}

/// Interior convective film on vertical glass for reporting conditions (W/m²K): EnergyPlus's
/// "Simple" vertical value, so that the reported U-factor is comparable with the model's films.
const H_IN_CONVECTIVE: f64 = 3.076;

fn glazing_system(name: &str, panes: &[Pane], gases: &[(Gas, f64)]) -> Glazing {
    // Thermal resistances of panes and gaps at typical winter conditions (gap mean 5 °C, 15 K across).
    let gap_conductance = |i: usize, t_mean_k: f64, dt: f64| {
        let (gas, d) = gases[i];
        let e1 = panes[i].emissivity_back;
        let e2 = panes[i + 1].emissivity_front;
        let h_rad = 4.0 * SIGMA * t_mean_k.powi(3) / (1.0 / e1 + 1.0 / e2 - 1.0);
        gas.gap_conductance(d, t_mean_k, dt, 1.0) + h_rad
    };
    let glass_r: f64 = panes.iter().map(|p| p.thickness / p.conductivity).sum();
    let gaps_r: f64 = (0..gases.len()).map(|i| 1.0 / gap_conductance(i, 278.15, 15.0)).sum();
    let resistance = glass_r + gaps_r;

    // NFRC winter: outdoor −18 °C, exterior combined film 26 W/m²K; indoor 21 °C.
    let e_in = panes[panes.len() - 1].emissivity_back;
    let h_in = H_IN_CONVECTIVE + 4.0 * SIGMA * e_in * 285.0f64.powi(3);
    let h_out = 26.0;
    let u_factor_nfrc = 1.0 / (1.0 / h_out + resistance + 1.0 / h_in);

    // Inward-flowing fraction of heat absorbed in pane j: resistance outside of it over the total.
    let total_r = 1.0 / h_out + resistance + 1.0 / h_in;
    let mut r_out = 1.0 / h_out;
    let mut inward = Vec::with_capacity(panes.len());
    for (j, p) in panes.iter().enumerate() {
        let half = p.thickness / p.conductivity / 2.0;
        inward.push((r_out + half) / total_r);
        r_out += 2.0 * half;
        if j < gases.len() {
            r_out += 1.0 / gap_conductance(j, 278.15, 15.0);
        }
    }

    let mut absorbed = vec![0.0; panes.len()];
    let mut transmittance = [0.0; ANGLES];
    let mut inward_absorbed = [0.0; ANGLES];
    for k in 0..ANGLES {
        // 90° is grazing: transmittance 0 by definition; evaluate just short of it.
        let deg = (k as f64 * ANGLE_STEP_DEG).min(89.9);
        transmittance[k] = if k == ANGLES - 1 { 0.0 } else { stack_at(panes, deg.to_radians(), &mut absorbed) };
        inward_absorbed[k] = if k == ANGLES - 1 { 0.0 } else { absorbed.iter().zip(&inward).map(|(a, n)| a * n).sum() };
    }
    // Hemispherical averages: ∫ f(φ) 2 sinφ cosφ dφ, midpoint rule over 90 one-degree bands.
    let (mut tdif, mut adif) = (0.0, 0.0);
    let (mut rb_dif, mut ab_dif) = (0.0, 0.0);
    let reversed: Vec<Pane> =
        panes.iter().rev().map(|p| Pane { rho_front0: p.rho_back0, rho_back0: p.rho_front0, ..*p }).collect();
    let mut absorbed_back = vec![0.0; panes.len()];
    for i in 0..90 {
        let phi = (i as f64 + 0.5).to_radians();
        let w = 2.0 * phi.sin() * phi.cos() * 1f64.to_radians();
        tdif += w * stack_at(panes, phi, &mut absorbed);
        adif += w * absorbed.iter().zip(&inward).map(|(a, n)| a * n).sum::<f64>();
        let tb = stack_at(&reversed, phi, &mut absorbed_back);
        let ab: f64 = absorbed_back.iter().sum();
        ab_dif += w * ab;
        rb_dif += w * (1.0 - tb - ab);
    }
    Glazing {
        name: name.to_string(),
        shgc: transmittance[0] + inward_absorbed[0],
        transmittance,
        inward_absorbed,
        diffuse_transmittance: tdif,
        diffuse_inward_absorbed: adif,
        diffuse_back_reflectance: rb_dif,
        diffuse_back_absorptance: ab_dif,
        resistance,
        u_factor_nfrc,
        inside_emissivity: e_in,
    }
}

fn simple_glazing(name: &str, s: &Obj) -> Result<Glazing, BuildingError> {
    let u = s.num("u_factor")?;
    let shgc = s.num("solar_heat_gain_coefficient")?;
    if !(0.0..1.0).contains(&shgc) || u <= 0.0 {
        return Err(s.error("U-factor must be positive and SHGC within (0, 1)"));
    }
    // Angular shape of a clear double pane, scaled to the given SHGC (a documented simplification
    // of EnergyPlus's simple-glazing curves).
    let clear = Pane {
        thickness: 0.003,
        conductivity: 0.9,
        tau0: 0.837,
        rho_front0: 0.075,
        rho_back0: 0.075,
        emissivity_front: 0.84,
        emissivity_back: 0.84,
    };
    let shape = glazing_system(name, &[clear, clear], &[(Gas::Air, 0.0127)]);
    let scale = shgc / shape.shgc;
    let h_in = H_IN_CONVECTIVE + 4.0 * SIGMA * 0.84 * 285.0f64.powi(3);
    let resistance = (1.0 / u - 1.0 / 26.0 - 1.0 / h_in).max(0.002);
    Ok(Glazing {
        name: name.to_string(),
        transmittance: shape.transmittance.map(|t| t * scale),
        inward_absorbed: shape.inward_absorbed.map(|t| t * scale),
        diffuse_transmittance: shape.diffuse_transmittance * scale,
        diffuse_inward_absorbed: shape.diffuse_inward_absorbed * scale,
        diffuse_back_reflectance: shape.diffuse_back_reflectance,
        diffuse_back_absorptance: shape.diffuse_back_absorptance,
        resistance,
        u_factor_nfrc: u,
        shgc,
        inside_emissivity: 0.84,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = include_str!("../../../data/energyplus/5ZoneAutoDXVAV_25.2.epJSON");

    fn doc() -> Document {
        Document::parse("5ZoneAutoDXVAV_25.2.epJSON", FILE, None).unwrap()
    }

    fn opaque(name: &str) -> Opaque {
        match read_construction(&doc(), name).unwrap() {
            Construction::Opaque(o) => o,
            other => panic!("{other:?}"),
        }
    }

    fn glazing(name: &str) -> Glazing {
        match read_construction(&doc(), name).unwrap() {
            Construction::Glazing(g) => g,
            other => panic!("{other:?}"),
        }
    }

    // Expected U-values ("U-Factor no Film") and window figures are EnergyPlus 25.2's envelope
    // summary (tabular report "Envelope Summary") for this building file.
    #[test]
    fn opaque_u_values_match_energyplus() {
        for (name, u) in
            [("WALL-1", 0.408), ("ROOF-1", 0.282), ("FLOOR-SLAB-1", 2.249), ("INT-WALL-1", 2.811), ("CLNG-1", 1.533)]
        {
            let c = opaque(name);
            assert!((c.u_value() - u).abs() < 0.001, "{name}: {} vs {u}", c.u_value());
            let r_nodes: f64 = c.node_resistance.iter().sum();
            assert!((r_nodes - c.resistance).abs() < 1e-12, "{name}: node resistances must add up");
            let c_nodes: f64 = c.node_capacity.iter().sum();
            let c_massive: f64 =
                c.layers.iter().filter(|l| l.capacity >= MIN_LAYER_CAPACITY_J_M2K).map(|l| l.capacity).sum();
            assert!((c_nodes - c_massive).abs() < 1e-6);
        }
        assert!(opaque("CLNG-1").is_massless());
        // The slab is 10 cm of concrete: split into sublayers (a one-hour wave penetrates ~5 cm).
        assert_eq!(opaque("FLOOR-SLAB-1").node_capacity.len(), 3);
        assert_eq!(opaque("WALL-1").outside.roughness, Roughness::MediumSmooth);
    }

    #[test]
    fn glazing_matches_energyplus_u_factor_and_shgc() {
        // EnergyPlus: Dbl Clr 3mm/13mm Air U 2.720, SHGC 0.764; Sgl Grey 3mm U 5.894, SHGC 0.716.
        let d = glazing("Dbl Clr 3mm/13mm Air");
        assert!((d.u_factor_nfrc - 2.720).abs() < 0.15, "double U {}", d.u_factor_nfrc);
        assert!((d.shgc - 0.764).abs() < 0.02, "double SHGC {}", d.shgc);
        // Normal transmittance of two 0.837 panes with ρ = 0.075: 0.837² / (1 − 0.075²).
        assert!((d.transmittance[0] - 0.837f64.powi(2) / (1.0 - 0.075f64.powi(2))).abs() < 1e-3);
        let s = glazing("Sgl Grey 3mm");
        assert!((s.u_factor_nfrc - 5.894).abs() < 0.3, "single U {}", s.u_factor_nfrc);
        assert!((s.shgc - 0.716).abs() < 0.02, "single SHGC {}", s.shgc);
        assert!((s.transmittance[0] - 0.626).abs() < 1e-3);
    }

    #[test]
    fn transmittance_falls_with_incidence_angle() {
        let d = glazing("Dbl Clr 3mm/13mm Air");
        for k in 1..ANGLES {
            assert!(d.transmittance[k] <= d.transmittance[k - 1] + 1e-12);
        }
        // Clear glass keeps most of its transmittance to ~50° and falls steeply after 60°.
        assert!(d.transmittance[5] / d.transmittance[0] > 0.9);
        assert!(d.transmittance[8] / d.transmittance[0] < 0.6);
        assert!(d.diffuse_transmittance < d.transmittance[0] && d.diffuse_transmittance > 0.5 * d.transmittance[0]);
        assert_eq!(d.at(&d.transmittance, 1.0), d.transmittance[0]);
        assert_eq!(d.at(&d.transmittance, -0.2), 0.0);
    }

    #[test]
    fn slab_parameters_reproduce_the_normal_data() {
        let (tau0, rho0) = (0.837, 0.075);
        let (t, r) = slab_at(tau0, rho0, 0.0);
        assert!((t - tau0).abs() < 1e-9 && (r - rho0).abs() < 1e-9, "{t} {r}");
    }

    #[test]
    fn a_missing_material_is_named() {
        let d = Document::parse("x", r#"{"Construction": {"C": {"outside_layer": "NOPE"}}}"#, None).unwrap();
        let e = read_construction(&d, "C").unwrap_err().to_string();
        assert!(e.contains("Construction \"C\"") && e.contains("NOPE") && e.contains("outside_layer"), "{e}");
    }
}
