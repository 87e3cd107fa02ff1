//! `packline fit`: a site's own time-ordered log to a model set, in one command.
//!
//! The log is cut by time into train, dev and sealed parts ([`packline::data::split`]), then:
//!
//! - (a) **prior**: the policy and critic, trained on train; checked on dev against every
//!   heuristic, and trained on (more updates, a weight average, distillation from the search)
//!   where the policy packs less than one of them;
//! - (b) **critics**: search critics, the prior's network refitted on the returns of the
//!   search's own episodes drawn in runs, several seeds side by side, one core each;
//! - (c) **settings**: the plan end, its forecast K and λ chosen on dev at a fixed trial count,
//!   then the trials per decision on dev, the most that fit the line's decision time as
//!   measured on this machine (or the `--trials` given);
//! - (d) **report**: the heuristics, `policy`, `policy-reorder` and `mpc` at the chosen set,
//!   run once on the sealed tail, with intervals.
//!
//! Nothing in (a)–(c) reads the sealed part: stage (a)–(c) commands name `data/train.csv` and
//! `data/dev.csv` only, and `fit`'s test replaces the sealed rows and finds `set.json` the same
//! byte for byte.
//!
//! Each stage runs as child processes of this binary (`packline train`, `eval`, `average`) in
//! DIR, with file artefacts and a mark in `DIR/marks/` once it is done: a second run goes on
//! from the last finished stage, and a site with a cluster can run the critic seeds as jobs of
//! its own scheduler (the commands are in the manifest). Written here, not with a workflow
//! crate: the stages are a fixed chain of five, and what each needs is a file.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::args::*;
use packline::data::split::{self, Shares};

mod markdown;
mod prior;
mod report;
mod settings;
mod split_stage;

use prior::{critic_seed, stage_critics, stage_prior};
pub(crate) use report::PerWindow;
use report::stage_report;
use settings::stage_settings;
pub(crate) use settings::{Candidate, Measured};
use split_stage::stage_split;

/// The heuristics the policy must beat (all but `random`).
const HEURISTICS: [&str; 7] = [
    "lsah",
    "onlinebph",
    "macs",
    "dbl",
    "hm",
    "br-rule",
    "first-fit",
];

#[derive(Args)]
pub(crate) struct FitArgs {
    /// The site's parcel log, in time order: a CSV as `check` reads it, or an MCAP log that
    /// packline recorded (the parcels its line `--line` decided).
    #[arg(long)]
    pub(crate) log: PathBuf,
    /// The fit's folder: set.json, report.md, report.svg, manifest.json and every artefact.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// With an MCAP log: which logged line's parcels.
    #[arg(long, default_value_t = 1)]
    pub(crate) line: u32,
    /// Train / dev / sealed shares of the parcels, in percent, cut by time (at day
    /// boundaries where the log has timestamps).
    #[arg(long, default_value = "70/15/15")]
    pub(crate) split: Shares,
    /// Wall-time budget of the whole fit, report included, in seconds; each stage gets its
    /// share and the report's windows are planned to fit what is left.
    #[arg(long, default_value_t = 4800.0, value_parser = super::values::seconds)]
    pub(crate) budget_s: f64,
    /// The line's time for one decision, in ms: the searches' trials are the most whose
    /// median decision fits in 80% of it on this machine.
    #[arg(long, default_value_t = 100.0, value_parser = super::values::millis)]
    pub(crate) decision_ms: f64,
    /// A fixed search budget in trials in place of `--decision-ms` (nothing is timed; with a
    /// seed the same command gives the same set).
    #[arg(long, value_parser = super::values::trials)]
    pub(crate) trials: Option<u32>,
    /// Seed of every stage (each critic seed is derived from it).
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Cores to use (default: all).
    #[arg(long, value_parser = super::values::threads)]
    pub(crate) threads: Option<usize>,
    /// Lookahead queue length N (the current parcel included).
    #[arg(long, default_value_t = 4, value_parser = super::values::lookahead)]
    pub(crate) lookahead: usize,
    /// Parcels per evaluation window (one bin per window).
    #[arg(long, default_value_t = 100, value_parser = super::values::windows)]
    pub(crate) window: usize,
    /// PPO updates of the prior.
    #[arg(long)]
    pub(crate) prior_updates: Option<u64>,
    /// Search critics (seeds), run side by side.
    #[arg(long, value_parser = super::values::at_least_one)]
    pub(crate) critics: Option<u64>,
    /// Rounds of each critic's refit.
    #[arg(long)]
    pub(crate) critic_rounds: Option<u64>,
    /// A tiny fit, seconds a stage (for CI and a first try).
    #[arg(long)]
    pub(crate) quick: bool,
    /// Start again: remove DIR's marks, so that every stage runs.
    #[arg(long)]
    pub(crate) restart: bool,
    #[command(flatten)]
    pub(crate) read: ReadArgs,
    #[command(flatten)]
    pub(crate) pack: PackArgs,
}

