//! Transitions (s_t, a_t, e_t, s_{t+1}) from recorded observations.
//!
//! With the step convention of `mb2c_msgs` (observation t+1 reports what happened during step t):
//! - s_t = `Observation{t}.zones`,
//! - a_t = `Observation{t+1}.applied` (what was *applied*, so rule-based fallback steps are right),
//! - e_t = `Observation{t+1}.environment` (weather and occupancy over step t),
//! - s_{t+1} = `Observation{t+1}.zones`.
//!
//! Observations are grouped by run id (in order of first appearance), ordered by step, and paired
//! with their successor; a pair that is not (t, t + 1) of one run is a gap, counted in a
//! [`SkipReport`] with its reason, and starts a new contiguous [`Transitions::segments`] entry.
//! Several files of the same run (a split recording) join up; overlapping files give duplicates,
//! which are counted and dropped.

use mb2c_model::{Dataset, VariableNames};
use mb2c_msgs::{BuildingInfo, Layout, Observation};
use mb2c_recording::{Recording, RecordingError};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Why recordings could not be turned into a dataset.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{path}: the recording has no `building` message, so its zones and layout are unknown")]
    NoBuilding { path: PathBuf },
    #[error("{path}: building {found} is not the building of {first} ({expected}); a dataset holds one building")]
    DifferentBuilding { path: PathBuf, found: String, first: PathBuf, expected: String },
    #[error("no recording was given")]
    NoFiles,
}

/// What was left out while pairing observations, and why.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SkipReport {
    /// Transitions lost to steps missing inside a run (a gap of k steps loses k + 1 pairs' worth
    /// of steps; this counts the missing steps).
    pub missing_steps: u64,
    /// Boundaries between different runs (no transition spans two runs).
    pub run_boundaries: u64,
    /// Observations of a step already seen in the same run (overlapping files), dropped.
    pub duplicates: u64,
    /// Pairs refused because a value was not finite or a vector had the wrong length.
    pub invalid: u64,
    /// The first few reasons for `invalid`, for the log.
    pub invalid_examples: Vec<String>,
}

impl SkipReport {
    pub fn is_empty(&self) -> bool {
        self.missing_steps == 0 && self.run_boundaries == 0 && self.duplicates == 0 && self.invalid == 0
    }

    fn invalid(&mut self, why: String) {
        self.invalid += 1;
        if self.invalid_examples.len() < 5 {
            self.invalid_examples.push(why);
        }
    }
}

impl std::fmt::Display for SkipReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} missing steps, {} run boundaries, {} duplicate observations, {} invalid pairs",
            self.missing_steps, self.run_boundaries, self.duplicates, self.invalid
        )?;
        for why in &self.invalid_examples {
            write!(f, "; {why}")?;
        }
        Ok(())
    }
}

/// A dataset and its contiguous stretches (consecutive steps of one run), for rollouts.
#[derive(Debug, Clone)]
pub struct Transitions {
    pub data: Dataset,
    /// Row ranges, in row order, covering every row exactly once.
    pub segments: Vec<Range<usize>>,
}

impl Transitions {
    pub fn len(&self) -> usize {
        self.data.len()
    }
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Rows `range` as a new set (segments clipped to it).
    pub fn slice(&self, range: Range<usize>) -> Transitions {
        let mut data = Dataset::new(self.data.names().clone());
        for r in range.clone() {
            data.push(
                self.data.step(r),
                self.data.sim_time_s(r),
                self.data.state(r),
                self.data.action(r),
                self.data.environment(r),
                self.data.next_state(r),
            )
            .expect("rows of a dataset with the same names are valid");
        }
        let segments = self
            .segments
            .iter()
            .filter_map(|s| {
                let start = s.start.max(range.start);
                let end = s.end.min(range.end);
                (start < end).then(|| start - range.start..end - range.start)
            })
            .collect();
        Transitions { data, segments }
    }

    /// (everything before, the last `rows` rows): the held-out part is the newest data.
    pub fn split_last(&self, rows: usize) -> (Transitions, Transitions) {
        let n = self.len();
        let cut = n.saturating_sub(rows);
        (self.slice(0..cut), self.slice(cut..n))
    }
}

/// Two building messages describe the same building for training: same model, zones and step.
pub fn same_building(a: &BuildingInfo, b: &BuildingInfo) -> bool {
    a.building == b.building
        && a.step_seconds == b.step_seconds
        && a.zones.len() == b.zones.len()
        && a.zones.iter().zip(&b.zones).all(|(x, y)| x.name == y.name)
}

