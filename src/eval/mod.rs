//! The paper's evaluation protocol: sliding windows over a parcel stream, one bin per window,
//! packed in arrival order until the current parcel has no valid action; Overall (all windows)
//! and Shift (the 20% of windows least likely under the training item-type table: by default
//! the model's own table, the one the Shift-Aware prior's α reads; see [`ShiftTable`]).

pub mod ab_sim;
pub mod figure;
pub mod paired;
mod report;
pub mod sweep;

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

pub use paired::{Gain, Paired};
pub use report::{render_table, write_per_window, write_placements};

use crate::data::ItemTypes;
use crate::packing::{Bin, PackConfig, PlacedBox, verify};
use crate::parcel::{Dims, Parcel};
use crate::planner::{self, Budget, PlanEndOptions, PlannerContext, PlannerError, SearchOptions};
use crate::policy::{Model, ModelSlot};

/// The learned models the planners may use.
#[derive(Clone, Debug)]
pub struct Models {
    /// `Err` says why there is none (planners that need one then refuse to start).
    pub policy: ModelSlot,
    pub lookahead: Option<Arc<Model>>,
    /// GOPT's network, for `gopt` and `mpc-gopt`.
    pub gopt: ModelSlot,
    /// Critics that value the searches' plan ends in place of the prior's (`--critic`).
    pub critics: Vec<Arc<Model>>,
    /// How a report names the plan-end value: `critics`' files, where they came from, or the
    /// prior's own critic when `critics` is empty.
    pub critic_source: String,
    /// Where `gopt` came from, for errors and logs: its file, the model set that named it, or
    /// the compiled-in one.
    pub gopt_source: String,
    /// A model set's trials per decision, for a search given no budget (`None`: the search's
    /// default).
    pub trials: Option<u32>,
    /// The plan end the searches run where no flag names one: a model set's (its `plan_end`
    /// fields over the default), else the default.
    pub plan_end: PlanEndOptions,
    /// A model set's λ for the MPC searches (`None`: the setting's default).
    pub lambda: Option<f64>,
}

impl Models {
    /// The models as a line's spec holds them.
    pub fn spec_models(&self) -> crate::line::SpecModels {
        crate::line::SpecModels {
            policy: self.policy.clone(),
            lookahead: self.lookahead.clone(),
            gopt: self.gopt.clone(),
            critics: self.critics.clone(),
            critic_source: self.critic_source.clone(),
        }
    }
}

/// The item-type table the Shift split ranks windows by, and where it came from.
#[derive(Clone, Debug)]
pub struct ShiftTable {
    pub types: ItemTypes,
    /// Said in the report: e.g. `the model's training table (models/default.json)`.
    pub source: String,
}

/// How to evaluate.
#[derive(Clone, Debug)]
pub struct EvalConfig {
    pub pack: PackConfig,
    pub window: usize,
    pub stride: usize,
    /// Take this many evenly spaced windows (all when `None`).
    pub limit: Option<usize>,
    /// Length of the lookahead queue, the current parcel included.
    pub lookahead: usize,
    pub budget: Budget,
    pub seed: u64,
    /// Share of windows in the Shift split (0.2).
    pub shift_share: f64,
    pub search: SearchOptions,
    /// The method every other one is compared with, window by window ([`paired`]); no
    /// comparison when it is not among the methods.
    pub against: Option<String>,
    /// Counts (method, window) runs as they finish, for a progress display.
    pub progress: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
}

impl EvalConfig {
    /// How many (method, window) runs `evaluate` does on a stream of `len` parcels.
    pub fn runs(&self, len: usize, methods: usize) -> usize {
        window_starts(len, self.window, self.stride, self.limit).len() * methods
    }
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            pack: PackConfig::default(),
            window: 100,
            stride: 1,
            limit: None,
            lookahead: 4,
            budget: Budget::default(),
            seed: 0,
            shift_share: 0.2,
            search: SearchOptions::default(),
            against: None,
            progress: None,
        }
    }
}

/// Start of every window the protocol evaluates.
pub fn window_starts(len: usize, window: usize, stride: usize, limit: Option<usize>) -> Vec<usize> {
    let stride = stride.max(1);
    let all: Vec<usize> = if len <= window {
        vec![0]
    } else {
        (0..=len - window).step_by(stride).collect()
    };
    match limit {
        Some(k) if k < all.len() => {
            if k <= 1 {
                return all.into_iter().take(k).collect();
            }
            (0..k).map(|i| all[i * (all.len() - 1) / (k - 1)]).collect()
        }
        _ => all,
    }
}

