//! MPC-3D-BP: Monte Carlo Tree Search over the lookahead queue (the paper's section 5), and its
//! AlphaZero-style and ablated variants.
//!
//! The root is the current bin and the first queued parcel; a node at depth k is the bin after
//! placing the first k queued parcels, and its children are the valid placements of parcel k.
//! A node is terminal when its parcel has no valid placement (value 0: the bin is done) or at the
//! end of the queue, where the critic values it. The backed-up value of a trial is the paper's
//! Q′ of a whole N-step plan, `Σ_{k<N} (R_vol − λ·R_p) + V(s_N)`: the shaped rewards along its
//! path, then, from the new leaf to the end of the queue, the rewards of the policy's most likely
//! placements, then the critic at the end ([`LeafValue::Rollout`]). The states of that rollout
//! are kept in the tree as known nodes, so a later trial along the policy's path does not build
//! or value them again. Selection uses Shift-Aware PUCT, `Q̂ + c·P_SA·√N(s)/(1+N(s,a))` with
//! `P_SA = α·P_π + (1−α)/|A|`.
//!
//! Where we depart from the paper's formula, and why (each measured both ways in
//! `docs/lab/2026-12-24-results.md`):
//! * **Q̂ is normalised** ([`QNorm`]). The paper adds the raw Q, a sum of bin-volume fractions,
//!   to `c·P·√N/(1+n)`: siblings differ by ~0.01 while the exploration term is 1–6, so the prior
//!   alone decides and c means something different in every bin. By default Q is mapped to
//!   [0, 1] by the min and max of the node values seen in the tree (as MuZero does);
//!   `--q-norm siblings` normalises over a node's children instead, `--q-norm raw` is the
//!   paper's formula.
//! * **First-play value** ([`Fpu`]): an unvisited child's Q̂ is its parent's (default), the
//!   tree's worst or its best. The paper leaves it open; with 0 and positive values, a child once
//!   visited would beat every unvisited sibling forever.
//! * **The leaf's value** ([`LeafValue`]). The paper backs up the value of the N-step plan, a
//!   root-to-leaf path of its brute-force tree, and leaves open how a trial that stops short of
//!   depth N completes it; we complete it with the policy (`--leaf rollout`, default). Valuing
//!   the new leaf by the critic where it stands, as AlphaZero does (`--leaf critic`, what `mcts`
//!   does), makes the search blind to every parcel past the depth its trials reach: at n = 100 the
//!   decisions for N = 6, 7 and 8 were identical. `--leaf mix` averages the two (AlphaGo).
//! * **Subtree reuse** keeps the chosen child's subtree as a cache of what is expensive (bins after
//!   each placement, candidate sets, P_π, V) but not its visit statistics, which were gathered
//!   under the old horizon. A kept node's rolled-out value planned to the old queue's end, one
//!   parcel short of the new one, so it is redone when a trial first reaches it: the redone
//!   rollout walks the states the old rollouts left along the policy's path (their r′ known)
//!   and places, builds candidates and runs the network only from the first state not built,
//!   which it keeps too ([`MctsPlanner::walk`]). A search that reuses the subtree therefore takes
//!   exactly the decisions a fresh search with the same trials takes, only faster.
//!   `--keep-visits` ([`SearchOptions::keep_visits`]) keeps the statistics too, as AlphaZero
//!   does, and counts the kept root's visits towards the trials: fewer new trials per decision,
//!   on statistics one parcel short of the new horizon (measured in `docs/lab/2026-12-24-results.md`).
//!
//! **Batches.** Trials run in rounds of up to [`SearchOptions::batch`]: each descends by SA-PUCT
//! with a virtual loss on the nodes of the paths already taken this round (counted at the tree's
//! worst value), so the round's leaves differ; the new leaves are then built and valued together,
//! spread over the rayon pool, with one batched network pass per fixed chunk of leaves
//! ([`crate::policy::Network::evaluate`]); then every path is backed up. Selection is sequential
//! and the chunks are fixed, so a decision depends on the batch size and the trials, never on
//! the number of threads. `batch = 1` is plain sequential MCTS.
//!
//! We write the search by hand rather than take an MCTS crate: the tree must cache bins and
//! candidate sets per node, reuse subtrees, evaluate leaves in batches through our own network,
//! and explain every decision; the general crates (e.g. `mcts`) do none of these.

