//! Occupancy and the heat people give off.
//!
//! People per zone = the People objects' design counts × their schedule (OCCUPY-1 here: weekdays
//! 08:00–21:00, tapering in the evening; nobody at weekends), on the calendar of the episode.
//! Optionally, with a seeded random generator, some evenings a few people stay late: the paper's
//! "students working at night sometimes". Each (day, zone) draws independently from a generator
//! keyed by (seed, calendar day, zone), so a day's outcome does not depend on where the episode
//! started or how it was stepped.

use super::building::{Building, People};
use super::calendar::SimDay;
use mb2c_hash::splitmix64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Seeded irregular occupancy: people working late on some evenings. Off by default (the
/// EnergyPlus reference has none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateStay {
    /// Probability that someone stays late in a zone on a day with scheduled occupancy.
    pub probability: f64,
    /// Longest extra stay (hours); each stay lasts a whole number of 15-minute steps, uniformly
    /// between one step and this.
    pub max_hours: f64,
    /// Share of the zone's design occupants who stay.
    pub occupant_fraction: f64,
}

impl Default for LateStay {
    fn default() -> Self {
        Self { probability: 0.2, max_hours: 3.0, occupant_fraction: 0.1 }
    }
}

impl LateStay {
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.probability) {
            return Err(format!("late-stay probability {} is not within 0–1", self.probability));
        }
        if !(self.max_hours > 0.0 && self.max_hours <= 12.0) {
            return Err(format!("late-stay max_hours {} is not within (0, 12]", self.max_hours));
        }
        if !(self.occupant_fraction > 0.0 && self.occupant_fraction <= 1.0) {
            return Err(format!("late-stay occupant_fraction {} is not within (0, 1]", self.occupant_fraction));
        }
        Ok(())
    }
}

/// Minute of day (exclusive) when the zone's scheduled occupancy of `day` ends, if it has any.
fn scheduled_end(b: &Building, people: &[&People], day: &SimDay, step_minutes: f64) -> Option<f64> {
    let steps = (1440.0 / step_minutes).round() as usize;
    (0..steps)
        .rev()
        .find(|&k| {
            let m = (k as f64 + 0.5) * step_minutes;
            people.iter().any(|p| b.schedules.value(p.schedule, day, m) > 0.0)
        })
        .map(|k| (k + 1) as f64 * step_minutes)
}

/// The late-stay window (start, end minute of day) of a zone on a day, if any.
pub fn late_window(
    b: &Building,
    zone: usize,
    day: &SimDay,
    late: &LateStay,
    seed: u64,
    step_minutes: f64,
) -> Option<(f64, f64)> {
    let people: Vec<&People> = b.people.iter().filter(|p| p.zone == zone).collect();
    let end = scheduled_end(b, &people, day, step_minutes)?;
    let key = splitmix64(
        seed ^ splitmix64((day.days_since_year_start as u64).wrapping_mul(0x1000_0001) ^ splitmix64(zone as u64 + 1)),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(key);
    if rng.random::<f64>() >= late.probability {
        return None;
    }
    let max_steps = ((late.max_hours * 60.0 / step_minutes).floor() as u64).max(1);
    let steps = rng.random_range(1..=max_steps) as f64;
    let stop = (end + steps * step_minutes).min(1440.0);
    (stop > end).then_some((end, stop))
}

/// People at `minute` of `day` in a zone whose People objects are `people` (indices into
/// `Building::people`), with the zone's late-stay window.
pub fn occupants(
    b: &Building,
    people: &[usize],
    day: &SimDay,
    minute: f64,
    window: Option<(f64, f64)>,
    late: Option<&LateStay>,
) -> f64 {
    let scheduled: f64 = people
        .iter()
        .map(|&i| b.people[i].design_count * b.schedules.value(b.people[i].schedule, day, minute).max(0.0))
        .sum();
    match (window, late) {
        (Some((start, end)), Some(l)) if minute >= start && minute < end => {
            let design: f64 = people.iter().map(|&i| b.people[i].design_count).sum();
            scheduled.max(l.occupant_fraction * design)
        }
        _ => scheduled,
    }
}

/// Sensible heat per person (W) at activity `activity_w` (W/person) in air at `air_c`: EnergyPlus's
/// `People` "Autocalculate" sensible fraction (a fit of ASHRAE data), capped at the activity.
pub fn sensible_per_person(activity_w: f64, air_c: f64) -> f64 {
    let (m, t) = (activity_w, air_c);
    let s = 6.461927 + 0.946892 * m + 0.0000255737 * m * m + 7.139322 * t - 0.0627909 * t * m
        + 0.0000589172 * t * m * m
        - 0.198550 * t * t
        + 0.000940018 * t * t * m
        - 0.00000149532 * t * t * m * m;
    s.clamp(0.0, activity_w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensible_heat_of_office_work() {
        // 117 W/person at 21 °C: about 82 W sensible, 35 W latent (ASHRAE seated, light work).
        let s = sensible_per_person(117.24, 21.0);
        assert!((s - 82.1).abs() < 0.5, "{s}");
        assert!(sensible_per_person(117.24, 30.0) < s);
    }

    #[test]
    fn late_stays_are_seeded_and_follow_the_schedule() {
        let b = Building::builtin().unwrap();
        let z = b.conditioned[0];
        let late = LateStay { probability: 0.5, max_hours: 2.0, occupant_fraction: 0.2 };
        let weekdays: Vec<SimDay> =
            (1..=31).map(|d| SimDay::new(1991, 1991, 1, d)).filter(|d| (1..=5).contains(&d.weekday)).collect();
        let draws: Vec<_> = weekdays.iter().map(|d| late_window(&b, z, d, &late, 7, 15.0)).collect();
        let again: Vec<_> = weekdays.iter().map(|d| late_window(&b, z, d, &late, 7, 15.0)).collect();
        assert_eq!(draws, again);
        let other: Vec<_> = weekdays.iter().map(|d| late_window(&b, z, d, &late, 8, 15.0)).collect();
        assert_ne!(draws, other);
        let n = draws.iter().flatten().count();
        assert!(n > 3 && n < weekdays.len() - 3, "{n} of {}", weekdays.len());
        for (start, end) in draws.iter().flatten() {
            assert_eq!(*start, 21.0 * 60.0);
            assert!(*end > *start && *end <= 23.0 * 60.0);
        }
        // Weekends have no scheduled occupancy, so nobody stays late.
        let sunday = SimDay::new(1991, 1991, 1, 6);
        assert_eq!(late_window(&b, z, &sunday, &LateStay { probability: 1.0, ..late }, 7, 15.0), None);
        let (s, _) = draws.iter().flatten().next().copied().unwrap();
        let day = weekdays[draws.iter().position(Option::is_some).unwrap()];
        let people: Vec<usize> = (0..b.people.len()).filter(|&i| b.people[i].zone == z).collect();
        assert_eq!(occupants(&b, &people, &day, s + 1.0, Some((s, s + 15.0)), Some(&late)), 0.2 * 11.0);
        assert_eq!(occupants(&b, &people, &day, s + 1.0, None, None), 0.0);
        assert_eq!(occupants(&b, &people, &day, 10.0 * 60.0, None, None), 11.0);
        assert!(late.validate().is_ok() && LateStay { probability: 2.0, ..late }.validate().is_err());
    }
}