/// What each stage does, from the options (`--quick` or the full fit).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
struct Plan {
    prior_updates: u64,
    /// The behaviour-cloning warm start's flags (the base prior's alone).
    bc_flags: Vec<String>,
    /// Flags of every training of the prior.
    prior_flags: Vec<String>,
    /// Extra updates of the "more updates" lever.
    more_updates: u64,
    distil_rounds: u64,
    distil_trials: u32,
    critics: u64,
    critic_rounds: u64,
    critic_flags: Vec<String>,
    teacher_trials: u32,
    /// Dev windows for the greedy planners (policy against the heuristics).
    dev_greedy_windows: usize,
    /// Dev windows for the searches.
    dev_windows: usize,
    /// The trial count the plan end and λ are chosen at.
    select_trials: u32,
    ladder: Vec<u32>,
    report_windows: [usize; 2],
    /// Shares of the budget: prior (with its levers), critics, settings; the report gets the rest.
    shares: [f64; 3],
}

impl Plan {
    fn of(a: &FitArgs) -> Plan {
        let mut p = if a.quick {
            Plan {
                prior_updates: 2,
                bc_flags: flags(&["--bc-episodes", "8"]),
                prior_flags: flags(&["--val-episodes", "4", "--episodes-per-update", "4"]),
                more_updates: 1,
                distil_rounds: 1,
                distil_trials: 4,
                critics: 2,
                critic_rounds: 2,
                critic_flags: flags(&["--episodes-per-update", "2", "--val-episodes", "2"]),
                teacher_trials: 4,
                dev_greedy_windows: 6,
                dev_windows: 4,
                select_trials: 4,
                ladder: vec![4, 8],
                report_windows: [4, 6],
                shares: [0.3, 0.3, 0.2],
            }
        } else {
            Plan {
                prior_updates: 1500,
                bc_flags: Vec::new(),
                prior_flags: Vec::new(),
                more_updates: 700,
                distil_rounds: 200,
                distil_trials: 20,
                critics: 2,
                critic_rounds: 45,
                critic_flags: flags(&["--episodes-per-update", "16", "--val-episodes", "64"]),
                teacher_trials: 50,
                dev_greedy_windows: 400,
                dev_windows: 60,
                select_trials: 30,
                ladder: vec![30, 100, 300, 1000, 3000],
                report_windows: [60, 400],
                shares: [0.38, 0.30, 0.14],
            }
        };
        if let Some(u) = a.prior_updates {
            p.prior_updates = u;
        }
        if let Some(c) = a.critics {
            p.critics = c;
        }
        if let Some(r) = a.critic_rounds {
            p.critic_rounds = r;
        }
        if let Some(t) = a.trials {
            p.ladder = vec![t];
        }
        p
    }
}

/// The flags that place a dev or sealed evaluation's windows: how many, and the queue, window
/// and seed the fit was given.
fn windows_flags(a: &FitArgs, windows: usize) -> Vec<String> {
    flags(&[
        "--limit",
        &windows.to_string(),
        "--lookahead",
        &a.lookahead.to_string(),
        "--window",
        &a.window.to_string(),
        "--seed",
        &a.seed.to_string(),
    ])
}

fn flags(f: &[&str]) -> Vec<String> {
    f.iter().map(|s| s.to_string()).collect()
}

/// One stage's record in the manifest.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub(crate) struct StageRecord {
    pub(crate) name: String,
    /// Every command the stage ran, as run in DIR.
    pub(crate) commands: Vec<String>,
    pub(crate) wall_s: f64,
    pub(crate) seed: u64,
    /// PPO updates or refit rounds the stage's training ran, where it trained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) updates: Option<u64>,
    /// What the stage found or chose.
    #[serde(default)]
    pub(crate) result: Value,
}

/// A child process of one stage: its arguments (run in DIR), the cores it gets, and the
/// training curve whose last update tells its progress.
struct Job {
    label: String,
    args: Vec<String>,
    threads: usize,
    curve: Option<PathBuf>,
}

/// A stage's progress: a bar with an ETA on a terminal, plain lines otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    stage: String,
    total: u64,
    last_line: Instant,
}

