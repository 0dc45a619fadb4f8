//! EPW parsing, validation, missing values and interpolation, on the repository's real TMY3 files.

use std::path::PathBuf;

use mb2c_weather::{Epw, EpwProblem, HOURS_PER_YEAR, MAX_FILLED_GAP_HOURS, Weekday, field};

const CHICAGO: &str = "USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw";
const FRESNO: &str = "USA_CA_Fresno.Air.Terminal.723890_TMY3.epw";

fn data_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/weather").join(name)
}

fn chicago_text() -> String {
    std::fs::read_to_string(data_path(CHICAGO)).expect("the repository's Chicago EPW file")
}

/// The Chicago file with field `index` of data row `row` (0-based, row 0 = 1 January hour 1) set to `value`.
fn with_field(text: &str, edits: &[(usize, usize, &str)]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for &(row, index, value) in edits {
        let mut fields: Vec<String> = lines[8 + row].split(',').map(str::to_string).collect();
        fields[index] = value.to_string();
        lines[8 + row] = fields.join(",");
    }
    lines.join("\n")
}

fn parse_error(text: &str) -> mb2c_weather::EpwError {
    Epw::parse(text, CHICAGO).expect_err("the edited file must be rejected")
}

#[test]
fn parses_the_chicago_file() {
    let epw = Epw::builtin("chicago").unwrap();
    assert_eq!(epw.source(), CHICAGO);
    assert_eq!(epw.hours().len(), HOURS_PER_YEAR);
    // LOCATION line of the file: Chicago Ohare Intl Ap,IL,USA,TMY3,725300,41.98,-87.92,-6.0,201.0
    let loc = epw.location();
    assert_eq!(loc.city, "Chicago Ohare Intl Ap");
    assert_eq!((loc.state.as_str(), loc.country.as_str(), loc.wmo.as_str()), ("IL", "USA", "725300"));
    assert_eq!((loc.latitude_deg, loc.longitude_deg, loc.time_zone_h, loc.elevation_m), (41.98, -87.92, -6.0, 201.0));
    assert_eq!(epw.start_weekday(), Weekday::Sunday);
    assert!(!epw.leap_year_observed());
    assert!(epw.comments()[0].contains("WMO#725300"));
    // GROUND TEMPERATURES: 3 depths; 0.5 m: January −1.89 °C … December 2.56 °C; 4 m: 5.93 … 9.17.
    let ground = epw.ground_temperatures();
    assert_eq!(ground.len(), 3);
    assert_eq!((ground[0].depth_m, ground[0].monthly_c[0], ground[0].monthly_c[11]), (0.5, -1.89, 2.56));
    assert_eq!((ground[2].depth_m, ground[2].monthly_c[0], ground[2].monthly_c[11]), (4.0, 5.93, 9.17));
    assert_eq!(ground[0].soil_conductivity_w_m_k, None);
    // First data row: 1986,1,1,1,0,…,-12.2,-16.1,73,99500,0,0,218,0,0,0,0,0,0,0,270,2.6,9,9,24.1,2740,9,999999999,40,0.0000,0,88,999.000,999.0,99.0
    let h = &epw.hours()[0];
    assert_eq!((h.year, h.month, h.day, h.hour), (1986, 1, 1, 1));
    assert_eq!((h.dry_bulb_c, h.dew_point_c, h.relative_humidity_pct, h.pressure_pa), (-12.2, -16.1, 73.0, 99500.0));
    assert_eq!((h.horizontal_infrared_wh_m2, h.global_horizontal_wh_m2, h.direct_normal_wh_m2), (218.0, 0.0, 0.0));
    assert_eq!((h.wind_direction_deg, h.wind_speed_m_s), (270.0, 2.6));
    assert_eq!((h.total_sky_cover_tenths, h.opaque_sky_cover_tenths), (9.0, 9.0));
    assert_eq!((h.visibility_km, h.ceiling_height_m, h.snow_depth_cm), (Some(24.1), Some(2740.0), Some(0.0)));
    // 999.000 / 999.0 / 99.0 are the missing markers of albedo and liquid precipitation.
    assert_eq!((h.albedo, h.liquid_precipitation_depth_mm, h.liquid_precipitation_quantity_h), (None, None, None));
    assert_eq!(h.filled_mask, 0);
    let last = &epw.hours()[HOURS_PER_YEAR - 1];
    assert_eq!((last.month, last.day, last.hour), (12, 31, 24));
    // TMY3 files have no missing values in the fields the model needs.
    assert!(epw.filled().is_empty(), "{:?}", epw.filled());
}

