//! Training the ensemble: Adam on the paper's ½‖Δs − f(s, a, e)‖² in normalised units, members in
//! parallel (one per core at a time), bit-identical results for the same data and seed.
//!
//! Determinism: every member's initialisation and minibatch order come from its own ChaCha8
//! stream of the seed, a member is trained on one thread from start to end with single-threaded
//! matrix products and fixed-order reductions, and nothing is shared between members while they
//! train, so thread timing cannot change a single bit.

use crate::dataset::{Dataset, DatasetError, Normalisation, split_rows};
use crate::ensemble::Ensemble;
use crate::info::{MemberMetrics, TrainConfig, TrainError, TrainingInfo, ValidationMetrics, VariableErrors};
use crate::mlp::{Adam, Mlp, MlpShape, Workspace};
use crate::rollout_loss::{RolloutLoss, Sequences};
use crate::{BOOTSTRAP_STREAM, INIT_STREAM, SHUFFLE_STREAM};
use rand::Rng;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Reported after every epoch of every member (from the thread training it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainProgress {
    pub member: usize,
    /// 1-based.
    pub epoch: usize,
    pub epochs: usize,
    /// Mean of the epoch's minibatch losses (normalised units, ½‖·‖² per row).
    pub train_loss: f64,
    pub validation_loss: Option<f64>,
    /// True on the last report of a member stopped early.
    pub stopped_early: bool,
}

/// The normalised training and validation matrices, built once and shared by all members.
struct Prepared {
    /// Dataset index of each training row (the rows of `train_x`).
    train_rows: Vec<usize>,
    /// Every dataset row normalised, for the multi-step loss (only when it is used).
    sequences: Option<Sequences>,
    input_width: usize,
    output_width: usize,
    train_x: Vec<f32>,
    train_y: Vec<f32>,
    val_x: Vec<f32>,
    val_y: Vec<f32>,
}

impl Prepared {
    fn new(data: &Dataset, norm: &Normalisation, train: &[usize], val: &[usize], rollout_steps: usize) -> Self {
        let input_width = data.names().input_dim();
        let output_width = data.names().state_dim();
        let matrix = |rows: &[usize]| {
            let mut x = vec![0.0f32; rows.len() * input_width];
            let mut y = vec![0.0f32; rows.len() * output_width];
            for ((&r, xr), yr) in rows.iter().zip(x.chunks_exact_mut(input_width)).zip(y.chunks_exact_mut(output_width))
            {
                data.write_input(r, norm, xr);
                data.write_target(r, norm, yr);
            }
            (x, y)
        };
        let (train_x, train_y) = matrix(train);
        let (val_x, val_y) = matrix(val);
        let sequences = (rollout_steps > 1).then(|| Sequences::new(data, norm, train));
        Self { train_rows: train.to_vec(), sequences, input_width, output_width, train_x, train_y, val_x, val_y }
    }
    fn train_rows(&self) -> usize {
        self.train_y.len() / self.output_width
    }
    fn val_rows(&self) -> usize {
        self.val_y.len() / self.output_width
    }
}

struct TrainedMember {
    mlp: Mlp,
    epochs_trained: usize,
    train_loss: f64,
}

/// Trains an ensemble on `data` (80/20 split by default). `progress` is called from the worker
/// threads after every epoch of every member.
pub fn train(
    data: &Dataset,
    config: &TrainConfig,
    progress: &(dyn Fn(&TrainProgress) + Sync),
) -> Result<Ensemble, TrainError> {
    config.validate()?;
    let rows = data.len();
    let needed = if config.validation_fraction > 0.0 { 2 } else { 1 };
    if rows < needed {
        return Err(
            DatasetError::TooSmall { rows, needed, why: "one training row, and one validation row if asked" }.into()
        );
    }
    let (train_rows, val_rows) = split_rows(rows, config.validation_fraction, config.seed);
    // From here on the epochs are the ones trained (and recorded in the file).
    let config = &TrainConfig { epochs: config.epochs_for(train_rows.len()), ..config.clone() };
    let norm = Normalisation::from_rows(data, &train_rows);
    let prepared = Prepared::new(data, &norm, &train_rows, &val_rows, config.rollout_steps);
    let names = data.names().clone();
    let shape = MlpShape::new(names.input_dim(), config.hidden.clone(), names.state_dim());
    tracing::info!(
        members = config.members,
        train_rows = train_rows.len(),
        validation_rows = val_rows.len(),
        epochs = config.epochs,
        min_steps = config.min_steps,
        rollout_steps = config.rollout_steps,
        bootstrap = config.bootstrap,
        "training the ensemble"
    );
    // One member per task; rayon runs as many at once as it has threads (one per core), and
    // `collect` keeps member order.
    let members: Vec<TrainedMember> = (0..config.members)
        .into_par_iter()
        .map(|member| train_member(member, &shape, &prepared, config, progress))
        .collect::<Result<_, _>>()?;
    let metrics =
        (prepared.val_rows() > 0).then(|| validation_metrics(&members, &shape, &prepared, &norm, &names, config));
    let info = TrainingInfo {
        config: config.clone(),
        data_range: data.range(),
        train_rows: train_rows.len() as u64,
        validation_rows: val_rows.len() as u64,
        metrics,
    };
    let mlps = members.into_iter().map(|m| m.mlp).collect();
    Ensemble::new(names, shape, norm, mlps, config.mode, info).map_err(TrainError::Assemble)
}

fn train_member(
    member: usize,
    shape: &MlpShape,
    data: &Prepared,
    config: &TrainConfig,
    progress: &(dyn Fn(&TrainProgress) + Sync),
) -> Result<TrainedMember, TrainError> {
    let mut init_rng = ChaCha8Rng::seed_from_u64(config.seed);
    init_rng.set_stream(INIT_STREAM + member as u64);
    let mut shuffle_rng = ChaCha8Rng::seed_from_u64(config.seed);
    shuffle_rng.set_stream(SHUFFLE_STREAM + member as u64);
    let mut mlp = Mlp::xavier(shape.clone(), &mut init_rng);
    let mut adam = Adam::new(config.adam, shape.parameter_count());
    let n = data.train_rows();
    let batch = config.batch_size.min(n);
    let mut ws = Workspace::for_training(shape, batch);
    let (iw, ow) = (data.input_width, data.output_width);
    let mut batch_x = vec![0.0f32; batch * iw];
    let mut batch_y = vec![0.0f32; batch * ow];
    // Indices into the training rows: all of them, or the member's bootstrap resample.
    let mut order: Vec<usize> = if config.bootstrap {
        let mut bootstrap_rng = ChaCha8Rng::seed_from_u64(config.seed);
        bootstrap_rng.set_stream(BOOTSTRAP_STREAM + member as u64);
        (0..n).map(|_| bootstrap_rng.random_range(0..n)).collect()
    } else {
        (0..n).collect()
    };
    let mut rollout =
        data.sequences.as_ref().map(|_| (RolloutLoss::new(shape, config.rollout_steps, batch), vec![0usize; batch]));
    let mut best: Option<(f64, Vec<f32>)> = None;
    let mut since_best = 0;
    let mut train_loss = f64::NAN;
    let mut epochs_trained = 0;
    for epoch in 1..=config.epochs {
        order.shuffle(&mut shuffle_rng);
        let mut loss_sum = 0.0f64;
        let mut rows_seen = 0usize;
        for chunk in order.chunks(batch) {
            let b = chunk.len();
            let loss = match (&mut rollout, &data.sequences) {
                (Some((rollout, starts)), Some(sequences)) => {
                    for (s, &k) in starts.iter_mut().zip(chunk) {
                        *s = data.train_rows[k];
                    }
                    let loss = rollout.loss_and_gradient(&mlp, sequences, &starts[..b]);
                    adam.step(mlp.parameters_mut(), rollout.gradient());
                    loss
                }
                _ => {
                    for (k, &r) in chunk.iter().enumerate() {
                        batch_x[k * iw..(k + 1) * iw].copy_from_slice(&data.train_x[r * iw..(r + 1) * iw]);
                        batch_y[k * ow..(k + 1) * ow].copy_from_slice(&data.train_y[r * ow..(r + 1) * ow]);
                    }
                    let loss = mlp.forward_backward(&batch_x, &batch_y, b, &mut ws);
                    adam.step(mlp.parameters_mut(), ws.gradient());
                    loss
                }
            };
            loss_sum += loss * b as f64;
            rows_seen += b;
        }
        train_loss = loss_sum / rows_seen as f64;
        epochs_trained = epoch;
        if !train_loss.is_finite() {
            return Err(TrainError::Diverged { member, epoch, loss: train_loss });
        }
        let validation_loss = (data.val_rows() > 0).then(|| loss_on(&mlp, &data.val_x, &data.val_y, iw, ow, &mut ws));
        let mut stop = false;
        if let (Some(es), Some(v)) = (config.early_stopping, validation_loss) {
            // The best weights are kept at any improvement; only a significant one resets patience.
            let best_loss = best.as_ref().map_or(f64::INFINITY, |(b, _)| *b);
            if v < best_loss * (1.0 - es.min_relative_improvement) {
                since_best = 0;
            } else {
                since_best += 1;
                stop = since_best >= es.patience;
            }
            if v < best_loss {
                match &mut best {
                    Some((b, params)) => {
                        *b = v;
                        params.copy_from_slice(mlp.parameters());
                    }
                    None => best = Some((v, mlp.parameters().to_vec())),
                }
            }
        }
        progress(&TrainProgress {
            member,
            epoch,
            epochs: config.epochs,
            train_loss,
            validation_loss,
            stopped_early: stop,
        });
        if stop {
            break;
        }
    }
    if let Some((_, params)) = best {
        mlp.parameters_mut().copy_from_slice(&params);
    }
    Ok(TrainedMember { mlp, epochs_trained, train_loss })
}

/// ½‖y − f(x)‖² per row, averaged (f64, row order).
fn loss_on(mlp: &Mlp, x: &[f32], y: &[f32], iw: usize, ow: usize, ws: &mut Workspace) -> f64 {
    let rows = y.len() / ow;
    let mut sum = 0.0f64;
    let mut start = 0;
    while start < rows {
        let b = ws.max_batch().min(rows - start);
        let f = mlp.forward(&x[start * iw..(start + b) * iw], b, ws);
        for (&p, &t) in f.iter().zip(&y[start * ow..(start + b) * ow]) {
            let e = (p - t) as f64;
            sum += 0.5 * e * e;
        }
        start += b;
    }
    sum / rows.max(1) as f64
}

fn validation_metrics(
    members: &[TrainedMember],
    shape: &MlpShape,
    data: &Prepared,
    norm: &Normalisation,
    names: &crate::VariableNames,
    config: &TrainConfig,
) -> ValidationMetrics {
    let (iw, ow) = (data.input_width, data.output_width);
    let rows = data.val_rows();
    let mut ws = Workspace::for_inference(shape, config.batch_size.min(rows).max(1));
    // Every member's normalised predictions of the validation rows, row-major.
    let predictions: Vec<Vec<f32>> = members
        .iter()
        .map(|m| {
            let mut p = vec![0.0f32; rows * ow];
            let mut start = 0;
            while start < rows {
                let b = ws.max_batch().min(rows - start);
                let f = m.mlp.forward(&data.val_x[start * iw..(start + b) * iw], b, &mut ws);
                p[start * ow..(start + b) * ow].copy_from_slice(f);
                start += b;
            }
            p
        })
        .collect();
    let errors = |pred: &dyn Fn(usize) -> f64| {
        let mut normalised = vec![0.0f64; ow];
        for (i, t) in data.val_y.iter().enumerate() {
            let e = pred(i) - *t as f64;
            normalised[i % ow] += e * e;
        }
        let normalised_mse: Vec<f64> = normalised.iter().map(|s| s / rows as f64).collect();
        let mse = normalised_mse.iter().zip(&norm.delta_std).map(|(m, &sd)| m * (sd as f64).powi(2)).collect();
        VariableErrors { normalised_mse, mse }
    };
    let loss = |e: &VariableErrors| 0.5 * e.normalised_mse.iter().sum::<f64>();
    let member_metrics = members
        .iter()
        .zip(&predictions)
        .map(|(m, p)| {
            let errors = errors(&|i| p[i] as f64);
            MemberMetrics {
                epochs_trained: m.epochs_trained,
                train_loss: m.train_loss,
                validation_loss: loss(&errors),
                errors,
            }
        })
        .collect();
    let count = members.len() as f64;
    let ensemble = errors(&|i| predictions.iter().map(|p| p[i] as f64).sum::<f64>() / count);
    ValidationMetrics {
        rows: rows as u64,
        state_names: names.state.clone(),
        members: member_metrics,
        ensemble_loss: loss(&ensemble),
        ensemble,
    }
}