impl Progress {
    fn new(stage: &str, total: u64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total.max(1));
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg:<10} {elapsed_precise} [{bar:30}] {pos}/{len} · ETA {eta}",
                )
                .expect("a valid template")
                .progress_chars("=> "),
            );
            b.set_message(stage.to_string());
            b
        });
        if bar.is_none() {
            eprintln!("fit: stage {stage}: {total} steps");
        }
        Progress {
            bar,
            stage: stage.to_string(),
            total,
            last_line: Instant::now(),
        }
    }

    fn set(&mut self, done: u64) {
        match &self.bar {
            Some(b) => b.set_position(done),
            None if self.last_line.elapsed() > Duration::from_secs(30) => {
                eprintln!("fit: stage {}: {done}/{}", self.stage, self.total);
                self.last_line = Instant::now();
            }
            None => {}
        }
    }

    fn finish(self, wall: f64) {
        match self.bar {
            Some(b) => b.finish(),
            None => eprintln!("fit: stage {}: done in {wall:.0} s", self.stage),
        }
    }
}

/// Why the fit stopped before its end.
#[derive(Debug, thiserror::Error)]
#[error("fit stopped in stage {stage} (signal); run the same command again to go on from there")]
struct Stopped {
    stage: String,
}

struct Fit {
    dir: PathBuf,
    exe: PathBuf,
    threads: usize,
    pack_flags: Vec<String>,
    plan: Plan,
    started: Instant,
    budget_s: f64,
    manifest: Value,
    /// Whether a stage was cut by the budget (then the same command may give another set).
    cut_by_budget: bool,
}

impl Fit {
    fn mark_path(&self, name: &str) -> PathBuf {
        self.dir.join("marks").join(format!("{name}.json"))
    }

