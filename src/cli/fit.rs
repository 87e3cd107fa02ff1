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

/// Stage 0: the log as CSV, cut into data/train.csv, data/dev.csv, data/sealed.csv.
fn stage_split(f: &mut Fit, a: &FitArgs, pack: &packline::packing::PackConfig) -> Result<()> {
    if f.resumed("split") {
        return Ok(());
    }
    let t0 = Instant::now();
    // An MCAP log: the parcels its line decided, as CSV (no timestamps: no day boundaries).
    let csv_path = if packline::record::is_log(&a.log) {
        let (parcels, stopped) = packline::record::logged_line(&a.log, a.line)?;
        if let Some(stop) = stopped {
            eprintln!(
                "{}: read up to byte {} ({}); fitting on what was read",
                a.log.display(),
                stop.offset,
                stop.reason
            );
        }
        let path = f.dir.join("data/log.csv");
        let mut w = csv::Writer::from_path(&path)?;
        w.write_record(["id", "length_cm", "width_cm", "height_cm"])?;
        for p in &parcels {
            let cm = |c: u16| format!("{}", c as f64 * a.read.cell_cm);
            w.write_record([p.id.clone(), cm(p.dims.l), cm(p.dims.w), cm(p.dims.h)])?;
        }
        w.flush()?;
        path
    } else {
        a.log.clone()
    };
    // Every parcel checked as the stages will read them (bad rows are named here, first).
    let report = packline::data::read_parcels(&csv_path, &a.read.options()?)?;
    let oversized =
        packline::data::oversized(&report.parcels, |d| pack.bin.admits(d, pack.orientations));
    if let Some(first) = oversized.first()
        && !a.read.skip_bad_rows
    {
        bail!(
            "{first} (and {} more such parcels; --skip-bad-rows drops them)",
            oversized.len() - 1
        );
    }
    // Parcels that fit the bin, per parcel's line (an oversized one is dropped, as the stages'
    // readers drop it under --skip-bad-rows).
    let mut fitting: std::collections::HashMap<u64, usize> = Default::default();
    for p in &report.parcels {
        if pack.bin.admits(p.dims, pack.orientations) {
            *fitting.entry(p.origin.line).or_default() += 1;
        }
    }
    let bytes = std::fs::read(&csv_path)?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(&bytes[..]);
    let header: Vec<String> = rdr
        .byte_headers()
        .with_context(|| format!("{}: reading the header", csv_path.display()))?
        .iter()
        .map(|h| String::from_utf8_lossy(h).trim().to_string())
        .collect();
    let tcol = split::time_column(header.iter().map(String::as_str));
    let mut rows = Vec::new();
    let mut offsets = Vec::new();
    let mut lines = Vec::new();
    let mut times = Vec::new();
    let mut rec = csv::ByteRecord::new();
    // The k-th record here is the reader's k-th row (its line numbers are the reader's, which
    // reads CRLF files as LF ones).
    let mut read = report.row_parcels.iter();
    loop {
        let pos = rdr.position().clone();
        if !rdr
            .read_byte_record(&mut rec)
            .with_context(|| format!("{}: row {}", csv_path.display(), rows.len() + 1))?
        {
            break;
        }
        let (line, _) = read.next().copied().ok_or_else(|| {
            anyhow!(
                "{}: row {}: not among the rows the parcel reader read",
                csv_path.display(),
                rows.len() + 1
            )
        })?;
        let stamp = tcol
            .and_then(|c| rec.get(c))
            .map(|b| String::from_utf8_lossy(b).to_string())
            .unwrap_or_default();
        rows.push(split::Row {
            parcels: fitting.get(&line).copied().unwrap_or(0),
            day: tcol.and_then(|_| split::day_of(&stamp)),
        });
        offsets.push(rec.position().map_or(pos.byte(), |p| p.byte()) as usize);
        lines.push(line);
        times.push(stamp);
    }
    let cuts = split::cuts(&rows, a.split)
        .map_err(|why| anyhow!("{}: cannot split: {why}", csv_path.display()))?;
    let header_end = *offsets.first().unwrap_or(&bytes.len());
    let bounds = [0, cuts[0].row, cuts[1].row, rows.len()];
    // Dev and sealed each hold at least one window (and train two), or the dev choices and the
    // sealed report would rest on nothing.
    let need = a.window + a.lookahead;
    for (k, name) in ["train", "dev", "sealed"].into_iter().enumerate() {
        let got: usize = rows[bounds[k]..bounds[k + 1]]
            .iter()
            .map(|r| r.parcels)
            .sum();
        let least = if k == 0 { 2 * need } else { need };
        if got < least {
            bail!(
                "{}: {} parcels that fit the bin, so the {name} part ({}% of them) holds {got}; a fit needs at least {least} there (--window {} + --lookahead {}{}): give a longer log, or a smaller --window",
                csv_path.display(),
                rows.iter().map(|r| r.parcels).sum::<usize>(),
                [a.split.train, a.split.dev, a.split.sealed][k] * 100.0,
                a.window,
                a.lookahead,
                if k == 0 { ", twice" } else { "" }
            );
        }
    }
    let mut parts = Vec::new();
    for (k, name) in ["train", "dev", "sealed"].into_iter().enumerate() {
        let (lo, hi) = (bounds[k], bounds[k + 1]);
        let start = offsets[lo];
        let end = offsets.get(hi).copied().unwrap_or(bytes.len());
        let mut out = bytes[..header_end].to_vec();
        out.extend_from_slice(&bytes[start..end]);
        if !out.ends_with(b"\n") {
            out.push(b'\n');
        }
        std::fs::write(f.dir.join(format!("data/{name}.csv")), &out)?;
        let parcels: usize = rows[lo..hi].iter().map(|r| r.parcels).sum();
        parts.push(json!({
            "part": name,
            "file": format!("data/{name}.csv"),
            "rows": hi - lo,
            "parcels": parcels,
            "first_line": lines[lo],
            "last_line": lines[hi - 1],
            "first_time": (!times[lo].is_empty()).then(|| times[lo].clone()),
            "last_time": (!times[hi - 1].is_empty()).then(|| times[hi - 1].clone()),
        }));
    }
    let rec = StageRecord {
        name: "split".into(),
        commands: vec![],
        wall_s: t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: None,
        result: json!({
            "time_column": tcol.map(|c| header[c].clone()),
            "cuts": [
                {"before_line": lines[cuts[0].row], "at_day_boundary": cuts[0].at_day},
                {"before_line": lines[cuts[1].row], "at_day_boundary": cuts[1].at_day},
            ],
            "parts": parts,
            "rows": rows.len(),
            "parcels": rows.iter().map(|r| r.parcels).sum::<usize>(),
        }),
    };
    eprintln!(
        "fit: split {} rows into train / dev / sealed at lines {} and {}{}",
        rows.len(),
        lines[cuts[0].row],
        lines[cuts[1].row],
        if cuts[0].at_day && cuts[1].at_day {
            " (day boundaries)"
        } else {
            ""
        }
    );
    f.mark(&rec)
}

