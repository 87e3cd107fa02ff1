//! The other ways to search the lookahead queue, from the paper's ablation (Table 2): `bfs`,
//! `random-walk`, `rtdp`, and Zhao et al. 2021's `policy-reorder` (BPP-k). Every path is valued
//! as MPC values it: `Σ (R_vol − λ·R_p)` along it plus the critic's `V` where it stops at the end
//! of the queue (0 where the bin is done), but with λ = 0 by default (the plain volume reward, as
//! the paper runs them; `--lambda` sets it).

use std::sync::Arc;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::{Action, Budget, Decision, Explanation, Planner, Trajectory};
use crate::packing::{Bin, PackConfig, PlacedBox, Placement};
use crate::parcel::Parcel;
use crate::policy::{Model, StateQuery, argmax};

/// Which search.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchKind {
    /// Every root-to-leaf path (exhaustive).
    Bfs,
    /// Uniformly random root-to-leaf walks; the best path found wins.
    RandomWalk,
    /// ε-greedy real-time dynamic programming over the lookahead tree.
    Rtdp,
    /// Search over virtual placement orders of the visible parcels.
    Reorder,
}

impl SearchKind {
    pub fn name(self) -> &'static str {
        match self {
            SearchKind::Bfs => "bfs",
            SearchKind::RandomWalk => "random-walk",
            SearchKind::Rtdp => "rtdp",
            SearchKind::Reorder => "policy-reorder",
        }
    }
}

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
        r.shaped(self.lambda)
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
    fn bfs(&self, bin: &Bin, queue: &[Parcel], deadline: Option<Instant>) -> Option<Found> {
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

    pub fn lambda(&self) -> f64 {
        self.lambda
    }
}

impl LookaheadPlanner {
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

/// One of the alternative searches for `ctx`, with the alternatives' λ (`alt_lambda`: 0, the
/// plain volume reward, unless set).
pub fn alternative(
    kind: SearchKind,
    ctx: &super::PlannerContext,
) -> Result<LookaheadPlanner, super::PlannerError> {
    let model = ctx.model_for(kind.name(), None)?;
    Ok(LookaheadPlanner::new(
        kind,
        model,
        ctx.cfg,
        ctx.search.alt_lambda,
        ctx.search.default_trials,
        ctx.seed,
    ))
}

impl Planner for LookaheadPlanner {
    fn name(&self) -> &str {
        self.kind.name()
    }

