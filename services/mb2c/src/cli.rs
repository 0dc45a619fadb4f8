//! The `mb2c` command line.

use clap::{Parser, Subcommand};
use mb2c_scenario::{ControllerKind, Scenario, ServiceArgs};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "mb2c",
    version,
    about = "Model-based multi-zone building control (MB2C): run, record, replay, retrain"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario: start the services, control the building, print the KPIs, leave a recording.
    Run(RunArgs),
    /// Start one service on its own (the launcher uses this; so can a deployment).
    Service {
        #[arg(value_enum)]
        name: ServiceName,
        #[command(flatten)]
        args: ServiceArgs,
        /// Recorder only: the MCAP file to write.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Publish a recording's messages back onto the bus (open-loop replay).
    Replay {
        file: PathBuf,
        /// Domain to publish into (the one the listening services use).
        #[arg(long)]
        domain: String,
        /// Only these topics (comma-separated), e.g. `building,obs,forecast,episode` to let a new
        /// planner act on recorded observations.
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// Pace relative to the recording (2 = twice as fast); as fast as possible if absent.
        #[arg(long)]
        speed: Option<f64>,
        /// Seconds the publishers stay after the last message while subscribers remain (they
        /// read from the publishers' memory); the replay ends sooner once they have all gone.
        #[arg(long, default_value_t = 30.0)]
        linger_s: f64,
    },
    /// Train the ensemble dynamics model offline from recordings.
    Train(crate::train::TrainArgs),
    /// The paper's comparison: every configuration over the same months, KPIs side by side.
    Compare(CompareArgs),
    /// Energy against comfort: rule-based over setpoints and optimal start, the model-based
    /// controllers over a comfort knob; tables, SVG plots and MB2C's saving at equal comfort.
    Frontier(FrontierArgs),
    /// One self-contained HTML report with plots from recordings (a run and its baseline, a comparison's runs).
    Report {
        /// Recordings of the runs (the first is shown in detail).
        #[arg(required = true)]
        recordings: Vec<PathBuf>,
        /// The run the others are compared with (one of the recordings, or another file).
        #[arg(long)]
        baseline: Option<PathBuf>,
        /// Names of the runs in legends and tables, in order (default: each run's planner).
        #[arg(long, value_delimiter = ',')]
        labels: Vec<String>,
        /// The HTML file to write (default: the first recording with `.html`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Learning curves: evaluation reward against environment steps of data, PPO and the
    /// model-based controllers, with parity and convergence points (table + SVG plots).
    LearningCurve(LearningCurveArgs),
    /// Shadow evaluation: replay a recording into a candidate model (and planner) beside the model
    /// that was in use; the recorded actions stay what drove the building.
    Shadow(ShadowArgs),
    /// Inspect, repair and export recordings.
    Recordings {
        #[command(subcommand)]
        command: RecordingsCommand,
    },
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ServiceName {
    Simulator,
    Planner,
    /// The ensemble predictor: serves the planner's rollouts and weights the members.
    Predictor,
    Recorder,
    /// The in-situ trainer: retrains on the live stream and publishes accepted models.
    Trainer,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// Scenario file (TOML). Without one: MB2C on the embedded building, Chicago, January 1991
    /// (two months of exploration data collected and trained on first, then MPPI, then the
    /// rule-based baseline of the same month).
    scenario: Option<PathBuf>,
    /// Override the controller.
    #[arg(long, value_enum)]
    controller: Option<ControllerArg>,
    /// Override the weather (built-in `chicago` / `fresno`, or an EPW path).
    #[arg(long)]
    weather: Option<String>,
    /// Override the first day (MM-DD).
    #[arg(long)]
    start: Option<String>,
    /// Override the number of days.
    #[arg(long)]
    days: Option<u32>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Where to write the recording.
    #[arg(long)]
    out: Option<PathBuf>,
    /// A trained model file for the model-based controllers (skips collecting and training).
    #[arg(long, conflicts_with = "train_from")]
    model: Option<PathBuf>,
    /// Recordings to train the model on first (repeatable), instead of collecting new data.
    #[arg(long = "train-from")]
    train_from: Vec<PathBuf>,
    /// Skip the rule-based baseline run.
    #[arg(long)]
    no_baseline: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, clap::Args)]
struct CompareArgs {
    /// Base scenario (TOML) whose settings every configuration shares; the defaults without one.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Sites (built-in weather names or EPW paths), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "chicago,fresno")]
    weather: Vec<String>,
    /// Months (1–12), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,7")]
    months: Vec<u32>,
    /// Configurations, comma-separated (the paper's six by default; `mb-enn-mppi-band` is extra).
    #[arg(long, value_enum, value_delimiter = ',')]
    configs: Vec<crate::compare::Config>,
    /// Days per run instead of the whole month.
    #[arg(long)]
    days: Option<u32>,
    /// Markdown file to write the tables to (also printed).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, clap::Args)]
struct FrontierArgs {
    /// Base scenario (TOML) every run shares (e.g. simulator.backend = "energyplus"); the defaults without one.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Sites (built-in weather names or EPW paths), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "chicago,fresno")]
    weather: Vec<String>,
    /// Months (1–12), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,7")]
    months: Vec<u32>,
    /// Days per run instead of the whole month.
    #[arg(long)]
    days: Option<u32>,
    /// Families, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "rule-based,mb-enn-mppi,mb-dnn-rs,gt-mppi")]
    families: Vec<crate::compare::Config>,
    /// Rule-based: offsets (K) added to the occupied heating setpoint. The defaults reach the
    /// setpoint bounds (heating 22.2 °C, cooling 26.7 °C) so that no frontier ends at the grid's edge.
    #[arg(long, value_delimiter = ',', default_value = "-1.1,-0.5,0,0.5,1.1", allow_hyphen_values = true)]
    heating_offsets: Vec<f64>,
    /// Rule-based: offsets (K) added to the occupied cooling setpoint.
    #[arg(long, value_delimiter = ',', default_value = "-0.6,0,0.5,1,1.5,2,2.5,3,3.4", allow_hyphen_values = true)]
    cooling_offsets: Vec<f64>,
    /// Rule-based: optimal-start leads (minutes).
    #[arg(long, value_delimiter = ',', default_value = "0,30,60,120,180,240")]
    leads: Vec<u32>,
    /// The model-based families' comfort knob: `rho:V,…` (ρ while occupied), `band:V,…`, or
    /// `penalty:V,…` (the ensemble-disagreement penalty at the base scenario's objective);
    /// repeat the option for several (`--knob rho:2,4,8 --knob penalty:0`).
    #[arg(long, default_value = "rho:2,4,8")]
    knob: Vec<String>,
    /// Runs, recordings, training data and models, kept between sweeps (the cache).
    #[arg(long, default_value = "frontier")]
    work: PathBuf,
    /// Where the tables and plots go (default: <work>/report).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Runs at once (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run nothing: write the tables and plots of what the cache holds (e.g. while another
    /// process is still running the sweep).
    #[arg(long)]
    cached_only: bool,
}

#[derive(Debug, clap::Args)]
struct ShadowArgs {
    /// The recording of the run to shadow.
    recording: PathBuf,
    /// The candidate model file (`.enn`).
    #[arg(long)]
    model: PathBuf,
    /// The model file the run started with (default: the run scenario's `model.path`); the
    /// recording's `model` topic supplies the models it changed to.
    #[arg(long)]
    in_use: Option<PathBuf>,
    /// Also shadow this planner (with the run's settings) and compare its actions with the recorded ones.
    #[arg(long, value_enum)]
    controller: Option<ControllerArg>,
    /// Only this simulated day (0 = the first); the whole recording if absent.
    #[arg(long)]
    day: Option<u64>,
    /// Steps of the open-loop prediction.
    #[arg(long, default_value_t = 20)]
    horizon: usize,
    /// Shadow the candidate with the predictor's bias correction (`model.bias_half_life_days`),
    /// residuals counting half after this many days; the model in use keeps the run's setting.
    #[arg(long)]
    bias_half_life_days: Option<f64>,
    /// With `--bias-half-life-days`: the correction's `model.bias_prior_samples`.
    #[arg(long, default_value_t = 4.0)]
    bias_prior_samples: f64,
    /// The JSON file to write (default: `<recording stem>.shadow.json` beside the recording).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The HTML report to write: the recorded run's plots with the shadow's (default: the JSON
    /// file's path with `.html`).
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ControllerArg {
    RuleBased,
    Exploration,
    RandomShooting,
    Cem,
    Mppi,
    Ppo,
}

impl From<ControllerArg> for ControllerKind {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::RuleBased => ControllerKind::RuleBased,
            ControllerArg::Exploration => ControllerKind::Exploration,
            ControllerArg::RandomShooting => ControllerKind::RandomShooting,
            ControllerArg::Cem => ControllerKind::Cem,
            ControllerArg::Mppi => ControllerKind::Mppi,
            ControllerArg::Ppo => ControllerKind::Ppo,
        }
    }
}

#[derive(Debug, clap::Args)]
struct LearningCurveArgs {
    /// Base scenario (TOML); the defaults without one.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Sites (built-in weather names or EPW paths), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "fresno,chicago")]
    weather: Vec<String>,
    /// The evaluation month (1–12).
    #[arg(long, default_value_t = 1)]
    month: u32,
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ppo,mb-enn-mppi,mb-dnn-rs")]
    methods: Vec<crate::learning::Method>,
    /// Which policy collects the model-based methods' data.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "exploration,rule-based")]
    data: Vec<crate::learning::DataKind>,
    /// Days of collected data, in the order the cases run.
    #[arg(long, value_delimiter = ',', default_value = "7,14,30,60,120,182,365")]
    days: Vec<u32>,
    /// PPO's training budget in environment steps.
    #[arg(long, default_value_t = 1_000_000)]
    ppo_steps: u64,
    /// Evaluate PPO every this many steps.
    #[arg(long, default_value_t = 16_384)]
    ppo_eval_every: u64,
    #[command(flatten)]
    ppo: PpoArgs,
    /// Days before the month PPO trains in.
    #[arg(long, default_value_t = 60)]
    ppo_train_days: u32,
    /// Length of a PPO training episode in days.
    #[arg(long, default_value_t = 7)]
    ppo_episode_days: u32,
    /// Finished cases, models and collected data.
    #[arg(long, default_value = "learning-curve/cache")]
    cache: PathBuf,
    /// Where the table and the plots go.
    #[arg(long, default_value = "learning-curve")]
    out: PathBuf,
    #[arg(long)]
    quiet: bool,
    /// Run nothing: the table and plots of the cases already in the cache, the others listed as
    /// not run (to read a sweep while it is still going, or what a stopped one left).
    #[arg(long)]
    cached_only: bool,
}

/// PPO's hyper-parameters on the command line; every default is [`mb2c_ppo::PpoConfig`]'s
/// (Stable-Baselines3's unless the field says otherwise), so the flags only name what a run changes.
#[derive(Debug, clap::Args)]
struct PpoArgs {
    /// Environments stepped together.
    #[arg(long = "ppo-envs", default_value_t = mb2c_ppo::PpoConfig::default().n_envs)]
    n_envs: usize,
    /// Adam's step size (Stable-Baselines3: 3e-4).
    #[arg(long = "ppo-learning-rate", default_value_t = mb2c_ppo::PpoConfig::default().learning_rate)]
    learning_rate: f32,
    /// Steps per environment per rollout (Stable-Baselines3: 2048).
    #[arg(long = "ppo-n-steps", default_value_t = mb2c_ppo::PpoConfig::default().n_steps)]
    n_steps: usize,
    /// Discount (Stable-Baselines3: 0.99; tuned: 0.8, `docs/ppo.md`).
    #[arg(long = "ppo-gamma", default_value_t = mb2c_ppo::PpoConfig::default().gamma)]
    gamma: f64,
    /// GAE's λ (Stable-Baselines3: 0.95).
    #[arg(long = "ppo-gae-lambda", default_value_t = mb2c_ppo::PpoConfig::default().gae_lambda)]
    gae_lambda: f64,
    /// Minibatch size (Stable-Baselines3: 64).
    #[arg(long = "ppo-batch-size", default_value_t = mb2c_ppo::PpoConfig::default().batch_size)]
    batch_size: usize,
    /// Passes over each rollout (Stable-Baselines3: 10).
    #[arg(long = "ppo-epochs", default_value_t = mb2c_ppo::PpoConfig::default().n_epochs)]
    n_epochs: usize,
    /// Clipping ε of the probability ratio (Stable-Baselines3: 0.2).
    #[arg(long = "ppo-clip-range", default_value_t = mb2c_ppo::PpoConfig::default().clip_range)]
    clip_range: f32,
    /// Entropy bonus (Stable-Baselines3: 0).
    #[arg(long = "ppo-ent-coef", default_value_t = mb2c_ppo::PpoConfig::default().ent_coef)]
    ent_coef: f32,
    /// Initial log σ of every action dimension, in the policy's [−1, 1] units (Stable-Baselines3: 0).
    #[arg(long = "ppo-log-std-init", default_value_t = mb2c_ppo::PpoConfig::default().log_std_init, allow_negative_numbers = true)]
    log_std_init: f32,
}

impl PpoArgs {
    /// The configuration these flags name; `seed` is the scenario's, not a flag.
    fn config(&self, seed: u64) -> Result<mb2c_ppo::PpoConfig, String> {
        let config = mb2c_ppo::PpoConfig {
            n_envs: self.n_envs,
            learning_rate: self.learning_rate,
            n_steps: self.n_steps,
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            batch_size: self.batch_size,
            n_epochs: self.n_epochs,
            clip_range: self.clip_range,
            ent_coef: self.ent_coef,
            log_std_init: self.log_std_init,
            seed,
            ..mb2c_ppo::PpoConfig::default()
        };
        config.validate()?;
        Ok(config)
    }
}

#[derive(Debug, Subcommand)]
enum RecordingsCommand {
    /// Topics, message counts, period and metadata of a recording.
    Info { file: PathBuf },
    /// Read a possibly damaged or truncated recording, say what is intact, and write a repaired copy.
    Check {
        file: PathBuf,
        /// Where to write the repaired file (default: `<file stem>.recovered.mcap` beside it).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Export a recording: one CSV file per topic (pandas, a spreadsheet), and/or an MCAP file
    /// with JSON payloads on the simulated clock for Foxglove (layout: docs/foxglove/).
    #[command(group = clap::ArgGroup::new("format").required(true).multiple(true).args(["csv", "foxglove"]))]
    Export {
        file: PathBuf,
        /// Directory for the CSV files.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// MCAP file to write for Foxglove.
        #[arg(long)]
        foxglove: Option<PathBuf>,
    },
}

fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_env("MB2C_LOG").unwrap_or_else(|_| EnvFilter::new("info,iceoryx2=warn"));
    // Colours only on a terminal: logs captured to files or by the launcher stay plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    // A closed stderr (a killed launcher) drops log lines instead of panicking the service.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(crate::lifecycle::LogWriter)
        .log_internal_errors(false)
        .with_target(false)
        .with_ansi(ansi)
        .try_init();
}

/// Parses the command line, runs it, and returns the process exit code.
pub fn main() -> i32 {
    init_tracing();
    let cli = Cli::parse();
    // A service asked to stop has done its job by stopping cleanly (exit 0, what the launcher
    // expects); the commands a user runs say they were cut short.
    let is_service = matches!(cli.command, Command::Service { .. });
    let result = dispatch(cli);
    // Stopped by SIGINT/SIGTERM: say so, and exit as a shell expects (130, 143), whatever the
    // stage the signal cut short.
    if let Some(signal) = mb2c_bus::termination_signal().filter(|_| !is_service) {
        let what = if signal == libc::SIGINT { "SIGINT (Ctrl-C)" } else { "SIGTERM" };
        match &result {
            Err(e) => crate::lifecycle::print_err(&format!("cut short by {what}: {e:#}")),
            Ok(_) => crate::lifecycle::print_err(&format!("cut short by {what}")),
        }
        return mb2c_bus::signal_exit_code(signal);
    }
    match result {
        Ok(code) => code,
        Err(e) => {
            crate::lifecycle::print_err(&format!("error: {e:#}"));
            1
        }
    }
}

fn dispatch(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Run(args) => run(args),
        Command::Service { name, args, out } => {
            crate::lifecycle::follow_launcher();
            match name {
                ServiceName::Simulator => mb2c_simulator::shell::run(&args)?,
                ServiceName::Planner => mb2c_planner::shell::run(&args)?,
                ServiceName::Predictor => mb2c_predictor::shell::run(&args)?,
                ServiceName::Trainer => mb2c_trainer::shell::run(&args)?,
                ServiceName::Recorder => {
                    let out = out.ok_or_else(|| anyhow::anyhow!("the recorder needs --out FILE"))?;
                    mb2c_recorder::run(&args, &out)?
                }
            }
            Ok(0)
        }
        Command::Train(args) => crate::train::run(args),
        Command::Compare(args) => compare(args),
        Command::Frontier(args) => frontier(args),
        Command::LearningCurve(args) => learning_curve(args),
        Command::Shadow(args) => shadow(args),
        Command::Recordings { command } => recordings(command),
        Command::Report { recordings, baseline, labels, out } => crate::report::run(recordings, baseline, labels, out),
        Command::Replay { file, domain, topics, speed, linger_s } => {
            anyhow::ensure!(
                linger_s.is_finite() && linger_s >= 0.0,
                "--linger-s must be a number of seconds ≥ 0, not {linger_s}"
            );
            let linger = std::time::Duration::from_secs_f64(linger_s);
            let request = crate::replay::ReplayRequest { file: &file, domain: &domain, topics, speed, linger };
            let report = crate::replay::replay(&request)?;
            print!("{report}");
            Ok(0)
        }
    }
}