/// Stage (a): the prior, and the levers that lift it where it packs less than a heuristic.
fn stage_prior(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("prior") {
        return Ok(());
    }
    let t0 = Instant::now();
    let budget = f.budget_s * f.plan.shares[0];
    let mut commands = Vec::new();
    // The base training has its own mark: it is the stage's long part. Its wall time counts
    // once: in `t0`'s when it runs now, from its mark when an earlier run did it.
    let earlier = f.done("prior-base");
    let base_before = earlier.as_ref().map_or(0.0, |r| r.wall_s);
    let base = match earlier {
        Some(r) => r,
        None => {
            let mut args = flags(&[
                "train",
                "--train",
                "data/train.csv",
                "--out",
                "prior-base.json",
                "--updates",
                &f.plan.prior_updates.to_string(),
                "--budget-s",
                &format!("{:.0}", (budget * 0.8).max(1.0)),
                "--seed",
                &a.seed.to_string(),
            ]);
            args.extend(f.plan.bc_flags.iter().cloned());
            args.extend(f.plan.prior_flags.iter().cloned());
            args.extend(f.pack_flags.iter().cloned());
            let mut p = Progress::new("prior", f.plan.prior_updates);
            let job = f.job(
                "prior-base",
                args.clone(),
                f.threads,
                Some("prior-base.curve.csv"),
            );
            let wall = f.run("prior", &[job], &mut p)?;
            p.finish(wall);
            let updates = last_update(&f.dir.join("prior-base.curve.csv"));
            if updates < f.plan.prior_updates {
                f.cut_by_budget = true;
            }
            let rec = StageRecord {
                name: "prior-base".into(),
                commands: vec![Fit::command_line(&args)],
                wall_s: wall,
                seed: a.seed,
                updates: Some(updates),
                result: json!({}),
            };
            f.mark(&rec)?;
            rec
        }
    };
    commands.extend(base.commands.iter().cloned());
    // Policy against every heuristic (and reordering, timed for the report's plan) on dev.
    let mut methods: Vec<&str> = HEURISTICS.to_vec();
    methods.extend(["policy", "policy-reorder"]);
    let limit = f.plan.dev_greedy_windows.to_string();
    let rest = flags(&[
        "--limit",
        &limit,
        "--lookahead",
        &a.lookahead.to_string(),
        "--window",
        &a.window.to_string(),
        "--seed",
        &a.seed.to_string(),
    ]);
    let check = f.eval_args(
        "dev",
        &methods,
        &flags(&["--model", "prior-base.json"]),
        &rest,
        "marks/dev-prior-base.json",
    );
    let mut p = Progress::new("prior-dev", 1);
    f.run(
        "prior",
        &[f.job("dev-prior-base", check.clone(), f.threads, None)],
        &mut p,
    )?;
    p.finish(0.0);
    commands.push(Fit::command_line(&check));
    let (lines, _) = read_report(&f.dir.join("marks/dev-prior-base.json"))?;
    let (heur, heur_u) = best_heuristic(&lines);
    let mut candidates = vec![("prior-base.json".to_string(), util_of(&lines, "policy"))];
    let mut levers = Vec::new();
    let base_wall = base.wall_s.max(1.0);
    let per_update = base_wall / base.updates.unwrap_or(1).max(1) as f64;
    // The first of equals: a lever that packs no more is not taken.
    let best = |c: &[(String, f64)]| {
        c.iter()
            .rev()
            .max_by(|x, y| x.1.total_cmp(&y.1))
            .cloned()
            .expect("the base prior")
    };
    // The levers, in order, each only while the policy is still behind and time is left.
    let policy_dev = |f: &Fit, model: &str, label: &str, cmds: &mut Vec<String>| -> Result<f64> {
        let out = format!("marks/dev-{label}.json");
        let args = f.eval_args("dev", &["policy"], &flags(&["--model", model]), &rest, &out);
        let mut p = Progress::new(&format!("dev-{label}"), 1);
        f.run(
            "prior",
            &[f.job(&format!("dev-{label}"), args.clone(), f.threads, None)],
            &mut p,
        )?;
        p.finish(0.0);
        cmds.push(Fit::command_line(&args));
        Ok(util_of(&read_report(&f.dir.join(out))?.0, "policy"))
    };
    let spent = |t0: &Instant| t0.elapsed().as_secs_f64();
    if best(&candidates).1 < heur_u {
        // 1. More updates: PPO on from the base, its weights averaged over the updates.
        let more = f.plan.more_updates;
        if spent(&t0) + per_update * more as f64 <= budget {
            let mut args = flags(&[
                "train",
                "--train",
                "data/train.csv",
                "--init",
                "prior-base.json",
                "--out",
                "prior-more.json",
                "--updates",
                &more.to_string(),
                "--ema",
                "0.99",
                "--budget-s",
                &format!("{:.0}", (budget - spent(&t0)).max(1.0)),
                "--seed",
                &(a.seed + 1).to_string(),
            ]);
            args.extend(f.plan.prior_flags.iter().cloned());
            args.extend(f.pack_flags.iter().cloned());
            let mut p = Progress::new("prior-more", more);
            f.run(
                "prior",
                &[f.job(
                    "prior-more",
                    args.clone(),
                    f.threads,
                    Some("prior-more.curve.csv"),
                )],
                &mut p,
            )?;
            p.finish(0.0);
            commands.push(Fit::command_line(&args));
            let u = policy_dev(f, "prior-more.json", "prior-more", &mut commands)?;
            levers.push(json!({"lever": "more updates", "updates": more, "model": "prior-more.json", "dev_policy": u}));
            candidates.push(("prior-more.json".into(), u));
            // 2. Weight averaging of the base and the longer run.
            if best(&candidates).1 < heur_u {
                let args = flags(&[
                    "average",
                    "prior-base.json",
                    "prior-more.json",
                    "--out",
                    "prior-soup.json",
                ]);
                let mut p = Progress::new("prior-soup", 1);
                f.run(
                    "prior",
                    &[f.job("prior-soup", args.clone(), 1, None)],
                    &mut p,
                )?;
                p.finish(0.0);
                commands.push(Fit::command_line(&args));
                let u = policy_dev(f, "prior-soup.json", "prior-soup", &mut commands)?;
                levers.push(json!({"lever": "weight averaging", "model": "prior-soup.json", "dev_policy": u}));
                candidates.push(("prior-soup.json".into(), u));
            }
        } else {
            levers.push(
                json!({"lever": "more updates", "skipped": "no time left in the stage's budget"}),
            );
            f.cut_by_budget = true;
        }
        // 3. Distillation from the search over the best so far (DAgger, the search labels).
        if best(&candidates).1 < heur_u && spent(&t0) < budget * 0.85 {
            let from = best(&candidates).0;
            let mut args = flags(&[
                "train",
                "--train",
                "data/train.csv",
                "--init",
                &from,
                "--teacher",
                &from,
                "--teacher-search",
                &f.plan.distil_trials.to_string(),
                "--teacher-lookahead",
                &a.lookahead.to_string(),
                "--dagger",
                &f.plan.distil_rounds.to_string(),
                "--updates",
                "0",
                "--episodes-per-update",
                "16",
                "--out",
                "prior-distil.json",
                "--budget-s",
                &format!("{:.0}", (budget - spent(&t0)).max(1.0)),
                "--seed",
                &(a.seed + 2).to_string(),
            ]);
            args.extend(f.pack_flags.iter().cloned());
            let mut p = Progress::new("prior-distil", f.plan.distil_rounds);
            f.run(
                "prior",
                &[f.job(
                    "prior-distil",
                    args.clone(),
                    f.threads,
                    Some("prior-distil.curve.csv"),
                )],
                &mut p,
            )?;
            p.finish(0.0);
            commands.push(Fit::command_line(&args));
            let u = policy_dev(f, "prior-distil.json", "prior-distil", &mut commands)?;
            levers.push(json!({"lever": "distillation from the search", "rounds": f.plan.distil_rounds, "model": "prior-distil.json", "dev_policy": u}));
            candidates.push(("prior-distil.json".into(), u));
        } else if best(&candidates).1 < heur_u {
            levers.push(json!({"lever": "distillation from the search", "skipped": "no time left in the stage's budget"}));
            f.cut_by_budget = true;
        }
    }
    let (chosen, chosen_u) = best(&candidates);
    std::fs::copy(f.dir.join(&chosen), f.dir.join("prior.json"))
        .with_context(|| format!("copying {chosen} to prior.json"))?;
    let rec = StageRecord {
        name: "prior".into(),
        commands,
        wall_s: base_before + t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: base.updates,
        result: json!({
            "chosen": chosen,
            "dev_policy": chosen_u,
            "dev_best_heuristic": {"name": heur, "utilization": heur_u},
            "beats_every_heuristic_on_dev": chosen_u >= heur_u,
            "levers": levers,
            "dev": lines,
        }),
    };
    f.mark(&rec)
}

