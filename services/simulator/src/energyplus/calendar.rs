//! The episode's step grid over the simulator's calendar (`embedded::calendar`: real weekdays,
//! 29 February skipped, as EnergyPlus walks a TMY run period).

use crate::Period;
use mb2c_building::calendar::{SimDay, period_days};

/// Weekday names, Sunday first (the index of `SimDay::weekday`).
pub(crate) const WEEKDAYS: [&str; 7] = ["Sunday", "Monday", "Tuesday", "Wednesday", "Thursday", "Friday", "Saturday"];

/// Where a step falls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct StepTime {
    pub day: SimDay,
    /// Hour of the day, 0–23 (the step lies inside `[hour, hour + 1)`).
    pub hour: u32,
    /// Step within the hour, 1..=steps_per_hour (EnergyPlus's `zoneTimeStepNum()`).
    pub timestep: u32,
}

/// The days of an episode and its step grid.
#[derive(Debug, Clone)]
pub(crate) struct Calendar {
    days: Vec<SimDay>,
    steps_per_hour: u32,
    step_seconds: u64,
}

impl Calendar {
    /// Checks `period` and lays out its days.
    pub(crate) fn new(period: &Period, steps_per_hour: u32) -> Result<Self, String> {
        if !(1..=9999).contains(&period.start_year) {
            return Err(format!("start year {} is outside 1–9999", period.start_year));
        }
        if steps_per_hour == 0 || 60 % steps_per_hour != 0 {
            return Err(format!("{steps_per_hour} time steps per hour do not divide the hour into whole minutes"));
        }
        let days = period_days(period).map_err(|e| e.to_string())?;
        if days.last().is_some_and(|d| d.year > 9999) {
            return Err(format!("a period of {} days runs past the year 9999", period.days));
        }
        Ok(Self { days, steps_per_hour, step_seconds: 3600 / u64::from(steps_per_hour) })
    }

    pub(crate) fn first_day(&self) -> SimDay {
        self.days[0]
    }
    pub(crate) fn last_day(&self) -> SimDay {
        self.days[self.days.len() - 1]
    }
    pub(crate) fn steps_per_hour(&self) -> u32 {
        self.steps_per_hour
    }
    pub(crate) fn steps_per_day(&self) -> u64 {
        24 * u64::from(self.steps_per_hour)
    }
    pub(crate) fn step_seconds(&self) -> u64 {
        self.step_seconds
    }
    pub(crate) fn episode_steps(&self) -> u64 {
        self.days.len() as u64 * self.steps_per_day()
    }

    /// Where step `step` (0-based, `< episode_steps`) falls.
    pub(crate) fn step_time(&self, step: u64) -> StepTime {
        let per_day = self.steps_per_day();
        let in_day = (step % per_day) as u32;
        StepTime {
            day: self.days[(step / per_day) as usize],
            hour: in_day / self.steps_per_hour,
            timestep: in_day % self.steps_per_hour + 1,
        }
    }

    /// Simulated seconds since 1 January 00:00 of the first year at the start of `step` (any step
    /// up to and including `episode_steps`). Real calendar time: a skipped 29 February is a gap.
    pub(crate) fn sim_time_s(&self, step: u64) -> u64 {
        let per_day = self.steps_per_day();
        let (day_index, in_day) = ((step / per_day) as usize, step % per_day);
        let day_start = match self.days.get(day_index) {
            Some(d) => d.days_since_year_start,
            // The instant the episode ends: midnight after its last day.
            None => self.last_day().days_since_year_start + 1,
        };
        day_start as u64 * 86_400 + in_day * self.step_seconds
    }

    /// Hours since 1 January 00:00 of a TMY year at the start of `step`: the weather file's clock.
    pub(crate) fn tmy_hour(&self, step: u64) -> f64 {
        let t = self.step_time(step);
        f64::from((t.day.day_of_year - 1) * 24 + t.hour) + f64::from(t.timestep - 1) / f64::from(self.steps_per_hour)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn january_has_2976_steps_and_its_clock() {
        let c = Calendar::new(&Period::month(1991, 1), 4).unwrap();
        assert_eq!(c.episode_steps(), 2976);
        let t = c.step_time(0);
        assert_eq!((t.day.year, t.day.month, t.day.day, t.hour, t.timestep), (1991, 1, 1, 0, 1));
        assert_eq!(WEEKDAYS[usize::from(t.day.weekday)], "Tuesday");
        let t = c.step_time(95);
        assert_eq!((t.day.day, t.hour, t.timestep), (1, 23, 4));
        assert_eq!(c.step_time(96).day.day, 2);
        assert_eq!(c.sim_time_s(1), 900);
        assert_eq!(c.sim_time_s(2976), 31 * 86_400);
        assert_eq!((c.last_day().month, c.last_day().day), (1, 31));
        assert_eq!(c.tmy_hour(5), 1.25);
        let july = Calendar::new(&Period::month(1991, 7), 4).unwrap();
        assert_eq!(july.tmy_hour(0), 181.0 * 24.0);
    }

    #[test]
    fn a_skipped_leap_day_leaves_a_gap_in_time() {
        let c = Calendar::new(&Period { start_year: 1992, start_month: 2, start_day: 28, days: 2 }, 4).unwrap();
        assert_eq!((c.last_day().month, c.last_day().day), (3, 1));
        assert_eq!(c.sim_time_s(96) - c.sim_time_s(0), 2 * 86_400);
    }

    #[test]
    fn bad_periods_are_named() {
        let bad = |p: Period| Calendar::new(&p, 4).unwrap_err();
        assert!(bad(Period { start_year: 1991, start_month: 13, start_day: 1, days: 1 }).contains("13"));
        assert!(bad(Period { start_year: 1992, start_month: 2, start_day: 29, days: 1 }).contains("29"));
        assert!(bad(Period { start_year: 1991, start_month: 1, start_day: 1, days: 0 }).contains("at least one day"));
        assert!(bad(Period { start_year: 0, start_month: 1, start_day: 1, days: 1 }).contains("year 0"));
        assert!(Calendar::new(&Period::month(1991, 1), 7).unwrap_err().contains("7 time steps"));
    }
}
