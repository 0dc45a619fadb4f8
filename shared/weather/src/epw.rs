//! EnergyPlus weather (EPW) files: parsing, validation, missing values, and sampling at any instant.

use std::fmt;
use std::path::Path;

use crate::solar::{self, SunPosition};

/// Hourly records in a (365-day) EPW year.
pub const HOURS_PER_YEAR: usize = 8760;
/// Fields in an EPW data row.
pub const DATA_FIELDS: usize = 35;
/// Longest run of consecutive missing hours that is filled by interpolation; longer gaps are errors.
pub const MAX_FILLED_GAP_HOURS: usize = 24;

const DAYS_IN_MONTH: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
const HEADER_LINES: usize = 8;
const HEADER_KEYWORDS: [&str; HEADER_LINES] = [
    "LOCATION",
    "DESIGN CONDITIONS",
    "TYPICAL/EXTREME PERIODS",
    "GROUND TEMPERATURES",
    "HOLIDAYS/DAYLIGHT SAVINGS",
    "COMMENTS 1",
    "COMMENTS 2",
    "DATA PERIODS",
];

/// The EPW data fields in file order, named as in the EnergyPlus Auxiliary Programs manual
/// ("EnergyPlus Weather File (EPW) Data Dictionary").
pub const FIELD_NAMES: [&str; DATA_FIELDS] = [
    "Year",
    "Month",
    "Day",
    "Hour",
    "Minute",
    "Data Source and Uncertainty Flags",
    "Dry Bulb Temperature",
    "Dew Point Temperature",
    "Relative Humidity",
    "Atmospheric Station Pressure",
    "Extraterrestrial Horizontal Radiation",
    "Extraterrestrial Direct Normal Radiation",
    "Horizontal Infrared Radiation Intensity",
    "Global Horizontal Radiation",
    "Direct Normal Radiation",
    "Diffuse Horizontal Radiation",
    "Global Horizontal Illuminance",
    "Direct Normal Illuminance",
    "Diffuse Horizontal Illuminance",
    "Zenith Luminance",
    "Wind Direction",
    "Wind Speed",
    "Total Sky Cover",
    "Opaque Sky Cover",
    "Visibility",
    "Ceiling Height",
    "Present Weather Observation",
    "Present Weather Codes",
    "Precipitable Water",
    "Aerosol Optical Depth",
    "Snow Depth",
    "Days Since Last Snowfall",
    "Albedo",
    "Liquid Precipitation Depth",
    "Liquid Precipitation Quantity",
];

/// Indices into a data row (see [`FIELD_NAMES`]).
pub mod field {
    pub const YEAR: usize = 0;
    pub const MONTH: usize = 1;
    pub const DAY: usize = 2;
    pub const HOUR: usize = 3;
    pub const MINUTE: usize = 4;
    pub const DRY_BULB: usize = 6;
    pub const DEW_POINT: usize = 7;
    pub const RELATIVE_HUMIDITY: usize = 8;
    pub const PRESSURE: usize = 9;
    pub const EXTRATERRESTRIAL_HORIZONTAL: usize = 10;
    pub const EXTRATERRESTRIAL_DIRECT_NORMAL: usize = 11;
    pub const HORIZONTAL_INFRARED: usize = 12;
    pub const GLOBAL_HORIZONTAL: usize = 13;
    pub const DIRECT_NORMAL: usize = 14;
    pub const DIFFUSE_HORIZONTAL: usize = 15;
    pub const GLOBAL_HORIZONTAL_ILLUMINANCE: usize = 16;
    pub const DIRECT_NORMAL_ILLUMINANCE: usize = 17;
    pub const DIFFUSE_HORIZONTAL_ILLUMINANCE: usize = 18;
    pub const ZENITH_LUMINANCE: usize = 19;
    pub const WIND_DIRECTION: usize = 20;
    pub const WIND_SPEED: usize = 21;
    pub const TOTAL_SKY_COVER: usize = 22;
    pub const OPAQUE_SKY_COVER: usize = 23;
    pub const VISIBILITY: usize = 24;
    pub const CEILING_HEIGHT: usize = 25;
    pub const PRESENT_WEATHER_OBSERVATION: usize = 26;
    pub const PRESENT_WEATHER_CODES: usize = 27;
    pub const PRECIPITABLE_WATER: usize = 28;
    pub const AEROSOL_OPTICAL_DEPTH: usize = 29;
    pub const SNOW_DEPTH: usize = 30;
    pub const DAYS_SINCE_LAST_SNOWFALL: usize = 31;
    pub const ALBEDO: usize = 32;
    pub const LIQUID_PRECIPITATION_DEPTH: usize = 33;
    pub const LIQUID_PRECIPITATION_QUANTITY: usize = 34;
}

/// How one numeric field is read: values within `[missing_from, missing_to]` are the "missing"
/// marker (the data dictionary's marker, also as written with one more 9, as some files do); other
/// values outside `[min, max]` are errors. Markers from the EPW data dictionary; the ranges its
/// own where it gives one, else physical: no irradiance beyond 1500 W/m² (the solar constant is
/// 1361, 1415 at perihelion, as the shipped TMY3 files' extraterrestrial normal shows), no sky
/// infrared beyond 1000 W/m² (σ·T⁴ at 70 °C is 785), no illuminance beyond 200 klx (full sun
/// ≈ 130 klx). A value of 10⁶ °C is therefore an error, not a missing hour.
struct FieldSpec {
    index: usize,
    missing_from: f64,
    missing_to: f64,
    min: f64,
    max: f64,
}

const fn spec(index: usize, missing_from: f64, min: f64, max: f64) -> FieldSpec {
    FieldSpec { index, missing_from, missing_to: missing_from * 10.0 + 9.0, min, max }
}

/// Irradiance bound (W/m²), see [`FieldSpec`].
const MAX_IRRADIANCE: f64 = 1500.0;
/// Illuminance bound (lux), see [`FieldSpec`].
const MAX_ILLUMINANCE: f64 = 200_000.0;

