//! One trial, in rounds: descend by SA-PUCT with virtual losses ([`MctsPlanner::select`]),
//! build and value the new leaves together in batched network passes
//! ([`MctsPlanner::evaluate`]), then back every path up ([`MctsPlanner::round`]).

use rayon::prelude::*;

use super::chunk;
use super::rollout::{LeafEval, Outcome};
use super::tree::{Bounds, Node, NodeId, ROOT, Tree};
use super::{Fpu, MctsPlanner, QNorm};
use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;
use crate::policy::StateQuery;

impl MctsPlanner {
    /// The Q̂ and the exploration weight a child is selected with: its effective mean (each
    /// virtual loss of this round counted at the tree's worst value), normalised by `opts.q_norm`.
    pub(super) fn select(&self, t: &Tree, n: NodeId) -> NodeId {
        let node = &t[n];
        let worst = if t.bounds.lo.is_finite() {
            t.bounds.lo
        } else {
            0.0
        };
        let mean = |c: &Node| -> Option<f64> {
            let k = c.visits + c.in_flight;
            (k > 0).then(|| (c.value_sum + c.in_flight as f64 * worst) / k as f64)
        };
        let bounds = match self.opts.q_norm {
            QNorm::Tree | QNorm::Raw => t.bounds,
            QNorm::Siblings => {
                let mut b = Bounds::default();
                for k in t.children(n) {
                    if let Some(q) = mean(&t[k]) {
                        b.add(q);
                    }
                }
                b
            }
        };
        let scaled = |q: f64| match self.opts.q_norm {
            QNorm::Raw => q,
            QNorm::Tree | QNorm::Siblings => bounds.normalise(q),
        };
        let fpu = match self.opts.fpu {
            Fpu::Parent => scaled(mean(node).unwrap_or(worst)),
            Fpu::Min => match self.opts.q_norm {
                QNorm::Raw => worst,
                _ => 0.0,
            },
            Fpu::Max => match self.opts.q_norm {
                QNorm::Raw if t.bounds.hi.is_finite() => t.bounds.hi,
                QNorm::Raw => 0.0,
                _ => 1.0,
            },
        };
        let sqrt_n = ((node.visits + node.in_flight) as f64).sqrt();
        let mut best = (f64::NEG_INFINITY, None);
        for k in t.children(n) {
            let c = &t[k];
            let q = mean(c).map_or(fpu, scaled);
            let u = self.opts.c_puct * c.prior * sqrt_n / (1.0 + (c.visits + c.in_flight) as f64);
            if q + u > best.0 {
                best = (q + u, Some(k));
            }
        }
        best.1.expect("an open, non-terminal node has children")
    }

    /// Descends from the root by SA-PUCT to the first node not yet open in this search (or a
    /// terminal one), marking the path in flight. Returns the path, root first.
    pub(super) fn descend(&self, t: &mut Tree) -> Vec<NodeId> {
        let mut path = vec![ROOT];
        let mut n = ROOT;
        while t[n].open && !t[n].terminal {
            n = self.select(t, n);
            path.push(n);
        }
        for &p in &path {
            t[p].in_flight += 1;
        }
        path
    }

