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

mod bfs;
mod random_walk;
mod reorder;
mod rtdp;

impl LookaheadPlanner {
    pub fn lambda(&self) -> f64 {
        self.lambda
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
