//! Typed access to an epJSON document, with errors that name the file, the object and the field.
//!
//! An epJSON file is `{ "ObjectType": { "Object Name": { "field": value, … }, … }, … }`. Values
//! may be numbers, strings, or the strings `Autosize` / `Autocalculate`; autosized fields are
//! resolved from an optional *sizing* companion document (the hard-sized copy of the same building)
//! where the same object carries the number EnergyPlus's sizing run produced.

use serde_json::{Map, Value};

/// Why a building file could not be turned into a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildingError {
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    #[error("{file}: invalid JSON at line {line}, column {column}: {message}")]
    Json { file: String, line: usize, column: usize, message: String },
    #[error("{file}: {object_type} \"{object}\", field `{field}`: {message}")]
    Field { file: String, object_type: String, object: String, field: String, message: String },
    #[error("{file}: {object_type} \"{object}\": {message}")]
    Object { file: String, object_type: String, object: String, message: String },
    /// A number outside what the field can physically be (see [`LIMITS`]). Boxed: it is the
    /// largest variant, and every `Result` of the crate carries the enum's size.
    #[error("{0}")]
    Range(Box<OutOfRange>),
    #[error("{file}: {message}")]
    Model { file: String, message: String },
}

/// A number outside its field's physical range; `at` is `file:line`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{at}: {object_type} \"{object}\", field `{field}`: {value} is outside the physical range {min} to {max}{unit}"
)]
pub struct OutOfRange {
    pub at: String,
    pub object_type: String,
    pub object: String,
    pub field: String,
    pub value: f64,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
}

/// The physical range of a numeric field, by field-name suffix (epJSON names a quantity the same
/// way in every object type), checked wherever a number is read ([`Obj::num`] and its siblings),
/// so that every object family is covered by one table. Ranges are wide: they catch a wrong unit
/// or a typo (a conductivity of 400 000, a negative thickness), not an unusual design.
pub const LIMITS: &[(&str, f64, f64, &str)] = &[
    ("thickness", 1e-5, 5.0, " m"),
    ("conductivity", 1e-4, 500.0, " W/m-K"),
    ("density", 0.1, 25_000.0, " kg/m3"),
    ("specific_heat", 10.0, 10_000.0, " J/kg-K"),
    ("thermal_resistance", 0.0, 100.0, " m2-K/W"),
    ("absorptance", 0.0, 1.0, ""),
    ("emissivity", 0.0, 1.0, ""),
    ("reflectance_at_normal_incidence", 0.0, 1.0, ""),
    ("transmittance_at_normal_incidence", 0.0, 1.0, ""),
    ("u_factor", 0.05, 10.0, " W/m2-K"),
    ("solar_heat_gain_coefficient", 0.0, 1.0, ""),
    ("fraction_radiant", 0.0, 1.0, ""),
    ("fraction_latent", 0.0, 1.0, ""),
    ("fraction_lost", 0.0, 1.0, ""),
    ("fraction_visible", 0.0, 1.0, ""),
    ("return_air_fraction", 0.0, 1.0, ""),
    ("sensible_heat_fraction", 0.0, 1.0, ""),
    ("sensible_heat_ratio", 0.0, 1.0, ""),
    ("motor_in_airstream_fraction", 0.0, 1.0, ""),
    ("minimum_air_flow_fraction", 0.0, 1.0, ""),
    ("minimum_flow_fraction", 0.0, 1.0, ""),
    ("efficiency", 1e-3, 1.0, ""),
    ("effectiveness", 0.0, 1.0, ""),
    ("view_factor_to_ground", 0.0, 1.0, ""),
    ("cooling_cop", 0.1, 20.0, ""),
    ("number_of_people", 0.0, 1e5, ""),
    ("people_per_floor_area", 0.0, 10.0, " person/m2"),
    ("floor_area_per_person", 0.0, 1e5, " m2/person"),
    ("air_changes_per_hour", 0.0, 100.0, " 1/h"),
    ("pressure_rise", 0.0, 1e5, " Pa"),
    ("setpoint_temperature", -100.0, 100.0, " C"),
    ("limit_dry_bulb_temperature", -100.0, 100.0, " C"),
    ("ceiling_height", 0.0, 1000.0, " m"),
    ("volume", 0.0, 1e8, " m3"),
    ("floor_area", 0.0, 1e7, " m2"),
    ("multiplier", 1.0, 1e4, ""),
    ("flow_rate", 0.0, 1e4, " m3/s"),
    ("flow_per_person", 0.0, 1.0, " m3/s-person"),
    ("flow_per_zone", 0.0, 1e3, " m3/s"),
    ("flow_per_zone_floor_area", 0.0, 1.0, " m3/s-m2"),
    ("flow_rate_per_floor_area", 0.0, 1.0, " m3/s-m2"),
    ("flow_rate_per_exterior_surface_area", 0.0, 1.0, " m3/s-m2"),
    ("cooling_capacity", 0.0, 1e8, " W"),
    ("nominal_capacity", 0.0, 1e8, " W"),
    ("basin_heater_capacity", 0.0, 1e5, " W/K"),
];