fn run(args: RunArgs) -> anyhow::Result<i32> {
    let mut scenario = match &args.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => Scenario::default(),
    };
    if let Some(c) = args.controller {
        scenario.controller.switch_kind(c.into());
    }
    if let Some(w) = args.weather {
        scenario.simulator.weather = w;
    }
    if let Some(s) = args.start {
        scenario.simulator.start = s;
    }
    if let Some(d) = args.days {
        scenario.simulator.days = d;
    }
    if let Some(s) = args.seed {
        scenario.seed = s;
    }
    if let Some(m) = args.model {
        scenario.model.path = Some(m);
    }
    if !args.train_from.is_empty() {
        scenario.model.path = None;
        scenario.model.training_data = args.train_from;
    }
    if args.no_baseline {
        scenario.run.baseline = false;
    }
    // Overrides go through the same validation as the file; the error names the option.
    let origin = match &args.scenario {
        Some(path) => format!("{} with the command line's options", path.display()),
        None => "the command line's options".to_string(),
    };
    let scenario = scenario.validated(&origin)?;
    let job = crate::job::run(&scenario, args.out, args.quiet)?;
    let mut runs = vec![(job.controlled.run_id.as_str(), &job.controlled.kpis)];
    if let Some(baseline) = &job.baseline {
        runs.push((baseline.run_id.as_str(), &baseline.kpis));
    }
    let names = &job.controlled.zone_names;
    let table = if names.len() == job.controlled.kpis.zones.len() {
        mb2c_control::kpi::format_table_named(&runs, names)
    } else {
        mb2c_control::kpi::format_table(&runs)
    };
    println!("{table}");
    if let Some(baseline) = &job.baseline {
        println!("{}", crate::job::compare(&job.controlled.kpis, &baseline.kpis));
    }
    if let Some(path) = &job.collected {
        println!("training data: {}", path.display());
    }
    if let Some(path) = &job.trained_model {
        println!("model: {}", path.display());
    }
    println!("recording: {}", job.controlled.recording.display());
    let mut recorded = vec![job.controlled.recording.clone()];
    if let Some(baseline) = &job.baseline {
        println!("baseline recording: {}", baseline.recording.display());
        recorded.push(baseline.recording.clone());
    }
    let baseline = job.baseline.as_ref().map(|_| 1);
    crate::report::write_after_run(&recorded, &[], baseline, &crate::report::path_beside(&job.controlled.recording));
    if let Some(why) = job.controlled.aborted {
        crate::lifecycle::print_err(&format!("the run was cut short: {why}"));
        return Ok(130);
    }
    Ok(0)
}

