//! What the console's paired A/B verdict ([`crate::line::ab`]) says when an operator reads it
//! after every bin, all shift long: simulated shifts resampled from real paired runs.
//!
//! **The pool.** Two lines packed the same stream (`packline run --json` of each, one JSON
//! closed bin a line): one is taken as PROD, the other as MPC, whatever planners they ran. Their
//! blocks are the A/B's own ([`crate::line::ab::blocks`]), so the simulation reads the statistic
//! the panel computes.
//!
//! **A shift** is `blocks` blocks, drawn as runs of [`SimOptions::run_blocks`] consecutive
//! blocks of the pool from uniformly random starts (a moving-block bootstrap, circular), which
//! keeps the pool's own correlation between neighbouring blocks. Its block differences are
//! read one block at a time by each rule ([`crate::line::ab::Sequence`]: the anytime-valid
//! confidence sequence the panel uses, and the fixed-n t interval it used before).
//!
//! - **A/A** (`effect: None`): the two lines are the same configuration (e.g. one planner with
//!   two seeds), so their labels are exchangeable. Each run's labels are swapped at random
//!   (its differences change sign), which makes the true difference exactly 0 and keeps the
//!   real spread. Any "ahead" or "behind" is a false alarm.
//! - **A/B** (`effect: Some(d)`): the pool's differences are centred and moved to `d` (MPC − PROD
//!   utilization), keeping their spread. "Ahead" is right, "behind" wrong.
//!
//! Every random choice takes [`SimOptions::seed`].

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::line::ab::{BLOCK_BINS, BlockPair, Sequence, Verdict};

/// How the shifts are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    pub shifts: usize,
    /// Blocks a shift holds (3 bins each).
    pub blocks: usize,
    /// Consecutive pool blocks per resampled run.
    pub run_blocks: usize,
    /// `None`: A/A, labels swapped at random. `Some(d)`: differences moved to mean `d`.
    pub effect: Option<f64>,
    pub seed: u64,
}

/// One rule's reads over the simulated shifts.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleResult {
    pub rule: &'static str,
    pub shifts: usize,
    /// Shifts that ever read "ahead".
    pub ever_ahead: usize,
    /// Shifts that ever read "behind".
    pub ever_behind: usize,
    /// Shifts whose last read (end of shift) names a wrong side: any side under A/A, the side
    /// opposite the effect under A/B.
    pub end_wrong: usize,
    /// Shifts whose last read is "ahead".
    pub end_ahead: usize,
    /// For each shift that ever read a verdict, the bins at its first.
    pub first_verdict_bins: Vec<usize>,
    /// Shifts that read "ahead" and later read "not yet" or "behind".
    pub flipped_back: usize,
    /// Share of shifts that have read "ahead" or "behind" by each block's end, block by block.
    pub curve: Vec<f64>,
}

/// The pool's block differences, MPC − PROD.
pub fn deltas(pool: &[BlockPair]) -> Vec<f64> {
    pool.iter().map(BlockPair::delta).collect()
}

/// One shift's block differences.
fn draw(d: &[f64], mean: f64, o: &SimOptions, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut out = Vec::with_capacity(o.blocks);
    while out.len() < o.blocks {
        let start = rng.gen_range(0..d.len());
        let sign = if o.effect.is_none() && rng.gen_bool(0.5) {
            -1.0
        } else {
            1.0
        };
        for k in 0..o.run_blocks.max(1) {
            if out.len() == o.blocks {
                break;
            }
            let x = d[(start + k) % d.len()];
            out.push(match o.effect {
                None => sign * x,
                Some(e) => x - mean + e,
            });
        }
    }
    out
}