const NUMERIC_FIELDS: [FieldSpec; 27] = [
    spec(field::DRY_BULB, 99.9, -70.0, 70.0),
    spec(field::DEW_POINT, 99.9, -70.0, 70.0),
    spec(field::RELATIVE_HUMIDITY, 999.0, 0.0, 110.0),
    spec(field::PRESSURE, 999_999.0, 31_000.0, 120_000.0),
    spec(field::EXTRATERRESTRIAL_HORIZONTAL, 9999.0, 0.0, MAX_IRRADIANCE),
    spec(field::EXTRATERRESTRIAL_DIRECT_NORMAL, 9999.0, 0.0, MAX_IRRADIANCE),
    // EnergyPlus treats a horizontal infrared value ≤ 0 as missing, too (handled when filling).
    spec(field::HORIZONTAL_INFRARED, 9999.0, 0.0, 1000.0),
    spec(field::GLOBAL_HORIZONTAL, 9999.0, 0.0, MAX_IRRADIANCE),
    spec(field::DIRECT_NORMAL, 9999.0, 0.0, MAX_IRRADIANCE),
    spec(field::DIFFUSE_HORIZONTAL, 9999.0, 0.0, MAX_IRRADIANCE),
    spec(field::GLOBAL_HORIZONTAL_ILLUMINANCE, 999_900.0, 0.0, MAX_ILLUMINANCE),
    spec(field::DIRECT_NORMAL_ILLUMINANCE, 999_900.0, 0.0, MAX_ILLUMINANCE),
    spec(field::DIFFUSE_HORIZONTAL_ILLUMINANCE, 999_900.0, 0.0, MAX_ILLUMINANCE),
    // TMY3 files write measured zenith luminances above the 9999 marker (115 800 in Chicago's);
    // EnergyPlus reads everything ≥ 9999 as missing, and so does this, up to 10⁶.
    FieldSpec { index: field::ZENITH_LUMINANCE, missing_from: 9999.0, missing_to: 1e6, min: 0.0, max: 9999.0 },
    spec(field::WIND_DIRECTION, 999.0, 0.0, 360.0),
    spec(field::WIND_SPEED, 999.0, 0.0, 40.0),
    spec(field::TOTAL_SKY_COVER, 99.0, 0.0, 10.0),
    spec(field::OPAQUE_SKY_COVER, 99.0, 0.0, 10.0),
    spec(field::VISIBILITY, 9999.0, 0.0, 9999.0),
    spec(field::CEILING_HEIGHT, 99_999.0, 0.0, 99_999.0),
    spec(field::PRECIPITABLE_WATER, 999.0, 0.0, 999.0),
    spec(field::AEROSOL_OPTICAL_DEPTH, 0.999, 0.0, 0.999),
    spec(field::SNOW_DEPTH, 999.0, 0.0, 999.0),
    spec(field::DAYS_SINCE_LAST_SNOWFALL, 99.0, 0.0, 99.0),
    spec(field::ALBEDO, 999.0, 0.0, 1.0),
    spec(field::LIQUID_PRECIPITATION_DEPTH, 999.0, 0.0, 999.0),
    spec(field::LIQUID_PRECIPITATION_QUANTITY, 99.0, 0.0, 99.0),
];

/// Fields whose missing hours are filled by linear interpolation in time.
const INTERPOLATED_FIELDS: [usize; 8] = [
    field::DRY_BULB,
    field::DEW_POINT,
    field::RELATIVE_HUMIDITY,
    field::PRESSURE,
    field::WIND_DIRECTION,
    field::WIND_SPEED,
    field::TOTAL_SKY_COVER,
    field::OPAQUE_SKY_COVER,
];

/// Stefan–Boltzmann constant as EnergyPlus's weather manager uses it (W/m²K⁴).
const STEFAN_BOLTZMANN: f64 = 5.6697e-8;

/// What was wrong with an EPW file (see [`EpwError`] for where).
#[derive(Debug, Clone, PartialEq)]
pub enum EpwProblem {
    Io(String),
    /// `load` got neither a built-in name nor a readable file.
    UnknownWeather {
        name: String,
        builtin: Vec<&'static str>,
    },
    /// A header line is absent or does not start with its keyword.
    MissingHeader {
        expected: &'static str,
        found: Option<String>,
    },
    FieldCount {
        expected: usize,
        found: usize,
    },
    NotANumber {
        value: String,
    },
    OutOfRange {
        value: f64,
        min: f64,
        max: f64,
    },
    /// A data row is not the next hour of a 365-day year.
    UnexpectedDate {
        expected: String,
        found: String,
    },
    RowCount {
        found: usize,
    },
    /// Valid EPW, but something this reader does not handle (sub-hourly data, several periods…).
    Unsupported(String),
    /// Every value of a field the model needs is missing.
    AllMissing,
    /// A run of missing hours longer than [`MAX_FILLED_GAP_HOURS`].
    GapTooLong {
        hours: usize,
    },
}

impl fmt::Display for EpwProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "cannot read the file: {e}"),
            Self::UnknownWeather { name, builtin } => {
                write!(f, "{name:?} is neither a built-in weather ({}) nor a readable EPW file", builtin.join(", "))
            }
            Self::MissingHeader { expected, found: Some(found) } => {
                write!(f, "expected the {expected} header line, found {found:?}")
            }
            Self::MissingHeader { expected, found: None } => {
                write!(f, "expected the {expected} header line, but the file ends here")
            }
            Self::FieldCount { expected, found } => write!(f, "expected {expected} fields, found {found}"),
            Self::NotANumber { value } => write!(f, "{value:?} is not a number"),
            Self::OutOfRange { value, min, max } => {
                if max.is_infinite() {
                    write!(f, "{value} is out of range (must be ≥ {min})")
                } else {
                    write!(f, "{value} is out of range [{min}, {max}]")
                }
            }
            Self::UnexpectedDate { expected, found } => {
                write!(f, "expected {expected} (hourly rows of a 365-day year in order), found {found}")
            }
            Self::RowCount { found } => {
                write!(f, "found {found} hourly data rows, expected {HOURS_PER_YEAR} (one per hour of a 365-day year)")
            }
            Self::Unsupported(what) => write!(f, "unsupported: {what}"),
            Self::AllMissing => write!(f, "every value is the missing-data marker"),
            Self::GapTooLong { hours } => write!(
                f,
                "{hours} consecutive hours are missing (at most {MAX_FILLED_GAP_HOURS} are filled by interpolation)"
            ),
        }
    }
}

/// An error reading an EPW file: which file, which line (1-based) and which field, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct EpwError {
    pub file: String,
    pub line: Option<usize>,
    pub field: Option<&'static str>,
    pub problem: EpwProblem,
}

impl fmt::Display for EpwError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, " line {line}")?;
        }
        if let Some(field) = self.field {
            write!(f, ", field \"{field}\"")?;
        }
        write!(f, ": {}", self.problem)
    }
}

impl std::error::Error for EpwError {}

