//! Physically absurd values in a building file are refused with an error naming the file, the
//! line, the object and the field (the limits are `mb2c_building::epjson::LIMITS`), whichever
//! object family the value is in; the built-in building passes them all.

use mb2c_building::Building;
use mb2c_building::building::{BUILTIN_BUILDING, BUILTIN_SIZING, BUILTIN_SIZING_NAME};
use mb2c_building::epjson::BuildingError;

/// `text` with the first occurrence of `needle` replaced, and the 1-based line it is on.
fn replaced(text: &str, needle: &str, with: &str) -> (String, usize) {
    let at = text.find(needle).unwrap_or_else(|| panic!("{needle} is in the file"));
    (text.replacen(needle, with, 1), text[..at].matches('\n').count() + 1)
}

fn read(building: &str, sizing: &str) -> Result<Building, BuildingError> {
    Building::from_text("office.epJSON", building, Some((BUILTIN_SIZING_NAME, sizing)))
}

fn assert_names(err: BuildingError, at: &str, object: &str, field: &str, value: &str) {
    assert!(matches!(err, BuildingError::Range(_)), "not a range error: {err}");
    let e = err.to_string();
    assert!(e.starts_with(&format!("{at}: ")), "{e}");
    assert!(e.contains(object) && e.contains(&format!("field `{field}`")) && e.contains(value), "{e}");
    assert!(e.contains("outside the physical range"), "{e}");
}

#[test]
fn the_builtin_building_is_inside_every_limit() {
    read(BUILTIN_BUILDING, BUILTIN_SIZING).expect("the built-in building reads");
}

#[test]
fn an_absurd_material_conductivity_names_file_line_and_field() {
    let (text, line) = replaced(BUILTIN_BUILDING, "\"conductivity\": 0.162,", "\"conductivity\": 162000.0,");
    let err = read(&text, BUILTIN_SIZING).unwrap_err();
    assert_names(err, &format!("office.epJSON:{line}"), "Material \"BR01\"", "conductivity", "162000");
}

#[test]
fn an_efficiency_above_one_names_file_line_and_field() {
    let (text, line) = replaced(BUILTIN_BUILDING, "\"fan_total_efficiency\": 0.7,", "\"fan_total_efficiency\": 7.0,");
    let err = read(&text, BUILTIN_SIZING).unwrap_err();
    assert_names(err, &format!("office.epJSON:{line}"), "\"", "fan_total_efficiency", "7");
}

#[test]
fn a_negative_number_of_people_names_file_line_and_field() {
    let (text, line) = replaced(BUILTIN_BUILDING, "\"number_of_people\": 11,", "\"number_of_people\": -11,");
    let err = read(&text, BUILTIN_SIZING).unwrap_err();
    assert_names(err, &format!("office.epJSON:{line}"), "People", "number_of_people", "-11");
}

#[test]
fn an_absurd_hard_sized_value_is_refused_too() {
    // The fan's maximum flow is autosized in the building file; the companion's number is checked.
    let (sizing, line) = replaced(BUILTIN_SIZING, "\"maximum_flow_rate\": ", "\"maximum_flow_rate\": -");
    let err = read(BUILTIN_BUILDING, &sizing).unwrap_err();
    assert_names(err, &format!("{BUILTIN_SIZING_NAME}:{line}"), "\"", "maximum_flow_rate", "-");
}
