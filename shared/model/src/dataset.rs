//! Transitions (s, a, e, s') for training, the seeded train/validation split and the
//! normalisation statistics.

use mb2c_msgs::{CLOCK_VARIABLES, Layout};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Names of the state, action and environment variables, in vector order (from
/// [`mb2c_msgs::Layout`]). A model remembers them so that loading it for another building fails
/// clearly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct VariableNames {
    pub state: Vec<String>,
    pub action: Vec<String>,
    pub environment: Vec<String>,
}

impl VariableNames {
    /// The project's layout for a building with these zones.
    pub fn for_zones(zone_names: &[String]) -> Self {
        let layout = Layout::new(zone_names.len());
        Self {
            state: layout.state_names(zone_names),
            action: layout.action_names(zone_names),
            environment: layout.environment_names(zone_names),
        }
    }

    pub fn state_dim(&self) -> usize {
        self.state.len()
    }
    pub fn action_dim(&self) -> usize {
        self.action.len()
    }
    pub fn environment_dim(&self) -> usize {
        self.environment.len()
    }
    /// Width of the network input [state, action, environment].
    pub fn input_dim(&self) -> usize {
        self.state_dim() + self.action_dim() + self.environment_dim()
    }

    /// Name of input column `i` of [state, action, environment].
    pub fn input_name(&self, i: usize) -> &str {
        let (s, a) = (self.state_dim(), self.action_dim());
        if i < s {
            &self.state[i]
        } else if i < s + a {
            &self.action[i - s]
        } else {
            &self.environment[i - s - a]
        }
    }

    /// The zones the state names are of, in order (each zone's block of state variables is named
    /// `ZONE/variable`).
    pub fn zone_names(&self) -> Vec<String> {
        self.state
            .iter()
            .step_by(mb2c_msgs::ZONE_STATE_VARIABLES.len())
            .filter_map(|n| n.rsplit_once('/').map(|(zone, _)| zone.to_string()))
            .collect()
    }

    /// Whether these are this build's names for their own zones ([`Self::for_zones`]).
    pub fn is_current_layout(&self) -> bool {
        self.check_matches(&Self::for_zones(&self.zone_names())).is_ok()
    }

    /// The first difference from `expected`, as a readable error.
    pub fn check_matches(&self, expected: &VariableNames) -> Result<(), LayoutMismatch> {
        for (part, have, want) in [
            ("state", &self.state, &expected.state),
            ("action", &self.action, &expected.action),
            ("environment", &self.environment, &expected.environment),
        ] {
            if let Some(name) = want.iter().find(|w| CLOCK_VARIABLES.contains(&w.as_str()) && !have.contains(w)) {
                return Err(LayoutMismatch::NoClock { part, name: name.clone() });
            }
            if have.len() != want.len() {
                return Err(LayoutMismatch::Count { part, found: have.len(), expected: want.len() });
            }
            if let Some(index) = have.iter().zip(want).position(|(h, w)| h != w) {
                return Err(LayoutMismatch::Name {
                    part,
                    index,
                    found: have[index].clone(),
                    expected: want[index].clone(),
                });
            }
        }
        Ok(())
    }
}

