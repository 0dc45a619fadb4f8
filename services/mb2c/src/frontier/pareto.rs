//! The rule-based frontier and the two numbers read off it: the saving at equal violation rate
//! and the violation reduction at equal energy.
//!
//! The frontier is the set of Pareto-efficient rule-based runs (no other run has both fewer
//! violations and less energy), joined by straight lines: between two neighbouring efficient
//! runs, energy is interpolated linearly in the violation rate (and the violation rate linearly in
//! energy, the same segments read the other way). Outside the frontier's span nothing is
//! extrapolated: the result says on which side the point lies.

/// One run on the (violation rate, energy) plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Share of occupied zone-steps in violation (0–1).
    pub violation: f64,
    /// HVAC electricity (kWh).
    pub energy: f64,
}

/// The Pareto-efficient points of `points`, by increasing violation rate (hence decreasing energy).
pub fn efficient(points: &[Point]) -> Vec<Point> {
    let mut sorted: Vec<Point> =
        points.iter().copied().filter(|p| p.violation.is_finite() && p.energy.is_finite()).collect();
    sorted.sort_by(|a, b| a.violation.total_cmp(&b.violation).then(a.energy.total_cmp(&b.energy)));
    let mut frontier: Vec<Point> = Vec::new();
    for p in sorted {
        // Efficient if it needs less energy than every run with fewer (or as few) violations.
        if frontier.last().is_none_or(|last| p.energy < last.energy) {
            frontier.push(p);
        }
    }
    frontier
}

/// Where a value falls relative to the frontier's span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// Interpolated between two efficient runs (or exactly on one).
    On { value: f64, between: (Point, Point) },
    /// The point asks for fewer violations (or less energy) than any rule-based run reached.
    Beyond { nearest: Point },
    /// The point allows more violations (or more energy) than the frontier's cheapest (or most
    /// comfortable) run, which already does better on that axis.
    Short { nearest: Point },
}

impl Reading {
    pub fn value(&self) -> Option<f64> {
        match self {
            Reading::On { value, .. } => Some(*value),
            _ => None,
        }
    }
}

/// The frontier's energy at `violation` (efficient points sorted as [`efficient`] returns them).
pub fn energy_at(frontier: &[Point], violation: f64) -> Option<Reading> {
    let (first, last) = (frontier.first()?, frontier.last()?);
    if violation < first.violation {
        return Some(Reading::Beyond { nearest: *first });
    }
    if violation > last.violation {
        return Some(Reading::Short { nearest: *last });
    }
    Some(interpolate(frontier, violation, |p| p.violation, |p| p.energy))
}

/// The frontier's violation rate at `energy`.
pub fn violation_at(frontier: &[Point], energy: f64) -> Option<Reading> {
    let (first, last) = (frontier.first()?, frontier.last()?);
    // Energy falls along the frontier: the cheapest run is the last.
    if energy < last.energy {
        return Some(Reading::Beyond { nearest: *last });
    }
    if energy > first.energy {
        return Some(Reading::Short { nearest: *first });
    }
    let reversed: Vec<Point> = frontier.iter().rev().copied().collect();
    Some(interpolate(&reversed, energy, |p| p.energy, |p| p.violation))
}

/// Linear interpolation of `y` at `x` along points sorted by increasing `x` (x within their span).
fn interpolate(points: &[Point], x: f64, key: impl Fn(&Point) -> f64, y: impl Fn(&Point) -> f64) -> Reading {
    if points.len() == 1 {
        return Reading::On { value: y(&points[0]), between: (points[0], points[0]) };
    }
    let segment = points.windows(2).find(|w| x <= key(&w[1])).unwrap_or(&points[points.len() - 2..]);
    let (a, b) = (segment[0], segment[1]);
    let span = key(&b) - key(&a);
    let t = if span > 0.0 { (x - key(&a)) / span } else { 0.0 };
    Reading::On { value: y(&a) + t * (y(&b) - y(&a)), between: (a, b) }
}

