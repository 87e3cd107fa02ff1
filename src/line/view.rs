//! What a watcher (the console, a remote client) sees of a line, and the running tally a line's
//! driver keeps to build it.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::{Event, Line, Mode, QueueEntry};
use crate::packing::{BinSpec, Placement};
use crate::planner::Decision;

/// A closed bin as the A/B panel counts it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosedBin {
    /// The mode the bin closed in.
    pub mode: Mode,
    pub utilization: f64,
    pub items: usize,
    /// Median decision time over the bin, ms.
    pub ms_median: f64,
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
    pub utilization: f64,
    pub closed: Vec<ClosedBin>,
    pub ms: f64,
    /// The last decision ran past the line's time budget.
    pub behind: bool,
    pub steps: u64,
    pub finished: bool,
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
            utilization: line.bin().utilization(),
            closed: tally.closed.clone(),
            ms: tally.ms,
            behind: tally.behind,
            steps: line.steps(),
            finished: line.is_finished(),
            note: tally.note.clone(),
        }
    }
}

/// What a line's driver keeps from its events for the view: closed bins, the last decision and
/// whether it ran late.
#[derive(Clone, Debug, Default)]
pub struct Tally {
    pub closed: Vec<ClosedBin>,
    pub last: Option<Decision>,
    pub ms: f64,
    pub behind: bool,
    pub note: Option<String>,
}

impl Tally {
    /// Takes in one event; `budget` is the line's time budget per decision.
    pub fn observe(&mut self, e: &Event, budget: Option<Duration>) {
        match e {
            Event::Decision(d) => {
                self.ms = d.ms;
                // 5% grace: a decision that lands just on its budget is not behind.
                self.behind = budget.is_some_and(|b| d.ms > b.as_secs_f64() * 1e3 * 1.05);
                self.last = Some(d.decision.clone());
            }
            Event::BinClosed(b) => self.closed.push(ClosedBin {
                mode: b.mode,
                utilization: b.utilization,
                items: b.items,
                ms_median: b.ms_median,
            }),
            _ => {}
        }
    }
}