    /// Builds and values the leaves `jobs` (not yet known): their bins from their parents',
    /// their candidates, and P_π and V in batched network passes, spread over the rayon pool.
    /// Returns their evaluations and how many plan ends they valued anew: a new end of the
    /// queue or full bin, a new leaf's completed plan (its rollout's end, or with
    /// `--leaf critic` the leaf itself); not a re-visit, nor a stale node whose kept states
    /// already reach a valued end.
    pub(super) fn evaluate(
        &self,
        t: &Tree,
        jobs: &[NodeId],
        queue: &[Parcel],
    ) -> (Vec<LeafEval>, u32) {
        struct Built {
            bin: Option<Bin>,
            reward: f64,
            cands: Vec<Placement>,
            /// The queue ends here, or the bin is done (no candidates).
            end_of_queue: bool,
            /// Known already: only the value is redone.
            stale: bool,
        }
        let built: Vec<Built> = jobs
            .par_iter()
            .map(|&n| {
                let node = &t[n];
                if node.known {
                    return Built {
                        bin: None,
                        reward: node.reward,
                        cands: Vec::new(),
                        end_of_queue: false,
                        stale: true,
                    };
                }
                let depth = node.depth as usize;
                let (bin, reward) = match (t.bin(n), node.parent) {
                    (Some(_), _) => (None, node.reward),
                    (None, Some(parent)) => {
                        let mut b = t
                            .bin(parent)
                            .expect("a parent's state is built before its children")
                            .clone();
                        let r = b.place(&queue[depth - 1], &node.placement);
                        (Some(b), r.shaped(self.opts.lambda) * self.value_scale)
                    }
                    (None, None) => unreachable!("the root's bin is the current bin"),
                };
                let here = bin.as_ref().or(t.bin(n)).expect("state built");
                let end_of_queue = depth >= queue.len();
                let cands = if end_of_queue {
                    Vec::new()
                } else {
                    here.candidates(&queue[depth], &self.cfg).placements
                };
                Built {
                    bin,
                    reward,
                    cands,
                    end_of_queue,
                    stale: false,
                }
            })
            .collect();
        let forecast = !self.ends.is_empty();
        let mut tails = if forecast {
            let ends = jobs
                .iter()
                .zip(&built)
                .filter(|(_, b)| !b.stale && b.end_of_queue)
                .map(|(&n, b)| b.bin.as_ref().or(t.bin(n)).expect("state built").clone())
                .collect();
            self.plan_end(ends)
        } else {
            Vec::new()
        }
        .into_iter();
        let queries: Vec<StateQuery> = jobs
            .iter()
            .zip(&built)
            .filter(|(_, b)| !b.stale && ((b.end_of_queue && !forecast) || !b.cands.is_empty()))
            .map(|(&n, b)| StateQuery {
                bin: b.bin.as_ref().or(t.bin(n)).expect("state built"),
                cands: &b.cands,
                queue: &queue[(t[n].depth as usize).min(queue.len())..],
                // A rollout values the plan's end instead.
                value: b.end_of_queue || self.opts.leaf.values_the_leaf(),
            })
            .collect();
        let evals = self.infer(&queries);
        let k = self.value_scale as f32;
        let mut evals = evals.into_iter().map(|mut e| {
            e.value *= k;
            e
        });
        let mut out: Vec<LeafEval> = built
            .into_iter()
            .map(|b| {
                let outcome = if b.stale {
                    Outcome::Revalued(0.0)
                } else if b.end_of_queue && forecast {
                    Outcome::EndOfQueue(tails.next().expect("one forecast per end") as f32)
                } else if b.end_of_queue {
                    Outcome::EndOfQueue(evals.next().map_or(0.0, |e| e.value))
                } else if b.cands.is_empty() {
                    Outcome::Full
                } else {
                    let e = evals.next().expect("one evaluation per valued leaf");
                    Outcome::Expanded {
                        cands: b.cands,
                        p_pi: e.policy,
                        value: e.value,
                        critic: e.value,
                    }
                };
                LeafEval {
                    bin: b.bin,
                    reward: b.reward,
                    outcome,
                    chain: None,
                }
            })
            .collect();
        let ends_here = out
            .iter()
            .filter(|e| matches!(e.outcome, Outcome::EndOfQueue(_) | Outcome::Full))
            .count() as u32;
        let plans = if self.opts.leaf.rolls_out() {
            self.roll_out(t, jobs, &mut out, queue)
        } else {
            out.iter()
                .filter(|e| matches!(e.outcome, Outcome::Expanded { .. }))
                .count() as u32
        };
        (out, ends_here + plans)
    }

    /// P_π and V of many states in batched network passes, one per thread's share
    /// ([`chunk`]).
    ///
    /// With separate critics ([`MctsPlanner::with_critics`]) the prior's model gives P_π only,
    /// and V is the critics' mean less [`SearchOptions::pessimism`] times their spread.
    pub(super) fn infer(&self, queries: &[StateQuery]) -> Vec<crate::policy::StateEval> {
        self.valued
            .fetch_add(queries.len() as u64, std::sync::atomic::Ordering::Relaxed);
        let by = |net: &crate::policy::Network, qs: &[StateQuery]| -> Vec<_> {
            qs.par_chunks(chunk(qs.len()))
                .flat_map_iter(|q| net.evaluate(q))
                .collect()
        };
        if self.critics.is_empty() {
            return by(&self.model.net, queries);
        }
        let priors: Vec<StateQuery> = queries
            .iter()
            .map(|q| StateQuery { value: false, ..*q })
            .collect();
        let mut out = by(&self.model.net, &priors);
        let valued: Vec<usize> = (0..queries.len()).filter(|&i| queries[i].value).collect();
        if valued.is_empty() {
            return out;
        }
        // Each chunk of bins is valued by every critic on inputs built once for all of them.
        let bins: Vec<&Bin> = valued.iter().map(|&i| queries[i].bin).collect();
        let nets: Vec<&crate::policy::Network> = self.critics.iter().map(|c| &c.net).collect();
        let chunks: Vec<Vec<Vec<f32>>> = bins
            .par_chunks(chunk(bins.len()))
            .map(|bs| crate::policy::Network::critic_values(&nets, bs))
            .collect();
        let mut at = valued.iter();
        for values in &chunks {
            for k in 0..values.first().map_or(0, Vec::len) {
                let vs = values.iter().map(|v| v[k] as f64);
                if let Some(&i) = at.next() {
                    out[i].value = super::critics::ensemble(vs, self.opts.pessimism) as f32;
                }
            }
        }
        out
    }