fn compare(args: CompareArgs) -> anyhow::Result<i32> {
    use crate::compare::{CompareRequest, Config, Finished, Sweep, failure_list, run, summary_table, zone_tables};
    let base = match &args.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => Scenario::default(),
    };
    let configs = if args.configs.is_empty() { Config::ALL.to_vec() } else { args.configs };
    let request =
        CompareRequest { base, sites: args.weather, months: args.months, days: args.days, configs, quiet: args.quiet };
    let tables = |sweep: &Sweep| {
        format!("{}{}{}", summary_table(&sweep.rows), zone_tables(&sweep.rows), failure_list(&sweep.failures))
    };
    if let Some(dir) = args.out.as_ref().and_then(|o| o.parent()).filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    // Every finished case is written at once: a sweep stopped (or crashed) later loses nothing.
    let mut write_error = None;
    let sweep = run(&request, |case, sweep| {
        match case {
            Finished::Row(row) => println!(
                "  {}: HVAC electricity {:.1} kWh, violation rate {:.2} %, reward {:.2}, {:.0} s",
                row.config.name(),
                row.kpis.hvac_electricity_kwh,
                100.0 * row.kpis.building.violation_rate,
                row.kpis.reward,
                row.wall_s
            ),
            Finished::Failed(f) => crate::lifecycle::print_err(&format!(
                "{} month {:02}, {} failed (going on with the others): {}",
                f.site, f.month, f.case, f.error
            )),
        }
        if let Some(out) = &args.out
            && let Err(e) = std::fs::write(out, tables(sweep))
        {
            write_error = Some(format!("cannot write {}: {e}", out.display()));
        }
    })?;
    println!("{}", tables(&sweep));
    if let Some(e) = write_error {
        anyhow::bail!(e);
    }
    if let Some(out) = &args.out {
        println!("wrote {}", out.display());
    }
    for (name, recordings, labels, baseline) in crate::compare::report_groups(&sweep.rows) {
        let out = match &args.out {
            Some(md) => {
                md.with_file_name(format!("{}-{name}.html", md.file_stem().unwrap_or_default().to_string_lossy()))
            }
            None => request.base.recording.dir.join(format!("{}-{name}.compare.html", request.base.name)),
        };
        crate::report::write_after_run(&recordings, &labels, baseline, &out);
    }
    if !sweep.failures.is_empty() {
        crate::lifecycle::print_err(&format!(
            "{} of {} case(s) failed (listed above; the finished rows are all in the tables)",
            sweep.failures.len(),
            sweep.failures.len() + sweep.rows.len()
        ));
        return Ok(1);
    }
    Ok(0)
}

