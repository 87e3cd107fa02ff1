//! MPC-3D-BP: Monte Carlo Tree Search over the lookahead queue (the paper's section 5), and its
//! AlphaZero-style and ablated variants.
//!
//! The root is the current bin and the first queued parcel; a node at depth k is the bin after
//! placing the first k queued parcels, and its children are the valid placements of parcel k.
//! A node is terminal when its parcel has no valid placement (value 0: the bin is done) or at the
//! end of the queue, where the critic values it. Selection uses Shift-Aware PUCT,
//! `Q + c·P_SA·√N(s)/(1+N(s,a))` with `P_SA = α·P_π + (1−α)/|A|`; the backed-up value of a trial
//! is `Σ (R_vol − λ·R_p)` along its path plus `V` at its leaf.
//!
//! Two choices the paper leaves open, and what we do:
//! * An unvisited child's Q starts at its parent's mean value (first-play urgency), not 0: all
//!   our values are positive, so with Q = 0 a child once visited would beat every unvisited
//!   sibling forever and the search would follow one path.
//! * Subtree reuse keeps the chosen child's subtree as a cache of what is expensive (bins after
//!   each placement, candidate sets, P_π, V) but not its visit statistics, which were gathered
//!   under the old horizon. A search that reuses it therefore takes exactly the decisions a fresh
//!   search with the same trials takes, only faster.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::{Action, Budget, Decision, Explanation, Planner, Trajectory};
use crate::data::ItemTypes;
use crate::packing::{Bin, PackConfig, Placement};
use crate::parcel::Parcel;
use crate::policy::{Model, argmax};

/// How the familiarity α of a window is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlphaMode {
    /// The paper: the product of the item-type probabilities of the window.
    Paper,
    /// The geometric mean over the window of min(1, P(type) / E[P(type)]): 1 for parcels as
    /// common as a typical training parcel, falling towards 0 for rare ones.
    Calibrated,
    /// α = 1 everywhere: the raw policy prior (plain PUCT).
    Off,
}

impl std::str::FromStr for AlphaMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(AlphaMode::Paper),
            "calibrated" => Ok(AlphaMode::Calibrated),
            _ => Err(format!("unknown alpha `{s}`; expected paper or calibrated")),
        }
    }
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchOptions {
    /// Exploration constant c.
    pub c_puct: f64,
    /// Weight λ of the wasted-space penalty (0 turns it off).
    pub lambda: f64,
    pub alpha: AlphaMode,
    /// Familiarity window w.
    pub window: usize,
    /// Trials when the budget names neither trials nor time.
    pub default_trials: u32,
    /// Trajectories an explanation lists.
    pub top_k: usize,
    /// Reuse the chosen child's subtree at the next decision.
    pub reuse: bool,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            c_puct: 1.0,
            lambda: 0.5,
            alpha: AlphaMode::Calibrated,
            window: 3,
            default_trials: 100,
            top_k: 5,
            reuse: true,
        }
    }
}

/// Familiarity α of the window of `w` parcels starting at each position of the queue (cut short
/// at the end of the queue: only known parcels count).
pub fn familiarity(types: &ItemTypes, queue: &[Parcel], w: usize, mode: AlphaMode) -> Vec<f64> {
    let typical = types.typical_prob();
    (0..queue.len())
        .map(|k| {
            let win = &queue[k..(k + w.max(1)).min(queue.len())];
            match mode {
                AlphaMode::Off => 1.0,
                AlphaMode::Paper => win.iter().map(|p| types.prob(p.dims)).product(),
                AlphaMode::Calibrated => {
                    let s: f64 = win
                        .iter()
                        .map(|p| (types.prob(p.dims) / typical).min(1.0).ln())
                        .sum();
                    (s / win.len() as f64).exp()
                }
            }
        })
        .collect()
}

const NONE: u32 = u32::MAX;

#[derive(Clone, Debug)]
struct Node {
    parent: u32,
    placement: Placement,
    depth: u8,
    /// r' of the action that led here (set when the state is built).
    reward: f64,
    p_pi: f32,
    prior: f64,
    visits: u32,
    value_sum: f64,
    first_child: u32,
    n_children: u32,
    /// Children (candidates, P_π) and V are known, from this search or a reused one.
    known: bool,
    /// Opened in this search: selection may descend into it.
    open: bool,
    terminal: bool,
    /// Terminal because the queue ends here (valued by the critic), not because the bin is done.
    end_of_queue: bool,
    value: f32,
}