    /// Records what [`Self::evaluate`] found for leaf `n`.
    pub(super) fn apply(t: &mut Tree, n: NodeId, e: LeafEval) {
        if let Some(b) = e.bin {
            t.bins[n.0 as usize] = Some(b);
        }
        t[n].reward = e.reward;
        t[n].known = true;
        match e.outcome {
            Outcome::Revalued(v) => {
                let node = &mut t[n];
                node.value = v;
                node.stale = false;
            }
            Outcome::EndOfQueue(v) => {
                let node = &mut t[n];
                node.terminal = true;
                node.end_of_queue = true;
                node.value = v;
            }
            Outcome::Full => {
                let node = &mut t[n];
                node.terminal = true;
                node.value = 0.0;
            }
            Outcome::Expanded {
                cands,
                p_pi,
                value,
                critic,
            } => {
                t.add_children(n, &cands, &p_pi);
                let node = &mut t[n];
                node.value = value;
                node.critic = critic;
            }
        }
        // After the leaf's own children exist: a fresh leaf's chain starts at one of them.
        if let Some(chain) = e.chain {
            Self::keep_chain(t, chain);
        }
    }

    /// Opens known node `n` for this search: its children's priors with this search's
    /// familiarity (a reused node may sit in a new window).
    pub(super) fn open(t: &mut Tree, n: NodeId, alpha: &[f64]) {
        let a = alpha.get(t[n].depth as usize).copied().unwrap_or(1.0);
        let kids = t.children(n);
        let uniform = 1.0 / t[n].n_children.max(1) as f64;
        for k in kids {
            let c = &mut t[k];
            c.prior = a * c.p_pi as f64 + (1.0 - a) * uniform;
        }
        t[n].open = true;
    }

    /// Readies a tree kept with its statistics ([`SearchOptions::keep_visits`]) for this
    /// decision: the nodes the old search opened take this search's familiarity (the window has
    /// moved on by a parcel), and the root's kept visits count towards `trials`, at least a
    /// quarter of which run anew. Returns the trials to run (a time budget's `u32::MAX` stays).
    ///
    /// [`SearchOptions::keep_visits`]: super::SearchOptions::keep_visits
    pub(super) fn go_on_from_kept(t: &mut Tree, trials: u32, alpha: &[f64]) -> u32 {
        for i in 0..t.nodes.len() as u32 {
            if t[NodeId(i)].open {
                Self::open(t, NodeId(i), alpha);
            }
        }
        if trials == u32::MAX {
            return trials;
        }
        trials
            .saturating_sub(t[ROOT].visits)
            .max(trials.div_ceil(4))
    }

    /// One round of up to `k` trials: descend with virtual losses until `k` paths or a leaf
    /// already taken this round, build and value the new leaves together, back every path up.
    /// Returns the trials run and the plan ends they valued anew ([`Self::evaluate`]).
    pub(super) fn round(
        &self,
        t: &mut Tree,
        k: usize,
        queue: &[Parcel],
        alpha: &[f64],
    ) -> (u32, u32) {
        let mut paths: Vec<Vec<NodeId>> = Vec::with_capacity(k);
        let mut leaves: Vec<NodeId> = Vec::new();
        while paths.len() < k {
            let path = self.descend(t);
            let end = *path.last().expect("a path holds the root");
            if !t[end].open {
                if leaves.contains(&end) {
                    // Virtual losses could not steer this descent away: the round is full.
                    for &p in &path {
                        t[p].in_flight -= 1;
                    }
                    break;
                }
                leaves.push(end);
            }
            paths.push(path);
        }
        let jobs: Vec<NodeId> = leaves
            .iter()
            .copied()
            .filter(|&n| !t[n].known || t[n].stale)
            .collect();
        let (evals, ends) = self.evaluate(t, &jobs, queue);
        for (&n, e) in jobs.iter().zip(evals) {
            Self::apply(t, n, e);
        }
        for &n in &leaves {
            Self::open(t, n, alpha);
        }
        for path in &paths {
            t.back_up(path);
        }
        (paths.len() as u32, ends)
    }
}