#[test]
fn parses_the_fresno_file() {
    let epw = Epw::builtin("fresno").unwrap();
    assert_eq!(epw.hours().len(), HOURS_PER_YEAR);
    // LOCATION,Fresno Yosemite Intl Ap,CA,USA,TMY3,723890,36.78,-119.72,-8.0,102.0
    let loc = epw.location();
    assert_eq!(loc.city, "Fresno Yosemite Intl Ap");
    assert_eq!((loc.latitude_deg, loc.longitude_deg, loc.time_zone_h, loc.elevation_m), (36.78, -119.72, -8.0, 102.0));
    // Row of 3 January hour 1: 1979,1,3,1,0,…,2.8,-0.6,79,100900,…,210,2.1,10,10
    let h = &epw.hours()[48];
    assert_eq!((h.day, h.hour, h.dry_bulb_c, h.dew_point_c, h.relative_humidity_pct), (3, 1, 2.8, -0.6, 79.0));
    assert_eq!((h.wind_direction_deg, h.wind_speed_m_s), (210.0, 2.1));
    assert!(epw.filled().is_empty());
    // Fresno is warmer than Chicago in January.
    let chicago = Epw::builtin("chicago").unwrap();
    let january_mean = |e: &Epw| e.hours()[..744].iter().map(|h| h.dry_bulb_c).sum::<f64>() / 744.0;
    assert!(january_mean(&epw) > january_mean(&chicago) + 5.0);
}

#[test]
fn loads_builtin_names_and_paths() {
    assert_eq!(Epw::builtin_names(), vec!["chicago", "fresno"]);
    assert_eq!(Epw::load("CHICAGO").unwrap().location().wmo, "725300");
    let from_path = Epw::load(data_path(FRESNO).to_str().unwrap()).unwrap();
    assert_eq!(from_path, Epw::builtin("fresno").unwrap());
    let err = Epw::load("/no/such/weather.epw").unwrap_err();
    assert!(matches!(err.problem, EpwProblem::UnknownWeather { .. }));
    let message = err.to_string();
    assert!(message.contains("chicago, fresno"), "{message}");
    let err = Epw::builtin("paris").unwrap_err().to_string();
    assert!(err.contains("\"paris\" is neither a built-in weather"), "{err}");
}

#[test]
fn a_bad_number_names_file_line_and_field() {
    // Line 57 is data row 48 (8 header lines).
    let err = parse_error(&with_field(&chicago_text(), &[(48, field::DRY_BULB, "abc")]));
    assert_eq!(err.line, Some(57));
    assert_eq!(
        err.to_string(),
        "USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw line 57, field \"Dry Bulb Temperature\": \"abc\" is not a number"
    );
}

#[test]
fn out_of_range_values_are_rejected() {
    let text = chicago_text();
    let err = parse_error(&with_field(&text, &[(100, field::RELATIVE_HUMIDITY, "150")]));
    assert_eq!((err.line, err.field), (Some(109), Some("Relative Humidity")));
    assert_eq!(err.problem, EpwProblem::OutOfRange { value: 150.0, min: 0.0, max: 110.0 });
    let err = parse_error(&with_field(&text, &[(5, field::DIRECT_NORMAL, "-3")]));
    assert_eq!(err.field, Some("Direct Normal Radiation"));
    assert!(err.to_string().contains("-3 is out of range [0, 1500]"), "{err}");
    let err = parse_error(&with_field(&text, &[(7, field::WIND_SPEED, "45")]));
    assert_eq!((err.line, err.field), (Some(16), Some("Wind Speed")));
}