mod critics;
mod options;
mod plan_end;
mod rollout;
#[cfg(test)]
mod tests;
mod tree;
mod trial;

use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::{Duration, Instant};

use super::{Action, Budget, Decision, Explanation, Planner, Trajectory};
use crate::packing::{Bin, PackConfig};
use crate::parcel::Parcel;
use crate::policy::{Model, argmax};
pub use critics::ensemble;
pub use options::{AlphaMode, Choose, Fpu, LeafValue, QNorm, SearchOptions, familiarity};
use plan_end::{Continuation, Recent, continuations};
pub use plan_end::{PlanEnd, PlanEndFields, PlanEndOptions};
use tree::{NodeId, ROOT, Tree};

/// How many of `n` states go into one batched network pass: all of them on one thread (the
/// fewest, largest products), an equal share per thread otherwise. A state's numbers do not
/// depend on the others in its pass (every product is row by row, attention per state), so a
/// decision is the same on any number of threads (the test
/// `batches_decide_the_same_on_any_number_of_threads`).
fn chunk(n: usize) -> usize {
    n.div_ceil(rayon::current_num_threads()).max(1)
}

/// The MCTS planner family: `mpc`, `mpc-no-wsp`, `mpc-no-sapuct`, `mcts` and the `-gopt` ones.
pub struct MctsPlanner {
    name: &'static str,
    model: Arc<Model>,
    cfg: PackConfig,
    opts: SearchOptions,
    cache: Option<Tree>,
    /// Multiplies every reward and value (1 but in the test that the search is scale-free).
    value_scale: f64,
    /// States the network has valued for this planner so far (the work a reused tree saves).
    valued: AtomicU64,
    /// The parcels decided lately, for the plan's end ([`plan_end`]).
    recent: Recent,
    /// The training table's sizes and counts ([`PlanEnd::Mix`]'s draws).
    table: Vec<(crate::parcel::Dims, u64)>,
    /// This decision's continuations past the queue (none: the paper's value).
    ends: Vec<Continuation>,
    /// The models that value the plan's end in place of the prior's own critic ([`critics`]);
    /// empty: the prior's.
    critics: Vec<Arc<Model>>,
}

impl MctsPlanner {
    pub fn new(
        name: &'static str,
        model: Arc<Model>,
        cfg: PackConfig,
        opts: SearchOptions,
    ) -> Self {
        MctsPlanner {
            name,
            cache: None,
            value_scale: 1.0,
            valued: AtomicU64::new(0),
            recent: Recent::default(),
            table: if opts.end.plan_end == PlanEnd::Mix {
                model.item_types.representatives()
            } else {
                Vec::new()
            },
            ends: Vec::new(),
            critics: Vec::new(),
            model,
            cfg,
            opts,
        }
    }

    /// Values the plan's ends with `critics` (their ensemble, [`critics::ensemble`]) instead of
    /// the prior's own critic; none keeps the prior's.
    pub fn with_critics(mut self, critics: Vec<Arc<Model>>) -> Self {
        self.critics = critics;
        self
    }

