//! Two methods on the same windows, compared window by window.
//!
//! A bin ends at the first parcel with no place, so one window's utilization can move by 0.2
//! with one early end, and a mean over a few dozen windows moves with it. The gain of a method
//! over a reference is therefore given with its interval: a percentile bootstrap, each resample
//! taking the same windows for both methods (the pairing is what makes the interval narrow:
//! both methods see the same parcels).
//!
//! **Blocks.** Windows at stride 1 share 99 of their 100 parcels, so neighbouring windows are
//! nearly the same bin, and a bootstrap that draws windows one by one, as if independent, gives
//! an interval about twice too narrow. The resample draws whole blocks instead: the windows whose
//! starts fall in the same stretch of `block` parcels (`block` ≥ the window length, [`blocks_of`])
//! go in or out together, a non-overlapping block bootstrap (Carlstein's). Windows that share no
//! parcel (PCT's stride 150 over windows of 150) are each their own block, and the interval is
//! the plain bootstrap's. The report says how many blocks an interval rests on: that, not the
//! windows, is its sample size.
//!
//! The resamples are drawn from the run's seed, so the same command prints the same interval.
//! Written here rather than taken from a crate: it is a few lines over the per-window results
//! the evaluation already holds, and the statistics crates on crates.io add a linear-algebra
//! stack for it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Bootstrap resamples per interval.
pub const RESAMPLES: usize = 2000;

/// The relative gain in mean utilization of a method over the reference on a set of windows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Gain {
    /// mean(method) / mean(reference) − 1.
    pub relative: f64,
    /// The 2.5% and 97.5% points of `relative` over the bootstrap resamples.
    pub low: f64,
    pub high: f64,
    /// Windows where the method packed more (less) than the reference.
    pub ahead: usize,
    pub behind: usize,
    pub windows: usize,
    /// The blocks of overlapping windows the resamples drew ([`blocks_of`]).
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
/// interval from resampling whole blocks: `block[i]` is window i's block ([`blocks_of`]); the
/// windows of a block must be next to each other. `None` when there are no windows or the
/// reference packed nothing.
pub fn gain(method: &[f64], reference: &[f64], block: &[usize], seed: u64) -> Option<Gain> {
    assert_eq!(method.len(), reference.len(), "paired results per window");
    assert_eq!(method.len(), block.len(), "one block per window");
    let n = method.len();
    let ratio = |sum_m: f64, sum_r: f64| (sum_r > 0.0).then(|| sum_m / sum_r - 1.0);
    let relative = ratio(method.iter().sum(), reference.iter().sum())?;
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
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut samples: Vec<f64> = (0..RESAMPLES)
        .map(|_| {
            let (mut m, mut r) = (0.0, 0.0);
            for _ in 0..k {
                let (bm, br) = sums[rng.gen_range(0..k)];
                m += bm;
                r += br;
            }
            // A resample of windows where the reference packed nothing has no ratio; it
            // counts as no gain.
            ratio(m, r).unwrap_or(0.0)
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((q * RESAMPLES as f64) as usize).min(RESAMPLES - 1)];
    Some(Gain {
        relative,
        low: at(0.025),
        high: at(0.975),
        ahead: method.iter().zip(reference).filter(|(m, r)| m > r).count(),
        behind: method.iter().zip(reference).filter(|(m, r)| m < r).count(),
        windows: n,
        blocks: k,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn the_same_seed_gives_the_same_interval() {
        let r = [0.5, 0.6, 0.4, 0.8, 0.3, 0.55];
        let m = [0.52, 0.58, 0.49, 0.8, 0.35, 0.5];
        assert_eq!(
            gain(&m, &r, &each(m.len()), 5),
            gain(&m, &r, &each(m.len()), 5)
        );
        assert_ne!(
            gain(&m, &r, &each(m.len()), 5),
            gain(&m, &r, &each(m.len()), 6)
        );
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

    #[test]
    fn blocks_of_overlapping_windows_widen_the_interval_and_cover_the_truth() {
        let (windows, w) = (1200, 20);
        let starts: Vec<usize> = (0..windows).collect();
        let blocks = blocks_of(&starts, w);
        assert_eq!(blocks[..3], [0, 0, 0]);
        assert_eq!(blocks[w], 1);
        let seeds = 100;
        let (mut covered, mut naive_covered, mut wider) = (0, 0, 0);
        for seed in 0..seeds {
            let (m, r) = sliding(seed, windows, w);
            let b = gain(&m, &r, &blocks, seed).unwrap();
            let n = gain(&m, &r, &each(windows), seed).unwrap();
            assert_eq!(
                (b.windows, b.blocks, n.blocks),
                (windows, windows / w, windows)
            );
            assert_eq!(b.relative, n.relative);
            covered += (b.low <= 0.04 && 0.04 <= b.high) as u32;
            naive_covered += (n.low <= 0.04 && 0.04 <= n.high) as u32;
            wider += (b.high - b.low > 2.0 * (n.high - n.low)) as u32;
        }
        // The stated rate is 95%: over 100 seeds, at least 88 (the binomial's 3 sd below);
        // the window-by-window bootstrap, blind to the overlap, covers far less often.
        assert!(
            covered >= 88,
            "the block interval covered the truth {covered} times in 100"
        );
        assert!(
            naive_covered < 70,
            "the naive one covered it {naive_covered} times"
        );
        assert_eq!(
            wider, seeds as u32,
            "the block interval is over twice the naive width"
        );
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