/// MB2C's standing against the frontier: the relative saving at its own violation rate
/// (positive = less energy than the frontier) and the violation reduction at its own energy
/// (percentage points; positive = fewer violations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Standing {
    pub at_equal_violation: Option<Reading>,
    pub saving: Option<f64>,
    pub at_equal_energy: Option<Reading>,
    pub violation_reduction_pp: Option<f64>,
}

pub fn standing(frontier: &[Point], point: Point) -> Standing {
    let at_equal_violation = energy_at(frontier, point.violation);
    let at_equal_energy = violation_at(frontier, point.energy);
    Standing {
        saving: at_equal_violation.and_then(|r| r.value()).map(|e| (e - point.energy) / e),
        violation_reduction_pp: at_equal_energy.and_then(|r| r.value()).map(|v| 100.0 * (v - point.violation)),
        at_equal_violation,
        at_equal_energy,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(violation_pct: f64, energy: f64) -> Point {
        Point { violation: violation_pct / 100.0, energy }
    }

    /// A hand-made frontier: (10 %, 4000), (6 %, 4200), (2 %, 4600) efficient; (8 %, 4300) and
    /// (6 %, 4250) dominated.
    fn runs() -> Vec<Point> {
        vec![p(6.0, 4200.0), p(10.0, 4000.0), p(8.0, 4300.0), p(2.0, 4600.0), p(6.0, 4250.0)]
    }

    #[test]
    fn efficient_runs_by_hand() {
        assert_eq!(efficient(&runs()), vec![p(2.0, 4600.0), p(6.0, 4200.0), p(10.0, 4000.0)]);
        assert!(efficient(&[]).is_empty());
    }

    #[test]
    fn interpolation_by_hand() {
        let frontier = efficient(&runs());
        // MB2C at 4 % violations and 4100 kWh. The frontier at 4 %: halfway from (2 %, 4600) to
        // (6 %, 4200) → 4400 kWh, so the saving is 300 / 4400 = 6.818 %.
        let s = standing(&frontier, p(4.0, 4100.0));
        assert!((s.at_equal_violation.unwrap().value().unwrap() - 4400.0).abs() < 1e-9);
        assert!((s.saving.unwrap() - 300.0 / 4400.0).abs() < 1e-12);
        // At 4100 kWh the frontier is halfway from (6 %, 4200) to (10 %, 4000) → 8 %: 4 points fewer.
        assert!((s.violation_reduction_pp.unwrap() - 4.0).abs() < 1e-9);
        match s.at_equal_energy.unwrap() {
            Reading::On { between, .. } => assert_eq!(between, (p(10.0, 4000.0), p(6.0, 4200.0))),
            other => panic!("{other:?}"),
        }
        // Exactly on an efficient run.
        assert!((energy_at(&frontier, 0.06).unwrap().value().unwrap() - 4200.0).abs() < 1e-9);
        // Fewer violations than any rule-based run: no number, the nearest run named.
        let s = standing(&frontier, p(1.0, 4700.0));
        assert_eq!((s.saving, s.at_equal_violation), (None, Some(Reading::Beyond { nearest: p(2.0, 4600.0) })));
        assert_eq!(s.at_equal_energy, Some(Reading::Short { nearest: p(2.0, 4600.0) }));
        // More violations than the cheapest rule-based run; less energy than any.
        let s = standing(&frontier, p(12.0, 3900.0));
        assert_eq!(s.at_equal_violation, Some(Reading::Short { nearest: p(10.0, 4000.0) }));
        assert_eq!(s.at_equal_energy, Some(Reading::Beyond { nearest: p(10.0, 4000.0) }));
        // A frontier of one run reads only at that run.
        let one = [p(5.0, 1000.0)];
        assert_eq!(energy_at(&one, 0.05).unwrap().value(), Some(1000.0));
        assert!(energy_at(&[], 0.05).is_none());
    }
}