    /// Rounds of `opts.batch` trials until `trials` are done, the root is terminal, or the next
    /// round would end past the deadline. Returns the trials run and the plan ends valued.
    fn search(
        &self,
        tree: &mut Tree,
        trials: u32,
        deadline: Option<Instant>,
        queue: &[Parcel],
        alpha: &[f64],
    ) -> (u32, u32) {
        let batch = self.opts.batch.max(1) as u32;
        let (mut done, mut ends) = (0u32, 0u32);
        // The pace a round is planned at: the dearest trial seen after the first round (which
        // builds the root and rolls out its first plan, dearer than the trials after it), so a
        // round of new leaves after one of re-visits does not run past the deadline.
        let (mut first, mut worst) = (Duration::ZERO, Duration::ZERO);
        while done < trials && !tree[ROOT].terminal {
            let mut k = batch.min(trials - done);
            // Under a deadline, the next round is cut to the trials that fit before it at that
            // pace, and none is started that would end past it: the decision then lands inside
            // its budget, not one round after it.
            if let Some(d) = deadline {
                let now = Instant::now();
                if now >= d {
                    break;
                }
                let pace = if worst.is_zero() { first } else { worst };
                if done == 0 {
                    // Nothing measured yet: one trial first, to learn the pace.
                    k = 1;
                } else if !pace.is_zero() {
                    let fit = ((d - now).as_secs_f64() / pace.as_secs_f64()).floor();
                    if fit < 1.0 {
                        break;
                    }
                    k = k.min(fit as u32);
                }
            }
            let t0 = Instant::now();
            let (t, e) = self.round(tree, k as usize, queue, alpha);
            let per_trial = t0.elapsed() / t.max(1);
            if done == 0 {
                first = per_trial;
            } else {
                worst = worst.max(per_trial);
            }
            done += t;
            ends += e;
        }
        (done, ends)
    }

    /// The path from `n` following the better child, to a leaf.
    fn best_path(t: &Tree, mut n: NodeId, queue: &[Parcel], choose: Choose) -> Vec<Action> {
        let mut out = Vec::new();
        loop {
            out.push(Action {
                parcel: queue[t[n].depth as usize - 1].seq,
                placement: t[n].placement,
            });
            match t
                .children(n)
                .filter(|&k| t[k].visits > 0)
                .max_by(|&a, &b| t.better(a, b, choose))
            {
                Some(k) => n = k,
                None => return out,
            }
        }
    }

    fn reusable(&mut self, bin: &Bin, queue: &[Parcel]) -> Option<Tree> {
        let mut tree = self.cache.take()?;
        let seqs: Vec<u32> = queue.iter().map(|p| p.seq).collect();
        let n = tree.queue.len().min(seqs.len());
        let same_queue = tree.queue[..n] == seqs[..n];
        let same_bin = tree.bin(ROOT).is_some_and(|b| b.boxes() == bin.boxes());
        if !(same_queue && same_bin) {
            return None;
        }
        tree.queue = seqs;
        Some(tree)
    }
}

impl Planner for MctsPlanner {
    fn name(&self) -> &str {
        self.name
    }

    fn new_bin(&mut self) {
        self.cache = None;
    }