/// The site, from the LOCATION header line.
#[derive(Debug, Clone, PartialEq)]
pub struct Location {
    pub city: String,
    pub state: String,
    pub country: String,
    /// Data source (e.g. `TMY3`).
    pub source: String,
    /// WMO station number.
    pub wmo: String,
    /// Degrees north (negative south).
    pub latitude_deg: f64,
    /// Degrees east (negative west).
    pub longitude_deg: f64,
    /// Hours from UTC of local standard time (e.g. −6 for US Central).
    pub time_zone_h: f64,
    pub elevation_m: f64,
}

/// Monthly undisturbed ground temperatures at one depth (GROUND TEMPERATURES header).
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTemperatures {
    pub depth_m: f64,
    pub soil_conductivity_w_m_k: Option<f64>,
    pub soil_density_kg_m3: Option<f64>,
    pub soil_specific_heat_j_kg_k: Option<f64>,
    /// January … December (°C).
    pub monthly_c: [f64; 12],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weekday {
    Sunday,
    Monday,
    Tuesday,
    Wednesday,
    Thursday,
    Friday,
    Saturday,
}

impl Weekday {
    fn parse(text: &str) -> Option<Self> {
        const NAMES: [(&str, Weekday); 7] = [
            ("SUNDAY", Weekday::Sunday),
            ("MONDAY", Weekday::Monday),
            ("TUESDAY", Weekday::Tuesday),
            ("WEDNESDAY", Weekday::Wednesday),
            ("THURSDAY", Weekday::Thursday),
            ("FRIDAY", Weekday::Friday),
            ("SATURDAY", Weekday::Saturday),
        ];
        let upper = text.trim().to_ascii_uppercase();
        NAMES.iter().find(|(name, _)| *name == upper).map(|&(_, day)| day)
    }
}

/// One hourly record. Radiation fields are energies over the hour ending at `hour` (Wh/m², which is
/// also the hour's mean irradiance in W/m²); the others are instantaneous values at the hour's end.
///
/// Missing values: the fields the building model needs are never missing (see [`Epw::parse`] for
/// how they are filled and [`WeatherHour::filled`] for which were); the others are `None` when the
/// file has the missing marker.
#[derive(Debug, Clone, PartialEq)]
pub struct WeatherHour {
    /// Year of the source data (TMY files mix years; not used for the calendar).
    pub year: i32,
    pub month: u32,
    pub day: u32,
    /// 1–24: the hour ENDING at this clock time (hour 1 is 00:00–01:00 local standard time).
    pub hour: u32,
    pub dry_bulb_c: f64,
    pub dew_point_c: f64,
    pub relative_humidity_pct: f64,
    pub pressure_pa: f64,
    pub extraterrestrial_horizontal_wh_m2: Option<f64>,
    pub extraterrestrial_direct_normal_wh_m2: Option<f64>,
    pub horizontal_infrared_wh_m2: f64,
    pub global_horizontal_wh_m2: f64,
    pub direct_normal_wh_m2: f64,
    pub diffuse_horizontal_wh_m2: f64,
    pub global_horizontal_illuminance_lux: Option<f64>,
    pub direct_normal_illuminance_lux: Option<f64>,
    pub diffuse_horizontal_illuminance_lux: Option<f64>,
    pub zenith_luminance_cd_m2: Option<f64>,
    /// Degrees clockwise from north (where the wind comes from).
    pub wind_direction_deg: f64,
    pub wind_speed_m_s: f64,
    pub total_sky_cover_tenths: f64,
    pub opaque_sky_cover_tenths: f64,
    pub visibility_km: Option<f64>,
    pub ceiling_height_m: Option<f64>,
    pub precipitable_water_mm: Option<f64>,
    pub aerosol_optical_depth: Option<f64>,
    pub snow_depth_cm: Option<f64>,
    pub days_since_last_snowfall: Option<f64>,
    pub albedo: Option<f64>,
    pub liquid_precipitation_depth_mm: Option<f64>,
    pub liquid_precipitation_quantity_h: Option<f64>,
    /// Bit `i` set: field `i` (index into [`FIELD_NAMES`]) was missing and has been filled.
    pub filled_mask: u64,
}

impl WeatherHour {
    /// Whether field `index` (see [`field`]) was missing in the file and has been filled.
    pub fn filled(&self, index: usize) -> bool {
        index < 64 && self.filled_mask & (1 << index) != 0
    }
}

/// The weather at one instant, as EnergyPlus interpolates hourly data for sub-hourly time steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeatherSample {
    /// The instant, hours since 1 January 00:00 local standard time, wrapped into [0, 8760).
    pub hour_of_year: f64,
    /// Day of the (365-day) year, 1-based, and local standard time of day (hours) of the instant.
    pub day_of_year: u32,
    pub time_of_day_h: f64,
    pub month: u32,
    pub day_of_month: u32,
    pub dry_bulb_c: f64,
    pub dew_point_c: f64,
    pub relative_humidity_pct: f64,
    pub pressure_pa: f64,
    pub wind_speed_m_s: f64,
    pub wind_direction_deg: f64,
    pub total_sky_cover_tenths: f64,
    pub opaque_sky_cover_tenths: f64,
    pub horizontal_infrared_w_m2: f64,
    pub global_horizontal_w_m2: f64,
    pub direct_normal_w_m2: f64,
    pub diffuse_horizontal_w_m2: f64,
    /// The sun at this instant (typical year, see [`solar::sun_position`]).
    pub sun: SunPosition,
}

/// How many hours of a field were missing and filled.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FillCount {
    pub field: &'static str,
    pub hours: usize,
}

/// A parsed, validated EPW weather year.
#[derive(Debug, Clone, PartialEq)]
pub struct Epw {
    source: String,
    location: Location,
    ground_temperatures: Vec<GroundTemperatures>,
    leap_year_observed: bool,
    start_weekday: Weekday,
    comments: [String; 2],
    hours: Vec<WeatherHour>,
    filled: Vec<FillCount>,
}

struct BuiltinWeather {
    name: &'static str,
    file_name: &'static str,
    text: &'static str,
}

/// Weather files compiled into the binary, so that the default scenarios need no file on disk.
const BUILTIN: [BuiltinWeather; 2] = [
    BuiltinWeather {
        name: "chicago",
        file_name: "USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw",
        text: include_str!("../../../data/weather/USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw"),
    },
    BuiltinWeather {
        name: "fresno",
        file_name: "USA_CA_Fresno.Air.Terminal.723890_TMY3.epw",
        text: include_str!("../../../data/weather/USA_CA_Fresno.Air.Terminal.723890_TMY3.epw"),
    },
];

/// Reads the text of one line for error reporting (shortened so a bad line does not flood the message).
fn excerpt(text: &str) -> String {
    const MAX: usize = 60;
    let trimmed = text.trim();
    match trimmed.char_indices().nth(MAX) {
        Some((cut, _)) => format!("{}…", &trimmed[..cut]),
        None => trimmed.to_string(),
    }
}

