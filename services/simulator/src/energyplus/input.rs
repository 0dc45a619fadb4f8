//! What the backend reads from the building's epJSON (through the simulator's epJSON reader and
//! schedule evaluator, `embedded::{epjson, schedules}`), and the per-run copy it writes.
//!
//! Deliberately less than the embedded model reads: EnergyPlus simulates the building, so only
//! the controlled zones, their People objects and the time step matter here, and any building
//! EnergyPlus accepts with dual-setpoint thermostats and Fanger comfort will do.

use std::path::Path;

use mb2c_msgs::ZoneInfo;
use serde_json::{Map, Value, json};

use super::EnergyPlusError;
use super::calendar::{Calendar, WEEKDAYS};
use mb2c_building::epjson::{BuildingError, Document};
use mb2c_building::schedules::{ScheduleId, ScheduleSet};

/// A People object, as far as occupancy and comfort go.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PeopleObject {
    /// The object's name (the key of its comfort variables).
    pub name: String,
    /// Index into `Building::zones`.
    pub zone: usize,
    /// People at a schedule value of 1.
    pub design_count: f64,
    /// `number_of_people_schedule_name`, as written.
    pub schedule_name: String,
    pub schedule: ScheduleId,
}

/// The controlled building, read from its epJSON.
#[derive(Debug, Clone)]
pub(crate) struct Building {
    /// File stem, e.g. `5ZoneAutoDXVAV_25.2`.
    pub name: String,
    /// The thermostat-controlled zones, in the file's order of `Zone` objects.
    pub zones: Vec<ZoneInfo>,
    pub people: Vec<PeopleObject>,
    pub schedules: ScheduleSet,
    pub steps_per_hour: u32,
    /// The file as JSON, for the per-run copy.
    document: Map<String, Value>,
}

/// Output variables (at time-step frequency, every key) the per-run copy can add for checking the
/// backend against EnergyPlus's own output file.
pub const CHECK_VARIABLES: [&str; 15] = [
    "Zone Air Temperature",
    "Zone Air Relative Humidity",
    "Zone Air System Sensible Heating Energy",
    "Zone Air System Sensible Cooling Energy",
    "Zone Thermostat Heating Setpoint Temperature",
    "Zone Thermostat Cooling Setpoint Temperature",
    "Zone People Occupant Count",
    "Zone Thermal Comfort Fanger Model PMV",
    "Site Outdoor Air Drybulb Temperature",
    "Site Outdoor Air Relative Humidity",
    "Site Diffuse Solar Radiation Rate per Area",
    "Site Direct Solar Radiation Rate per Area",
    "Site Solar Altitude Angle",
    "Site Wind Speed",
    "Site Wind Direction",
];
/// The meter reported alongside [`CHECK_VARIABLES`].
pub const HVAC_ELECTRICITY_METER: &str = "Electricity:HVAC";

