//! Two methods on the same windows, compared window by window.
//!
//! A bin ends at the first parcel with no place, so one window's utilization can move by 0.2
//! with one early end, and a mean over a few dozen windows moves with it. The gain of a method
//! over a reference is therefore given with its interval, paired: both methods see the same
//! windows, and the interval is over their difference.
//!
//! **Blocks.** Windows at stride 1 share 99 of their 100 parcels, so neighbouring windows are
//! nearly the same bin. The windows whose starts fall in the same stretch of `block` parcels
//! (`block` ≥ the window length, [`blocks_of`]) make one block, and the interval rests on the
//! blocks, not the windows: that is its sample size, and the report says it. Windows that share
//! no parcel (PCT's stride 150 over windows of 150) are each their own block.
//!
//! **The interval** ([`METHOD`]): a t interval over the blocks. The gain is a ratio of sums,
//! `ΣM / ΣR − 1`; its variance is the linearised (delta-method) one, from each block's
//! `d_b = M_b − (1 + gain)·R_b`. Blocks of at least a window's length are 1-dependent (the last
//! windows of one block share parcels with the first of the next, no further), so the variance
//! of `Σ d` is `Σ d_b² + 2 Σ d_b d_{b+1}`: the adjacent blocks' covariance is counted, where a
//! bootstrap of whole blocks, as before, leaves it out and covered about 89% at a nominal 95%
//! (`docs/experiments/coverage.py`). Centring on the estimated gain biases `Σ d_b² + 2 Σ d_b
//! d_{b+1}` down by about three blocks' worth, so it is scaled by `k / (k − 3)`, floored at half
//! the independent-block value, and the t quantile is taken on `(k − 1) / 2.5` degrees of
//! freedom: the lag term makes the variance estimate about twice as variable as an
//! independent one. Measured over 3,000 simulated streams of the module's own model (windows
//! as moving averages of parcels; `docs/experiments/coverage.py`): 96.0% coverage at 13
//! blocks, 94.9% at 25, 95.2% at 60, 94.4% at 150; the blocks' bootstrap it replaces gave
//! 89–91%. It is deterministic: no resampling, so no seed.
//!
//! Written here rather than taken from a crate: it is a few lines over the per-window results
//! the evaluation already holds; the t quantile is statrs'.

use serde::Serialize;

/// The interval's method, as reports name it.
pub const METHOD: &str = "paired t interval over blocks of windows (linearised ratio of sums, adjacent blocks' covariance counted, scaled k/(k − 3), (k − 1)/2.5 degrees of freedom; 94.4–96.0% measured coverage at a nominal 95% from 13 to 150 blocks, docs/experiments/coverage.py)";

/// The fewest blocks an interval is given for; below it the interval is [−100%, +100%].
pub const MIN_BLOCKS: usize = 4;

/// The relative gain in mean utilization of a method over the reference on a set of windows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Gain {
    /// mean(method) / mean(reference) − 1.
    pub relative: f64,
    /// The 95% interval of `relative` ([`METHOD`]).
    pub low: f64,
    pub high: f64,
    /// Windows where the method packed more (less) than the reference.
    pub ahead: usize,
    pub behind: usize,
    pub windows: usize,
    /// The blocks of overlapping windows the interval rests on ([`blocks_of`]).
    pub blocks: usize,
}

/// A method against the reference, overall and in Shift (`None` where that split is empty).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Paired {
    pub method: String,
    pub against: String,
    /// The blocks of the overall interval (its sample size), and their length in parcels.
    pub blocks: usize,
    pub block_parcels: usize,
    pub overall: Option<Gain>,
    pub shift: Option<Gain>,
}

/// The block of each window, from the windows' starts: windows whose starts fall in the same
/// stretch of `block` parcels share one (`block` is at least 1; give the window length, or more).
pub fn blocks_of(starts: &[usize], block: usize) -> Vec<usize> {
    starts.iter().map(|s| s / block.max(1)).collect()
}

