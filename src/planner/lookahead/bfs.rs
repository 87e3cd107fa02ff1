//! `bfs`: every root-to-leaf path of the lookahead tree, valued exactly (the optimum of the
//! objective MPC's search estimates).

use super::*;

/// Leaves `bfs` values in one batched critic call.
const BFS_LEAF_BATCH: usize = 64;

/// The state of one depth-first walk of `bfs` under one root child.
struct Walk {
    /// The best (value, path) found so far.
    best: Option<(f64, Vec<Action>)>,
    /// Leaves at the end of the queue, waiting for the critic: (bin, Σ r', path).
    pending: Vec<(Bin, f64, Vec<Action>)>,
    path: Vec<Action>,
    /// States built (placements applied).
    states: u64,
    /// The decision's deadline passed: the walk is abandoned, not cut short.
    timed_out: bool,
}

impl Walk {
    fn offer(&mut self, v: f64, path: &[Action]) {
        if self.best.as_ref().is_none_or(|b| v > b.0) {
            self.best = Some((v, path.to_vec()));
        }
    }
}

impl LookaheadPlanner {
    /// Every root-to-leaf path of the lookahead tree, each valued `Σ r' + V` (or `Σ r'` where the
    /// bin is done): the exact optimum of the objective MPC's search estimates. The size was
    /// checked when the planner was built (candidate cap ^ N against `--bfs-max-states`), so no
    /// cap binds here. Root children are walked in parallel, leaves valued in batches. Returns
    /// `None` if the deadline passed (the caller then takes the policy's move, marked): a search
    /// cut short is never returned as `bfs`.
    pub(super) fn bfs(
        &self,
        bin: &Bin,
        queue: &[Parcel],
        deadline: Option<Instant>,
    ) -> Option<Found> {
        let root = bin.candidates(&queue[0], &self.cfg).placements;
        let walks: Vec<Walk> = root
            .par_iter()
            .map(|p| {
                let mut b = bin.clone();
                let r = self.step(&mut b, &queue[0], p);
                let mut w = Walk {
                    best: None,
                    pending: Vec::new(),
                    path: vec![Action {
                        parcel: queue[0].seq,
                        placement: *p,
                    }],
                    states: 1,
                    timed_out: false,
                };
                self.bfs_walk(&b, queue, 1, r, &mut w, deadline);
                self.bfs_flush(&mut w);
                w
            })
            .collect();
        if walks.iter().any(|w| w.timed_out) {
            return None;
        }
        let states: u64 = walks.iter().map(|w| w.states).sum();
        let mut paths: Vec<(f64, Vec<Action>)> = walks.into_iter().filter_map(|w| w.best).collect();
        paths.sort_by(|a, b| b.0.total_cmp(&a.0));
        Some(Found {
            paths,
            trials: states.min(u32::MAX as u64) as u32,
        })
    }

    fn bfs_walk(
        &self,
        bin: &Bin,
        queue: &[Parcel],
        depth: usize,
        g: f64,
        w: &mut Walk,
        deadline: Option<Instant>,
    ) {
        if w.timed_out {
            return;
        }
        if depth == queue.len() {
            w.pending.push((bin.clone(), g, w.path.clone()));
            if w.pending.len() >= BFS_LEAF_BATCH {
                self.bfs_flush(w);
            }
            return;
        }
        let cands = bin.candidates(&queue[depth], &self.cfg);
        if cands.is_empty() {
            let path = std::mem::take(&mut w.path);
            w.offer(g, &path);
            w.path = path;
            return;
        }
        for p in &cands.placements {
            if w.states.is_multiple_of(256) && out_of_time(deadline) {
                w.timed_out = true;
                return;
            }
            w.states += 1;
            let mut b = bin.clone();
            let r = self.step(&mut b, &queue[depth], p);
            w.path.push(Action {
                parcel: queue[depth].seq,
                placement: *p,
            });
            self.bfs_walk(&b, queue, depth + 1, g + r, w, deadline);
            w.path.pop();
        }
    }

    /// Values the waiting leaves in one critic pass.
    fn bfs_flush(&self, w: &mut Walk) {
        if w.pending.is_empty() {
            return;
        }
        let pending = std::mem::take(&mut w.pending);
        let queries: Vec<StateQuery> = pending
            .iter()
            .map(|(b, _, _)| StateQuery {
                bin: b,
                cands: &[],
                queue: &[],
                value: true,
            })
            .collect();
        let values = self.model.net.evaluate(&queries);
        for ((_, g, path), e) in pending.iter().zip(values) {
            w.offer(g + e.value as f64, path);
        }
    }
}
