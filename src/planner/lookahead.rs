//! The other ways to search the lookahead queue, from the paper's ablation (Table 2): `bfs`,
//! `random-walk`, `rtdp`, and Zhao et al. 2021's `policy-reorder` (BPP-k). Every path is valued
//! as MPC values it: `Σ (R_vol − λ·R_p)` along it plus the critic's `V` where it stops at the end
//! of the queue (0 where the bin is done).

use std::sync::Arc;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Action, Budget, Decision, Explanation, Planner, Trajectory};
use crate::packing::{Bin, PackConfig, PlacedBox, Placement};
use crate::parcel::Parcel;
use crate::policy::{Model, argmax};

/// Which search.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchKind {
    /// Every root-to-leaf path, up to a cap of states.
    Bfs,
    /// Uniformly random root-to-leaf walks; the best path found wins.
    RandomWalk,
    /// ε-greedy real-time dynamic programming over the lookahead tree.
    Rtdp,
    /// Search over virtual placement orders of the visible parcels.
    Reorder,
}

/// States `bfs` may build per decision.
pub const BFS_NODE_CAP: usize = 20_000;
/// Exploration rate of `rtdp`.
const RTDP_EPSILON: f64 = 0.1;

pub struct LookaheadPlanner {
    kind: SearchKind,
    model: Arc<Model>,
    cfg: PackConfig,
    lambda: f64,
    default_trials: u32,
    rng: ChaCha8Rng,
}

