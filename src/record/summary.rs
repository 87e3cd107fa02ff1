//! What `packline inspect` says of a log, in words and as JSON: its topics and frames, and per
//! line what was packed in each mode, the searches, the shift alarm and the mode changes.
//!
//! A line's bins are counted as the console's A/B counts them ([`crate::line::ab`]): a bin
//! counts for a mode when it was packed in that mode alone and closed `full`; a bin packed in
//! both modes (a switch while it was open) is `mixed`, and one closed for another reason (the end
//! of the stream, a lost cage, a controller's own) is cut short. Both count for neither mode, so
//! that `inspect` and a replay of the same log give the same numbers.

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::json;

use super::Topic;
use super::reader::{LogContents, frames, line_of};
use crate::line::ab::{self, ModeSummary};
use crate::line::stats::quantile;
use crate::line::{BinSummary, ClosedBin, Mode, ModeChange, ShiftAlarm};

/// What both summaries of a log count: each topic's schema and messages, the lines, and the
/// first and last log times.
struct Counts {
    /// By topic; `(schema, messages)`.
    topics: BTreeMap<String, (String, usize)>,
    lines: std::collections::BTreeSet<u32>,
    span: Option<(u64, u64)>,
}

impl Counts {
    fn of(c: &LogContents) -> Counts {
        let mut topics: BTreeMap<String, (String, usize)> = BTreeMap::new();
        for m in &c.messages {
            topics
                .entry(m.topic.clone())
                .or_insert((m.schema.clone(), 0))
                .1 += 1;
        }
        let first = c.messages.iter().map(|m| m.log_time).min();
        let last = c.messages.iter().map(|m| m.log_time).max();
        Counts {
            topics,
            lines: c.messages.iter().filter_map(|m| m.line()).collect(),
            span: first.zip(last),
        }
    }
}

/// A line's searched decisions: how many, how many fell back to the policy, and the medians and
/// 10th percentiles of their trials and plan ends valued, their median ms and the median share
/// of the time given that they used.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Searches {
    pub decisions: usize,
    pub fell_back: usize,
    pub trials_p50: f64,
    pub trials_p10: f64,
    pub plan_ends_p50: f64,
    pub plan_ends_p10: f64,
    pub ms_p50: f64,
    /// `None` where no decision was given a time.
    pub time_used_p50: Option<f64>,
}

/// What one line of a log did.
#[derive(Clone, Debug, PartialEq)]
pub struct LineSummary {
    pub line: u32,
    /// Every closed bin, in order, as the A/B counts it.
    pub closed: Vec<ClosedBin>,
    /// The closed bins' own records, in the same order.
    pub bins: Vec<BinSummary>,
    pub searches: Option<Searches>,
    pub alarms: Vec<ShiftAlarm>,
    pub mode_changes: Vec<ModeChange>,
}

impl LineSummary {
    /// Line `line` of `c`.
    pub fn of(c: &LogContents, line: u32) -> LineSummary {
        let on = |t: Topic| {
            c.messages
                .iter()
                .filter(move |m| m.line() == Some(line) && m.kind() == Some(t))
        };
        let bins: Vec<BinSummary> = on(Topic::Bin)
            .filter_map(|m| serde_json::from_slice(&m.data).ok())
            .collect();
        let mut first = 0u64;
        let closed = bins
            .iter()
            .map(|b| {
                let c = ClosedBin::of(b, first);
                first += b.items as u64;
                c
            })
            .collect();
        LineSummary {
            line,
            closed,
            bins,
            searches: searches(c, line),
            alarms: on(Topic::Alarm)
                .filter_map(|m| serde_json::from_slice(&m.data).ok())
                .collect(),
            mode_changes: on(Topic::Mode)
                .filter_map(|m| serde_json::from_slice(&m.data).ok())
                .collect(),
        }
    }

    /// The bins that count for `mode`.
    pub fn mode(&self, mode: Mode) -> ModeSummary {
        ab::mode_summary(&[&self.closed], mode)
    }

    /// The closed bins that count for neither mode, with their records.
    fn left_out(&self, mixed: bool) -> impl Iterator<Item = &BinSummary> {
        self.closed
            .iter()
            .zip(&self.bins)
            .filter(move |(c, _)| c.mixed == mixed && c.counts_for().is_none())
            .map(|(_, b)| b)
    }