fn critic_seed(a: &FitArgs, k: u64) -> u64 {
    a.seed * 100 + 13 + k
}

/// Stage (b): the search critics, several seeds side by side, one core each.
fn stage_critics(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("critics") {
        return Ok(());
    }
    let t0 = Instant::now();
    let budget = f.budget_s * f.plan.shares[1];
    let seeds: Vec<u64> = (0..f.plan.critics).map(|k| critic_seed(a, k)).collect();
    let todo: Vec<u64> = seeds
        .iter()
        .copied()
        .filter(|s| f.done(&format!("critic-{s}")).is_none())
        .collect();
    let (teacher_trials, rounds, critic_flags, pack) = (
        f.plan.teacher_trials,
        f.plan.critic_rounds,
        f.plan.critic_flags.clone(),
        f.pack_flags.clone(),
    );
    let args_of = |s: u64| {
        let mut v = flags(&[
            "train",
            "--train",
            "data/train.csv",
            "--init",
            "prior.json",
            "--teacher",
            "prior.json",
            "--teacher-search",
            &teacher_trials.to_string(),
            "--teacher-lookahead",
            &a.lookahead.to_string(),
            "--fit-critic",
            "--critic-backbone",
            "--episodes",
            "runs",
            "--lr",
            "3e-4",
            "--updates",
            &rounds.to_string(),
            "--budget-s",
            &format!("{:.0}", budget.max(1.0)),
            "--seed",
            &s.to_string(),
            "--out",
            &format!("critic-{s}.json"),
        ]);
        v.extend(critic_flags.iter().cloned());
        v.extend(pack.iter().cloned());
        v
    };
    // As many side by side as there are cores, each on one.
    let mut p = Progress::new("critics", f.plan.critic_rounds * todo.len() as u64);
    for batch in todo.chunks(f.threads.max(1)) {
        let jobs: Vec<Job> = batch
            .iter()
            .map(|&s| {
                f.job(
                    &format!("critic-{s}"),
                    args_of(s),
                    1,
                    Some(&format!("critic-{s}.curve.csv")),
                )
            })
            .collect();
        let wall = f.run("critics", &jobs, &mut p)?;
        for &s in batch {
            let updates = last_update(&f.dir.join(format!("critic-{s}.curve.csv")));
            if updates < f.plan.critic_rounds {
                f.cut_by_budget = true;
            }
            f.mark(&StageRecord {
                name: format!("critic-{s}"),
                commands: vec![Fit::command_line(&args_of(s))],
                wall_s: wall,
                seed: s,
                updates: Some(updates),
                result: json!({"model": format!("critic-{s}.json")}),
            })?;
        }
    }
    p.finish(t0.elapsed().as_secs_f64());
    let records: Vec<StageRecord> = seeds
        .iter()
        .filter_map(|s| f.done(&format!("critic-{s}")))
        .collect();
    f.mark(&StageRecord {
        name: "critics".into(),
        commands: records.iter().flat_map(|r| r.commands.clone()).collect(),
        wall_s: records.iter().map(|r| r.wall_s).fold(0.0, f64::max) * (seeds.len() as f64 / f.threads as f64).ceil(),
        seed: a.seed,
        updates: records.iter().filter_map(|r| r.updates).min(),
        result: json!({"seeds": seeds, "models": seeds.iter().map(|s| format!("critic-{s}.json")).collect::<Vec<_>>()}),
    })
}