impl LookaheadPlanner {
    pub fn new(
        kind: SearchKind,
        model: Arc<Model>,
        cfg: PackConfig,
        lambda: f64,
        default_trials: u32,
        seed: u64,
    ) -> Self {
        LookaheadPlanner {
            kind,
            model,
            cfg,
            lambda,
            default_trials,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn shaped(&self, bin: &Bin, p: &Placement) -> f64 {
        self.shape(bin.rewards(p))
    }

    fn shape(&self, r: crate::packing::Rewards) -> f64 {
        r.volume - self.lambda * r.waste
    }

    /// Places `p` on `bin` and returns its shaped reward (the rewards `place` computes anyway).
    fn step(&self, bin: &mut Bin, parcel: &Parcel, p: &Placement) -> f64 {
        self.shape(bin.place(parcel, p))
    }
}

/// The outcome of one search: the best paths found (value, actions), best first.
struct Found {
    paths: Vec<(f64, Vec<Action>)>,
    trials: u32,
}

fn out_of_time(deadline: Option<Instant>) -> bool {
    deadline.is_some_and(|d| Instant::now() >= d)
}

impl LookaheadPlanner {
    fn bfs(&self, bin: &Bin, queue: &[Parcel], deadline: Option<Instant>) -> Found {
        let mut best: Vec<(f64, Vec<Action>)> = Vec::new();
        let mut nodes = 0usize;
        let mut path: Vec<Action> = Vec::new();
        self.bfs_rec(
            bin, queue, 0, 0.0, &mut path, &mut nodes, &mut best, deadline,
        );
        best.sort_by(|a, b| b.0.total_cmp(&a.0));
        Found {
            paths: best,
            trials: nodes as u32,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn bfs_rec(
        &self,
        bin: &Bin,
        queue: &[Parcel],
        depth: usize,
        g: f64,
        path: &mut Vec<Action>,
        nodes: &mut usize,
        best: &mut Vec<(f64, Vec<Action>)>,
        deadline: Option<Instant>,
    ) {
        let leaf = |v: f64, path: &Vec<Action>, best: &mut Vec<(f64, Vec<Action>)>| {
            if !path.is_empty() {
                best.push((v, path.clone()));
            }
        };
        if depth == queue.len() {
            return leaf(g + self.model.value(bin) as f64, path, best);
        }
        let cands = bin.candidates(&queue[depth], &self.cfg);
        if cands.is_empty() {
            return leaf(g, path, best);
        }
        for p in &cands.placements {
            if *nodes >= BFS_NODE_CAP || ((*nodes).is_multiple_of(64) && out_of_time(deadline)) {
                // Out of states or time: value what is left of this path by the critic.
                if path.is_empty() {
                    let mut b = bin.clone();
                    let r = self.step(&mut b, &queue[depth], p);
                    best.push((
                        r + self.model.value(&b) as f64,
                        vec![Action {
                            parcel: queue[depth].seq,
                            placement: *p,
                        }],
                    ));
                    continue;
                }
                return leaf(g + self.model.value(bin) as f64, path, best);
            }
            *nodes += 1;
            let mut b = bin.clone();
            let r = self.step(&mut b, &queue[depth], p);
            path.push(Action {
                parcel: queue[depth].seq,
                placement: *p,
            });
            self.bfs_rec(&b, queue, depth + 1, g + r, path, nodes, best, deadline);
            path.pop();
        }
    }

    fn random_walks(
        &mut self,
        bin: &Bin,
        queue: &[Parcel],
        trials: u32,
        deadline: Option<Instant>,
    ) -> Found {
        let mut found: Vec<(f64, Vec<Action>)> = Vec::new();
        let mut done = 0;
        while done < trials {
            if done.is_multiple_of(4) && out_of_time(deadline) {
                break;
            }
            done += 1;
            let mut b = bin.clone();
            let mut g = 0.0;
            let mut path = Vec::new();
            let mut ended = false;
            for parcel in queue {
                let cands = b.candidates(parcel, &self.cfg);
                if cands.is_empty() {
                    ended = true;
                    break;
                }
                let p = cands.placements[self.rng.gen_range(0..cands.len())];
                g += self.step(&mut b, parcel, &p);
                path.push(Action {
                    parcel: parcel.seq,
                    placement: p,
                });
            }
            if path.is_empty() {
                break;
            }
            if !ended {
                g += self.model.value(&b) as f64;
            }
            found.push((g, path));
        }
        found.sort_by(|a, b| b.0.total_cmp(&a.0));
        found.dedup_by(|a, b| a.1[0].placement == b.1[0].placement);
        Found {
            paths: found,
            trials: done,
        }
    }

    fn rtdp(
        &mut self,
        bin: &Bin,
        queue: &[Parcel],
        trials: u32,
        deadline: Option<Instant>,
    ) -> Found {
        // Tree of states: each node keeps its bin, its children's placements, the shaped reward
        // of each, and a value estimate h per child (initialised from the parent's V).
        struct N {
            bin: Bin,
            depth: usize,
            kids: Vec<(Placement, f64, Option<usize>, f64)>, // placement, r', child, h(child)
            terminal: bool,
        }
        let mut tree: Vec<N> = vec![N {
            bin: bin.clone(),
            depth: 0,
            kids: Vec::new(),
            terminal: false,
        }];
        let expand = |tree: &mut Vec<N>, i: usize, this: &Self| {
            let depth = tree[i].depth;
            if depth == queue.len() {
                tree[i].terminal = true;
                return;
            }
            let cands = tree[i].bin.candidates(&queue[depth], &this.cfg);
            if cands.is_empty() {
                tree[i].terminal = true;
                return;
            }
            let v = this.model.value(&tree[i].bin) as f64;
            let kids = cands
                .placements
                .iter()
                .map(|p| (*p, this.shaped(&tree[i].bin, p), None, v))
                .collect();
            tree[i].kids = kids;
        };
        expand(&mut tree, 0, self);
        if tree[0].terminal {
            return Found {
                paths: Vec::new(),
                trials: 0,
            };
        }
        let mut done = 0;
        while done < trials {
            if done.is_multiple_of(4) && out_of_time(deadline) {
                break;
            }
            done += 1;
            let mut i = 0;
            let mut path: Vec<(usize, usize)> = Vec::new();
            while !tree[i].terminal {
                let kids = &tree[i].kids;
                let k = if self.rng.gen_bool(RTDP_EPSILON) {
                    self.rng.gen_range(0..kids.len())
                } else {
                    let mut best = 0;
                    for (j, c) in kids.iter().enumerate() {
                        if c.1 + c.3 > kids[best].1 + kids[best].3 {
                            best = j;
                        }
                    }
                    best
                };
                path.push((i, k));
                let child = match tree[i].kids[k].2 {
                    Some(c) => c,
                    None => {
                        let mut b = tree[i].bin.clone();
                        b.place(&queue[tree[i].depth], &tree[i].kids[k].0);
                        let depth = tree[i].depth + 1;
                        tree.push(N {
                            bin: b,
                            depth,
                            kids: Vec::new(),
                            terminal: false,
                        });
                        let c = tree.len() - 1;
                        tree[i].kids[k].2 = Some(c);
                        expand(&mut tree, c, self);
                        if tree[c].terminal {
                            // At the end of the queue the critic values the state; a full bin is 0.
                            tree[i].kids[k].3 = if depth == queue.len() {
                                self.model.value(&tree[c].bin) as f64
                            } else {
                                0.0
                            };
                        }
                        c
                    }
                };
                i = child;
            }
            // Bellman backups along the path, deepest first.
            for &(n, k) in path.iter().rev() {
                if let Some(c) = tree[n].kids[k].2
                    && !tree[c].terminal
                {
                    let h = tree[c]
                        .kids
                        .iter()
                        .map(|x| x.1 + x.3)
                        .fold(f64::NEG_INFINITY, f64::max);
                    tree[n].kids[k].3 = h;
                }
            }
        }
        let mut paths: Vec<(f64, Vec<Action>)> = tree[0]
            .kids
            .iter()
            .map(|(p, r, c, h)| {
                let mut actions = vec![Action {
                    parcel: queue[0].seq,
                    placement: *p,
                }];
                let mut cur = *c;
                while let Some(ci) = cur {
                    let n = &tree[ci];
                    if n.terminal || n.kids.is_empty() {
                        break;
                    }
                    let best = n
                        .kids
                        .iter()
                        .enumerate()
                        .max_by(|a, b| {
                            (a.1.1 + a.1.3)
                                .total_cmp(&(b.1.1 + b.1.3))
                                .then(b.0.cmp(&a.0))
                        })
                        .map(|x| x.0)
                        .unwrap_or(0);
                    actions.push(Action {
                        parcel: queue[n.depth].seq,
                        placement: n.kids[best].0,
                    });
                    cur = n.kids[best].2;
                }
                (r + h, actions)
            })
            .collect();
        paths.sort_by(|a, b| b.0.total_cmp(&a.0));
        Found {
            paths,
            trials: done,
        }
    }

    /// BPP-k: try every order of the visible parcels, placing each with the policy on the bin as
    /// it would be with the parcels that arrived before it (an earlier parcel may not use space
    /// that only a later one's placement creates, nor collide with it); the best order's
    /// placement of the first parcel is executed.
    fn reorder(&self, bin: &Bin, queue: &[Parcel], deadline: Option<Instant>) -> Found {
        let k = queue.len();
        let mut perms: Vec<Vec<usize>> = Vec::new();
        permutations(&mut (0..k).collect(), 0, &mut perms);
        let mut found: Vec<(f64, Vec<Action>)> = Vec::new();
        let mut tried = 0;
        for perm in perms {
            if tried > 0 && out_of_time(deadline) {
                break;
            }
            tried += 1;
            // Virtual boxes placed so far, by arrival index.
            let mut placed: Vec<(usize, PlacedBox, Placement)> = Vec::new();
            let mut g = 0.0;
            let mut ok = true;
            for &i in &perm {
                // The bin as it would be with the real boxes and the virtual ones that arrived
                // before parcel i.
                let ordered: Vec<(usize, Placement)> = placed
                    .iter()
                    .filter(|x| x.0 < i)
                    .map(|x| (x.0, x.2))
                    .collect();
                let Some(earlier) = self.replay(bin, queue, ordered) else {
                    ok = false;
                    break;
                };
                let later: Vec<PlacedBox> =
                    placed.iter().filter(|x| x.0 > i).map(|x| x.1).collect();
                let cands = earlier.candidates(&queue[i], &self.cfg);
                let free: Vec<Placement> = cands
                    .placements
                    .into_iter()
                    .filter(|p| later.iter().all(|b| !overlaps(p, b)))
                    .collect();
                if free.is_empty() {
                    ok = false;
                    break;
                }
                let probs = self.model.policy(&earlier, &free, &queue[i..]);
                let best = argmax(&probs);
                let p = free[best];
                g += self.shaped(&earlier, &p);
                placed.push((
                    i,
                    PlacedBox {
                        parcel: queue[i].seq,
                        x: p.x,
                        y: p.y,
                        z: p.z,
                        dx: p.dx,
                        dy: p.dy,
                        dz: p.dz,
                    },
                    p,
                ));
            }
            let Some(first) = placed.iter().find(|x| x.0 == 0).map(|x| x.2) else {
                continue;
            };
            if ok {
                match self.replay(bin, queue, placed.iter().map(|x| (x.0, x.2)).collect()) {
                    Some(full) => g += self.model.value(&full) as f64,
                    // The order cannot happen on the real conveyor.
                    None => continue,
                }
            }
            let mut actions = vec![Action {
                parcel: queue[0].seq,
                placement: first,
            }];
            actions.extend(placed.iter().filter(|x| x.0 != 0).map(|x| Action {
                parcel: queue[x.0].seq,
                placement: x.2,
            }));
            found.push((g, actions));
        }
        found.sort_by(|a, b| b.0.total_cmp(&a.0));
        Found {
            paths: found,
            trials: tried,
        }
    }
}

impl LookaheadPlanner {
    /// The bin after placing `moves` in arrival order, if every placement is still exactly valid
    /// there (an order whose placements change when replayed in arrival order is not admissible).
    fn replay(
        &self,
        bin: &Bin,
        queue: &[Parcel],
        mut moves: Vec<(usize, Placement)>,
    ) -> Option<Bin> {
        moves.sort_by_key(|m| m.0);
        let mut b = bin.clone();
        for (j, p) in moves {
            let again = b
                .check(&queue[j], p.x, p.y, p.orientation, &self.cfg)
                .ok()?;
            if (again.x, again.y, again.z) != (p.x, p.y, p.z) {
                return None;
            }
            b.place(&queue[j], &again);
        }
        Some(b)
    }
}

fn overlaps(p: &Placement, b: &PlacedBox) -> bool {
    p.x < b.x + b.dx
        && b.x < p.x + p.dx
        && p.y < b.y + b.dy
        && b.y < p.y + p.dy
        && p.z < b.z + b.dz
        && b.z < p.z + p.dz
}

fn permutations(items: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
    if k == items.len() {
        out.push(items.clone());
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        permutations(items, k + 1, out);
        items.swap(k, i);
    }
}

impl Planner for LookaheadPlanner {
    fn name(&self) -> &str {
        match self.kind {
            SearchKind::Bfs => "bfs",
            SearchKind::RandomWalk => "random-walk",
            SearchKind::Rtdp => "rtdp",
            SearchKind::Reorder => "policy-reorder",
        }
    }

    fn decide(&mut self, bin: &Bin, queue: &[Parcel], budget: &Budget) -> Decision {
        let start = Instant::now();
        if queue.is_empty() || bin.candidates(&queue[0], &self.cfg).is_empty() {
            return Decision::none(start.elapsed());
        }
        let deadline = budget.deadline(start);
        let trials = budget.trials_or(self.default_trials);
        let found = match self.kind {
            SearchKind::Bfs => self.bfs(bin, queue, deadline),
            SearchKind::RandomWalk => self.random_walks(bin, queue, trials, deadline),
            SearchKind::Rtdp => self.rtdp(bin, queue, trials, deadline),
            SearchKind::Reorder => self.reorder(bin, queue, deadline),
        };
        let mut seen: Vec<Placement> = Vec::new();
        let trajectories: Vec<Trajectory> = found
            .paths
            .iter()
            .filter(|(_, a)| {
                let first = a[0].placement;
                let new = !seen.contains(&first);
                seen.push(first);
                new
            })
            .take(5)
            .map(|(v, a)| Trajectory {
                actions: a.clone(),
                visits: 1,
                q: *v,
                prior: 0.0,
            })
            .collect();
        match trajectories.first() {
            Some(t) => Decision {
                placement: Some(t.actions[0].placement),
                explanation: Explanation {
                    trials: found.trials,
                    chosen: Some(0),
                    trajectories,
                    ..Default::default()
                },
                elapsed: start.elapsed(),
            },
            None => {
                // Nothing searched in time: the policy's move.
                let cands = bin.candidates(&queue[0], &self.cfg);
                let probs = self.model.policy(bin, &cands.placements, queue);
                let p = cands.placements[argmax(&probs)];
                Decision {
                    placement: Some(p),
                    explanation: Explanation {
                        trajectories: vec![Trajectory {
                            actions: vec![Action {
                                parcel: queue[0].seq,
                                placement: p,
                            }],
                            visits: 0,
                            q: 0.0,
                            prior: 0.0,
                        }],
                        chosen: Some(0),
                        fell_back: true,
                        ..Default::default()
                    },
                    elapsed: start.elapsed(),
                }
            }
        }
    }
}
