//! A greedy planner: take the best placement of one scoring rule, ignore the rest of the queue.

use std::time::Instant;

use super::{Action, Budget, Decision, Explanation, Planner, Trajectory};
use crate::packing::{Bin, PackConfig};
use crate::parcel::Parcel;
use crate::policy::Heuristic;

/// How many ranked alternatives a greedy decision explains itself with.
const TOP_K: usize = 5;

pub struct Greedy {
    rule: Heuristic,
    cfg: PackConfig,
}

impl Greedy {
    pub fn new(rule: Heuristic, cfg: PackConfig) -> Self {
        Greedy { rule, cfg }
    }
}

impl Planner for Greedy {
    fn name(&self) -> &str {
        self.rule.kind.name()
    }

    fn decide(&mut self, bin: &Bin, queue: &[Parcel], _budget: &Budget) -> Decision {
        let start = Instant::now();
        let Some(parcel) = queue.first() else {
            return Decision::none(start.elapsed());
        };
        let ranked = self.rule.rank(bin, parcel, &self.cfg, TOP_K);
        let n = ranked.len().max(1) as f64;
        let trajectories: Vec<Trajectory> = ranked
            .iter()
            .enumerate()
            .map(|(i, s)| Trajectory {
                actions: vec![Action {
                    parcel: parcel.seq,
                    placement: s.placement,
                }],
                visits: 0,
                q: s.score,
                prior: 1.0 - i as f64 / n,
            })
            .collect();
        Decision {
            placement: ranked.first().map(|s| s.placement),
            explanation: Explanation {
                chosen: (!trajectories.is_empty()).then_some(0),
                trajectories,
                ..Default::default()
            },
            elapsed: start.elapsed(),
        }
    }
}