    fn decide(&mut self, bin: &Bin, queue: &[Parcel], budget: &Budget) -> Decision {
        let start = Instant::now();
        if queue.is_empty() {
            return Decision::none(start.elapsed());
        }
        let trials = budget.trials_or(self.opts.default_trials);
        let deadline = budget.deadline(start);
        self.ends = continuations(
            self.opts.end.plan_end,
            self.opts.end.forecast,
            self.opts.end.mix_samples,
            &self.recent,
            queue,
            &self.table,
        );
        self.recent.arrived(&queue[0]);
        let alpha = familiarity(
            &self.model.item_types,
            queue,
            self.opts.window,
            self.opts.alpha,
        );
        let reused = if self.opts.reuse {
            self.reusable(bin, queue)
        } else {
            None
        };
        let was_reused = reused.is_some();
        let mut tree = reused.unwrap_or_else(|| Tree::new(bin, queue));
        let trials = if self.opts.keep_visits && was_reused {
            Self::go_on_from_kept(&mut tree, trials, &alpha)
        } else {
            trials
        };
        // The whole search runs on one of the pool's threads: a parallel pass called from
        // outside the pool (the console's worker, `serve`, a bench) hands its work to the pool
        // and sleeps until it is back, a cross-thread wake-up per pass (a tenth of a cage
        // decision's time on one thread); from inside it, a pass on one thread runs in place.
        let (done, plan_ends) =
            rayon::scope(|_| self.search(&mut tree, trials, deadline, queue, &alpha));
        let budget_ms = deadline.map(|d| (d - start).as_secs_f64() * 1e3);
        if tree[ROOT].terminal && tree[ROOT].n_children == 0 && tree[ROOT].known {
            self.cache = None;
            return Decision {
                placement: None,
                explanation: Explanation {
                    alpha,
                    trials: done,
                    reused: was_reused,
                    plan_ends,
                    budget_ms,
                    ..Default::default()
                },
                elapsed: start.elapsed(),
            };
        }
        // Under a time alone (anytime search) the set's trial count is the floor.
        let floor = if trials == u32::MAX {
            self.opts.default_trials
        } else {
            trials
        };
        let cut_short = budget.cap_binds() || (trials == u32::MAX && deadline.is_some());
        let mut ranked: Vec<NodeId> = tree
            .children(ROOT)
            .filter(|&k| tree[k].visits > 0)
            .collect();
        ranked.sort_by(|&a, &b| tree.better(b, a, self.opts.choose));
        // Cut off by the cap (or the time) before a quarter of its trials (or of the floor), in
        // a fresh tree: a search that young ranks its moves on a visit or two each, so the
        // policy's move is the better answer; so it is when no trial reached a child at all.
        let young = cut_short && !was_reused && done < floor.div_ceil(4) && !tree[ROOT].terminal;
        let Some(&chosen) = ranked.first().filter(|_| !young) else {
            return self.fallback(
                bin,
                queue,
                alpha,
                (done, plan_ends, budget_ms),
                was_reused,
                start,
            );
        };
        let trajectories: Vec<Trajectory> = ranked
            .iter()
            .take(self.opts.top_k)
            .map(|&k| Trajectory {
                actions: Self::best_path(&tree, k, queue, self.opts.choose),
                visits: tree[k].visits,
                q: tree[k].q(),
                prior: tree[k].prior,
            })
            .collect();
        let placement = tree[chosen].placement;
        self.cache = (self.opts.reuse && tree.bin(chosen).is_some())
            .then(|| tree.subtree(chosen, self.opts.leaf.rolls_out(), self.opts.keep_visits));
        Decision {
            placement: Some(placement),
            explanation: Explanation {
                alpha,
                trajectories,
                chosen: Some(0),
                trials: done,
                reused: was_reused,
                fell_back: false,
                plan_ends,
                budget_ms,
            },
            elapsed: start.elapsed(),
        }
    }
}

impl MctsPlanner {
    fn fallback(
        &mut self,
        bin: &Bin,
        queue: &[Parcel],
        alpha: Vec<f64>,
        (trials, plan_ends, budget_ms): (u32, u32, Option<f64>),
        reused: bool,
        start: Instant,
    ) -> Decision {
        self.cache = None;
        let cands = bin.candidates(&queue[0], &self.cfg);
        if cands.is_empty() {
            return Decision {
                placement: None,
                explanation: Explanation {
                    alpha,
                    trials,
                    reused,
                    plan_ends,
                    budget_ms,
                    ..Default::default()
                },
                elapsed: start.elapsed(),
            };
        }
        let probs = self.model.policy(bin, &cands.placements, queue);
        let best = argmax(&probs);
        let placement = cands.placements[best];
        Decision {
            placement: Some(placement),
            explanation: Explanation {
                alpha,
                trajectories: vec![Trajectory {
                    actions: vec![Action {
                        parcel: queue[0].seq,
                        placement,
                    }],
                    visits: 0,
                    q: 0.0,
                    prior: probs[best] as f64,
                }],
                chosen: Some(0),
                trials,
                reused,
                fell_back: true,
                plan_ends,
                budget_ms,
            },
            elapsed: start.elapsed(),
        }
    }
}
