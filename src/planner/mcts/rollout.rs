//! A trial's plan completed to the queue's end: the policy's most likely placement of each
//! remaining parcel, their shaped rewards, the critic at the end (and `--forecast`'s parcels
//! behind the queue before it), and the states on the way kept in the tree as known nodes.

use rayon::prelude::*;

use super::tree::{NodeId, Tree};
use super::{LeafValue, MctsPlanner};
use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;
use crate::policy::{StateQuery, argmax};

/// What building and valuing one leaf found.
pub(super) struct LeafEval {
    /// The leaf's bin, when it had to be built (the root's exists already).
    pub(super) bin: Option<Bin>,
    /// r' of the action that led to it.
    pub(super) reward: f64,
    pub(super) outcome: Outcome,
    /// The states its rollout went through, to keep in the tree.
    pub(super) chain: Option<Chain>,
}

pub(super) enum Outcome {
    /// A stale node's value, redone (its children are known).
    Revalued(f32),
    /// The queue ends here: the critic's value.
    EndOfQueue(f32),
    /// The parcel has no valid placement: the bin is done, value 0.
    Full,
    /// Children, the leaf's value and the critic's V.
    Expanded {
        cands: Vec<Placement>,
        p_pi: Vec<f32>,
        value: f32,
        critic: f32,
    },
}

/// The states of a rollout ([`Step`]), kept as known nodes from child `pick` of `parent` on,
/// along the policy's path: `parent` is the leaf itself when it was just expanded, or the last
/// known state a stale leaf's walk reached ([`MctsPlanner::walk`]).
pub(super) struct Chain {
    pub(super) parent: NodeId,
    pub(super) pick: usize,
    pub(super) steps: Vec<Step>,
}

/// One state of a rollout ([`LeafValue::Rollout`]): the bin after the policy's placement, the
/// r′ of that placement, and what comes after it. The tree keeps them as known nodes below the
/// leaf, so a later trial along the policy's path finds them built and valued instead of
/// building, valuing and rolling them out again: the same numbers, computed once.
pub(super) struct Step {
    pub(super) bin: Bin,
    pub(super) reward: f64,
    pub(super) end: StepEnd,
}

pub(super) enum StepEnd {
    /// The next parcel's candidates and P_π.
    Open {
        cands: Vec<Placement>,
        p_pi: Vec<f32>,
    },
    /// The queue ends here: the critic's V (scaled).
    EndOfQueue(f64),
    /// The next parcel has no placement: the bin is done.
    Full,
}

/// What [`MctsPlanner::walk`] found below a known node.
pub(super) enum Walk {
    /// The known states reach the plan's end: its value.
    Ends(f64),
    /// The rollout goes on from known `node` with its child `pick`, after the r′ `sum`.
    From { node: NodeId, pick: usize, sum: f64 },
}

/// A plan being completed by [`MctsPlanner::complete`].
pub(super) struct Plan {
    pub(super) bin: Bin,
    /// Index in the queue of the parcel placed next.
    pub(super) depth: usize,
    pub(super) next: Placement,
    /// Candidates of the parcel after it.
    pub(super) cands: Vec<Placement>,
    pub(super) sum: f64,
    pub(super) done: Option<f64>,
    /// The states it goes through, when the tree keeps them.
    pub(super) steps: Option<Vec<Step>>,
}

