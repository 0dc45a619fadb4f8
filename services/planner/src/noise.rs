//! Per-dimension standard deviations of the sampling distributions.

use crate::plan::PlanError;

/// Standard deviation (°C) of the perturbation of each action dimension.
#[derive(Debug, Clone, PartialEq)]
pub enum NoiseStd {
    /// The same σ for every setpoint.
    Uniform(f64),
    /// One σ for the heating setpoints, one for the cooling setpoints, of every zone.
    HeatingCooling { heating_c: f64, cooling_c: f64 },
    /// One σ per action dimension (`2 × zones`, zone-major heating then cooling).
    PerDimension(Vec<f64>),
}

impl NoiseStd {
    /// The σ of each of the `2 × zones` action dimensions; each must be finite and ≥ 0, and at
    /// least one positive.
    pub fn resolve(&self, zones: usize, field: &'static str) -> Result<Vec<f64>, PlanError> {
        let action = 2 * zones;
        let sigma = match self {
            Self::Uniform(s) => vec![*s; action],
            Self::HeatingCooling { heating_c, cooling_c } => {
                (0..action).map(|i| if i % 2 == 0 { *heating_c } else { *cooling_c }).collect()
            }
            Self::PerDimension(v) => {
                if v.len() != action {
                    return Err(PlanError::config(
                        field,
                        format!("{} values for {action} action dimensions ({zones} zones)", v.len()),
                    ));
                }
                v.clone()
            }
        };
        if let Some(i) = sigma.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(PlanError::config(field, format!("dimension {i}: {} is not a finite σ ≥ 0", sigma[i])));
        }
        if sigma.iter().all(|&s| s == 0.0) {
            return Err(PlanError::config(field, "every σ is zero: nothing would be explored"));
        }
        Ok(sigma)
    }
}
