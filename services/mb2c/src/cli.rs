//! The `mb2c` command line.

use clap::{Parser, Subcommand};
use mb2c_scenario::{ControllerKind, Scenario, ServiceArgs};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(name = "mb2c", version, about = "Model-based multi-zone building control (MB2C): run, record, replay, retrain")]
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
    /// Learning curves: evaluation reward against environment steps of data, PPO and the
    /// model-based controllers, with parity and convergence points (table + SVG plots).
    LearningCurve(LearningCurveArgs),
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
    /// Rule-based: offsets (K) added to the occupied heating setpoint.
    #[arg(long, value_delimiter = ',', default_value = "0,0.5,1.1", allow_hyphen_values = true)]
    heating_offsets: Vec<f64>,
    /// Rule-based: offsets (K) added to the occupied cooling setpoint.
    #[arg(long, value_delimiter = ',', default_value = "-0.6,0,0.5,1,1.5", allow_hyphen_values = true)]
    cooling_offsets: Vec<f64>,
    /// Rule-based: optimal-start leads (minutes).
    #[arg(long, value_delimiter = ',', default_value = "0,30,60,120")]
    leads: Vec<u32>,
    /// The model-based families' comfort knob: `rho:V,…` (ρ while occupied) or `band:V,…`.
    #[arg(long, default_value = "rho:2,4,8")]
    knob: String,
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
    /// Environments stepped together.
    #[arg(long, default_value_t = 8)]
    ppo_envs: usize,
    /// PPO's Adam step size (Stable-Baselines3: 3e-4).
    #[arg(long, default_value_t = 3e-4)]
    ppo_learning_rate: f32,
    /// Steps per environment per rollout (Stable-Baselines3: 2048).
    #[arg(long, default_value_t = 2048)]
    ppo_n_steps: usize,
    /// Discount (Stable-Baselines3: 0.99).
    #[arg(long, default_value_t = 0.99)]
    ppo_gamma: f64,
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
    /// One CSV file per topic, for pandas or a spreadsheet.
    Export {
        file: PathBuf,
        #[arg(long)]
        csv: PathBuf,
    },
}

fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_env("MB2C_LOG").unwrap_or_else(|_| EnvFilter::new("info,iceoryx2=warn"));
    // Colours only on a terminal: logs captured to files or by the launcher stay plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(ansi)
        .try_init();
}

/// Parses the command line, runs it, and returns the process exit code.
pub fn main() -> i32 {
    init_tracing();
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            1
        }
    }
}

fn dispatch(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Run(args) => run(args),
        Command::Service { name, args, out } => {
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
        Command::Recordings { command } => recordings(command),
        Command::Replay { file, domain, topics, speed, linger_s } => {
            anyhow::ensure!(linger_s.is_finite() && linger_s >= 0.0, "--linger-s must be a number of seconds ≥ 0, not {linger_s}");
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
        scenario.controller.kind = c.into();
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
    // Overrides go through the same validation as the file.
    let scenario = Scenario::from_toml(&scenario.to_toml(), "the command line")?;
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
    if let Some(baseline) = &job.baseline {
        println!("baseline recording: {}", baseline.recording.display());
    }
    if let Some(why) = job.controlled.aborted {
        eprintln!("the run was cut short: {why}");
        return Ok(130);
    }
    Ok(0)
}

fn compare(args: CompareArgs) -> anyhow::Result<i32> {
    use crate::compare::{CompareRequest, Config, run, summary_table, zone_tables};
    let base = match &args.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => Scenario::default(),
    };
    let configs = if args.configs.is_empty() { Config::ALL.to_vec() } else { args.configs };
    let request = CompareRequest { base, sites: args.weather, months: args.months, days: args.days, configs, quiet: args.quiet };
    let rows = run(&request, |row| {
        println!(
            "  {}: HVAC electricity {:.1} kWh, violation rate {:.2} %, reward {:.2}, {:.0} s",
            row.config.name(),
            row.kpis.hvac_electricity_kwh,
            100.0 * row.kpis.building.violation_rate,
            row.kpis.reward,
            row.wall_s
        )
    })?;
    let text = format!("{}{}", summary_table(&rows), zone_tables(&rows));
    println!("{text}");
    if let Some(out) = &args.out {
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(out, &text).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
        println!("wrote {}", out.display());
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
        knobs: crate::frontier::Knob::parse_list(&args.knob)?,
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
    let config = mb2c_ppo::PpoConfig {
        n_envs: args.ppo_envs,
        learning_rate: args.ppo_learning_rate,
        n_steps: args.ppo_n_steps,
        gamma: args.ppo_gamma,
        seed: base.seed_for("ppo"),
        ..mb2c_ppo::PpoConfig::default()
    };
    config.validate().map_err(|e| anyhow::anyhow!(e))?;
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
    };
    let started = std::time::Instant::now();
    let (points, failures) = run(&request)?;
    println!(
        "{} points, {} failed cases; wrote {} ({:.0} s)",
        points.len(),
        failures.len(),
        request.out.join("learning-curve.md").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(if failures.is_empty() { 0 } else { 2 })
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
        RecordingsCommand::Export { file, csv } => {
            let written = mb2c_recording::export_csv(&file, &csv)?;
            for (topic, path, rows) in written {
                println!("{topic:<12} {rows:>9} rows  {}", path.display());
            }
            Ok(0)
        }
    }
}
