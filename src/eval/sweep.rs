//! The time sweep (`eval --pareto MS,…`): every search among the methods again at each time a
//! decision (anytime search: `Budget::time`, no trial cap), each step against the step before
//! it window by window, so that "more time never packs less" is a table, not a hope.

use super::paired::{self, Gain};
use super::{EvalConfig, EvalReport, MethodReport, Models, ShiftTable, evaluate};
use crate::parcel::{Dims, Parcel};
use crate::planner::{Budget, PlannerError};

/// One search at one time a decision.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Step {
    pub budget_ms: f64,
    pub report: MethodReport,
    /// This step against the one before it (the same method at the next lower time), overall
    /// and in Shift; `None` at the first step.
    pub over_previous: Option<Gain>,
    pub shift_over_previous: Option<Gain>,
}

/// A search's steps, lowest time first.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Sweep {
    pub method: String,
    pub steps: Vec<Step>,
}

/// Runs `methods` (searches) at each of `budgets_ms`, the rest of `cfg` as it is.
pub fn time_sweep(
    stream: &[Parcel],
    table: &ShiftTable,
    known: &[Dims],
    methods: &[String],
    budgets_ms: &[f64],
    cfg: &EvalConfig,
    models: &Models,
) -> Result<Vec<Sweep>, PlannerError> {
    let mut ms: Vec<f64> = budgets_ms.to_vec();
    ms.sort_by(f64::total_cmp);
    ms.dedup();
    let mut reports: Vec<(f64, EvalReport)> = Vec::with_capacity(ms.len());
    for &b in &ms {
        let step = EvalConfig {
            budget: Budget {
                trials: None,
                time: Some(std::time::Duration::from_secs_f64(b / 1e3)),
                cap: None,
            },
            against: None,
            ..cfg.clone()
        };
        reports.push((b, evaluate(stream, table, known, methods, &step, models)?));
    }
    let block = cfg.window.max(cfg.stride).max(1);
    let seed = cfg.seed ^ 0xb007_57a9;
    Ok(methods
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let mut steps: Vec<Step> = Vec::new();
            for (k, (b, r)) in reports.iter().enumerate() {
                let gain = |only_shift: bool| {
                    let (_, prev) = reports.get(k.checked_sub(1)?)?;
                    let pick = |rep: &EvalReport| -> (Vec<f64>, Vec<usize>) {
                        rep.per_window[i]
                            .iter()
                            .zip(&rep.in_shift)
                            .filter(|(_, s)| !only_shift || **s)
                            .map(|(w, _)| (w.utilization, w.start))
                            .unzip()
                    };
                    let ((now, starts), (before, _)) = (pick(r), pick(prev));
                    paired::gain(&now, &before, &paired::blocks_of(&starts, block), seed)
                };
                steps.push(Step {
                    budget_ms: *b,
                    report: r.methods[i].clone(),
                    over_previous: gain(false),
                    shift_over_previous: gain(true),
                });
            }
            Sweep {
                method: m.clone(),
                steps,
            }
        })
        .collect())
}

/// The sweep as a plain-text table.
pub fn render_sweep(sweeps: &[Sweep]) -> String {
    let mut s = String::from(
        "\ntime sweep (anytime search at each time a decision; each step against the one before it, window by window, [95% paired t interval over blocks]):\n",
    );
    s.push_str(&format!(
        "{:<16} {:>9} {:>8} {:>8} {:>9} {:>8} {:>7} {:>7}  {}\n",
        "method",
        "budget",
        "util",
        "S.util",
        "ms med",
        "trials",
        "ends",
        "ends10",
        "over the step before"
    ));
    for sw in sweeps {
        for st in &sw.steps {
            let m = &st.report;
            s.push_str(&format!(
                "{:<16} {:>7.1}ms {:>8.4} {:>8.4} {:>9.3} {:>8.1} {:>7.0} {:>7.0}  {}\n",
                sw.method,
                st.budget_ms,
                m.overall.utilization,
                m.shift.utilization,
                m.ms_per_decision.median,
                m.trials_per_decision,
                m.plan_ends.median,
                m.plan_ends.p10,
                match (&st.over_previous, &st.shift_over_previous) {
                    (Some(g), sh) => format!(
                        "{:+.2}% [{:+.2}, {:+.2}]{}",
                        g.relative * 100.0,
                        g.low * 100.0,
                        g.high * 100.0,
                        sh.as_ref()
                            .map(|g| format!(
                                ", Shift {:+.2}% [{:+.2}, {:+.2}]",
                                g.relative * 100.0,
                                g.low * 100.0,
                                g.high * 100.0
                            ))
                            .unwrap_or_default()
                    ),
                    (None, _) => "-".into(),
                }
            ));
        }
    }
    s
}
