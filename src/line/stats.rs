//! The statistics the A/B panel and the run summaries show, computed here so that the console's
//! drawing code only formats them: nearest-rank quantiles, a mean with its Student's t interval,
//! the per-mode summary over all lines and the paired difference on same-stream lines.

use super::{LineView, Mode};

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
fn t_975(df: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, df as f64)
        .map(|t| t.inverse_cdf(0.975))
        .unwrap_or(1.96)
}

/// The paired A/B difference on lines that pack the same stream: bin k of the lines in MPC
/// against bin k of the lines in PROD (a bin counts for the mode it closed in).
#[derive(Clone, Debug, PartialEq)]
pub struct PairedDifference {
    /// Bin indices closed in both modes.
    pub pairs: usize,
    /// Mean of (MPC − PROD) utilization over the pairs, and its 95% half-width.
    pub utilization: (f64, f64),
    /// Mean of (MPC − PROD) items per bin.
    pub items: f64,
}

pub fn paired_difference(views: &[Option<LineView>]) -> Option<PairedDifference> {
    let most = views.iter().flatten().map(|v| v.closed.len()).max()?;
    let (mut du, mut di) = (Vec::new(), Vec::new());
    for k in 0..most {
        let of = |mode: Mode| -> Option<(f64, f64)> {
            let bins: Vec<_> = views
                .iter()
                .flatten()
                .filter_map(|v| v.closed.get(k))
                .filter(|c| c.mode == mode)
                .collect();
            let n = bins.len() as f64;
            (!bins.is_empty()).then(|| {
                (
                    bins.iter().map(|c| c.utilization).sum::<f64>() / n,
                    bins.iter().map(|c| c.items as f64).sum::<f64>() / n,
                )
            })
        };
        if let (Some(m), Some(p)) = (of(Mode::Mpc), of(Mode::Prod)) {
            du.push(m.0 - p.0);
            di.push(m.1 - p.1);
        }
    }
    if du.is_empty() {
        return None;
    }
    Some(PairedDifference {
        pairs: du.len(),
        utilization: mean_ci(&du),
        items: di.iter().sum::<f64>() / di.len() as f64,
    })
}

/// The closed bins of one mode over all lines.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeSummary {
    pub bins: usize,
    /// Mean utilization and its 95% half-width.
    pub utilization: (f64, f64),
    /// Mean items per bin.
    pub items: f64,
    /// Mean of the bins' median decision ms.
    pub ms: f64,
}

/// The closed bins of every line that closed in `mode`.
pub fn mode_summary(views: &[Option<LineView>], mode: Mode) -> ModeSummary {
    let bins: Vec<_> = views
        .iter()
        .flatten()
        .flat_map(|v| v.closed.iter().filter(|c| c.mode == mode))
        .collect();
    let n = bins.len().max(1) as f64;
    let utils: Vec<f64> = bins.iter().map(|b| b.utilization).collect();
    ModeSummary {
        bins: bins.len(),
        utilization: mean_ci(&utils),
        items: bins.iter().map(|b| b.items as f64).sum::<f64>() / n,
        ms: bins.iter().map(|b| b.ms_median).sum::<f64>() / n,
    }
}