    fn json(&self) -> serde_json::Value {
        let modes: serde_json::Map<String, serde_json::Value> = [Mode::Prod, Mode::Mpc]
            .into_iter()
            .map(|m| {
                let s = self.mode(m);
                (
                    m.label().to_string(),
                    json!({
                        "bins": s.bins,
                        "utilization": (s.bins > 0).then_some(s.utilization),
                        "interval95": s.interval.map(|(lo, hi)| [lo, hi]),
                        "items_per_bin": (s.bins > 0).then_some(s.items),
                        "ms_median": (s.bins > 0).then_some(s.ms),
                    }),
                )
            })
            .collect();
        let bin = |b: &BinSummary| {
            json!({"bin": b.bin, "reason": b.reason, "items": b.items, "utilization": b.utilization,
                   "prod_decisions": b.prod_decisions, "mpc_decisions": b.mpc_decisions})
        };
        json!({
            "line": self.line,
            "bins_closed": self.bins.len(),
            "modes": modes,
            "mixed": self.left_out(true).map(bin).collect::<Vec<_>>(),
            "cut_short": self.left_out(false).map(bin).collect::<Vec<_>>(),
            "searches": self.searches,
            "alarms": self.alarms,
            "mode_changes": self.mode_changes,
        })
    }

    fn write(&self, s: &mut String) {
        use std::fmt::Write;
        let line = self.line;
        for mode in [Mode::Prod, Mode::Mpc] {
            let m = self.mode(mode);
            if m.bins == 0 {
                continue;
            }
            let interval = m
                .interval
                .map(|(lo, hi)| format!(" [{lo:.4}, {hi:.4}] 95%"))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "  line {line} {}: {} bins closed full, mean utilization {:.4}{interval}, {:.2} items per bin, decision ms median {:.2}",
                mode.label(),
                m.bins,
                m.utilization,
                m.items,
                m.ms
            );
        }
        let listed = |b: &BinSummary, what: &str| {
            format!(
                "bin {} ({what}, {} items, {:.4})",
                b.bin, b.items, b.utilization
            )
        };
        let mixed: Vec<String> = self
            .left_out(true)
            .map(|b| {
                listed(
                    b,
                    &format!(
                        "{} PROD and {} MPC decisions",
                        b.prod_decisions, b.mpc_decisions
                    ),
                )
            })
            .collect();
        if !mixed.is_empty() {
            let _ = writeln!(
                s,
                "  line {line} mixed, counted for neither mode: {}",
                mixed.join("; ")
            );
        }
        let cut: Vec<String> = self
            .left_out(false)
            .map(|b| listed(b, &format!("{}, {}", b.reason, b.mode.label())))
            .collect();
        if !cut.is_empty() {
            let _ = writeln!(
                s,
                "  line {line} not full, counted for neither mode: {}",
                cut.join("; ")
            );
        }
        if let Some(d) = &self.searches {
            let _ = writeln!(
                s,
                "  line {line} searches: {} decisions searched, {} fell back; trials p50 {:.0} p10 {:.0}, plan ends valued p50 {:.0} p10 {:.0}, ms p50 {:.2}{}",
                d.decisions,
                d.fell_back,
                d.trials_p50,
                d.trials_p10,
                d.plan_ends_p50,
                d.plan_ends_p10,
                d.ms_p50,
                d.time_used_p50
                    .map(|u| format!(", {:.0}% of the time given (p50)", 100.0 * u))
                    .unwrap_or_default()
            );
        }
        if !self.alarms.is_empty() {
            let alarms: Vec<String> = self
                .alarms
                .iter()
                .map(|a| {
                    format!(
                        "{} at decision {} (mean familiarity {:.2} over the last {})",
                        if a.on { "raised" } else { "cleared" },
                        a.step,
                        a.alpha,
                        a.parcels
                    )
                })
                .collect();
            let _ = writeln!(s, "  line {line} shift alarm: {}", alarms.join("; "));
        }
        if !self.mode_changes.is_empty() {
            // One per row; past SHOWN, the first and last halves and how many between.
            const SHOWN: usize = 10;
            let n = self.mode_changes.len();
            let _ = writeln!(s, "  line {line} mode changes: {n}");
            for (i, m) in self.mode_changes.iter().enumerate() {
                if n <= SHOWN || i < SHOWN / 2 || i >= n - SHOWN / 2 {
                    let _ = writeln!(s, "    {}→{} at step {} by {}", m.from, m.to, m.step, m.by);
                } else if i == SHOWN / 2 {
                    let _ = writeln!(s, "    … {} more …", n - SHOWN);
                }
            }
        }
    }
}

/// Line `line`'s searched decisions; `None` when it searched none.
fn searches(c: &LogContents, line: u32) -> Option<Searches> {
    let (mut trials, mut ends, mut ms, mut used) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut fell_back = 0usize;
    for m in c
        .messages
        .iter()
        .filter(|m| m.line() == Some(line) && m.kind() == Some(Topic::Decision))
    {
        let Some(v) = m.json() else { continue };
        let e = &v["decision"]["explanation"];
        let t = e["trials"].as_f64().unwrap_or(0.0);
        if e["fell_back"] == true {
            fell_back += 1;
        }
        if t <= 0.0 {
            continue;
        }
        trials.push(t);
        ends.push(e["plan_ends"].as_f64().unwrap_or(0.0));
        let took = v["ms"].as_f64().unwrap_or(0.0);
        ms.push(took);
        if let Some(b) = e["budget_ms"].as_f64().filter(|&b| b > 0.0) {
            used.push(took / b);
        }
    }
    if trials.is_empty() {
        return None;
    }
    for v in [&mut trials, &mut ends, &mut ms, &mut used] {
        v.sort_by(f64::total_cmp);
    }
    Some(Searches {
        decisions: trials.len(),
        fell_back,
        trials_p50: quantile(&trials, 0.5),
        trials_p10: quantile(&trials, 0.1),
        plan_ends_p50: quantile(&ends, 0.5),
        plan_ends_p10: quantile(&ends, 0.1),
        ms_p50: quantile(&ms, 0.5),
        time_used_p50: (!used.is_empty()).then(|| quantile(&used, 0.5)),
    })
}