/// How a model's variables differ from those expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutMismatch {
    #[error(
        "the model has no {part} input `{name}`: it was trained before mb2c gave its models the time of day; train it again on its data"
    )]
    NoClock { part: &'static str, name: String },
    #[error("the model has {found} {part} variables, the building has {expected}")]
    Count { part: &'static str, found: usize, expected: usize },
    #[error("{part} variable {index} is `{found}` in the model but `{expected}` in the building")]
    Name { part: &'static str, index: usize, found: String, expected: String },
}

/// Why a row or a dataset was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatasetError {
    #[error("row {row}: {field} has {found} values, the layout has {expected}")]
    Width { row: usize, field: &'static str, found: usize, expected: usize },
    #[error("row {row}: {field} variable `{name}` is {value}, not a finite number")]
    NotFinite { row: usize, field: &'static str, name: String, value: f32 },
    #[error("the dataset has {rows} rows; training needs at least {needed} ({why})")]
    TooSmall { rows: usize, needed: usize, why: &'static str },
}

/// Rows of transitions (s, a, e, s') as f32, row-major, with the step and simulated time of s.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    names: VariableNames,
    state: Vec<f32>,
    action: Vec<f32>,
    environment: Vec<f32>,
    next_state: Vec<f32>,
    steps: Vec<u64>,
    sim_times_s: Vec<u64>,
}

impl Dataset {
    pub fn new(names: VariableNames) -> Self {
        Self {
            names,
            state: Vec::new(),
            action: Vec::new(),
            environment: Vec::new(),
            next_state: Vec::new(),
            steps: Vec::new(),
            sim_times_s: Vec::new(),
        }
    }

    /// Appends one transition: state `s` at control step `step` (simulated time `sim_time_s`),
    /// the action applied during the step, its environment, and the state one step later.
    pub fn push(
        &mut self,
        step: u64,
        sim_time_s: u64,
        state: &[f32],
        action: &[f32],
        environment: &[f32],
        next_state: &[f32],
    ) -> Result<(), DatasetError> {
        let row = self.len();
        for (field, values, names) in [
            ("state", state, &self.names.state),
            ("action", action, &self.names.action),
            ("environment", environment, &self.names.environment),
            ("next state", next_state, &self.names.state),
        ] {
            if values.len() != names.len() {
                return Err(DatasetError::Width { row, field, found: values.len(), expected: names.len() });
            }
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(DatasetError::NotFinite { row, field, name: names[i].clone(), value: values[i] });
            }
        }
        self.state.extend_from_slice(state);
        self.action.extend_from_slice(action);
        self.environment.extend_from_slice(environment);
        self.next_state.extend_from_slice(next_state);
        self.steps.push(step);
        self.sim_times_s.push(sim_time_s);
        Ok(())
    }

    pub fn names(&self) -> &VariableNames {
        &self.names
    }
    pub fn len(&self) -> usize {
        self.steps.len()
    }
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }
    pub fn state(&self, row: usize) -> &[f32] {
        let s = self.names.state_dim();
        &self.state[row * s..(row + 1) * s]
    }
    pub fn action(&self, row: usize) -> &[f32] {
        let a = self.names.action_dim();
        &self.action[row * a..(row + 1) * a]
    }
    pub fn environment(&self, row: usize) -> &[f32] {
        let e = self.names.environment_dim();
        &self.environment[row * e..(row + 1) * e]
    }
    pub fn next_state(&self, row: usize) -> &[f32] {
        let s = self.names.state_dim();
        &self.next_state[row * s..(row + 1) * s]
    }
    pub fn step(&self, row: usize) -> u64 {
        self.steps[row]
    }
    pub fn sim_time_s(&self, row: usize) -> u64 {
        self.sim_times_s[row]
    }

    /// The span of steps and simulated times the rows come from.
    pub fn range(&self) -> Option<DataRange> {
        if self.is_empty() {
            return None;
        }
        Some(DataRange {
            rows: self.len() as u64,
            first_step: *self.steps.iter().min()?,
            last_step: *self.steps.iter().max()?,
            first_sim_time_s: *self.sim_times_s.iter().min()?,
            last_sim_time_s: *self.sim_times_s.iter().max()?,
        })
    }

    /// Network input of one row, [s, a, e], normalised, into `out`.
    pub(crate) fn write_input(&self, row: usize, norm: &Normalisation, out: &mut [f32]) {
        let (s, a) = (self.names.state_dim(), self.names.action_dim());
        let (so, rest) = out.split_at_mut(s);
        let (ao, eo) = rest.split_at_mut(a);
        norm.normalise_input_part(self.state(row), 0, so);
        norm.normalise_input_part(self.action(row), s, ao);
        norm.normalise_input_part(self.environment(row), s + a, eo);
    }

    /// Network target of one row, the normalised Δstate, into `out`.
    pub(crate) fn write_target(&self, row: usize, norm: &Normalisation, out: &mut [f32]) {
        for (j, ((o, &next), &now)) in out.iter_mut().zip(self.next_state(row)).zip(self.state(row)).enumerate() {
            *o = norm.normalise_delta(j, next - now);
        }
    }
}

/// Which rows and times a model was trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataRange {
    pub rows: u64,
    pub first_step: u64,
    pub last_step: u64,
    pub first_sim_time_s: u64,
    pub last_sim_time_s: u64,
}

