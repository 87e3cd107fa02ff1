//! `packline ab-sim`: how often the console's A/B verdict is wrong when read after every bin,
//! over shifts resampled from two real runs on the same stream (see
//! [`packline::eval::ab_sim`]).

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use packline::eval::ab_sim::{self, RuleResult, SimOptions};
use packline::eval::figure::{Series, curves_svg};
use packline::line::ab::{self, BLOCK_BINS};
use packline::line::{BinSummary, ClosedBin, Mode};

#[derive(Args)]
pub(crate) struct AbSimArgs {
    /// The line taken as PROD: `packline run --json` output (one closed bin a line).
    #[arg(long)]
    pub(crate) prod: PathBuf,
    /// The line taken as MPC, on the same stream as `--prod`.
    #[arg(long)]
    pub(crate) mpc: PathBuf,
    /// Without it, an A/A: the two runs are one configuration and their labels are swapped at
    /// random. With it, an A/B: the pool's differences moved to this MPC − PROD, in points of
    /// utilization (`--effect-pp 5`).
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) effect_pp: Option<f64>,
    /// Simulated shifts.
    #[arg(long, default_value_t = 1000)]
    pub(crate) shifts: usize,
    /// Hours a shift lasts.
    #[arg(long, default_value_t = 8.0)]
    pub(crate) hours: f64,
    /// The line's parcels a second: with the pool's parcels a block, the blocks a shift holds.
    #[arg(long, default_value_t = 2.5)]
    pub(crate) rate: f64,
    /// Consecutive pool blocks per resampled run (the moving-block bootstrap's length).
    #[arg(long, default_value_t = 8)]
    pub(crate) run_blocks: usize,
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Write the figure: the share of shifts that have read a verdict, by bins read.
    #[arg(long)]
    pub(crate) svg: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub(crate) json: bool,
}

/// A `run --json` file's closed bins, as the line `mode` (the bins' own mode is replaced, so
/// that an A/A can compare two MPC runs). The last, unfinished bin (`end of stream`) is left
/// out: a line on a shift closes its bins full.
fn closed_bins(path: &Path, mode: Mode) -> Result<Vec<ClosedBin>> {
    let f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut out = Vec::new();
    let mut first = 0;
    for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.with_context(|| format!("{}:{}: reading", path.display(), i + 1))?;
        if line.trim().is_empty() {
            continue;
        }
        let mut b: BinSummary = serde_json::from_str(&line).with_context(|| {
            format!(
                "{}:{}: not a closed bin of `packline run --json`",
                path.display(),
                i + 1
            )
        })?;
        if b.reason == "end of stream" {
            continue;
        }
        (b.mode, b.prod_decisions, b.mpc_decisions) = match mode {
            Mode::Prod => (mode, b.items, 0),
            Mode::Mpc => (mode, 0, b.items),
        };
        out.push(ClosedBin::of(&b, first));
        first += b.items as u64;
    }
    if out.is_empty() {
        bail!("{}: no closed bins", path.display());
    }
    Ok(out)
}

fn share(k: usize, n: usize) -> String {
    let (lo, hi) = ab_sim::wilson(k, n);
    format!(
        "{:.1}% [{:.1}, {:.1}]",
        100.0 * k as f64 / n.max(1) as f64,
        100.0 * lo,
        100.0 * hi
    )
}

fn median(v: &[usize]) -> Option<usize> {
    let mut v = v.to_vec();
    v.sort_unstable();
    (!v.is_empty()).then(|| v[(v.len() - 1) / 2])
}

