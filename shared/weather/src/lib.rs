//! EPW weather files and solar geometry.
//!
//! - [`Epw`]: a parsed, validated EnergyPlus weather year (TMY3 files), with the site's
//!   [`Location`], the hourly records ([`WeatherHour`]) and [`Epw::sample`], the weather at any
//!   instant interpolated the way EnergyPlus does for sub-hourly time steps. Two files are built in
//!   ([`Epw::builtin`]: `chicago`, `fresno`).
//! - [`solar`]: sun position (NOAA algorithm), incidence on a surface, and beam/sky/ground
//!   irradiance with the Perez 1990 sky as EnergyPlus computes it.
//!
//! Time convention everywhere: hours since 1 January 00:00 local standard time of a 365-day year
//! (`hour_of_year` 0.0 is that midnight, 24.0 the next one). EPW hour `h` of a day is the hour
//! ending at `h`:00, so the record of 1 January hour 1 covers `[0, 1)` and its instantaneous values
//! are those at 1.0.

mod epw;
pub mod solar;

pub use epw::{
    DATA_FIELDS, Epw, EpwError, EpwProblem, FIELD_NAMES, FillCount, GroundTemperatures, HOURS_PER_YEAR, Location,
    MAX_FILLED_GAP_HOURS, WeatherHour, WeatherSample, Weekday, field,
};
pub use solar::{SunPosition, SurfaceIrradiance, incidence_cos, sun_position, surface_irradiance};