impl MctsPlanner {
    /// [`LeafValue::Rollout`] and [`LeafValue::Mix`]: values each expanded (or stale) leaf by
    /// its whole plan, the policy's placements to the end of the queue (mixed with the critic's
    /// V at the leaf for `Mix`). Returns the plans it completed: the plan ends it valued anew.
    pub(super) fn roll_out(
        &self,
        t: &Tree,
        jobs: &[NodeId],
        out: &mut [LeafEval],
        queue: &[Parcel],
    ) -> u32 {
        // The critic at the leaf (`Mix`) values the leaf itself, so its rollout's states are not
        // the nodes' values and are not kept.
        let keep = !self.opts.leaf.values_the_leaf();
        let mut plans = Vec::new();
        /// A leaf being rolled out.
        struct Leaf {
            /// Its index in `out`.
            i: usize,
            critic: f32,
            /// Its plan's value when the known states below it already reach the plan's end;
            /// else it is the next completed plan's.
            ends: Option<f64>,
            /// Where that plan's states are kept: [`Chain::parent`] and [`Chain::pick`].
            keep_at: Option<(NodeId, usize)>,
        }
        let mut at: Vec<Leaf> = Vec::new();
        for (i, (e, &n)) in out.iter().zip(jobs).enumerate() {
            let (from, pick, first, sum, critic) = match &e.outcome {
                Outcome::Expanded {
                    cands,
                    p_pi,
                    critic,
                    ..
                } => {
                    let pick = argmax(p_pi);
                    (n, pick, cands[pick], 0.0, *critic)
                }
                Outcome::Revalued(_) => match Self::walk(t, n) {
                    Walk::Ends(v) => {
                        at.push(Leaf {
                            i,
                            critic: t[n].critic,
                            ends: Some(v),
                            keep_at: None,
                        });
                        continue;
                    }
                    Walk::From { node, pick, sum } => {
                        let first = t[t.child(node, pick)].placement;
                        (node, pick, first, sum, t[n].critic)
                    }
                },
                Outcome::EndOfQueue(_) | Outcome::Full => continue,
            };
            // A fresh leaf's bin is in its evaluation; a known state's is in the tree.
            let bin = e
                .bin
                .as_ref()
                .filter(|_| from == n)
                .or(t.bin(from))
                .expect("state built");
            plans.push(Plan {
                bin: bin.clone(),
                depth: t[from].depth as usize,
                next: first,
                cands: Vec::new(),
                sum,
                done: None,
                steps: keep.then(Vec::new),
            });
            at.push(Leaf {
                i,
                critic,
                ends: None,
                keep_at: keep.then_some((from, pick)),
            });
        }
        let new_ends = plans.len() as u32;
        let mut completed = self.complete(plans, queue).into_iter();
        for Leaf {
            i,
            critic,
            ends,
            keep_at,
        } in at
        {
            let (v, steps) = match ends {
                Some(v) => (v, Vec::new()),
                None => completed.next().expect("one completed plan per plan"),
            };
            let v = match self.opts.leaf {
                LeafValue::Mix => (critic + v as f32) / 2.0,
                _ => v as f32,
            };
            out[i].chain = keep_at.map(|(parent, pick)| Chain {
                parent,
                pick,
                steps,
            });
            match &mut out[i].outcome {
                Outcome::Expanded { value, .. } | Outcome::Revalued(value) => *value = v,
                Outcome::EndOfQueue(_) | Outcome::Full => unreachable!("only plans are rolled out"),
            }
        }
        new_ends
    }

    /// Where the rollout of known node `n` can start: it follows the policy's most likely child
    /// down the states the tree already holds (a reused tree keeps the old rollouts' states),
    /// summing their r′ in the order [`Self::complete`] sums them, so the plan's value is the
    /// one a rollout from `n` itself computes, without placing, building candidates or running
    /// the network again for the states it passes. At a known end of the queue (V known) or a
    /// full bin the plan is valued; at the first state not built yet the rollout goes on.
    pub(super) fn walk(t: &Tree, n: NodeId) -> Walk {
        let (mut m, mut sum) = (n, 0.0f64);
        loop {
            let pick = t.policy_child(m);
            let c = t.child(m, pick);
            let node = &t[c];
            if !node.known {
                return Walk::From { node: m, pick, sum };
            }
            sum += node.reward;
            if node.terminal {
                // A known end of the queue holds V (scaled, as the rollout's final V is); a
                // full bin ends the plan with the rewards alone.
                return Walk::Ends(if node.end_of_queue {
                    sum + node.value as f64
                } else {
                    sum
                });
            }
            m = c;
        }
    }