/// A search configuration stage (c) tries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Candidate {
    pub(crate) plan_end: String,
    pub(crate) forecast: usize,
    pub(crate) lambda: Option<f64>,
    pub(crate) trials: u32,
}

impl Candidate {
    fn flags(&self) -> Vec<String> {
        let mut v = flags(&[
            "--plan-end",
            &self.plan_end,
            "--forecast",
            &self.forecast.to_string(),
            "--trials",
            &self.trials.to_string(),
        ]);
        if let Some(l) = self.lambda {
            v.extend(flags(&["--lambda", &l.to_string()]));
        }
        v
    }

    fn label(&self) -> String {
        format!(
            "{}-k{}-l{}-t{}",
            self.plan_end,
            self.forecast,
            self.lambda.map_or("d".into(), |l| l.to_string()),
            self.trials
        )
    }
}

/// One candidate measured on dev.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct Measured {
    pub(crate) candidate: Candidate,
    pub(crate) utilization: f64,
    pub(crate) ms_median: f64,
    pub(crate) items: f64,
    pub(crate) fits_time: bool,
}

fn critic_models(f: &Fit, a: &FitArgs) -> Vec<String> {
    let mut v = flags(&["--model", "prior.json"]);
    for k in 0..f.plan.critics {
        v.extend(flags(&[
            "--critic",
            &format!("critic-{}.json", critic_seed(a, k)),
        ]));
    }
    v
}