pub(crate) fn exec(a: AbSimArgs) -> Result<ExitCode> {
    let (p, m) = (
        closed_bins(&a.prod, Mode::Prod)?,
        closed_bins(&a.mpc, Mode::Mpc)?,
    );
    let blocks = ab::blocks(&[&p, &m]).unwrap_or_default();
    if blocks.len() < 2 * a.run_blocks.max(1) {
        bail!(
            "{} and {}: {} paired blocks of {BLOCK_BINS} bins, too few to resample runs of {}",
            a.prod.display(),
            a.mpc.display(),
            blocks.len(),
            a.run_blocks
        );
    }
    let parcels_a_block =
        blocks.iter().map(|b| b.parcels).sum::<u64>() as f64 / blocks.len() as f64;
    let shift_blocks = ((a.hours * 3600.0 * a.rate) / parcels_a_block).round() as usize;
    if shift_blocks == 0 || a.shifts == 0 {
        bail!("--hours, --rate and --shifts give no blocks to read");
    }
    let pool = ab_sim::deltas(&blocks);
    let pool_mean = pool.iter().sum::<f64>() / pool.len() as f64;
    let o = SimOptions {
        shifts: a.shifts,
        blocks: shift_blocks,
        run_blocks: a.run_blocks,
        effect: a.effect_pp.map(|e| e / 100.0),
        seed: a.seed,
    };
    let results = ab_sim::simulate(&pool, &o).context("no blocks to simulate")?;
    let kind = match a.effect_pp {
        None => "A/A (labels swapped at random: no difference)".to_string(),
        Some(e) => format!("A/B (MPC − PROD moved to {e:+.1} pp)"),
    };
    if a.json {
        let rules: Vec<serde_json::Value> = results
            .iter()
            .map(|r| {
                serde_json::json!({
                    "rule": r.rule,
                    "ever_ahead": r.ever_ahead,
                    "ever_behind": r.ever_behind,
                    "end_wrong": r.end_wrong,
                    "end_ahead": r.end_ahead,
                    "flipped_back": r.flipped_back,
                    "median_first_verdict_bins": median(&r.first_verdict_bins),
                })
            })
            .collect();
        let v = serde_json::json!({
            "kind": kind,
            "pool_blocks": pool.len(),
            "pool_mean_pp": pool_mean * 100.0,
            "parcels_a_block": parcels_a_block,
            "shift_blocks": shift_blocks,
            "shift_bins": shift_blocks * BLOCK_BINS,
            "shifts": a.shifts,
            "seed": a.seed,
            "rules": rules,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!(
            "{}",
            report(
                &a,
                &kind,
                &pool,
                pool_mean,
                parcels_a_block,
                shift_blocks,
                &results
            )
        );
    }
    if let Some(path) = &a.svg {
        let series: Vec<Series> = results
            .iter()
            .map(|r| Series {
                name: r.rule.to_string(),
                points: std::iter::once((0.0, 0.0))
                    .chain(
                        r.curve
                            .iter()
                            .enumerate()
                            .map(|(i, c)| (((i + 1) * BLOCK_BINS) as f64, *c)),
                    )
                    .collect(),
            })
            .collect();
        let (title, y) = match a.effect_pp {
            None => (
                format!(
                    "A/A, {} shifts: share that has read ahead or behind",
                    a.shifts
                ),
                "share of shifts with a false verdict",
            ),
            Some(e) => (
                format!(
                    "A/B {e:+.1} pp, {} shifts: share that has read a verdict",
                    a.shifts
                ),
                "share of shifts with a verdict",
            ),
        };
        let y_max = if a.effect_pp.is_none() {
            results
                .iter()
                .flat_map(|r| r.curve.last())
                .fold(0.1f64, |m, c| m.max(*c))
        } else {
            1.0
        };
        let svg = curves_svg(
            &title,
            "bins read (the reference line's)",
            y,
            y_max,
            a.effect_pp.is_none().then_some(0.05),
            &series,
        );
        std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))?;
    }
    std::io::stdout().flush()?;
    Ok(ExitCode::SUCCESS)
}

fn report(
    a: &AbSimArgs,
    kind: &str,
    pool: &[f64],
    pool_mean: f64,
    parcels_a_block: f64,
    shift_blocks: usize,
    results: &[RuleResult],
) -> String {
    let mut s = format!(
        "{kind}\npool: {} blocks of {BLOCK_BINS} bins ({} as PROD, {} as MPC), {:.0} parcels a block, mean MPC − PROD {:+.2} pp\nshift: {} h at {} parcels/s = {} blocks ({} bins), {} shifts, runs of {} blocks, seed {}\n",
        pool.len(),
        a.prod.display(),
        a.mpc.display(),
        parcels_a_block,
        pool_mean * 100.0,
        a.hours,
        a.rate,
        shift_blocks,
        shift_blocks * BLOCK_BINS,
        a.shifts,
        a.run_blocks,
        a.seed
    );
    for r in results {
        let first =
            median(&r.first_verdict_bins).map_or("none".to_string(), |b| format!("{b} bins"));
        if a.effect_pp.is_none() {
            s.push_str(&format!(
                "{:<28} ever ahead or behind {}, at the shift's end {}, first false verdict at a median of {first}\n",
                r.rule,
                share(r.first_verdict_bins.len(), r.shifts),
                share(r.end_wrong, r.shifts),
            ));
        } else {
            s.push_str(&format!(
                "{:<28} ever ahead {}, ever behind {}, ahead at the end {}, first verdict at a median of {first}, ahead then back {}\n",
                r.rule,
                share(r.ever_ahead, r.shifts),
                share(r.ever_behind, r.shifts),
                share(r.end_ahead, r.shifts),
                share(r.flipped_back, r.shifts),
            ));
        }
    }
    s
}
