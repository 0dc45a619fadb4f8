//! Moist-air properties, with the formulas EnergyPlus's `Psychrometrics` module uses, so that an
//! embedded model and EnergyPlus agree on humidity.
//!
//! Units: temperatures °C, pressures Pa, humidity ratio kg water per kg dry air, relative humidity
//! in percent (0–100), enthalpy J/kg dry air, density kg moist air per m³.

/// Standard sea-level atmospheric pressure (Pa).
pub const STANDARD_PRESSURE_PA: f64 = 101_325.0;

/// Ratio of the molar masses of water vapour and dry air (ASHRAE Handbook of Fundamentals 2009,
/// ch. 1, eq. 22: W = 0.621945 p_w / (p − p_w)).
pub const MOLAR_MASS_RATIO: f64 = 0.621945;

const KELVIN: f64 = 273.15;

/// Saturation pressure of water vapour (Pa) over ice below 0 °C and over liquid water above:
/// Hyland & Wexler (1983), ASHRAE Handbook of Fundamentals 2009 ch. 1 eqs. 5 and 6, which is what
/// EnergyPlus's `PsyPsatFnTemp` evaluates. The formulas hold for −100 … 200 °C; the temperature is
/// clamped to that range. NaN in, NaN out.
pub fn saturation_vapour_pressure_pa(temperature_c: f64) -> f64 {
    if temperature_c.is_nan() {
        return f64::NAN;
    }
    let t = temperature_c.clamp(-100.0, 200.0) + KELVIN;
    let ln_p = if t < KELVIN {
        const C1: f64 = -5.674_535_9e3;
        const C2: f64 = 6.392_524_7;
        const C3: f64 = -9.677_843e-3;
        const C4: f64 = 6.221_570_1e-7;
        const C5: f64 = 2.074_782_5e-9;
        const C6: f64 = -9.484_024e-13;
        const C7: f64 = 4.163_501_9;
        C1 / t + C2 + t * (C3 + t * (C4 + t * (C5 + t * C6))) + C7 * t.ln()
    } else {
        const C8: f64 = -5.800_220_6e3;
        const C9: f64 = 1.391_499_3;
        const C10: f64 = -4.864_023_9e-2;
        const C11: f64 = 4.176_476_8e-5;
        const C12: f64 = -1.445_209_3e-8;
        const C13: f64 = 6.545_967_3;
        C8 / t + C9 + t * (C10 + t * (C11 + t * C12)) + C13 * t.ln()
    };
    ln_p.exp()
}

/// Humidity ratio of air whose water vapour has partial pressure `vapour_pressure_pa`.
pub fn humidity_ratio_from_vapour_pressure(vapour_pressure_pa: f64, pressure_pa: f64) -> f64 {
    MOLAR_MASS_RATIO * vapour_pressure_pa / (pressure_pa - vapour_pressure_pa)
}

/// Partial pressure of water vapour (Pa) at humidity ratio `w`.
pub fn vapour_pressure_from_humidity_ratio(w: f64, pressure_pa: f64) -> f64 {
    pressure_pa * w / (MOLAR_MASS_RATIO + w)
}

/// Humidity ratio at dry-bulb `temperature_c` and `relative_humidity_pct`.
pub fn humidity_ratio_from_relative_humidity(temperature_c: f64, relative_humidity_pct: f64, pressure_pa: f64) -> f64 {
    let p_w = relative_humidity_pct / 100.0 * saturation_vapour_pressure_pa(temperature_c);
    humidity_ratio_from_vapour_pressure(p_w, pressure_pa)
}

/// Relative humidity (%) of air at `temperature_c` with humidity ratio `w`. Above 100 % means
/// supersaturated; callers that need a physical value clamp it.
pub fn relative_humidity_from_humidity_ratio(temperature_c: f64, w: f64, pressure_pa: f64) -> f64 {
    100.0 * vapour_pressure_from_humidity_ratio(w, pressure_pa) / saturation_vapour_pressure_pa(temperature_c)
}

/// Humidity ratio of air whose dew point is `dew_point_c` (saturated at that temperature).
pub fn humidity_ratio_from_dew_point(dew_point_c: f64, pressure_pa: f64) -> f64 {
    humidity_ratio_from_vapour_pressure(saturation_vapour_pressure_pa(dew_point_c), pressure_pa)
}

