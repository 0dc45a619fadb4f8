//! `mb2c train`: the ensemble from recordings, offline. The newest `--validation-days` are held
//! out (never trained on) and evaluated one step and 20 steps ahead; the rest is trained on with
//! the scenario's `[model]` settings (the paper's by default), overridable on the command line.

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use mb2c_scenario::Scenario;
use mb2c_trainer::offline::{OfflineConfig, format_report, train_offline};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// A recording to train on (repeat for several; they must be of the same building).
    #[arg(long = "from", required = true)]
    pub from: Vec<PathBuf>,
    /// The model file to write (e.g. `models/chicago.enn`).
    #[arg(long)]
    pub out: PathBuf,
    /// Scenario whose `[model]` section gives the defaults (the main job's without one).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Ensemble members M (1 = the single-network baseline).
    #[arg(long)]
    pub members: Option<usize>,
    /// Hidden layer widths, comma-separated (e.g. `200,200`).
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    #[arg(long)]
    pub epochs: Option<usize>,
    /// At least this many Adam steps per member: on few rows the epochs grow to give them
    /// (0 = exactly `--epochs`, the paper's).
    #[arg(long)]
    pub min_steps: Option<usize>,
    /// Minibatch size.
    #[arg(long)]
    pub batch: Option<usize>,
    /// Adam learning rate.
    #[arg(long)]
    pub lr: Option<f64>,
    /// Training seed (initialisations, minibatch order, validation split); default: the scenario's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Steps of the multi-step (rollout) training loss (1 = the paper's one-step loss).
    #[arg(long)]
    pub rollout_steps: Option<usize>,
    /// Each member trains on its own bootstrap resample of the training rows.
    #[arg(long)]
    pub bootstrap: Option<bool>,
    /// Newest days of the data held out for the rollout evaluation.
    #[arg(long, default_value_t = 2)]
    pub validation_days: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `mb2c train`; returns the exit code.
pub fn run(args: TrainArgs) -> anyhow::Result<i32> {
    let mut scenario = match &args.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => Scenario::default(),
    };
    if let Some(m) = args.members {
        scenario.model.members = m;
    }
    if let Some(h) = &args.hidden {
        scenario.model.hidden = h.clone();
    }
    if let Some(e) = args.epochs {
        scenario.model.epochs = e;
    }
    if let Some(m) = args.min_steps {
        scenario.model.min_steps = m;
    }
    if let Some(b) = args.batch {
        scenario.model.batch_size = b;
    }
    if let Some(lr) = args.lr {
        scenario.model.learning_rate = lr;
    }
    if let Some(s) = args.seed {
        scenario.seed = s;
    }
    if let Some(l) = args.rollout_steps {
        scenario.model.rollout_steps = l;
    }
    if let Some(b) = args.bootstrap {
        scenario.model.bootstrap = b;
    }
    // Overrides go through the same validation as a scenario file.
    let scenario = Scenario::from_toml(&scenario.to_toml(), "the command line")?;
    let mut config = OfflineConfig::from_model_section(&scenario.model, scenario.seed);
    config.validation_days = args.validation_days;

    train_model(&args.from, &config, &args.out, args.quiet)?;
    Ok(0)
}

/// Trains on `from` with `config`, prints what it read and the held-out accuracy, and writes the
/// model to `out`; shared by `mb2c train` and `mb2c run`'s collect-train-control job.
pub fn train_model(from: &[PathBuf], config: &OfflineConfig, out: &Path, quiet: bool) -> anyhow::Result<()> {
    let data = mb2c_trainer::from_recordings(from)?;
    for file in &data.files {
        println!("{}: {} observations, runs {}", file.path.display(), file.observations, file.run_ids.join(", "));
    }
    println!(
        "building {} ({} zones): {} transitions in {} contiguous stretches; skipped: {}",
        data.building.building,
        data.building.zones.len(),
        data.transitions.len(),
        data.transitions.segments.len(),
        data.skipped
    );

    let total = (config.train.members * config.train.epochs) as u64;
    let progress = if quiet { ProgressBar::hidden() } else { ProgressBar::new(total) };
    progress.set_style(
        ProgressStyle::with_template("training [{bar:40}] {pos}/{len} member-epochs ({elapsed}, eta {eta}) {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let started = std::time::Instant::now();
    let members = config.train.members as u64;
    let outcome = train_offline(&data, config, &|p| {
        // `min_steps` may lengthen training: the reports carry the epochs actually trained.
        progress.set_length(members * p.epochs as u64);
        progress.inc(1);
        if let Some(v) = p.validation_loss {
            progress.set_message(format!("member {} epoch {}: validation loss {v:.4}", p.member, p.epoch));
        }
    })?;
    progress.finish_and_clear();
    println!(
        "trained M = {}, hidden {:?}, {} epochs on {} rows in {:.1} s ({:?})",
        config.train.members,
        config.train.hidden,
        outcome.ensemble.info().config.epochs,
        outcome.train_rows,
        started.elapsed().as_secs_f64(),
        outcome.ensemble.mode()
    );
    print!("{}", format_report(&outcome));

    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    outcome.ensemble.save(out)?;
    let size = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    println!("wrote {} ({size} bytes)", out.display());
    Ok(())
}
