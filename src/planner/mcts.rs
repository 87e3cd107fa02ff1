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
//! `docs/results.md`):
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

use std::ops::{Index, IndexMut};
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::{Action, Budget, Decision, Explanation, Planner, Trajectory};
use crate::data::ItemTypes;
use crate::packing::{Bin, PackConfig, Placement, Setting};
use crate::parcel::Parcel;
use crate::policy::{Model, StateQuery, argmax, argmax_of};

/// How the familiarity α of a window is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AlphaMode {
    /// The paper: the product of the item-type probabilities of the window.
    Paper,
    /// The geometric mean over the window of min(1, P(type) / E[P(type)]): 1 for parcels as
    /// common as a typical training parcel, falling towards 0 for rare ones.
    Calibrated,
    /// α = 1 everywhere: the raw policy prior (plain PUCT; `mpc-no-sapuct` and `mcts`).
    #[value(skip)]
    Off,
}

/// How Q is scaled before it meets the exploration term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum QNorm {
    /// Min–max over every node value seen in this search's tree (MuZero).
    Tree,
    /// Min–max over the node's visited children.
    Siblings,
    /// No scaling: the paper's formula.
    Raw,
}

/// The Q an unvisited child is selected with (first-play urgency).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Fpu {
    /// Its parent's mean value.
    Parent,
    /// The worst value seen (0 after normalisation): unvisited children get only the prior.
    Min,
    /// The best value seen (1 after normalisation): every child is tried before any twice.
    Max,
}

/// How a new leaf short of the queue's end is valued.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LeafValue {
    /// The paper's Q′ of a whole N-step plan: the rest of the queue is placed by the policy's
    /// most likely placement (the production policy's plan), the shaped rewards of those steps
    /// are added, and the critic values the state at the end of the queue.
    Rollout,
    /// The critic's V at the leaf itself (AlphaZero): the plan stops where the tree does.
    Critic,
    /// The mean of the two (AlphaGo's mixed leaf evaluation).
    Mix,
}

impl LeafValue {
    /// Whether trials complete their plans (the values depend on the whole queue).
    fn rolls_out(self) -> bool {
        self != LeafValue::Critic
    }

    /// Whether the critic's V at the leaf itself enters the value (when it does not, the
    /// leaf's critic pass is skipped and the rollout's states can be kept as nodes, their
    /// values being exactly the rolled-out ones).
    fn values_the_leaf(self) -> bool {
        self != LeafValue::Rollout
    }
}

/// How the move is chosen once the trials are spent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Choose {
    /// The most visited root child, then the higher mean (AlphaZero's robust child).
    Visits,
    /// The first move of the best plan any trial found (the paper's MPC: "execute only the
    /// first action of the optimal trajectory"), then the more visited.
    BestPlan,
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchOptions {
    /// Exploration constant c.
    pub c_puct: f64,
    /// Weight λ of the wasted-space penalty in the MPC searches (0 turns it off).
    pub lambda: f64,
    /// λ of the alternative searches (`random-walk`, `rtdp`, `bfs`, `policy-reorder`): 0, the
    /// plain volume reward as in the paper, unless set.
    pub alt_lambda: f64,
    pub alpha: AlphaMode,
    pub q_norm: QNorm,
    pub fpu: Fpu,
    /// How a leaf short of the queue's end is valued.
    pub leaf: LeafValue,
    /// How the move is chosen.
    pub choose: Choose,
    /// Familiarity window w.
    pub window: usize,
    /// Trials when the budget names neither trials nor time.
    pub default_trials: u32,
    /// Trials per round (leaves built and valued together).
    pub batch: usize,
    /// Trajectories an explanation lists.
    pub top_k: usize,
    /// Reuse the chosen child's subtree at the next decision.
    pub reuse: bool,
    /// Parcels forecast behind the queue before the critic values a plan's end (0: none, the
    /// paper's `Σ r′ + V(s_N)`). Parcels come in runs of one kind, so the one behind the queue
    /// is most likely another of the queue's last: K copies of it are placed where the policy
    /// likes them best, their r′ added, then V; a copy with no placement ends the plan there,
    /// as a queued parcel with none does. A departure from the paper, off by default
    /// (`docs/sweeps/jd-forecast.md`).
    pub forecast: usize,
    /// States `bfs` may visit in one decision; it refuses to start when the worst case
    /// (candidate cap ^ lookahead) is above this.
    pub bfs_max_states: u64,
}

