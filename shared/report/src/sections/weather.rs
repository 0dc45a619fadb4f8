//! The weather the run saw: outdoor temperature and the sun.

use super::Section;
use crate::{Color, Context, Mark, ReportError};
use mb2c_msgs::Environment;

pub struct Weather;

impl Section for Weather {
    fn id(&self) -> &'static str {
        "weather"
    }
    fn title(&self) -> &'static str {
        "Weather"
    }
    fn render(&self, ctx: &Context) -> Result<Option<String>, ReportError> {
        let run = ctx.primary();
        let step = run.step_s();
        // An observation's environment is that of the step just ended: drawn at the step's middle.
        let series = |f: fn(&Environment) -> f64| -> Vec<(f64, f64)> {
            run.observations
                .iter()
                .filter(|o| o.stamp.step > 0)
                .map(|o| (ctx.x(o.stamp.sim_time_s) - ctx.x(step) / 2.0, f(&o.environment.environment)))
                .collect()
        };
        let outdoor = series(|e| e.outdoor_temperature_c);
        let (lo, hi) =
            outdoor.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        let mut temperature = ctx
            .plot("weather-temperature", format!("Outdoor air temperature ({})", run.building.weather), "°C")
            .mark(Mark::line("outdoor dry-bulb", Color(90, 60, 160), 1, outdoor));
        temperature.height = 200;
        temperature.note = Some(format!("from {lo:.1} °C to {hi:.1} °C"));
        let mut sun = ctx
            .plot("weather-sun", "Sun", "W/m²")
            .mark(Mark::line("direct normal", Color(240, 150, 0), 1, series(|e| e.direct_solar_w_m2)))
            .mark(Mark::line("diffuse horizontal", Color(120, 160, 200), 1, series(|e| e.diffuse_solar_w_m2)));
        sun.height = 180;
        Ok(Some(format!("{}{}", temperature.to_html()?, sun.to_html()?)))
    }
}
