//! `Schedule:Compact` (and `Schedule:Constant`) parsing and evaluation.
//!
//! A compact schedule is a sequence of `Through: MM/DD` blocks, each holding `For: <day types>`
//! rules, each holding `Until: HH:MM, value` intervals. A value applies from the previous `Until`
//! time up to its own. Day types: `Sunday` … `Saturday`, `Weekdays`, `Weekends`, `Holiday(s)`,
//! `SummerDesignDay`, `WinterDesignDay`, `CustomDay1/2`, `AllDays`, `AllOtherDays` (every day type
//! not matched by an earlier rule of the same block). `Interpolate: No` is accepted; averaging or
//! linear interpolation is rejected rather than silently ignored.

use super::calendar::{SimDay, day_of_year};
use super::epjson::{BuildingError, Document, Obj};
use serde_json::Value;

const HOLIDAY: u16 = 1 << 7;
const SUMMER_DESIGN: u16 = 1 << 8;
const WINTER_DESIGN: u16 = 1 << 9;
const CUSTOM1: u16 = 1 << 10;
const CUSTOM2: u16 = 1 << 11;
const WEEKDAYS: u16 = 0b0111110;
const WEEKENDS: u16 = 0b1000001;
const ALL: u16 = 0x0fff;

#[derive(Debug, Clone, PartialEq)]
struct DayRule {
    mask: u16,
    /// (minute of day the value lasts until, value), increasing; the last ends at 1440.
    intervals: Vec<(u16, f64)>,
}

#[derive(Debug, Clone, PartialEq)]
struct Through {
    /// Last day of the block (1..=365).
    end_day_of_year: u32,
    rules: Vec<DayRule>,
}

/// A parsed schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub name: String,
    blocks: Vec<Through>,
}

/// Identifies a schedule in a [`ScheduleSet`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ScheduleId(pub usize);

/// Every schedule the model uses, looked up by name once at build time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScheduleSet {
    schedules: Vec<Schedule>,
}

impl ScheduleSet {
    /// Resolves (and parses on first use) the schedule `name`, referenced from `obj.field`.
    pub fn resolve(&mut self, doc: &Document, obj: &Obj, field: &str) -> Result<ScheduleId, BuildingError> {
        let name = obj.str(field)?;
        if let Some(i) = self.schedules.iter().position(|s| s.name.eq_ignore_ascii_case(name)) {
            return Ok(ScheduleId(i));
        }
        let schedule = if let Some(s) = doc.find("Schedule:Compact", name) {
            parse_compact(&s)?
        } else if let Some(s) = doc.find("Schedule:Constant", name) {
            let v = s.num("hourly_value")?;
            Schedule {
                name: s.name.to_string(),
                blocks: vec![Through {
                    end_day_of_year: 365,
                    rules: vec![DayRule { mask: ALL, intervals: vec![(1440, v)] }],
                }],
            }
        } else {
            return Err(obj.field_error(
                field,
                format!("schedule \"{name}\" is not a Schedule:Compact or Schedule:Constant in the file"),
            ));
        };
        self.schedules.push(schedule);
        Ok(ScheduleId(self.schedules.len() - 1))
    }

    pub fn optional(&mut self, doc: &Document, obj: &Obj, field: &str) -> Result<Option<ScheduleId>, BuildingError> {
        if obj.str_opt(field)?.is_some() { self.resolve(doc, obj, field).map(Some) } else { Ok(None) }
    }

    pub fn get(&self, id: ScheduleId) -> &Schedule {
        &self.schedules[id.0]
    }

    pub fn value(&self, id: ScheduleId, day: &SimDay, minute: f64) -> f64 {
        self.schedules[id.0].value(day, minute)
    }

    pub fn len(&self) -> usize {
        self.schedules.len()
    }

    pub fn is_empty(&self) -> bool {
        self.schedules.is_empty()
    }
}

impl Schedule {
    /// Value at `minute` (0 ≤ minute < 1440) of `day`. Ordinary days only: the weekday bit
    /// (holidays and design days never occur in a weather-file run of this model).
    pub fn value(&self, day: &SimDay, minute: f64) -> f64 {
        let bit = 1u16 << day.weekday;
        let block = self
            .blocks
            .iter()
            .find(|b| day.day_of_year <= b.end_day_of_year)
            .unwrap_or(&self.blocks[self.blocks.len() - 1]);
        let Some(rule) = block.rules.iter().find(|r| r.mask & bit != 0) else {
            return 0.0;
        };
        rule.intervals
            .iter()
            .find(|(until, _)| minute < f64::from(*until))
            .map_or(rule.intervals[rule.intervals.len() - 1].1, |(_, v)| *v)
    }

