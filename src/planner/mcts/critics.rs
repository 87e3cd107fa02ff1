//! Critics apart from the prior: the plan's end valued by other models than the one whose
//! policy gives P_π, alone or as an ensemble with a pessimism term (issue "The plan's end
//! knows the stream", item 1; `--critic FILE`, repeated, and `--pessimism κ`).
//!
//! The paper values `s_N` with the critic trained beside the policy. A critic fitted to the
//! policy's own greedy returns learns what the policy makes of a bin, which is what a search that
//! departs from the policy needs least; a critic of another training run (or several, whose
//! disagreement marks the bins none of them has seen) can guide it better. With critics, V is
//!
//! `V(s) = mean_i V_i(s) − κ · sd_i V_i(s)`
//!
//! over the critics i (the population standard deviation; κ = 0 is their plain mean, and one
//! critic is that critic). The prior's own critic takes part only when its file is listed too.

/// The ensemble's value: the mean of `values` less `pessimism` times their standard deviation
/// (population). No values give 0.
pub fn ensemble(values: impl IntoIterator<Item = f64>, pessimism: f64) -> f64 {
    let vs: Vec<f64> = values.into_iter().collect();
    if vs.is_empty() {
        return 0.0;
    }
    let n = vs.len() as f64;
    let mean = vs.iter().sum::<f64>() / n;
    if pessimism == 0.0 {
        return mean;
    }
    let var = vs.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    mean - pessimism * var.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ensemble_is_the_mean_less_kappa_spreads() {
        // Values 0.2, 0.4 and 0.9: mean 0.5, deviations −0.3, −0.1, +0.4, variance
        // (0.09 + 0.01 + 0.16) / 3 = 0.26 / 3, sd 0.294392.
        let vs = [0.2, 0.4, 0.9];
        assert!((ensemble(vs, 0.0) - 0.5).abs() < 1e-12);
        let sd = (0.26f64 / 3.0).sqrt();
        assert!((sd - 0.294_392).abs() < 1e-6);
        assert!((ensemble(vs, 1.0) - (0.5 - sd)).abs() < 1e-12);
        assert!((ensemble(vs, 0.5) - (0.5 - 0.5 * sd)).abs() < 1e-12);
        // One critic is that critic, whatever κ; none is 0.
        assert_eq!(ensemble([0.7], 2.0), 0.7);
        assert_eq!(ensemble([], 1.0), 0.0);
    }
}
