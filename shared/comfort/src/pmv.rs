//! Fanger's Predicted Mean Vote and Predicted Percentage of Dissatisfied, ISO 7730:2005 Annex D.

/// Conditions of one occupant (ISO 7730 symbols in parentheses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PmvInputs {
    /// Air temperature (t_a; °C).
    pub air_temperature_c: f64,
    /// Mean radiant temperature (t̄_r; °C).
    pub mean_radiant_temperature_c: f64,
    /// Relative air velocity (v_ar; m/s).
    pub air_speed_m_s: f64,
    /// Relative humidity (%, 0–100); the water vapour pressure is derived from it as Annex D does.
    pub relative_humidity_pct: f64,
    /// Metabolic rate (M; met; 1 met = 58.15 W/m²).
    pub metabolic_rate_met: f64,
    /// Clothing insulation (I_cl; clo; 1 clo = 0.155 m²K/W).
    pub clothing_clo: f64,
    /// Effective mechanical power (W; met), usually 0.
    pub external_work_met: f64,
}

impl PmvInputs {
    /// Water vapour partial pressure (Pa) as ISO 7730 Annex D computes it:
    /// RH · 10 · exp(16.6536 − 4030.183 / (t_a + 235)), the saturation pressure in kPa.
    pub fn vapour_pressure_pa(&self) -> f64 {
        self.relative_humidity_pct * 10.0 * (16.6536 - 4030.183 / (self.air_temperature_c + 235.0)).exp()
    }