/// The gain of `method` over `reference`, paired by index (one entry per window), with a 95%
/// interval over whole blocks: `block[i]` is window i's block ([`blocks_of`]); the windows of
/// a block must be next to each other. `None` when there are no windows or the reference
/// packed nothing. `_seed` is kept for callers; the interval draws nothing at random.
pub fn gain(method: &[f64], reference: &[f64], block: &[usize], _seed: u64) -> Option<Gain> {
    assert_eq!(method.len(), reference.len(), "paired results per window");
    assert_eq!(method.len(), block.len(), "one block per window");
    let n = method.len();
    let (sum_m, sum_r): (f64, f64) = (method.iter().sum(), reference.iter().sum());
    if n == 0 || sum_r <= 0.0 {
        return None;
    }
    let relative = sum_m / sum_r - 1.0;
    // Each block's sums, in window order.
    let mut sums: Vec<(f64, f64)> = Vec::new();
    for i in 0..n {
        if i == 0 || block[i] != block[i - 1] {
            sums.push((0.0, 0.0));
        }
        let last = sums.len() - 1;
        sums[last].0 += method[i];
        sums[last].1 += reference[i];
    }
    let k = sums.len();
    let (low, high) = if k < MIN_BLOCKS {
        (-1.0, 1.0)
    } else {
        let d: Vec<f64> = sums.iter().map(|(m, r)| m - (1.0 + relative) * r).collect();
        let v0: f64 = d.iter().map(|x| x * x).sum();
        let lag: f64 = d.windows(2).map(|p| p[0] * p[1]).sum();
        let v = (v0 + 2.0 * lag).max(0.5 * v0) * k as f64 / (k as f64 - 3.0);
        let se = v.sqrt() / sum_r;
        let half = t_quantile(0.975, (k as f64 - 1.0) / 2.5) * se;
        (relative - half, relative + half)
    };
    Some(Gain {
        relative,
        low,
        high,
        ahead: method.iter().zip(reference).filter(|(m, r)| m > r).count(),
        behind: method.iter().zip(reference).filter(|(m, r)| m < r).count(),
        windows: n,
        blocks: k,
    })
}

