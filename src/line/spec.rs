//! One place builds a line. A [`LineSpec`] holds what a line is made of, settled once from a
//! command's flags and its model set (by `cli::args::PlanArgs::spec`): the models and their
//! critics, the budget (trials or time), the search's settings with its plan end, the lookahead,
//! the item types and the sizes `br-rule` knows. `run`, `serve` and the console's demo build their
//! planner contexts ([`LineSpec::context`]), lines ([`LineSpec::line`]) and the configuration
//! their log records ([`LineSpec::log_fields`]) from it alone, so the configuration a log
//! records is, by construction, the one that ran (the test
//! `a_log_records_the_trials_its_line_ran` in `tests/record.rs` holds them to each other).

use std::sync::Arc;

use serde_json::json;

use super::{Line, LineConfig, ParcelSource, timing};
use crate::data::ItemTypes;
use crate::packing::PackConfig;
use crate::parcel::Dims;
use crate::planner::{Budget, PlannerContext, PlannerError, SearchOptions};
use crate::policy::{Model, ModelSlot};

/// The models a line's planners take.
#[derive(Clone, Debug)]
pub struct SpecModels {
    /// The policy and critic (the prior of the searches); `Err` says why there is none.
    pub policy: ModelSlot,
    /// The policy that also sees the queue (`policy-lookahead`).
    pub lookahead: Option<Arc<Model>>,
    /// GOPT's network (`gopt`, `mpc-gopt`).
    pub gopt: ModelSlot,
    /// The critics that value the plans' ends; empty: the prior's own.
    pub critics: Vec<Arc<Model>>,
    /// Where the critics came from, as a log names them.
    pub critic_source: String,
}

/// Everything a line is built from.
#[derive(Clone, Debug)]
pub struct LineSpec {
    pub pack: PackConfig,
    /// The `--planner` name (`mpc`, `policy`, …): the line's mode and its two planners follow
    /// from it ([`super::planners`]).
    pub planner: String,
    pub seed: u64,
    /// Queue length N, the current parcel included (at least 1).
    pub lookahead: usize,
    /// `--trials` / `--budget-ms`.
    pub budget: Budget,
    /// How a controller-driven line chooses its decision time ([`timing`]).
    pub timing: timing::TimePolicy,
    /// A controller gives each decision its time (`serve`): a decision without `--trials`
    /// searches until its deadline, its set's trials a floor. Else the line steps itself under
    /// `budget`.
    pub controller_timed: bool,
    pub search: SearchOptions,
    pub models: SpecModels,
    /// The item-type table the familiarity α reads.
    pub item_types: Arc<ItemTypes>,
    /// The frequent sizes `br-rule` knows.
    pub known_items: Vec<Dims>,
}

impl LineSpec {
    /// The planner context of the line's planners.
    pub fn context(&self) -> PlannerContext {
        self.context_seeded(self.seed)
    }

    /// [`LineSpec::context`] with its random choices seeded by `seed` (`eval` seeds each
    /// window's planners from the window).
    pub fn context_seeded(&self, seed: u64) -> PlannerContext {
        PlannerContext {
            cfg: self.pack,
            seed,
            known_items: self.known_items.clone(),
            model: self.models.policy.clone(),
            lookahead_model: self.models.lookahead.clone(),
            gopt_model: self.models.gopt.clone(),
            critics: self.models.critics.clone(),
            search: self.search,
            lookahead: self.lookahead,
        }
    }

    /// Line `id`'s configuration, named `line ID`.
    pub fn config(&self, id: u32) -> LineConfig {
        LineConfig {
            id,
            name: format!("line {id}"),
            pack: self.pack,
            lookahead: self.lookahead,
            budget: self.budget,
            timing: self.timing,
            alpha_window: self.search.window,
            alpha: self.search.alpha,
        }
    }

    /// Line `id`, fed by `source`, with the planners [`super::planners`] gives for the spec's
    /// planner.
    pub fn line(&self, id: u32, source: Box<dyn ParcelSource>) -> Result<Line, PlannerError> {
        self.line_in(id, source, None)
    }

    /// [`LineSpec::line`], starting in `mode` where given (the console's demo starts half its
    /// lines on each) instead of the planner's own.
    pub fn line_in(
        &self,
        id: u32,
        source: Box<dyn ParcelSource>,
        mode: Option<super::Mode>,
    ) -> Result<Line, PlannerError> {
        let (own, prod, mpc) = super::planners(&self.planner, &self.context())?;
        Ok(Line::new(
            self.config(id),
            source,
            prod,
            mpc,
            mode.unwrap_or(own),
            self.item_types.clone(),
        ))
    }

    /// The trials a search decision runs: a fixed count, or `None` when it searches until its
    /// time is up (its floor is then `search.default_trials`). A line that steps itself runs
    /// what [`Budget::trials_run`] says; a controller-timed one always has a time, so only a
    /// `--trials` count fixes it.
    pub fn trials(&self) -> Option<u32> {
        if self.controller_timed {
            self.budget.trials
        } else {
            self.budget.trials_run(self.search.default_trials)
        }
    }

    /// What a log's configuration records of the line, beside the packing's: the planner,
    /// the lookahead, the trials (or `null`: until the time is up) and their floor, the time
    /// budget, the models' hashes and the plan end's settings.
    pub fn log_fields(&self) -> serde_json::Value {
        let mut v = json!({
            "planner": self.planner,
            "lookahead": self.lookahead,
            "trials": self.trials(),
            "trial_floor": self.search.default_trials,
            "budget_ms": self.budget.time.map(|t| t.as_secs_f64() * 1e3),
            "lambda": self.search.lambda,
            "model_hash": self.models.policy.as_ref().map(|m| m.hash()).unwrap_or_default(),
            "critic": self.models.critic_source,
            "critic_hashes": self.models.critics.iter().map(|m| m.hash()).collect::<Vec<_>>(),
        });
        if let (Some(fields), Ok(serde_json::Value::Object(end))) =
            (v.as_object_mut(), serde_json::to_value(self.search.end))
        {
            fields.extend(end);
        }
        v
    }
}
