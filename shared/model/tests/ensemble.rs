//! End-to-end tests of the model library on a synthetic nonlinear building: training, determinism,
//! predictions, rollouts and model files.

use mb2c_model::{
    Dataset, EnsembleMode, EnsembleWeighter, ModelFileError, TrainConfig, TrainError, VariableNames, WeightingConfig,
    train,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Mutex;

const ZONES: usize = 2;

fn zone_names() -> Vec<String> {
    (1..=ZONES).map(|i| format!("Z{i}")).collect()
}

/// A small nonlinear "building": per zone temperature relaxes to the outdoor air and is pushed by
/// saturating heating/cooling; humidity follows the outdoor humidity; PMV is a nonlinear function
/// of temperature; heating/cooling energies are rectified functions of the setpoint error.
fn step(s: &[f32], a: &[f32], e: &[f32]) -> Vec<f32> {
    let mut next = s.to_vec();
    let (t_out, rh_out, solar) = (e[0], e[1], e[3]);
    for z in 0..ZONES {
        let t = s[z * 5];
        let (heat, cool) = (a[z * 2], a[z * 2 + 1]);
        let occupied = e[mb2c_msgs::Layout::OCCUPANCY_OFFSET + z];
        let q_heat = (2.0 * (heat - t)).tanh().max(0.0);
        let q_cool = (2.0 * (t - cool)).tanh().max(0.0);
        let dt = 0.08 * (t_out - t) + 0.9 * q_heat - 0.9 * q_cool + 0.002 * solar + 0.3 * occupied;
        next[z * 5] = t + dt;
        next[z * 5 + 1] = s[z * 5 + 1] + 0.2 * (rh_out - s[z * 5 + 1]);
        next[z * 5 + 2] =
            if occupied > 0.5 { 0.4 * (next[z * 5] - 22.5) + 0.05 * (next[z * 5] - 22.5).powi(3) } else { 0.0 };
        next[z * 5 + 3] = 1.5 * q_heat;
        next[z * 5 + 4] = 1.2 * q_cool;
    }
    next
}

fn random_environment(rng: &mut ChaCha8Rng) -> Vec<f32> {
    let mut e = vec![
        rng.random_range(-5.0..35.0),
        rng.random_range(20.0..90.0),
        rng.random_range(0.0..200.0),
        rng.random_range(0.0..600.0),
        rng.random_range(-30.0..70.0),
        rng.random_range(0.0..10.0),
        rng.random_range(0.0..360.0),
    ];
    let phase: f32 = rng.random_range(0.0..std::f32::consts::TAU);
    e.extend([phase.sin(), phase.cos()]);
    e.extend((0..ZONES).map(|_| if rng.random_bool(0.5) { 1.0 } else { 0.0 }));
    e
}

fn random_state(rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..ZONES).flat_map(|_| [rng.random_range(15.0..30.0), rng.random_range(20.0..80.0), 0.0, 0.0, 0.0]).collect()
}

fn random_action(rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..ZONES)
        .flat_map(|_| {
            let h = rng.random_range(18.3..22.2);
            [h, rng.random_range((h + 0.5f32).max(22.2)..26.7)]
        })
        .collect()
}

fn synthetic(rows: usize, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = Dataset::new(VariableNames::for_zones(&zone_names()));
    for i in 0..rows {
        let (s, a, e) = (random_state(&mut rng), random_action(&mut rng), random_environment(&mut rng));
        let next = step(&s, &a, &e);
        data.push(i as u64, 900 * i as u64, &s, &a, &e, &next).unwrap();
    }
    data
}

fn small_config(members: usize, epochs: usize) -> TrainConfig {
    TrainConfig { members, hidden: vec![64, 64], batch_size: 128, epochs, seed: 11, ..TrainConfig::default() }
}

