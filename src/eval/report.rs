//! Tables and files an evaluation writes.

use std::path::Path;

use super::{EvalReport, Gain};
use crate::parcel::Parcel;

/// The report as a plain-text table.
pub fn render_table(r: &EvalReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "setting {} ({}), bin {}x{}x{}, window {} stride {}, lookahead {}: {} windows, {} in Shift; upper bound {:.4} overall, {:.4} shift\n",
        r.setting, r.stability, r.bin[0], r.bin[1], r.bin[2], r.window, r.stride, r.lookahead, r.windows, r.shift_windows, r.bound[0], r.bound[1]
    ));
    s.push_str(&format!(
        "Shift: the windows least likely under {}\n",
        r.shift_table
    ));
    // What the searches ran at their plans' ends and what valued them, each where said.
    let said: Vec<String> = [
        (!r.plan_end.is_empty()).then(|| r.plan_end.clone()),
        (!r.critic.is_empty()).then(|| format!("valued by {}", r.critic)),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !said.is_empty() {
        s.push_str(&format!("Plan ends (searches): {}\n", said.join(", ")));
    }
    s.push_str(&format!(
        "{:<16} {:>8} {:>7} {:>7} | {:>8} {:>7} {:>7} | {:>9} {:>9} {:>8} {:>7} {:>5}\n",
        "method",
        "util",
        "items",
        "%bound",
        "S.util",
        "S.items",
        "%bound",
        "ms med",
        "ms p99",
        "trials",
        "ends",
        "viol"
    ));
    s.push_str(&format!("{}\n", "-".repeat(121)));
    for m in &r.methods {
        s.push_str(&format!(
            "{:<16} {:>8.4} {:>7.2} {:>6.1}% | {:>8.4} {:>7.2} {:>6.1}% | {:>9.4} {:>9.4} {:>8.1} {:>7.0} {:>5}\n",
            m.name,
            m.overall.utilization,
            m.overall.items,
            m.overall.bound_share * 100.0,
            m.shift.utilization,
            m.shift.items,
            m.shift.bound_share * 100.0,
            m.ms_per_decision.median,
            m.ms_per_decision.p99,
            m.trials_per_decision,
            m.plan_ends.median,
            m.violations
        ));
    }
    // A trial's cost in policy decisions, from this run: a search's ms a decision over its
    // trials a decision, over the policy's ms a decision.
    if let Some(p) = r
        .methods
        .iter()
        .find(|m| m.name == "policy")
        .filter(|p| p.ms_per_decision.median > 0.0)
    {
        for m in r.methods.iter().filter(|m| m.trials_per_decision > 0.0) {
            let per_trial = m.ms_per_decision.median / m.trials_per_decision;
            s.push_str(&format!(
                "trial cost: {} {:.4} ms a trial (median ms / mean trials) = {:.1} policy decisions ({:.4} ms)\n",
                m.name,
                per_trial,
                per_trial / p.ms_per_decision.median,
                p.ms_per_decision.median
            ));
        }
    }
    if let Some(first) = r.paired.first() {
        s.push_str(&format!(
            "\nrelative to {} (utilization, window by window; [95% interval]: a paired t interval over blocks of windows whose starts share a stretch of {} parcels, adjacent blocks' covariance counted; windows ahead / behind; blocks):\n",
            first.against,
            first.block_parcels
        ));
        for p in &r.paired {
            s.push_str(&format!(
                "{:<16} overall {}  | Shift {}\n",
                p.method,
                gain_cell(p.overall.as_ref()),
                gain_cell(p.shift.as_ref())
            ));
        }
    }
    s
}

fn gain_cell(g: Option<&Gain>) -> String {
    match g {
        Some(g) => format!(
            "{:>+7.2}% [{:>+6.2}%, {:>+6.2}%] {:>5} / {:<5} {:>4} blocks",
            g.relative * 100.0,
            g.low * 100.0,
            g.high * 100.0,
            g.ahead,
            g.behind,
            g.blocks
        ),
        None => format!("{:<51}", "no windows"),
    }
}

/// Writes one row per (method, window): `method,window,shift,utilization,items,bound`, so that
/// runs made apart (the same windows, stream and seed) can be compared window by window.
pub fn write_per_window(r: &EvalReport, path: &Path) -> std::io::Result<()> {
    let f = std::fs::File::create(path)?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(f));
    w.write_record(["method", "window", "shift", "utilization", "items", "bound"])?;
    for (m, results) in r.methods.iter().zip(&r.per_window) {
        for (res, shift) in results.iter().zip(&r.in_shift) {
            w.write_record([
                m.name.clone(),
                res.start.to_string(),
                shift.to_string(),
                format!("{:.6}", res.utilization),
                res.items.to_string(),
                format!("{:.6}", res.bound),
            ])?;
        }
    }
    w.flush()
}

/// Writes `DIR/METHOD.csv`: one row per placed parcel, `window,parcel_id,x,y,z,dx,dy,dz`.
pub fn write_placements(r: &EvalReport, stream: &[Parcel], dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    for (m, results) in r.methods.iter().zip(&r.per_window) {
        let f = std::fs::File::create(dir.join(format!("{}.csv", m.name)))?;
        let mut w = csv::Writer::from_writer(std::io::BufWriter::new(f));
        w.write_record(["window", "parcel_id", "x", "y", "z", "dx", "dy", "dz"])?;
        for res in results {
            for b in &res.boxes {
                let id = stream
                    .get(b.parcel as usize)
                    .map(|p| p.id.as_str())
                    .unwrap_or("?");
                let nums = [b.x, b.y, b.z, b.dx, b.dy, b.dz].map(|v| v.to_string());
                w.write_record(
                    [res.start.to_string().as_str(), id]
                        .into_iter()
                        .chain(nums.iter().map(String::as_str)),
                )?;
            }
        }
        w.flush()?;
    }
    Ok(())
}