/// The physical range of `field`: the longest matching suffix of [`LIMITS`].
pub fn limit_of(field: &str) -> Option<(f64, f64, &'static str)> {
    LIMITS
        .iter()
        .filter(|(suffix, ..)| field.ends_with(suffix))
        .max_by_key(|(suffix, ..)| suffix.len())
        .map(|&(_, min, max, unit)| (min, max, unit))
}

/// The 1-based line of `"key":` in `text` at or after byte `from`, and the byte after it.
fn find_key(text: &str, from: usize, key: &str) -> Option<(usize, usize)> {
    let quoted = format!("\"{key}\"");
    let mut at = from;
    while let Some(i) = text.get(at..)?.find(&quoted) {
        let start = at + i;
        let end = start + quoted.len();
        if text[end..].trim_start().starts_with(':') {
            return Some((text[..start].matches('\n').count() + 1, end));
        }
        at = end;
    }
    None
}

/// The line of `field` of object `name` of `object_type` in an epJSON text (or of the object,
/// if the field is not written out): keys are found in nesting order.
fn line_of(text: &str, object_type: &str, name: &str, field: &str) -> Option<usize> {
    let (_, after_type) = find_key(text, 0, object_type)?;
    let (object_line, after_name) = find_key(text, after_type, name)?;
    let top = field.split('[').next().unwrap_or(field);
    Some(find_key(text, after_name, top).map_or(object_line, |(line, _)| line))
}

/// A parsed epJSON document and, optionally, its hard-sized companion.
#[derive(Debug)]
pub struct Document {
    pub file: String,
    /// The source text, to name the line of a value in errors.
    text: String,
    root: Map<String, Value>,
    /// The hard-sized companion: file name, parsed root, source text.
    sizing: Option<(String, Map<String, Value>, String)>,
}

impl Document {
    pub fn parse(file: &str, text: &str, sizing: Option<(&str, &str)>) -> Result<Self, BuildingError> {
        let root = parse_root(file, text)?;
        let sizing = match sizing {
            Some((sfile, stext)) => Some((sfile.to_string(), parse_root(sfile, stext)?, stext.to_string())),
            None => None,
        };
        Ok(Self { file: file.to_string(), text: text.to_string(), root, sizing })
    }

    pub fn model_error(&self, message: impl Into<String>) -> BuildingError {
        BuildingError::Model { file: self.file.clone(), message: message.into() }
    }

    /// Every object of `object_type`, in file order.
    pub fn objects<'a>(&'a self, object_type: &'a str) -> impl Iterator<Item = Obj<'a>> + 'a {
        self.root
            .get(object_type)
            .and_then(Value::as_object)
            .into_iter()
            .flat_map(move |m| m.iter())
            .map(move |(name, v)| Obj { doc: self, object_type, name, fields: v.as_object() })
    }

    /// The object types present, in file order.
    pub fn object_types(&self) -> impl Iterator<Item = &str> {
        self.root.keys().map(String::as_str)
    }

    pub fn count(&self, object_type: &str) -> usize {
        self.root.get(object_type).and_then(Value::as_object).map_or(0, Map::len)
    }

    /// The object of that type and name (names compare case-insensitively, as in EnergyPlus).
    pub fn find<'a>(&'a self, object_type: &'a str, name: &str) -> Option<Obj<'a>> {
        self.objects(object_type).find(|o| o.name.eq_ignore_ascii_case(name))
    }

    /// The single object of a type (e.g. `Building`), if present.
    pub fn single<'a>(&'a self, object_type: &'a str) -> Option<Obj<'a>> {
        self.objects(object_type).next()
    }

    fn sizing_value(&self, object_type: &str, name: &str, field: &str) -> Option<(&str, &Value)> {
        let (file, root, _) = self.sizing.as_ref()?;
        let objs = root.get(object_type)?.as_object()?;
        let obj = objs.iter().find(|(n, _)| n.eq_ignore_ascii_case(name))?.1.as_object()?;
        obj.get(field).map(|v| (file.as_str(), v))
    }
}