#[test]
fn training_lowers_validation_error_on_a_nonlinear_system() {
    let data = synthetic(3000, 1);
    let reports = Mutex::new(Vec::new());
    let mut model = train(&data, &small_config(2, 30), &|p| reports.lock().unwrap().push(*p)).unwrap();
    let reports = reports.into_inner().unwrap();
    assert_eq!(reports.len(), 2 * 30, "one report per member and epoch");
    for member in 0..2 {
        let curve: Vec<f64> =
            reports.iter().filter(|r| r.member == member).map(|r| r.validation_loss.unwrap()).collect();
        assert_eq!(curve.len(), 30);
        let (first, last) = (curve[0], curve[29]);
        assert!(last < 0.2 * first, "member {member}: validation loss {first} → {last}");
    }
    let metrics = model.info().metrics.clone().unwrap();
    assert_eq!(metrics.rows, 600);
    assert_eq!((model.info().train_rows, model.info().validation_rows), (2400, 600));
    // Predicting the mean Δ scores a normalised MSE of 1 per variable (loss ½ × 10 = 5); the
    // rectified energies and the cubic PMV are the hardest, still well learnt.
    assert!(metrics.ensemble_loss < 1.0, "ensemble validation loss {}", metrics.ensemble_loss);
    for (name, mse) in metrics.state_names.iter().zip(&metrics.ensemble.normalised_mse) {
        assert!(*mse < 0.35, "{name}: normalised validation MSE {mse}");
    }
    // Temperatures to within a few tenths of a kelvin on held-out rows.
    let temperature_rmse = metrics.ensemble.mse[0].sqrt();
    assert!(temperature_rmse < 0.3, "temperature RMSE {temperature_rmse} K");
    assert!(metrics.ensemble_loss <= metrics.members.iter().map(|m| m.validation_loss).fold(f64::MAX, f64::min) * 1.5);
    assert!(metrics.summary().iter().any(|(k, _)| k == "Z1/air_temperature_c/val_mse"));
    // Held-out data from the same system: one-step errors comparable to the validation split's
    // (the uniform weights of a fresh ensemble are the validation metrics' average).
    let fresh = model.evaluate(&synthetic(500, 99)).unwrap();
    let loss = 0.5 * fresh.normalised_mse.iter().sum::<f64>();
    assert!(loss < 2.0 * metrics.ensemble_loss + 0.05, "held-out loss {loss} vs validation {}", metrics.ensemble_loss);
}

#[test]
fn same_data_and_seed_give_bit_identical_models() {
    let data = synthetic(1200, 2);
    let config = small_config(3, 4);
    let a = train(&data, &config, &|_| {}).unwrap().to_bytes().unwrap();
    // A different thread pool size changes the scheduling, not the result.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let b = pool.install(|| train(&data, &config, &|_| {}).unwrap().to_bytes().unwrap());
    assert!(a == b, "retraining changed the model file");
    let c = train(&data, &TrainConfig { seed: 12, ..config }, &|_| {}).unwrap().to_bytes().unwrap();
    assert!(a != c, "another seed should give another model");
}

#[test]
fn members_differ_and_predict_members_matches_the_weighted_prediction() {
    let data = synthetic(800, 3);
    let mut model = train(&data, &small_config(3, 3), &|_| {}).unwrap();
    assert_ne!(model.members()[0].parameters(), model.members()[1].parameters());
    let (s, a, e) = (data.state(5).to_vec(), data.action(5).to_vec(), data.environment(5).to_vec());
    let members = model.predict_members(&s, &a, &e).unwrap();
    assert_eq!(members.len(), 3 * 10);
    model.set_member_weights(&[0.2, 0.0, 0.8]).unwrap();
    let mut combined = vec![0.0; 10];
    model.predict_into(&s, &a, &e, &mut combined).unwrap();
    for j in 0..10 {
        let want = 0.2 * members[j] + 0.8 * members[20 + j];
        assert!((combined[j] - want).abs() <= 1e-4 * want.abs().max(1.0), "variable {j}: {} vs {want}", combined[j]);
    }
    // Bad inputs are errors, not panics.
    assert!(model.predict_members(&s[..9], &a, &e).is_err());
    assert!(model.set_member_weights(&[1.0, f64::NAN, 0.0]).is_err());
    assert!(model.set_member_weights(&[0.0, 0.0, 0.0]).is_err());
    assert!(model.set_member_weights(&[1.0]).is_err());
}

