//! A line driven headless over its stream (`packline run`): it steps until the stream ends or a
//! stop flag is raised, optionally paced to a parcel rate and switched to the other mode at a
//! given step, hands each step's events to a hook (the recorder, the per-bin JSON) and keeps the
//! run's statistics.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::stats::quantile;
use super::{BinSummary, Event, Line, Mode};

/// How a headless run is driven.
#[derive(Clone, Copy, Debug, Default)]
pub struct Drive {
    /// Switch to the other mode before this step (by "command line").
    pub switch_at: Option<u64>,
    /// One step per period at most (a parcel rate); `None`: as fast as the planner goes.
    pub period: Option<Duration>,
}

/// What a headless run measured.
#[derive(Clone, Debug, Default)]
pub struct RunStats {
    pub bins: Vec<BinSummary>,
    /// Decision wall times, ms, sorted at the end.
    pub ms: Vec<f64>,
    /// Wall time of each whole step that decided (decision, bookkeeping, the hook), ms, sorted.
    pub step_ms: Vec<f64>,
    pub rejected: usize,
    /// The stop flag ended the run before the stream did.
    pub stopped: bool,
}

/// Steps `line` to the end of its stream (or until `stop` is set), calling `hook` with the line
/// and each step's events after the step.
pub fn drive<E>(
    line: &mut Line,
    how: Drive,
    stop: &AtomicBool,
    mut hook: impl FnMut(&Line, &[Event]) -> Result<(), E>,
) -> Result<RunStats, E> {
    let mut stats = RunStats::default();
    while !line.is_finished() {
        if stop.load(Ordering::SeqCst) {
            stats.stopped = true;
            break;
        }
        let t0 = Instant::now();
        let mut events = Vec::new();
        if how.switch_at == Some(line.steps()) {
            let to = line.mode().other();
            events.extend(line.set_mode(to, "command line"));
        }
        events.extend(line.step());
        hook(line, &events)?;
        if events.iter().any(|e| matches!(e, Event::Decision(_))) {
            stats.step_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        for e in events {
            match e {
                Event::Decision(d) => stats.ms.push(d.ms),
                Event::BinClosed(b) => stats.bins.push(b),
                Event::Rejected { .. } => stats.rejected += 1,
                _ => {}
            }
        }
        if let Some(p) = how.period {
            std::thread::sleep(p.saturating_sub(t0.elapsed()));
        }
    }
    stats.ms.sort_by(f64::total_cmp);
    stats.step_ms.sort_by(f64::total_cmp);
    Ok(stats)
}

impl RunStats {
    /// The bins closed full (the last bin of a finite stream is cut short by the stream, not by
    /// the planner, so the A/B numbers are over the full ones).
    pub fn full(&self) -> impl Iterator<Item = &BinSummary> {
        self.bins.iter().filter(|b| b.reason == "full")
    }

    /// The run's one-line summary: bins, mean utilization, items per bin, decision and step times.
    pub fn summary(&self, stream: &str, planner: &str, mode: Mode) -> String {
        let full: Vec<&BinSummary> = self.full().collect();
        let closed = if full.is_empty() {
            "no bin closed full".to_string()
        } else {
            let n = full.len() as f64;
            format!(
                "{} bins closed full: mean utilization {:.4}, {:.2} items per bin",
                full.len(),
                full.iter().map(|b| b.utilization).sum::<f64>() / n,
                full.iter().map(|b| b.items).sum::<usize>() as f64 / n
            )
        };
        let last = self
            .bins
            .iter()
            .find(|b| b.reason != "full")
            .map(|b| {
                format!(
                    " (+ the last bin, cut by the end of the stream: {} items, {:.4})",
                    b.items, b.utilization
                )
            })
            .unwrap_or_default();
        format!(
            "{stream}: planner {planner} ({mode}), {closed}{last}; decision ms median {:.3} p99 {:.3}, step ms median {:.3}, {} decisions, {} rejected",
            quantile(&self.ms, 0.5),
            quantile(&self.ms, 0.99),
            quantile(&self.step_ms, 0.5),
            self.ms.len(),
            self.rejected
        )
    }
}