/// The result of one method on one window.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowResult {
    pub start: usize,
    pub utilization: f64,
    pub items: usize,
    /// Largest prefix of the window whose volume fits, as a share of the bin.
    pub bound: f64,
    pub decision_ms: Vec<f64>,
    /// Trials (for `bfs`: states built) of each decision.
    pub trials: Vec<u32>,
    /// Plan ends each decision valued anew ([`crate::planner::Explanation::plan_ends`]).
    pub plan_ends: Vec<u32>,
    pub violations: usize,
    pub boxes: Vec<PlacedBox>,
}

/// Utilization, items and share of the upper bound over a set of windows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Split {
    pub utilization: f64,
    pub items: f64,
    pub bins: usize,
    /// Mean over windows of utilization / upper bound.
    pub bound_share: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Timing {
    pub median: f64,
    pub p99: f64,
}

/// The median and 10th percentile of a count over decisions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Counts {
    pub median: f64,
    pub p10: f64,
}

impl Counts {
    pub fn of(values: impl Iterator<Item = u32>) -> Counts {
        let mut v: Vec<f64> = values.map(f64::from).collect();
        v.sort_by(f64::total_cmp);
        Counts {
            median: quantile(&v, 0.5),
            p10: quantile(&v, 0.1),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MethodReport {
    pub name: String,
    pub overall: Split,
    pub shift: Split,
    pub ms_per_decision: Timing,
    /// Mean search trials per decision (states built, for `bfs`; 0 for greedy planners).
    pub trials_per_decision: f64,
    /// Median and 10th percentile of the plan ends a decision valued anew (what informs it:
    /// trials that re-visit a valued end are not counted).
    pub plan_ends: Counts,
    pub decisions: usize,
    pub violations: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    pub setting: String,
    pub stability: String,
    pub bin: [u16; 3],
    pub window: usize,
    pub stride: usize,
    pub lookahead: usize,
    pub windows: usize,
    pub shift_windows: usize,
    /// Which item-type table defined Shift.
    pub shift_table: String,
    /// What valued the searches' plan ends (the caller names it; empty: not said).
    pub critic: String,
    /// The plan end the searches ran, as the flags that name it (the caller names it; empty:
    /// not said).
    pub plan_end: String,
    /// Mean upper bound over all windows and over the Shift windows.
    pub bound: [f64; 2],
    pub methods: Vec<MethodReport>,
    /// Every other method against [`EvalConfig::against`], with bootstrap intervals.
    pub paired: Vec<Paired>,
    #[serde(skip)]
    pub per_window: Vec<Vec<WindowResult>>,
    /// Whether each window (in the order of `per_window`'s rows) is in the Shift split.
    #[serde(skip)]
    pub in_shift: Vec<bool>,
}

/// The item types of the training stream, and its most frequent sizes (for `br-rule`).
pub fn training_tables(train: &[Parcel], cfg: &PackConfig) -> (ItemTypes, Vec<Dims>) {
    let bucket = ItemTypes::default_bucket(cfg.bin.l.min(cfg.bin.w).min(cfg.bin.h));
    let types = ItemTypes::from_parcels(train, bucket);
    let mut freq: HashMap<Dims, usize> = HashMap::new();
    for p in train {
        *freq.entry(p.dims).or_default() += 1;
    }
    let mut known: Vec<(Dims, usize)> = freq.into_iter().collect();
    known.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    (types, known.into_iter().take(256).map(|(d, _)| d).collect())
}

/// The frequent sizes `br-rule` knows from a training table (a model's, as the Shift split's
/// α is): each type's representative size, the most frequent first, 256 at most. Without
/// `--train`, `eval` and `run` take these, not the evaluated stream's own sizes.
pub fn known_sizes(types: &ItemTypes) -> Vec<Dims> {
    let mut reps = types.representatives();
    reps.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    reps.into_iter().take(256).map(|(d, _)| d).collect()
}

/// Where the Shift split takes its item-type table from: "unlikely under the training data".
pub enum ShiftFrom<'a> {
    /// The parcels of `--train` (named).
    Train(&'a [Parcel], String),
    /// The model's own training table (the model's file named).
    Model(&'a Model, String),
    /// The evaluated stream itself (named): asked for, or for want of a model.
    Stream { name: String, asked: bool },
}

/// The Shift split's table and where it came from, and the frequent sizes `br-rule` knows: both
/// from `--train` if given, else from the model's training table ([`known_sizes`]) unless the
/// stream's own is asked for or there is no model (both then come from the stream).
pub fn shift_table(
    stream: &[Parcel],
    from: ShiftFrom,
    cfg: &PackConfig,
) -> (ShiftTable, Vec<Dims>) {
    match from {
        ShiftFrom::Train(train, name) => {
            let (types, known) = training_tables(train, cfg);
            let source = format!("the item types of --train {name}");
            (ShiftTable { types, source }, known)
        }
        ShiftFrom::Stream { name, asked } => {
            let (types, known) = training_tables(stream, cfg);
            let source = if asked {
                format!("the evaluated stream's own item types ({name})")
            } else {
                format!(
                    "the evaluated stream's own item types ({name}; no model to take the training table from)"
                )
            };
            (ShiftTable { types, source }, known)
        }
        ShiftFrom::Model(m, name) => {
            let known = known_sizes(&m.item_types);
            let source = format!(
                "the model's training item types ({name}, {} parcels)",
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
    }
}

/// The windows of the Shift split: the `share` with the lowest mean log-probability.
pub fn shift_windows(
    stream: &[Parcel],
    starts: &[usize],
    window: usize,
    types: &ItemTypes,
    share: f64,
) -> Vec<bool> {
    let mut scored: Vec<(f64, usize)> = starts
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            (
                types.mean_log_prob(&stream[s..(s + window).min(stream.len())]),
                i,
            )
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let n = ((starts.len() as f64 * share).round() as usize).clamp(1, starts.len().max(1));
    let mut out = vec![false; starts.len()];
    for &(_, i) in scored.iter().take(n) {
        out[i] = true;
    }
    out
}

fn upper_bound(window: &[Parcel], bin_volume: u64) -> f64 {
    let mut v = 0u64;
    for p in window {
        if v + p.dims.volume() > bin_volume {
            break;
        }
        v += p.dims.volume();
    }
    v as f64 / bin_volume as f64
}

/// Packs one window with one planner.
fn run_window(
    name: &str,
    ctx: &PlannerContext,
    stream: &[Parcel],
    start: usize,
    cfg: &EvalConfig,
) -> Result<WindowResult, PlannerError> {
    let end = (start + cfg.window).min(stream.len());
    let window = &stream[start..end];
    let mut planner = planner::build(name, ctx)?;
    planner.new_bin();
    let mut bin = Bin::new(cfg.pack.bin);
    let mut decision_ms = Vec::with_capacity(window.len());
    let mut trials = Vec::with_capacity(window.len());
    let mut plan_ends = Vec::with_capacity(window.len());
    for t in 0..window.len() {
        let queue = &window[t..(t + cfg.lookahead.max(1)).min(window.len())];
        let t0 = Instant::now();
        let d = planner.decide(&bin, queue, &cfg.budget);
        decision_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        trials.push(d.explanation.trials);
        plan_ends.push(d.explanation.plan_ends);
        match d.placement {
            Some(p) => {
                bin.place(&window[t], &p);
            }
            None => break,
        }
    }
    let placed: Vec<(PlacedBox, &Parcel)> =
        bin.boxes().iter().copied().zip(window.iter()).collect();
    let report = verify(&cfg.pack, &placed);
    Ok(WindowResult {
        start,
        utilization: report.utilization,
        items: bin.boxes().len(),
        bound: upper_bound(window, cfg.pack.bin.volume()),
        decision_ms,
        trials,
        plan_ends,
        violations: report.violations.len(),
        boxes: bin.boxes().to_vec(),
    })
}

fn split(results: &[&WindowResult]) -> Split {
    let n = results.len().max(1) as f64;
    Split {
        utilization: results.iter().map(|r| r.utilization).sum::<f64>() / n,
        items: results.iter().map(|r| r.items as f64).sum::<f64>() / n,
        bins: results.len(),
        bound_share: results
            .iter()
            .map(|r| {
                if r.bound > 0.0 {
                    r.utilization / r.bound
                } else {
                    0.0
                }
            })
            .sum::<f64>()
            / n,
    }
}

/// The value below which `q` of the sorted samples lie (nearest rank).
pub use crate::line::stats::quantile;

/// Runs every method on every window. Windows run in parallel; each gets its own planner seeded
/// from `cfg.seed` and the window's start, so the numbers do not depend on the thread count.
/// `known` are the frequent sizes `br-rule` knows from training.
pub fn evaluate(
    stream: &[Parcel],
    table: &ShiftTable,
    known: &[Dims],
    methods: &[String],
    cfg: &EvalConfig,
    models: &Models,
) -> Result<EvalReport, PlannerError> {
    let starts = window_starts(stream.len(), cfg.window, cfg.stride, cfg.limit);
    let known = known.to_vec();
    let shift = shift_windows(stream, &starts, cfg.window, &table.types, cfg.shift_share);
    // The planners of every window come from one LineSpec, as a line's do; each window seeds
    // its own.
    let spec = crate::line::LineSpec {
        pack: cfg.pack,
        planner: String::new(),
        seed: cfg.seed,
        lookahead: cfg.lookahead,
        budget: cfg.budget,
        timing: Default::default(),
        controller_timed: false,
        search: cfg.search,
        models: models.spec_models(),
        item_types: Arc::new(table.types.clone()),
        known_items: known,
    };
    let context = |seed: u64| spec.context_seeded(seed);
    // Fail on an unknown name before any work.
    let probe = context(cfg.seed);
    for m in methods {
        planner::build(m, &probe)?;
    }
    let mut per_method = Vec::with_capacity(methods.len());
    for m in methods {
        let results: Result<Vec<WindowResult>, PlannerError> = starts
            .par_iter()
            .map(|&s| {
                let ctx = context(cfg.seed ^ (s as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
                let r = run_window(m, &ctx, stream, s, cfg);
                if let Some(p) = &cfg.progress {
                    p.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
                r
            })
            .collect();
        per_method.push(results?);
    }
    let methods_out = methods
        .iter()
        .zip(&per_method)
        .map(|(name, results)| {
            let all: Vec<&WindowResult> = results.iter().collect();
            let sh: Vec<&WindowResult> = results
                .iter()
                .zip(&shift)
                .filter(|(_, s)| **s)
                .map(|(r, _)| r)
                .collect();
            let mut ms: Vec<f64> = results
                .iter()
                .flat_map(|r| r.decision_ms.iter().copied())
                .collect();
            ms.sort_by(f64::total_cmp);
            let trials: Vec<u32> = results
                .iter()
                .flat_map(|r| r.trials.iter().copied())
                .collect();
            MethodReport {
                name: name.clone(),
                overall: split(&all),
                shift: split(&sh),
                ms_per_decision: Timing {
                    median: quantile(&ms, 0.5),
                    p99: quantile(&ms, 0.99),
                },
                trials_per_decision: trials.iter().map(|&t| t as f64).sum::<f64>()
                    / trials.len().max(1) as f64,
                plan_ends: Counts::of(results.iter().flat_map(|r| r.plan_ends.iter().copied())),
                decisions: ms.len(),
                violations: results.iter().map(|r| r.violations).sum(),
            }
        })
        .collect();
    let bounds = |pick: &dyn Fn(usize) -> bool| {
        let b: Vec<f64> = starts
            .iter()
            .enumerate()
            .filter(|(i, _)| pick(*i))
            .map(|(_, &s)| {
                upper_bound(
                    &stream[s..(s + cfg.window).min(stream.len())],
                    cfg.pack.bin.volume(),
                )
            })
            .collect();
        b.iter().sum::<f64>() / b.len().max(1) as f64
    };
    Ok(EvalReport {
        setting: cfg.pack.setting.to_string(),
        stability: cfg.pack.stability.to_string(),
        bin: cfg.pack.bin.as_array(),
        window: cfg.window,
        stride: cfg.stride,
        lookahead: cfg.lookahead,
        windows: starts.len(),
        shift_windows: shift.iter().filter(|s| **s).count(),
        shift_table: table.source.clone(),
        critic: String::new(),
        plan_end: String::new(),
        bound: [bounds(&|_| true), bounds(&|i| shift[i])],
        paired: compare(methods, &per_method, &shift, cfg),
        methods: methods_out,
        per_window: per_method,
        in_shift: shift,
    })
}

/// Each method other than `cfg.against` against it, overall and in Shift. The resamples are
/// drawn from `cfg.seed`, the same ones for every method.
fn compare(
    methods: &[String],
    results: &[Vec<WindowResult>],
    shift: &[bool],
    cfg: &EvalConfig,
) -> Vec<Paired> {
    let Some(r) = cfg
        .against
        .as_ref()
        .and_then(|a| methods.iter().position(|m| m == a))
    else {
        return Vec::new();
    };
    let seed = cfg.seed ^ 0xb007_57a9;
    // Windows that share parcels go in and out of a resample together (`paired`): blocks of
    // starts one window long at least.
    let block_parcels = cfg.window.max(cfg.stride).max(1);
    let pick = |i: usize, only_shift: bool| -> (Vec<f64>, Vec<usize>) {
        results[i]
            .iter()
            .zip(shift)
            .filter(|(_, s)| !only_shift || **s)
            .map(|(w, _)| (w.utilization, w.start))
            .unzip()
    };
    let gain = |i: usize, only_shift: bool| {
        let ((m, starts), (r, _)) = (pick(i, only_shift), pick(r, only_shift));
        paired::gain(&m, &r, &paired::blocks_of(&starts, block_parcels), seed)
    };
    (0..methods.len())
        .filter(|&i| i != r)
        .map(|i| {
            let overall = gain(i, false);
            Paired {
                method: methods[i].clone(),
                against: methods[r].clone(),
                blocks: overall.as_ref().map_or(0, |g| g.blocks),
                block_parcels,
                overall,
                shift: gain(i, true),
            }
        })
        .collect()
}

/// Writes the report as JSON.
pub fn write_json(report: &EvalReport, path: &Path) -> std::io::Result<()> {
    use std::io::Write;
    let f = std::fs::File::create(path)?;
    let mut w = std::io::BufWriter::new(f);
    serde_json::to_writer_pretty(&mut w, report)?;
    // A full disk shows at the flush, not at the drop (which would swallow it).
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_sizes_come_from_the_training_table_most_frequent_first() {
        // Trained on 30 of one size and 10 of another; the evaluated stream holds a third.
        let mut train: Vec<Parcel> = (0..30)
            .map(|i| Parcel::new(i, Dims::new(30, 20, 20)))
            .collect();
        train.extend((30..40).map(|i| Parcel::new(i, Dims::new(10, 8, 4))));
        let types = ItemTypes::from_parcels(&train, 5);
        let known = known_sizes(&types);
        assert_eq!(known.len(), 2);
        // Each a size of its type (the buckets' middles), the frequent one first.
        assert_eq!(
            types.type_of(known[0]),
            types.type_of(Dims::new(30, 20, 20))
        );
        assert_eq!(types.type_of(known[1]), types.type_of(Dims::new(10, 8, 4)));
        let stream_only = Dims::new(50, 40, 30);
        assert!(
            known
                .iter()
                .all(|d| types.type_of(*d) != types.type_of(stream_only))
        );
    }

    #[test]
    fn windows_slide_and_limit_evenly() {
        assert_eq!(window_starts(10, 4, 1, None), vec![0, 1, 2, 3, 4, 5, 6]);
        assert_eq!(window_starts(10, 4, 3, None), vec![0, 3, 6]);
        assert_eq!(window_starts(10, 4, 1, Some(3)), vec![0, 3, 6]);
        assert_eq!(window_starts(3, 4, 1, None), vec![0]);
        assert_eq!(window_starts(300, 150, 150, None), vec![0, 150]);
    }

    #[test]
    fn quantiles_use_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).collect();
        assert_eq!(quantile(&v, 0.5), 50.0);
        assert_eq!(quantile(&v, 0.99), 99.0);
        assert_eq!(quantile(&[3.0], 0.99), 3.0);
    }

    #[test]
    fn upper_bound_is_the_largest_fitting_prefix() {
        let ps: Vec<Parcel> = (0..5)
            .map(|i| Parcel::new(i, Dims::new(10, 10, 3)))
            .collect();
        assert!((upper_bound(&ps, 1000) - 0.9).abs() < 1e-12);
    }
}