#[test]
fn rollout_equals_step_by_step_prediction() {
    let data = synthetic(800, 4);
    let mut model = train(&data, &small_config(3, 3), &|_| {}).unwrap();
    model.set_member_weights(&[0.5, 0.3, 0.2]).unwrap();
    let (k, h) = (100, 6);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let s0 = random_state(&mut rng);
    let env: Vec<f32> = (0..h).flat_map(|_| random_environment(&mut rng)).collect();
    let actions: Vec<f32> = (0..k * h).flat_map(|_| random_action(&mut rng)).collect();
    let mut out = vec![0.0; k * h * 10];
    model.rollout_into(&s0, &env, &actions, k, h, &mut out).unwrap();
    // Step by step, as a batch: bit-identical (the same computation, the same split).
    let mut states: Vec<f32> = (0..k).flat_map(|_| s0.clone()).collect();
    let mut next = vec![0.0; k * 10];
    let mut step_actions = vec![0.0; k * 4];
    for step in 0..h {
        for sample in 0..k {
            step_actions[sample * 4..(sample + 1) * 4].copy_from_slice(&actions[(sample * h + step) * 4..][..4]);
        }
        model.predict_batch_into(&states, &step_actions, &env[step * 11..(step + 1) * 11], k, &mut next).unwrap();
        for sample in 0..k {
            assert_eq!(
                &out[(sample * h + step) * 10..][..10],
                &next[sample * 10..][..10],
                "sample {sample} step {step}"
            );
        }
        std::mem::swap(&mut states, &mut next);
    }
    // One sample at a time, from the members' own predictions: equal to rounding.
    for sample in [0, 37, 99] {
        let mut s = s0.clone();
        for step in 0..h {
            let members =
                model.predict_members(&s, &actions[(sample * h + step) * 4..][..4], &env[step * 11..][..11]).unwrap();
            let w = model.member_weights().to_vec();
            for j in 0..10 {
                s[j] = (0..3).map(|i| w[i] * members[i * 10 + j]).sum();
            }
            for j in 0..10 {
                let got = out[(sample * h + step) * 10 + j];
                assert!(
                    (got - s[j]).abs() <= 2e-4 * s[j].abs().max(1.0),
                    "sample {sample} step {step} var {j}: {got} vs {}",
                    s[j]
                );
            }
        }
    }
    // Wrong lengths are errors.
    assert!(model.rollout_into(&s0, &env[..11], &actions, k, h, &mut out).is_err());
    assert!(model.rollout_into(&s0, &env, &actions, k, h, &mut out[1..]).is_err());
}

/// The hand-set pair of `mb2c_testkit::disagreeing_pair`: the disagreement is the weighted
/// variance w₀ w₁ (spread · (heating − 20))² at every step (the members read only the action),
/// 0 where they agree and when member 1 has weight 0, in the right place for every sample of a
/// batch split across threads; the states are bit for bit those of `rollout_into`.
#[test]
fn disagreement_is_the_members_weighted_variance() {
    let spread = 2.0f32;
    let mut model = mb2c_testkit::disagreeing_pair(spread);
    let (s, e) = (model.state_dim(), model.environment_dim());
    let (k, h) = (100, 3);
    let heating: Vec<f32> = (0..k).map(|i| 18.5 + 0.035 * i as f32).collect();
    let state = vec![1.0f32; s];
    let env = vec![0.5f32; h * e];
    let actions: Vec<f32> = heating.iter().flat_map(|&x| (0..h).flat_map(move |_| [x, 25.0])).collect();
    let (mut out, mut plain, mut d) = (vec![0.0; k * h * s], vec![0.0; k * h * s], vec![f32::NAN; k * h]);
    for w in [[0.5, 0.5], [0.25, 0.75], [1.0, 0.0]] {
        model.set_member_weights(&w).unwrap();
        model.rollout_with_disagreement_into(&state, &env, &actions, k, h, &mut out, &mut d).unwrap();
        model.rollout_into(&state, &env, &actions, k, h, &mut plain).unwrap();
        assert_eq!(out, plain, "W {w:?}: the disagreement must not change the states");
        for (sample, &x) in heating.iter().enumerate() {
            let f = f64::from(spread) * f64::from(x - 20.0).max(0.0);
            let expected = w[0] * w[1] * f * f;
            for step in 0..h {
                let got = f64::from(d[sample * h + step]);
                assert!(
                    (got - expected).abs() <= 1e-5 * expected + 1e-7,
                    "W {w:?}, sample {sample} (heating {x}), step {step}: {got} vs {expected}"
                );
            }
        }
    }
    assert!(d.iter().all(|&v| v == 0.0), "W = (1, 0): member 1 counts for nothing");
    assert!(model.rollout_with_disagreement_into(&state, &env, &actions, k, h, &mut out, &mut d[1..]).is_err());
}

