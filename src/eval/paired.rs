//! Two methods on the same windows, compared window by window.
//!
//! A bin ends at the first parcel with no place, so one window's utilization can move by 0.2
//! with one early end, and a mean over a few dozen windows moves with it. The gain of a method
//! over a reference is therefore given with its interval: a percentile bootstrap over the
//! windows, each resample drawing windows with replacement and taking the same windows for both
//! methods (the pairing is what makes the interval narrow: both methods see the same parcels).
//! The resamples are drawn from the run's seed, so the same command prints the same interval.
//! Written here rather than taken from a crate: it is a dozen lines over the per-window results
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
}

/// A method against the reference, overall and in Shift (`None` where that split is empty).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Paired {
    pub method: String,
    pub against: String,
    pub overall: Option<Gain>,
    pub shift: Option<Gain>,
}

/// The gain of `method` over `reference`, paired by index (one entry per window). `None` when
/// there are no windows or the reference packed nothing.
pub fn gain(method: &[f64], reference: &[f64], seed: u64) -> Option<Gain> {
    assert_eq!(method.len(), reference.len(), "paired results per window");
    let n = method.len();
    let ratio = |sum_m: f64, sum_r: f64| (sum_r > 0.0).then(|| sum_m / sum_r - 1.0);
    let relative = ratio(method.iter().sum(), reference.iter().sum())?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut samples: Vec<f64> = (0..RESAMPLES)
        .map(|_| {
            let (mut m, mut r) = (0.0, 0.0);
            for _ in 0..n {
                let i = rng.gen_range(0..n);
                m += method[i];
                r += reference[i];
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
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_method_against_itself_gains_nothing_with_no_spread() {
        let u = [0.5, 0.61, 0.7, 0.42];
        let g = gain(&u, &u, 3).unwrap();
        assert_eq!((g.relative, g.low, g.high), (0.0, 0.0, 0.0));
        assert_eq!((g.ahead, g.behind, g.windows), (0, 0, 4));
    }

    #[test]
    fn a_uniform_gain_is_exact_and_its_interval_is_a_point() {
        let r = [0.5, 0.6, 0.4, 0.8, 0.3];
        let m: Vec<f64> = r.iter().map(|x| x * 1.1).collect();
        let g = gain(&m, &r, 9).unwrap();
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
        let (e, l) = (gain(&even, &r, 1).unwrap(), gain(&lumpy, &r, 1).unwrap());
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
        assert_eq!(gain(&m, &r, 5), gain(&m, &r, 5));
        assert_ne!(gain(&m, &r, 5), gain(&m, &r, 6));
    }

    #[test]
    fn nothing_to_compare_is_none() {
        assert_eq!(gain(&[], &[], 0), None);
        assert_eq!(gain(&[0.3], &[0.0], 0), None);
    }
}
