//! Planners: what decides where a parcel goes. A line, `eval` and the console call them through
//! the [`Planner`] trait; a line switches mode by swapping one boxed planner.

mod greedy;
mod kind;
mod learned;
pub mod lookahead;
pub mod mcts;
pub mod teacher;

use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

pub use greedy::Greedy;
pub use kind::PlannerKind;
pub use learned::PolicyPlanner;
pub use lookahead::{LookaheadPlanner, SearchKind};
pub use mcts::{
    AlphaMode, Choose, Fpu, LeafValue, MctsPlanner, PlanEnd, PlanEndFields, PlanEndOptions, QNorm,
    SearchOptions,
};

use crate::packing::{Bin, PackConfig, Placement};
use crate::parcel::{Dims, Parcel};
use crate::policy::{BackboneKind, Heuristic, Model, ModelSlot, NoModel};

/// How much a decision may spend: a number of search trials, a wall-time budget, or both
/// (whichever runs out first). Greedy planners ignore it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Budget {
    pub trials: Option<u32>,
    pub time: Option<Duration>,
    /// A hard stop from outside (a plan's deadline). Unlike `time` it does not change how many
    /// trials are asked for; a search it cuts off before a quarter of them gives the policy's
    /// move.
    pub cap: Option<Duration>,
}

impl Budget {
    /// The trials a search runs: those asked for; unbounded under a time budget alone;
    /// `default` when the budget says neither.
    pub fn trials_or(&self, default: u32) -> u32 {
        self.trials_run(default).unwrap_or(u32::MAX)
    }

    /// The trials a search runs as a count: those asked for, `default` when the budget says
    /// neither trials nor time, and `None` under a time alone (until the time is up). What the
    /// search runs ([`Budget::trials_or`]) and what a log records are both this.
    pub fn trials_run(&self, default: u32) -> Option<u32> {
        match (self.trials, self.time) {
            (Some(t), _) => Some(t),
            (None, Some(_)) => None,
            (None, None) => Some(default),
        }
    }

    /// When a decision started at `start` must stop: the earlier of its time budget and its cap.
    pub fn deadline(&self, start: Instant) -> Option<Instant> {
        let limit = match (self.time, self.cap) {
            (Some(t), Some(c)) => Some(t.min(c)),
            (t, c) => t.or(c),
        };
        limit.map(|l| start + l)
    }

    /// This budget, stopped at `cap` at the latest.
    pub fn capped(self, cap: Duration) -> Budget {
        Budget {
            cap: Some(self.cap.map_or(cap, |c| c.min(cap))),
            ..self
        }
    }

    /// Whether it was the cap, not the budget's own time, that can end a search early.
    pub fn cap_binds(&self) -> bool {
        self.cap.is_some_and(|c| self.time.is_none_or(|t| c < t))
    }
}

/// One action of a trajectory: which parcel goes where.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Action {
    /// The parcel's seq.
    pub parcel: u32,
    pub placement: Placement,
}

/// A root-to-leaf path the planner considered (a single action for greedy planners).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Trajectory {
    pub actions: Vec<Action>,
    pub visits: u32,
    /// Mean backed-up value (for greedy planners: the rule's score).
    pub q: f64,
    /// Prior of the first action (for greedy planners: its probability or normalised rank).
    pub prior: f64,
}

/// Why a decision came out as it did; the console shows it and the recorder logs it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Explanation {
    /// Familiarity α of the window starting at each queued parcel (empty when unused).
    #[schemars(inner(range(min = 0.0, max = 1.0)))]
    pub alpha: Vec<f64>,
    /// The best trajectories, best first.
    pub trajectories: Vec<Trajectory>,
    /// Index into `trajectories` of the executed one (left out of the JSON when none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chosen: Option<usize>,
    pub trials: u32,
    /// The search tree was carried over from the previous decision.
    pub reused: bool,
    /// Search had nothing in time and the policy's move was taken instead.
    pub fell_back: bool,
    /// Plan ends the search valued anew for this decision: new ends of the queue (or full
    /// bins) its trials reached and valued, not re-visits of ones valued before. What informs
    /// the choice; a trial that re-visits a valued end only counts (0 for greedy planners).
    #[serde(default)]
    pub plan_ends: u32,
    /// The time the decision was given, in ms: its deadline less the reserve, or its time
    /// budget (left out of the JSON when it ran on trials alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0.0))]
    pub budget_ms: Option<f64>,
}