impl Node {
    fn q(&self) -> f64 {
        self.value_sum / self.visits.max(1) as f64
    }
}

#[derive(Clone, Debug, Default)]
struct Tree {
    nodes: Vec<Node>,
    /// Bin after each node's placement (root: the current bin); built lazily.
    bins: Vec<Option<Bin>>,
    /// `seq` of the parcels of the queue the tree was built for.
    queue: Vec<u32>,
}

impl Tree {
    fn new(bin: &Bin, queue: &[Parcel]) -> Self {
        let root = Node {
            parent: NONE,
            placement: Placement {
                x: 0,
                y: 0,
                z: 0,
                dx: 0,
                dy: 0,
                dz: 0,
                orientation: 0,
                offset: [0, 0],
            },
            depth: 0,
            reward: 0.0,
            p_pi: 1.0,
            prior: 1.0,
            visits: 0,
            value_sum: 0.0,
            first_child: 0,
            n_children: 0,
            known: false,
            open: false,
            terminal: false,
            end_of_queue: false,
            value: 0.0,
        };
        Tree {
            nodes: vec![root],
            bins: vec![Some(bin.clone())],
            queue: queue.iter().map(|p| p.seq).collect(),
        }
    }

    fn children(&self, n: u32) -> std::ops::Range<u32> {
        let node = &self.nodes[n as usize];
        node.first_child..node.first_child + node.n_children
    }

    /// The subtree under `child` as a new tree, statistics cleared (the bins are moved, not
    /// copied: the old tree is done with).
    fn subtree(&mut self, child: u32) -> Tree {
        let mut out = Tree {
            nodes: Vec::new(),
            bins: Vec::new(),
            queue: self.queue[1..].to_vec(),
        };
        let mut map: Vec<(u32, u32)> = vec![(child, 0)];
        let mut root = self.nodes[child as usize].clone();
        root.parent = NONE;
        out.nodes.push(root);
        out.bins.push(self.bins[child as usize].take());
        let mut i = 0;
        while i < map.len() {
            let (old, new) = map[i];
            i += 1;
            let kids = self.children(old);
            let first = out.nodes.len() as u32;
            for k in kids.clone() {
                let mut n = self.nodes[k as usize].clone();
                n.parent = new;
                out.nodes.push(n);
                out.bins.push(self.bins[k as usize].take());
            }
            out.nodes[new as usize].first_child = first;
            for (j, k) in kids.enumerate() {
                map.push((k, first + j as u32));
            }
        }
        for n in out.nodes.iter_mut() {
            n.depth -= 1;
            n.visits = 0;
            n.value_sum = 0.0;
            n.open = false;
            // A node that ended the old queue had nothing after it; now it may.
            if n.end_of_queue {
                n.known = false;
                n.terminal = false;
                n.end_of_queue = false;
            }
        }
        out
    }
}