fn frontier(args: FrontierArgs) -> anyhow::Result<i32> {
    let base = match &args.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => Scenario::default(),
    };
    let request = crate::frontier::FrontierRequest {
        base,
        sites: args.weather,
        months: args.months,
        days: args.days,
        families: args.families,
        heating_offsets: args.heating_offsets,
        cooling_offsets: args.cooling_offsets,
        leads_min: args.leads,
        knobs: args.knob.iter().map(|k| crate::frontier::Knob::parse_list(k)).collect::<Result<Vec<_>, _>>()?.concat(),
        out: args.out.unwrap_or_else(|| args.work.join("report")),
        work: args.work,
        jobs: args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)),
        cached_only: args.cached_only,
    };
    let result = crate::frontier::run(&request, &|line| println!("{line}"))?;
    let summary = crate::frontier::write_reports(&request, &result)?;
    println!("{summary}");
    println!("tables and plots in {}", request.out.display());
    Ok(if result.failures.is_empty() { 0 } else { 1 })
}

fn learning_curve(args: LearningCurveArgs) -> anyhow::Result<i32> {
    use crate::learning::{CurveRequest, run};
    let mut base = match &args.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => Scenario::default(),
    };
    base.recording.dir = args.cache.join("recordings");
    base.model.dir = args.cache.join("models");
    let config = args.ppo.config(base.seed_for("ppo")).map_err(|e| anyhow::anyhow!(e))?;
    let ppo = crate::ppo_train::PpoRun {
        config,
        steps: args.ppo_steps,
        evaluate_every: args.ppo_eval_every.max(1),
        train_days: args.ppo_train_days,
        episode_days: args.ppo_episode_days,
    };
    let request = CurveRequest {
        base,
        sites: args.weather,
        month: args.month,
        methods: args.methods,
        data: args.data,
        days: args.days,
        ppo,
        cache: args.cache,
        out: args.out,
        quiet: args.quiet,
        cached_only: args.cached_only,
    };
    let started = std::time::Instant::now();
    let (points, skipped) = run(&request)?;
    println!(
        "{} points, {} failed cases, {} not run; wrote {} ({:.0} s)",
        points.len(),
        skipped.failed.len(),
        skipped.not_run.len(),
        request.out.join("learning-curve.md").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(if skipped.failed.is_empty() { 0 } else { 2 })
}