fn parse_root(file: &str, text: &str) -> Result<Map<String, Value>, BuildingError> {
    let v: Value = serde_json::from_str(text).map_err(|e| BuildingError::Json {
        file: file.to_string(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    match v {
        Value::Object(m) => Ok(m),
        _ => Err(BuildingError::Model { file: file.to_string(), message: "the top level is not a JSON object".into() }),
    }
}

/// One object of an epJSON document.
#[derive(Clone, Copy)]
pub struct Obj<'a> {
    doc: &'a Document,
    pub object_type: &'a str,
    pub name: &'a str,
    fields: Option<&'a Map<String, Value>>,
}

impl<'a> Obj<'a> {
    pub fn field_error(&self, field: &str, message: impl Into<String>) -> BuildingError {
        BuildingError::Field {
            file: self.doc.file.clone(),
            object_type: self.object_type.to_string(),
            object: self.name.to_string(),
            field: field.to_string(),
            message: message.into(),
        }
    }

    pub fn error(&self, message: impl Into<String>) -> BuildingError {
        BuildingError::Object {
            file: self.doc.file.clone(),
            object_type: self.object_type.to_string(),
            object: self.name.to_string(),
            message: message.into(),
        }
    }

    pub fn raw(&self, field: &str) -> Option<&'a Value> {
        self.fields?.get(field)
    }

    pub fn has(&self, field: &str) -> bool {
        self.raw(field).is_some()
    }

    /// A required number; `Autosize`/`Autocalculate` are errors here (see [`Obj::sized`]).
    pub fn num(&self, field: &str) -> Result<f64, BuildingError> {
        match self.raw(field) {
            None => Err(self.field_error(field, "missing (required)")),
            Some(v) => self.as_num(field, v),
        }
    }

    pub fn num_or(&self, field: &str, default: f64) -> Result<f64, BuildingError> {
        match self.raw(field) {
            None => Ok(default),
            Some(v) => self.as_num(field, v),
        }
    }

    /// A number that may be autosized: resolved from the sizing companion document.
    pub fn sized(&self, field: &str) -> Result<f64, BuildingError> {
        match self.raw(field) {
            None => Err(self.field_error(field, "missing (required)")),
            Some(v) if is_auto(v) => match self.doc.sizing_value(self.object_type, self.name, field) {
                Some((file, sv)) if !is_auto(sv) => sv
                    .as_f64()
                    .ok_or_else(|| {
                        self.field_error(
                            field,
                            format!("is autosized and the sizing file {file} has a non-number for it: {sv}"),
                        )
                    })
                    .and_then(|x| self.in_sizing_range(field, x)),
                Some((file, _)) => Err(self.field_error(field, format!("is autosized in the sizing file {file} too"))),
                None => Err(self.field_error(
                    field,
                    "is autosized and no hard-sized value is available (provide the hard-sized companion file)",
                )),
            },
            Some(v) => self.as_num(field, v),
        }
    }

    /// Like [`Obj::sized`], but a missing field (or an autosized one without a sizing value) gives `None`.
    pub fn sized_opt(&self, field: &str) -> Result<Option<f64>, BuildingError> {
        match self.raw(field) {
            None => Ok(None),
            Some(v) if is_auto(v) => match self.doc.sizing_value(self.object_type, self.name, field) {
                Some((_, sv)) if !is_auto(sv) => sv.as_f64().map(|x| self.in_sizing_range(field, x)).transpose(),
                _ => Ok(None),
            },
            Some(v) => self.as_num(field, v).map(Some),
        }
    }

    fn as_num(&self, field: &str, v: &Value) -> Result<f64, BuildingError> {
        let x = match v {
            Value::Number(n) => n.as_f64(),
            Value::String(s) => s.trim().parse::<f64>().ok(),
            _ => None,
        };
        match x {
            Some(x) if x.is_finite() => self.in_range(field, x),
            _ => Err(self.field_error(field, format!("expected a number, found {v}"))),
        }
    }

    /// `x` if it is inside the physical range of `field` ([`LIMITS`]), else an error naming the
    /// file, line and field.
    fn in_range(&self, field: &str, x: f64) -> Result<f64, BuildingError> {
        self.in_range_of(field, x, &self.doc.file, &self.doc.text)
    }

    /// [`Obj::in_range`] for a value taken from the hard-sized companion (named in the error).
    fn in_sizing_range(&self, field: &str, x: f64) -> Result<f64, BuildingError> {
        match &self.doc.sizing {
            Some((file, _, text)) => self.in_range_of(field, x, file, text),
            None => self.in_range(field, x),
        }
    }

    fn in_range_of(&self, field: &str, x: f64, file: &str, text: &str) -> Result<f64, BuildingError> {
        let key = field.rsplit('.').next().unwrap_or(field);
        match limit_of(key) {
            Some((min, max, unit)) if !(min..=max).contains(&x) => {
                let line = line_of(text, self.object_type, self.name, field);
                Err(BuildingError::Range(Box::new(OutOfRange {
                    at: match line {
                        Some(line) => format!("{file}:{line}"),
                        None => file.to_string(),
                    },
                    object_type: self.object_type.to_string(),
                    object: self.name.to_string(),
                    field: field.to_string(),
                    value: x,
                    min,
                    max,
                    unit,
                })))
            }
            _ => Ok(x),
        }
    }

    pub fn str(&self, field: &str) -> Result<&'a str, BuildingError> {
        match self.raw(field) {
            None => Err(self.field_error(field, "missing (required)")),
            Some(Value::String(s)) => Ok(s.as_str()),
            Some(v) => Err(self.field_error(field, format!("expected a string, found {v}"))),
        }
    }

    pub fn str_opt(&self, field: &str) -> Result<Option<&'a str>, BuildingError> {
        match self.raw(field) {
            None => Ok(None),
            Some(Value::String(s)) if s.trim().is_empty() => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.as_str())),
            Some(v) => Err(self.field_error(field, format!("expected a string, found {v}"))),
        }
    }

    /// An array of objects (extensible fields such as `vertices`).
    pub fn array(&self, field: &str) -> Result<&'a [Value], BuildingError> {
        match self.raw(field) {
            None => Err(self.field_error(field, "missing (required)")),
            Some(Value::Array(a)) => Ok(a.as_slice()),
            Some(v) => Err(self.field_error(field, format!("expected an array, found {v}"))),
        }
    }

    /// A number inside element `index` of array field `field`.
    pub fn array_num(&self, field: &str, index: usize, key: &str) -> Result<f64, BuildingError> {
        let item = self.array(field)?.get(index).and_then(Value::as_object);
        let where_ = format!("{field}[{index}].{key}");
        match item.and_then(|m| m.get(key)) {
            None => Err(self.field_error(&where_, "missing (required)")),
            Some(v) => self.as_num(&where_, v),
        }
    }

    pub fn array_str(&self, field: &str, index: usize, key: &str) -> Result<&'a str, BuildingError> {
        let item = self.array(field)?.get(index).and_then(Value::as_object);
        let where_ = format!("{field}[{index}].{key}");
        match item.and_then(|m| m.get(key)) {
            Some(Value::String(s)) => Ok(s.as_str()),
            None => Err(self.field_error(&where_, "missing (required)")),
            Some(v) => Err(self.field_error(&where_, format!("expected a string, found {v}"))),
        }
    }
}