/// `str::trim`, without its Unicode scan for the usual field that starts and ends in a visible
/// ASCII character (a year has 300 000 of them).
fn trim(text: &str) -> &str {
    match text.as_bytes() {
        [first, .., last] if first.is_ascii_graphic() && last.is_ascii_graphic() => text,
        [only] if only.is_ascii_graphic() => text,
        _ => text.trim(),
    }
}

struct Ctx<'a> {
    file: &'a str,
    line: usize,
}

impl Ctx<'_> {
    fn error(&self, field: Option<&'static str>, problem: EpwProblem) -> EpwError {
        EpwError { file: self.file.to_string(), line: Some(self.line), field, problem }
    }

    fn number(&self, text: &str, field: &'static str) -> Result<f64, EpwError> {
        let trimmed = trim(text);
        match trimmed.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(Some(field), EpwProblem::NotANumber { value: trimmed.to_string() })),
        }
    }

    fn optional_number(&self, text: &str, field: &'static str) -> Result<Option<f64>, EpwError> {
        if text.trim().is_empty() { Ok(None) } else { self.number(text, field).map(Some) }
    }

    fn integer(&self, text: &str, field: &'static str) -> Result<i64, EpwError> {
        let v = self.number(text, field)?;
        if v.fract() != 0.0 || v.abs() > 1e9 {
            return Err(self.error(Some(field), EpwProblem::NotANumber { value: text.trim().to_string() }));
        }
        Ok(v as i64)
    }

    fn in_range(&self, value: f64, min: f64, max: f64, field: &'static str) -> Result<f64, EpwError> {
        if value < min || value > max {
            return Err(self.error(Some(field), EpwProblem::OutOfRange { value, min, max }));
        }
        Ok(value)
    }
}

fn header_fields<'a>(ctx: &Ctx<'_>, line: Option<&'a str>, keyword: &'static str) -> Result<Vec<&'a str>, EpwError> {
    let Some(line) = line else {
        return Err(ctx.error(None, EpwProblem::MissingHeader { expected: keyword, found: None }));
    };
    let fields: Vec<&str> = line.split(',').collect();
    if !fields[0].trim().eq_ignore_ascii_case(keyword) {
        return Err(ctx.error(None, EpwProblem::MissingHeader { expected: keyword, found: Some(excerpt(line)) }));
    }
    Ok(fields)
}

fn parse_location(ctx: &Ctx<'_>, fields: &[&str]) -> Result<Location, EpwError> {
    if fields.len() < 10 {
        return Err(ctx.error(None, EpwProblem::FieldCount { expected: 10, found: fields.len() }));
    }
    let text = |i: usize| fields[i].trim().to_string();
    Ok(Location {
        city: text(1),
        state: text(2),
        country: text(3),
        source: text(4),
        wmo: text(5),
        latitude_deg: ctx.in_range(ctx.number(fields[6], "Latitude")?, -90.0, 90.0, "Latitude")?,
        longitude_deg: ctx.in_range(ctx.number(fields[7], "Longitude")?, -180.0, 180.0, "Longitude")?,
        time_zone_h: ctx.in_range(ctx.number(fields[8], "Time Zone")?, -12.0, 14.0, "Time Zone")?,
        elevation_m: ctx.in_range(ctx.number(fields[9], "Elevation")?, -1000.0, 9999.9, "Elevation")?,
    })
}

fn parse_ground_temperatures(ctx: &Ctx<'_>, fields: &[&str]) -> Result<Vec<GroundTemperatures>, EpwError> {
    let depths = if fields.len() < 2 || fields[1].trim().is_empty() {
        0
    } else {
        let n = ctx.integer(fields[1], "Number of Ground Temperature Depths")?;
        usize::try_from(n).map_err(|_| {
            ctx.error(
                Some("Number of Ground Temperature Depths"),
                EpwProblem::OutOfRange { value: n as f64, min: 0.0, max: f64::INFINITY },
            )
        })?
    };
    let expected = 2 + 16 * depths;
    // Some writers leave trailing commas; only the fields that the count promises must be there.
    let used = if fields.len() >= expected && fields[expected..].iter().all(|f| f.trim().is_empty()) {
        expected
    } else {
        fields.len()
    };
    if used != expected {
        return Err(ctx.error(None, EpwProblem::FieldCount { expected, found: fields.len() }));
    }
    (0..depths)
        .map(|d| {
            let f = &fields[2 + 16 * d..2 + 16 * (d + 1)];
            let mut monthly_c = [0.0; 12];
            for (m, value) in monthly_c.iter_mut().enumerate() {
                *value =
                    ctx.in_range(ctx.number(f[4 + m], "Ground Temperature")?, -70.0, 70.0, "Ground Temperature")?;
            }
            Ok(GroundTemperatures {
                depth_m: ctx.number(f[0], "Ground Temperature Depth")?,
                soil_conductivity_w_m_k: ctx.optional_number(f[1], "Soil Conductivity")?,
                soil_density_kg_m3: ctx.optional_number(f[2], "Soil Density")?,
                soil_specific_heat_j_kg_k: ctx.optional_number(f[3], "Soil Specific Heat")?,
                monthly_c,
            })
        })
        .collect()
}

/// Parses "M/D" (EPW dates may pad with spaces: " 1/ 1").
fn parse_month_day(ctx: &Ctx<'_>, text: &str, field: &'static str) -> Result<(i64, i64), EpwError> {
    let bad = || ctx.error(Some(field), EpwProblem::NotANumber { value: text.trim().to_string() });
    let (m, d) = text.split_once('/').ok_or_else(bad)?;
    Ok((ctx.integer(m, field)?, ctx.integer(d, field)?))
}

fn parse_data_periods(ctx: &Ctx<'_>, fields: &[&str]) -> Result<Weekday, EpwError> {
    if fields.len() < 7 {
        return Err(ctx.error(None, EpwProblem::FieldCount { expected: 7, found: fields.len() }));
    }
    let periods = ctx.integer(fields[1], "Number of Data Periods")?;
    if periods != 1 {
        return Err(ctx.error(
            Some("Number of Data Periods"),
            EpwProblem::Unsupported(format!("{periods} data periods (only one full year is supported)")),
        ));
    }
    let per_hour = ctx.integer(fields[2], "Number of Records per Hour")?;
    if per_hour != 1 {
        return Err(ctx.error(
            Some("Number of Records per Hour"),
            EpwProblem::Unsupported(format!("{per_hour} records per hour (only hourly files are supported)")),
        ));
    }
    let weekday = Weekday::parse(fields[4]).ok_or_else(|| {
        ctx.error(
            Some("Data Period Start Day of Week"),
            EpwProblem::Unsupported(format!("{:?} is not a day of the week", fields[4].trim())),
        )
    })?;
    let start = parse_month_day(ctx, fields[5], "Data Period Start Day")?;
    let end = parse_month_day(ctx, fields[6], "Data Period End Day")?;
    if start != (1, 1) || end != (12, 31) {
        return Err(ctx.error(
            Some("Data Period Start Day"),
            EpwProblem::Unsupported(format!(
                "data period {}/{} to {}/{} (only 1/1 to 12/31 is supported)",
                start.0, start.1, end.0, end.1
            )),
        ));
    }
    Ok(weekday)
}