    /// Runs each plan to the end of the queue in lockstep: place the next parcel, then (one
    /// batched network pass per fixed chunk of the plans still going) take the policy's most
    /// likely placement of the parcel after it, or the critic's V where the queue ends (after
    /// the forecast parcels, with [`SearchOptions::forecast`]). A parcel with no placement ends
    /// its plan with value 0 (the bin is done), as in the tree. Returns
    /// Σ r′ of the steps plus the final V, scaled as the tree's values are, and the steps of
    /// the plans that keep them.
    pub(super) fn complete(&self, mut plans: Vec<Plan>, queue: &[Parcel]) -> Vec<(f64, Vec<Step>)> {
        let scale = self.value_scale;
        // With continuations, a plan that reaches the queue's end waits there (not done,
        // nothing left to place) and all of them are valued together after the loop, in one
        // batch.
        let forecast = !self.ends.is_empty();
        loop {
            plans
                .par_iter_mut()
                .filter(|p| p.done.is_none() && p.depth < queue.len())
                .for_each(|p| {
                    let r = p.bin.place(&queue[p.depth], &p.next);
                    let reward = r.shaped(self.opts.lambda) * scale;
                    p.sum += reward;
                    p.depth += 1;
                    p.cands = if p.depth < queue.len() {
                        p.bin.candidates(&queue[p.depth], &self.cfg).placements
                    } else {
                        Vec::new()
                    };
                    let full = p.depth < queue.len() && p.cands.is_empty();
                    if full {
                        p.done = Some(p.sum);
                    }
                    if let Some(steps) = &mut p.steps {
                        steps.push(Step {
                            bin: p.bin.clone(),
                            reward,
                            end: StepEnd::Full,
                        });
                    }
                });
            let going: Vec<usize> = (0..plans.len())
                .filter(|&i| plans[i].done.is_none() && (!forecast || plans[i].depth < queue.len()))
                .collect();
            if going.is_empty() {
                break;
            }
            let queries: Vec<StateQuery> = going
                .iter()
                .map(|&i| {
                    let p = &plans[i];
                    StateQuery {
                        bin: &p.bin,
                        cands: &p.cands,
                        queue: &queue[p.depth.min(queue.len())..],
                        value: p.depth >= queue.len(),
                    }
                })
                .collect();
            let evals = self.infer(&queries);
            for (&i, e) in going.iter().zip(evals) {
                let p = &mut plans[i];
                let end = if p.depth >= queue.len() {
                    let v = e.value as f64 * scale;
                    p.done = Some(p.sum + v);
                    StepEnd::EndOfQueue(v)
                } else {
                    p.next = p.cands[argmax(&e.policy)];
                    // The candidates are made anew at the next step: the kept step takes them.
                    StepEnd::Open {
                        cands: std::mem::take(&mut p.cands),
                        p_pi: e.policy,
                    }
                };
                if let Some(last) = p.steps.as_mut().and_then(|s| s.last_mut()) {
                    last.end = end;
                }
            }
        }
        if forecast {
            let ends: Vec<usize> = (0..plans.len())
                .filter(|&i| plans[i].done.is_none())
                .collect();
            let bins = ends.iter().map(|&i| plans[i].bin.clone()).collect();
            for (&i, v) in ends.iter().zip(self.plan_end(bins)) {
                let p = &mut plans[i];
                p.done = Some(p.sum + v);
                if let Some(last) = p.steps.as_mut().and_then(|s| s.last_mut()) {
                    last.end = StepEnd::EndOfQueue(v);
                }
            }
        }
        plans
            .into_iter()
            .map(|p| {
                (
                    p.done.expect("every plan ends"),
                    p.steps.unwrap_or_default(),
                )
            })
            .collect()
    }