/// Splits rows `0..rows` into shuffled (train, validation) index lists; `validation_fraction` of
/// them (rounded, at least one if the fraction is positive) go to validation.
pub fn split_rows(rows: usize, validation_fraction: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut order: Vec<usize> = (0..rows).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(crate::SPLIT_STREAM);
    order.shuffle(&mut rng);
    let validation = if validation_fraction > 0.0 {
        // At least one row, and one left to train on (none when there are fewer than two rows:
        // `clamp` would panic on 1 > 0).
        ((rows as f64 * validation_fraction).round() as usize).max(1).min(rows.saturating_sub(1))
    } else {
        0
    };
    let train = order.split_off(validation);
    (train, order)
}

/// Mean and standard deviation of every network input column and of every Δstate column.
///
/// A column whose standard deviation is (relatively) zero — an always-zero heating energy in
/// summer, an occupancy flag that never changes in the window — gets a standard deviation of 1:
/// its normalised training values are 0 either way, and a value never seen in training then stays
/// in its natural units instead of being multiplied by an enormous 1/σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub input_mean: Vec<f32>,
    pub input_std: Vec<f32>,
    pub delta_mean: Vec<f32>,
    pub delta_std: Vec<f32>,
}

/// Below this relative size a standard deviation counts as zero (see [`Normalisation`]).
pub const RELATIVE_STD_FLOOR: f64 = 1e-6;

impl Normalisation {
    /// Statistics of the given rows (the training split), accumulated in f64 in row order.
    pub fn from_rows(data: &Dataset, rows: &[usize]) -> Self {
        let names = data.names();
        let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
        let mut input = vec![Moments::default(); s + a + e];
        let mut delta = vec![Moments::default(); s];
        for &r in rows {
            let values = data.state(r).iter().chain(data.action(r)).chain(data.environment(r));
            for (m, &v) in input.iter_mut().zip(values) {
                m.add(v as f64);
            }
            for ((m, &next), &now) in delta.iter_mut().zip(data.next_state(r)).zip(data.state(r)) {
                m.add((next - now) as f64);
            }
        }
        let (input_mean, input_std) = input.iter().map(Moments::mean_std).unzip();
        let (delta_mean, delta_std) = delta.iter().map(Moments::mean_std).unzip();
        Self { input_mean, input_std, delta_mean, delta_std }
    }

    pub(crate) fn normalise_input_part(&self, values: &[f32], offset: usize, out: &mut [f32]) {
        let mean = &self.input_mean[offset..offset + values.len()];
        let std = &self.input_std[offset..offset + values.len()];
        for (((o, &v), &m), &s) in out.iter_mut().zip(values).zip(mean).zip(std) {
            *o = (v - m) / s;
        }
    }

    pub(crate) fn normalise_delta(&self, j: usize, delta: f32) -> f32 {
        (delta - self.delta_mean[j]) / self.delta_std[j]
    }

    pub(crate) fn denormalise_delta(&self, j: usize, normalised: f32) -> f32 {
        normalised * self.delta_std[j] + self.delta_mean[j]
    }

