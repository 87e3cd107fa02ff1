//! `packline fit`'s report files: report.md (the sealed tail's table, what was chosen on dev and
//! each stage's time) and report.svg (utilization against decision time on the sealed tail).

use std::path::Path;

use packline::eval::paired::{Gain, blocks_of, gain};

use super::{
    Measured as FitMeasured, MethodLine as FitMethodLine, PerWindow, StageRecord as FitStage,
};

pub(crate) struct Inputs<'a> {
    pub(crate) log: &'a Path,
    pub(crate) setting: &'a str,
    pub(crate) bin: &'a str,
    pub(crate) lookahead: usize,
    pub(crate) window: usize,
    pub(crate) sealed: &'a [FitMethodLine],
    pub(crate) windows: &'a PerWindow,
    pub(crate) curve: &'a [(u32, FitMethodLine)],
    pub(crate) chosen: &'a FitMeasured,
    pub(crate) settings: &'a FitStage,
    pub(crate) prior: &'a FitStage,
    pub(crate) stages: &'a [FitStage],
    pub(crate) cut_by_budget: bool,
    pub(crate) decision_ms: Option<f64>,
}

/// The gain of `method` over `reference` on the report's windows, with its interval.
fn paired(w: &PerWindow, method: &str, reference: &str, window: usize) -> Option<Gain> {
    let m = &w.iter().find(|(n, _)| n == method)?.1;
    let r = &w.iter().find(|(n, _)| n == reference)?.1;
    let starts: Vec<usize> = r.iter().map(|(s, _)| *s).collect();
    let mv: Vec<f64> = m.iter().map(|(_, u)| *u).collect();
    let rv: Vec<f64> = r.iter().map(|(_, u)| *u).collect();
    (mv.len() == rv.len()).then_some(())?;
    gain(&mv, &rv, &blocks_of(&starts, window), 0)
}

fn cell(g: Option<&Gain>) -> String {
    match g {
        Some(g) => format!(
            "{:+.2}% [{:+.2}, {:+.2}]",
            g.relative * 100.0,
            g.low * 100.0,
            g.high * 100.0
        ),
        None => "–".into(),
    }
}

