//! What a watcher (the console, a remote client) sees of a line, and the running tally a line's
//! driver keeps to build it.
//!
//! A view is bounded: it carries the line's last [`RECENT_BINS`] closed bins and running totals,
//! never its whole history, so that a line that has closed 10,000 bins costs a watcher what one
//! that closed 64 does. A console keeps the history it has seen itself ([`merge_closed`]).

use std::collections::VecDeque;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::{BinSummary, Event, Line, Mode, QueueEntry};
use crate::packing::{BinSpec, Placement};
use crate::planner::Decision;

/// Closed bins a line's view carries (the latest ones); the totals count all of them.
pub const RECENT_BINS: usize = 64;

/// A closed bin as the A/B panel counts it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosedBin {
    /// The bin's index on its line.
    #[serde(default)]
    pub bin: u32,
    /// The mode the bin closed in.
    pub mode: Mode,
    /// Decisions were taken in both modes (a switch while it was open): it counts for neither.
    #[serde(default)]
    pub mixed: bool,
    /// Closed because the next parcel did not fit (`full`). A bin cut short (the end of the
    /// stream, taken away by the controller, a lost cage) counts for neither mode: its
    /// utilization says when it was cut, not how well it was packed.
    #[serde(default = "yes")]
    pub full: bool,
    /// Parcels the line placed in its bins before this one (where it starts in the stream).
    #[serde(default)]
    pub first: u64,
    pub utilization: f64,
    pub items: usize,
    /// Median decision time over the bin, ms.
    pub ms_median: f64,
}

impl ClosedBin {
    /// The bin `b` closed, with `first` parcels placed on its line before it.
    pub fn of(b: &BinSummary, first: u64) -> Self {
        ClosedBin {
            bin: b.bin,
            mode: b.mode,
            mixed: b.prod_decisions > 0 && b.mpc_decisions > 0,
            full: b.reason == "full",
            first,
            utilization: b.utilization,
            items: b.items,
            ms_median: b.ms_median,
        }
    }

    /// The mode the bin counts for in the A/B: `None` for a `mixed` one or one cut short.
    pub fn counts_for(&self) -> Option<Mode> {
        (!self.mixed && self.full).then_some(self.mode)
    }

    /// One past its last parcel's place in the stream.
    pub fn end(&self) -> u64 {
        self.first + self.items as u64
    }
}

fn yes() -> bool {
    true
}

/// The closed bins of a line, all of them: how many, and in which mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BinTotals {
    pub prod: u32,
    pub mpc: u32,
    pub mixed: u32,
    /// Bins cut short (not `full`; see [`ClosedBin::full`]).
    #[serde(default)]
    pub cut: u32,
    /// Parcels placed in closed bins.
    pub parcels: u64,
}

impl BinTotals {
    pub fn bins(&self) -> u32 {
        self.prod + self.mpc + self.mixed + self.cut
    }
}

/// Adds the closed bins of a view to `history` (a console's record of one line): the view's
/// bins replace what `history` holds from the first of them on, and bins past the line's open
/// bin are dropped (a replay stepped back). Keeps at most `cap` bins, the latest.
pub fn merge_closed(history: &mut Vec<ClosedBin>, view: &LineView, cap: usize) {
    if let Some(first) = view.closed.first() {
        let keep = history.partition_point(|c| c.bin < first.bin);
        history.truncate(keep);
        history.extend(view.closed.iter().copied());
    }
    let open = history.partition_point(|c| c.bin < view.bin_index);
    history.truncate(open);
    if history.len() > cap {
        history.drain(..history.len() - cap);
    }
}

/// A line as it stands: sent to the console after every change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineView {
    pub id: u32,
    pub name: String,
    pub mode: Mode,
    pub planner: String,
    pub bin: BinSpec,
    pub bin_index: u32,
    pub heights: Vec<u16>,
    pub last: Option<Placement>,
    pub queue: Vec<QueueEntry>,
    pub alpha: Vec<f64>,
    pub decision: Option<Decision>,
    /// The parcel `decision` decided (placed or set aside), with the queue it saw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decided: Option<QueueEntry>,
    pub utilization: f64,
    /// The last [`RECENT_BINS`] closed bins, oldest first.
    pub closed: Vec<ClosedBin>,
    /// Every closed bin, counted.
    #[serde(default)]
    pub totals: BinTotals,
    pub ms: f64,
    /// The last decision ran past the line's time budget.
    pub behind: bool,
    pub steps: u64,
    pub finished: bool,
    /// Who made the line's last mode switch (`console operator from …`, `controller`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switched_by: Option<String>,
    /// The shift alarm is on, since this decision ([`super::ShiftAlarm`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shift_alarm: Option<u64>,
    /// Parcels the feed has brought that the line has not decided yet, past its queue (a
    /// simulated line whose decisions take longer than its feed's period falls behind).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub behind_feed: u64,
    /// Something the operator must know about the line (a recording that stopped, a lost link).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