/// Issue 15: values far outside physics were read as the missing marker (everything at or above
/// it was) and silently filled.
#[test]
fn values_far_beyond_the_missing_marker_are_errors_not_missing_hours() {
    let text = chicago_text();
    let err = parse_error(&with_field(&text, &[(30, field::DRY_BULB, "1000000")]));
    assert_eq!((err.line, err.field), (Some(39), Some("Dry Bulb Temperature")));
    assert_eq!(err.problem, EpwProblem::OutOfRange { value: 1e6, min: -70.0, max: 70.0 });
    let err = parse_error(&with_field(&text, &[(4000, field::DIFFUSE_HORIZONTAL, "1e30")]));
    assert_eq!((err.line, err.field), (Some(4009), Some("Diffuse Horizontal Radiation")));
    let message = err.to_string();
    assert!(message.contains("USA_IL_Chicago-OHare") && message.contains("is out of range [0, 1500]"), "{message}");
    // Physically impossible but below the marker: the sun does not give 5000 W/m².
    let err = parse_error(&with_field(&text, &[(4000, field::GLOBAL_HORIZONTAL, "5000")]));
    assert_eq!(err.field, Some("Global Horizontal Radiation"));
    // The marker itself, also as written with one more 9, is still a missing hour.
    for marker in ["99.9", "999.9"] {
        let epw = Epw::parse(&with_field(&text, &[(30, field::DRY_BULB, marker)]), "x.epw").unwrap();
        assert!(epw.hours()[30].filled(field::DRY_BULB), "{marker}");
    }
}

#[test]
fn wrong_field_counts_are_rejected() {
    let text = chicago_text();
    let mut lines: Vec<&str> = text.lines().collect();
    let short = lines[19].rsplit_once(',').unwrap().0.to_string();
    lines[19] = &short;
    let err = parse_error(&lines.join("\n"));
    assert_eq!(err.line, Some(20));
    assert_eq!(err.problem, EpwProblem::FieldCount { expected: 35, found: 34 });
    assert!(err.to_string().ends_with("line 20: expected 35 fields, found 34"), "{err}");
}

#[test]
fn missing_or_misplaced_headers_are_rejected() {
    let text = chicago_text();
    let lines: Vec<&str> = text.lines().collect();
    let without_ground: Vec<&str> = lines.iter().enumerate().filter(|(i, _)| *i != 3).map(|(_, l)| *l).collect();
    let err = parse_error(&without_ground.join("\n"));
    assert_eq!(err.line, Some(4));
    assert!(
        matches!(err.problem, EpwProblem::MissingHeader { expected: "GROUND TEMPERATURES", found: Some(ref f) } if f.starts_with("HOLIDAYS")),
        "{err}"
    );
    let err = parse_error(&lines[..3].join("\n"));
    assert_eq!(
        (err.line, err.problem.clone()),
        (Some(4), EpwProblem::MissingHeader { expected: "GROUND TEMPERATURES", found: None })
    );
    let err = parse_error("");
    assert_eq!(err.line, Some(1));
    let bad_location = text.replacen("41.98", "141.98", 1);
    let err = parse_error(&bad_location);
    assert_eq!((err.line, err.field), (Some(1), Some("Latitude")));
}

