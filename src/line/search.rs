//! A line's MPC planner, shared with the searches that run on snapshots of the line outside
//! its lock (`packline serve`).

use std::sync::Arc;

use crate::packing::Bin;
use crate::parcel::Parcel;
use crate::planner::{Budget, Decision, Planner};

/// A planner with the bin it last planned for: it is told of a new bin before its next
/// decision, so closing a bin never waits for a search that holds it.
pub struct PlannerSlot {
    pub(super) planner: Box<dyn Planner>,
    pub(super) bin_index: u32,
}

impl PlannerSlot {
    pub(super) fn decide(
        &mut self,
        bin_index: u32,
        bin: &Bin,
        queue: &[Parcel],
        budget: &Budget,
    ) -> Decision {
        if self.bin_index != bin_index {
            self.planner.new_bin();
            self.bin_index = bin_index;
        }
        self.planner.decide(bin, queue, budget)
    }
}

/// The MPC planner of a line, shared with its searches.
pub type SharedPlanner = Arc<std::sync::Mutex<PlannerSlot>>;

pub(super) fn lock_planner(p: &SharedPlanner) -> std::sync::MutexGuard<'_, PlannerSlot> {
    // A search that panicked leaves a planner whose next decision starts afresh: go on.
    p.lock().unwrap_or_else(|e| e.into_inner())
}

/// A search on a snapshot of a line ([`super::Line::search`]), run with [`Search::run`] on any thread
/// while the line goes on answering; its result is kept with [`super::Line::adopt`].
pub struct Search {
    pub(super) seq: u32,
    pub(super) bin_index: u32,
    pub(super) items: usize,
    pub(super) bin: Bin,
    pub(super) queue: Vec<Parcel>,
    pub(super) planner: SharedPlanner,
}

impl Search {
    /// The parcel it plans.
    pub fn parcel_id(&self) -> &str {
        &self.queue[0].id
    }

    /// Runs the search under `budget`: the decision and its ms.
    pub fn run(&self, budget: &Budget) -> (Decision, f64) {
        let t0 = std::time::Instant::now();
        let d = lock_planner(&self.planner).decide(self.bin_index, &self.bin, &self.queue, budget);
        (d, t0.elapsed().as_secs_f64() * 1e3)
    }
}