    fn decide(&mut self, bin: &Bin, queue: &[Parcel], budget: &Budget) -> Decision {
        let start = Instant::now();
        if queue.is_empty() || bin.candidates(&queue[0], &self.cfg).is_empty() {
            return Decision::none(start.elapsed());
        }
        let deadline = budget.deadline(start);
        let trials = budget.trials_or(self.default_trials);
        let found = match self.kind {
            // bfs is exhaustive: only a hard cap from outside (a plan's deadline) can stop it,
            // and then it gives the policy's move rather than a partial search.
            SearchKind::Bfs => self
                .bfs(bin, queue, budget.cap.map(|c| start + c))
                .unwrap_or(Found {
                    paths: Vec::new(),
                    trials: 0,
                }),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::ItemTypes;
    use crate::packing::BinSpec;
    use crate::parcel::Dims;
    use crate::planner::{PlannerContext, PlannerError, PlannerKind, SearchOptions, build_kind};
    use crate::policy::Provenance;
    use crate::policy::net::{Net, NetConfig};

    fn cfg() -> PackConfig {
        PackConfig::for_bin(BinSpec { l: 4, w: 4, h: 4 })
    }

    fn model() -> Arc<Model> {
        Arc::new(Model {
            net: Net::new(
                NetConfig {
                    d: 8,
                    hidden: 8,
                    max_boxes: 8,
                    extra_items: 0,
                },
                3,
            )
            .into(),
            bin: [4, 4, 4],
            setting: "virtual".into(),
            stability: "support-polygon".into(),
            item_types: ItemTypes::from_parcels(&[], 1),
            provenance: Provenance::default(),
        })
    }

    /// Every path written out by hand, valued Σ (R_vol − λ·R_p) + V (Σ alone where the bin is
    /// done), the best value.
    fn brute_force(m: &Model, cfg: &PackConfig, bin: &Bin, queue: &[Parcel], lambda: f64) -> f64 {
        let Some((first, rest)) = queue.split_first() else {
            return m.value(bin) as f64;
        };
        let cands = bin.candidates(first, cfg).placements;
        if cands.is_empty() {
            return 0.0;
        }
        cands
            .iter()
            .map(|p| {
                let mut b = bin.clone();
                let r = b.place(first, p);
                r.volume - lambda * r.waste + brute_force(m, cfg, &b, rest, lambda)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    fn ctx(search: SearchOptions) -> PlannerContext {
        PlannerContext {
            cfg: cfg(),
            seed: 1,
            known_items: Vec::new(),
            model: Ok(model()),
            lookahead_model: None,
            gopt_model: Err(Arc::new(crate::policy::NoModel::Load(
                crate::policy::ModelError::Bad {
                    file: "none".into(),
                    message: "not given".into(),
                },
            ))),
            search,
            lookahead: 3,
            critics: Vec::new(),
        }
    }

    #[test]
    fn bfs_finds_the_brute_force_optimum() {
        let queue: Vec<Parcel> = [(2, 2, 1), (1, 3, 2), (2, 1, 3)]
            .iter()
            .enumerate()
            .map(|(i, &(l, w, h))| Parcel::new(i as u32, Dims::new(l, w, h)))
            .collect();
        let m = model();
        let mut bin = Bin::new(cfg().bin);
        let c = bin.candidates(&Parcel::new(9, Dims::new(2, 2, 2)), &cfg());
        bin.place(&Parcel::new(9, Dims::new(2, 2, 2)), &c.placements[0]);
        for lambda in [0.0, 0.5] {
            let want = brute_force(&m, &cfg(), &bin, &queue, lambda);
            let mut p = LookaheadPlanner::new(SearchKind::Bfs, m.clone(), cfg(), lambda, 100, 1);
            let d = p.decide(&bin, &queue, &Budget::default());
            let best = &d.explanation.trajectories[0];
            assert!(
                (best.q - want).abs() < 1e-5,
                "λ {lambda}: bfs {} vs brute force {want}",
                best.q
            );
            assert_eq!(best.actions.len(), 3);
            assert_eq!(d.placement, Some(best.actions[0].placement));
            assert!(!d.explanation.fell_back);
            // States: every placement of every path prefix.
            assert!(d.explanation.trials > 3);
        }
    }

    #[test]
    fn bfs_refuses_a_tree_past_its_limit_and_says_how_to_shrink_it() {
        let small = ctx(SearchOptions {
            bfs_max_states: 10,
            ..Default::default()
        });
        let err = build_kind(PlannerKind::Bfs, &small).err().expect("refused");
        assert!(matches!(err, PlannerError::BfsTooLarge { .. }));
        let msg = err.to_string();
        assert!(
            msg.contains("--candidate-cap") && msg.contains("--lookahead"),
            "{msg}"
        );
        assert!(
            build_kind(PlannerKind::Bfs, &ctx(SearchOptions::default())).is_err()
                == (120f64.powi(3) > 2e6)
        );
    }

    #[test]
    fn the_alternatives_use_the_plain_volume_reward_unless_told() {
        assert_eq!(SearchOptions::default().alt_lambda, 0.0);
        assert_eq!(SearchOptions::default().lambda, 0.5);
        let real = SearchOptions::for_setting(crate::packing::Setting::Realistic);
        assert_eq!((real.lambda, real.alt_lambda), (0.25, 0.0));
        assert_eq!(
            SearchOptions::for_setting(crate::packing::Setting::Virtual),
            SearchOptions::default()
        );
        for kind in [
            SearchKind::Bfs,
            SearchKind::RandomWalk,
            SearchKind::Rtdp,
            SearchKind::Reorder,
        ] {
            let c = ctx(SearchOptions::default());
            assert_eq!(alternative(kind, &c).unwrap().lambda(), 0.0, "{kind:?}");
            let c = ctx(SearchOptions {
                alt_lambda: 0.3,
                ..Default::default()
            });
            assert_eq!(alternative(kind, &c).unwrap().lambda(), 0.3, "{kind:?}");
        }
    }

    #[test]
    fn a_planner_without_its_model_says_why_down_to_the_cause() {
        let mut c = ctx(SearchOptions::default());
        let missing =
            crate::policy::Model::load(std::path::Path::new("/nonexistent/m.json")).unwrap_err();
        c.model = Err(Arc::new(missing.into()));
        for kind in [PlannerKind::Mpc, PlannerKind::Rtdp, PlannerKind::Policy] {
            let err = build_kind(kind, &c).err().expect("refused");
            assert!(matches!(err, PlannerError::NoModel { .. }), "{err:?}");
            let chain = format!("{:#}", anyhow::Error::from(err));
            assert!(
                chain.starts_with(&format!("`{}` needs the learned policy", kind.name())),
                "{chain}"
            );
            assert!(chain.contains(": /nonexistent/m.json: "), "{chain}");
            assert!(chain.contains("No such file"), "{chain}");
        }
        // GOPT's slot is empty in this context: `gopt` names it, `policy` does not need it.
        let err = build_kind(PlannerKind::MpcGopt, &ctx(SearchOptions::default()));
        assert!(
            format!("{:#}", anyhow::Error::from(err.err().unwrap())).contains("none: not given")
        );
    }
}