#[test]
fn row_counts_other_than_8760_are_rejected() {
    let text = chicago_text();
    let lines: Vec<&str> = text.lines().collect();
    let err = parse_error(&lines[..lines.len() - 1].join("\n"));
    assert_eq!((err.line, err.problem.clone()), (None, EpwProblem::RowCount { found: 8759 }));
    assert!(err.to_string().contains("found 8759 hourly data rows, expected 8760"), "{err}");
    let mut longer = lines.clone();
    longer.push(lines[8]);
    let err = parse_error(&longer.join("\n"));
    assert_eq!(err.line, Some(8 + 8761));
    // Trailing blank lines and CRLF line ends are fine; a blank line among the rows is not.
    assert!(Epw::parse(&(lines.join("\r\n") + "\r\n\r\n"), CHICAGO).is_ok());
    let mut gap = lines.clone();
    gap.insert(100, "");
    let err = parse_error(&gap.join("\n"));
    assert_eq!(err.line, Some(101));
}

#[test]
fn rows_out_of_date_order_are_rejected() {
    // A leap-year file would carry 29 February after 28 February hour 24 (row 1416, line 1425).
    let text = with_field(&chicago_text(), &[(1416, field::MONTH, "2"), (1416, field::DAY, "29")]);
    let err = parse_error(&text);
    assert_eq!((err.line, err.field), (Some(1425), Some("Month")));
    assert!(err.to_string().contains("expected month 3 day 1 hour 1"), "{err}");
    let err = parse_error(&with_field(&chicago_text(), &[(30, field::HOUR, "8")]));
    assert_eq!((err.line, err.field), (Some(39), Some("Hour")));
}

#[test]
fn unsupported_data_periods_are_rejected() {
    let text = chicago_text().replacen("DATA PERIODS,1,1,", "DATA PERIODS,1,4,", 1);
    let err = parse_error(&text);
    assert_eq!((err.line, err.field), (Some(8), Some("Number of Records per Hour")));
}

#[test]
fn missing_temperatures_are_interpolated() {
    let text = chicago_text();
    let original = Epw::parse(&text, CHICAGO).unwrap();
    // Two consecutive missing dry bulbs (rows 200, 201): filled at 1/3 and 2/3 between rows 199 and 202.
    let edited = with_field(&text, &[(200, field::DRY_BULB, "99.9"), (201, field::DRY_BULB, "99.9")]);
    let epw = Epw::parse(&edited, CHICAGO).unwrap();
    let (a, b) = (original.hours()[199].dry_bulb_c, original.hours()[202].dry_bulb_c);
    assert!((epw.hours()[200].dry_bulb_c - (a + (b - a) / 3.0)).abs() < 1e-12);
    assert!((epw.hours()[201].dry_bulb_c - (a + 2.0 * (b - a) / 3.0)).abs() < 1e-12);
    assert!(epw.hours()[200].filled(field::DRY_BULB) && !epw.hours()[199].filled(field::DRY_BULB));
    assert_eq!(epw.filled().len(), 1);
    assert_eq!((epw.filled()[0].field, epw.filled()[0].hours), ("Dry Bulb Temperature", 2));
    // Across the year end: the last hour is filled from the values at 31 December 23:00 and 1 January 01:00.
    let edited = with_field(&text, &[(HOURS_PER_YEAR - 1, field::RELATIVE_HUMIDITY, "999")]);
    let epw = Epw::parse(&edited, CHICAGO).unwrap();
    let expected =
        (original.hours()[HOURS_PER_YEAR - 2].relative_humidity_pct + original.hours()[0].relative_humidity_pct) / 2.0;
    assert!((epw.hours()[HOURS_PER_YEAR - 1].relative_humidity_pct - expected).abs() < 1e-12);
}

#[test]
fn missing_wind_direction_takes_the_shorter_arc() {
    let text = with_field(
        &chicago_text(),
        &[(300, field::WIND_DIRECTION, "350"), (301, field::WIND_DIRECTION, "999"), (302, field::WIND_DIRECTION, "20")],
    );
    let epw = Epw::parse(&text, CHICAGO).unwrap();
    assert!((epw.hours()[301].wind_direction_deg - 5.0).abs() < 1e-9, "{}", epw.hours()[301].wind_direction_deg);
}