/// The MCTS planner family: `mpc`, `mpc-no-wsp`, `mpc-no-sapuct` and `mcts`.
pub struct MctsPlanner {
    name: &'static str,
    model: Arc<Model>,
    cfg: PackConfig,
    opts: SearchOptions,
    cache: Option<Tree>,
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
            model,
            cfg,
            opts,
            cache: None,
        }
    }

    /// Builds the state of node `n` from its parent's, if not built yet.
    fn materialise(&self, tree: &mut Tree, n: u32, queue: &[Parcel]) {
        if tree.bins[n as usize].is_some() {
            return;
        }
        let node = &tree.nodes[n as usize];
        let parent = node.parent as usize;
        let parcel = &queue[node.depth as usize - 1];
        let mut bin = tree.bins[parent]
            .clone()
            .expect("a parent's state is built before its children");
        let r = bin.place(parcel, &node.placement);
        tree.nodes[n as usize].reward = r.volume - self.opts.lambda * r.waste;
        tree.bins[n as usize] = Some(bin);
    }

    /// Opens leaf `n`: finds its children and values it. Returns the leaf value.
    fn open(&self, tree: &mut Tree, n: u32, queue: &[Parcel], alpha: &[f64]) -> f64 {
        let depth = tree.nodes[n as usize].depth as usize;
        if !tree.nodes[n as usize].known {
            let bin = tree.bins[n as usize].as_ref().expect("state built");
            if depth >= queue.len() {
                let v = self.model.value(bin);
                let node = &mut tree.nodes[n as usize];
                node.terminal = true;
                node.end_of_queue = true;
                node.value = v;
                node.known = true;
            } else {
                let cands = bin.candidates(&queue[depth], &self.cfg);
                if cands.is_empty() {
                    let node = &mut tree.nodes[n as usize];
                    node.terminal = true;
                    node.value = 0.0;
                    node.known = true;
                } else {
                    let p_pi = self.model.policy(bin, &cands.placements, &queue[depth..]);
                    let v = self.model.value(bin);
                    let first = tree.nodes.len() as u32;
                    for (p, pr) in cands.placements.iter().zip(&p_pi) {
                        tree.nodes.push(Node {
                            parent: n,
                            placement: *p,
                            depth: depth as u8 + 1,
                            reward: 0.0,
                            p_pi: *pr,
                            prior: 0.0,
                            visits: 0,
                            value_sum: 0.0,
                            first_child: 0,
                            n_children: 0,
                            known: false,
                            open: false,
                            terminal: false,
                            end_of_queue: false,
                            value: 0.0,
                        });
                        tree.bins.push(None);
                    }
                    let node = &mut tree.nodes[n as usize];
                    node.first_child = first;
                    node.n_children = cands.len() as u32;
                    node.value = v;
                    node.known = true;
                }
            }
        }
        // Priors with this search's familiarity (a reused node may sit in a new window).
        let a = alpha.get(depth).copied().unwrap_or(1.0);
        let kids = tree.children(n);
        let uniform = 1.0 / kids.len().max(1) as f64;
        for k in kids {
            let c = &mut tree.nodes[k as usize];
            c.prior = a * c.p_pi as f64 + (1.0 - a) * uniform;
        }
        let node = &mut tree.nodes[n as usize];
        node.open = true;
        node.value as f64
    }

    fn select(&self, tree: &Tree, n: u32) -> u32 {
        let node = &tree.nodes[n as usize];
        let sqrt_n = (node.visits as f64).sqrt();
        let fpu = node.q();
        let mut best = (f64::NEG_INFINITY, NONE);
        for k in tree.children(n) {
            let c = &tree.nodes[k as usize];
            let q = if c.visits == 0 { fpu } else { c.q() };
            let score = q + self.opts.c_puct * c.prior * sqrt_n / (1.0 + c.visits as f64);
            if score > best.0 {
                best = (score, k);
            }
        }
        best.1
    }

    /// The path from `n` following the most visited child, to a leaf.
    fn best_path(tree: &Tree, mut n: u32, queue: &[Parcel]) -> Vec<Action> {
        let mut out = Vec::new();
        loop {
            let node = &tree.nodes[n as usize];
            out.push(Action {
                parcel: queue[node.depth as usize - 1].seq,
                placement: node.placement,
            });
            let next = tree
                .children(n)
                .filter(|&k| tree.nodes[k as usize].visits > 0)
                .max_by(|&a, &b| {
                    let (x, y) = (&tree.nodes[a as usize], &tree.nodes[b as usize]);
                    x.visits
                        .cmp(&y.visits)
                        .then(x.q().total_cmp(&y.q()))
                        .then(b.cmp(&a))
                });
            match next {
                Some(k) => n = k,
                None => return out,
            }
        }
    }

    fn reusable(&mut self, bin: &Bin, queue: &[Parcel]) -> Option<Tree> {
        let tree = self.cache.take()?;
        let seqs: Vec<u32> = queue.iter().map(|p| p.seq).collect();
        let n = tree.queue.len().min(seqs.len());
        let same_queue = tree.queue[..n] == seqs[..n];
        let same_bin = tree.bins[0]
            .as_ref()
            .is_some_and(|b| b.boxes() == bin.boxes());
        if !(same_queue && same_bin) {
            return None;
        }
        let mut tree = tree;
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
        let mut done = 0u32;
        let mut path: Vec<u32> = Vec::with_capacity(queue.len() + 1);
        while done < trials {
            // Stop when the next trial, at the mean trial time so far, would end past the
            // deadline: the decision then lands inside its budget, not one trial after it.
            if let Some(d) = deadline {
                let now = Instant::now();
                let mean = if done == 0 {
                    Duration::ZERO
                } else {
                    (now - start) / done
                };
                if now + mean >= d {
                    break;
                }
            }
            path.clear();
            path.push(0);
            let mut n = 0u32;
            let mut g = 0.0;
            let leaf = loop {
                let node = &tree.nodes[n as usize];
                if !node.open {
                    break self.open(&mut tree, n, queue, &alpha);
                }
                if node.terminal {
                    break node.value as f64;
                }
                let c = self.select(&tree, n);
                self.materialise(&mut tree, c, queue);
                g += tree.nodes[c as usize].reward;
                path.push(c);
                n = c;
            };
            let total = g + leaf;
            for &p in &path {
                let node = &mut tree.nodes[p as usize];
                node.visits += 1;
                node.value_sum += total;
            }
            done += 1;
            if tree.nodes[0].terminal {
                break;
            }
        }
        let root_kids: Vec<u32> = tree.children(0).collect();
        if tree.nodes[0].terminal && tree.nodes[0].n_children == 0 && tree.nodes[0].known {
            self.cache = None;
            return Decision {
                placement: None,
                explanation: Explanation {
                    alpha,
                    trials: done,
                    reused: was_reused,
                    ..Default::default()
                },
                elapsed: start.elapsed(),
            };
        }
        if budget.cap_binds()
            && trials != u32::MAX
            && !was_reused
            && done < trials.div_ceil(4)
            && !tree.nodes[0].terminal
        {
            // Cut off by the cap before a quarter of its trials, in a fresh tree: a search that
            // young ranks its moves on a visit or two each, so the policy's move is the better
            // answer.
            return self.fallback(bin, queue, alpha, done, was_reused, start);
        }
        let mut ranked: Vec<u32> = root_kids
            .iter()
            .copied()
            .filter(|&k| tree.nodes[k as usize].visits > 0)
            .collect();
        ranked.sort_by(|&a, &b| {
            let (x, y) = (&tree.nodes[a as usize], &tree.nodes[b as usize]);
            y.visits
                .cmp(&x.visits)
                .then(y.q().total_cmp(&x.q()))
                .then(a.cmp(&b))
        });
        if ranked.is_empty() {
            // Out of time before any trial reached a child: the policy's move.
            return self.fallback(bin, queue, alpha, done, was_reused, start);
        }
        let trajectories: Vec<Trajectory> = ranked
            .iter()
            .take(self.opts.top_k)
            .map(|&k| {
                let node = &tree.nodes[k as usize];
                Trajectory {
                    actions: Self::best_path(&tree, k, queue),
                    visits: node.visits,
                    q: node.q(),
                    prior: node.prior,
                }
            })
            .collect();
        let chosen = ranked[0];
        let placement = tree.nodes[chosen as usize].placement;
        self.cache =
            (self.opts.reuse && tree.bins[chosen as usize].is_some()).then(|| tree.subtree(chosen));
        Decision {
            placement: Some(placement),
            explanation: Explanation {
                alpha,
                trajectories,
                chosen: Some(0),
                trials: done,
                reused: was_reused,
                fell_back: false,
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
        trials: u32,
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
            },
            elapsed: start.elapsed(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{GenOptions, ItemTypes, Preset, generate};
    use crate::packing::BinSpec;
    use crate::policy::Provenance;
    use crate::policy::net::{Net, NetConfig};
    use std::time::Duration;

    fn model(stream: &[Parcel]) -> Arc<Model> {
        Arc::new(Model {
            net: Net::new(
                NetConfig {
                    d: 16,
                    hidden: 16,
                    max_boxes: 16,
                    extra_items: 0,
                },
                7,
            )
            .into(),
            bin: [10, 10, 10],
            setting: "virtual".into(),
            stability: "support-polygon".into(),
            item_types: ItemTypes::from_parcels(stream, 1),
            provenance: Provenance::default(),
        })
    }

    /// Packs `stream` into one bin with `planner`, queue of 4; returns the decisions.
    fn pack(planner: &mut dyn Planner, stream: &[Parcel], budget: &Budget) -> Vec<Decision> {
        let cfg = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let mut bin = Bin::new(cfg.bin);
        let mut out = Vec::new();
        planner.new_bin();
        for t in 0..stream.len() {
            let queue = &stream[t..(t + 4).min(stream.len())];
            let d = planner.decide(&bin, queue, budget);
            let Some(p) = d.placement else { break };
            bin.place(&stream[t], &p);
            out.push(d);
        }
        out
    }

    fn stream() -> Vec<Parcel> {
        generate(
            Preset::PctDiscrete,
            &GenOptions {
                n: 60,
                seed: 4,
                ..Default::default()
            },
        )
        .unwrap()
    }

    fn planner(m: &Arc<Model>, reuse: bool) -> MctsPlanner {
        let cfg = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        MctsPlanner::new(
            "mpc",
            m.clone(),
            cfg,
            SearchOptions {
                reuse,
                ..Default::default()
            },
        )
    }

    fn placements(ds: &[Decision]) -> Vec<Placement> {
        ds.iter().filter_map(|d| d.placement).collect()
    }

    #[test]
    fn same_seed_same_decisions() {
        let s = stream();
        let m = model(&s);
        let budget = Budget {
            trials: Some(40),
            time: None,
            cap: None,
        };
        let a = pack(&mut planner(&m, true), &s, &budget);
        let b = pack(&mut planner(&m, true), &s, &budget);
        assert!(a.len() > 10);
        assert_eq!(placements(&a), placements(&b));
        let trajectories = |ds: &[Decision]| {
            ds.iter()
                .map(|d| d.explanation.trajectories.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(trajectories(&a), trajectories(&b));
    }

    #[test]
    fn subtree_reuse_changes_nothing_but_the_work() {
        let s = stream();
        let m = model(&s);
        let budget = Budget {
            trials: Some(60),
            time: None,
            cap: None,
        };
        let fresh = pack(&mut planner(&m, false), &s, &budget);
        let reused = pack(&mut planner(&m, true), &s, &budget);
        assert_eq!(placements(&fresh), placements(&reused));
        for (f, r) in fresh.iter().zip(&reused) {
            assert_eq!(f.explanation.trajectories, r.explanation.trajectories);
            assert_eq!(f.explanation.trials, r.explanation.trials);
        }
        assert!(
            reused.iter().skip(1).all(|d| d.explanation.reused),
            "every later decision reuses the tree"
        );
        assert!(fresh.iter().all(|d| !d.explanation.reused));
    }

    #[test]
    fn decisions_explain_themselves() {
        let s = stream();
        let m = model(&s);
        let ds = pack(
            &mut planner(&m, true),
            &s,
            &Budget {
                trials: Some(50),
                time: None,
                cap: None,
            },
        );
        let d = &ds[0];
        assert_eq!(d.explanation.alpha.len(), 4);
        assert!(d.explanation.alpha.iter().all(|a| (0.0..=1.0).contains(a)));
        assert_eq!(d.explanation.trials, 50);
        assert!(!d.explanation.trajectories.is_empty() && d.explanation.trajectories.len() <= 5);
        let best = &d.explanation.trajectories[0];
        assert_eq!(Some(best.actions[0].placement), d.placement);
        assert!(
            best.actions.len() > 1,
            "the best trajectory looks past the first parcel"
        );
        let visits: u32 = d.explanation.trajectories.iter().map(|t| t.visits).sum();
        assert!(visits <= 50);
    }

    #[test]
    fn a_spent_budget_falls_back_to_the_policy() {
        let s = stream();
        let m = model(&s);
        let mut p = planner(&m, true);
        let bin = Bin::new(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let d = p.decide(
            &bin,
            &s[..4],
            &Budget {
                trials: None,
                time: Some(Duration::from_nanos(1)),
                cap: None,
            },
        );
        assert!(d.explanation.fell_back);
        assert!(d.placement.is_some());
        // With no budget at all it still answers, with the default trials.
        let d = planner(&m, false).decide(&bin, &s[..4], &Budget::default());
        assert_eq!(d.explanation.trials, 100);
    }

    #[test]
    fn familiarity_modes() {
        let s = stream();
        let types = ItemTypes::from_parcels(&s, 1);
        let paper = familiarity(&types, &s[..4], 3, AlphaMode::Paper);
        let cal = familiarity(&types, &s[..4], 3, AlphaMode::Calibrated);
        // Full windows of three: a product of three small probabilities. Near the end of the
        // queue the window holds fewer parcels, so the paper's product has fewer factors.
        assert!(
            paper[..2].iter().all(|a| *a > 0.0 && *a < 1e-3),
            "{paper:?}"
        );
        assert!(paper[3] > paper[1]);
        assert!(cal.iter().all(|a| *a > 0.05 && *a <= 1.0), "{cal:?}");
        assert_eq!(
            familiarity(&types, &s[..4], 3, AlphaMode::Off),
            vec![1.0; 4]
        );
    }
}