/// Stage (c)'s runs on dev: each candidate measured once.
struct DevRuns {
    measured: Vec<Measured>,
    commands: Vec<String>,
    step: u64,
    p: Progress,
    rest: Vec<String>,
    models: Vec<String>,
    timed: bool,
    limit_ms: f64,
}

impl DevRuns {
    fn measure(&mut self, f: &mut Fit, c: &Candidate) -> Result<Measured> {
        if let Some(m) = self.measured.iter().find(|m| m.candidate == *c) {
            return Ok(m.clone());
        }
        let out = format!("marks/dev-{}.json", c.label());
        let mut r = self.rest.clone();
        r.extend(c.flags());
        let args = f.eval_args("dev", &["mpc"], &self.models, &r, &out);
        let job = f.job(&format!("dev-{}", c.label()), args.clone(), f.threads, None);
        f.run("settings", &[job], &mut self.p)?;
        self.step += 1;
        self.p.set(self.step);
        self.commands.push(Fit::command_line(&args));
        let (lines, _) = read_report(&f.dir.join(&out))?;
        let m = lines
            .iter()
            .find(|m| m.name == "mpc")
            .ok_or_else(|| anyhow!("{out}: no mpc line"))?;
        let got = Measured {
            candidate: c.clone(),
            utilization: m.utilization,
            ms_median: m.ms,
            items: m.items,
            fits_time: !self.timed || m.ms <= self.limit_ms,
        };
        self.measured.push(got.clone());
        Ok(got)
    }
}