/// A planner's answer for the first parcel of the queue.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Decision {
    /// `None` when the parcel has no valid placement: the bin is done (left out of the JSON).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<Placement>,
    pub explanation: Explanation,
    /// Time the planner spent, in ms.
    #[serde(serialize_with = "ser_ms", deserialize_with = "de_ms")]
    #[schemars(with = "f64", range(min = 0.0))]
    pub elapsed: Duration,
}

impl Decision {
    /// No placement: the parcel has no valid action, the bin is done.
    pub fn none(elapsed: Duration) -> Self {
        Decision {
            placement: None,
            explanation: Explanation::default(),
            elapsed,
        }
    }
}

fn de_ms<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Duration, D::Error> {
    let ms = <f64 as Deserialize>::deserialize(d)?;
    Ok(Duration::from_secs_f64((ms / 1e3).max(0.0)))
}

fn ser_ms<S: serde::Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(d.as_secs_f64() * 1e3)
}

/// Decides where the first parcel of the lookahead queue goes.
pub trait Planner: Send {
    fn name(&self) -> &str;
    /// `queue[0]` is the parcel to place; the rest is what the scanner has seen behind it.
    fn decide(&mut self, bin: &Bin, queue: &[Parcel], budget: &Budget) -> Decision;
    /// A new, empty bin starts: forget anything tied to the old one.
    fn new_bin(&mut self) {}
}

/// What building a planner may need.
#[derive(Clone, Debug)]
pub struct PlannerContext {
    pub cfg: PackConfig,
    pub seed: u64,
    /// Sizes of the item types known from training data, most frequent first.
    pub known_items: Vec<Dims>,
    /// The learned policy and critic (`policy`, and the prior and critic of the searches);
    /// `Err` says why there is none.
    pub model: ModelSlot,
    /// The policy that also sees the queued parcels (`policy-lookahead`), when one was given.
    pub lookahead_model: Option<Arc<Model>>,
    /// GOPT's network (`gopt`, `mpc-gopt`); `Err` says why there is none.
    pub gopt_model: ModelSlot,
    /// Settings of the searches (`mpc` and its variants).
    pub search: SearchOptions,
    /// Models whose critics value the searches' plan ends in place of the prior's
    /// (`--critic`, [`mcts`]'s `critics`); empty: the prior's own.
    pub critics: Vec<Arc<Model>>,
    /// Lookahead queue length N the searches see (for `bfs`'s size check).
    pub lookahead: usize,
}

impl PlannerContext {
    /// The model planner `planner` runs on: GOPT's for `Some(Gopt)`, else the policy's; or why
    /// it cannot have it (none at hand, or one of another backbone).
    pub fn model_for(
        &self,
        planner: &str,
        backbone: Option<BackboneKind>,
    ) -> Result<Arc<Model>, PlannerError> {
        let gopt = backbone == Some(BackboneKind::Gopt);
        let slot = if gopt { &self.gopt_model } else { &self.model };
        let m = slot.clone().map_err(|why| PlannerError::NoModel {
            planner: planner.to_string(),
            why,
        })?;
        if gopt && m.net.kind() != BackboneKind::Gopt {
            return Err(PlannerError::WrongBackbone {
                planner: planner.to_string(),
                backbone: BackboneKind::Gopt,
                got: m.net.kind(),
                model: "--gopt-model".to_string(),
            });
        }
        Ok(m)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    #[error("unknown planner `{0}`; known: {known}", known = PlannerKind::names())]
    Unknown(String),
    #[error(
        "`policy-lookahead` needs a model trained with queued parcels (`packline train --lookahead N`); pass it with --lookahead-model FILE"
    )]
    NoLookaheadModel,
    #[error("`{planner}` needs the learned policy, and has none")]
    NoModel {
        planner: String,
        #[source]
        why: Arc<NoModel>,
    },
    #[error("`{planner}` needs a {backbone} model, and {model} is a {got} model")]
    WrongBackbone {
        planner: String,
        backbone: BackboneKind,
        got: BackboneKind,
        model: String,
    },
    #[error(
        "`bfs` would build up to {states} states per decision (candidate cap {cap} ^ lookahead {lookahead}), over its limit of {limit}; lower --candidate-cap or --lookahead, or raise --bfs-max-states"
    )]
    BfsTooLarge {
        states: String,
        cap: usize,
        lookahead: usize,
        limit: u64,
    },
}

/// The names [`build`] accepts.
pub fn names() -> Vec<&'static str> {
    PlannerKind::all().map(|k| k.name()).collect()
}

