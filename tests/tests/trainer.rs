//! The in-situ trainer as a real process in a short run (rule-based control, so that no model is
//! needed to control): it retrains at the end of the second simulated day (at the end of the first
//! it has only the one day, which it would have to hold out), publishes the model on `model`
//! while the episode goes on, and the recording holds that model, which decodes to a valid model
//! file of the building's layout.

use mb2c_bus::Bus;
use mb2c_e2e::{Scratch, Service, cleanup, unique_domain};
use mb2c_model::{Ensemble, VariableNames};
use mb2c_msgs::{BuildingInfo, ModelUpdate, Observation};
use mb2c_recording::Recording;
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");
const READY: Duration = Duration::from_secs(60);

#[test]
fn the_trainer_publishes_a_model_that_the_recording_holds() {
    let scratch = Scratch::new("trainer");
    let domain = unique_domain("tr");
    // Six days, retraining every day on a small network (fast), the newest day held out.
    let scenario = scratch.write(
        "scenario.toml",
        "name = \"trainer\"\nseed = 5\n[controller]\nkind = \"rule-based\"\n[simulator]\nstart = \"01-09\"\ndays = 6\n\
         [trainer]\nretrain_every_days = 1\nwindow_days = 2\n\
         [model]\nmembers = 2\nhidden = [16]\nepochs = 5\nbatch_size = 64\n",
    );
    let recording = scratch.path("run.mcap");
    let common = ["--domain", &domain, "--run-id", "tr", "--scenario", scenario.to_str().unwrap()];
    let exe = Path::new(EXE);
    let bus = Bus::new(&domain, "test").unwrap();
    let models = bus.subscriber::<ModelUpdate>().unwrap();
    let mut recorder_args = common.to_vec();
    recorder_args.extend(["--out", recording.to_str().unwrap()]);
    let mut recorder = Service::start(exe, "recorder", &recorder_args, READY);
    let mut trainer = Service::start(exe, "trainer", &common, READY);
    let _planner = Service::start(exe, "planner", &common, READY);
    let mut simulator = Service::start(exe, "simulator", &common, READY);

    // The first retraining runs at the end of day 2 (step 192); it must arrive during the run, so
    // four more days follow (a retraining still running at the episode end is abandoned, and on a
    // loaded machine one simulated day can pass faster than a retraining).
    let update = models
        .receive_timeout(Duration::from_secs(50))
        .unwrap()
        .unwrap_or_else(|| panic!("no model within 50 s; trainer:\n{}\nsimulator:\n{}", trainer.logs(), simulator.logs()));
    assert_eq!((update.version, update.parent_version), (1, 0));
    assert!(simulator.wait(Duration::from_secs(50)).expect("the episode ends").success(), "{}", simulator.logs());
    assert!(recorder.wait(Duration::from_secs(20)).expect("the recorder stops").success(), "{}", recorder.logs());
    assert!(trainer.wait(Duration::from_secs(20)).expect("the trainer stops after the episode").success(), "{}", trainer.logs());
    drop(models);

    let rec = Recording::open(&recording).unwrap();
    let building: BuildingInfo = rec.messages::<BuildingInfo>().unwrap().next().unwrap().unwrap().1;
    let recorded: Vec<ModelUpdate> = rec.messages::<ModelUpdate>().unwrap().map(|m| m.unwrap().1).collect();
    assert!(!recorded.is_empty(), "the recording holds no model");
    assert_eq!(recorded[0], update, "the recorded model is the one published");
    let zones: Vec<String> = building.zones.iter().map(|z| z.name.clone()).collect();
    let model = Ensemble::from_bytes_for(&recorded[0].model_file, &VariableNames::for_zones(&zones)).unwrap();
    assert_eq!(model.member_count(), 2);
    // Trained on day 1; day 2 (the newest) was held out.
    let range = model.info().data_range.unwrap();
    assert!(range.last_step < 96, "{range:?}");
    let obs_count = rec.messages::<Observation>().unwrap().count();
    assert_eq!(obs_count, 6 * 96 + 1);
    cleanup(&domain);
}