    fn done(&self, name: &str) -> Option<StageRecord> {
        let text = std::fs::read_to_string(self.mark_path(name)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Whether the stage was done by an earlier run of the same fit (then it is not run again).
    fn resumed(&self, name: &str) -> bool {
        let done = self.done(name).is_some();
        if done {
            eprintln!("fit: stage {name}: done before (marks/{name}.json), going on");
        }
        done
    }

    fn mark(&mut self, rec: &StageRecord) -> Result<()> {
        write_atomic(
            &self.mark_path(&rec.name),
            &serde_json::to_string_pretty(rec)?,
        )?;
        let stages = self.manifest["stages"]
            .as_object_mut()
            .ok_or_else(|| anyhow!("manifest: no stages"))?;
        stages.insert(rec.name.clone(), serde_json::to_value(rec)?);
        self.save_manifest()
    }

    fn save_manifest(&mut self) -> Result<()> {
        self.manifest["cut_by_budget"] = json!(self.cut_by_budget);
        write_atomic(
            &self.dir.join("manifest.json"),
            &serde_json::to_string_pretty(&self.manifest)?,
        )
    }

    fn left_s(&self) -> f64 {
        self.budget_s - self.started.elapsed().as_secs_f64()
    }

    /// Runs the jobs side by side and waits for all; a stop signal is passed on to them, and
    /// the fit then stops without marking the stage.
    fn run(&self, stage: &str, jobs: &[Job], progress: &mut Progress) -> Result<f64> {
        use std::process::{Command, Stdio};
        let t0 = Instant::now();
        std::fs::create_dir_all(self.dir.join("logs"))?;
        let mut children = Vec::new();
        for j in jobs {
            let log = std::fs::File::create(self.dir.join("logs").join(format!("{}.log", j.label)))
                .with_context(|| format!("creating {}/logs/{}.log", self.dir.display(), j.label))?;
            let mut cmd = Command::new(&self.exe);
            cmd.current_dir(&self.dir)
                .args(&j.args)
                .env("RAYON_NUM_THREADS", j.threads.to_string())
                .stdin(Stdio::null())
                .stdout(log.try_clone()?)
                .stderr(log);
            // The child ends with the fit, even after a kill -9 of the fit.
            unsafe {
                use std::os::unix::process::CommandExt;
                cmd.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                    Ok(())
                });
            }
            children.push(
                cmd.spawn()
                    .with_context(|| format!("starting {} {}", self.exe.display(), j.label))?,
            );
        }
        let mut status = vec![None; children.len()];
        let mut signalled = false;
        loop {
            for (k, c) in children.iter_mut().enumerate() {
                if status[k].is_none() {
                    status[k] = c.try_wait()?;
                }
            }
            if status.iter().all(Option::is_some) {
                break;
            }
            if stop_flag().load(Ordering::Relaxed) && !signalled {
                for c in &children {
                    unsafe {
                        libc::kill(c.id() as i32, libc::SIGTERM);
                    }
                }
                signalled = true;
            }
            // Training jobs count their updates; an evaluation's step is counted by its caller.
            if jobs.iter().any(|j| j.curve.is_some()) {
                let done: u64 = jobs
                    .iter()
                    .filter_map(|j| j.curve.as_ref())
                    .map(|c| last_update(&self.dir.join(c)))
                    .sum();
                progress.set(done);
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        if stop_flag().load(Ordering::Relaxed) {
            return Err(Stopped {
                stage: stage.to_string(),
            }
            .into());
        }
        for (j, s) in jobs.iter().zip(&status) {
            let s = s.expect("every child waited for");
            if !s.success() {
                let log = self.dir.join("logs").join(format!("{}.log", j.label));
                let tail = std::fs::read_to_string(&log).unwrap_or_default();
                let tail: Vec<&str> = tail.lines().rev().take(5).collect();
                bail!(
                    "stage {stage}: `packline {}` failed ({s}); its log {}:\n{}",
                    j.args.join(" "),
                    log.display(),
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                );
            }
        }
        Ok(t0.elapsed().as_secs_f64())
    }

    fn job(&self, label: &str, args: Vec<String>, threads: usize, curve: Option<&str>) -> Job {
        Job {
            label: label.to_string(),
            args,
            threads,
            curve: curve.map(PathBuf::from),
        }
    }

    /// `packline eval` on `part` of the log (`dev` or `sealed`), its report read back.
    fn eval_args(
        &self,
        part: &str,
        methods: &[&str],
        models: &[String],
        rest: &[String],
        json_out: &str,
    ) -> Vec<String> {
        let mut v = flags(&[
            "eval",
            "--stream",
            &format!("data/{part}.csv"),
            "--train",
            "data/train.csv",
            "--methods",
            &methods.join(","),
            "--json",
            json_out,
            "--threads",
            &self.threads.to_string(),
        ]);
        v.extend(models.iter().cloned());
        v.extend(rest.iter().cloned());
        v.extend(self.pack_flags.iter().cloned());
        v
    }

    fn command_line(args: &[String]) -> String {
        let mut s = String::from("packline");
        for a in args {
            s.push(' ');
            s.push_str(a);
        }
        s
    }
}

/// The last update a training curve reached (0 before its first row).
fn last_update(curve: &Path) -> u64 {
    std::fs::read_to_string(curve)
        .ok()
        .and_then(|t| {
            t.lines()
                .last()
                .and_then(|l| l.split(',').nth(1))
                .and_then(|u| u.parse().ok())
        })
        .unwrap_or(0)
}

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// One method's line of an eval report.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub(crate) struct MethodLine {
    pub(crate) name: String,
    pub(crate) utilization: f64,
    pub(crate) items: f64,
    pub(crate) ms: f64,
    pub(crate) trials: f64,
}

fn read_report(path: &Path) -> Result<(Vec<MethodLine>, usize)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let v: Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let methods = v["methods"]
        .as_array()
        .ok_or_else(|| anyhow!("{}: field `methods`: missing", path.display()))?
        .iter()
        .map(|m| MethodLine {
            name: m["name"].as_str().unwrap_or("").to_string(),
            utilization: m["overall"]["utilization"].as_f64().unwrap_or(0.0),
            items: m["overall"]["items"].as_f64().unwrap_or(0.0),
            ms: m["ms_per_decision"]["median"].as_f64().unwrap_or(0.0),
            trials: m["trials_per_decision"].as_f64().unwrap_or(0.0),
        })
        .collect();
    Ok((methods, v["windows"].as_u64().unwrap_or(0) as usize))
}

fn util_of(lines: &[MethodLine], name: &str) -> f64 {
    lines
        .iter()
        .find(|m| m.name == name)
        .map(|m| m.utilization)
        .unwrap_or(0.0)
}

/// The best heuristic of a report: its name and utilization.
fn best_heuristic(lines: &[MethodLine]) -> (String, f64) {
    lines
        .iter()
        .filter(|m| HEURISTICS.contains(&m.name.as_str()))
        .max_by(|a, b| a.utilization.total_cmp(&b.utilization))
        .map(|m| (m.name.clone(), m.utilization))
        .unwrap_or_default()
}

