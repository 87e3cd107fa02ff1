//! The `packline` command line: parses arguments and wires library pieces together.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};

mod cli;

use packline::data::{self, GenOptions, Preset, ReadOptions, Units};
use packline::packing::{BinSpec, Gripper, OrientationSet, PackConfig, Setting, StabilityRule};

#[derive(Parser)]
#[command(
    name = "packline",
    version,
    about = "Planner and operator console for robotic parcel-packing lines (MPC-3D-BP)",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// With no subcommand, `packline` is the console: its flags work here too.
    #[command(flatten)]
    console: ConsoleArgs,
}

#[derive(Subcommand)]
enum Command {
    /// The operator console on simulated lines (the default with no subcommand).
    Console(ConsoleArgs),
    /// Replay an MCAP log in the console.
    Replay {
        log: PathBuf,
        #[command(flatten)]
        look: LookArgs,
    },
    /// Run one line headless.
    Run(RunArgs),
    /// Evaluate planners with the paper's protocol.
    Eval(EvalArgs),
    /// Train the learned policy and critic.
    Train(TrainArgs),
    /// Average the weights of models fine-tuned from one another (a model soup).
    Average {
        /// The models (`packline-model/1` files).
        #[arg(required = true, num_args = 2..)]
        models: Vec<PathBuf>,
        /// Where to write the average.
        #[arg(long)]
        out: PathBuf,
    },
    /// Generate a synthetic parcel stream as CSV on stdout.
    Gen(GenArgs),
    /// Summarise an MCAP log: lines, topics, counts, time span, bins and utilization per mode.
    Inspect {
        log: PathBuf,
        /// Write a clean, indexed copy of what can be read to OUT.mcap.
        #[arg(long, requires = "out")]
        recover: bool,
        /// Where --recover writes.
        #[arg(value_name = "OUT.mcap")]
        out: Option<PathBuf>,
    },
    /// Check a parcel CSV against a bin: rows, parcels, sizes, and every row that is bad.
    Check(CheckArgs),
    /// Serve lines to a line controller over TCP (newline-delimited JSON, docs/protocol.md).
    Serve(ServeArgs),
    /// A line-controller stand-in: play a CSV stream into a `packline serve`.
    Feed(FeedArgs),
}