/// Stage (c): the search settings, chosen on dev alone.
fn stage_settings(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("settings") {
        return Ok(());
    }
    let t0 = Instant::now();
    let budget = f.budget_s * f.plan.shares[2];
    let models = critic_models(f, a);
    let limit_ms = a.decision_ms * 0.8;
    let timed = a.trials.is_none();
    let rest = flags(&[
        "--limit",
        &f.plan.dev_windows.to_string(),
        "--lookahead",
        &a.lookahead.to_string(),
        "--window",
        &a.window.to_string(),
        "--seed",
        &a.seed.to_string(),
    ]);
    let mut skipped = Vec::new();
    let steps = 4 + 2 + f.plan.ladder.len() as u64;
    let mut dev = DevRuns {
        measured: Vec::new(),
        commands: Vec::new(),
        step: 0,
        p: Progress::new("settings", steps),
        rest,
        models,
        timed,
        limit_ms,
    };
    let better = |x: &Measured, best: &Measured| x.utilization > best.utilization;
    // 1. The plan end (and its forecast K), at the selection's trials.
    let t = f.plan.select_trials;
    let ends = [("run", 4), ("run", 8), ("forecast", 4), ("paper", 4)];
    let mut best: Option<Measured> = None;
    for (e, k) in ends {
        if best.is_some() && t0.elapsed().as_secs_f64() > budget * 0.5 {
            skipped.push(format!(
                "--plan-end {e} --forecast {k}: the stage's time was spent"
            ));
            f.cut_by_budget = true;
            continue;
        }
        let c = Candidate {
            plan_end: e.into(),
            forecast: k,
            lambda: None,
            trials: t,
        };
        let m = dev.measure(f, &c)?;
        if best.as_ref().is_none_or(|b| better(&m, b)) {
            best = Some(m);
        }
    }
    let mut best = best.expect("a plan end measured");
    // 2. λ, the wasted-space penalty's weight, about the setting's default.
    let default_lambda = packline::planner::SearchOptions::for_setting(a.pack.setting).lambda;
    for l in [default_lambda * 0.5, default_lambda * 2.0] {
        if t0.elapsed().as_secs_f64() > budget * 0.6 {
            skipped.push(format!("--lambda {l}: the stage's time was spent"));
            f.cut_by_budget = true;
            continue;
        }
        let c = Candidate {
            lambda: Some(l),
            ..best.candidate.clone()
        };
        let m = dev.measure(f, &c)?;
        if better(&m, &best) {
            best = m;
        }
    }
    // 3. The trials: the ladder, up to the line's time (or the --trials given).
    let mut chosen: Option<Measured> = None;
    for n in f.plan.ladder.clone() {
        let c = Candidate {
            trials: n,
            ..best.candidate.clone()
        };
        // The cost of this rung, from the last one's (time grows with the trials).
        let last = dev
            .measured
            .iter()
            .filter(|m| m.candidate.trials < n && m.candidate.plan_end == c.plan_end)
            .max_by_key(|m| m.candidate.trials);
        if let Some(l) = last
            && timed
            && l.ms_median * (n as f64 / l.candidate.trials as f64) > limit_ms * 2.0
        {
            skipped.push(format!(
                "--trials {n}: past the line's time (from {} trials' {:.1} ms)",
                l.candidate.trials, l.ms_median
            ));
            break;
        }
        if chosen.is_some() && t0.elapsed().as_secs_f64() > budget {
            skipped.push(format!("--trials {n}: the stage's time was spent"));
            f.cut_by_budget = true;
            break;
        }
        let m = dev.measure(f, &c)?;
        if !m.fits_time {
            skipped.push(format!(
                "--trials {n}: {:.1} ms a decision, past {limit_ms:.1}",
                m.ms_median
            ));
            break;
        }
        if chosen
            .as_ref()
            .is_none_or(|b| m.utilization > b.utilization)
        {
            chosen = Some(m);
        }
    }
    let chosen = match chosen {
        Some(c) => c,
        None => {
            // Not even the first rung fits: the fewest trials, said in the report.
            skipped.push("even the fewest trials are past the line's time".into());
            dev.measured
                .iter()
                .filter(|m| m.candidate.plan_end == best.candidate.plan_end)
                .min_by_key(|m| m.candidate.trials)
                .cloned()
                .unwrap_or(best.clone())
        }
    };
    let DevRuns {
        measured,
        commands,
        p,
        ..
    } = dev;
    p.finish(t0.elapsed().as_secs_f64());
    let critics: Vec<String> = (0..f.plan.critics)
        .map(|k| format!("critic-{}.json", critic_seed(a, k)))
        .collect();
    let c = &chosen.candidate;
    let mut set = json!({
        "format": packline::policy::SET_FORMAT,
        "prior": "prior.json",
        "critics": critics,
        "trials": c.trials,
        "plan_end": {"plan_end": c.plan_end, "forecast": c.forecast},
    });
    if let Some(l) = c.lambda {
        set["lambda"] = json!(l);
    }
    write_atomic(
        &f.dir.join("set.json"),
        &(serde_json::to_string_pretty(&set)? + "\n"),
    )?;
    f.mark(&StageRecord {
        name: "settings".into(),
        commands,
        wall_s: t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: None,
        result: json!({
            "chosen": chosen,
            "measured": measured,
            "skipped": skipped,
            "timed": timed,
            "decision_ms": a.decision_ms,
            "limit_ms": limit_ms,
            "reproduce": format!("--trials {} (the plan end and λ are chosen at {} trials, untimed)", c.trials, f.plan.select_trials),
        }),
    })
}