/// Dew point (°C) of air with humidity ratio `w` (> 0): the temperature where the saturation
/// pressure equals the vapour pressure, by bisection on −100 … 200 °C (to 1e-6 K; not for hot loops).
pub fn dew_point_from_humidity_ratio(w: f64, pressure_pa: f64) -> f64 {
    let target = vapour_pressure_from_humidity_ratio(w, pressure_pa);
    let (mut lo, mut hi) = (-100.0, 200.0);
    if target.is_nan() || target <= saturation_vapour_pressure_pa(lo) {
        return lo;
    }
    if target >= saturation_vapour_pressure_pa(hi) {
        return hi;
    }
    while hi - lo > 1e-6 {
        let mid = 0.5 * (lo + hi);
        if saturation_vapour_pressure_pa(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Specific enthalpy of moist air (J/kg dry air), EnergyPlus `PsyHFnTdbW`:
/// 1004.84 t + W (2 500 940 + 1858.95 t).
pub fn enthalpy_j_kg(temperature_c: f64, w: f64) -> f64 {
    1.00484e3 * temperature_c + w.max(1.0e-5) * (2.50094e6 + 1.85895e3 * temperature_c)
}

/// Specific heat of moist air (J/kg K), EnergyPlus `PsyCpAirFnW`: 1004.84 + 1858.95 W.
pub fn specific_heat_j_kg_k(w: f64) -> f64 {
    1.00484e3 + 1.85895e3 * w.max(1.0e-5)
}

/// Latent heat carried by water vapour at `temperature_c` (J/kg), EnergyPlus `PsyHgAirFnWTdb`.
pub fn vapour_enthalpy_j_kg(temperature_c: f64) -> f64 {
    2.50094e6 + 1.85895e3 * temperature_c
}

/// Density of moist air (kg/m³), EnergyPlus `PsyRhoAirFnPbTdbW`: p / (287 T (1 + 1.6077687 W)).
pub fn density_kg_m3(pressure_pa: f64, temperature_c: f64, w: f64) -> f64 {
    pressure_pa / (287.0 * (temperature_c + KELVIN) * (1.0 + 1.607_768_7 * w.max(1.0e-16)))
}

/// Standard atmospheric pressure (Pa) at an elevation (m): ASHRAE Fundamentals 2009 ch. 1 eq. 3,
/// 101.325 (1 − 2.25577e-5 Z)^5.2559 kPa, as EnergyPlus's standard barometric pressure.
pub fn standard_pressure_pa(elevation_m: f64) -> f64 {
    STANDARD_PRESSURE_PA * (1.0 - 2.25577e-5 * elevation_m).powf(5.2559)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, relative: f64) -> bool {
        ((a - b) / b).abs() < relative
    }

    #[test]
    fn saturation_pressure_matches_steam_tables() {
        // Saturation pressure of water (IAPWS-95, as tabulated in ASHRAE Fundamentals 2009 ch. 1
        // Table 3): 20 °C 2339.3 Pa, 25 °C 3169.9 Pa, 50 °C 12 352 Pa, 100 °C 101 418 Pa;
        // over ice (Wagner et al. 2011 / ASHRAE Table 3): −20 °C 103.26 Pa.
        for (t, p) in [(20.0, 2339.3), (25.0, 3169.9), (50.0, 12_352.0), (100.0, 101_418.0), (-20.0, 103.26)] {
            let got = saturation_vapour_pressure_pa(t);
            assert!(close(got, p, 1e-3), "{t} °C: {got} Pa vs {p}");
        }
        // Ice and water branches meet at 0 °C (611.2 Pa; the triple point is 611.657 Pa at 0.01 °C).
        let below = saturation_vapour_pressure_pa(-1e-9);
        let above = saturation_vapour_pressure_pa(0.0);
        assert!(close(below, 611.2, 1e-3) && close(above, 611.2, 1e-3), "{below} {above}");
        assert!(saturation_vapour_pressure_pa(f64::NAN).is_nan());
    }

    #[test]
    fn humidity_conversions_round_trip() {
        let p = STANDARD_PRESSURE_PA;
        for (t, rh) in [(20.0, 50.0), (-5.0, 80.0), (30.0, 30.0), (22.0, 100.0)] {
            let w = humidity_ratio_from_relative_humidity(t, rh, p);
            assert!((relative_humidity_from_humidity_ratio(t, w, p) - rh).abs() < 1e-9);
            let dew = dew_point_from_humidity_ratio(w, p);
            assert!((humidity_ratio_from_dew_point(dew, p) - w).abs() < 1e-9);
            assert!(dew <= t + 1e-6);
        }
        // By hand: Hyland–Wexler gives 2338.8 Pa at 20 °C; at 50 %: p_w = 1169.4 Pa,
        // W = 0.621945 · 1169.4 / (101325 − 1169.4) = 0.0072617.
        let w = humidity_ratio_from_relative_humidity(20.0, 50.0, p);
        assert!(close(w, 0.0072617, 1e-4), "{w}");
        // Saturated air's dew point is its own temperature.
        let w_sat = humidity_ratio_from_relative_humidity(15.0, 100.0, p);
        assert!((dew_point_from_humidity_ratio(w_sat, p) - 15.0).abs() < 1e-5);
    }

    #[test]
    fn enthalpy_density_and_pressure_by_hand() {
        // 20 °C, W = 0.01: 1004.84·20 + 0.01·(2 500 940 + 1858.95·20) = 20 096.8 + 25 381.19 = 45 477.99 J/kg.
        assert!((enthalpy_j_kg(20.0, 0.01) - 45_477.99).abs() < 1e-6);
        // 101 325 Pa, 20 °C, W = 0.01: 101 325 / (287 · 293.15 · 1.016077687) = 1.185 27 kg/m³.
        assert!((density_kg_m3(101_325.0, 20.0, 0.01) - 101_325.0 / (287.0 * 293.15 * 1.016_077_687)).abs() < 1e-12);
        assert!(close(density_kg_m3(101_325.0, 20.0, 0.01), 1.18527, 1e-4));
        assert!((specific_heat_j_kg_k(0.01) - 1023.4295).abs() < 1e-9);
        // ASHRAE Fundamentals 2009 ch. 1 Table 1: 1000 m → 89.875 kPa; 0 m → 101.325 kPa.
        assert!(close(standard_pressure_pa(1000.0), 89_875.0, 1e-4));
        assert_eq!(standard_pressure_pa(0.0), STANDARD_PRESSURE_PA);
    }
}
