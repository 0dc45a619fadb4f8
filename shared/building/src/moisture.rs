//! Moisture balance of a zone's air: humidity ratio W (kg water / kg dry air), implicit per
//! sub-step, from supply air, infiltration, return air from other zones (the plenum) and latent gains.
//!
//!   M·(W − W_old)/Δt = Σ ṁ_in·(W_in − W) + ṁ_latent
//!
//! with M the zone's dry-air mass. Surfaces neither store nor release moisture (EnergyPlus's
//! default for this building: no moisture buffering model). Relative humidity follows from W and
//! the air temperature at the site pressure; it is capped at 100 % in reports.

/// New humidity ratio after `dt` s. `inflows` are (mass flow kg/s, humidity ratio) pairs;
/// `latent_kg_s` is water vapour added by people and equipment.
pub fn step(
    w_old: f64,
    dry_air_kg: f64,
    dt: f64,
    inflows: impl IntoIterator<Item = (f64, f64)>,
    latent_kg_s: f64,
) -> f64 {
    let c = dry_air_kg / dt;
    let (mut a, mut r) = (c, c * w_old + latent_kg_s);
    for (m, w) in inflows {
        a += m;
        r += m * w;
    }
    (r / a).max(1e-6)
}

/// Latent heat of vaporisation used to turn latent gains (W) into vapour (kg/s): EnergyPlus's
/// `PsyHfgAirFnWTdb`-style value at the zone temperature (J/kg).
pub fn vaporisation_enthalpy(air_c: f64) -> f64 {
    2.50094e6 + 1.85895e3 * air_c - 4.186e3 * air_c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tends_to_the_inflow_humidity_and_rises_with_latent_gains() {
        let mut w = 0.010;
        for _ in 0..1000 {
            w = step(w, 300.0, 60.0, [(0.5, 0.006)], 0.0);
        }
        assert!((w - 0.006).abs() < 1e-9);
        let with_people = step(0.006, 300.0, 60.0, [(0.5, 0.006)], 1e-4);
        assert!(with_people > 0.006);
        // Steady state with a latent source: W = W_in + latent / flow.
        let mut w = 0.006;
        for _ in 0..1000 {
            w = step(w, 300.0, 60.0, [(0.5, 0.006)], 1e-4);
        }
        assert!((w - (0.006 + 1e-4 / 0.5)).abs() < 1e-9);
    }
}