impl Building {
    pub(crate) fn load(path: &Path) -> Result<Self, EnergyPlusError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BuildingError::Io { file: path.display().to_string(), message: e.to_string() })?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Ok(Self::from_text(&path.display().to_string(), &name, &text)?)
    }

    fn from_text(file: &str, name: &str, text: &str) -> Result<Self, BuildingError> {
        let doc = Document::parse(file, text, None)?;
        let steps_per_hour = match doc.single("Timestep") {
            None => 6, // EnergyPlus's default
            Some(t) => {
                let n = t.num_or("number_of_timesteps_per_hour", 6.0)?;
                if !(1.0..=60.0).contains(&n) || n.fract() != 0.0 || 60 % (n as u32) != 0 {
                    return Err(t.field_error(
                        "number_of_timesteps_per_hour",
                        format!("{n} does not divide the hour into whole minutes"),
                    ));
                }
                n as u32
            }
        };
        for sc in doc.objects("SimulationControl") {
            if sc.str_opt("run_simulation_for_weather_file_run_periods")?.is_some_and(|v| v.eq_ignore_ascii_case("No"))
            {
                return Err(sc.field_error(
                    "run_simulation_for_weather_file_run_periods",
                    "is No: the backend needs the weather-file run",
                ));
            }
        }

        // Thermostat-controlled zones, in the order of the Zone objects.
        let mut controlled = Vec::new();
        for t in doc.objects("ZoneControl:Thermostat") {
            let zone = t.str("zone_or_zonelist_name")?;
            if doc.find("Zone", zone).is_none() {
                return Err(t.field_error(
                    "zone_or_zonelist_name",
                    format!("\"{zone}\" is not a Zone (zone lists are not supported)"),
                ));
            }
            controlled.push(zone);
        }
        let mut zones = Vec::new();
        for z in doc.objects("Zone").filter(|z| controlled.iter().any(|c| c.eq_ignore_ascii_case(z.name))) {
            let floor_area_m2 = match z.sized_opt("floor_area")? {
                Some(a) if a > 0.0 => a,
                _ => {
                    let mut area = 0.0;
                    for s in doc.objects("BuildingSurface:Detailed") {
                        let is_floor = s.str_opt("surface_type")?.is_some_and(|t| t.eq_ignore_ascii_case("Floor"));
                        if is_floor && s.str_opt("zone_name")?.is_some_and(|n| n.eq_ignore_ascii_case(z.name)) {
                            area += polygon_area(&s)?;
                        }
                    }
                    if area <= 0.0 {
                        return Err(z.error("has no floor_area and no floor surface to compute it from"));
                    }
                    area
                }
            };
            let volume_m3 = match z.sized_opt("volume")? {
                Some(v) if v > 0.0 => v,
                _ => match z.sized_opt("ceiling_height")? {
                    Some(h) if h > 0.0 => floor_area_m2 * h,
                    _ => {
                        return Err(z.error(
                            "neither volume nor ceiling_height is given (autocalculated volumes are not supported)",
                        ));
                    }
                },
            };
            zones.push(ZoneInfo { name: z.name.to_string(), floor_area_m2, volume_m3, design_occupants: 0.0 });
        }
        if zones.is_empty() {
            return Err(doc.model_error("no zone has a ZoneControl:Thermostat: nothing to control"));
        }

        let mut schedules = ScheduleSet::default();
        let mut people = Vec::new();
        for p in doc.objects("People") {
            let field = "zone_or_zonelist_or_space_or_spacelist_name";
            let zone_name = p.str(field)?;
            let Some(zone) = zones.iter().position(|z| z.name.eq_ignore_ascii_case(zone_name)) else {
                if doc.find("Zone", zone_name).is_some() {
                    continue; // people in an uncontrolled zone do not matter here
                }
                return Err(p.field_error(
                    field,
                    format!("\"{zone_name}\" is not a Zone (lists and spaces are not supported)"),
                ));
            };
            let method = p.str_opt("number_of_people_calculation_method")?.unwrap_or("People");
            let area = zones[zone].floor_area_m2;
            let non_negative = |f: &str| -> Result<f64, BuildingError> {
                let v = p.num(f)?;
                if v < 0.0 { Err(p.field_error(f, format!("{v} is negative"))) } else { Ok(v) }
            };
            let design_count = match method.to_ascii_lowercase().as_str() {
                "people" => non_negative("number_of_people")?,
                "people/area" => non_negative("people_per_floor_area")? * area,
                "area/person" => {
                    let per = non_negative("floor_area_per_person")?;
                    if per > 0.0 { area / per } else { 0.0 }
                }
                other => {
                    return Err(
                        p.field_error("number_of_people_calculation_method", format!("unknown method \"{other}\""))
                    );
                }
            };
            let mut fanger = false;
            for i in 1..=7 {
                fanger |= p
                    .str_opt(&format!("thermal_comfort_model_{i}_type"))?
                    .is_some_and(|t| t.eq_ignore_ascii_case("Fanger"));
            }
            if !fanger {
                return Err(p.error("has no Fanger thermal comfort model: add thermal_comfort_model_1_type \"Fanger\" (the observation needs PMV)"));
            }
            let schedule = schedules.resolve(&doc, &p, "number_of_people_schedule_name")?;
            zones[zone].design_occupants += design_count;
            people.push(PeopleObject {
                name: p.name.to_string(),
                zone,
                design_count,
                schedule_name: p.str("number_of_people_schedule_name")?.to_string(),
                schedule,
            });
        }
        // The document parsed fine above, so it is a JSON object.
        let document = match serde_json::from_str(text) {
            Ok(Value::Object(map)) => map,
            _ => return Err(doc.model_error("the top level is not a JSON object")),
        };
        Ok(Self { name: name.to_string(), zones, people, schedules, steps_per_hour, document })
    }

    /// The per-run copy: the building with one RunPeriod covering `calendar`, plus (if
    /// `check_outputs`) the [`CHECK_VARIABLES`] and the HVAC electricity meter at time-step frequency.
    pub(crate) fn run_copy(&self, calendar: &Calendar, check_outputs: bool) -> String {
        let mut doc = self.document.clone();
        // Keep the file's own run-period options (holidays, daylight saving, …); only the dates change.
        let mut period = match doc.get("RunPeriod") {
            Some(Value::Object(periods)) => {
                periods.values().next().and_then(Value::as_object).cloned().unwrap_or_default()
            }
            _ => Map::new(),
        };
        let (first, last) = (calendar.first_day(), calendar.last_day());
        period.insert("begin_year".into(), json!(first.year));
        period.insert("begin_month".into(), json!(first.month));
        period.insert("begin_day_of_month".into(), json!(first.day));
        period.insert("end_year".into(), json!(last.year));
        period.insert("end_month".into(), json!(last.month));
        period.insert("end_day_of_month".into(), json!(last.day));
        period.insert("day_of_week_for_start_day".into(), json!(WEEKDAYS[usize::from(first.weekday)]));
        doc.insert("RunPeriod".into(), json!({ "mb2c episode": period }));
        if check_outputs {
            let variables = doc.entry("Output:Variable").or_insert_with(|| json!({}));
            if let Value::Object(map) = variables {
                for (i, v) in CHECK_VARIABLES.iter().enumerate() {
                    map.insert(
                        format!("mb2c check {i}"),
                        json!({ "key_value": "*", "variable_name": v, "reporting_frequency": "Timestep" }),
                    );
                }
            }
            let meters = doc.entry("Output:Meter").or_insert_with(|| json!({}));
            if let Value::Object(map) = meters {
                map.insert(
                    "mb2c check meter".into(),
                    json!({ "key_name": HVAC_ELECTRICITY_METER, "reporting_frequency": "Timestep" }),
                );
            }
        }
        serde_json::to_string_pretty(&Value::Object(doc)).expect("a JSON value always serialises")
    }
}