pub(crate) fn markdown(i: &Inputs<'_>) -> String {
    let mut s = String::new();
    let heuristics: Vec<&FitMethodLine> = i
        .sealed
        .iter()
        .filter(|m| !["policy", "policy-reorder", "mpc"].contains(&m.name.as_str()))
        .collect();
    let best_h = heuristics
        .iter()
        .max_by(|a, b| a.utilization.total_cmp(&b.utilization));
    let util = |n: &str| {
        i.sealed
            .iter()
            .find(|m| m.name == n)
            .map_or(0.0, |m| m.utilization)
    };
    // The first line: whether the PROD policy beats every heuristic (dev, where it was
    // decided, then the sealed tail).
    let pr = &i.prior.result;
    let dev_ok = pr["beats_every_heuristic_on_dev"]
        .as_bool()
        .unwrap_or(false);
    let h_name = pr["dev_best_heuristic"]["name"].as_str().unwrap_or("?");
    let h_u = pr["dev_best_heuristic"]["utilization"]
        .as_f64()
        .unwrap_or(0.0);
    let p_u = pr["dev_policy"].as_f64().unwrap_or(0.0);
    let levers: Vec<String> = pr["levers"]
        .as_array()
        .map(|v| {
            v.iter()
                .map(|l| {
                    let name = l["lever"].as_str().unwrap_or("?");
                    match (l["dev_policy"].as_f64(), l["skipped"].as_str()) {
                        (Some(u), _) => format!("{name} (dev policy {u:.4})"),
                        (None, Some(why)) => format!("{name} skipped: {why}"),
                        _ => name.to_string(),
                    }
                })
                .collect()
        })
        .unwrap_or_default();
    if !dev_ok {
        s.push_str(&format!(
            "**The PROD policy packs less than `{h_name}` on dev: {p_u:.4} against {h_u:.4}**, after {}. A PROD line of this set does worse than that rule of thumb.\n\n",
            if levers.is_empty() { "no lever".to_string() } else { levers.join("; ") }
        ));
    } else {
        s.push_str(&format!(
            "The PROD policy packs at least every heuristic on dev: {p_u:.4} against `{h_name}`'s {h_u:.4}{}.\n\n",
            if levers.is_empty() {
                String::new()
            } else {
                format!(", after {}", levers.join("; "))
            }
        ));
    }
    s.push_str(&format!(
        "# packline fit: `{}`\n\n",
        i.log.file_name().map_or_else(
            || i.log.display().to_string(),
            |n| n.to_string_lossy().into_owned()
        )
    ));
    let windows = i.windows.first().map_or(0, |(_, v)| v.len());
    let blocks = i
        .windows
        .first()
        .map(|(_, v)| {
            let starts: Vec<usize> = v.iter().map(|(s, _)| *s).collect();
            let b = blocks_of(&starts, i.window);
            b.windows(2).filter(|x| x[0] != x[1]).count() + usize::from(!b.is_empty())
        })
        .unwrap_or(0);
    let c = &i.chosen.candidate;
    s.push_str(&format!(
        "## The sealed tail (reported on; nothing was chosen on it)\n\n{windows} evenly spaced windows of {} parcels ({blocks} blocks), setting {}, bin {}, lookahead {}; `mpc` runs `set.json`: {} trials, `--plan-end {} --forecast {}`{}, chosen on dev{}.\n\n",
        i.window,
        i.setting,
        i.bin,
        i.lookahead,
        c.trials,
        c.plan_end,
        c.forecast,
        c.lambda.map_or(String::new(), |l| format!(", λ {l}")),
        match i.decision_ms {
            Some(ms) => format!(" as the most that fit 80% of the line's {ms} ms a decision on this machine"),
            None => " at the trials given (`--trials`)".into(),
        }
    ));
    s.push_str("| method | utilization | items | ms a decision (median) | trials | vs `policy` [95%] | vs `policy-reorder` [95%] |\n|---|---:|---:|---:|---:|---|---|\n");
    for m in i.sealed {
        let vs = |r: &str| {
            if m.name == r {
                "–".to_string()
            } else {
                cell(paired(i.windows, &m.name, r, i.window).as_ref())
            }
        };
        s.push_str(&format!(
            "| `{}` | {:.4} | {:.2} | {:.3} | {:.1} | {} | {} |\n",
            m.name,
            m.utilization,
            m.items,
            m.ms,
            m.trials,
            vs("policy"),
            vs("policy-reorder")
        ));
    }
    s.push_str(&format!(
        "\nIntervals: {}.\n\n",
        packline::eval::paired::METHOD
    ));
    if let Some(h) = best_h {
        let p = util("policy");
        s.push_str(&format!(
            "On the sealed tail the policy {}: {p:.4} against `{}`'s {:.4}.\n\n",
            if p >= h.utilization {
                "packs at least every heuristic, the best of them included"
            } else {
                "packs less than the best heuristic"
            },
            h.name,
            h.utilization
        ));
    }
    if !i.curve.is_empty() {
        s.push_str("### `mpc` against its time, sealed tail (report.svg)\n\n| trials | utilization | ms a decision (median) |\n|---:|---:|---:|\n");
        for (n, m) in i.curve {
            s.push_str(&format!("| {n} | {:.4} | {:.3} |\n", m.utilization, m.ms));
        }
        s.push_str(&format!(
            "| {} | {:.4} | {:.3} |\n\n",
            c.trials,
            util("mpc"),
            i.sealed
                .iter()
                .find(|m| m.name == "mpc")
                .map_or(0.0, |m| m.ms)
        ));
    }
    s.push_str("## Chosen on dev (not reported on)\n\n| plan end | K | λ | trials | dev utilization | ms a decision (median) | fits the time |\n|---|---:|---:|---:|---:|---:|---|\n");
    if let Some(ms) = i.settings.result["measured"].as_array() {
        for m in ms {
            let m: FitMeasured = match serde_json::from_value(m.clone()) {
                Ok(m) => m,
                Err(_) => continue,
            };
            let mark = if m.candidate == *c { " **chosen**" } else { "" };
            s.push_str(&format!(
                "| {} | {} | {} | {} | {:.4} | {:.3} | {}{mark} |\n",
                m.candidate.plan_end,
                m.candidate.forecast,
                m.candidate
                    .lambda
                    .map_or("default".into(), |l| l.to_string()),
                m.candidate.trials,
                m.utilization,
                m.ms_median,
                if m.fits_time { "yes" } else { "no" }
            ));
        }
    }
    if let Some(sk) = i.settings.result["skipped"].as_array()
        && !sk.is_empty()
    {
        s.push_str("\nNot measured: ");
        let v: Vec<&str> = sk.iter().filter_map(|x| x.as_str()).collect();
        s.push_str(&v.join("; "));
        s.push('\n');
    }
    s.push_str(
        "\n## Stages\n\n| stage | wall s | seed | updates | commands |\n|---|---:|---:|---:|---|\n",
    );
    for st in i.stages {
        s.push_str(&format!(
            "| {} | {:.0} | {} | {} | {} |\n",
            st.name,
            st.wall_s,
            st.seed,
            st.updates.map_or("–".into(), |u| u.to_string()),
            st.commands.len()
        ));
    }
    s.push_str(&format!(
        "\nEvery command is in manifest.json, run in this folder. {}\n",
        if i.cut_by_budget {
            "**A stage was cut by the budget** (manifest.json, `cut_by_budget`): the same command on another machine may give another set."
        } else {
            "No stage was cut by the budget: the same command gives the same set."
        }
    ));
    s
}

/// Utilization against decision time (log scale) on the sealed tail: every method a point,
/// `mpc`'s trials a line ([`packline::eval::figure`]).
pub(crate) fn svg(
    lines: &[FitMethodLine],
    curve: &[(u32, FitMethodLine)],
    setting: &str,
) -> String {
    use packline::eval::figure::{Point, Series, pareto_svg};
    let points: Vec<Point> = lines
        .iter()
        .map(|m| Point {
            name: m.name.clone(),
            ms: m.ms,
            utilization: m.utilization,
        })
        .collect();
    let mut mpc_line: Vec<(f64, f64)> = curve.iter().map(|(_, m)| (m.ms, m.utilization)).collect();
    if let Some(m) = lines.iter().find(|m| m.name == "mpc") {
        mpc_line.push((m.ms, m.utilization));
    }
    pareto_svg(
        &format!("Utilization against decision time, sealed tail ({setting})"),
        &points,
        &[Series {
            name: "mpc".into(),
            points: mpc_line,
        }],
    )
}