/// The flags of the packing and reading options, for the stages' commands.
fn pack_flags(a: &FitArgs) -> Vec<String> {
    let p = &a.pack;
    let mut v = vec![
        "--bin".to_string(),
        p.bin.to_string(),
        "--setting".into(),
        p.setting.to_string(),
        "--stability".into(),
        p.stability.to_string(),
        "--orientations".into(),
        p.orientations.to_string(),
        "--gripper".into(),
        format!("{}x{}", p.gripper.0, p.gripper.1),
        "--margin".into(),
        p.margin.to_string(),
        "--candidate-cap".into(),
        p.candidate_cap.to_string(),
        "--units".into(),
        match a.read.units {
            packline::data::Units::Cm => "cm".into(),
            packline::data::Units::Mm => "mm".into(),
        },
        "--cell-cm".into(),
        a.read.cell_cm.to_string(),
        "--max-parcels".into(),
        a.read.max_parcels.to_string(),
    ];
    if a.read.skip_bad_rows {
        v.push("--skip-bad-rows".into());
    }
    v
}

/// The options that decide the fit's artefacts: a second run on DIR must give the same.
fn options_of(a: &FitArgs, plan: &Plan) -> Value {
    json!({
        "split": a.split,
        "decision_ms": if a.trials.is_some() { Value::Null } else { json!(a.decision_ms) },
        "trials": a.trials,
        "seed": a.seed,
        "lookahead": a.lookahead,
        "window": a.window,
        "line": a.line,
        "quick": a.quick,
        "pack": pack_flags(a).join(" "),
        "plan": plan,
    })
}

pub(crate) fn exec(a: FitArgs) -> Result<ExitCode> {
    catch_stop_signals();
    match fit(&a) {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) if e.downcast_ref::<Stopped>().is_some() => {
            eprintln!("packline: {e}");
            Ok(ExitCode::from(130))
        }
        Err(e) => Err(e),
    }
}

fn fit(a: &FitArgs) -> Result<()> {
    let pack = a.pack.config()?;
    let plan = Plan::of(a);
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    std::fs::create_dir_all(a.out.join("data"))
        .with_context(|| format!("creating {}", a.out.display()))?;
    if a.restart {
        let _ = std::fs::remove_dir_all(a.out.join("marks"));
    }
    let options = options_of(a, &plan);
    let manifest_path = a.out.join("manifest.json");
    let old: Option<Value> = std::fs::read_to_string(&manifest_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let log_hash = file_hash(&a.log)?;
    let mut manifest = match old {
        Some(m) if a.out.join("marks").exists() => {
            if m["log"]["sha256"] != json!(log_hash) {
                bail!(
                    "{} was fitted on another log (sha256 {}, this one {log_hash}): give another --out, or --restart",
                    a.out.display(),
                    m["log"]["sha256"].as_str().unwrap_or("?")
                );
            }
            if m["options"] != options {
                bail!(
                    "{} was fitted with other options ({}); give the same ones to go on, another --out, or --restart",
                    a.out.display(),
                    differing(&m["options"], &options).join(", ")
                );
            }
            m
        }
        _ => json!({
            "format": "packline-fit/1",
            "packline": env!("CARGO_PKG_VERSION"),
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "log": {"path": a.log.display().to_string(), "sha256": log_hash},
            "options": options,
            "stages": {},
        }),
    };
    manifest["budget_s"] = json!(a.budget_s);
    manifest["threads"] = json!(threads);
    let mut f = Fit {
        dir: a.out.clone(),
        exe: std::env::current_exe().context("finding the packline binary")?,
        threads,
        pack_flags: pack_flags(a),
        plan,
        started: Instant::now(),
        budget_s: a.budget_s,
        manifest,
        cut_by_budget: false,
    };
    f.save_manifest()?;
    stage_split(&mut f, a, &pack)?;
    stage_prior(&mut f, a)?;
    stage_critics(&mut f, a)?;
    stage_settings(&mut f, a)?;
    stage_report(&mut f, a)?;
    println!(
        "wrote {}/set.json, report.md, report.svg and manifest.json ({:.0} s)",
        a.out.display(),
        f.started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The keys of two JSON objects whose values differ.
fn differing(a: &Value, b: &Value) -> Vec<String> {
    let mut keys: Vec<String> = Vec::new();
    if let (Some(x), Some(y)) = (a.as_object(), b.as_object()) {
        for k in x.keys().chain(y.keys()) {
            if x.get(k) != y.get(k) && !keys.contains(k) {
                keys.push(k.clone());
            }
        }
    }
    keys
}

fn file_hash(path: &Path) -> Result<String> {
    use sha2::Digest;
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(format!("{:x}", sha2::Sha256::digest(&bytes)))
}