    /// The value of each state `bins` at the queue's end ([`super::plan_end`]): V alone without
    /// continuations; else for each continuation its parcels placed by the policy's most likely
    /// placement, their r′, plus V after them (or nothing after a parcel with no placement: the
    /// bin is done), weighted over the continuations. Scaled as the tree's values are; every
    /// (state, continuation) pair in lockstep, one batched pass per parcel of the longest.
    pub(super) fn plan_end(&self, bins: Vec<Bin>) -> Vec<f64> {
        let scale = self.value_scale;
        let ends = &self.ends;
        let per = ends.len();
        // One state per (plan end i, continuation j), at index i·per + j; the last of each
        // end's is its own bin, moved (one continuation, the forecast's, clones nothing).
        let mut states: Vec<Bin> = bins
            .into_iter()
            .flat_map(|b| std::iter::repeat_n(b, per))
            .collect();
        let of = |s: usize| &ends[s % per].parcels;
        let mut sum = vec![0.0; states.len()];
        let mut going: Vec<usize> = (0..states.len()).collect();
        let longest = ends.iter().map(|c| c.parcels.len()).max().unwrap_or(0);
        let (lambda, moves) = (self.opts.lambda, self.opts.end.end_moves);
        for k in 0..longest {
            let cands: Vec<Option<Vec<Placement>>> = going
                .par_iter()
                .map(|&s| {
                    of(s)
                        .get(k)
                        .map(|p| states[s].candidates(p, &self.cfg).placements)
                })
                .collect();
            // A continuation already over waits for V; one whose parcel has no place is done.
            let mut still = Vec::with_capacity(going.len());
            let mut open = Vec::new();
            let mut open_cands = Vec::new();
            for (&s, c) in going.iter().zip(cands) {
                match c {
                    None => still.push(s),
                    Some(c) if c.is_empty() => {}
                    Some(c) => {
                        still.push(s);
                        open.push(s);
                        open_cands.push(c);
                    }
                }
            }
            let queries: Vec<StateQuery> = open
                .iter()
                .zip(&open_cands)
                .map(|(&s, c)| StateQuery {
                    bin: &states[s],
                    cands: c,
                    queue: &of(s)[k..],
                    value: false,
                })
                .collect();
            let evals = self.infer(&queries);
            if moves <= 1 {
                for ((&s, e), c) in open.iter().zip(&evals).zip(&open_cands) {
                    let pick = c[argmax(&e.policy)];
                    sum[s] += states[s].place(&of(s)[k], &pick).shaped(lambda) * scale;
                }
            } else {
                self.best_of_moves(&mut states, &mut sum, &open, &evals, &open_cands, k);
                // A continuation whose last parcel this was has its V in `sum` already.
                still.retain(|&s| of(s).len() != k + 1);
            }
            going = still;
        }
        let queries: Vec<StateQuery> = going
            .iter()
            .map(|&s| StateQuery {
                bin: &states[s],
                cands: &[],
                queue: &[],
                value: true,
            })
            .collect();
        for (&s, e) in going.iter().zip(self.infer(&queries)) {
            sum[s] += e.value as f64 * scale;
        }
        // Rounded as a node's value is stored (f32), so that a plan summed through a kept end
        // of the queue is the plan a fresh rollout sums, to the bit.
        sum.chunks(per.max(1))
            .map(|vs| {
                let v: f64 = vs.iter().zip(ends).map(|(v, c)| c.weight * v).sum();
                v as f32 as f64
            })
            .collect()
    }