fn describe_building(b: &BuildingInfo) -> String {
    let zones: Vec<&str> = b.zones.iter().map(|z| z.name.as_str()).collect();
    format!("`{}` (zones {}, {} s steps)", b.building, zones.join(", "), b.step_seconds)
}

/// The variable names of a building's model (from its zone names).
pub fn variable_names(building: &BuildingInfo) -> VariableNames {
    let zones: Vec<String> = building.zones.iter().map(|z| z.name.clone()).collect();
    VariableNames::for_zones(&zones)
}

/// Pairs observations into transitions (see the module docs).
pub fn assemble<'a>(
    building: &BuildingInfo,
    observations: impl IntoIterator<Item = &'a Observation>,
) -> (Transitions, SkipReport) {
    let names = variable_names(building);
    let layout = Layout::new(building.zones.len());
    let mut skipped = SkipReport::default();

    // Group by run id in order of first appearance, then order each run by step (stable, so that
    // of two observations of one step the first seen is kept).
    let mut runs: Vec<(&str, Vec<&Observation>)> = Vec::new();
    for obs in observations {
        match runs.iter_mut().find(|(id, _)| *id == obs.stamp.run_id) {
            Some((_, list)) => list.push(obs),
            None => runs.push((obs.stamp.run_id.as_str(), vec![obs])),
        }
    }
    skipped.run_boundaries = runs.len().saturating_sub(1) as u64;

    let mut data = Dataset::new(names.clone());
    let mut segments = Vec::new();
    // Buffers reused for every pair.
    let mut state = vec![0.0f64; layout.state_dim()];
    let mut next = vec![0.0f64; layout.state_dim()];
    let mut action = vec![0.0f64; layout.action_dim()];
    let mut env = vec![0.0f64; layout.environment_dim()];
    let (mut s32, mut n32, mut a32, mut e32) =
        (vec![0.0f32; state.len()], vec![0.0f32; next.len()], vec![0.0f32; action.len()], vec![0.0f32; env.len()]);

    for (_, mut list) in runs {
        list.sort_by_key(|o| o.stamp.step);
        let mut segment_start = data.len();
        let close = |data: &Dataset, segment_start: &mut usize, segments: &mut Vec<Range<usize>>| {
            if data.len() > *segment_start {
                segments.push(*segment_start..data.len());
            }
            *segment_start = data.len();
        };
        let mut prev: Option<&Observation> = None;
        for obs in list {
            let Some(p) = prev else {
                prev = Some(obs);
                continue;
            };
            if obs.stamp.step == p.stamp.step {
                skipped.duplicates += 1;
                continue;
            }
            prev = Some(obs);
            if obs.stamp.step > p.stamp.step + 1 {
                skipped.missing_steps += obs.stamp.step - p.stamp.step - 1;
                close(&data, &mut segment_start, &mut segments);
                continue;
            }
            let zones = layout.zones;
            let step = p.stamp.step;
            let width_problem = if p.zones.len() != zones || obs.zones.len() != zones {
                Some(format!("step {step}: {} / {} zone states for {zones} zones", p.zones.len(), obs.zones.len()))
            } else if obs.applied.heating_c.len() != zones || obs.applied.cooling_c.len() != zones {
                Some(format!(
                    "step {step}: applied setpoints for {} zones, the building has {zones}",
                    obs.applied.zones()
                ))
            } else if obs.environment.occupied.len() != zones {
                Some(format!("step {step}: {} occupancy flags for {zones} zones", obs.environment.occupied.len()))
            } else {
                None
            };
            if let Some(why) = width_problem {
                skipped.invalid(format!("run {}: {why}", obs.stamp.run_id));
                close(&data, &mut segment_start, &mut segments);
                continue;
            }
            layout.write_state(&p.zones, &mut state);
            layout.write_state(&obs.zones, &mut next);
            layout.write_action(&obs.applied, &mut action);
            layout.write_environment(&obs.environment, p.stamp.sim_time_s, &mut env);
            for (dst, src) in [(&mut s32, &state), (&mut n32, &next), (&mut a32, &action), (&mut e32, &env)] {
                for (d, &v) in dst.iter_mut().zip(src.iter()) {
                    *d = v as f32;
                }
            }
            if let Err(e) = data.push(step, p.stamp.sim_time_s, &s32, &a32, &e32, &n32) {
                skipped.invalid(format!("run {}, step {step}: {e}", obs.stamp.run_id));
                close(&data, &mut segment_start, &mut segments);
            }
        }
        close(&data, &mut segment_start, &mut segments);
    }
    (Transitions { data, segments }, skipped)
}

