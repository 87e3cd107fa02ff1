//! The search tree: nodes in one arena, each caching what is expensive to rebuild (the bin
//! after its placement, its children's candidates and P_π, its value), the bounds Q is
//! normalised by, and the subtree a decision keeps for the next.

use std::ops::{Index, IndexMut};

use super::Choose;
use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;
use crate::policy::argmax_of;

/// A node of the search tree: an index into [`Tree::nodes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(super) struct NodeId(pub(super) u32);

pub(super) const ROOT: NodeId = NodeId(0);

#[derive(Clone, Debug)]
pub(super) struct Node {
    pub(super) parent: Option<NodeId>,
    pub(super) placement: Placement,
    pub(super) depth: u8,
    /// r' of the action that led here (set when the state is built).
    pub(super) reward: f64,
    pub(super) p_pi: f32,
    pub(super) prior: f64,
    pub(super) visits: u32,
    /// Paths of the current round through this node, not yet backed up (virtual losses).
    pub(super) in_flight: u32,
    pub(super) value_sum: f64,
    /// The best value backed up through this node in this search (−∞ before any).
    pub(super) best: f64,
    pub(super) first_child: u32,
    pub(super) n_children: u32,
    /// Children (candidates, P_π) and V are known, from this search or a reused one.
    pub(super) known: bool,
    /// Opened in this search: selection may descend into it.
    pub(super) open: bool,
    pub(super) terminal: bool,
    /// Terminal because the queue ends here (valued by the critic), not because the bin is done.
    pub(super) end_of_queue: bool,
    /// Known from a reused tree, but its rolled-out value ended one parcel short of the new
    /// queue's end ([`LeafValue::Rollout`]): the value is redone when a trial first reaches it.
    pub(super) stale: bool,
    /// The value a trial ending here backs up (see [`LeafValue`]).
    pub(super) value: f32,
    /// The critic's V of this node's state (what [`LeafValue::Mix`] mixes in again when the
    /// node is stale).
    pub(super) critic: f32,
}

impl Node {
    pub(super) fn root() -> Self {
        Self::child(None, Placement::default(), 0, 1.0)
    }

    pub(super) fn child(
        parent: Option<NodeId>,
        placement: Placement,
        depth: u8,
        p_pi: f32,
    ) -> Self {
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
    pub(super) fn q(&self) -> f64 {
        self.value_sum / self.visits.max(1) as f64
    }
}

/// The smallest and largest node value seen in a search (empty: `lo > hi`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Bounds {
    pub(super) lo: f64,
    pub(super) hi: f64,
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
    pub(super) fn add(&mut self, q: f64) {
        self.lo = self.lo.min(q);
        self.hi = self.hi.max(q);
    }

    /// `q` mapped to [0, 1]; 0.5 while the range is empty or a single value.
    pub(super) fn normalise(&self, q: f64) -> f64 {
        if self.hi > self.lo {
            ((q - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
        } else {
            0.5
        }
    }
}

#[derive(Clone, Debug, Default)]
pub(super) struct Tree {
    pub(super) nodes: Vec<Node>,
    /// Bin after each node's placement (root: the current bin); built when first reached.
    pub(super) bins: Vec<Option<Bin>>,
    /// `seq` of the parcels of the queue the tree was built for.
    pub(super) queue: Vec<u32>,
    /// Node values seen in this search (for [`QNorm::Tree`]).
    pub(super) bounds: Bounds,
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
    pub(super) fn new(bin: &Bin, queue: &[Parcel]) -> Self {
        Tree {
            nodes: vec![Node::root()],
            bins: vec![Some(bin.clone())],
            queue: queue.iter().map(|p| p.seq).collect(),
            bounds: Bounds::default(),
        }
    }

    pub(super) fn children(&self, n: NodeId) -> impl Iterator<Item = NodeId> + use<> {
        let node = &self[n];
        (node.first_child..node.first_child + node.n_children).map(NodeId)
    }

    /// Child `i` of `n`, in candidate order.
    pub(super) fn child(&self, n: NodeId, i: usize) -> NodeId {
        NodeId(self[n].first_child + i as u32)
    }

    /// Which child of `n` the policy places (the highest P_π, the first of equals), as the
    /// rollouts choose it.
    pub(super) fn policy_child(&self, n: NodeId) -> usize {
        argmax_of(self.children(n).map(|k| self[k].p_pi))
    }

    /// Gives `n` one child per candidate, with its P_π (states not built yet).
    pub(super) fn add_children(&mut self, n: NodeId, cands: &[Placement], p_pi: &[f32]) {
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
    pub(super) fn back_up(&mut self, path: &[NodeId]) {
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

    pub(super) fn bin(&self, n: NodeId) -> Option<&Bin> {
        self.bins[n.0 as usize].as_ref()
    }

    /// The order of "better" root children and best-path steps: more visits, then higher Q
    /// ([`Choose::Visits`]), or the better best plan, then more visits ([`Choose::BestPlan`]);
    /// then the earlier candidate.
    pub(super) fn better(&self, a: NodeId, b: NodeId, choose: Choose) -> std::cmp::Ordering {
        let (x, y) = (&self[a], &self[b]);
        let by_visits = x.visits.cmp(&y.visits).then(x.q().total_cmp(&y.q()));
        match choose {
            Choose::Visits => by_visits,
            Choose::BestPlan => x.best.total_cmp(&y.best).then(by_visits),
        }
        .then(b.cmp(&a))
    }

    /// The subtree under `child` as a new tree (the bins are moved, not copied: the old tree is
    /// done with). With `rolled_out`, node values were plans to the old queue's end, so every
    /// known node is marked stale.
    ///
    /// Without `keep_visits` the statistics are cleared. With it they are kept, less the reward
    /// of `child`'s own placement (every trial below it summed it, and the new root's plans start
    /// after it), and the nodes the old search had opened stay open, so the new search goes on
    /// from them ([`SearchOptions::keep_visits`](super::SearchOptions::keep_visits)).
    pub(super) fn subtree(&mut self, child: NodeId, rolled_out: bool, keep_visits: bool) -> Tree {
        let placed = self[child].reward;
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
            n.in_flight = 0;
            if keep_visits {
                n.value_sum -= n.visits as f64 * placed;
                n.best -= placed;
            } else {
                n.visits = 0;
                n.value_sum = 0.0;
                n.best = f64::NEG_INFINITY;
                n.open = false;
            }
            // A node that ended the old queue had nothing after it; now it may.
            if n.end_of_queue {
                n.known = false;
                n.terminal = false;
                n.end_of_queue = false;
                n.open = false;
            }
            n.stale = rolled_out && n.known && !n.terminal;
            if n.visits > 0 {
                out.bounds.add(n.q());
            }
        }
        out
    }
}
