//! `packline eval`: planners under the paper's protocol.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

use super::args::*;

#[derive(Args)]
pub(crate) struct EvalArgs {
    /// The parcel stream (CSV).
    #[arg(long)]
    pub(crate) stream: PathBuf,
    /// The training stream whose item types define Shift (default: the item-type table of the
    /// model's own training data, the one the Shift-Aware prior uses).
    #[arg(long)]
    pub(crate) train: Option<PathBuf>,
    /// Define Shift by the evaluated stream's own item types (rare within the stream), not by
    /// the training data.
    #[arg(long, conflicts_with = "train")]
    pub(crate) shift_from_stream: bool,
    /// Comma-separated planner names.
    #[arg(long, value_delimiter = ',', required = true, value_parser = super::values::planner_name())]
    pub(crate) methods: Vec<String>,
    /// Parcels per window (one bin per window).
    #[arg(long, default_value_t = 100, value_parser = super::values::windows)]
    pub(crate) window: usize,
    #[arg(long, default_value_t = 1, value_parser = super::values::windows)]
    pub(crate) stride: usize,
    /// Evaluate this many evenly spaced windows.
    #[arg(long, value_parser = super::values::windows)]
    pub(crate) limit: Option<usize>,
    #[command(flatten)]
    pub(crate) plan: PlanArgs,
    /// Write the report as JSON.
    #[arg(long)]
    pub(crate) json: Option<PathBuf>,
    /// Write DIR/METHOD.csv with every placement.
    #[arg(long)]
    pub(crate) placements: Option<PathBuf>,
    /// Write one CSV row per method and window: utilization, items, upper bound, whether the
    /// window is in Shift.
    #[arg(long)]
    pub(crate) per_window: Option<PathBuf>,
    /// Compare every other method with this one, window by window, with a bootstrap interval
    /// (default: `policy` when it is among the methods).
    #[arg(long, value_parser = super::values::planner_name())]
    pub(crate) against: Option<String>,
    /// The time sweep: run the searches among --methods again at each of these ms a decision
    /// (anytime search, no trial cap), each step against the one before it window by window,
    /// and print the table (e.g. `--pareto 3,10,30,100`). With --threads 1 each decision has a
    /// core to itself, as on a line.
    #[arg(long, value_delimiter = ',', value_parser = super::values::millis)]
    pub(crate) pareto: Vec<f64>,
    /// With --pareto: write the figure, utilization over ms a decision (log scale), every
    /// method at --trials / --budget-ms a point (BPP-k and the policy among them), each
    /// search's sweep a line.
    #[arg(long, requires = "pareto", value_name = "FILE.svg")]
    pub(crate) pareto_svg: Option<PathBuf>,
    /// With --pareto: write the sweep as JSON.
    #[arg(long, requires = "pareto", value_name = "FILE.json")]
    pub(crate) pareto_json: Option<PathBuf>,
    /// Worker threads (default: all cores). The numbers do not depend on it.
    #[arg(long, value_parser = super::values::threads)]
    pub(crate) threads: Option<usize>,
    /// Familiarity α for the Shift-Aware prior.
    #[arg(long, default_value = "calibrated")]
    pub(crate) alpha: packline::planner::AlphaMode,
    /// Familiarity window w: α at a node is taken over the w parcels from its depth on (cut at
    /// the queue's end) [default: 3].
    #[arg(long, value_parser = super::values::alpha_window)]
    pub(crate) alpha_window: Option<usize>,
    /// Exploration constant c of the searches (see --q-norm for the scale of Q it meets).
    #[arg(long, value_parser = super::values::c_puct)]
    pub(crate) c_puct: Option<f64>,
    /// Weight λ of the wasted-space penalty, for every search (default: for the MPC searches 0.5
    /// in Virtual and 0.25 in Realistic; 0, the plain volume reward, for random-walk, rtdp, bfs
    /// and policy-reorder).
    #[arg(long, value_parser = super::values::lambda)]
    pub(crate) lambda: Option<f64>,
    /// How Q is scaled before the exploration term (default tree).
    #[arg(long)]
    pub(crate) q_norm: Option<packline::planner::QNorm>,
    /// Q of an unvisited child (default parent).
    #[arg(long)]
    pub(crate) fpu: Option<packline::planner::Fpu>,
    /// How the MPC searches value a leaf short of the queue's end (default rollout; mcts always
    /// uses the critic).
    #[arg(long)]
    pub(crate) leaf: Option<packline::planner::LeafValue>,
    /// How the MCTS searches choose the move (default visits).
    #[arg(long)]
    pub(crate) choose: Option<packline::planner::Choose>,
    /// Trials per round of the MCTS searches: leaves built and valued together (1: sequential).
    #[arg(long, value_parser = super::values::batch)]
    pub(crate) batch: Option<usize>,
    /// States `bfs` may build per decision; it refuses to start above it.
    #[arg(long, value_parser = super::values::at_least_one)]
    pub(crate) bfs_max_states: Option<u64>,
    /// Do not reuse the chosen subtree at the next decision.
    #[arg(long)]
    pub(crate) no_reuse: bool,
    /// Keep the reused subtree's visit statistics and count its visits towards the trials
    /// (fewer new trials per decision; off by default, measured in docs/lab/2026-12-24-results.md).
    #[arg(long, conflicts_with = "no_reuse")]
    pub(crate) keep_visits: bool,
    #[command(flatten)]
    pub(crate) models: ModelArgs,
    #[command(flatten)]
    pub(crate) read: ReadArgs,
    #[command(flatten)]
    pub(crate) pack: PackArgs,
}