impl SearchOptions {
    /// The defaults for a setting: λ = 0.5 in Virtual (the paper's), 0.25 in Realistic, where
    /// the gripper's clearances leave space under parcels that the penalty cannot tell from waste
    /// (chosen on the Realistic jd-dev set: `docs/sweeps/jd-real-lambda.md`).
    pub fn for_setting(setting: Setting) -> Self {
        SearchOptions {
            lambda: match setting {
                Setting::Virtual => 0.5,
                Setting::Realistic => 0.25,
            },
            ..Self::default()
        }
    }
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            c_puct: 1.0,
            lambda: 0.5,
            alt_lambda: 0.0,
            alpha: AlphaMode::Calibrated,
            q_norm: QNorm::Tree,
            fpu: Fpu::Parent,
            leaf: LeafValue::Rollout,
            choose: Choose::Visits,
            window: 3,
            default_trials: 100,
            batch: 8,
            top_k: 5,
            reuse: true,
            forecast: 0,
            bfs_max_states: 2_000_000,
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

/// A node of the search tree: an index into [`Tree::nodes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct NodeId(u32);

const ROOT: NodeId = NodeId(0);

#[derive(Clone, Debug)]
struct Node {
    parent: Option<NodeId>,
    placement: Placement,
    depth: u8,
    /// r' of the action that led here (set when the state is built).
    reward: f64,
    p_pi: f32,
    prior: f64,
    visits: u32,
    /// Paths of the current round through this node, not yet backed up (virtual losses).
    in_flight: u32,
    value_sum: f64,
    /// The best value backed up through this node in this search (−∞ before any).
    best: f64,
    first_child: u32,
    n_children: u32,
    /// Children (candidates, P_π) and V are known, from this search or a reused one.
    known: bool,
    /// Opened in this search: selection may descend into it.
    open: bool,
    terminal: bool,
    /// Terminal because the queue ends here (valued by the critic), not because the bin is done.
    end_of_queue: bool,
    /// Known from a reused tree, but its rolled-out value ended one parcel short of the new
    /// queue's end ([`LeafValue::Rollout`]): the value is redone when a trial first reaches it.
    stale: bool,
    /// The value a trial ending here backs up (see [`LeafValue`]).
    value: f32,
    /// The critic's V of this node's state (what [`LeafValue::Mix`] mixes in again when the
    /// node is stale).
    critic: f32,
}

impl Node {
    fn root() -> Self {
        Self::child(None, Placement::default(), 0, 1.0)
    }

    fn child(parent: Option<NodeId>, placement: Placement, depth: u8, p_pi: f32) -> Self {
        Node {
            parent,
            placement,
            depth,
            reward: 0.0,
            p_pi,
            prior: if parent.is_none() { 1.0 } else { 0.0 },
            visits: 0,
            in_flight: 0,
            value_sum: 0.0,
            best: f64::NEG_INFINITY,
            first_child: 0,
            n_children: 0,
            known: false,
            open: false,
            terminal: false,
            end_of_queue: false,
            stale: false,
            value: 0.0,
            critic: 0.0,
        }
    }

    /// Mean backed-up value.
    fn q(&self) -> f64 {
        self.value_sum / self.visits.max(1) as f64
    }
}

/// The smallest and largest node value seen in a search (empty: `lo > hi`).
#[derive(Clone, Copy, Debug)]
struct Bounds {
    lo: f64,
    hi: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }
}

impl Bounds {
    fn add(&mut self, q: f64) {
        self.lo = self.lo.min(q);
        self.hi = self.hi.max(q);
    }