    /// Every statistic finite and every standard deviation positive (a loaded file is checked).
    pub(crate) fn is_valid(&self, inputs: usize, states: usize) -> bool {
        self.input_mean.len() == inputs
            && self.input_std.len() == inputs
            && self.delta_mean.len() == states
            && self.delta_std.len() == states
            && self.input_mean.iter().chain(&self.delta_mean).all(|v| v.is_finite())
            && self.input_std.iter().chain(&self.delta_std).all(|v| v.is_finite() && *v > 0.0)
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    count: f64,
    sum: f64,
    sum_sq: f64,
}

impl Moments {
    fn add(&mut self, v: f64) {
        self.count += 1.0;
        self.sum += v;
        self.sum_sq += v * v;
    }
    fn mean_std(&self) -> (f32, f32) {
        if self.count == 0.0 {
            return (0.0, 1.0);
        }
        let mean = self.sum / self.count;
        let var = (self.sum_sq / self.count - mean * mean).max(0.0);
        let std = var.sqrt();
        let std = if std <= RELATIVE_STD_FLOOR * mean.abs().max(1.0) { 1.0 } else { std };
        (mean as f32, std as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> VariableNames {
        VariableNames::for_zones(&["A".to_string(), "B".to_string()])
    }

    #[test]
    fn rows_are_checked_and_named() {
        let n = names();
        assert_eq!((n.state_dim(), n.action_dim(), n.environment_dim()), (10, 4, 11));
        assert_eq!(n.input_name(0), "A/air_temperature_c");
        assert_eq!(n.input_name(10), "A/heating_setpoint_c");
        assert_eq!(n.input_name(21), "time_of_day_sin");
        assert_eq!(n.input_name(24), "B/occupied");
        assert_eq!(n.zone_names(), ["A", "B"]);
        assert!(n.is_current_layout());
        let mut old = n.clone();
        old.environment.retain(|v| !CLOCK_VARIABLES.contains(&v.as_str()));
        assert!(!old.is_current_layout(), "no time of day: an older layout");
        let mut d = Dataset::new(n);
        let (s, a, e) = ([20.0f32; 10], [21.0f32; 4], [0.5f32; 11]);
        d.push(7, 6300, &s, &a, &e, &s).unwrap();
        assert_eq!(
            d.push(8, 7200, &s, &a[..3], &e, &s),
            Err(DatasetError::Width { row: 1, field: "action", found: 3, expected: 4 })
        );
        let mut bad = s;
        bad[6] = f32::NAN;
        let err = d.push(8, 7200, &s, &a, &e, &bad).unwrap_err();
        assert!(err.to_string().contains("row 1: next state variable `B/relative_humidity_pct`"), "{err}");
        assert_eq!(d.len(), 1);
        assert_eq!(d.range().unwrap().first_step, 7);
    }

    #[test]
    fn split_is_seeded_and_disjoint() {
        let (t1, v1) = split_rows(100, 0.2, 5);
        let (t2, v2) = split_rows(100, 0.2, 5);
        let (t3, _) = split_rows(100, 0.2, 6);
        assert_eq!((t1.len(), v1.len()), (80, 20));
        assert_eq!((&t1, &v1), (&t2, &v2));
        assert_ne!(t1, t3);
        let mut all: Vec<usize> = t1.iter().chain(&v1).copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..100).collect::<Vec<_>>());
        assert_eq!(split_rows(3, 0.0, 1).1.len(), 0);
        assert_eq!(split_rows(2, 0.9, 1).0.len(), 1, "training keeps at least one row");
        // One row or none: nothing to hold out (clamp(1, 0) used to panic here).
        assert_eq!(split_rows(1, 0.2, 1), (vec![0], vec![]));
        assert_eq!(split_rows(0, 0.2, 1), (vec![], vec![]));
    }

    #[test]
    fn statistics_come_from_the_given_rows_and_constant_columns_get_unit_std() {
        let mut d = Dataset::new(names());
        for i in 0..4 {
            let mut s = [0.0f32; 10];
            s[0] = i as f32; // 0, 1, 2, 3: mean 1.5, population std √1.25
            let mut next = s;
            next[0] += 2.0 * i as f32; // Δ = 0, 2, 4, 6
            d.push(i, 900 * i, &s, &[20.0; 4], &[1.0; 11], &next).unwrap();
        }
        let all: Vec<usize> = (0..4).collect();
        let n = Normalisation::from_rows(&d, &all);
        assert!((n.input_mean[0] - 1.5).abs() < 1e-6 && (n.input_std[0] - 1.25f32.sqrt()).abs() < 1e-6);
        assert_eq!((n.input_mean[3], n.input_std[3]), (0.0, 1.0), "constant zero column");
        assert_eq!((n.input_mean[10], n.input_std[10]), (20.0, 1.0), "constant action column");
        assert!((n.delta_mean[0] - 3.0).abs() < 1e-6 && (n.delta_std[0] - 5.0f32.sqrt()).abs() < 1e-6);
        let first_two = Normalisation::from_rows(&d, &[0, 1]);
        assert!((first_two.input_mean[0] - 0.5).abs() < 1e-6);
        assert!(n.is_valid(25, 10));
    }
}