fn shadow(args: ShadowArgs) -> anyhow::Result<i32> {
    use crate::shadow::{Recorded, ShadowModel, ShadowOptions, format_table, shadow};
    use crate::shadow_report::ShadowSection;
    use anyhow::Context;
    let recorded = Recorded::read(&args.recording)?;
    let load = |path: &std::path::Path| mb2c_model::Ensemble::load(path).context("cannot load a model file");
    let mut models = Vec::new();
    let in_use = args
        .in_use
        .clone()
        .or_else(|| recorded.scenario.uses_learned_model().then(|| recorded.scenario.model.path.clone()).flatten());
    if let Some(path) = in_use {
        let model = load(&path).context("the model in use (give it with --in-use FILE)")?;
        models.push(ShadowModel {
            label: "in use".into(),
            origin: path.display().to_string(),
            model,
            version: mb2c_msgs::FILE_MODEL_VERSION,
            follow_updates: true,
            bias: None,
        });
    }
    models.push(ShadowModel {
        label: "candidate".into(),
        origin: args.model.display().to_string(),
        model: load(&args.model)?,
        version: mb2c_msgs::FILE_MODEL_VERSION,
        follow_updates: false,
        bias: args.bias_half_life_days.map(|half_life_days| mb2c_predictor::bias::BiasConfig {
            half_life_days,
            prior_samples: args.bias_prior_samples,
        }),
    });
    let steps = match args.day {
        Some(day) => recorded.day_steps(day)?,
        None => recorded.all_steps(),
    };
    let options = ShadowOptions { steps, horizon: args.horizon, controller: args.controller.map(Into::into) };
    let report = shadow(&recorded, &models, &options)?;
    print!("{}", format_table(&report));
    let out = args.out.unwrap_or_else(|| {
        let stem = args.recording.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let day = args.day.map_or(String::new(), |d| format!(".day{d}"));
        args.recording.with_file_name(format!("{stem}{day}.shadow.json"))
    });
    crate::names::check_file_name(&out)?;
    let json = serde_json::to_vec_pretty(&report).context("cannot serialise the shadow report")?;
    std::fs::write(&out, json).with_context(|| format!("cannot write {}", out.display()))?;
    println!("wrote {}", out.display());
    let html = args.report.unwrap_or_else(|| out.with_extension("html"));
    crate::names::check_file_name(&html)?;
    let page = mb2c_report::Report::default().with_section(Box::new(ShadowSection::new(report)));
    crate::report::write_sections(&page, &[args.recording], &[], None, &html)?;
    Ok(0)
}