/// What `packline inspect --json` prints: the file, whether it is whole, its lines, topics with
/// their schemas and counts, the frames of `/tf`, the time span, where a cut-off file stops,
/// every damaged byte range, and per line (`per_line`) each mode's bins, the mixed and cut-short
/// bins, the searches, the shift alarms and the mode changes.
pub fn inspect_json(c: &LogContents) -> serde_json::Value {
    let Counts {
        topics,
        lines,
        span,
    } = Counts::of(c);
    json!({
        "file": c.file,
        "bytes": c.size,
        "complete": c.complete,
        "messages": c.messages.len(),
        "time_span_s": span.map(|(a, b)| (b - a) as f64 / 1e9),
        "lines": lines,
        "topics": topics.iter().map(|(t, (schema, n))| json!({"topic": t, "schema": schema, "messages": n})).collect::<Vec<_>>(),
        "frames": frames(c),
        "per_line": lines.iter().map(|&l| LineSummary::of(c, l).json()).collect::<Vec<_>>(),
        "stopped": c.stopped.as_ref().map(|s| json!({"offset": s.offset, "reason": s.reason})),
        "damaged": c.damaged.iter().map(|d| json!({"from": d.range.start, "to": d.range.end, "reason": d.reason})).collect::<Vec<_>>(),
    })
}

/// What `packline inspect` prints, and whether the file was whole.
pub fn inspect(c: &LogContents) -> (String, bool) {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} bytes, {}",
        c.file,
        c.size,
        if c.complete {
            "complete (indexed)"
        } else {
            "NOT complete"
        }
    );
    for (name, meta) in &c.metadata {
        if name == "packline" {
            let _ = writeln!(
                s,
                "  packline {}; config {}",
                meta.get("version").map(String::as_str).unwrap_or("?"),
                meta.get("config").map(String::as_str).unwrap_or("{}")
            );
        }
    }
    let counts = Counts::of(c);
    if let Some((first, last)) = counts.span {
        let _ = writeln!(
            s,
            "  {} messages, time span {:.3} s ({} .. {} ns)",
            c.messages.len(),
            (last - first) as f64 / 1e9,
            first,
            last
        );
    } else {
        let _ = writeln!(s, "  no messages");
    }
    // The lines' topics after the others, line by line, as the file's reader expects them.
    let mut topics: Vec<(&String, &(String, usize))> = counts.topics.iter().collect();
    topics.sort_by_key(|(t, _)| (line_of(t), *t));
    let lines = counts.lines;
    let _ = writeln!(
        s,
        "  lines: {}",
        lines
            .iter()
            .map(|l| l.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for (topic, (schema, n)) in topics {
        let _ = writeln!(s, "    {topic:<24} {schema:<22} {n:>7} messages");
    }
    let frames = frames(c);
    if !frames.is_empty() {
        let _ = writeln!(
            s,
            "  frames in world (m): {}",
            frames
                .iter()
                .map(|(f, [x, y, z])| format!("{f} at ({x:.3}, {y:.3}, {z:.3})"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    for &line in &lines {
        LineSummary::of(c, line).write(&mut s);
    }
    for d in &c.damaged {
        if d.range.is_empty() {
            let _ = writeln!(s, "  damaged: {}", d.reason);
        } else {
            let _ = writeln!(
                s,
                "  damaged bytes {}..{} ({} bytes) skipped: {}",
                d.range.start,
                d.range.end,
                d.range.end - d.range.start,
                d.reason
            );
        }
    }
    if !c.damaged.is_empty() && c.stopped.is_none() {
        let _ = writeln!(
            s,
            "  every intact chunk was read; `packline inspect --recover {} OUT.mcap` writes a clean, indexed copy of it",
            c.file
        );
    }
    if let Some(stop) = &c.stopped {
        let _ = writeln!(
            s,
            "  stopped reading at byte {} of {}: {}",
            stop.offset, c.size, stop.reason
        );
        let _ = writeln!(
            s,
            "  everything above was read; `packline inspect --recover {} OUT.mcap` writes a clean, indexed copy",
            c.file
        );
    }
    (s, c.stopped.is_none() && c.damaged.is_empty())
}
