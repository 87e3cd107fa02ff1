//! A line's two modes (the production policy and the MPC planner) and the planners of each.

use serde::{Deserialize, Serialize};

use crate::planner::Planner;

/// Which planner a line runs: the production policy or the MPC planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum Mode {
    /// The production policy.
    #[serde(rename = "PROD")]
    Prod,
    /// The MPC planner.
    #[serde(rename = "MPC")]
    Mpc,
}

impl Mode {
    pub fn label(self) -> &'static str {
        match self {
            Mode::Prod => "PROD",
            Mode::Mpc => "MPC",
        }
    }
    pub fn other(self) -> Mode {
        match self {
            Mode::Prod => Mode::Mpc,
            Mode::Mpc => Mode::Prod,
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// A line's starting mode, its PROD planner and its MPC planner.
pub type LinePlanners = (Mode, Box<dyn Planner>, Box<dyn Planner>);

/// The two planners of a line whose active planner is `name`, and the mode it starts in: a
/// search runs as MPC with its own policy as PROD (`mpc-gopt` with `gopt`, the others with
/// `policy`); anything else runs as PROD with its search as MPC (`gopt` with `mpc-gopt`, the
/// others with `mpc`), or `first-fit` where the other one cannot be built, e.g. without a model.
pub fn planners(
    name: &str,
    ctx: &crate::planner::PlannerContext,
) -> Result<LinePlanners, crate::planner::PlannerError> {
    use crate::planner::{PlannerKind, build_kind};
    use crate::policy::HeuristicKind;
    let kind: PlannerKind = name.parse()?;
    let active = build_kind(kind, ctx)?;
    let other = build_kind(kind.partner(), ctx).unwrap_or_else(|_| {
        build_kind(PlannerKind::Heuristic(HeuristicKind::FirstFit), ctx)
            .expect("heuristics always build")
    });
    Ok(if kind.is_search() {
        (Mode::Mpc, other, active)
    } else {
        (Mode::Prod, active, other)
    })
}