#[derive(Args)]
struct ServeArgs {
    /// Address to listen on (loopback by default; port 0 picks a free port).
    #[arg(long, default_value = "127.0.0.1:7878")]
    listen: String,
    /// Lines served (ids 1..K), 1 to 64.
    #[arg(long, default_value_t = 1, value_parser = cli::values::service_lines)]
    lines: usize,
    /// The planner each line starts on (`policy` and heuristics as PROD, searches as MPC).
    #[arg(long, default_value = "mpc")]
    planner: String,
    /// Record every line to an MCAP log.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Lookahead queue length N the planner uses.
    #[arg(long, default_value_t = 4, value_parser = cli::values::lookahead)]
    lookahead: usize,
    #[arg(long, value_parser = cli::values::trials)]
    trials: Option<u32>,
    #[arg(long, value_parser = cli::values::millis)]
    budget_ms: Option<f64>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Grid cell edge in cm (for the log's height maps).
    #[arg(long, default_value_t = 1.0, value_parser = cli::values::cell_cm)]
    cell_cm: f64,
    #[command(flatten)]
    models: ModelArgs,
    #[command(flatten)]
    pack: PackArgs,
}

#[derive(Args)]
struct FeedArgs {
    /// The parcel stream (CSV).
    #[arg(long)]
    stream: PathBuf,
    /// The service's address.
    #[arg(long, default_value = "127.0.0.1:7878")]
    connect: String,
    /// Parcels per second per line (default: as fast as the service answers).
    #[arg(long, value_parser = cli::values::rate)]
    rate: Option<f64>,
    /// Feed the same stream to lines 1..K at once (1 to 64).
    #[arg(long, default_value_t = 1, value_parser = cli::values::service_lines)]
    lines: usize,
    /// Feed only this line (instead of 1..K).
    #[arg(long, conflicts_with = "lines")]
    line: Option<u32>,
    /// Deadline sent with every plan, in ms.
    #[arg(long, value_parser = cli::values::millis)]
    deadline_ms: Option<f64>,
    /// Stop after this many seconds.
    #[arg(long, value_parser = cli::values::seconds)]
    duration_s: Option<f64>,
    /// Stop after this many placements per line.
    #[arg(long, value_parser = cli::values::windows)]
    max_placements: Option<usize>,
    /// Print one JSON object per closed bin.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    read: ReadArgs,
}

/// Options shared by every command that packs.
#[derive(Args, Clone, Debug)]
struct PackArgs {
    /// Bin size in grid cells, LxWxH.
    #[arg(long, default_value = "94x80x160")]
    bin: BinSpec,
    /// virtual or realistic (adds the gripper's safety envelope).
    #[arg(long, default_value = "virtual")]
    setting: Setting,
    /// Stability rule: support-polygon, area-corners or none.
    #[arg(long, default_value = "support-polygon")]
    stability: StabilityRule,
    /// Allowed orientations: 2 (horizontal rotations) or 6.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=6))]
    orientations: u8,
    /// Gripper footprint in grid cells, XxY (Realistic setting).
    #[arg(long, default_value = "20x20")]
    gripper: String,
    /// Safety margin between the gripper and the cage walls, in grid cells (Realistic setting).
    #[arg(long, default_value_t = 5)]
    margin: u16,
    /// At most this many candidate placements per decision.
    #[arg(long, default_value_t = 120, value_parser = cli::values::candidate_cap)]
    candidate_cap: usize,
}

impl PackArgs {
    fn config(&self) -> Result<PackConfig> {
        if self.orientations != 2 && self.orientations != 6 {
            bail!("--orientations must be 2 or 6, got {}", self.orientations);
        }
        let (gx, gy) = self
            .gripper
            .split_once(['x', 'X'])
            .and_then(|(a, b)| Some((a.trim().parse::<u16>().ok()?, b.trim().parse::<u16>().ok()?)))
            .filter(|&(a, b)| a > 0 && b > 0)
            .with_context(|| {
                format!(
                    "--gripper `{}`: expected XxY with two positive integers, e.g. 20x20",
                    self.gripper
                )
            })?;
        let cfg = PackConfig {
            bin: self.bin,
            orientations: if self.orientations == 6 {
                OrientationSet::All
            } else {
                OrientationSet::Horizontal
            },
            stability: self.stability,
            setting: self.setting,
            gripper: Gripper {
                size_x: gx,
                size_y: gy,
                margin: self.margin,
            },
            candidate_cap: self.candidate_cap.max(1),
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Options for reading parcel CSV.
#[derive(Args, Clone, Debug)]
struct ReadArgs {
    /// Units of dimension columns without a _cm/_mm suffix.
    #[arg(long, default_value = "cm")]
    units: Units,
    /// Grid cell edge in cm.
    #[arg(long, default_value_t = 1.0, value_parser = cli::values::cell_cm)]
    cell_cm: f64,
    /// Count and report bad rows (and parcels too large for the bin) instead of stopping.
    #[arg(long)]
    skip_bad_rows: bool,
}

impl ReadArgs {
    fn options(&self) -> Result<ReadOptions> {
        Ok(ReadOptions {
            units: self.units,
            cell_cm: self.cell_cm,
            skip_bad_rows: self.skip_bad_rows,
        })
    }
}

#[derive(Args)]
struct GenArgs {
    /// jd-like, pct-discrete, zhao-rs or br.
    #[arg(long)]
    preset: Preset,
    /// Number of parcels.
    #[arg(long, default_value_t = 1000, value_parser = cli::values::windows)]
    n: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Independent draws from the long-term mixture (a training pool) instead of batches.
    #[arg(long)]
    iid: bool,
    /// The published Bischoff–Ratcliff table for `--preset br` (e.g.
    /// ../shared/data/br-instances.csv); without it, the classes are generated by the published
    /// procedure.
    #[arg(long)]
    br_file: Option<PathBuf>,
}

#[derive(Args)]
struct EvalArgs {
    /// The parcel stream (CSV).
    #[arg(long)]
    stream: PathBuf,
    /// The training stream whose item types define Shift (default: the item-type table of the
    /// model's own training data, the one the Shift-Aware prior uses).
    #[arg(long)]
    train: Option<PathBuf>,
    /// Define Shift by the evaluated stream's own item types (rare within the stream), not by
    /// the training data.
    #[arg(long, conflicts_with = "train")]
    shift_from_stream: bool,
    /// Comma-separated planner names.
    #[arg(long, value_delimiter = ',', required = true)]
    methods: Vec<String>,
    /// Parcels per window (one bin per window).
    #[arg(long, default_value_t = 100, value_parser = cli::values::windows)]
    window: usize,
    #[arg(long, default_value_t = 1, value_parser = cli::values::windows)]
    stride: usize,
    /// Evaluate this many evenly spaced windows.
    #[arg(long, value_parser = cli::values::windows)]
    limit: Option<usize>,
    /// Lookahead queue length N (the current parcel included).
    #[arg(long, default_value_t = 4, value_parser = cli::values::lookahead)]
    lookahead: usize,
    /// Search trials per decision.
    #[arg(long, value_parser = cli::values::trials)]
    trials: Option<u32>,
    /// Wall-time budget per decision, in ms.
    #[arg(long, value_parser = cli::values::millis)]
    budget_ms: Option<f64>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the report as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write DIR/METHOD.csv with every placement.
    #[arg(long)]
    placements: Option<PathBuf>,
    /// Worker threads (default: all cores). The numbers do not depend on it.
    #[arg(long, value_parser = cli::values::threads)]
    threads: Option<usize>,
    /// Familiarity α for the Shift-Aware prior: calibrated or paper.
    #[arg(long, default_value = "calibrated")]
    alpha: packline::planner::AlphaMode,
    /// Exploration constant c of the searches (see --q-norm for the scale of Q it meets).
    #[arg(long, value_parser = cli::values::c_puct)]
    c_puct: Option<f64>,
    /// Weight λ of the wasted-space penalty, for every search (default: 0.5 for the MPC
    /// searches; 0, the plain volume reward, for random-walk, rtdp, bfs and policy-reorder).
    #[arg(long, value_parser = cli::values::lambda)]
    lambda: Option<f64>,
    /// How Q is scaled before the exploration term: tree (min–max over the tree, default),
    /// siblings (min–max over a node's children) or raw (the paper's formula).
    #[arg(long)]
    q_norm: Option<packline::planner::QNorm>,
    /// Q of an unvisited child: parent (its parent's mean, default), min or max.
    #[arg(long)]
    fpu: Option<packline::planner::Fpu>,
    /// Trials per round of the MCTS searches: leaves built and valued together (1: sequential).
    #[arg(long, value_parser = cli::values::batch)]
    batch: Option<usize>,
    /// States `bfs` may build per decision; it refuses to start above it.
    #[arg(long, value_parser = cli::values::at_least_one)]
    bfs_max_states: Option<u64>,
    /// Do not reuse the chosen subtree at the next decision.
    #[arg(long)]
    no_reuse: bool,
    #[command(flatten)]
    models: ModelArgs,
    #[command(flatten)]
    read: ReadArgs,
    #[command(flatten)]
    pack: PackArgs,
}

/// Which learned models the planners use.
#[derive(Args, Clone, Debug)]
struct ModelArgs {
    /// The policy and critic (default: the model compiled into packline, models/default.json).
    #[arg(long)]
    model: Option<PathBuf>,
    /// The policy that also sees the queued parcels, for `policy-lookahead`.
    #[arg(long)]
    lookahead_model: Option<PathBuf>,
    /// GOPT's network, for `gopt` and `mpc-gopt` (made with `packline train --backbone gopt`).
    #[arg(long)]
    gopt_model: Option<PathBuf>,
    /// Use a model trained for another bin size (GOPT's inputs are normalised to the bin, so it
    /// may carry over; the PCT-style net's are too, but it was not built to).
    #[arg(long)]
    allow_other_bin: bool,
}

impl ModelArgs {
    /// The policy model's file, as a report names it.
    fn model_name(&self) -> String {
        match &self.model {
            Some(p) => p.display().to_string(),
            None => "models/default.json, compiled in".to_string(),
        }
    }

    /// The models, each checked against the bin this run packs: one trained for another bin
    /// (without --allow-other-bin) is refused by name when a planner asks for it, so runs that
    /// need no model are not held up by the compiled-in one.
    fn load_for(&self, bin: BinSpec) -> Result<packline::eval::Models> {
        let mut models = self.load()?;
        if self.allow_other_bin {
            return Ok(models);
        }
        let other = |m: &packline::policy::Model, name: String| -> Option<String> {
            (m.bin != bin.as_array()).then(|| {
                format!(
                    "{name} was trained for a {}x{}x{} bin, and this run packs a {bin} one; pass --allow-other-bin to use it anyway",
                    m.bin[0], m.bin[1], m.bin[2]
                )
            })
        };
        if let Some(why) = models
            .policy
            .as_ref()
            .ok()
            .and_then(|m| other(m, self.model_name()))
        {
            models.policy = Err(why);
        }
        let gopt_name = self
            .gopt_model
            .as_ref()
            .map_or("models/gopt-default.json, compiled in".into(), |p| {
                p.display().to_string()
            });
        if let Some(why) = models.gopt.as_ref().ok().and_then(|m| other(m, gopt_name)) {
            models.gopt = Err(why);
        }
        if let (Some(m), Some(p)) = (&models.lookahead, &self.lookahead_model)
            && let Some(why) = other(m, p.display().to_string())
        {
            bail!(why);
        }
        Ok(models)
    }

    fn load(&self) -> Result<packline::eval::Models> {
        use packline::policy::Model;
        use std::sync::Arc;
        let policy = match &self.model {
            Some(p) => Ok(Arc::new(Model::load(p)?)),
            None => Model::default_model()
                .map(Arc::new)
                .map_err(|e| e.to_string()),
        };
        let lookahead = match &self.lookahead_model {
            Some(p) => Some(Arc::new(Model::load(p)?)),
            None => None,
        };
        let gopt = match &self.gopt_model {
            Some(p) => Ok(Arc::new(Model::load(p)?)),
            None => Model::default_gopt_model()
                .map(Arc::new)
                .map_err(|e| e.to_string()),
        };
        Ok(packline::eval::Models {
            policy,
            lookahead,
            gopt,
        })
    }
}

/// How the console looks.
#[derive(Args, Clone, Debug, Default)]
struct LookArgs {
    /// Theme: dark, light, high-contrast or mono (the TOML files in themes/).
    #[arg(long, default_value = "dark")]
    theme: String,
    /// Colour depth: auto, truecolor, 256, 16 or none (auto honours NO_COLOR).
    #[arg(long, default_value = "auto")]
    color: String,
}

impl LookArgs {
    fn resolve(
        &self,
    ) -> Result<(
        packline::console::theme::Theme,
        packline::console::theme::ColorMode,
    )> {
        let theme =
            packline::console::theme::Theme::by_name(&self.theme).map_err(anyhow::Error::msg)?;
        let mut mode: packline::console::theme::ColorMode =
            self.color.parse().map_err(anyhow::Error::msg)?;
        if std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty()) {
            mode = packline::console::theme::ColorMode::None;
        }
        Ok((theme, mode))
    }
}

#[derive(Args)]
struct ConsoleArgs {
    #[command(flatten)]
    look: LookArgs,
    /// Simulated lines, 1 to 9 (the first half on the production policy, the rest on MPC).
    #[arg(long, default_value_t = 4, value_parser = cli::values::console_lines)]
    lines: usize,
    /// At most this many redraws a second.
    #[arg(long, default_value_t = 10, value_parser = cli::values::fps)]
    fps: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Parcels per second per line at speed ×1.
    #[arg(long, default_value_t = 2.0, value_parser = cli::values::rate)]
    rate: f64,
    /// Wall-time budget of an MPC decision, in ms.
    #[arg(long, default_value_t = 200.0, value_parser = cli::values::millis)]
    budget_ms: f64,
    /// Record every line to this MCAP log while the console runs.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Every line gets the same parcels; the A/B panel shows the paired MPC − PROD difference.
    #[arg(long)]
    same_stream: bool,
    /// Watch the lines of a running `packline serve` at this address instead of simulated ones.
    #[arg(long)]
    connect: Option<String>,
    /// The search the MPC lines run; the PROD lines run its policy (`gopt` for `mpc-gopt`,
    /// `policy` for the others).
    #[arg(long, default_value = "mpc")]
    planner: packline::planner::PlannerKind,
    #[command(flatten)]
    models: ModelArgs,
}

#[derive(Args)]
struct RunArgs {
    /// The parcel stream: a CSV file, or an MCAP log with --line K (re-runs what that line saw).
    #[arg(long)]
    stream: PathBuf,
    /// With an MCAP --stream: which logged line's parcels to re-run.
    #[arg(long)]
    line: Option<u32>,
    /// Switch the line to the other mode before this decision (logged as by `command line`).
    #[arg(long)]
    switch_at: Option<u64>,
    /// The planner the line runs (`policy` and the heuristics run as PROD, the searches as MPC).
    #[arg(long, default_value = "policy")]
    planner: String,
    /// Print one JSON object per closed bin.
    #[arg(long)]
    json: bool,
    /// Parcels per second (default: as fast as it can).
    #[arg(long, value_parser = cli::values::rate)]
    rate: Option<f64>,
    /// Record the line to an MCAP log.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Lookahead queue length N.
    #[arg(long, default_value_t = 4, value_parser = cli::values::lookahead)]
    lookahead: usize,
    #[arg(long, value_parser = cli::values::trials)]
    trials: Option<u32>,
    #[arg(long, value_parser = cli::values::millis)]
    budget_ms: Option<f64>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    models: ModelArgs,
    #[command(flatten)]
    read: ReadArgs,
    #[command(flatten)]
    pack: PackArgs,
}

#[derive(Args)]
struct TrainArgs {
    /// Training parcels (CSV); episodes draw from them i.i.d.
    #[arg(long)]
    train: PathBuf,
    /// Where to write the model.
    #[arg(long)]
    out: PathBuf,
    /// Wall-time budget in seconds.
    #[arg(long, default_value_t = 600.0, value_parser = cli::values::seconds)]
    budget_s: f64,
    /// At most this many PPO updates (with a seed, the same count gives the same model).
    #[arg(long)]
    updates: Option<u64>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the training curve as CSV (default: OUT with .curve.csv).
    #[arg(long)]
    curve: Option<PathBuf>,
    /// Train the lookahead variant that sees N − 1 queued parcels (policy-lookahead).
    #[arg(long, default_value_t = 1, value_parser = cli::values::lookahead)]
    lookahead: usize,
    /// Fine-tune this model (no behaviour cloning; its network configuration is kept).
    #[arg(long)]
    init: Option<PathBuf>,
    /// Teacher episodes for the behaviour-cloning warm start.
    #[arg(long, default_value_t = 256)]
    bc_episodes: usize,
    /// Episodes per PPO update.
    #[arg(long, default_value_t = 32, value_parser = cli::values::episodes)]
    episodes_per_update: usize,
    #[arg(long, default_value_t = 3e-4, value_parser = cli::values::learning_rate)]
    lr: f32,
    #[arg(long, default_value_t = 0.01, value_parser = cli::values::entropy)]
    entropy: f32,
    /// The network to train: `pct` (PCT-style graph attention) or `gopt` (GOPT's packing
    /// transformer).
    #[arg(long, default_value = "pct")]
    backbone: packline::policy::BackboneKind,
    /// Embedding width of a new network (default: 32 for pct, 64 for gopt).
    #[arg(long, value_parser = cli::values::width)]
    width: Option<usize>,
    /// Feed-forward and critic hidden width of a new network (default: 64 for pct, 128 for gopt).
    #[arg(long, value_parser = cli::values::width)]
    hidden: Option<usize>,
    /// Transformer blocks of a new gopt network.
    #[arg(long, default_value_t = 2, value_parser = cli::values::layers)]
    layers: usize,
    /// EMS rows a new gopt network's critic sees.
    #[arg(long, default_value_t = 80, value_parser = cli::values::ems_rows)]
    max_ems: usize,
    /// Validation episodes (fixed, seeded) that pick the best checkpoint.
    #[arg(long, default_value_t = 128, value_parser = cli::values::episodes)]
    val_episodes: usize,
    /// Average the weights over PPO updates (exponential, this decay, e.g. 0.99); the average is
    /// what is validated and saved.
    #[arg(long, value_parser = cli::values::ema_decay)]
    ema: Option<f32>,
    #[command(flatten)]
    read: ReadArgs,
    #[command(flatten)]
    pack: PackArgs,
}

#[derive(Args)]
struct CheckArgs {
    /// The parcel CSV.
    #[arg(long)]
    stream: PathBuf,
    #[command(flatten)]
    read: ReadArgs,
    #[command(flatten)]
    pack: PackArgs,
}

fn main() -> ExitCode {
    // Behave like a Unix tool when the reader of stdout goes away (`packline gen | head`).
    // (libc, not signal-hook: this restores the default disposition, which signal-hook, a crate
    // for installing handlers, does not offer.)
    // SAFETY: called first thing, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("packline: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command.unwrap_or(Command::Console(cli.console)) {
        Command::Console(a) => console(a),
        Command::Serve(a) => serve(a),
        Command::Feed(a) => feed(a),
        Command::Replay { log, look } => {
            let (theme, color) = look.resolve()?;
            let contents = packline::record::read_log(&log)?;
            if let Some(stop) = &contents.stopped {
                eprintln!(
                    "{}: read up to byte {} ({}); replaying what was read",
                    log.display(),
                    stop.offset,
                    stop.reason
                );
            }
            let replay = packline::console::replay::ReplayLog::from_contents(&contents);
            if replay.lines.is_empty() {
                bail!("{}: no line decisions to replay", log.display());
            }
            packline::console::replay::run(replay, theme, color).context("running the console")?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(a) => run_line(a),
        Command::Eval(a) => eval(a),
        Command::Train(a) => train(a),
        Command::Average { models, out } => average(&models, &out),
        Command::Inspect { log, recover, out } => {
            if out.is_some() && !recover {
                bail!(
                    "a second file is only taken with --recover: packline inspect --recover LOG.mcap OUT.mcap"
                );
            }
            inspect(&log, out.as_deref())
        }
        Command::Gen(a) => {
            let opts = GenOptions {
                n: a.n,
                seed: a.seed,
                iid: a.iid,
                br_file: a.br_file,
            };
            let parcels = data::generate(a.preset, &opts)?;
            let stdout = std::io::stdout();
            let mut lock = stdout.lock();
            match data::write_csv(&parcels, &mut lock).and_then(|_| lock.flush()) {
                Ok(()) => Ok(ExitCode::SUCCESS),
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
                Err(e) => Err(e).context("writing the stream to stdout"),
            }
        }
        Command::Check(a) => {
            let cfg = a.pack.config()?;
            let report = data::read_parcels(&a.stream, &a.read.options()?)?;
            let oversized =
                data::oversized(&report.parcels, |d| cfg.bin.admits(d, cfg.orientations));
            println!(
                "{}: {} rows, {} parcels, {} bad rows, {} parcels too large for a {} bin",
                a.stream.display(),
                report.rows,
                report.parcels.len(),
                report.skipped.len(),
                oversized.len(),
                cfg.bin
            );
            for e in report.skipped.iter().chain(&oversized) {
                println!("  {e}");
            }
            Ok(if oversized.is_empty() || a.read.skip_bad_rows {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
    }
}

/// Reads a stream and refuses parcels that fit the bin in no orientation (or, with
/// `--skip-bad-rows`, drops and reports them); `seq` is renumbered to the stream position.
fn load_stream(
    path: &std::path::Path,
    read: &ReadArgs,
    cfg: &PackConfig,
) -> Result<Vec<packline::parcel::Parcel>> {
    let report = data::read_parcels(path, &read.options()?)?;
    for e in &report.skipped {
        eprintln!("skipped: {e}");
    }
    let oversized = data::oversized(&report.parcels, |d| cfg.bin.admits(d, cfg.orientations));
    if !oversized.is_empty() {
        if !read.skip_bad_rows {
            bail!(
                "{} (and {} more such parcels; --skip-bad-rows drops them)",
                oversized[0],
                oversized.len() - 1
            );
        }
        for e in &oversized {
            eprintln!("skipped: {e}");
        }
    }
    if !report.skipped.is_empty() || !oversized.is_empty() {
        eprintln!(
            "{}: {} bad rows and {} oversized parcels skipped",
            path.display(),
            report.skipped.len(),
            oversized.len()
        );
    }
    let mut parcels: Vec<_> = report
        .parcels
        .into_iter()
        .filter(|p| cfg.bin.admits(p.dims, cfg.orientations))
        .collect();
    for (i, p) in parcels.iter_mut().enumerate() {
        p.seq = i as u32;
    }
    if parcels.is_empty() {
        bail!("{}: no parcels", path.display());
    }
    Ok(parcels)
}

fn eval(a: EvalArgs) -> Result<ExitCode> {
    use packline::eval::{
        EvalConfig, ShiftTable, evaluate, render_table, training_tables, write_json,
        write_placements,
    };
    let pack = a.pack.config()?;
    let stream = load_stream(&a.stream, &a.read, &pack)?;
    let budget = budget_of(a.trials, a.budget_ms)?;
    let defaults = packline::planner::SearchOptions::default();
    let cfg = EvalConfig {
        pack,
        window: a.window,
        stride: a.stride,
        limit: a.limit,
        lookahead: a.lookahead.max(1),
        budget,
        seed: a.seed,
        search: packline::planner::SearchOptions {
            alpha: a.alpha,
            c_puct: a.c_puct.unwrap_or(defaults.c_puct),
            lambda: a.lambda.unwrap_or(defaults.lambda),
            alt_lambda: a.lambda.unwrap_or(defaults.alt_lambda),
            q_norm: a.q_norm.unwrap_or(defaults.q_norm),
            fpu: a.fpu.unwrap_or(defaults.fpu),
            batch: a.batch.unwrap_or(defaults.batch).max(1),
            bfs_max_states: a.bfs_max_states.unwrap_or(defaults.bfs_max_states),
            reuse: !a.no_reuse,
            ..defaults
        },
        ..Default::default()
    };
    let models = a.models.load_for(pack.bin)?;
    // Shift is "unlikely under the training data": --train's table, else the model's own.
    let (table, known) = match (&a.train, a.shift_from_stream, &models.policy) {
        (Some(t), _, _) => {
            let train = load_stream(t, &a.read, &pack)?;
            let (types, known) = training_tables(&train, &pack);
            let source = format!("the item types of --train {}", t.display());
            (ShiftTable { types, source }, known)
        }
        (None, true, _) | (None, false, Err(_)) => {
            let (types, known) = training_tables(&stream, &pack);
            let source = if a.shift_from_stream {
                format!(
                    "the evaluated stream's own item types ({})",
                    a.stream.display()
                )
            } else {
                format!(
                    "the evaluated stream's own item types ({}; no model to take the training table from)",
                    a.stream.display()
                )
            };
            (ShiftTable { types, source }, known)
        }
        (None, false, Ok(m)) => {
            let known = training_tables(&stream, &pack).1;
            let source = format!(
                "the model's training item types ({}, {} parcels)",
                a.models.model_name(),
                m.item_types.total
            );
            (
                ShiftTable {
                    types: m.item_types.clone(),
                    source,
                },
                known,
            )
        }
    };
    let run = || evaluate(&stream, &table, &known, &a.methods, &cfg, &models);
    let report = match a.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .context("starting worker threads")?
            .install(run)?,
        None => run()?,
    };
    print!("{}", render_table(&report));
    if let Some(path) = &a.json {
        write_json(&report, path).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(dir) = &a.placements {
        write_placements(&report, &stream, dir)
            .with_context(|| format!("writing placements to {}", dir.display()))?;
    }
    let violations: usize = report.methods.iter().map(|m| m.violations).sum();
    if violations > 0 {
        eprintln!("packline eval: the verifier found {violations} violations");
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

fn train(a: TrainArgs) -> Result<ExitCode> {
    use packline::policy::gopt::GoptConfig;
    use packline::policy::net::NetConfig;
    use packline::policy::train::{TrainConfig, train};
    use packline::policy::{BackboneKind, NetworkConfig};
    let pack = a.pack.config()?;
    let pool = load_stream(&a.train, &a.read, &pack)?;
    let curve = a
        .curve
        .clone()
        .unwrap_or_else(|| a.out.with_extension("curve.csv"));
    let init = match &a.init {
        Some(p) => Some(packline::policy::Model::load(p)?.net),
        None => None,
    };
    let cfg = TrainConfig {
        pack,
        net: match &init {
            Some(n) => n.config(),
            None => match a.backbone {
                BackboneKind::Pct => NetworkConfig::Pct(NetConfig {
                    extra_items: a.lookahead.max(1) - 1,
                    d: a.width.unwrap_or(32).max(4),
                    hidden: a.hidden.unwrap_or(64).max(4),
                    ..NetConfig::default()
                }),
                BackboneKind::Gopt => {
                    if a.lookahead > 1 {
                        bail!(
                            "--lookahead is for the pct backbone; gopt sees the current parcel only"
                        );
                    }
                    NetworkConfig::Gopt(GoptConfig {
                        d: a.width.unwrap_or(64).max(4),
                        hidden: a.hidden.unwrap_or(128).max(4),
                        layers: a.layers.max(1),
                        max_ems: a.max_ems.max(1),
                    })
                }
            },
        },
        init,
        val_episodes: a.val_episodes.max(1),
        seed: a.seed,
        budget_s: a.budget_s,
        updates: a.updates.unwrap_or(u64::MAX),
        bc_episodes: a.bc_episodes,
        episodes_per_update: a.episodes_per_update.max(1),
        lr: a.lr,
        entropy: a.entropy,
        ema: a.ema,
        stop: Some(stop_flag()),
        curve: Some(curve.clone()),
        command: std::env::args().collect::<Vec<_>>().join(" "),
        ..TrainConfig::default()
    };
    // SIGINT or SIGTERM stops after the current update and still writes the best model.
    catch_stop_signals();
    let outcome =
        train(&pool, &cfg).with_context(|| format!("writing the curve {}", curve.display()))?;
    outcome
        .model
        .save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {} (validation utilization {:.4}, teacher {:.4}; curve {})",
        a.out.display(),
        outcome.model.provenance.validation_utilization,
        outcome.teacher_validation,
        curve.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// A run's summary line: on stdout, or on stderr under `--json` so that stdout stays JSON.
fn summarise(out: &mut impl Write, json: bool, text: &str) -> Result<()> {
    if json {
        eprintln!("{text}");
    } else {
        writeln!(out, "{text}")?;
    }
    Ok(())
}

fn budget_of(trials: Option<u32>, budget_ms: Option<f64>) -> Result<packline::planner::Budget> {
    Ok(packline::planner::Budget {
        trials,
        // In range by its value parser (`cli::values::millis`).
        time: budget_ms.map(|ms| std::time::Duration::from_secs_f64(ms / 1e3)),
        cap: None,
    })
}

/// Set by SIGINT, SIGTERM or SIGHUP: finish the log and stop.
static STOP_FLAG: std::sync::LazyLock<std::sync::Arc<std::sync::atomic::AtomicBool>> =
    std::sync::LazyLock::new(Default::default);

/// The flag the signals set, for as long as the program runs.
fn stop_flag() -> &'static std::sync::atomic::AtomicBool {
    &STOP_FLAG
}

fn catch_stop_signals() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    // An operator's ssh session that drops hangs up the console: finish the log then too.
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        if let Err(e) = signal_hook::flag::register(sig, std::sync::Arc::clone(&STOP_FLAG)) {
            eprintln!("packline: cannot catch signal {sig}: {e}");
        }
    }
}

fn inspect(log: &std::path::Path, recover: Option<&std::path::Path>) -> Result<ExitCode> {
    if let Some(out) = recover {
        let same = match (std::fs::canonicalize(log), std::fs::canonicalize(out)) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        if same {
            bail!(
                "{}: the recovered copy's path is the damaged file itself; write it elsewhere",
                out.display()
            );
        }
    }
    let contents = packline::record::read_log(log)?;
    let (text, whole) = packline::record::inspect(&contents);
    print!("{text}");
    if let Some(out) = recover {
        let n = packline::record::recover(&contents, out)?;
        println!("wrote {} ({} messages, indexed)", out.display(), n);
        return Ok(ExitCode::SUCCESS);
    }
    Ok(if whole {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The parcels of a run: a CSV stream, or the parcels one line of an MCAP log saw.
fn run_stream(a: &RunArgs, pack: &PackConfig) -> Result<Vec<packline::parcel::Parcel>> {
    let is_mcap = a
        .stream
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    if !is_mcap {
        if a.line.is_some() {
            bail!(
                "--line K re-runs a line of an MCAP log; {} is not one",
                a.stream.display()
            );
        }
        return load_stream(&a.stream, &a.read, pack);
    }
    let line = a.line.with_context(|| {
        format!(
            "{}: an MCAP stream needs --line K (which logged line to re-run)",
            a.stream.display()
        )
    })?;
    let contents = packline::record::read_log(&a.stream)?;
    if let Some(stop) = &contents.stopped {
        eprintln!(
            "{}: read up to byte {} ({}); re-running what was read",
            a.stream.display(),
            stop.offset,
            stop.reason
        );
    }
    let parcels = packline::record::parcels_of_line(&contents, line);
    if parcels.is_empty() {
        let lines: std::collections::BTreeSet<u32> =
            contents.messages.iter().filter_map(|m| m.line()).collect();
        bail!(
            "{}: line {line} has no decisions in this log (lines: {lines:?})",
            a.stream.display()
        );
    }
    Ok(parcels)
}

fn run_line(a: RunArgs) -> Result<ExitCode> {
    use packline::line::{Event, Line, LineConfig, VecSource};
    use packline::planner::{PlannerContext, SearchOptions};
    let pack = a.pack.config()?;
    let stream = run_stream(&a, &pack)?;
    let models = a.models.load_for(pack.bin)?;
    let (_, known) = packline::eval::training_tables(&stream, &pack);
    let ctx = PlannerContext {
        cfg: pack,
        seed: a.seed,
        known_items: known,
        model: models.policy.clone(),
        lookahead_model: models.lookahead.clone(),
        gopt_model: models.gopt.clone(),
        search: SearchOptions::default(),
        lookahead: a.lookahead.max(1),
    };
    let (mode, prod_p, mpc_p) = packline::line::planners(&a.planner, &ctx)?;
    let types = match &models.policy {
        Ok(m) => std::sync::Arc::new(m.item_types.clone()),
        Err(_) => std::sync::Arc::new(packline::eval::training_tables(&stream, &pack).0),
    };
    let cfg = LineConfig {
        id: 1,
        name: "line 1".into(),
        pack,
        lookahead: a.lookahead.max(1),
        budget: budget_of(a.trials, a.budget_ms)?,
    };
    let mut recorder = match &a.record {
        Some(path) => {
            let config = packline::record::log_config(
                &pack,
                serde_json::json!({
                    "planner": a.planner,
                    "lookahead": cfg.lookahead,
                    "trials": a.trials,
                    "budget_ms": a.budget_ms,
                    "stream": a.stream.display().to_string(),
                    "model_hash": models.policy.as_ref().map(|m| m.hash()).unwrap_or_default(),
                }),
            );
            catch_stop_signals();
            Some(packline::record::Recorder::create(
                path,
                &config,
                a.read.cell_cm,
            )?)
        }
        None => None,
    };
    let mut line = Line::new(
        cfg,
        Box::new(VecSource::new(stream)),
        prod_p,
        mpc_p,
        mode,
        types,
    );
    let period = a.rate.map(|r| std::time::Duration::from_secs_f64(1.0 / r));
    let (mut bins, mut ms, mut rejected) = (Vec::new(), Vec::new(), 0usize);
    // Wall time of each whole step (decision, bookkeeping and recording), for overheads.
    let mut step_ms: Vec<f64> = Vec::new();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    while !line.is_finished() {
        if stop_flag().load(std::sync::atomic::Ordering::SeqCst) {
            eprintln!("stopped by a signal; finishing the log");
            break;
        }
        let t0 = std::time::Instant::now();
        let mut events = Vec::new();
        let decided = |e: &Vec<Event>| e.iter().any(|x| matches!(x, Event::Decision(_)));
        if a.switch_at == Some(line.steps()) {
            let to = line.mode().other();
            events.extend(line.set_mode(to, "command line"));
        }
        events.extend(line.step());
        if let Some(r) = recorder.as_mut() {
            let t = packline::record::now_ns();
            for e in &events {
                r.record(e, line.bin(), line.bin_index(), t)?;
            }
        }
        if decided(&events) {
            step_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        for e in events {
            match e {
                Event::Decision(d) => ms.push(d.ms),
                Event::BinClosed(b) => {
                    if a.json {
                        writeln!(out, "{}", serde_json::to_string(&b)?)?;
                    }
                    bins.push(b);
                }
                Event::Rejected { parcel, reason, .. } => {
                    rejected += 1;
                    eprintln!("rejected parcel {}: {reason}", parcel.id);
                }
                _ => {}
            }
        }
        if let Some(p) = period {
            std::thread::sleep(p.saturating_sub(t0.elapsed()));
        }
    }
    if let Some(mut r) = recorder {
        r.finish()?;
    }
    ms.sort_by(f64::total_cmp);
    step_ms.sort_by(f64::total_cmp);
    // The last bin of a finite stream is cut short by the stream, not by the planner: the
    // A/B numbers are over the bins that were closed full.
    let full: Vec<&packline::line::BinSummary> =
        bins.iter().filter(|b| b.reason == "full").collect();
    let closed = if full.is_empty() {
        "no bin closed full".to_string()
    } else {
        let n = full.len() as f64;
        format!(
            "{} bins closed full: mean utilization {:.4}, {:.2} items per bin",
            full.len(),
            full.iter().map(|b| b.utilization).sum::<f64>() / n,
            full.iter().map(|b| b.items).sum::<usize>() as f64 / n
        )
    };
    let last = bins
        .iter()
        .find(|b| b.reason != "full")
        .map(|b| {
            format!(
                " (+ the last bin, cut by the end of the stream: {} items, {:.4})",
                b.items, b.utilization
            )
        })
        .unwrap_or_default();
    let summary = format!(
        "{}: planner {} ({}), {closed}{}; decision ms median {:.3} p99 {:.3}, step ms median {:.3}, {} decisions, {} rejected",
        a.stream.display(),
        a.planner,
        mode,
        last,
        packline::eval::quantile(&ms, 0.5),
        packline::eval::quantile(&ms, 0.99),
        packline::eval::quantile(&step_ms, 0.5),
        ms.len(),
        rejected
    );
    summarise(&mut out, a.json, &summary)?;
    Ok(ExitCode::SUCCESS)
}

fn console(a: ConsoleArgs) -> Result<ExitCode> {
    use packline::console::{DemoOptions, RecordTo, demo_lines, run, start};
    let (theme, color) = a.look.resolve()?;
    if let Some(addr) = &a.connect {
        if a.record.is_some() || a.same_stream {
            bail!(
                "--connect shows a service's lines: record them with `packline serve --record`, and feed them what you like"
            );
        }
        let opts = DemoOptions {
            theme,
            color,
            fps: a.fps.max(1),
            ..DemoOptions::default()
        };
        let links = packline::console::connect(addr)
            .with_context(|| format!("connecting to packline serve at {addr}"))?;
        run(links, &opts).context("running the console")?;
        return Ok(ExitCode::SUCCESS);
    }
    if !a.planner.is_search() {
        bail!(
            "--planner {} is not a search; the MPC lines run a search (mpc, mpc-gopt, ...) and the PROD lines its policy",
            a.planner
        );
    }
    let models = a.models.load_for(PackConfig::default().bin)?;
    let model = models.policy.clone().map_err(anyhow::Error::msg)?;
    let opts = DemoOptions {
        theme,
        color,
        lines: a.lines,
        fps: a.fps.max(1),
        seed: a.seed,
        rate: a.rate,
        budget: budget_of(Some(100), Some(a.budget_ms))?,
        same_stream: a.same_stream,
        planner: a.planner,
        ..DemoOptions::default()
    };
    let record = a.record.as_ref().map(|path| RecordTo {
        path: path.clone(),
        config: packline::record::log_config(
            &opts.pack,
            serde_json::json!({
                "source": "console demo (jd-like generator)",
                "lines": opts.lines,
                "same_stream": opts.same_stream,
                "seed": opts.seed,
                "trials": opts.budget.trials,
                "budget_ms": a.budget_ms,
                "planner": a.planner.name(),
                "model_hash": model.hash(),
            }),
        ),
        cell_cm: 1.0,
    });
    // SIGTERM, SIGHUP (a dropped ssh session) and SIGINT quit as `q` does: the terminal is
    // restored and the recording finished.
    catch_stop_signals();
    let opts = DemoOptions {
        stop: Some(stop_flag()),
        ..opts
    };
    let ctx = packline::console::demo_context(models.policy.clone(), models.gopt.clone(), &opts);
    let lines = demo_lines(&ctx, &opts)?;
    let links = start(lines, &opts, record).with_context(|| match &a.record {
        Some(p) => format!("starting the lines, recording to {}", p.display()),
        None => "starting the lines".to_string(),
    })?;
    run(links, &opts).context("running the console")?;
    Ok(ExitCode::SUCCESS)
}

fn serve(a: ServeArgs) -> Result<ExitCode> {
    use packline::line::{Line, LineConfig, VecSource};
    use packline::planner::{PlannerContext, SearchOptions};
    let pack = a.pack.config()?;
    let models = a.models.load_for(pack.bin)?;
    let budget = budget_of(a.trials, a.budget_ms)?;
    let types = std::sync::Arc::new(match &models.policy {
        Ok(m) => m.item_types.clone(),
        Err(_) => packline::data::ItemTypes::from_parcels(&[], 5),
    });
    let mut lines = Vec::new();
    for id in 1..=a.lines as u32 {
        let ctx = PlannerContext {
            cfg: pack,
            seed: a.seed,
            known_items: Vec::new(),
            model: models.policy.clone(),
            lookahead_model: models.lookahead.clone(),
            gopt_model: models.gopt.clone(),
            search: SearchOptions::default(),
            lookahead: a.lookahead.max(1),
        };
        let (mode, prod, mpc) = packline::line::planners(&a.planner, &ctx)?;
        lines.push(Line::new(
            LineConfig {
                id,
                name: format!("line {id}"),
                pack,
                lookahead: a.lookahead.max(1),
                budget,
            },
            Box::new(VecSource::new(Vec::new())),
            prod,
            mpc,
            mode,
            types.clone(),
        ));
    }
    let recorder = match &a.record {
        Some(path) => {
            let config = packline::record::log_config(
                &pack,
                serde_json::json!({
                    "source": "packline serve",
                    "listen": a.listen,
                    "lines": a.lines,
                    "planner": a.planner,
                    "lookahead": a.lookahead,
                    "trials": a.trials,
                    "budget_ms": a.budget_ms,
                    "model_hash": models.policy.as_ref().map(|m| m.hash()).unwrap_or_default(),
                }),
            );
            Some(packline::record::Recorder::create(
                path, &config, a.cell_cm,
            )?)
        }
        None => None,
    };
    let (listener, addr) =
        packline::serve::bind(&a.listen).with_context(|| format!("listening on {}", a.listen))?;
    catch_stop_signals();
    println!(
        "packline serve: listening on {addr}: {} line(s), planner {}{}",
        a.lines,
        a.planner,
        a.record
            .as_ref()
            .map(|p| format!(", recording to {}", p.display()))
            .unwrap_or_default()
    );
    std::io::stdout().flush()?;
    let service = std::sync::Arc::new(packline::serve::Service::new(lines, recorder));
    service
        .run(listener, stop_flag())
        .context("serving the lines")?;
    eprintln!("stopped by a signal; the log is finished");
    Ok(ExitCode::SUCCESS)
}

fn feed(a: FeedArgs) -> Result<ExitCode> {
    use packline::serve::{FeedOptions, feed_line};
    let report = data::read_parcels(&a.stream, &a.read.options()?)?;
    for e in &report.skipped {
        eprintln!("skipped: {e}");
    }
    let parcels = std::sync::Arc::new(report.parcels);
    let opts = FeedOptions {
        rate: a.rate,
        deadline_ms: a.deadline_ms,
        duration: a.duration_s.map(std::time::Duration::from_secs_f64),
        max_placements: a.max_placements,
    };
    let lines: Vec<u32> = match a.line {
        Some(l) => vec![l],
        None => (1..=a.lines as u32).collect(),
    };
    let handles: Vec<_> = lines
        .into_iter()
        .map(|line| {
            let (addr, parcels, opts) = (a.connect.clone(), parcels.clone(), opts.clone());
            std::thread::spawn(move || feed_line(&addr, line, &parcels, &opts))
        })
        .collect();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut all_ms = Vec::new();
    let (mut missed, mut failed) = (0usize, false);
    for h in handles {
        match h.join() {
            Ok(Ok(r)) => {
                for (id, why) in &r.rejected {
                    eprintln!("line {}: parcel {id} rejected: {why}", r.line);
                }
                if a.json {
                    for b in &r.bins {
                        writeln!(out, "{b}")?;
                    }
                }
                all_ms.extend_from_slice(&r.plan_ms);
                missed += r.missed;
                summarise(&mut out, a.json, &r.summary())?;
            }
            Ok(Err(e)) => {
                eprintln!(
                    "error: feeding {} at {}: {e}",
                    a.stream.display(),
                    a.connect
                );
                failed = true;
            }
            Err(_) => failed = true,
        }
    }
    all_ms.sort_by(f64::total_cmp);
    let total = format!(
        "all lines: {} plans, round trip ms p50 {:.3} p99 {:.3} max {:.3}, {} past the deadline",
        all_ms.len(),
        packline::eval::quantile(&all_ms, 0.5),
        packline::eval::quantile(&all_ms, 0.99),
        all_ms.last().copied().unwrap_or(0.0),
        missed
    );
    summarise(&mut out, a.json, &total)?;
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn average(paths: &[PathBuf], out: &Path) -> Result<ExitCode> {
    let models = paths
        .iter()
        .map(|p| packline::policy::Model::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    let mut soup = packline::policy::Model::average(&models, &names)?;
    soup.provenance.command = std::env::args().collect::<Vec<_>>().join(" ");
    soup.save(out)
        .with_context(|| format!("writing {}", out.display()))?;
    println!(
        "wrote {} (the mean of {} models' weights)",
        out.display(),
        models.len()
    );
    Ok(ExitCode::SUCCESS)
}