    /// Whether the inputs lie in the ranges ISO 7730 §4.2 recommends the PMV for: M 0.8–4 met,
    /// I_cl 0–2 clo, t_a 10–30 °C, t̄_r 10–40 °C, v_ar 0–1 m/s, p_a 0–2700 Pa. Outside them
    /// [`pmv_ppd`] still computes a value; this tells whether to trust it.
    pub fn within_iso_7730_range(&self) -> bool {
        (0.8..=4.0).contains(&self.metabolic_rate_met)
            && (0.0..=2.0).contains(&self.clothing_clo)
            && (10.0..=30.0).contains(&self.air_temperature_c)
            && (10.0..=40.0).contains(&self.mean_radiant_temperature_c)
            && (0.0..=1.0).contains(&self.air_speed_m_s)
            && (0.0..=2700.0).contains(&self.vapour_pressure_pa())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PmvResult {
    pub pmv: f64,
    /// Percent (5–100).
    pub ppd: f64,
    /// Clothing surface temperature found by the iteration (°C).
    pub clothing_surface_temperature_c: f64,
    /// Iterations the clothing temperature took.
    pub iterations: u32,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ComfortError {
    #[error("PMV input {name} = {value} is not a finite number in [{min}, {max}]")]
    InvalidInput { name: &'static str, value: f64, min: f64, max: f64 },
    #[error("the clothing surface temperature did not converge within {iterations} iterations")]
    NotConverged { iterations: u32 },
}

/// Iteration limit and tolerance of the Annex D program (on T_cl / 100, in K / 100).
const MAX_ITERATIONS: u32 = 150;
const TOLERANCE: f64 = 0.00015;

fn check(name: &'static str, value: f64, min: f64, max: f64) -> Result<(), ComfortError> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(ComfortError::InvalidInput { name, value, min, max })
    }
}

/// PPD (%) from PMV: 100 − 95 exp(−0.03353 PMV⁴ − 0.2179 PMV²) (ISO 7730 eq. 5).
pub fn ppd_from_pmv(pmv: f64) -> f64 {
    let p2 = pmv * pmv;
    100.0 - 95.0 * (-0.03353 * p2 * p2 - 0.2179 * p2).exp()
}

/// PMV and PPD by the ISO 7730:2005 Annex D program, step for step (same constants, first
/// guess, damped fixed-point iteration for the clothing surface temperature, tolerance and
/// iteration limit; 273 K, not 273.15, as in the standard).
///
/// Inputs are only rejected when they make no physical sense (non-finite; temperatures outside
/// −50 … 100 °C (radiant −50 … 150 °C); air speed outside 0 … 30 m/s; RH outside 0 … 100 %;
/// metabolic rate outside 0.1 … 10 met; clothing outside 0 … 5 clo; work below 0 or at least the
/// metabolic rate). See [`PmvInputs::within_iso_7730_range`] for the standard's range of validity.
/// No allocation.
pub fn pmv_ppd(inputs: &PmvInputs) -> Result<PmvResult, ComfortError> {
    let ta = inputs.air_temperature_c;
    let tr = inputs.mean_radiant_temperature_c;
    let var = inputs.air_speed_m_s;
    check("air_temperature_c", ta, -50.0, 100.0)?;
    check("mean_radiant_temperature_c", tr, -50.0, 150.0)?;
    check("air_speed_m_s", var, 0.0, 30.0)?;
    check("relative_humidity_pct", inputs.relative_humidity_pct, 0.0, 100.0)?;
    check("metabolic_rate_met", inputs.metabolic_rate_met, 0.1, 10.0)?;
    check("clothing_clo", inputs.clothing_clo, 0.0, 5.0)?;
    // Work must leave some metabolic heat (the standard's W < M).
    check("external_work_met", inputs.external_work_met, 0.0, inputs.metabolic_rate_met * (1.0 - 1e-9))?;

    let pa = inputs.vapour_pressure_pa();
    let icl = 0.155 * inputs.clothing_clo;
    let m = inputs.metabolic_rate_met * 58.15;
    let w = inputs.external_work_met * 58.15;
    let mw = m - w;
    // Clothing area factor.
    let fcl = if icl <= 0.078 { 1.0 + 1.29 * icl } else { 1.05 + 0.645 * icl };
    // Forced-convection heat transfer coefficient.
    let hcf = 12.1 * var.sqrt();
    let taa = ta + 273.0;
    let tra = tr + 273.0;
    // First guess of the clothing surface temperature (K).
    let tcla = taa + (35.5 - ta) / (3.5 * icl + 0.1);
    let p1 = icl * fcl;
    let p2 = p1 * 3.96;
    let p3 = p1 * 100.0;
    let p4 = p1 * taa;
    let p5 = 308.7 - 0.028 * mw + p2 * (tra / 100.0).powi(4);
    let mut xn = tcla / 100.0;
    let mut xf = tcla / 50.0;
    let mut hc = hcf;
    let mut iterations = 0;
    while (xn - xf).abs() > TOLERANCE {
        if iterations == MAX_ITERATIONS {
            return Err(ComfortError::NotConverged { iterations });
        }
        xf = (xf + xn) / 2.0;
        // Natural-convection coefficient (x^0.25 as two square roots: same value, much cheaper);
        // the larger of the two applies.
        let hcn = 2.38 * (100.0 * xf - taa).abs().sqrt().sqrt();
        hc = hcf.max(hcn);
        xn = (p5 + p4 * hc - p2 * xf.powi(4)) / (100.0 + p3 * hc);
        iterations += 1;
    }
    let tcl = 100.0 * xn - 273.0;
    // Heat losses: skin diffusion, sweating, latent and dry respiration, radiation, convection.
    let hl1 = 3.05 * 0.001 * (5733.0 - 6.99 * mw - pa);
    let hl2 = if mw > 58.15 { 0.42 * (mw - 58.15) } else { 0.0 };
    let hl3 = 1.7 * 0.00001 * m * (5867.0 - pa);
    let hl4 = 0.0014 * m * (34.0 - ta);
    let hl5 = 3.96 * fcl * (xn.powi(4) - (tra / 100.0).powi(4));
    let hl6 = fcl * hc * (tcl - ta);
    // Thermal sensation transfer coefficient.
    let ts = 0.303 * (-0.036 * m).exp() + 0.028;
    let pmv = ts * (mw - hl1 - hl2 - hl3 - hl4 - hl5 - hl6);
    Ok(PmvResult { pmv, ppd: ppd_from_pmv(pmv), clothing_surface_temperature_c: tcl, iterations })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(ta: f64, tr: f64, var: f64, rh: f64, met: f64, clo: f64) -> PmvInputs {
        PmvInputs {
            air_temperature_c: ta,
            mean_radiant_temperature_c: tr,
            air_speed_m_s: var,
            relative_humidity_pct: rh,
            metabolic_rate_met: met,
            clothing_clo: clo,
            external_work_met: 0.0,
        }
    }

    #[test]
    fn iso_7730_table_d1() {
        // ISO 7730:2005 Annex D, Table D.1 (PMV to two decimals, as printed). PPD to one decimal as
        // listed for the same rows in the CBE comfort tool's validation set (Tartarini et al.,
        // github.com/FedericoTartarini/validation-data-comfort-models, ts_pmv_ppd.json, source
        // "ISO 7730 2005"), which also leaves out the table's seventh row, as done here.
        // (t_a, t_r, v_ar, RH, M, I_cl) → (PMV, PPD)
        let table = [
            ((22.0, 22.0, 0.1, 60.0, 1.2, 0.5), (-0.75, 16.9)),
            ((27.0, 27.0, 0.1, 60.0, 1.2, 0.5), (0.77, 17.3)),
            ((27.0, 27.0, 0.3, 60.0, 1.2, 0.5), (0.44, 8.9)),
            ((23.5, 25.5, 0.1, 60.0, 1.2, 0.5), (-0.01, 5.0)),
            ((23.5, 25.5, 0.3, 60.0, 1.2, 0.5), (-0.55, 11.4)),
            ((19.0, 19.0, 0.1, 40.0, 1.2, 1.0), (-0.60, 12.5)),
            ((23.5, 23.5, 0.3, 40.0, 1.2, 1.0), (0.12, 5.3)),
            ((23.0, 21.0, 0.1, 40.0, 1.2, 1.0), (0.05, 5.1)),
            ((23.0, 21.0, 0.3, 40.0, 1.2, 1.0), (-0.16, 5.6)),
            ((22.0, 22.0, 0.1, 60.0, 1.6, 0.5), (0.05, 5.0)),
            ((27.0, 27.0, 0.1, 60.0, 1.6, 0.5), (1.17, 33.9)),
            ((27.0, 27.0, 0.3, 60.0, 1.6, 0.5), (0.95, 24.1)),
        ];
        for ((ta, tr, var, rh, met, clo), (pmv, ppd)) in table {
            let x = inputs(ta, tr, var, rh, met, clo);
            assert!(x.within_iso_7730_range());
            let r = pmv_ppd(&x).unwrap();
            assert!((r.pmv - pmv).abs() <= 0.015, "{x:?}: PMV {} vs {pmv}", r.pmv);
            assert!((r.ppd - ppd).abs() <= 0.06, "{x:?}: PPD {} vs {ppd}", r.ppd);
            assert!(r.iterations > 0 && r.iterations < 20);
        }
    }

    #[test]
    fn ashrae_55_comfort_zone_boundary_points() {
        // ASHRAE 55-2017 validation points (CBE comfort tool / ts_pmv_ppd.json, source "ASHRAE 55 2017"):
        // 1.1 met, 0.1 m/s, t_r = t_a, on the PMV = ±0.5 comfort-zone boundary; PMV published to one
        // decimal, PPD to one decimal. (t_a, RH, I_cl) → (PMV, PPD)
        let points = [
            ((19.6, 86.0, 1.0), (-0.5, 9.7)),
            ((23.9, 66.0, 1.0), (0.5, 9.8)),
            ((25.7, 15.0, 1.0), (0.5, 10.8)),
            ((21.2, 20.0, 1.0), (-0.5, 9.7)),
            ((23.6, 67.0, 0.5), (-0.5, 9.7)),
            ((26.8, 56.0, 0.5), (0.5, 10.6)),
            ((27.9, 13.0, 0.5), (0.5, 10.2)),
            ((24.7, 16.0, 0.5), (-0.5, 9.9)),
        ];
        for ((ta, rh, clo), (pmv, ppd)) in points {
            let r = pmv_ppd(&inputs(ta, ta, 0.1, rh, 1.1, clo)).unwrap();
            assert!((r.pmv - pmv).abs() <= 0.05, "{ta} °C {rh} % {clo} clo: PMV {} vs {pmv}", r.pmv);
            assert!((r.ppd - ppd).abs() <= 0.06, "{ta} °C {rh} % {clo} clo: PPD {} vs {ppd}", r.ppd);
        }
    }

    #[test]
    fn ppd_is_five_percent_at_neutral_and_symmetric() {
        assert!((ppd_from_pmv(0.0) - 5.0).abs() < 1e-12);
        assert!((ppd_from_pmv(0.7) - ppd_from_pmv(-0.7)).abs() < 1e-12);
        // ISO 7730 Figure 1: PMV ±0.5 ↔ PPD ≈ 10 %, ±0.7 ↔ ≈ 15 %.
        assert!((ppd_from_pmv(0.5) - 10.2).abs() < 0.1);
        assert!((ppd_from_pmv(0.7) - 15.3).abs() < 0.1);
    }

    #[test]
    fn warmer_is_higher_and_outside_range_still_computes() {
        let mut previous = f64::NEG_INFINITY;
        for ta in [12.0, 16.0, 20.0, 24.0, 28.0, 32.0] {
            let x = inputs(ta, ta, 0.1, 50.0, 1.1, 0.8);
            let pmv = pmv_ppd(&x).unwrap().pmv;
            assert!(pmv > previous);
            previous = pmv;
        }
        let hot = inputs(35.0, 35.0, 0.1, 50.0, 1.1, 0.5);
        assert!(!hot.within_iso_7730_range());
        assert!(pmv_ppd(&hot).unwrap().pmv > 2.0);
    }

    #[test]
    fn external_work_lowers_the_vote() {
        let mut x = inputs(22.0, 22.0, 0.1, 50.0, 1.6, 0.5);
        let without = pmv_ppd(&x).unwrap().pmv;
        x.external_work_met = 0.2;
        assert!(pmv_ppd(&x).unwrap().pmv < without);
    }

    #[test]
    fn nonsense_inputs_are_rejected_with_their_name() {
        let ok = inputs(22.0, 22.0, 0.1, 50.0, 1.2, 0.5);
        type Spoil = fn(&mut PmvInputs);
        let cases: [(Spoil, &str); 5] = [
            (|x| x.air_temperature_c = f64::NAN, "air_temperature_c"),
            (|x| x.relative_humidity_pct = 120.0, "relative_humidity_pct"),
            (|x| x.air_speed_m_s = -0.1, "air_speed_m_s"),
            (|x| x.clothing_clo = -1.0, "clothing_clo"),
            (|x| x.external_work_met = 1.2, "external_work_met"),
        ];
        for (spoil, field) in cases {
            let mut x = ok;
            spoil(&mut x);
            match pmv_ppd(&x) {
                Err(ComfortError::InvalidInput { name, .. }) => assert_eq!(name, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        let message = pmv_ppd(&inputs(22.0, 22.0, 0.1, 150.0, 1.2, 0.5)).unwrap_err().to_string();
        assert_eq!(message, "PMV input relative_humidity_pct = 150 is not a finite number in [0, 100]");
    }
}