/// One data row's numeric fields (None: missing marker or empty) and its date.
struct RawRow {
    year: i32,
    values: [Option<f64>; DATA_FIELDS],
}

fn parse_row(ctx: &Ctx<'_>, line: &str, expected: (u32, u32, u32)) -> Result<RawRow, EpwError> {
    // A byte loop, not `split(',')`: fields are a few characters, too short for its memchr to pay
    // (a comma is ASCII, so every cut is a char boundary).
    let mut texts = [""; DATA_FIELDS];
    let mut count = 0;
    let mut start = 0;
    for (i, &b) in line.as_bytes().iter().enumerate() {
        if b == b',' {
            if count < DATA_FIELDS {
                texts[count] = &line[start..i];
            }
            count += 1;
            start = i + 1;
        }
    }
    if count < DATA_FIELDS {
        texts[count] = &line[start..];
    }
    count += 1;
    if count != DATA_FIELDS {
        return Err(ctx.error(None, EpwProblem::FieldCount { expected: DATA_FIELDS, found: count }));
    }
    let year = ctx.integer(texts[field::YEAR], FIELD_NAMES[field::YEAR])?;
    let date = (
        ctx.integer(texts[field::MONTH], FIELD_NAMES[field::MONTH])?,
        ctx.integer(texts[field::DAY], FIELD_NAMES[field::DAY])?,
        ctx.integer(texts[field::HOUR], FIELD_NAMES[field::HOUR])?,
    );
    let (em, ed, eh) = expected;
    if date != (i64::from(em), i64::from(ed), i64::from(eh)) {
        let name = if date.0 != i64::from(em) {
            FIELD_NAMES[field::MONTH]
        } else if date.1 != i64::from(ed) {
            FIELD_NAMES[field::DAY]
        } else {
            FIELD_NAMES[field::HOUR]
        };
        return Err(ctx.error(
            Some(name),
            EpwProblem::UnexpectedDate {
                expected: format!("month {em} day {ed} hour {eh}"),
                found: format!("month {} day {} hour {}", date.0, date.1, date.2),
            },
        ));
    }
    ctx.number(texts[field::MINUTE], FIELD_NAMES[field::MINUTE])?;
    let mut values = [None; DATA_FIELDS];
    for spec in &NUMERIC_FIELDS {
        let name = FIELD_NAMES[spec.index];
        let text = trim(texts[spec.index]);
        if text.is_empty() {
            continue;
        }
        let v = ctx.number(text, name)?;
        if (spec.missing_from..=spec.missing_to).contains(&v) {
            continue;
        }
        values[spec.index] = Some(ctx.in_range(v, spec.min, spec.max, name)?);
    }
    if values[field::HORIZONTAL_INFRARED].is_some_and(|v| v <= 0.0) {
        values[field::HORIZONTAL_INFRARED] = None;
    }
    Ok(RawRow { year: year as i32, values })
}

/// Fills missing hours of one field by linear interpolation between the nearest valid hours before
/// and after (across the year end: the file is a cycle). Returns how many hours were filled.
fn fill_by_interpolation(
    file: &str,
    rows: &mut [RawRow],
    index: usize,
    circular_degrees: bool,
) -> Result<usize, EpwError> {
    let n = rows.len();
    let Some(anchor) = rows.iter().position(|r| r.values[index].is_some()) else {
        return Err(EpwError {
            file: file.to_string(),
            line: Some(HEADER_LINES + 1),
            field: Some(FIELD_NAMES[index]),
            problem: EpwProblem::AllMissing,
        });
    };
    let mut filled = 0;
    // Walk one full cycle starting at a valid hour, so that every gap has a valid hour on each side.
    let mut k = 0;
    while k < n {
        let i = (anchor + k) % n;
        if rows[i].values[index].is_some() {
            k += 1;
            continue;
        }
        let gap_start = k;
        while rows[(anchor + k) % n].values[index].is_none() {
            k += 1;
        }
        let gap = k - gap_start;
        if gap > MAX_FILLED_GAP_HOURS {
            return Err(EpwError {
                file: file.to_string(),
                line: Some(HEADER_LINES + 1 + (anchor + gap_start) % n),
                field: Some(FIELD_NAMES[index]),
                problem: EpwProblem::GapTooLong { hours: gap },
            });
        }
        let before = rows[(anchor + gap_start + n - 1) % n].values[index].unwrap_or_default();
        let mut after = rows[(anchor + k) % n].values[index].unwrap_or_default();
        if circular_degrees {
            // Interpolate along the shorter arc, as EnergyPlus does for wind direction.
            if after - before > 180.0 {
                after -= 360.0;
            } else if before - after > 180.0 {
                after += 360.0;
            }
        }
        for j in 0..gap {
            let w = (j + 1) as f64 / (gap + 1) as f64;
            let mut v = before + (after - before) * w;
            if circular_degrees {
                v = v.rem_euclid(360.0);
            }
            let row = &mut rows[(anchor + gap_start + j) % n];
            row.values[index] = Some(v);
        }
        filled += gap;
    }
    Ok(filled)
}

/// Clark & Allen (1978) sky emissivity with the cloud correction, as EnergyPlus's
/// `CalcSkyEmissivity` (default model) and `ReadEPlusWeatherForDay` use it for missing infrared.
fn horizontal_infrared_clark_allen(dry_bulb_c: f64, dew_point_c: f64, opaque_sky_tenths: f64) -> f64 {
    const KELVIN: f64 = 273.15;
    let n = opaque_sky_tenths;
    let clear = 0.787 + 0.764 * ((dry_bulb_c.min(dew_point_c) + KELVIN) / KELVIN).ln();
    let emissivity = clear * (1.0 + 0.0224 * n - 0.0035 * n * n + 0.00028 * n * n * n);
    emissivity * STEFAN_BOLTZMANN * (dry_bulb_c + KELVIN).powi(4)
}