/// Builds a planner by name.
pub fn build(name: &str, ctx: &PlannerContext) -> Result<Box<dyn Planner>, PlannerError> {
    build_kind(name.parse()?, ctx)
}

/// Builds a planner.
pub fn build_kind(
    kind: PlannerKind,
    ctx: &PlannerContext,
) -> Result<Box<dyn Planner>, PlannerError> {
    let name = kind.name();
    let model = || ctx.model_for(name, kind.needs_model());
    let search = |opts: SearchOptions| -> Result<Box<dyn Planner>, PlannerError> {
        Ok(Box::new(
            MctsPlanner::new(name, model()?, ctx.cfg, opts).with_critics(ctx.critics.clone()),
        ))
    };
    let s = ctx.search;
    let alternative = |k: SearchKind| -> Result<Box<dyn Planner>, PlannerError> {
        Ok(Box::new(lookahead::alternative(k, ctx)?))
    };
    match kind {
        PlannerKind::Heuristic(h) => Ok(Box::new(Greedy::new(
            Heuristic::new(h, ctx.seed, ctx.known_items.clone()),
            ctx.cfg,
        ))),
        PlannerKind::Policy | PlannerKind::Gopt => {
            Ok(Box::new(PolicyPlanner::new(name, model()?, ctx.cfg)))
        }
        PlannerKind::PolicyLookahead => {
            let m = ctx
                .lookahead_model
                .clone()
                .ok_or(PlannerError::NoLookaheadModel)?;
            Ok(Box::new(PolicyPlanner::new(name, m, ctx.cfg)))
        }
        PlannerKind::Mpc | PlannerKind::MpcGopt => search(s),
        PlannerKind::MpcNoWsp => search(SearchOptions { lambda: 0.0, ..s }),
        PlannerKind::MpcNoSapuct => search(SearchOptions {
            alpha: AlphaMode::Off,
            ..s
        }),
        // AlphaZero-style PUCT: the raw prior, the plain volume reward, the critic at the leaf.
        PlannerKind::Mcts => search(SearchOptions {
            alpha: AlphaMode::Off,
            lambda: 0.0,
            leaf: LeafValue::Critic,
            ..s
        }),
        PlannerKind::Bfs => {
            let n = ctx.lookahead.max(1);
            let cap = ctx.cfg.candidate_cap;
            let states: f64 = (1..=n).map(|k| (cap as f64).powi(k as i32)).sum();
            if states > s.bfs_max_states as f64 {
                return Err(PlannerError::BfsTooLarge {
                    states: format!("{states:.3e}"),
                    cap,
                    lookahead: n,
                    limit: s.bfs_max_states,
                });
            }
            alternative(SearchKind::Bfs)
        }
        PlannerKind::RandomWalk => alternative(SearchKind::RandomWalk),
        PlannerKind::Rtdp => alternative(SearchKind::Rtdp),
        PlannerKind::PolicyReorder => alternative(SearchKind::Reorder),
    }
}

#[cfg(test)]
mod budget_tests {
    use super::*;

    #[test]
    fn a_cap_stops_a_search_without_changing_its_trials() {
        let ms = Duration::from_millis;
        let start = Instant::now();
        let trials = Budget {
            trials: Some(100),
            ..Budget::default()
        };
        let capped = trials.capped(ms(30));
        assert_eq!(capped.trials_or(7), 100);
        assert_eq!(capped.deadline(start), Some(start + ms(30)));
        assert!(capped.cap_binds());
        // The planner's default trials stay the default under a cap.
        assert_eq!(Budget::default().capped(ms(30)).trials_or(7), 7);
        assert_eq!(Budget::default().trials_or(7), 7);
        // A time budget alone runs as many trials as fit.
        let timed = Budget {
            time: Some(ms(20)),
            ..Budget::default()
        };
        assert_eq!(timed.trials_or(7), u32::MAX);
        assert_eq!(timed.deadline(start), Some(start + ms(20)));
        // The earlier of time and cap ends it; a cap later than the budget's time does not bind.
        assert_eq!(timed.capped(ms(50)).deadline(start), Some(start + ms(20)));
        assert!(!timed.capped(ms(50)).cap_binds());
        assert!(timed.capped(ms(10)).cap_binds());
        assert_eq!(timed.capped(ms(50)).capped(ms(40)).cap, Some(ms(40)));
        assert_eq!(Budget::default().deadline(start), None);
    }
}