/// One input file's share of a [`RecordedData`].
#[derive(Debug, Clone, PartialEq)]
pub struct SourceFile {
    pub path: PathBuf,
    pub run_ids: Vec<String>,
    pub observations: u64,
}

/// Transitions from recordings, with their building and what was skipped.
#[derive(Debug, Clone)]
pub struct RecordedData {
    pub building: BuildingInfo,
    pub transitions: Transitions,
    pub skipped: SkipReport,
    pub files: Vec<SourceFile>,
}

/// Reads the `building` and `obs` topics of every file and pairs the observations (see the
/// module docs). Every file must describe the same building; the first one sets it.
pub fn from_recordings(paths: &[PathBuf]) -> Result<RecordedData, DataError> {
    let (building, observations, files) = read_observations(paths)?;
    let (transitions, skipped) = assemble(&building, &observations);
    if !skipped.is_empty() {
        tracing::info!(%skipped, "gaps while pairing observations");
    }
    Ok(RecordedData { building, transitions, skipped, files })
}

/// The building and every observation of the files, in file order; every file must describe the
/// same building (the first one sets it).
pub fn read_observations(paths: &[PathBuf]) -> Result<(BuildingInfo, Vec<Observation>, Vec<SourceFile>), DataError> {
    if paths.is_empty() {
        return Err(DataError::NoFiles);
    }
    let mut building: Option<(BuildingInfo, &Path)> = None;
    let mut observations = Vec::new();
    let mut files = Vec::new();
    for path in paths {
        let recording = Recording::open(path)?;
        let info = match recording.messages::<BuildingInfo>()?.next() {
            Some(first) => first?.1,
            None => return Err(DataError::NoBuilding { path: path.clone() }),
        };
        match &building {
            None => building = Some((info, path.as_path())),
            Some((expected, first)) => {
                if !same_building(expected, &info) {
                    return Err(DataError::DifferentBuilding {
                        path: path.clone(),
                        found: describe_building(&info),
                        first: first.to_path_buf(),
                        expected: describe_building(expected),
                    });
                }
            }
        }
        let before = observations.len();
        let mut run_ids: Vec<String> = Vec::new();
        for item in recording.messages::<Observation>()? {
            let (_, obs) = item?;
            if !run_ids.contains(&obs.stamp.run_id) {
                run_ids.push(obs.stamp.run_id.clone());
            }
            observations.push(obs);
        }
        tracing::debug!(file = %path.display(), observations = observations.len() - before, "read recording");
        files.push(SourceFile { path: path.clone(), run_ids, observations: (observations.len() - before) as u64 });
    }
    let (building, _) = building.expect("at least one file was read");
    Ok((building, observations, files))
}