/// Month and day of month of a 1-based day of a 365-day year.
fn month_day(day_of_year: u32) -> (u32, u32) {
    let mut rest = day_of_year.clamp(1, 365);
    for (m, &days) in DAYS_IN_MONTH.iter().enumerate() {
        if rest <= days {
            return (m as u32 + 1, rest);
        }
        rest -= days;
    }
    (12, 31)
}

/// The data rows after the header: exactly [`HOURS_PER_YEAR`] of them, dated in order.
fn parse_rows<'a>(source: &str, lines: impl Iterator<Item = &'a str>) -> Result<Vec<RawRow>, EpwError> {
    let ctx = |line: usize| Ctx { file: source, line };
    let mut rows: Vec<RawRow> = Vec::with_capacity(HOURS_PER_YEAR);
    let mut blank_line: Option<usize> = None;
    for (offset, line) in lines.enumerate() {
        let line_number = HEADER_LINES + 1 + offset;
        if line.trim().is_empty() {
            blank_line.get_or_insert(line_number);
            continue;
        }
        let here = ctx(line_number);
        if let Some(blank) = blank_line {
            return Err(ctx(blank).error(None, EpwProblem::Unsupported("an empty line among the data rows".into())));
        }
        if rows.len() == HOURS_PER_YEAR {
            return Err(here.error(None, EpwProblem::RowCount { found: HOURS_PER_YEAR + 1 }));
        }
        let day_of_year = (rows.len() / 24) as u32 + 1;
        let (month, day) = month_day(day_of_year);
        let hour = (rows.len() % 24) as u32 + 1;
        rows.push(parse_row(&here, line, (month, day, hour))?);
    }
    if rows.len() != HOURS_PER_YEAR {
        return Err(EpwError {
            file: source.to_string(),
            line: None,
            field: None,
            problem: EpwProblem::RowCount { found: rows.len() },
        });
    }
    Ok(rows)
}

/// Bit i set: field i of the row has a value (`present`) or has none (`!present`).
fn field_mask(row: &RawRow, present: bool) -> u64 {
    row.values.iter().enumerate().filter(|(_, v)| v.is_some() == present).fold(0u64, |mask, (i, _)| mask | (1 << i))
}

/// Fills the missing values as [`Epw::parse`] documents, in that order; the counts of the fields
/// that had any (each also logged).
fn fill_missing(source: &str, location: &Location, rows: &mut [RawRow]) -> Result<Vec<FillCount>, EpwError> {
    let mut filled = Vec::new();
    let mut record = |index: usize, hours: usize| {
        if hours > 0 {
            tracing::warn!(file = source, field = FIELD_NAMES[index], hours, "filled missing weather values");
            filled.push(FillCount { field: FIELD_NAMES[index], hours });
        }
    };
    for &index in &INTERPOLATED_FIELDS {
        let hours = fill_by_interpolation(source, rows, index, index == field::WIND_DIRECTION)?;
        record(index, hours);
    }
    for index in [field::DIRECT_NORMAL, field::DIFFUSE_HORIZONTAL] {
        let mut hours = 0;
        for row in rows.iter_mut().filter(|r| r.values[index].is_none()) {
            row.values[index] = Some(0.0);
            hours += 1;
        }
        record(index, hours);
    }
    let mut hours = 0;
    for (i, row) in rows.iter_mut().enumerate() {
        if row.values[field::GLOBAL_HORIZONTAL].is_none() {
            let sun = solar::sun_position(location, (i / 24) as u32 + 1, (i % 24) as f64 + 0.5);
            let dni = row.values[field::DIRECT_NORMAL].unwrap_or_default();
            let dhi = row.values[field::DIFFUSE_HORIZONTAL].unwrap_or_default();
            row.values[field::GLOBAL_HORIZONTAL] = Some(dhi + dni * sun.cos_zenith.max(0.0));
            hours += 1;
        }
    }
    record(field::GLOBAL_HORIZONTAL, hours);
    let mut hours = 0;
    for row in rows.iter_mut().filter(|r| r.values[field::HORIZONTAL_INFRARED].is_none()) {
        let v = &row.values;
        let ir = horizontal_infrared_clark_allen(
            v[field::DRY_BULB].unwrap_or_default(),
            v[field::DEW_POINT].unwrap_or_default(),
            v[field::OPAQUE_SKY_COVER].unwrap_or_default(),
        );
        row.values[field::HORIZONTAL_INFRARED] = Some(ir);
        hours += 1;
    }
    record(field::HORIZONTAL_INFRARED, hours);
    Ok(filled)
}

/// Hour `i` of the year from its filled row; `missing`: the fields it had no value for.
fn weather_hour(i: usize, row: &RawRow, missing: u64) -> WeatherHour {
    let v = &row.values;
    let required = |index: usize| v[index].unwrap_or_default();
    let (month, day) = month_day((i / 24) as u32 + 1);
    WeatherHour {
        year: row.year,
        month,
        day,
        hour: (i % 24) as u32 + 1,
        dry_bulb_c: required(field::DRY_BULB),
        dew_point_c: required(field::DEW_POINT),
        relative_humidity_pct: required(field::RELATIVE_HUMIDITY),
        pressure_pa: required(field::PRESSURE),
        extraterrestrial_horizontal_wh_m2: v[field::EXTRATERRESTRIAL_HORIZONTAL],
        extraterrestrial_direct_normal_wh_m2: v[field::EXTRATERRESTRIAL_DIRECT_NORMAL],
        horizontal_infrared_wh_m2: required(field::HORIZONTAL_INFRARED),
        global_horizontal_wh_m2: required(field::GLOBAL_HORIZONTAL),
        direct_normal_wh_m2: required(field::DIRECT_NORMAL),
        diffuse_horizontal_wh_m2: required(field::DIFFUSE_HORIZONTAL),
        global_horizontal_illuminance_lux: v[field::GLOBAL_HORIZONTAL_ILLUMINANCE],
        direct_normal_illuminance_lux: v[field::DIRECT_NORMAL_ILLUMINANCE],
        diffuse_horizontal_illuminance_lux: v[field::DIFFUSE_HORIZONTAL_ILLUMINANCE],
        zenith_luminance_cd_m2: v[field::ZENITH_LUMINANCE],
        wind_direction_deg: required(field::WIND_DIRECTION),
        wind_speed_m_s: required(field::WIND_SPEED),
        total_sky_cover_tenths: required(field::TOTAL_SKY_COVER),
        opaque_sky_cover_tenths: required(field::OPAQUE_SKY_COVER),
        visibility_km: v[field::VISIBILITY],
        ceiling_height_m: v[field::CEILING_HEIGHT],
        precipitable_water_mm: v[field::PRECIPITABLE_WATER],
        aerosol_optical_depth: v[field::AEROSOL_OPTICAL_DEPTH],
        snow_depth_cm: v[field::SNOW_DEPTH],
        days_since_last_snowfall: v[field::DAYS_SINCE_LAST_SNOWFALL],
        albedo: v[field::ALBEDO],
        liquid_precipitation_depth_mm: v[field::LIQUID_PRECIPITATION_DEPTH],
        liquid_precipitation_quantity_h: v[field::LIQUID_PRECIPITATION_QUANTITY],
        filled_mask: missing & field_mask(row, true),
    }
}