/// A reading rule: its name and how to start its sequence.
type Rule = (&'static str, fn() -> Sequence);

/// Reads every simulated shift with each rule; `None` for an empty pool.
pub fn simulate(pool: &[f64], o: &SimOptions) -> Option<Vec<RuleResult>> {
    if pool.is_empty() || o.blocks == 0 || o.shifts == 0 {
        return None;
    }
    let mean = pool.iter().sum::<f64>() / pool.len() as f64;
    let rules: [Rule; 2] = [
        ("anytime-valid (the panel's)", Sequence::anytime),
        ("fixed-n t (before)", Sequence::fixed_n),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let shifts: Vec<Vec<f64>> = (0..o.shifts)
        .map(|_| draw(pool, mean, o, &mut rng))
        .collect();
    let out = rules
        .iter()
        .map(|&(rule, make)| {
            let mut r = RuleResult {
                rule,
                shifts: o.shifts,
                ever_ahead: 0,
                ever_behind: 0,
                end_wrong: 0,
                end_ahead: 0,
                first_verdict_bins: Vec::new(),
                flipped_back: 0,
                curve: vec![0.0; o.blocks],
            };
            for shift in &shifts {
                let mut s = make();
                let (mut ahead, mut behind, mut first, mut back) = (false, false, None, false);
                let mut last = Verdict::NotYet;
                for (i, &x) in shift.iter().enumerate() {
                    let bins = (i + 1) * BLOCK_BINS;
                    s.push(x, bins);
                    last = s.verdict(bins);
                    match last {
                        Verdict::Ahead { .. } => ahead = true,
                        Verdict::Behind { .. } => behind = true,
                        _ if ahead => back = true,
                        _ => {}
                    }
                    if (ahead || behind) && first.is_none() {
                        first = Some(bins);
                    }
                    if first.is_some() {
                        r.curve[i] += 1.0;
                    }
                }
                r.ever_ahead += ahead as usize;
                r.ever_behind += behind as usize;
                r.flipped_back += back as usize;
                r.end_ahead += matches!(last, Verdict::Ahead { .. }) as usize;
                r.end_wrong += match (o.effect, last) {
                    (None, v) => v.decided(),
                    (Some(e), Verdict::Ahead { .. }) => e < 0.0,
                    (Some(e), Verdict::Behind { .. }) => e > 0.0,
                    _ => false,
                } as usize;
                r.first_verdict_bins.extend(first);
            }
            for c in &mut r.curve {
                *c /= o.shifts as f64;
            }
            r
        })
        .collect();
    Some(out)
}

/// Wilson's 95% interval of a share `k / n`.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.959_964, n as f64, k as f64 / n as f64);
    let c = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let h = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((c - h).max(0.0), (c + h).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pool of block differences with spread and a little autocorrelation.
    fn pool() -> Vec<f64> {
        (0..300)
            .map(|i| 0.04 * (i as f64 * 0.9).sin() + 0.02 * (i as f64 * 2.3).cos() + 0.01)
            .collect()
    }

    #[test]
    fn the_same_seed_gives_the_same_shifts_and_the_labels_cancel_under_a_a() {
        let o = SimOptions {
            shifts: 60,
            blocks: 200,
            run_blocks: 8,
            effect: None,
            seed: 7,
        };
        let a = simulate(&pool(), &o).unwrap();
        assert_eq!(a, simulate(&pool(), &o).unwrap());
        let other = simulate(&pool(), &SimOptions { seed: 8, ..o }).unwrap();
        assert_ne!(a[0].curve, other[0].curve);
        // The curve is a share and never falls; the anytime rule alarms no more than the
        // fixed-n one read as often.
        for r in &a {
            assert!(r.curve.windows(2).all(|w| w[1] >= w[0]));
            assert!(r.curve.iter().all(|c| (0.0..=1.0).contains(c)));
        }
        let ever = |r: &RuleResult| r.ever_ahead + r.ever_behind;
        assert!(ever(&a[0]) <= ever(&a[1]), "{a:?}");
        assert!(simulate(&[], &o).is_none());
    }

    #[test]
    fn a_real_difference_is_found_and_kept() {
        let o = SimOptions {
            shifts: 40,
            blocks: 300,
            run_blocks: 8,
            effect: Some(0.05),
            seed: 1,
        };
        let r = simulate(&pool(), &o).unwrap();
        let any = &r[0];
        assert_eq!(any.ever_ahead, 40, "{any:?}");
        assert_eq!(
            (any.ever_behind, any.flipped_back, any.end_wrong),
            (0, 0, 0)
        );
        assert_eq!(any.first_verdict_bins.len(), 40);
    }

    #[test]
    fn wilson_brackets_the_share() {
        let (lo, hi) = wilson(350, 1000);
        assert!(
            (lo - 0.3207).abs() < 1e-3 && (hi - 0.3807).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 0), (0.0, 1.0));
        assert!(wilson(0, 200).0 < 1e-12 && wilson(200, 200).1 > 1.0 - 1e-12);
    }
}