    /// `q` mapped to [0, 1]; 0.5 while the range is empty or a single value.
    fn normalise(&self, q: f64) -> f64 {
        if self.hi > self.lo {
            ((q - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
        } else {
            0.5
        }
    }
}

#[derive(Clone, Debug, Default)]
struct Tree {
    nodes: Vec<Node>,
    /// Bin after each node's placement (root: the current bin); built when first reached.
    bins: Vec<Option<Bin>>,
    /// `seq` of the parcels of the queue the tree was built for.
    queue: Vec<u32>,
    /// Node values seen in this search (for [`QNorm::Tree`]).
    bounds: Bounds,
}

impl Index<NodeId> for Tree {
    type Output = Node;
    fn index(&self, n: NodeId) -> &Node {
        &self.nodes[n.0 as usize]
    }
}

impl IndexMut<NodeId> for Tree {
    fn index_mut(&mut self, n: NodeId) -> &mut Node {
        &mut self.nodes[n.0 as usize]
    }
}

impl Tree {
    fn new(bin: &Bin, queue: &[Parcel]) -> Self {
        Tree {
            nodes: vec![Node::root()],
            bins: vec![Some(bin.clone())],
            queue: queue.iter().map(|p| p.seq).collect(),
            bounds: Bounds::default(),
        }
    }

    fn children(&self, n: NodeId) -> impl Iterator<Item = NodeId> + use<> {
        let node = &self[n];
        (node.first_child..node.first_child + node.n_children).map(NodeId)
    }

    /// Child `i` of `n`, in candidate order.
    fn child(&self, n: NodeId, i: usize) -> NodeId {
        NodeId(self[n].first_child + i as u32)
    }

    /// Which child of `n` the policy places (the highest P_π, the first of equals), as the
    /// rollouts choose it.
    fn policy_child(&self, n: NodeId) -> usize {
        argmax_of(self.children(n).map(|k| self[k].p_pi))
    }

    /// Gives `n` one child per candidate, with its P_π (states not built yet).
    fn add_children(&mut self, n: NodeId, cands: &[Placement], p_pi: &[f32]) {
        let first = self.nodes.len() as u32;
        let depth = self[n].depth + 1;
        for (p, pr) in cands.iter().zip(p_pi) {
            self.nodes.push(Node::child(Some(n), *p, depth, *pr));
            self.bins.push(None);
        }
        let node = &mut self[n];
        node.first_child = first;
        node.n_children = cands.len() as u32;
    }

    /// Backs up one trial along `path` (root first): the plan's value, the shaped rewards
    /// below the root plus the leaf's value, joins every node's mean and best, lifts its
    /// virtual loss, and widens the bounds Q is normalised by.
    fn back_up(&mut self, path: &[NodeId]) {
        let leaf = self[*path.last().expect("a path holds the root")].value as f64;
        let total = leaf + path[1..].iter().map(|&p| self[p].reward).sum::<f64>();
        for &p in path {
            let node = &mut self[p];
            node.in_flight -= 1;
            node.visits += 1;
            node.value_sum += total;
            node.best = node.best.max(total);
            let q = node.q();
            self.bounds.add(q);
        }
    }

    fn bin(&self, n: NodeId) -> Option<&Bin> {
        self.bins[n.0 as usize].as_ref()
    }

    /// The order of "better" root children and best-path steps: more visits, then higher Q
    /// ([`Choose::Visits`]), or the better best plan, then more visits ([`Choose::BestPlan`]);
    /// then the earlier candidate.
    fn better(&self, a: NodeId, b: NodeId, choose: Choose) -> std::cmp::Ordering {
        let (x, y) = (&self[a], &self[b]);
        let by_visits = x.visits.cmp(&y.visits).then(x.q().total_cmp(&y.q()));
        match choose {
            Choose::Visits => by_visits,
            Choose::BestPlan => x.best.total_cmp(&y.best).then(by_visits),
        }
        .then(b.cmp(&a))
    }

    /// The subtree under `child` as a new tree, statistics cleared (the bins are moved, not
    /// copied: the old tree is done with). With `rolled_out`, node values were plans to the old
    /// queue's end, so every known node is marked stale.
    fn subtree(&mut self, child: NodeId, rolled_out: bool) -> Tree {
        let mut out = Tree {
            nodes: Vec::new(),
            bins: Vec::new(),
            queue: self.queue[1..].to_vec(),
            bounds: Bounds::default(),
        };
        let mut map: Vec<(NodeId, NodeId)> = vec![(child, ROOT)];
        let mut root = self[child].clone();
        root.parent = None;
        out.nodes.push(root);
        out.bins.push(self.bins[child.0 as usize].take());
        let mut i = 0;
        while i < map.len() {
            let (old, new) = map[i];
            i += 1;
            let first = out.nodes.len() as u32;
            for k in self.children(old) {
                let mut n = self[k].clone();
                n.parent = Some(new);
                out.nodes.push(n);
                out.bins.push(self.bins[k.0 as usize].take());
                map.push((k, NodeId(out.nodes.len() as u32 - 1)));
            }
            out[new].first_child = first;
        }
        for n in out.nodes.iter_mut() {
            n.depth -= 1;
            n.visits = 0;
            n.in_flight = 0;
            n.value_sum = 0.0;
            n.best = f64::NEG_INFINITY;
            n.open = false;
            // A node that ended the old queue had nothing after it; now it may.
            if n.end_of_queue {
                n.known = false;
                n.terminal = false;
                n.end_of_queue = false;
            }
            n.stale = rolled_out && n.known && !n.terminal;
        }
        out
    }
}

/// What building and valuing one leaf found.
struct LeafEval {
    /// The leaf's bin, when it had to be built (the root's exists already).
    bin: Option<Bin>,
    /// r' of the action that led to it.
    reward: f64,
    outcome: Outcome,
    /// The states its rollout went through, to keep in the tree.
    chain: Option<Chain>,
}

/// The states of a rollout ([`Step`]), kept as known nodes from child `pick` of `parent` on,
/// along the policy's path: `parent` is the leaf itself when it was just expanded, or the last
/// known state a stale leaf's walk reached ([`MctsPlanner::walk`]).
struct Chain {
    parent: NodeId,
    pick: usize,
    steps: Vec<Step>,
}

/// One state of a rollout ([`LeafValue::Rollout`]): the bin after the policy's placement, the
/// r′ of that placement, and what comes after it. The tree keeps them as known nodes below the
/// leaf, so a later trial along the policy's path finds them built and valued instead of
/// building, valuing and rolling them out again: the same numbers, computed once.
struct Step {
    bin: Bin,
    reward: f64,
    end: StepEnd,
}

enum StepEnd {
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

enum Outcome {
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

/// What [`MctsPlanner::walk`] found below a known node.
enum Walk {
    /// The known states reach the plan's end: its value.
    Ends(f64),
    /// The rollout goes on from known `node` with its child `pick`, after the r′ `sum`.
    From { node: NodeId, pick: usize, sum: f64 },
}

/// A plan being completed by [`MctsPlanner::complete`].
struct Plan {
    bin: Bin,
    /// Index in the queue of the parcel placed next.
    depth: usize,
    next: Placement,
    /// Candidates of the parcel after it.
    cands: Vec<Placement>,
    sum: f64,
    done: Option<f64>,
    /// The states it goes through, when the tree keeps them.
    steps: Option<Vec<Step>>,
}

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
            value_scale: 1.0,
            valued: AtomicU64::new(0),
        }
    }

    /// The Q̂ and the exploration weight a child is selected with: its effective mean (each
    /// virtual loss of this round counted at the tree's worst value), normalised by `opts.q_norm`.
    fn select(&self, t: &Tree, n: NodeId) -> NodeId {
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
    fn descend(&self, t: &mut Tree) -> Vec<NodeId> {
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
    fn evaluate(&self, t: &Tree, jobs: &[NodeId], queue: &[Parcel]) -> Vec<LeafEval> {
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
        let forecast = self.opts.forecast > 0;
        let mut tails = if forecast {
            let ends = jobs
                .iter()
                .zip(&built)
                .filter(|(_, b)| !b.stale && b.end_of_queue)
                .map(|(&n, b)| b.bin.as_ref().or(t.bin(n)).expect("state built").clone())
                .collect();
            self.forecast(ends, queue)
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
        if self.opts.leaf.rolls_out() {
            self.roll_out(t, jobs, &mut out, queue);
        }
        out
    }

    /// P_π and V of many states in batched network passes, one per thread's share
    /// ([`chunk`]).
    fn infer(&self, queries: &[StateQuery]) -> Vec<crate::policy::StateEval> {
        self.valued
            .fetch_add(queries.len() as u64, std::sync::atomic::Ordering::Relaxed);
        queries
            .par_chunks(chunk(queries.len()))
            .flat_map_iter(|q| self.model.net.evaluate(q))
            .collect()
    }

    /// [`LeafValue::Rollout`] and [`LeafValue::Mix`]: values each expanded (or stale) leaf by
    /// its whole plan, the policy's placements to the end of the queue (mixed with the critic's
    /// V at the leaf for `Mix`).
    fn roll_out(&self, t: &Tree, jobs: &[NodeId], out: &mut [LeafEval], queue: &[Parcel]) {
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
    }

    /// Where the rollout of known node `n` can start: it follows the policy's most likely child
    /// down the states the tree already holds (a reused tree keeps the old rollouts' states),
    /// summing their r′ in the order [`Self::complete`] sums them, so the plan's value is the
    /// one a rollout from `n` itself computes, without placing, building candidates or running
    /// the network again for the states it passes. At a known end of the queue (V known) or a
    /// full bin the plan is valued; at the first state not built yet the rollout goes on.
    fn walk(t: &Tree, n: NodeId) -> Walk {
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
    fn complete(&self, mut plans: Vec<Plan>, queue: &[Parcel]) -> Vec<(f64, Vec<Step>)> {
        let scale = self.value_scale;
        // With a forecast, a plan that reaches the queue's end waits there (not done, nothing
        // left to place) and all of them are forecast together after the loop, in one batch.
        let forecast = self.opts.forecast > 0;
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
            for (&i, v) in ends.iter().zip(self.forecast(bins, queue)) {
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

    /// [`SearchOptions::forecast`]: the value of each state `bins` at the queue's end, the r′ of
    /// the forecast copies of the queue's last parcel, each placed by the policy's most likely
    /// placement, plus V after them (or nothing after a copy with no placement: the bin is
    /// done). Scaled as the tree's values are; in lockstep, one batched pass per copy.
    fn forecast(&self, mut bins: Vec<Bin>, queue: &[Parcel]) -> Vec<f64> {
        let scale = self.value_scale;
        let last = queue.last().expect("a search has a queue");
        let ahead = vec![last.clone(); self.opts.forecast];
        let mut sum = vec![0.0; bins.len()];
        let mut going: Vec<usize> = (0..bins.len()).collect();
        for k in 0..ahead.len() {
            let cands: Vec<Vec<Placement>> = going
                .par_iter()
                .map(|&i| bins[i].candidates(last, &self.cfg).placements)
                .collect();
            let (open, cands): (Vec<usize>, Vec<Vec<Placement>>) = going
                .iter()
                .copied()
                .zip(cands)
                .filter(|(_, c)| !c.is_empty())
                .unzip();
            let queries: Vec<StateQuery> = open
                .iter()
                .zip(&cands)
                .map(|(&i, c)| StateQuery {
                    bin: &bins[i],
                    cands: c,
                    queue: &ahead[k..],
                    value: false,
                })
                .collect();
            let picks: Vec<Placement> = self
                .infer(&queries)
                .iter()
                .zip(&cands)
                .map(|(e, c)| c[argmax(&e.policy)])
                .collect();
            for (&i, pick) in open.iter().zip(picks) {
                sum[i] += bins[i].place(last, &pick).shaped(self.opts.lambda) * scale;
            }
            going = open;
        }
        let queries: Vec<StateQuery> = going
            .iter()
            .map(|&i| StateQuery {
                bin: &bins[i],
                cands: &[],
                queue: &[],
                value: true,
            })
            .collect();
        for (&i, e) in going.iter().zip(self.infer(&queries)) {
            sum[i] += e.value as f64 * scale;
        }
        // Rounded as a node's value is stored (f32), so that a plan summed through a kept end
        // of the queue is the plan a fresh rollout sums, to the bit.
        sum.into_iter().map(|v| v as f32 as f64).collect()
    }

    /// Keeps the states of a rollout as known nodes along the policy's path ([`Chain`]). Each
    /// node's value is what rolling out from it would give: the r′ after it summed in the same
    /// order [`Self::complete`] sums them, plus the final V, so a trial that later stops there
    /// backs up the same number a fresh expansion would.
    fn keep_chain(t: &mut Tree, chain: Chain) {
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

    /// Records what [`Self::evaluate`] found for leaf `n`.
    fn apply(t: &mut Tree, n: NodeId, e: LeafEval) {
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
    fn open(t: &mut Tree, n: NodeId, alpha: &[f64]) {
        let a = alpha.get(t[n].depth as usize).copied().unwrap_or(1.0);
        let kids = t.children(n);
        let uniform = 1.0 / t[n].n_children.max(1) as f64;
        for k in kids {
            let c = &mut t[k];
            c.prior = a * c.p_pi as f64 + (1.0 - a) * uniform;
        }
        t[n].open = true;
    }

    /// One round of up to `k` trials: descend with virtual losses until `k` paths or a leaf
    /// already taken this round, build and value the new leaves together, back every path up.
    /// Returns the trials run.
    fn round(&self, t: &mut Tree, k: usize, queue: &[Parcel], alpha: &[f64]) -> u32 {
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
        let evals = self.evaluate(t, &jobs, queue);
        for (&n, e) in jobs.iter().zip(evals) {
            Self::apply(t, n, e);
        }
        for &n in &leaves {
            Self::open(t, n, alpha);
        }
        for path in &paths {
            t.back_up(path);
        }
        paths.len() as u32
    }

    /// Rounds of `opts.batch` trials until `trials` are done, the root is terminal, or the next
    /// round would end past the deadline. Returns the trials run.
    fn search(
        &self,
        tree: &mut Tree,
        trials: u32,
        start: Instant,
        deadline: Option<Instant>,
        queue: &[Parcel],
        alpha: &[f64],
    ) -> u32 {
        let batch = self.opts.batch.max(1) as u32;
        let mut done = 0u32;
        while done < trials && !tree[ROOT].terminal {
            let k = batch.min(trials - done);
            // Stop when the next round, at the mean trial time so far, would end past the
            // deadline: the decision then lands inside its budget, not one round after it.
            if let Some(d) = deadline {
                let now = Instant::now();
                let mean = if done == 0 {
                    Duration::ZERO
                } else {
                    (now - start) / done
                };
                if now + mean * k >= d {
                    break;
                }
            }
            done += self.round(tree, k as usize, queue, alpha);
        }
        done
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
        // The whole search runs on one of the pool's threads: a parallel pass called from
        // outside the pool (the console's worker, `serve`, a bench) hands its work to the pool
        // and sleeps until it is back, a cross-thread wake-up per pass (a tenth of a cage
        // decision's time on one thread); from inside it, a pass on one thread runs in place.
        let done = rayon::scope(|_| self.search(&mut tree, trials, start, deadline, queue, &alpha));
        if tree[ROOT].terminal && tree[ROOT].n_children == 0 && tree[ROOT].known {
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
            && !tree[ROOT].terminal
        {
            // Cut off by the cap before a quarter of its trials, in a fresh tree: a search that
            // young ranks its moves on a visit or two each, so the policy's move is the better
            // answer.
            return self.fallback(bin, queue, alpha, done, was_reused, start);
        }
        let mut ranked: Vec<NodeId> = tree
            .children(ROOT)
            .filter(|&k| tree[k].visits > 0)
            .collect();
        ranked.sort_by(|&a, &b| tree.better(b, a, self.opts.choose));
        let Some(&chosen) = ranked.first() else {
            // Out of time before any trial reached a child: the policy's move.
            return self.fallback(bin, queue, alpha, done, was_reused, start);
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
            .then(|| tree.subtree(chosen, self.opts.leaf.rolls_out()));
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
        for (leaf, forecast) in [
            (LeafValue::Rollout, 0),
            (LeafValue::Mix, 0),
            (LeafValue::Critic, 0),
            (LeafValue::Rollout, 2),
        ] {
            let with = |reuse| {
                let mut p = planner(&m, reuse);
                p.opts.leaf = leaf;
                p.opts.forecast = forecast;
                let d = pack(&mut p, &s, &budget);
                (d, p.valued.into_inner())
            };
            let ((fresh, fresh_work), (reused, reused_work)) = (with(false), with(true));
            // The kept subtree's states are not valued again: a reused rollout walks the
            // states the old one left (with the critic at the leaf there is no rollout, and
            // a kept node's V stands).
            assert!(
                reused_work * 10 < fresh_work * 9,
                "{leaf:?}: {reused_work} states valued with the tree reused, {fresh_work} without"
            );
            assert_eq!(placements(&fresh), placements(&reused), "{leaf:?}");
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
    }

    /// The q of each trajectory one fresh decision lists, in an empty 10³ bin with `queue`,
    /// `trials` trials and the options `set` gives the planner.
    fn root_qs(
        m: &Arc<Model>,
        queue: &[Parcel],
        trials: u32,
        set: impl Fn(&mut MctsPlanner),
    ) -> Vec<f64> {
        let mut p = planner(m, false);
        set(&mut p);
        let bin = Bin::new(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let budget = Budget {
            trials: Some(trials),
            ..Budget::default()
        };
        let d = p.decide(&bin, queue, &budget);
        d.explanation.trajectories.iter().map(|t| t.q).collect()
    }

    /// With 3 trials the tree holds the root and two of its children. The critic values them
    /// where they stand, so parcels further down the queue change nothing; a rollout plans them
    /// to the end of the queue, so they change the values the decision is ranked by.
    #[test]
    fn a_rollout_plans_to_the_end_of_the_queue() {
        let s = stream();
        let m = model(&s);
        let qs = |leaf, n: usize| {
            root_qs(&m, &s[..n], 3, |p| {
                p.opts.leaf = leaf;
                p.opts.batch = 1;
            })
        };
        let critic = qs(LeafValue::Critic, 3);
        assert!(!critic.is_empty());
        assert_eq!(critic, qs(LeafValue::Critic, 8));
        for leaf in [LeafValue::Rollout, LeafValue::Mix] {
            let (short, long) = (qs(leaf, 3), qs(leaf, 8));
            assert!(!short.is_empty() && !long.is_empty());
            assert_ne!(
                short[0], long[0],
                "{leaf:?}: the five more parcels are in the plan"
            );
        }
    }

    /// The forecast copies of the queue's last parcel are in a plan's value: the same search
    /// ranks its moves by other values with them, and the paper's value (none) is the default.
    #[test]
    fn a_forecast_values_the_parcels_behind_the_queue() {
        assert_eq!(SearchOptions::default().forecast, 0);
        let s = stream();
        let m = model(&s);
        let qs = |forecast| root_qs(&m, &s[..3], 12, |p| p.opts.forecast = forecast);
        let (none, two) = (qs(0), qs(2));
        assert!(!none.is_empty() && !two.is_empty());
        assert_ne!(none, two);
        assert_eq!(two, qs(2), "deterministic");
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

    fn decisions_under(
        opts: SearchOptions,
        scale: f64,
        s: &[Parcel],
        m: &Arc<Model>,
    ) -> Vec<(Placement, Vec<u32>)> {
        let cfg = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let mut p = MctsPlanner::new("mpc", m.clone(), cfg, opts);
        p.value_scale = scale;
        let budget = Budget {
            trials: Some(48),
            ..Budget::default()
        };
        pack(&mut p, s, &budget)
            .into_iter()
            .take(8)
            .map(|d| {
                let visits = d
                    .explanation
                    .trajectories
                    .iter()
                    .map(|t| t.visits)
                    .collect();
                (d.placement.unwrap(), visits)
            })
            .collect()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(12))]
        /// Scaling every reward and value by k > 0 leaves every choice and visit count as it
        /// was, with Q normalised over the tree or over siblings. k is a power of two, so the
        /// scaled arithmetic is exact and the test needs no tolerance.
        #[test]
        fn scaling_rewards_and_values_leaves_the_choice_unchanged(
            exp in -12i32..12,
            seed in 0u64..1000,
            siblings in proptest::bool::ANY,
            batch in 1usize..6,
        ) {
            let s = generate(Preset::PctDiscrete, &GenOptions { n: 40, seed, ..Default::default() }).unwrap();
            let m = model(&s);
            let opts = SearchOptions {
                q_norm: if siblings { QNorm::Siblings } else { QNorm::Tree },
                batch,
                ..Default::default()
            };
            let k = 2f64.powi(exp);
            proptest::prop_assert_eq!(decisions_under(opts, 1.0, &s, &m), decisions_under(opts, k, &s, &m));
        }
    }

    #[test]
    fn the_raw_formula_is_not_scale_free() {
        // With the paper's raw Q, shrinking the values hands the choice to the prior: some
        // decision changes. (The normalised default does not move: the property test above.)
        let s = stream();
        let m = model(&s);
        let raw = SearchOptions {
            q_norm: QNorm::Raw,
            ..Default::default()
        };
        let changed = (0..6).any(|e| {
            decisions_under(raw, 1.0, &s, &m) != decisions_under(raw, 2f64.powi(-4 * e - 4), &s, &m)
        });
        assert!(changed);
    }

    #[test]
    fn batches_decide_the_same_on_any_number_of_threads() {
        let s = stream();
        let m = model(&s);
        let opts = SearchOptions {
            batch: 8,
            ..Default::default()
        };
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| decisions_under(opts, 1.0, &s, &m))
        };
        assert_eq!(on(1), on(3));
    }

    /// A root child visited often with middling plans, and one visited twice that found the
    /// best plan: the robust child is the first, the best plan's first move the second.
    #[test]
    fn the_move_is_the_most_visited_child_or_the_best_plans_first() {
        let s = stream();
        let bin = Bin::new(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let mut t = Tree::new(&bin, &s[..2]);
        for (visits, sum, best) in [(10, 3.0, 0.4), (2, 0.8, 0.5)] {
            let mut c = Node::child(Some(ROOT), Placement::default(), 1, 0.5);
            c.visits = visits;
            c.value_sum = sum;
            c.best = best;
            t.nodes.push(c);
            t.bins.push(None);
        }
        t[ROOT].first_child = 1;
        t[ROOT].n_children = 2;
        let pick = |choose| {
            t.children(ROOT)
                .max_by(|&a, &b| t.better(a, b, choose))
                .unwrap()
        };
        assert_eq!(pick(Choose::Visits), NodeId(1));
        assert_eq!(pick(Choose::BestPlan), NodeId(2));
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
        // w = 1: each position's own parcel alone.
        let own: Vec<f64> = s[..4].iter().map(|p| types.prob(p.dims)).collect();
        assert_eq!(familiarity(&types, &s[..4], 1, AlphaMode::Paper), own);
    }
}