/// Why recorded history cannot seed a run's training window.
pub fn history_mismatch(history: &BuildingInfo, live: &BuildingInfo) -> Option<String> {
    (!same_building(history, live)).then(|| {
        format!("the history's building is {}, this run's is {}", describe_building(history), describe_building(live))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testdata;
    use mb2c_recording::{RecordingWriter, RunMetadata};

    fn write(path: &Path, building: &BuildingInfo, observations: &[Observation]) {
        let meta = RunMetadata { run_id: "test".into(), ..RunMetadata::default() };
        let mut w = RecordingWriter::create(path, &meta).unwrap();
        w.write(building, 0, 1, 1).unwrap();
        for (i, obs) in observations.iter().enumerate() {
            w.write(obs, i as u64, 10 + i as u64, 10 + i as u64).unwrap();
        }
        w.finish().unwrap();
    }

    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("mb2c-trainer-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn pairs_follow_the_step_convention() {
        let building = testdata::building("B");
        let obs = testdata::observations("r", 0, 4);
        let (t, skipped) = assemble(&building, &obs);
        assert!(skipped.is_empty(), "{skipped}");
        assert_eq!(t.len(), 4);
        assert_eq!(t.segments, vec![0..4]);
        let layout = Layout::new(testdata::ZONES);
        for row in 0..4 {
            let (now, next) = (&obs[row], &obs[row + 1]);
            assert_eq!(t.data.step(row), now.stamp.step);
            assert_eq!(t.data.sim_time_s(row), now.stamp.sim_time_s);
            let mut v = vec![0.0; layout.state_dim()];
            layout.write_state(&now.zones, &mut v);
            assert!(t.data.state(row).iter().zip(&v).all(|(a, b)| *a == *b as f32));
            layout.write_state(&next.zones, &mut v);
            assert!(t.data.next_state(row).iter().zip(&v).all(|(a, b)| *a == *b as f32));
            // a_t and e_t come from observation t + 1.
            let mut a = vec![0.0; layout.action_dim()];
            layout.write_action(&next.applied, &mut a);
            assert!(t.data.action(row).iter().zip(&a).all(|(x, y)| *x == *y as f32));
            let mut e = vec![0.0; layout.environment_dim()];
            layout.write_environment(&next.environment, now.stamp.sim_time_s, &mut e);
            assert!(t.data.environment(row).iter().zip(&e).all(|(x, y)| *x == *y as f32));
        }
    }

    #[test]
    fn gaps_and_file_boundaries_across_recordings() {
        let dir = scratch("gaps");
        let building = testdata::building("B");
        let run1 = testdata::observations("r1", 0, 19); // steps 0..=19
        // File a: steps 0..=10; file b: steps 10..=19 without 15 (10 is in both: a duplicate).
        let a: Vec<Observation> = run1[..=10].to_vec();
        let b: Vec<Observation> = run1[10..].iter().filter(|o| o.stamp.step != 15).cloned().collect();
        let mut c = testdata::observations("r2", 100, 4); // another run, steps 100..=104
        c[2].zones[1].air_temperature_c = f64::NAN; // spoils pairs (101, 102) and (102, 103)
        let paths: Vec<PathBuf> = ["a.mcap", "b.mcap", "c.mcap"].iter().map(|n| dir.join(n)).collect();
        write(&paths[0], &building, &a);
        write(&paths[1], &building, &b);
        write(&paths[2], &building, &c);
        // Given out of order: pairing is by run and step, not by file order.
        let data = from_recordings(&[paths[1].clone(), paths[0].clone(), paths[2].clone()]).unwrap();
        let s = &data.skipped;
        assert_eq!((s.missing_steps, s.run_boundaries, s.duplicates, s.invalid), (1, 1, 1, 2), "{s}");
        assert!(s.invalid_examples[0].contains("not a finite number"), "{s}");
        // r1: 0→1 … 13→14 (14 rows, across the a/b boundary), 16→17 … 18→19 (3); r2: 100→101, 103→104.
        assert_eq!(data.transitions.len(), 19);
        assert_eq!(data.transitions.segments, vec![0..14, 14..17, 17..18, 18..19]);
        let steps: Vec<u64> = (0..19).map(|r| data.transitions.data.step(r)).collect();
        assert_eq!(&steps[..3], &[0, 1, 2]);
        assert_eq!(&steps[13..], &[13, 16, 17, 18, 100, 103]);
        assert_eq!(data.files.len(), 3);
        assert_eq!(data.files[0].observations, b.len() as u64);
        // The held-out tail keeps the segment structure.
        let (train, held) = data.transitions.split_last(4);
        assert_eq!((train.len(), held.len()), (15, 4));
        assert_eq!(held.segments, vec![0..2, 2..3, 3..4]);
        assert_eq!(train.segments, vec![0..14, 14..15]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn another_building_or_no_building_is_an_error_naming_the_file() {
        let dir = scratch("buildings");
        let obs = testdata::observations("r", 0, 3);
        let (p1, p2, p3) = (dir.join("one.mcap"), dir.join("two.mcap"), dir.join("none.mcap"));
        write(&p1, &testdata::building("B"), &obs);
        write(&p2, &testdata::building("Other"), &obs);
        let err = from_recordings(&[p1.clone(), p2.clone()]).unwrap_err().to_string();
        assert!(err.contains("two.mcap") && err.contains("`Other`") && err.contains("one.mcap"), "{err}");
        let meta = RunMetadata { run_id: "x".into(), ..RunMetadata::default() };
        let mut w = RecordingWriter::create(&p3, &meta).unwrap();
        w.write(&obs[0], 0, 1, 1).unwrap();
        w.finish().unwrap();
        let err = from_recordings(&[p3]).unwrap_err().to_string();
        assert!(err.contains("none.mcap") && err.contains("no `building` message"), "{err}");
        assert!(matches!(from_recordings(&[]), Err(DataError::NoFiles)));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
