//! The learned production policy as a planner: the most probable candidate, alone.

use std::sync::Arc;
use std::time::Instant;

use super::{Action, Budget, Decision, Explanation, Planner, Trajectory};
use crate::packing::{Bin, PackConfig};
use crate::parcel::Parcel;
use crate::policy::Model;

/// How many of the most probable candidates a decision lists.
const TOP_K: usize = 5;

pub struct PolicyPlanner {
    name: &'static str,
    model: Arc<Model>,
    cfg: PackConfig,
}

impl PolicyPlanner {
    pub fn new(name: &'static str, model: Arc<Model>, cfg: PackConfig) -> Self {
        PolicyPlanner { name, model, cfg }
    }
}

impl Planner for PolicyPlanner {
    fn name(&self) -> &str {
        self.name
    }

    fn decide(&mut self, bin: &Bin, queue: &[Parcel], _budget: &Budget) -> Decision {
        let start = Instant::now();
        let Some(parcel) = queue.first() else {
            return Decision::none(start.elapsed());
        };
        let cands = bin.candidates(parcel, &self.cfg);
        if cands.is_empty() {
            return Decision::none(start.elapsed());
        }
        let probs = self.model.policy(bin, &cands.placements, queue);
        let mut order: Vec<usize> = (0..probs.len()).collect();
        order.sort_by(|&a, &b| probs[b].total_cmp(&probs[a]).then(a.cmp(&b)));
        let trajectories = order
            .iter()
            .take(TOP_K)
            .map(|&i| Trajectory {
                actions: vec![Action {
                    parcel: parcel.seq,
                    placement: cands.placements[i],
                }],
                visits: 0,
                q: probs[i] as f64,
                prior: probs[i] as f64,
            })
            .collect();
        Decision {
            placement: Some(cands.placements[order[0]]),
            explanation: Explanation {
                trajectories,
                chosen: Some(0),
                ..Default::default()
            },
            elapsed: start.elapsed(),
        }
    }
}