    /// Places parcel `k` of each open continuation state `open[i]` ([`PlanEndOptions::end_moves`]):
    /// of the policy's `end_moves` most likely placements (`evals[i]` over `cands[i]`, ties to the
    /// earlier candidate), the one with the most r′ + V after it (ties to the more likely),
    /// all of them valued in one batched pass. Where `k` is the continuation's last parcel, the
    /// V of the chosen state is the plan end's, and is added to `sum` after its r′.
    ///
    /// [`PlanEndOptions::end_moves`]: super::PlanEndOptions::end_moves
    fn best_of_moves(
        &self,
        states: &mut [Bin],
        sum: &mut [f64],
        open: &[usize],
        evals: &[crate::policy::StateEval],
        cands: &[Vec<Placement>],
        k: usize,
    ) {
        let (scale, lambda, per) = (self.value_scale, self.opts.lambda, self.ends.len());
        let moves = self.opts.end.end_moves;
        let of = |s: usize| &self.ends[s % per].parcels;
        // (open index, the state after the move, its r′ scaled), the moves of each state in
        // the policy's order.
        let tried: Vec<(usize, Bin, f64)> = open
            .par_iter()
            .zip(evals.par_iter().zip(cands))
            .enumerate()
            .flat_map_iter(|(i, (&s, (e, c)))| {
                // The `moves` likeliest, in order: a partial selection, not a sort of them all.
                let likelier =
                    |&a: &usize, &b: &usize| e.policy[b].total_cmp(&e.policy[a]).then(a.cmp(&b));
                let mut order: Vec<usize> = (0..c.len()).collect();
                if order.len() > moves {
                    order.select_nth_unstable_by(moves - 1, likelier);
                    order.truncate(moves);
                }
                order.sort_by(likelier);
                let parcel = &of(s)[k];
                let state = &states[s];
                order.into_iter().map(move |m| {
                    let mut bin = state.clone();
                    let r = bin.place(parcel, &c[m]).shaped(lambda) * scale;
                    (i, bin, r)
                })
            })
            .collect();
        let queries: Vec<StateQuery> = tried
            .iter()
            .map(|(_, bin, _)| StateQuery {
                bin,
                cands: &[],
                queue: &[],
                value: true,
            })
            .collect();
        let values: Vec<f64> = self
            .infer(&queries)
            .iter()
            .map(|e| e.value as f64 * scale)
            .collect();
        // Each state's moves are consecutive in `tried`: the first best of them.
        let score = |t: usize| tried[t].2 + values[t];
        let mut best: Vec<Option<usize>> = vec![None; open.len()];
        for (t, &(i, ..)) in tried.iter().enumerate() {
            if best[i].is_none_or(|b| score(t) > score(b)) {
                best[i] = Some(t);
            }
        }
        for (t, (i, bin, r)) in tried.into_iter().enumerate() {
            if best[i] != Some(t) {
                continue;
            }
            let s = open[i];
            states[s] = bin;
            sum[s] += r;
            if of(s).len() == k + 1 {
                sum[s] += values[t];
            }
        }
    }

    /// Keeps the states of a rollout as known nodes along the policy's path ([`Chain`]). Each
    /// node's value is what rolling out from it would give: the r′ after it summed in the same
    /// order [`Self::complete`] sums them, plus the final V, so a trial that later stops there
    /// backs up the same number a fresh expansion would.
    pub(super) fn keep_chain(t: &mut Tree, chain: Chain) {
        let Chain {
            mut parent,
            mut pick,
            steps,
        } = chain;
        let end = match steps.last().map(|s| &s.end) {
            Some(StepEnd::EndOfQueue(v)) => *v,
            _ => 0.0,
        };
        let rewards: Vec<f64> = steps.iter().map(|s| s.reward).collect();
        for (k, step) in steps.into_iter().enumerate() {
            let value = rewards[k + 1..].iter().fold(0.0, |s, r| s + r) + end;
            let c = t.child(parent, pick);
            t.bins[c.0 as usize] = Some(step.bin);
            let node = &mut t[c];
            node.reward = step.reward;
            node.known = true;
            node.value = value as f32;
            match step.end {
                StepEnd::Open { cands, p_pi } => {
                    pick = argmax(&p_pi);
                    t.add_children(c, &cands, &p_pi);
                }
                StepEnd::EndOfQueue(_) => {
                    t[c].terminal = true;
                    t[c].end_of_queue = true;
                }
                StepEnd::Full => t[c].terminal = true,
            }
            parent = c;
        }
    }
}