fn is_auto(v: &Value) -> bool {
    matches!(v, Value::String(s) if s.eq_ignore_ascii_case("autosize") || s.eq_ignore_ascii_case("autocalculate"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_file_object_and_field() {
        let doc = Document::parse(
            "b.epJSON",
            r#"{"Fan:VariableVolume": {"F": {"pressure_rise": "abc", "maximum_flow_rate": "Autosize"}}}"#,
            None,
        )
        .unwrap();
        let fan = doc.find("Fan:VariableVolume", "f").unwrap();
        let e = fan.num("pressure_rise").unwrap_err().to_string();
        assert!(
            e.contains("b.epJSON") && e.contains("Fan:VariableVolume \"F\"") && e.contains("`pressure_rise`"),
            "{e}"
        );
        let e = fan.sized("maximum_flow_rate").unwrap_err().to_string();
        assert!(e.contains("autosized"), "{e}");
        let e = fan.num("motor_efficiency").unwrap_err().to_string();
        assert!(e.contains("missing"), "{e}");
    }

    #[test]
    fn autosized_fields_come_from_the_sizing_file() {
        let doc = Document::parse(
            "a",
            r#"{"Fan:VariableVolume": {"F": {"maximum_flow_rate": "Autosize"}}}"#,
            Some(("s", r#"{"Fan:VariableVolume": {"F": {"maximum_flow_rate": 2.5}}}"#)),
        )
        .unwrap();
        assert_eq!(doc.find("Fan:VariableVolume", "F").unwrap().sized("maximum_flow_rate").unwrap(), 2.5);
    }

    #[test]
    fn json_syntax_errors_give_line_and_column() {
        let e = Document::parse("x.epJSON", "{\n  \"Zone\": {,}\n}", None).unwrap_err();
        match e {
            BuildingError::Json { line, .. } => assert_eq!(line, 2),
            other => panic!("{other}"),
        }
    }
}