/// Student's t quantile at `p` on `df` degrees of freedom.
fn t_quantile(p: f64, df: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, df.max(0.5))
        .map(|t| t.inverse_cdf(p))
        .unwrap_or(f64::INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Every window its own block: the plain bootstrap.
    fn each(n: usize) -> Vec<usize> {
        (0..n).collect()
    }

    #[test]
    fn a_method_against_itself_gains_nothing_with_no_spread() {
        let u = [0.5, 0.61, 0.7, 0.42];
        let g = gain(&u, &u, &each(u.len()), 3).unwrap();
        assert_eq!((g.relative, g.low, g.high), (0.0, 0.0, 0.0));
        assert_eq!((g.ahead, g.behind, g.windows), (0, 0, 4));
    }

    #[test]
    fn a_uniform_gain_is_exact_and_its_interval_is_a_point() {
        let r = [0.5, 0.6, 0.4, 0.8, 0.3];
        let m: Vec<f64> = r.iter().map(|x| x * 1.1).collect();
        let g = gain(&m, &r, &each(m.len()), 9).unwrap();
        for v in [g.relative, g.low, g.high] {
            assert!((v - 0.1).abs() < 1e-12, "{v}");
        }
        assert_eq!((g.ahead, g.behind), (5, 0));
    }

    #[test]
    fn the_interval_holds_the_gain_and_widens_with_the_spread() {
        // The same mean gain, once spread evenly and once carried by a few windows.
        let r: Vec<f64> = (0..200).map(|i| 0.5 + 0.001 * (i % 50) as f64).collect();
        let even: Vec<f64> = r.iter().map(|x| x + 0.02).collect();
        let lumpy: Vec<f64> = r
            .iter()
            .enumerate()
            .map(|(i, x)| if i % 10 == 0 { x + 0.2 } else { *x })
            .collect();
        let (e, l) = (
            gain(&even, &r, &each(even.len()), 1).unwrap(),
            gain(&lumpy, &r, &each(lumpy.len()), 1).unwrap(),
        );
        assert!((e.relative - l.relative).abs() < 1e-9);
        for g in [&e, &l] {
            assert!(g.low <= g.relative && g.relative <= g.high);
        }
        assert!(l.high - l.low > 5.0 * (e.high - e.low));
        assert_eq!((l.ahead, l.behind), (20, 0));
    }

    #[test]
    fn the_interval_is_the_same_on_every_run() {
        let r = [0.5, 0.6, 0.4, 0.8, 0.3, 0.55];
        let m = [0.52, 0.58, 0.49, 0.8, 0.35, 0.5];
        let g = gain(&m, &r, &each(m.len()), 5).unwrap();
        assert_eq!(Some(g.clone()), gain(&m, &r, &each(m.len()), 6));
        assert!(g.low < g.relative && g.relative < g.high);
    }

    #[test]
    fn too_few_blocks_give_the_widest_interval() {
        let r = [0.5, 0.6, 0.4, 0.8];
        let m = [0.52, 0.58, 0.49, 0.8];
        let g = gain(&m, &r, &[0, 0, 1, 1], 0).unwrap();
        assert_eq!((g.blocks, g.low, g.high), (2, -1.0, 1.0));
    }

    /// Sliding windows over a synthetic stream: each parcel adds noise to every window that
    /// holds it, so window i's value is a moving average of `w` parcels' noise (the windows'
    /// autocorrelation falls linearly to 0 at a lag of `w`). The method gains 0.02 on a
    /// reference of 0.5 in expectation: the true relative gain is exactly 4%.
    fn sliding(seed: u64, windows: usize, w: usize) -> (Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = |rng: &mut ChaCha8Rng| -> Vec<f64> {
            (0..windows + w).map(|_| rng.gen_range(-0.3..0.3)).collect()
        };
        let (e, f) = (noise(&mut rng), noise(&mut rng));
        let ma = |v: &[f64], i: usize| v[i..i + w].iter().sum::<f64>() / w as f64;
        let r: Vec<f64> = (0..windows).map(|i| 0.5 + ma(&e, i)).collect();
        let m: Vec<f64> = (0..windows).map(|i| r[i] + 0.02 + ma(&f, i)).collect();
        (m, r)
    }

    /// Coverage over `seeds` simulated streams of `windows` windows of `w` parcels at stride 1,
    /// blocks of `w`: how often the interval holds the true 4%, and how often the window-by-window
    /// interval (each window its own block, blind to the overlap) does.
    fn coverage(windows: usize, w: usize, seeds: u64) -> (f64, f64, usize) {
        let starts: Vec<usize> = (0..windows).collect();
        let blocks = blocks_of(&starts, w);
        let (mut covered, mut naive, mut k, mut ratio) = (0u32, 0u32, 0, 0.0);
        for seed in 0..seeds {
            let (m, r) = sliding(seed, windows, w);
            let b = gain(&m, &r, &blocks, seed).unwrap();
            let n = gain(&m, &r, &each(windows), seed).unwrap();
            assert_eq!(b.relative, n.relative);
            ratio += (b.high - b.low) / (n.high - n.low) / seeds as f64;
            covered += (b.low <= 0.04 && 0.04 <= b.high) as u32;
            naive += (n.low <= 0.04 && 0.04 <= n.high) as u32;
            k = b.blocks;
        }
        assert!(
            ratio > 1.5,
            "the block interval is only {ratio:.2} times the naive one"
        );
        (
            covered as f64 / seeds as f64,
            naive as f64 / seeds as f64,
            k,
        )
    }

    /// The stated rate is 95%: over 2,000 seeds the interval covers the truth at least 93% of
    /// the time, with 60 blocks and with 25 (a 2,500-parcel stream's worth); the
    /// window-by-window interval covers far less.
    #[test]
    fn blocks_of_overlapping_windows_cover_the_truth_at_least_93_percent() {
        let starts: Vec<usize> = (0..100).collect();
        let blocks = blocks_of(&starts, 20);
        assert_eq!(blocks[..3], [0, 0, 0]);
        assert_eq!(blocks[20], 1);
        for (windows, w) in [(1200, 20), (500, 20)] {
            let (cov, naive, k) = coverage(windows, w, 2000);
            assert_eq!(k, windows / w);
            assert!(
                cov >= 0.93,
                "{windows} windows, {k} blocks: the interval covered the truth {cov:.3} of the time"
            );
            assert!(
                naive < 0.70,
                "the naive one covered it {naive:.3} of the time"
            );
        }
    }

    #[test]
    fn windows_that_share_no_parcel_are_each_their_own_block() {
        // PCT's protocol: windows of 150 at stride 150.
        let starts: Vec<usize> = (0..10).map(|i| i * 150).collect();
        assert_eq!(blocks_of(&starts, 150), (0..10).collect::<Vec<_>>());
        // Evenly spaced windows of 100, 40 apart: blocks of 3 (or 2) windows.
        let spaced: Vec<usize> = (0..10).map(|i| i * 40).collect();
        assert_eq!(blocks_of(&spaced, 100), [0, 0, 0, 1, 1, 2, 2, 2, 3, 3]);
    }

    #[test]
    fn nothing_to_compare_is_none() {
        assert_eq!(gain(&[], &[], &[], 0), None);
        assert_eq!(gain(&[0.3], &[0.0], &[0], 0), None);
    }
}
