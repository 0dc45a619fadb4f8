//! Clothing insulation predicted from the outdoor temperature (Schiavon & Lee 2013).

/// Clothing insulation (clo) of office occupants from the outdoor air temperature at 06:00 (°C):
/// the model of Schiavon & Lee (2013, Building and Environment 59:250–260) adopted by ASHRAE 55
/// and by EnergyPlus (`ThermalComfort::DynamicClothingModel`, Engineering Reference "Dynamic
/// Clothing Model"):
///
/// | outdoor 06:00 | clo |
/// |---|---|
/// | below −5 °C | 1.0 |
/// | −5 °C to 5 °C | 0.818 − 0.0364 t |
/// | 5 °C to 26 °C | 10^(−0.1635 − 0.0066 t) |
/// | 26 °C and above | 0.46 |
///
/// Not rounded (pythermalcomfort rounds to 0.01; EnergyPlus does not). A NaN input gives NaN.
pub fn dynamic_clothing_ashrae55(outdoor_air_temperature_at_6am_c: f64) -> f64 {
    let t = outdoor_air_temperature_at_6am_c;
    if t < -5.0 {
        1.0
    } else if t < 5.0 {
        0.818 - 0.0364 * t
    } else if t < 26.0 {
        10f64.powf(-0.1635 - 0.0066 * t)
    } else if t >= 26.0 {
        0.46
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn breakpoints_and_values() {
        // Each branch by hand.
        assert_eq!(dynamic_clothing_ashrae55(-20.0), 1.0);
        assert_eq!(dynamic_clothing_ashrae55(-5.0), 0.818 + 0.0364 * 5.0);
        assert!((dynamic_clothing_ashrae55(0.0) - 0.818).abs() < 1e-12);
        assert!((dynamic_clothing_ashrae55(4.0) - (0.818 - 0.1456)).abs() < 1e-12);
        assert!((dynamic_clothing_ashrae55(20.0) - 10f64.powf(-0.2955)).abs() < 1e-12);
        assert_eq!(dynamic_clothing_ashrae55(26.0), 0.46);
        assert_eq!(dynamic_clothing_ashrae55(35.0), 0.46);
        assert!(dynamic_clothing_ashrae55(f64::NAN).is_nan());
        // pythermalcomfort's clo_tout documentation: 27 °C → 0.46, 25 °C → 0.47 (rounded to 0.01).
        assert!((dynamic_clothing_ashrae55(25.0) - 0.47).abs() < 0.005);
    }

    #[test]
    fn nearly_continuous_and_never_increasing() {
        // The published fit has small steps at its breakpoints: at −5 °C 1.0 → 1.0, at 5 °C
        // 0.6360 → 0.6361, at 26 °C 0.4623 → 0.46.
        let mut previous = f64::INFINITY;
        let mut t = -15.0;
        while t <= 35.0 {
            let clo = dynamic_clothing_ashrae55(t);
            assert!(clo <= previous + 1e-3, "clo rises at {t} °C");
            assert!((0.46..=1.0).contains(&clo));
            previous = clo;
            t += 0.05;
        }
        assert!((dynamic_clothing_ashrae55(4.9999) - dynamic_clothing_ashrae55(5.0)).abs() < 1e-3);
        assert!((dynamic_clothing_ashrae55(-5.0001) - dynamic_clothing_ashrae55(-5.0)).abs() < 1e-3);
    }
}