/// Stage (d): the report on the sealed tail, run once.
fn stage_report(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("report") {
        return Ok(());
    }
    let t0 = Instant::now();
    let settings = f
        .done("settings")
        .ok_or_else(|| anyhow!("stage settings not done"))?;
    let prior = f
        .done("prior")
        .ok_or_else(|| anyhow!("stage prior not done"))?;
    let chosen: Measured = serde_json::from_value(settings.result["chosen"].clone())?;
    let dev: Vec<MethodLine> = serde_json::from_value(prior.result["dev"].clone())?;
    // Plan the windows: each method's seconds a window on dev, against the time left.
    let left = f.left_s().max(f.budget_s * 0.1);
    let per_window: f64 = dev
        .iter()
        .map(|m| m.ms * m.items.max(1.0) / 1e3)
        .sum::<f64>()
        + chosen.ms_median * chosen.items.max(1.0) / 1e3;
    let sealed_parcels = f
        .done("split")
        .and_then(|s| s.result["parts"][2]["parcels"].as_u64())
        .unwrap_or(0) as usize;
    let all = packline::eval::window_starts(sealed_parcels, a.window, 1, None).len();
    let [lo, hi] = f.plan.report_windows;
    let fit_in = ((left * 0.7 * f.threads as f64) / per_window.max(1e-6)) as usize;
    let windows = fit_in.clamp(lo, hi).min(all.max(1));
    if fit_in < lo {
        f.cut_by_budget = true;
    }
    let mut methods: Vec<&str> = HEURISTICS.to_vec();
    methods.extend(["policy", "policy-reorder", "mpc"]);
    let rest = flags(&[
        "--limit",
        &windows.to_string(),
        "--lookahead",
        &a.lookahead.to_string(),
        "--window",
        &a.window.to_string(),
        "--seed",
        &a.seed.to_string(),
        "--per-window",
        "report-windows.csv",
    ]);
    let args = f.eval_args(
        "sealed",
        &methods,
        &flags(&["--model", "set.json"]),
        &rest,
        "report.json",
    );
    let mut p = Progress::new("report", 1 + f.plan.ladder.len() as u64);
    let wall = f.run(
        "report",
        &[f.job("report", args.clone(), f.threads, None)],
        &mut p,
    )?;
    let mut commands = vec![Fit::command_line(&args)];
    let (lines, nwin) = read_report(&f.dir.join("report.json"))?;
    // The time curve: mpc at the ladder's rungs below the chosen trials, as time allows.
    let mut curve = Vec::new();
    for (k, &n) in f.plan.ladder.iter().enumerate() {
        if n >= chosen.candidate.trials {
            break;
        }
        let share = n as f64 / chosen.candidate.trials as f64;
        if f.left_s() < wall * share * 1.2 {
            break;
        }
        let c = Candidate {
            trials: n,
            ..chosen.candidate.clone()
        };
        let mut r = flags(&[
            "--limit",
            &windows.to_string(),
            "--lookahead",
            &a.lookahead.to_string(),
            "--window",
            &a.window.to_string(),
            "--seed",
            &a.seed.to_string(),
        ]);
        r.extend(c.flags());
        let out = format!("marks/sealed-mpc-{n}.json");
        let args = f.eval_args(
            "sealed",
            &["mpc"],
            &flags(&["--model", "set.json"]),
            &r,
            &out,
        );
        f.run(
            "report",
            &[f.job(&format!("sealed-mpc-{n}"), args.clone(), f.threads, None)],
            &mut p,
        )?;
        p.set(k as u64 + 2);
        commands.push(Fit::command_line(&args));
        if let Some(m) = read_report(&f.dir.join(&out))?
            .0
            .into_iter()
            .find(|m| m.name == "mpc")
        {
            curve.push((n, m));
        }
    }
    p.finish(t0.elapsed().as_secs_f64());
    let windows_csv = read_per_window(&f.dir.join("report-windows.csv"))?;
    let rec = StageRecord {
        name: "report".into(),
        commands,
        wall_s: t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: None,
        result: json!({"windows": nwin}),
    };
    let stages: Vec<StageRecord> = ["split", "prior", "critics", "settings"]
        .iter()
        .filter_map(|s| f.done(s))
        .chain(std::iter::once(rec.clone()))
        .collect();
    let md = super::fit_report::markdown(&super::fit_report::Inputs {
        log: &a.log,
        setting: &a.pack.setting.to_string(),
        bin: &a.pack.bin.to_string(),
        lookahead: a.lookahead,
        window: a.window,
        sealed: &lines,
        windows: &windows_csv,
        curve: &curve,
        chosen: &chosen,
        settings: &settings,
        prior: &prior,
        stages: &stages,
        cut_by_budget: f.cut_by_budget,
        decision_ms: a.trials.is_none().then_some(a.decision_ms),
    });
    std::fs::write(f.dir.join("report.md"), md)?;
    std::fs::write(
        f.dir.join("report.svg"),
        super::fit_report::svg(&lines, &curve, &a.pack.setting.to_string()),
    )?;
    f.mark(&rec)
}

/// `report-windows.csv`: per method, its utilization by window start, in window order.
pub(crate) type PerWindow = Vec<(String, Vec<(usize, f64)>)>;

fn read_per_window(path: &Path) -> Result<PerWindow> {
    let mut rdr =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out: PerWindow = Vec::new();
    for r in rdr.records() {
        let r = r.with_context(|| format!("reading {}", path.display()))?;
        let (m, w, u) = (
            r.get(0).unwrap_or(""),
            r.get(1).unwrap_or("0"),
            r.get(3).unwrap_or("0"),
        );
        let w: usize = w
            .parse()
            .with_context(|| format!("{}: field `window`", path.display()))?;
        let u: f64 = u
            .parse()
            .with_context(|| format!("{}: field `utilization`", path.display()))?;
        match out.iter_mut().find(|(n, _)| n == m) {
            Some((_, v)) => v.push((w, u)),
            None => out.push((m.to_string(), vec![(w, u)])),
        }
    }
    Ok(out)
}