/// Area of a planar surface from its epJSON vertices (Newell's method).
fn polygon_area(surface: &mb2c_building::epjson::Obj) -> Result<f64, BuildingError> {
    let n = surface.array("vertices")?.len();
    if n < 3 {
        return Err(surface.field_error("vertices", format!("{n} vertices do not make a surface")));
    }
    let mut points = Vec::with_capacity(n);
    for i in 0..n {
        let c = |axis: &str| surface.array_num("vertices", i, &format!("vertex_{axis}_coordinate"));
        points.push([c("x")?, c("y")?, c("z")?]);
    }
    let mut normal = [0.0; 3];
    for (i, a) in points.iter().enumerate() {
        let b = points[(i + 1) % n];
        normal[0] += (a[1] - b[1]) * (a[2] + b[2]);
        normal[1] += (a[2] - b[2]) * (a[0] + b[0]);
        normal[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    Ok((normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]).sqrt() / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Period;
    use std::path::PathBuf;

    fn building_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/energyplus/5ZoneAutoDXVAV_25.2.epJSON")
    }

    #[test]
    fn the_five_zone_office_is_read() {
        let b = Building::load(&building_path()).unwrap();
        let names: Vec<&str> = b.zones.iter().map(|z| z.name.as_str()).collect();
        assert_eq!(names, ["SPACE1-1", "SPACE2-1", "SPACE3-1", "SPACE4-1", "SPACE5-1"]);
        // The areas data/README.md quotes.
        for (zone, area) in b.zones.iter().zip([99.16, 42.73, 96.48, 42.73, 182.49]) {
            assert!((zone.floor_area_m2 - area).abs() < 0.01, "{}: {}", zone.name, zone.floor_area_m2);
        }
        assert!((b.zones[0].volume_m3 - 239.247).abs() < 0.001);
        let people: Vec<f64> = b.zones.iter().map(|z| z.design_occupants).collect();
        assert_eq!(people, [11.0, 5.0, 11.0, 5.0, 20.0]);
        assert_eq!(b.people.len(), 5);
        assert!(b.people.iter().all(|p| p.schedule_name == "OCCUPY-1"));
        assert_eq!(b.steps_per_hour, 4);
    }

    #[test]
    fn the_run_copy_sets_the_period_and_keeps_the_options() {
        let b = Building::load(&building_path()).unwrap();
        let cal = Calendar::new(&Period { start_year: 1993, start_month: 7, start_day: 30, days: 5 }, 4).unwrap();
        let copy: Value = serde_json::from_str(&b.run_copy(&cal, true)).unwrap();
        let periods = copy["RunPeriod"].as_object().unwrap();
        assert_eq!(periods.len(), 1);
        let p = &periods["mb2c episode"];
        assert_eq!(
            (p["begin_year"].as_i64(), p["begin_month"].as_u64(), p["begin_day_of_month"].as_u64()),
            (Some(1993), Some(7), Some(30))
        );
        assert_eq!(
            (p["end_year"].as_i64(), p["end_month"].as_u64(), p["end_day_of_month"].as_u64()),
            (Some(1993), Some(8), Some(3))
        );
        assert_eq!(p["day_of_week_for_start_day"], "Friday");
        assert_eq!(p["use_weather_file_daylight_saving_period"], "Yes");
        assert_eq!(copy["Output:Variable"].as_object().unwrap().len(), CHECK_VARIABLES.len());
        assert_eq!(copy["Output:Meter"]["mb2c check meter"]["key_name"], HVAC_ELECTRICITY_METER);
        let lean: Value = serde_json::from_str(&b.run_copy(&cal, false)).unwrap();
        assert!(lean.get("Output:Variable").is_none());
    }

    #[test]
    fn bad_buildings_are_named_with_the_object_and_field() {
        let base: Map<String, Value> =
            serde_json::from_str(&std::fs::read_to_string(building_path()).unwrap()).unwrap();
        let with = |edit: &dyn Fn(&mut Map<String, Value>)| {
            let mut doc = base.clone();
            edit(&mut doc);
            let text = serde_json::to_string(&doc).unwrap();
            Building::from_text("bad.epJSON", "bad", &text).unwrap_err().to_string()
        };
        let e = with(&|d| {
            d["People"]["SPACE2-1 People 1"]["number_of_people"] = json!([1]);
        });
        assert!(e.contains("bad.epJSON") && e.contains("SPACE2-1 People 1") && e.contains("number_of_people"), "{e}");
        let e = with(&|d| {
            d["People"]["SPACE3-1 People 1"].as_object_mut().unwrap().remove("thermal_comfort_model_1_type");
        });
        assert!(e.contains("Fanger") && e.contains("SPACE3-1 People 1"), "{e}");
        let e = with(&|d| {
            d["Timestep"]["Timestep 1"]["number_of_timesteps_per_hour"] = json!(7);
        });
        assert!(e.contains("number_of_timesteps_per_hour"), "{e}");
        let e = with(&|d| {
            d.remove("ZoneControl:Thermostat");
        });
        assert!(e.contains("ZoneControl:Thermostat"), "{e}");
        let e = Building::load(Path::new("/nonexistent/x.epJSON")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.epJSON"), "{e}");
    }
}