pub(crate) fn exec(a: EvalArgs) -> Result<ExitCode> {
    use packline::eval::{
        EvalConfig, evaluate, render_table, write_json, write_per_window, write_placements,
    };
    if let Some(m) = a.against.as_ref().filter(|m| !a.methods.contains(m)) {
        anyhow::bail!(
            "--against {m}: not among --methods ({}); the comparison needs its windows",
            a.methods.join(",")
        );
    }
    let against = a.against.clone().or_else(|| {
        a.methods
            .iter()
            .any(|m| m == "policy")
            .then(|| "policy".into())
    });
    let pack = a.pack.config()?;
    let stream = load_stream(&a.stream, &a.read, &pack)?;
    let budget = a.plan.budget();
    let models = a.models.load_for(pack.bin)?;
    let defaults = a.plan.search(pack.setting, &models);
    let plan_end = plan_end_flags(&defaults.end);
    let cfg = EvalConfig {
        pack,
        window: a.window,
        stride: a.stride,
        limit: a.limit,
        lookahead: a.plan.lookahead.max(1),
        budget,
        seed: a.plan.seed,
        search: packline::planner::SearchOptions {
            alpha: a.alpha,
            window: a.alpha_window.unwrap_or(defaults.window),
            c_puct: a.c_puct.unwrap_or(defaults.c_puct),
            lambda: a.lambda.unwrap_or(defaults.lambda),
            alt_lambda: a.lambda.unwrap_or(defaults.alt_lambda),
            q_norm: a.q_norm.unwrap_or(defaults.q_norm),
            fpu: a.fpu.unwrap_or(defaults.fpu),
            leaf: a.leaf.unwrap_or(defaults.leaf),
            choose: a.choose.unwrap_or(defaults.choose),
            batch: a.batch.unwrap_or(defaults.batch).max(1),
            bfs_max_states: a.bfs_max_states.unwrap_or(defaults.bfs_max_states),
            reuse: !a.no_reuse,
            keep_visits: a.keep_visits,
            ..defaults
        },
        against,
        ..Default::default()
    };
    // Shift is "unlikely under the training data": --train's table, else the model's own.
    let train = a
        .train
        .as_ref()
        .map(|t| load_stream(t, &a.read, &pack))
        .transpose()?;
    let from = match (&train, a.shift_from_stream, &models.policy) {
        (Some(t), _, _) => packline::eval::ShiftFrom::Train(
            t,
            a.train
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
        ),
        (None, false, Ok(m)) => packline::eval::ShiftFrom::Model(m, a.models.model_name()),
        (None, asked, _) => packline::eval::ShiftFrom::Stream {
            name: a.stream.display().to_string(),
            asked,
        },
    };
    let (table, known) = packline::eval::shift_table(&stream, from, &pack);
    let mut cfg = cfg;
    let progress =
        super::progress::Runs::start(cfg.runs(stream.len(), a.methods.len()), "windows × methods");
    cfg.progress = progress.as_ref().map(|p| p.counter());
    let run = || evaluate(&stream, &table, &known, &a.methods, &cfg, &models);
    let pool = match a.threads {
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n.max(1))
                .build()
                .context("starting worker threads")?,
        ),
        None => None,
    };
    let mut report = match &pool {
        Some(p) => p.install(run)?,
        None => run()?,
    };
    drop(progress);
    report.critic = models.critic_source.clone();
    report.plan_end = plan_end;
    super::stdout::print(&render_table(&report))?;
    if let Some(path) = &a.json {
        write_json(&report, path).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(dir) = &a.placements {
        write_placements(&report, &stream, dir)
            .with_context(|| format!("writing placements to {}", dir.display()))?;
    }
    if let Some(path) = &a.per_window {
        write_per_window(&report, path).with_context(|| format!("writing {}", path.display()))?;
    }
    if !a.pareto.is_empty() {
        pareto(&a, &report, &pool, || {
            let searches: Vec<String> = a
                .methods
                .iter()
                .filter(|m| {
                    m.parse::<packline::planner::PlannerKind>()
                        .is_ok_and(|k| k.is_search())
                })
                .cloned()
                .collect();
            packline::eval::sweep::time_sweep(
                &stream, &table, &known, &searches, &a.pareto, &cfg, &models,
            )
        })?;
    }
    let violations: usize = report.methods.iter().map(|m| m.violations).sum();
    if violations > 0 {
        eprintln!("packline eval: the verifier found {violations} violations");
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

/// `--pareto`: the time sweep's table, and its figure and JSON where asked.
fn pareto(
    a: &EvalArgs,
    report: &packline::eval::EvalReport,
    pool: &Option<rayon::ThreadPool>,
    sweep: impl FnOnce() -> Result<Vec<packline::eval::sweep::Sweep>, packline::planner::PlannerError>
    + Send,
) -> Result<()> {
    use packline::eval::figure::{Point, Series, pareto_svg};
    let sweeps = match pool {
        Some(p) => p.install(sweep)?,
        None => sweep()?,
    };
    if sweeps.is_empty() {
        anyhow::bail!(
            "--pareto: none of --methods ({}) searches; the sweep times the searches (mpc, bfs, …)",
            a.methods.join(",")
        );
    }
    super::stdout::print(&packline::eval::sweep::render_sweep(&sweeps))?;
    if let Some(path) = &a.pareto_svg {
        let points: Vec<Point> = report
            .methods
            .iter()
            .map(|m| Point {
                name: m.name.clone(),
                ms: m.ms_per_decision.median,
                utilization: m.overall.utilization,
            })
            .collect();
        let series: Vec<Series> = sweeps
            .iter()
            .map(|s| Series {
                name: s.method.clone(),
                points: s
                    .steps
                    .iter()
                    .map(|st| {
                        (
                            st.report.ms_per_decision.median,
                            st.report.overall.utilization,
                        )
                    })
                    .collect(),
            })
            .collect();
        let title = format!(
            "Utilization over ms a decision: {} ({} windows)",
            a.stream.display(),
            report.windows
        );
        std::fs::write(path, pareto_svg(&title, &points, &series))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &a.pareto_json {
        let text = serde_json::to_string_pretty(&sweeps)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
