//! The statistics the run summaries and the A/B ([`super::ab`]) build on: nearest-rank
//! quantiles and a mean with its Student's t interval.

/// The `q` quantile of sorted values by nearest rank (0 for none).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Mean and 95% half-width of `v`: Student's t with n − 1 degrees of freedom (a few bins in, the
/// normal approximation's 1.96 would claim more than the data show).
pub fn mean_ci(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let m = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (m, 0.0);
    }
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, t_975(v.len() - 1) * (var / n).sqrt())
}

/// The 97.5% quantile of Student's t with `df` degrees of freedom.
pub(crate) fn t_975(df: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, df as f64)
        .map(|t| t.inverse_cdf(0.975))
        .unwrap_or(1.96)
}
