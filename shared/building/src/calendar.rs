//! The episode calendar: dates, weekdays and simulated days (29 February skipped, as EnergyPlus does
//! with TMY weather files, whose years have 365 days).

use crate::Period;

pub const DAYS_IN_MONTH: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];

pub fn is_leap(year: i32) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

/// Day of the (365-day) year, 1-based.
pub fn day_of_year(month: u32, day: u32) -> u32 {
    DAYS_IN_MONTH[..(month - 1) as usize].iter().sum::<u32>() + day
}

/// Month and day of a 1-based day of a 365-day year.
pub fn month_day(day_of_year: u32) -> (u32, u32) {
    let mut d = day_of_year;
    for (m, &n) in DAYS_IN_MONTH.iter().enumerate() {
        if d <= n {
            return (m as u32 + 1, d);
        }
        d -= n;
    }
    (12, 31)
}

/// Days since 1970-01-01 of a Gregorian date (Howard Hinnant's `days_from_civil`).
pub fn days_from_civil(year: i32, month: u32, day: u32) -> i64 {
    let y = i64::from(year) - i64::from(month <= 2);
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// 0 = Sunday … 6 = Saturday.
pub fn weekday(year: i32, month: u32, day: u32) -> u8 {
    // 1970-01-01 was a Thursday (4).
    (days_from_civil(year, month, day) + 4).rem_euclid(7) as u8
}

/// One simulated day.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimDay {
    pub year: i32,
    pub month: u32,
    pub day: u32,
    /// 1..=365 (TMY day; 29 February never occurs).
    pub day_of_year: u32,
    /// 0 = Sunday … 6 = Saturday, from the real calendar.
    pub weekday: u8,
    /// Real calendar days since 1 January of the episode's first year (leap days counted).
    pub days_since_year_start: i64,
}

impl SimDay {
    pub fn new(first_year: i32, year: i32, month: u32, day: u32) -> Self {
        Self {
            year,
            month,
            day,
            day_of_year: day_of_year(month, day),
            weekday: weekday(year, month, day),
            days_since_year_start: days_from_civil(year, month, day) - days_from_civil(first_year, 1, 1),
        }
    }

    /// The next simulated day (skipping 29 February).
    pub fn next(&self, first_year: i32) -> Self {
        let (mut y, mut m, mut d) = (self.year, self.month, self.day + 1);
        if d > DAYS_IN_MONTH[(m - 1) as usize] {
            d = 1;
            m += 1;
            if m > 12 {
                m = 1;
                y += 1;
            }
        }
        Self::new(first_year, y, m, d)
    }

    /// The previous simulated day (skipping 29 February).
    pub fn previous(&self, first_year: i32) -> Self {
        let (mut y, mut m, mut d) = (self.year, self.month, self.day);
        if d > 1 {
            d -= 1;
        } else {
            if m > 1 {
                m -= 1;
            } else {
                m = 12;
                y -= 1;
            }
            d = DAYS_IN_MONTH[(m - 1) as usize];
        }
        Self::new(first_year, y, m, d)
    }
}

/// Why a period is not a valid episode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PeriodError {
    #[error("period start month {0} is not in 1..=12")]
    Month(u32),
    #[error("period start day {day} does not exist in month {month} (29 February is skipped with TMY weather)")]
    Day { month: u32, day: u32 },
    #[error("period length must be at least one day")]
    Empty,
}

/// The simulated days of a period, in order.
pub fn period_days(p: &Period) -> Result<Vec<SimDay>, PeriodError> {
    if !(1..=12).contains(&p.start_month) {
        return Err(PeriodError::Month(p.start_month));
    }
    if p.start_day == 0 || p.start_day > DAYS_IN_MONTH[(p.start_month - 1) as usize] {
        return Err(PeriodError::Day { month: p.start_month, day: p.start_day });
    }
    if p.days == 0 {
        return Err(PeriodError::Empty);
    }
    let mut days = Vec::with_capacity(p.days as usize);
    let mut d = SimDay::new(p.start_year, p.start_year, p.start_month, p.start_day);
    for _ in 0..p.days {
        days.push(d);
        d = d.next(p.start_year);
    }
    Ok(days)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weekdays_follow_the_real_calendar() {
        // The building file's run period: 1 January 1991 was a Tuesday.
        assert_eq!(weekday(1991, 1, 1), 2);
        assert_eq!(weekday(2000, 2, 29), 2);
        assert_eq!(weekday(2024, 12, 25), 3);
    }

    #[test]
    fn periods_skip_the_leap_day_and_span_years() {
        let days = period_days(&Period { start_year: 1992, start_month: 2, start_day: 28, days: 3 }).unwrap();
        assert_eq!((days[1].month, days[1].day), (3, 1));
        assert_eq!(days[1].days_since_year_start - days[0].days_since_year_start, 2);
        let years = period_days(&Period { start_year: 1991, start_month: 1, start_day: 1, days: 365 * 3 }).unwrap();
        assert_eq!(years.last().map(|d| (d.year, d.month, d.day)), Some((1993, 12, 31)));
        assert_eq!(month_day(365), (12, 31));
        assert_eq!(day_of_year(3, 1), 60);
        assert!(period_days(&Period { start_year: 1991, start_month: 2, start_day: 29, days: 1 }).is_err());
        assert!(period_days(&Period { start_year: 1991, start_month: 13, start_day: 1, days: 1 }).is_err());
        let d = SimDay::new(1991, 1991, 1, 1);
        assert_eq!(d.previous(1991).next(1991), d);
    }
}