impl LineView {
    /// The view of `line` as it stands, with what its driver tracked about it.
    pub fn of(line: &Line, tally: &Tally) -> Self {
        // Familiarity of the queue as it stands now, whatever the mode, by the search's rule.
        let queue: Vec<crate::parcel::Parcel> = line.lookahead().cloned().collect();
        let alpha = crate::planner::mcts::familiarity(
            line.item_types(),
            &queue,
            line.cfg.alpha_window,
            line.cfg.alpha,
        );
        LineView {
            id: line.cfg.id,
            name: line.cfg.name.clone(),
            mode: line.mode(),
            planner: line.planner_name().to_string(),
            bin: line.bin().spec(),
            bin_index: line.bin_index(),
            heights: line.bin().heights().to_vec(),
            last: line.last_placed(),
            queue: line.lookahead_entries(),
            alpha,
            decision: tally.last.clone(),
            decided: tally.decided.clone(),
            utilization: line.bin().utilization(),
            closed: tally.closed.iter().copied().collect(),
            totals: tally.totals,
            ms: tally.ms,
            behind: tally.behind,
            steps: line.steps(),
            finished: line.is_finished(),
            behind_feed: tally.behind_feed,
            shift_alarm: tally.shift_alarm,
            switched_by: tally.switched_by.clone(),
            note: tally.note.clone(),
        }
    }
}

/// What a line's driver keeps from its events for the view: closed bins, the last decision and
/// whether it ran late.
#[derive(Clone, Debug, Default)]
pub struct Tally {
    /// The parcel of the last decision.
    pub decided: Option<QueueEntry>,
    /// The last [`RECENT_BINS`] closed bins.
    pub closed: VecDeque<ClosedBin>,
    pub totals: BinTotals,
    pub last: Option<Decision>,
    pub ms: f64,
    pub behind: bool,
    pub note: Option<String>,
    /// See [`LineView::behind_feed`].
    pub behind_feed: u64,
    /// See [`LineView::shift_alarm`].
    pub shift_alarm: Option<u64>,
    /// See [`LineView::switched_by`].
    pub switched_by: Option<String>,
}

impl Tally {
    /// Counts the closed bin `b`.
    pub fn close(&mut self, b: &BinSummary) {
        let c = ClosedBin::of(b, self.totals.parcels);
        self.totals.parcels += b.items as u64;
        match c.counts_for() {
            Some(Mode::Prod) => self.totals.prod += 1,
            Some(Mode::Mpc) => self.totals.mpc += 1,
            None if !c.full => self.totals.cut += 1,
            None => self.totals.mixed += 1,
        }
        if self.closed.len() == RECENT_BINS {
            self.closed.pop_front();
        }
        self.closed.push_back(c);
    }

    /// Takes in one event; `budget` is the line's time budget per decision.
    pub fn observe(&mut self, e: &Event, budget: Option<Duration>) {
        match e {
            Event::Decision(d) => {
                self.ms = d.ms;
                // 5% grace: a decision that lands just on its budget is not behind.
                self.behind = budget.is_some_and(|b| d.ms > b.as_secs_f64() * 1e3 * 1.05);
                self.last = Some(d.decision.clone());
                self.decided = Some(d.parcel.clone());
            }
            Event::BinClosed(b) => self.close(b),
            Event::ShiftAlarm(a) => self.shift_alarm = a.on.then_some(a.step),
            Event::ModeChanged(m) => self.switched_by = Some(m.by.clone()),
            _ => {}
        }
    }
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(bin: u32, mode: Mode, items: usize) -> BinSummary {
        BinSummary {
            line: 1,
            bin,
            mode,
            planner: "mpc".into(),
            items,
            utilization: 0.5,
            prod_decisions: if mode == Mode::Prod { items } else { 0 },
            mpc_decisions: if mode == Mode::Mpc { items } else { 0 },
            ms_median: 1.0,
            ms_p99: 2.0,
            reason: "full".into(),
        }
    }

    /// A line that has closed 10,000 bins keeps (and sends) the last 64 and counts them all;
    /// a console merging its views keeps the whole run, each bin once.
    #[test]
    fn the_tally_keeps_the_last_bins_and_counts_them_all() {
        let mut t = Tally::default();
        let mut history = Vec::new();
        for b in 0..10_000u32 {
            let mode = if b % 3 == 0 { Mode::Prod } else { Mode::Mpc };
            t.close(&summary(b, mode, 30));
            let view = LineView {
                closed: t.closed.iter().copied().collect(),
                bin_index: b + 1,
                ..view_stub()
            };
            merge_closed(&mut history, &view, usize::MAX);
        }
        assert_eq!(t.closed.len(), RECENT_BINS);
        assert_eq!(t.closed.front().unwrap().bin, 10_000 - RECENT_BINS as u32);
        assert_eq!(t.totals.bins(), 10_000);
        assert_eq!((t.totals.prod, t.totals.mpc), (3334, 6666));
        assert_eq!(t.totals.parcels, 300_000);
        assert_eq!(history.len(), 10_000);
        assert!(
            history
                .windows(2)
                .all(|w| w[1].bin == w[0].bin + 1 && w[1].first == w[0].end())
        );
        // A replay stepped back: bins past the open one go.
        let back = LineView {
            closed: Vec::new(),
            bin_index: 5000,
            ..view_stub()
        };
        merge_closed(&mut history, &back, usize::MAX);
        assert_eq!(history.len(), 5000);
    }

    fn view_stub() -> LineView {
        LineView {
            id: 1,
            name: "line 1".into(),
            mode: Mode::Mpc,
            planner: "mpc".into(),
            bin: crate::packing::BinSpec::JD_CAGE,
            bin_index: 0,
            heights: Vec::new(),
            last: None,
            queue: Vec::new(),
            alpha: Vec::new(),
            decision: None,
            decided: None,
            utilization: 0.0,
            closed: Vec::new(),
            totals: BinTotals::default(),
            ms: 0.0,
            behind: false,
            steps: 0,
            finished: false,
            switched_by: None,
            shift_alarm: None,
            behind_feed: 0,
            note: None,
        }
    }
}
