//! The in-situ trainer as a real process.
//! - In a short run with rule-based control (no model needed to control): it retrains at the end
//!   of the second simulated day (at the end of the first it has only the one day, which it would
//!   have to hold out, and says so in a verdict), publishes the model on `model` while the episode
//!   goes on, and the recording holds that model, which decodes to a valid model file of the
//!   building's layout.
//! - With MB2C in control through `mb2c run`: the predictor swaps to each retrained model at the
//!   verdict's `apply_step`, never the step the training happened to finish at, so two runs of
//!   the scenario record the same messages.

use mb2c_bus::Bus;
use mb2c_e2e::{Scratch, Service, read_all, unique_domain};
use mb2c_model::{Ensemble, VariableNames};
use mb2c_msgs::{BuildingInfo, EnsembleWeights, FILE_MODEL_VERSION, ModelUpdate, Observation, Plan};
use mb2c_recording::{RawMessage, Recording};
use std::path::Path;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_mb2c-under-test");
const READY: Duration = Duration::from_secs(60);

#[test]
fn the_trainer_publishes_a_model_that_the_recording_holds() {
    let scratch = Scratch::new("trainer");
    let domain = unique_domain("tr");
    let _cleanup = mb2c_e2e::CleanupOnDrop(domain.clone());
    // Six days, retraining every day on a small network (fast), the newest day held out.
    let scenario = scratch.write(
        "scenario.toml",
        "name = \"trainer\"\nseed = 5\n[controller]\nkind = \"rule-based\"\n[simulator]\nstart = \"01-09\"\ndays = 6\n\
         [trainer]\nretrain_every_days = 1\nwindow_days = 2\n\
         [model]\nmembers = 2\nhidden = [16]\nepochs = 5\nmin_steps = 0\nbatch_size = 64\n",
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
    // Attach to the trainer's publisher now (iceoryx2 connects a subscriber when it next looks):
    // the first verdicts come as soon as the simulator runs.
    assert!(models.try_receive().unwrap().is_none());
    let _planner = Service::start(exe, "planner", &common, READY);
    let mut simulator = Service::start(exe, "simulator", &common, READY);

    // The first retraining runs at the end of day 2 (step 192); it must arrive during the run, so
    // four more days follow (a retraining still running at the episode end is abandoned, and on a
    // loaded machine one simulated day can pass faster than a retraining).
    let receive = || {
        models.receive_timeout(Duration::from_secs(50)).unwrap().unwrap_or_else(|| {
            panic!("no verdict within 50 s; trainer:\n{}\nsimulator:\n{}", trainer.logs(), simulator.logs())
        })
    };
    let first = receive();
    assert_eq!((first.retraining, first.apply_step), (1, 96 + 96));
    assert!(first.rejected.as_deref().is_some_and(|r| r.contains("too little data")), "{first:?}");
    let update = receive();
    assert_eq!(
        (update.retraining, update.stamp.step, update.apply_step),
        (2, 192, 192 + 96),
        "trainer:\n{}\nsimulator:\n{}",
        trainer.logs(),
        simulator.logs()
    );
    assert_eq!((update.version, update.parent_version), (1, 0));
    assert!(simulator.wait(Duration::from_secs(50)).expect("the episode ends").success(), "{}", simulator.logs());
    assert!(recorder.wait(Duration::from_secs(20)).expect("the recorder stops").success(), "{}", recorder.logs());
    assert!(
        trainer.wait(Duration::from_secs(20)).expect("the trainer stops after the episode").success(),
        "{}",
        trainer.logs()
    );
    drop(models);

    let rec = Recording::open(&recording).unwrap();
    let building: BuildingInfo = rec.messages::<BuildingInfo>().unwrap().next().unwrap().unwrap().1;
    let recorded: Vec<ModelUpdate> = rec.messages::<ModelUpdate>().unwrap().map(|m| m.unwrap().1).collect();
    assert!(recorded.len() >= 2, "the recording holds no model");
    assert_eq!(recorded[..2], [first, update.clone()], "the recorded verdicts are the ones published");
    let recorded = &recorded[1..];
    let zones: Vec<String> = building.zones.iter().map(|z| z.name.clone()).collect();
    let model = Ensemble::from_bytes_for(&recorded[0].model_file, &VariableNames::for_zones(&zones)).unwrap();
    assert_eq!(model.member_count(), 2);
    // Trained on day 1; day 2 (the newest) was held out.
    let range = model.info().data_range.unwrap();
    assert!(range.last_step < 96, "{range:?}");
    let obs_count = rec.messages::<Observation>().unwrap().count();
    assert_eq!(obs_count, 6 * 96 + 1);
}

/// The messages of every topic but `plan` (its latencies are wall-clock), per topic in order.
fn content(path: &Path) -> Vec<(String, Vec<u8>)> {
    let rec = Recording::open(path).unwrap();
    let mut messages: Vec<(String, Vec<u8>)> = rec
        .raw_messages(&[])
        .unwrap()
        .map(|m| {
            let m: RawMessage = m.unwrap();
            (m.topic().to_string(), m.data)
        })
        .filter(|(topic, _)| topic != "plan")
        .collect();
    // Topics interleave by arrival time; each one's own order is what must repeat.
    messages.sort_by(|a, b| a.0.cmp(&b.0));
    messages
}

#[test]
fn retrained_models_take_over_at_the_same_step_in_every_run() {
    let scratch = Scratch::new("trainer-swap");
    // A random ensemble: any model trained on the run's data is more accurate, so it is published.
    let model_path = scratch.path("random.enn");
    mb2c_testkit::random_ensemble(5, &[16], 2, 11).save(&model_path).unwrap();
    // Random shooting with few samples steps far faster than a retraining trains, so without the
    // simulator's hold the swap would land tens of steps after the snapshot, differently each run.
    let text = format!(
        "name = \"swap\"\nseed = 4\n\
         [simulator]\nstart = \"01-09\"\ndays = 3\naction_deadline_ms = 10000\n\
         [controller]\nkind = \"random-shooting\"\nsamples = 16\nhorizon = 4\n\
         [controller.cem]\nelites = 4\n\
         [model]\npath = \"{}\"\nmembers = 2\nhidden = [16]\nepochs = 30\nmin_steps = 0\nbatch_size = 64\n\
         [trainer]\nretrain_every_days = 1\nwindow_days = 2\napply_after_steps = 3\n",
        model_path.display()
    );
    let scenario = scratch.write("swap.toml", &text);
    let exe = Path::new(EXE);
    let run = |name: &str| {
        let recording = scratch.path(name);
        mb2c_e2e::run_scenario(exe, &scratch, &scenario, &recording, Duration::from_secs(300));
        recording
    };
    let (a, b) = (run("a.mcap"), run("b.mcap"));

    let rec = Recording::open(&a).unwrap();
    let verdicts = read_all::<ModelUpdate>(&rec);
    // Snapshots at the ends of days 1 and 2 (day 3's end is the episode's end).
    assert_eq!(verdicts.iter().map(|v| (v.retraining, v.apply_step)).collect::<Vec<_>>(), [(1, 99), (2, 195)]);
    assert!(verdicts[0].rejected.is_some(), "one day is too little: {:?}", verdicts[0].rejected);
    let new = &verdicts[1];
    assert!(new.is_new_model(), "a trained model beats a random one: {:?}", new.rejected);
    assert_eq!((new.version, new.parent_version), (FILE_MODEL_VERSION + 1, FILE_MODEL_VERSION));
    // The predictor's weights and the planner's rollouts change model exactly at the apply step.
    for w in read_all::<EnsembleWeights>(&rec) {
        let expected = if w.stamp.step < new.apply_step { FILE_MODEL_VERSION } else { new.version };
        assert_eq!(w.model_version, expected, "weights of step {}", w.stamp.step);
    }
    for p in read_all::<Plan>(&rec) {
        let expected = if p.stamp.step < new.apply_step { FILE_MODEL_VERSION } else { new.version };
        assert_eq!(p.model_version, expected, "plan of step {}", p.stamp.step);
    }
    assert!(read_all::<Observation>(&rec).iter().all(|o| !o.fallback), "a step fell back");

    let (a, b) = (content(&a), content(&b));
    assert_eq!(a.len(), b.len());
    for topic in mb2c_msgs::MESSAGE_TOPICS.iter().filter(|t| **t != "plan") {
        let pick =
            |v: &[(String, Vec<u8>)]| v.iter().filter(|m| m.0 == *topic).map(|m| m.1.clone()).collect::<Vec<_>>();
        assert!(pick(&a) == pick(&b), "topic {topic} differs between two runs of the scenario");
    }
}