impl Epw {
    /// Parses an EPW file's text; `source` names it in error messages (usually the file name).
    ///
    /// Checks: the eight header lines in order; LOCATION values in range; a single hourly data
    /// period 1/1–12/31; exactly 8760 data rows of 35 fields, in date order of a 365-day year
    /// (a leap-year file with 29 February is rejected: drop that day first); every numeric field a
    /// number within its documented range unless it is the field's missing-data marker.
    ///
    /// Missing values (the marker, or an empty field):
    /// - dry bulb, dew point, relative humidity, pressure, wind speed and direction, total and
    ///   opaque sky cover: filled by linear interpolation in time between the nearest valid hours
    ///   (direction along the shorter arc; across the year end), for gaps of up to
    ///   [`MAX_FILLED_GAP_HOURS`] hours; longer gaps are errors. (EnergyPlus instead repeats the last
    ///   valid hour; interpolation avoids steps.)
    /// - direct normal and diffuse horizontal radiation: 0, as EnergyPlus does.
    /// - global horizontal radiation: DHI + DNI · cos(zenith) at the middle of the hour.
    /// - horizontal infrared (also when ≤ 0): computed from dry bulb, dew point and opaque sky cover
    ///   with the Clark–Allen sky emissivity, as EnergyPlus does.
    /// - every other field: `None`.
    ///
    /// Each fill is logged (`tracing` warning) and recorded in [`Epw::filled`] and the hours' masks.
    pub fn parse(text: &str, source: &str) -> Result<Self, EpwError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text.lines();
        let mut header: Vec<Vec<&str>> = Vec::with_capacity(HEADER_LINES);
        for (i, keyword) in HEADER_KEYWORDS.iter().enumerate() {
            let ctx = Ctx { file: source, line: i + 1 };
            header.push(header_fields(&ctx, lines.next(), keyword)?);
        }
        let ctx = |line: usize| Ctx { file: source, line };
        let location = parse_location(&ctx(1), &header[0])?;
        let ground_temperatures = parse_ground_temperatures(&ctx(4), &header[3])?;
        let leap_year_observed = header[4].get(1).is_some_and(|f| f.trim().eq_ignore_ascii_case("yes"));
        let comment = |fields: &Vec<&str>| fields[1..].join(",").trim().to_string();
        let comments = [comment(&header[5]), comment(&header[6])];
        let start_weekday = parse_data_periods(&ctx(8), &header[7])?;