#[test]
fn weighter_drives_the_ensemble_weights() {
    let data = synthetic(800, 5);
    let mut model = train(&data, &small_config(3, 2), &|_| {}).unwrap();
    let mut weighter = EnsembleWeighter::new(EnsembleMode::Weighted, 3, WeightingConfig::default());
    for row in 0..6 {
        let p = model.predict_members(data.state(row), data.action(row), data.environment(row)).unwrap();
        weighter.record_prediction(&p, data.next_state(row), model.delta_std()).unwrap();
    }
    let w = weighter.weights().to_vec();
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let worst =
        weighter.discounted_errors().iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| i).unwrap();
    assert_eq!(w[worst], 0.0, "the least accurate member gets weight 0");
    model.set_member_weights(&w).unwrap();
}

#[test]
fn model_files_round_trip_and_refuse_damage() {
    let data = synthetic(600, 6);
    let mut model = train(&data, &small_config(2, 2), &|_| {}).unwrap();
    let bytes = model.to_bytes().unwrap();
    let mut loaded = mb2c_model::Ensemble::from_bytes_for(&bytes, data.names()).unwrap();
    assert_eq!(loaded.to_bytes().unwrap(), bytes);
    assert_eq!(loaded.info(), model.info());
    let (s, a, e) = (data.state(0), data.action(0), data.environment(0));
    assert_eq!(loaded.predict_members(s, a, e).unwrap(), model.predict_members(s, a, e).unwrap());
    let range = loaded.info().data_range.unwrap();
    assert_eq!((range.first_step, range.last_step, range.last_sim_time_s), (0, 599, 599 * 900));

    let dir = std::env::temp_dir().join(format!("mb2c-model-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.enn");
    model.save(&path).unwrap();
    assert_eq!(mb2c_model::Ensemble::load(&path).unwrap().to_bytes().unwrap(), bytes);
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = mb2c_model::Ensemble::load(&path).unwrap_err();
    assert!(err.to_string().contains("model.enn") && format!("{err:?}").contains("Length"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();

    use mb2c_model::Ensemble as E;
    use mb2c_model::FrameError as F;
    assert!(matches!(E::from_bytes(&bytes[..10]), Err(ModelFileError::Frame(F::TooShort { len: 10 }))));
    assert!(matches!(E::from_bytes(&bytes[..bytes.len() - 1]), Err(ModelFileError::Frame(F::Length { .. }))));
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x10;
    assert!(matches!(E::from_bytes(&flipped), Err(ModelFileError::Frame(F::Checksum { .. }))));
    let mut foreign = bytes.clone();
    foreign[0] = b'X';
    assert!(matches!(E::from_bytes(&foreign), Err(ModelFileError::Frame(F::BadMagic { .. }))));
    let mut future = bytes.clone();
    future[8] = 99;
    assert!(matches!(E::from_bytes(&future), Err(ModelFileError::Frame(F::UnsupportedVersion { found: 99, .. }))));
    // Framed bodies: a valid header (length and checksum) in front of a crafted payload.
    let framed = |body: &[u8]| mb2c_model::frame(mb2c_model::file::MAGIC, mb2c_model::FORMAT_VERSION, body);
    // A payload that decodes but lies about its shapes is refused before any prediction.
    let mut payload: mb2c_model::ModelPayload = mb2c_codec::decode(&bytes[28..]).unwrap();
    payload.members[1].pop();
    let lying = framed(&mb2c_codec::encode(&payload).unwrap());
    let err = E::from_bytes(&lying).unwrap_err();
    assert!(err.to_string().contains("member 1 has"), "{err}");
    let mut payload: mb2c_model::ModelPayload = mb2c_codec::decode(&bytes[28..]).unwrap();
    payload.shape.hidden = vec![usize::MAX / 2, 3];
    let huge = framed(&mb2c_codec::encode(&payload).unwrap());
    assert!(matches!(E::from_bytes(&huge), Err(ModelFileError::Inconsistent(_))));
    // Garbage after a valid header: decode error, not a panic.
    let garbage = framed(&[0xffu8; 64]);
    assert!(matches!(E::from_bytes(&garbage), Err(ModelFileError::Decode(_))));

    // Another building: a clear layout error.
    let other = VariableNames::for_zones(&["Z1".to_string(), "Z9".to_string()]);
    let err = E::from_bytes_for(&bytes, &other).unwrap_err();
    assert!(
        err.to_string().contains("state variable 5 is `Z2/air_temperature_c` in the model but `Z9/air_temperature_c`"),
        "{err}"
    );
    let three = VariableNames::for_zones(&["Z1".to_string(), "Z2".to_string(), "Z3".to_string()]);
    assert!(
        E::from_bytes_for(&bytes, &three).unwrap_err().to_string().contains("10 state variables, the building has 15")
    );
    let _ = model.predict_members(s, a, e).unwrap();
}

#[test]
fn single_network_mode_and_bad_configs() {
    let data = synthetic(300, 7);
    let config = TrainConfig { hidden: vec![32], batch_size: 64, epochs: 2, ..TrainConfig::single_network() };
    let model = train(&data, &config, &|_| {}).unwrap();
    assert_eq!(
        (model.member_count(), model.mode(), model.member_weights()),
        (1, EnsembleMode::SingleNetwork, &[1.0f32][..])
    );
    let bad = TrainConfig { members: 2, ..config.clone() };
    assert!(matches!(train(&data, &bad, &|_| {}), Err(TrainError::Config { field: "members", .. })));
    let bad = TrainConfig { validation_fraction: 1.0, ..config.clone() };
    assert!(train(&data, &bad, &|_| {}).unwrap_err().to_string().contains("validation_fraction"));
    let empty = Dataset::new(data.names().clone());
    assert!(matches!(train(&empty, &config, &|_| {}), Err(TrainError::Dataset(_))));
}

#[test]
fn early_stopping_stops_and_keeps_the_best_epoch() {
    let data = synthetic(600, 8);
    let config = TrainConfig {
        early_stopping: Some(mb2c_model::EarlyStopping { patience: 2, min_relative_improvement: 0.5 }),
        ..small_config(1, 40)
    };
    let reports = Mutex::new(Vec::new());
    let model = train(&data, &config, &|p| reports.lock().unwrap().push(*p)).unwrap();
    let reports = reports.into_inner().unwrap();
    assert!(reports.len() < 40, "a 50 % improvement per epoch cannot last 40 epochs");
    assert!(reports.last().unwrap().stopped_early);
    let best = reports.iter().map(|r| r.validation_loss.unwrap()).fold(f64::MAX, f64::min);
    let kept = model.info().metrics.as_ref().unwrap().members[0].validation_loss;
    assert!((kept - best).abs() <= 1e-6 * best, "kept {kept}, best {best}");
}

/// One run of the synthetic system: each row's next state is the following row's state.
fn trajectory(rows: usize, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = Dataset::new(VariableNames::for_zones(&zone_names()));
    let mut s = random_state(&mut rng);
    for i in 0..rows {
        let (a, e) = (random_action(&mut rng), random_environment(&mut rng));
        let next = step(&s, &a, &e);
        data.push(i as u64, 900 * i as u64, &s, &a, &e, &next).unwrap();
        s = next;
    }
    data
}

/// The multi-step loss and the bootstrap are deterministic (thread count included), recorded in
/// the model file, and a file of the previous format (without them) is refused by name.
#[test]
fn rollout_loss_and_bootstrap_are_deterministic_and_kept_in_the_file() {
    let data = trajectory(800, 8);
    let config = TrainConfig { rollout_steps: 3, bootstrap: true, ..small_config(2, 3) };
    let a = train(&data, &config, &|_| {}).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let b = pool.install(|| train(&data, &config, &|_| {}).unwrap());
    let bytes = a.to_bytes().unwrap();
    assert!(bytes == b.to_bytes().unwrap(), "retraining with the rollout loss changed the model file");
    for other in
        [TrainConfig { rollout_steps: 1, ..config.clone() }, TrainConfig { bootstrap: false, ..config.clone() }]
    {
        assert!(
            train(&data, &other, &|_| {}).unwrap().to_bytes().unwrap() != bytes,
            "{other:?} trained the same model"
        );
    }
    let loaded = mb2c_model::Ensemble::from_bytes(&bytes).unwrap();
    assert_eq!((loaded.info().config.rollout_steps, loaded.info().config.bootstrap), (3, true));
    let mut old = bytes.clone();
    old[8..12].copy_from_slice(&2u32.to_le_bytes());
    let err = mb2c_model::Ensemble::from_bytes(&old).unwrap_err();
    assert!(err.to_string().contains("format version 2 is not supported (this build reads version 3)"), "{err}");
    // From a file the message names it once and says the cause once: it is not also the error's
    // `source()`, which a report of the chain would print again.
    let path = std::env::temp_dir().join(format!("mb2c-old-format-{}.enn", std::process::id()));
    std::fs::write(&path, &old).unwrap();
    let err = mb2c_model::Ensemble::load(&path).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    let text = err.to_string();
    assert!(text.starts_with(&path.display().to_string()) && text.matches("format version 2").count() == 1, "{text}");
    assert!(std::error::Error::source(&err).is_none(), "{err:?}");
    let bad = TrainConfig { rollout_steps: 0, ..config };
    assert!(train(&data, &bad, &|_| {}).unwrap_err().to_string().contains("rollout_steps"));
}

/// `min_steps` lengthens training on few rows to that many Adam steps, leaves it alone where the
/// epochs already give more, records the epochs trained, and is deterministic.
#[test]
fn min_steps_trains_small_data_longer_and_the_file_records_the_epochs() {
    let data = trajectory(800, 8);
    // 800 rows, 80 % = 640 training rows in batches of 128: 5 steps per epoch.
    let base = TrainConfig { min_steps: 0, ..small_config(2, 3) };
    assert_eq!((base.epochs_for(640), base.epochs_for(1)), (3, 3));
    let longer = TrainConfig { min_steps: 47, ..base.clone() };
    assert_eq!((longer.epochs_for(640), longer.epochs_for(641), longer.epochs_for(64_000)), (10, 8, 3));
    assert_eq!(longer.epochs_for(1), 47, "one row: one step per epoch");
    let epochs_seen = Mutex::new(std::collections::BTreeSet::new());
    let mut a = train(&data, &longer, &|p| {
        epochs_seen.lock().unwrap().insert((p.epoch, p.epochs));
    })
    .unwrap();
    assert_eq!(a.info().train_rows, 640);
    assert_eq!((a.info().config.epochs, a.info().config.min_steps), (10, 47));
    assert_eq!(epochs_seen.into_inner().unwrap().last(), Some(&(10, 10)), "progress counts the epochs trained");
    let again = train(&data, &longer, &|_| {}).unwrap();
    assert!(again.to_bytes().unwrap() == a.to_bytes().unwrap(), "the same settings trained another model");
    // Ten epochs from min_steps are ten epochs asked for: the same networks, only the setting differs.
    let mut b = train(&data, &TrainConfig { epochs: 10, ..base.clone() }, &|_| {}).unwrap();
    let s = a.state_dim();
    let (mut pa, mut pb) = (vec![0.0f32; s], vec![0.0f32; s]);
    for r in [0, 399, 799] {
        a.predict_into(data.state(r), data.action(r), data.environment(r), &mut pa).unwrap();
        b.predict_into(data.state(r), data.action(r), data.environment(r), &mut pb).unwrap();
        assert_eq!(pa, pb, "row {r}: min_steps trained differently from the same number of epochs");
    }
    let bad = TrainConfig { min_steps: mb2c_model::MAX_MIN_STEPS + 1, ..base };
    assert!(train(&data, &bad, &|_| {}).unwrap_err().to_string().contains("min_steps"));
}

/// A sample's rollout does not depend on how the batch is cut into parts (one per thread of a
/// 1-, 2- or 3-thread pool, of 1000 or of 999 samples): each row's products accumulate in the
/// same order whatever the number of rows beside it, so the split is free to follow the pool.
#[test]
fn a_samples_rollout_does_not_depend_on_the_split() {
    let mut model = mb2c_testkit::random_ensemble(5, &[200, 200], 5, 7);
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let (k, h) = (1000, 4);
    let state: Vec<f32> = (0..s).map(|i| 20.0 + (i % 5) as f32 * 0.1).collect();
    let environment: Vec<f32> = (0..h * e).map(|i| ((i * 7 % 11) as f32 - 5.0) / 3.0).collect();
    let actions: Vec<f32> = (0..k * h * a).map(|i| 18.0 + (i * 13 % 17) as f32 * 0.5).collect();
    let mut run = |threads: usize, samples: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut out = vec![0.0f32; samples * h * s];
        pool.install(|| model.rollout_into(&state, &environment, &actions[..samples * h * a], samples, h, &mut out))
            .unwrap();
        out
    };
    let one = run(1, k);
    for threads in [2, 3] {
        assert!(one == run(threads, k), "{threads} threads changed a rollout");
    }
    assert!(one[..999 * h * s] == run(2, 999)[..], "a batch of 999 changed a rollout");
}

/// The packed layers (AVX-512 or AVX2: the rollouts' default where the CPU has them) and `gemm` compute
/// the same rollouts up to rounding, the disagreement included; switching is free of side effects.
#[test]
fn packed_layers_and_gemm_roll_out_the_same_states() {
    let mut model = mb2c_testkit::random_ensemble(5, &[200, 200], 5, 11);
    assert_eq!(model.packed_layers(), mb2c_model::kernel::packed_layers_preferred());
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let (k, h) = (250, 6);
    let state: Vec<f32> = (0..s).map(|i| 20.0 + (i % 5) as f32 * 0.1).collect();
    let environment: Vec<f32> = (0..h * e).map(|i| ((i * 7 % 11) as f32 - 5.0) / 3.0).collect();
    let actions: Vec<f32> = (0..k * h * a).map(|i| 18.0 + (i * 13 % 17) as f32 * 0.5).collect();
    let mut run = |packed: bool| {
        model.set_packed_layers(packed);
        assert_eq!(model.packed_layers(), packed);
        let (mut out, mut d) = (vec![0.0f32; k * h * s], vec![0.0f32; k * h]);
        model.rollout_with_disagreement_into(&state, &environment, &actions, k, h, &mut out, &mut d).unwrap();
        (out, d)
    };
    let (gemm, gemm_d) = run(false);
    let (packed, packed_d) = run(true);
    for (i, (p, g)) in packed.iter().zip(&gemm).enumerate() {
        assert!((p - g).abs() <= 1e-4 * g.abs().max(1.0), "state value {i}: packed {p} vs gemm {g}");
    }
    for (i, (p, g)) in packed_d.iter().zip(&gemm_d).enumerate() {
        assert!((p - g).abs() <= 1e-3 * g.abs().max(1e-3), "disagreement {i}: packed {p} vs gemm {g}");
    }
    assert!(gemm_d.iter().any(|&d| d > 0.0), "random members disagree");
    // Back to gemm: the same bits as before.
    assert!(run(false).0 == gemm);
}

/// Buffers prepared for K samples fit every smaller batch too (fewer, larger shares included), so
/// the planners' iterations of K / 5 and the last short batches never allocate them again.
#[test]
fn buffers_prepared_for_k_fit_every_smaller_batch() {
    let mut model = mb2c_testkit::random_ensemble(2, &[16], 2, 3);
    for pool_threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(pool_threads).build().unwrap();
        pool.install(|| {
            for max in [1, 63, 200, 1000, 2500] {
                model.prepare_rollouts(max);
                let (shares, each) = model.rollout_buffers();
                for k in 1..=max {
                    let parts = model.rollout_parts(k);
                    assert!(
                        parts <= shares && k.div_ceil(parts) < each,
                        "{pool_threads} threads, prepared for {max}: {k} samples need {parts} shares of {}, have {shares} of {each}",
                        k.div_ceil(parts) + 1
                    );
                }
            }
        });
    }
}