#[test]
fn long_gaps_are_errors() {
    let edits: Vec<(usize, usize, &str)> =
        (500..500 + MAX_FILLED_GAP_HOURS + 1).map(|row| (row, field::PRESSURE, "999999")).collect();
    let err = parse_error(&with_field(&chicago_text(), &edits));
    assert_eq!((err.line, err.field), (Some(509), Some("Atmospheric Station Pressure")));
    assert_eq!(err.problem, EpwProblem::GapTooLong { hours: 25 });
}

#[test]
fn missing_radiation_follows_energyplus() {
    let text = chicago_text();
    let original = Epw::parse(&text, CHICAGO).unwrap();
    // Row 12 is 1 January 12:00–13:00 (sun up).
    let row = 12;
    let edited = with_field(
        &text,
        &[
            (row, field::DIRECT_NORMAL, "9999"),
            (row, field::GLOBAL_HORIZONTAL, "9999"),
            (row, field::HORIZONTAL_INFRARED, "0"),
        ],
    );
    let epw = Epw::parse(&edited, CHICAGO).unwrap();
    let h = &epw.hours()[row];
    assert_eq!(h.direct_normal_wh_m2, 0.0, "missing DNI counts as 0, as in EnergyPlus");
    // GHI rebuilt from DHI + DNI·cos Z = DHI (DNI now 0).
    assert_eq!(h.global_horizontal_wh_m2, original.hours()[row].diffuse_horizontal_wh_m2);
    // Infrared from Clark & Allen: ε = (0.787 + 0.764 ln((min(Tdb,Tdp)+273.15)/273.15))·(1 + 0.0224N − 0.0035N² + 0.00028N³),
    // IR = ε σ (Tdb + 273.15)⁴ with σ = 5.6697e-8 (EnergyPlus WeatherManager).
    let (tdb, tdp, n) = (h.dry_bulb_c, h.dew_point_c, h.opaque_sky_cover_tenths);
    let eps = (0.787 + 0.764 * ((tdb.min(tdp) + 273.15) / 273.15).ln())
        * (1.0 + 0.0224 * n - 0.0035 * n * n + 0.00028 * n.powi(3));
    let ir = eps * 5.6697e-8 * (tdb + 273.15).powi(4);
    assert!((h.horizontal_infrared_wh_m2 - ir).abs() < 1e-9);
    assert!(
        h.filled(field::DIRECT_NORMAL) && h.filled(field::GLOBAL_HORIZONTAL) && h.filled(field::HORIZONTAL_INFRARED)
    );
    // The infrared estimate is of the right size next to the file's own values of the neighbouring hours.
    assert!((h.horizontal_infrared_wh_m2 - original.hours()[row].horizontal_infrared_wh_m2).abs() < 60.0);
}

#[test]
fn sample_reproduces_the_records_at_hour_ends_and_interpolates_between() {
    let epw = Epw::builtin("chicago").unwrap();
    let hours = epw.hours();
    for k in [1usize, 7, 13, 100, 4000, 8759] {
        let s = epw.sample(k as f64);
        assert_eq!(s.dry_bulb_c, hours[k - 1].dry_bulb_c, "hour {k}");
        assert_eq!(s.relative_humidity_pct, hours[k - 1].relative_humidity_pct);
        assert_eq!(s.pressure_pa, hours[k - 1].pressure_pa);
        // Solar values are the hour's mean, placed at the middle of the hour.
        let mid = epw.sample(k as f64 - 0.5);
        assert_eq!(mid.direct_normal_w_m2, hours[k - 1].direct_normal_wh_m2);
        assert_eq!(mid.diffuse_horizontal_w_m2, hours[k - 1].diffuse_horizontal_wh_m2);
    }
    // EnergyPlus Engineering Reference, Table "Illustration of Data Interpolation for 15 minute
    // timesteps": time step 1 of hour h weighs last hour 0.75 and this hour 0.25.
    let h = 4000; // the hour ending at 4000
    let s = epw.sample(h as f64 - 0.75);
    let expected = 0.75 * hours[h - 2].dry_bulb_c + 0.25 * hours[h - 1].dry_bulb_c;
    assert!((s.dry_bulb_c - expected).abs() < 1e-12);
    // Solar weights for 4 time steps (EnergyPlus SolarInterpolation): 0.75, 1, 0.75, 0.5 on this hour,
    // the rest on the previous hour for the first half and on the next hour for the second.
    let (prev, this, next) =
        (hours[h - 2].direct_normal_wh_m2, hours[h - 1].direct_normal_wh_m2, hours[h].direct_normal_wh_m2);
    let steps = [
        (0.25, 0.25 * prev + 0.75 * this),
        (0.5, this),
        (0.75, 0.75 * this + 0.25 * next),
        (1.0, 0.5 * this + 0.5 * next),
    ];
    for (end, expected) in steps {
        let s = epw.sample(h as f64 - 1.0 + end);
        assert!((s.direct_normal_w_m2 - expected).abs() < 1e-9, "time step ending {end}");
    }
}