        let mut rows = parse_rows(source, lines)?;
        let was_missing: Vec<u64> = rows.iter().map(|r| field_mask(r, false)).collect();
        let filled = fill_missing(source, &location, &mut rows)?;
        let hours = rows
            .iter()
            .zip(&was_missing)
            .enumerate()
            .map(|(i, (row, &missing))| weather_hour(i, row, missing))
            .collect();
        Ok(Self {
            source: source.to_string(),
            location,
            ground_temperatures,
            leap_year_observed,
            start_weekday,
            comments,
            hours,
            filled,
        })
    }

    /// Reads and parses a file; errors name it by its file name.
    pub fn from_path(path: &Path) -> Result<Self, EpwError> {
        let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
        let text = std::fs::read_to_string(path).map_err(|e| EpwError {
            file: path.display().to_string(),
            line: None,
            field: None,
            problem: EpwProblem::Io(e.to_string()),
        })?;
        Self::parse(&text, &name)
    }

    /// Names accepted by [`Epw::builtin`].
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|b| b.name).collect()
    }

    /// A weather file compiled into the binary: `chicago` (O'Hare TMY3) or `fresno` (Yosemite Intl TMY3).
    pub fn builtin(name: &str) -> Result<Self, EpwError> {
        let found = BUILTIN.iter().find(|b| b.name.eq_ignore_ascii_case(name.trim())).ok_or_else(|| EpwError {
            file: name.to_string(),
            line: None,
            field: None,
            problem: EpwProblem::UnknownWeather { name: name.to_string(), builtin: Self::builtin_names() },
        })?;
        Self::parse(found.text, found.file_name)
    }

    /// File name and text of a built-in weather file (for engines that read files, such as
    /// EnergyPlus), or `None` if `name` is not built in.
    pub fn builtin_file(name: &str) -> Option<(&'static str, &'static str)> {
        BUILTIN.iter().find(|b| b.name.eq_ignore_ascii_case(name.trim())).map(|b| (b.file_name, b.text))
    }

    /// A built-in name (case-insensitive) or else the path of an EPW file.
    pub fn load(name_or_path: &str) -> Result<Self, EpwError> {
        if BUILTIN.iter().any(|b| b.name.eq_ignore_ascii_case(name_or_path.trim())) {
            return Self::builtin(name_or_path);
        }
        let path = Path::new(name_or_path);
        if !path.is_file() {
            return Err(EpwError {
                file: name_or_path.to_string(),
                line: None,
                field: None,
                problem: EpwProblem::UnknownWeather { name: name_or_path.to_string(), builtin: Self::builtin_names() },
            });
        }
        Self::from_path(path)
    }

    /// The LOCATION header of a built-in name or an EPW file, from its first line only (for
    /// labels such as run ids, without reading 8760 hours).
    pub fn location_of(name_or_path: &str) -> Result<Location, EpwError> {
        use std::io::BufRead;
        let io_error = |e: std::io::Error| EpwError {
            file: name_or_path.to_string(),
            line: None,
            field: None,
            problem: EpwProblem::Io(e.to_string()),
        };
        let (source, first_line) = match Self::builtin_file(name_or_path) {
            Some((file_name, text)) => (file_name.to_string(), text.lines().next().unwrap_or("").to_string()),
            None => {
                let file = std::fs::File::open(name_or_path).map_err(io_error)?;
                let mut line = String::new();
                std::io::BufReader::new(file).read_line(&mut line).map_err(io_error)?;
                (name_or_path.to_string(), line)
            }
        };
        let line = first_line.strip_prefix('\u{feff}').unwrap_or(&first_line).trim_end();
        let ctx = Ctx { file: &source, line: 1 };
        let fields = header_fields(&ctx, Some(line), HEADER_KEYWORDS[0])?;
        parse_location(&ctx, &fields)
    }

    /// The name errors use (the file name).
    pub fn source(&self) -> &str {
        &self.source
    }
    pub fn location(&self) -> &Location {
        &self.location
    }
    pub fn ground_temperatures(&self) -> &[GroundTemperatures] {
        &self.ground_temperatures
    }
    /// The HOLIDAYS/DAYLIGHT SAVINGS header's "leap year observed" flag.
    pub fn leap_year_observed(&self) -> bool {
        self.leap_year_observed
    }
    /// Weekday of 1 January in the file's DATA PERIODS line.
    pub fn start_weekday(&self) -> Weekday {
        self.start_weekday
    }
    /// The COMMENTS 1 and COMMENTS 2 header texts.
    pub fn comments(&self) -> &[String; 2] {
        &self.comments
    }
    /// The 8760 hourly records; index `i` is the hour ending at `i + 1` hours after 1 January 00:00.
    pub fn hours(&self) -> &[WeatherHour] {
        &self.hours
    }
    /// Fields that had missing values, and how many hours of each were filled.
    pub fn filled(&self) -> &[FillCount] {
        &self.filled
    }

    /// Outdoor dry bulb at 06:00 of a day (1-based day of year, wrapped into 1–365): the record of
    /// hour 6, which is what EnergyPlus's dynamic clothing model reads (last time step of hour 6).
    pub fn dry_bulb_at_6am_c(&self, day_of_year: u32) -> f64 {
        let day = (day_of_year.max(1) - 1) % 365;
        self.hours[day as usize * 24 + 5].dry_bulb_c
    }

    /// The weather at `hour_of_year` hours after 1 January 00:00 local standard time (0.0 is that
    /// midnight; 8760 wraps to it again, so multi-year episodes reuse the file; a non-finite value
    /// counts as 0). Interpolated as EnergyPlus does for sub-hourly time steps (Engineering
    /// Reference, "Weather Data Hourly Interpolation"; `WeatherManager::ReadEPlusWeatherForDay`):
    /// - instantaneous values (temperatures, humidity, pressure, wind, sky cover, infrared) are the
    ///   record's value at the END of its hour, linear in between (wind direction along the shorter
    ///   arc). Hour `h`'s record is reproduced exactly at `h` hours.
    /// - solar radiation (DNI, DHI, GHI), an hour's mean, is placed at the MIDDLE of its hour, linear
    ///   in between. EnergyPlus evaluates a time step at its end, so for a step `[t0, t1]` call
    ///   `sample(t1)` to reproduce EnergyPlus's values.
    ///
    /// Two deviations from EnergyPlus, both near midnight of the file's ends: the interpolation
    /// wraps from 31 December to 1 January (EnergyPlus reuses the first day's own hour 24 on the very
    /// first day of a run, and for solar after hour 24 the same day's hour 1), and values are
    /// continuous across every day boundary (as in EnergyPlus after its first day).
    ///
    /// Radiation is returned as interpolated, even if the sun is down at the instant; the
    /// irradiance functions of [`solar`] give no beam then.
    pub fn sample(&self, hour_of_year: f64) -> WeatherSample {
        let n = self.hours.len();
        let year = n as f64;
        let t = if hour_of_year.is_finite() { hour_of_year.rem_euclid(year) } else { 0.0 };
        // rem_euclid can round up to exactly `year` for tiny negative inputs.
        let t = if t >= year { 0.0 } else { t };
        let i = (t.floor() as usize).min(n - 1);
        let w = t - i as f64;
        let before = &self.hours[(i + n - 1) % n];
        let after = &self.hours[i];
        let lerp = |a: f64, b: f64| a + (b - a) * w;
        let mut wind_to = after.wind_direction_deg;
        if wind_to - before.wind_direction_deg > 180.0 {
            wind_to -= 360.0;
        } else if before.wind_direction_deg - wind_to > 180.0 {
            wind_to += 360.0;
        }
        let u = t - 0.5;
        let j = u.floor();
        let ws = u - j;
        let j0 = (j as i64).rem_euclid(n as i64) as usize;
        let s0 = &self.hours[j0];
        let s1 = &self.hours[(j0 + 1) % n];
        let solar_lerp = |a: f64, b: f64| a + (b - a) * ws;
        let day_index = ((t / 24.0).floor() as u32).min(364);
        let time_of_day_h = t - f64::from(day_index) * 24.0;
        let day_of_year = day_index + 1;
        let (month, day_of_month) = month_day(day_of_year);
        WeatherSample {
            hour_of_year: t,
            day_of_year,
            time_of_day_h,
            month,
            day_of_month,
            dry_bulb_c: lerp(before.dry_bulb_c, after.dry_bulb_c),
            dew_point_c: lerp(before.dew_point_c, after.dew_point_c),
            relative_humidity_pct: lerp(before.relative_humidity_pct, after.relative_humidity_pct),
            pressure_pa: lerp(before.pressure_pa, after.pressure_pa),
            wind_speed_m_s: lerp(before.wind_speed_m_s, after.wind_speed_m_s),
            wind_direction_deg: lerp(before.wind_direction_deg, wind_to).rem_euclid(360.0),
            total_sky_cover_tenths: lerp(before.total_sky_cover_tenths, after.total_sky_cover_tenths),
            opaque_sky_cover_tenths: lerp(before.opaque_sky_cover_tenths, after.opaque_sky_cover_tenths),
            horizontal_infrared_w_m2: lerp(before.horizontal_infrared_wh_m2, after.horizontal_infrared_wh_m2),
            global_horizontal_w_m2: solar_lerp(s0.global_horizontal_wh_m2, s1.global_horizontal_wh_m2),
            direct_normal_w_m2: solar_lerp(s0.direct_normal_wh_m2, s1.direct_normal_wh_m2),
            diffuse_horizontal_w_m2: solar_lerp(s0.diffuse_horizontal_wh_m2, s1.diffuse_horizontal_wh_m2),
            sun: solar::sun_position(&self.location, day_of_year, time_of_day_h),
        }
    }
}

#[cfg(test)]
mod trim_tests {
    #[test]
    fn the_fast_trim_is_str_trim() {
        for text in ["", " ", "1", " 1", "1 ", "12.5", " 12.5\t", "\u{a0}3\u{2003}", "é", "-9", "\r\n7\r", "a b"] {
            assert_eq!(super::trim(text), text.trim(), "{text:?}");
        }
    }
}
