//! The shipped scenarios (`scenarios/*.toml`): every one loads, is what its file name says,
//! differs from every other, can be launched (`mb2c run` finds what it needs), and is listed in
//! the README.

use mb2c_scenario::{BackendKind, ControllerKind, RolloutSource, Scenario};
use std::path::{Path, PathBuf};

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn shipped() -> Vec<(String, Scenario)> {
    let dir = repository().join("scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|path| {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            let scenario = Scenario::from_path(path).unwrap_or_else(|e| panic!("{e}"));
            (stem, scenario)
        })
        .collect()
}

#[test]
fn every_shipped_scenario_loads_and_is_what_its_name_says() {
    let scenarios = shipped();
    assert!(scenarios.len() >= 13, "{} scenarios", scenarios.len());
    for (stem, s) in &scenarios {
        assert_eq!(&s.name, stem, "a scenario's name is its file's");
        // Commented: a reader learns what it runs and how.
        let text = std::fs::read_to_string(repository().join(format!("scenarios/{stem}.toml"))).unwrap();
        assert!(text.starts_with("# "), "{stem} starts without a comment");
        assert!(text.contains("mb2c run scenarios/") || text.contains("mb2c compare"), "{stem}: no command");
        for (word, weather) in [("chicago", "chicago"), ("fresno", "fresno")] {
            if stem.contains(word) {
                assert_eq!(s.simulator.weather, weather, "{stem}");
            }
        }
        for (word, start) in [("january", "01-01"), ("july", "07-01")] {
            if stem.contains(word) {
                assert_eq!(s.simulator.start, start, "{stem}");
                assert_eq!(s.simulator.days, 31, "{stem}: the whole month");
            }
        }
        let backend = if stem.starts_with("energyplus") { BackendKind::Energyplus } else { BackendKind::Embedded };
        assert_eq!(s.simulator.backend, backend, "{stem}");
        let (kind, rollouts, members) = match stem.split('-').take(3).collect::<Vec<_>>()[..] {
            ["rule", "based", ..] => (ControllerKind::RuleBased, RolloutSource::Learned, 5),
            ["mb", "dnn", "rs"] => (ControllerKind::RandomShooting, RolloutSource::Learned, 1),
            ["mb", "enn", "rs"] => (ControllerKind::RandomShooting, RolloutSource::Learned, 5),
            ["mb", "enn", "cem"] => (ControllerKind::Cem, RolloutSource::Learned, 5),
            ["gt", "mppi", ..] => (ControllerKind::Mppi, RolloutSource::GroundTruth, 5),
            _ => (ControllerKind::Mppi, RolloutSource::Learned, 5),
        };
        assert_eq!((s.controller.kind, s.controller.rollouts, s.model.members), (kind, rollouts, members), "{stem}");

        // `mb2c run` can start it: a learned-model controller gets a model from its collection.
        let mut launched = s.clone();
        if launched.uses_learned_model() {
            assert!(launched.model.collect_days > 0, "{stem}: nothing to train on");
            launched.model.path = Some("trained.enn".into());
        }
        mb2c::launch::check_model_source(&launched).unwrap_or_else(|e| panic!("{stem}: {e}"));
    }
}

#[test]
fn shipped_scenarios_are_distinct_and_have_distinct_run_ids() {
    let scenarios = shipped();
    for (i, (a_name, a)) in scenarios.iter().enumerate() {
        for (b_name, b) in &scenarios[i + 1..] {
            let (mut a, mut b) = (a.clone(), b.clone());
            assert_ne!(mb2c::launch::run_id(&a), mb2c::launch::run_id(&b), "{a_name} and {b_name}");
            // Distinct in what they run, not only in their names.
            a.name.clear();
            b.name.clear();
            assert_ne!(a, b, "{a_name} and {b_name} run the same thing");
        }
    }
}

#[test]
fn the_readme_lists_every_shipped_scenario() {
    let readme = std::fs::read_to_string(repository().join("README.md")).unwrap();
    for (stem, _) in shipped() {
        assert!(readme.contains(&format!("scenarios/{stem}.toml")), "README.md does not list scenarios/{stem}.toml");
    }
}