#[test]
fn sample_wraps_the_year_and_keeps_calendar_fields() {
    let epw = Epw::builtin("fresno").unwrap();
    assert_eq!(epw.sample(0.0).dry_bulb_c, epw.hours()[HOURS_PER_YEAR - 1].dry_bulb_c);
    assert_eq!(epw.sample(8760.0 + 37.25), epw.sample(37.25));
    assert_eq!(epw.sample(-1.0).dry_bulb_c, epw.hours()[HOURS_PER_YEAR - 2].dry_bulb_c);
    assert_eq!(epw.sample(f64::NAN), epw.sample(0.0));
    let s = epw.sample(31.0 * 24.0 + 14.25);
    assert_eq!((s.month, s.day_of_month, s.day_of_year), (2, 1, 32));
    assert!((s.time_of_day_h - 14.25).abs() < 1e-12);
    let end = epw.sample(8759.9);
    assert_eq!((end.month, end.day_of_month, end.day_of_year), (12, 31, 365));
}

#[test]
fn sample_interpolates_wind_direction_across_north() {
    let text = std::fs::read_to_string(data_path(FRESNO)).unwrap();
    let text = with_field(&text, &[(10, field::WIND_DIRECTION, "340"), (11, field::WIND_DIRECTION, "20")]);
    let epw = Epw::parse(&text, FRESNO).unwrap();
    // Row 10 holds the value at 11:00, row 11 at 12:00.
    let s = epw.sample(11.5);
    assert!(
        (s.wind_direction_deg - 0.0).abs() < 1e-9 || (s.wind_direction_deg - 360.0).abs() < 1e-9,
        "{}",
        s.wind_direction_deg
    );
    let s = epw.sample(11.25);
    assert!((s.wind_direction_deg - 350.0).abs() < 1e-9, "{}", s.wind_direction_deg);
}

#[test]
fn sample_carries_the_sun_and_it_is_down_at_night() {
    let epw = Epw::builtin("chicago").unwrap();
    let night = epw.sample(2.0);
    assert!(!night.sun.is_up());
    assert_eq!(night.direct_normal_w_m2, 0.0);
    let summer_noon = epw.sample(171.0 * 24.0 + 12.0);
    assert!(summer_noon.sun.altitude_deg > 65.0, "{}", summer_noon.sun.altitude_deg);
}

#[test]
fn dry_bulb_at_six_is_the_record_of_hour_six() {
    let epw = Epw::builtin("chicago").unwrap();
    assert_eq!(epw.dry_bulb_at_6am_c(1), epw.hours()[5].dry_bulb_c);
    assert_eq!(epw.dry_bulb_at_6am_c(200), epw.hours()[199 * 24 + 5].dry_bulb_c);
    assert_eq!(epw.dry_bulb_at_6am_c(366), epw.dry_bulb_at_6am_c(1));
    assert_eq!(epw.dry_bulb_at_6am_c(0), epw.dry_bulb_at_6am_c(1));
}