fn recordings(command: RecordingsCommand) -> anyhow::Result<i32> {
    match command {
        RecordingsCommand::Info { file } => {
            println!("{}", mb2c_recording::info(&file)?);
            Ok(0)
        }
        RecordingsCommand::Check { file, out } => {
            let out = out.unwrap_or_else(|| {
                let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                file.with_file_name(format!("{stem}.recovered.mcap"))
            });
            let report = mb2c_recording::check_and_recover(&file, &out)?;
            println!("{report}");
            // Exit 2 when the input was damaged (the repaired copy is written either way).
            Ok(if report.input_complete { 0 } else { 2 })
        }
        RecordingsCommand::Export { file, csv, foxglove } => {
            if let Some(csv) = csv {
                let written = mb2c_recording::export_csv(&file, &csv)?;
                for (topic, path, rows) in written {
                    println!("{topic:<12} {rows:>9} rows  {}", path.display());
                }
            }
            if let Some(out) = foxglove {
                let export = mb2c_recording::export_foxglove(&file, &out)?;
                for topic in &export.topics {
                    println!("{:<12} {:>9} messages  {} (json)", topic.topic, topic.messages, topic.type_name);
                }
                for (topic, count) in &export.skipped {
                    println!("{topic:<12} {count:>9} messages  skipped (raw f32, no schema)");
                }
                println!(
                    "wrote {} ({} messages, times on the simulated clock from 1 January {})",
                    export.path.display(),
                    export.messages,
                    export.epoch_year
                );
            }
            Ok(0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ppo_args(flags: &[&str]) -> PpoArgs {
        let cli = Cli::try_parse_from(["mb2c", "learning-curve"].iter().chain(flags)).expect("parses");
        match cli.command {
            Command::LearningCurve(args) => args.ppo,
            other => panic!("parsed as {other:?}"),
        }
    }

    #[test]
    fn the_ppo_flags_default_to_the_library_and_change_only_what_they_name() {
        let seed = 17;
        assert_eq!(ppo_args(&[]).config(seed).unwrap(), mb2c_ppo::PpoConfig { seed, ..mb2c_ppo::PpoConfig::default() });
        let config = ppo_args(&["--ppo-ent-coef", "0.01", "--ppo-log-std-init", "-1", "--ppo-batch-size", "256"])
            .config(seed)
            .unwrap();
        let expected = mb2c_ppo::PpoConfig {
            ent_coef: 0.01,
            log_std_init: -1.0,
            batch_size: 256,
            seed,
            ..mb2c_ppo::PpoConfig::default()
        };
        assert_eq!(config, expected);
        let error = ppo_args(&["--ppo-epochs", "0"]).config(seed).unwrap_err();
        assert!(error.contains("ppo.n_epochs"), "{error}");
    }
}