    /// The largest value it takes on any ordinary day.
    pub fn max_value(&self) -> f64 {
        self.blocks
            .iter()
            .flat_map(|b| &b.rules)
            .flat_map(|r| &r.intervals)
            .map(|(_, v)| *v)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

fn field_text(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.trim().to_string()),
        Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

fn parse_compact(s: &Obj) -> Result<Schedule, BuildingError> {
    let data = s.array("data")?;
    let mut parser = CompactParser::default();
    for (i, item) in data.iter().enumerate() {
        let where_ = format!("data[{i}]");
        let raw = item
            .as_object()
            .and_then(|m| m.get("field"))
            .ok_or_else(|| s.field_error(&where_, "expected {\"field\": …}"))?;
        parser.field(s, &where_, raw)?;
    }
    if parser.pending_until.is_some() {
        return Err(s.field_error("data", "ends with \"Until\" but no value"));
    }
    check_compact(s, &parser.blocks)?;
    Ok(Schedule { name: s.name.to_string(), blocks: parser.blocks })
}

/// A `Schedule:Compact` being read field by field.
#[derive(Default)]
struct CompactParser {
    blocks: Vec<Through>,
    /// An `Until` time waiting for its value (the next field).
    pending_until: Option<u16>,
    /// Day types matched by earlier rules of the current block.
    covered: u16,
}

impl CompactParser {
    /// One field of `data`; `where_` names it in errors.
    fn field(&mut self, s: &Obj, where_: &str, raw: &Value) -> Result<(), BuildingError> {
        if let Some(until) = self.pending_until.take() {
            return self.value(s, where_, raw, until);
        }
        let text = field_text(raw).ok_or_else(|| s.field_error(where_, format!("expected text, found {raw}")))?;
        let lower = text.to_ascii_lowercase();
        if let Some(rest) = lower.strip_prefix("through:") {
            let (m, d) =
                parse_date(rest.trim()).ok_or_else(|| s.field_error(where_, format!("bad date in \"{text}\"")))?;
            if let Some(prev) = self.blocks.last()
                && prev.rules.is_empty()
            {
                return Err(s.field_error(where_, "a \"Through\" block has no \"For\" rule"));
            }
            self.blocks.push(Through { end_day_of_year: day_of_year(m, d), rules: Vec::new() });
            self.covered = 0;
        } else if let Some(rest) = lower.strip_prefix("for:") {
            self.for_rule(s, where_, rest)?;
        } else if let Some(rest) = lower.strip_prefix("interpolate:") {
            if rest.trim() != "no" {
                return Err(s.field_error(where_, format!("only \"Interpolate: No\" is supported, found \"{text}\"")));
            }
        } else if let Some(rest) = lower.strip_prefix("until:") {
            self.pending_until =
                Some(parse_time(rest.trim()).ok_or_else(|| s.field_error(where_, format!("bad time in \"{text}\"")))?);
        } else {
            return Err(
                s.field_error(where_, format!("unexpected \"{text}\" (expected Through:, For:, Until: or a value)"))
            );
        }
        Ok(())
    }

    /// The value of an `Until` interval of the current rule.
    fn value(&mut self, s: &Obj, where_: &str, raw: &Value, until: u16) -> Result<(), BuildingError> {
        let value = match raw {
            Value::Number(n) => n.as_f64(),
            Value::String(t) => t.trim().parse::<f64>().ok(),
            _ => None,
        }
        .ok_or_else(|| s.field_error(where_, format!("expected the value for \"Until\", found {raw}")))?;
        let rule = self
            .blocks
            .last_mut()
            .and_then(|b| b.rules.last_mut())
            .ok_or_else(|| s.field_error(where_, "\"Until\" before \"For\""))?;
        if let Some(&(prev, _)) = rule.intervals.last()
            && until <= prev
        {
            return Err(s.field_error(where_, "\"Until\" times must increase"));
        }
        rule.intervals.push((until, value));
        Ok(())
    }

    /// A `For:` rule of the current block, for the day types listed in `days` (lower case).
    fn for_rule(&mut self, s: &Obj, where_: &str, days: &str) -> Result<(), BuildingError> {
        let mut mask = 0u16;
        for word in days.split(|c: char| c.is_whitespace() || c == ',').filter(|w| !w.is_empty()) {
            mask |= day_types(word, self.covered)
                .ok_or_else(|| s.field_error(where_, format!("unknown day type \"{word}\"")))?;
        }
        let block = self.blocks.last_mut().ok_or_else(|| s.field_error(where_, "\"For\" before \"Through\""))?;
        // A day type claimed by an earlier rule keeps that rule (first match wins).
        block.rules.push(DayRule { mask: mask & !self.covered, intervals: Vec::new() });
        self.covered |= mask;
        Ok(())
    }
}

/// The day-type bits of one (lower-case) word of a `For:` field; `covered` is what earlier rules
/// of the block claimed (for `AllOtherDays`).
fn day_types(word: &str, covered: u16) -> Option<u16> {
    Some(match word {
        "sunday" => 1,
        "monday" => 1 << 1,
        "tuesday" => 1 << 2,
        "wednesday" => 1 << 3,
        "thursday" => 1 << 4,
        "friday" => 1 << 5,
        "saturday" => 1 << 6,
        "weekdays" => WEEKDAYS,
        "weekends" => WEEKENDS,
        "holiday" | "holidays" => HOLIDAY,
        "summerdesignday" => SUMMER_DESIGN,
        "winterdesignday" => WINTER_DESIGN,
        "customday1" => CUSTOM1,
        "customday2" => CUSTOM2,
        "alldays" => ALL,
        "allotherdays" => ALL & !covered,
        _ => return None,
    })
}

/// A complete schedule: the last block ends on 12/31, every rule at 24:00, and every block
/// covers each day of the week.
fn check_compact(s: &Obj, blocks: &[Through]) -> Result<(), BuildingError> {
    let last = blocks.last().ok_or_else(|| s.field_error("data", "no \"Through\" block"))?;
    if last.end_day_of_year != 365 {
        return Err(s.field_error("data", "the last \"Through\" block must end on 12/31"));
    }
    for b in blocks {
        for r in &b.rules {
            match r.intervals.last() {
                Some(&(1440, _)) => {}
                _ => {
                    return Err(s.field_error("data", "every \"For\" rule must end with \"Until: 24:00\""));
                }
            }
        }
        if b.rules.iter().fold(0, |m, r| m | r.mask) & (WEEKDAYS | WEEKENDS) != WEEKDAYS | WEEKENDS {
            return Err(s.field_error("data", "a \"Through\" block does not cover every day of the week"));
        }
    }
    Ok(())
}

fn parse_date(s: &str) -> Option<(u32, u32)> {
    let (m, d) = s.split_once('/')?;
    let (m, d): (u32, u32) = (m.trim().parse().ok()?, d.trim().parse().ok()?);
    ((1..=12).contains(&m) && d >= 1 && d <= super::calendar::DAYS_IN_MONTH[(m - 1) as usize]).then_some((m, d))
}

fn parse_time(s: &str) -> Option<u16> {
    let (h, m) = s.split_once(':')?;
    let (h, m): (u16, u16) = (h.trim().parse().ok()?, m.trim().parse().ok()?);
    let t = h.checked_mul(60)?.checked_add(m)?;
    (m < 60 && t > 0 && t <= 1440).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = include_str!("../../../data/energyplus/5ZoneAutoDXVAV_25.2.epJSON");

    fn schedule(name: &str) -> (ScheduleSet, ScheduleId) {
        let doc = Document::parse("f", FILE, None).unwrap();
        let mut set = ScheduleSet::default();
        let people = doc.find("People", "SPACE1-1 People 1").unwrap();
        // Resolve through a field that names it (People has several schedule fields).
        let field = match name {
            "OCCUPY-1" => "number_of_people_schedule_name",
            "ActSchd" => "activity_level_schedule_name",
            _ => unreachable!(),
        };
        let id = set.resolve(&doc, &people, field).unwrap();
        (set, id)
    }

    #[test]
    fn office_occupancy_is_on_weekdays_from_8_to_21() {
        let (set, id) = schedule("OCCUPY-1");
        let tuesday = SimDay::new(1991, 1991, 1, 1);
        let saturday = SimDay::new(1991, 1991, 1, 5);
        assert_eq!(saturday.weekday, 6);
        let occupied = |day: &SimDay| (0..96).filter(|k| set.value(id, day, *k as f64 * 15.0 + 7.5) > 0.0).count();
        assert_eq!(occupied(&tuesday), 52);
        assert_eq!(occupied(&saturday), 0);
        assert_eq!(set.value(id, &tuesday, 7.0 * 60.0 + 50.0), 0.0);
        assert_eq!(set.value(id, &tuesday, 8.0 * 60.0 + 1.0), 1.0);
        assert_eq!(set.value(id, &tuesday, 12.5 * 60.0), 0.4);
        assert_eq!(set.value(id, &tuesday, 20.9 * 60.0), 0.1);
        assert_eq!(set.get(id).max_value(), 1.0);
    }

    #[test]
    fn bad_schedules_are_named() {
        let doc = Document::parse(
            "b.epJSON",
            r#"{"Schedule:Compact": {"S": {"data": [{"field": "Through: 12/31"}, {"field": "For: Weekdays"}, {"field": "Until: 24:00"}, {"field": 1}]}},
                "People": {"P": {"number_of_people_schedule_name": "S"}}}"#,
            None,
        )
        .unwrap();
        let mut set = ScheduleSet::default();
        let e = set
            .resolve(&doc, &doc.find("People", "P").unwrap(), "number_of_people_schedule_name")
            .unwrap_err()
            .to_string();
        assert!(e.contains("Schedule:Compact \"S\"") && e.contains("every day of the week"), "{e}");
    }
}
