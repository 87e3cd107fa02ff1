//! Every planner by name: the one table that building, the CLI's value lists and help, the
//! unknown-name error, a line's PROD/MPC pairing and the console's labels all derive from.

use std::fmt;
use std::str::FromStr;

use crate::policy::{BackboneKind, HeuristicKind};

/// A planner, as named on the command line and in logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlannerKind {
    Heuristic(HeuristicKind),
    /// The learned production policy (PCT-style, or whatever backbone `--model` holds).
    Policy,
    /// The policy trained to see the queued parcels.
    PolicyLookahead,
    /// Zhao et al. 2021's BPP-k: the best virtual order of the visible parcels.
    PolicyReorder,
    /// GOPT's packing transformer as the production policy.
    Gopt,
    /// MPC-3D-BP.
    Mpc,
    /// MPC-3D-BP without the wasted-space penalty (λ = 0).
    MpcNoWsp,
    /// MPC-3D-BP with the raw prior (α = 1).
    MpcNoSapuct,
    /// AlphaZero-style PUCT: raw prior, plain volume reward.
    Mcts,
    /// MPC-3D-BP with GOPT's prior and critic.
    MpcGopt,
    /// Every root-to-leaf path of the lookahead tree.
    Bfs,
    /// Uniformly random root-to-leaf walks.
    RandomWalk,
    /// ε-greedy real-time dynamic programming.
    Rtdp,
}

impl PlannerKind {
    pub const ALL: [PlannerKind; 20] = [
        PlannerKind::Heuristic(HeuristicKind::Lsah),
        PlannerKind::Heuristic(HeuristicKind::OnlineBph),
        PlannerKind::Heuristic(HeuristicKind::Macs),
        PlannerKind::Heuristic(HeuristicKind::Dbl),
        PlannerKind::Heuristic(HeuristicKind::Hm),
        PlannerKind::Heuristic(HeuristicKind::BrRule),
        PlannerKind::Heuristic(HeuristicKind::Random),
        PlannerKind::Heuristic(HeuristicKind::FirstFit),
        PlannerKind::Policy,
        PlannerKind::PolicyLookahead,
        PlannerKind::PolicyReorder,
        PlannerKind::Gopt,
        PlannerKind::Mpc,
        PlannerKind::MpcNoWsp,
        PlannerKind::MpcNoSapuct,
        PlannerKind::Mcts,
        PlannerKind::MpcGopt,
        PlannerKind::Bfs,
        PlannerKind::RandomWalk,
        PlannerKind::Rtdp,
    ];

    /// Every planner once, in the order help lists them.
    pub fn all() -> impl Iterator<Item = PlannerKind> {
        Self::ALL.into_iter()
    }

    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::Heuristic(h) => h.name(),
            PlannerKind::Policy => "policy",
            PlannerKind::PolicyLookahead => "policy-lookahead",
            PlannerKind::PolicyReorder => "policy-reorder",
            PlannerKind::Gopt => "gopt",
            PlannerKind::Mpc => "mpc",
            PlannerKind::MpcNoWsp => "mpc-no-wsp",
            PlannerKind::MpcNoSapuct => "mpc-no-sapuct",
            PlannerKind::Mcts => "mcts",
            PlannerKind::MpcGopt => "mpc-gopt",
            PlannerKind::Bfs => "bfs",
            PlannerKind::RandomWalk => "random-walk",
            PlannerKind::Rtdp => "rtdp",
        }
    }

    /// One line for `--help`.
    pub fn about(self) -> &'static str {
        match self {
            PlannerKind::Heuristic(HeuristicKind::Lsah) => "heuristic: least surface area",
            PlannerKind::Heuristic(HeuristicKind::OnlineBph) => "heuristic: OnlineBPH",
            PlannerKind::Heuristic(HeuristicKind::Macs) => {
                "heuristic: maximum accessible corner space"
            }
            PlannerKind::Heuristic(HeuristicKind::Dbl) => "heuristic: deepest-bottom-left",
            PlannerKind::Heuristic(HeuristicKind::Hm) => "heuristic: height-map minimisation",
            PlannerKind::Heuristic(HeuristicKind::BrRule) => {
                "heuristic: Bischoff–Ratcliff-style rule"
            }
            PlannerKind::Heuristic(HeuristicKind::Random) => "a uniformly random valid placement",
            PlannerKind::Heuristic(HeuristicKind::FirstFit) => {
                "the first valid placement by (z, y, x)"
            }
            PlannerKind::Policy => "the learned production policy (--model)",
            PlannerKind::PolicyLookahead => "the policy that sees the queue (--lookahead-model)",
            PlannerKind::PolicyReorder => {
                "BPP-k: the best virtual order of the queue, by the policy"
            }
            PlannerKind::Gopt => "GOPT's packing transformer as the policy (--gopt-model)",
            PlannerKind::Mpc => {
                "MPC-3D-BP: MCTS with the Shift-Aware prior and wasted-space penalty"
            }
            PlannerKind::MpcNoWsp => "MPC-3D-BP without the wasted-space penalty",
            PlannerKind::MpcNoSapuct => "MPC-3D-BP with the raw policy prior",
            PlannerKind::Mcts => "AlphaZero-style PUCT, plain volume reward",
            PlannerKind::MpcGopt => "MPC-3D-BP with GOPT's prior and critic (--gopt-model)",
            PlannerKind::Bfs => "every root-to-leaf path of the lookahead tree (exhaustive)",
            PlannerKind::RandomWalk => "uniformly random root-to-leaf walks",
            PlannerKind::Rtdp => "ε-greedy real-time dynamic programming",
        }
    }

    /// Whether it searches the lookahead queue: a line runs it as its MPC mode.
    pub fn is_search(self) -> bool {
        matches!(
            self,
            PlannerKind::Mpc
                | PlannerKind::MpcNoWsp
                | PlannerKind::MpcNoSapuct
                | PlannerKind::Mcts
                | PlannerKind::MpcGopt
                | PlannerKind::Bfs
                | PlannerKind::RandomWalk
                | PlannerKind::Rtdp
        )
    }

    /// The learned model it needs, by backbone: the `--model` one (`Pct`) or the GOPT one.
    pub fn needs_model(self) -> Option<BackboneKind> {
        match self {
            PlannerKind::Heuristic(_) => None,
            PlannerKind::Gopt | PlannerKind::MpcGopt => Some(BackboneKind::Gopt),
            _ => Some(BackboneKind::Pct),
        }
    }

    /// The planner of a line's other mode: a search's production policy, or the search over a
    /// production planner.
    pub fn partner(self) -> PlannerKind {
        match self {
            PlannerKind::MpcGopt => PlannerKind::Gopt,
            PlannerKind::Gopt => PlannerKind::MpcGopt,
            k if k.is_search() => PlannerKind::Policy,
            _ => PlannerKind::Mpc,
        }
    }

    /// Every name, comma-separated (for errors).
    pub fn names() -> String {
        Self::all().map(|k| k.name()).collect::<Vec<_>>().join(", ")
    }
}

impl fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PlannerKind {
    type Err = super::PlannerError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::all()
            .find(|k| k.name() == s)
            .ok_or_else(|| super::PlannerError::Unknown(s.to_string()))
    }
}

impl clap::ValueEnum for PlannerKind {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()).help(self.about()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_planner_has_one_name_that_parses_back() {
        let names: Vec<&str> = PlannerKind::all().map(|k| k.name()).collect();
        assert_eq!(names.len(), 20);
        let mut sorted = names.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len(), "names are unique");
        for k in PlannerKind::all() {
            assert_eq!(k.name().parse::<PlannerKind>().unwrap(), k);
        }
        let err = "nope".parse::<PlannerKind>().unwrap_err().to_string();
        for n in &names {
            assert!(err.contains(n), "the error names `{n}`: {err}");
        }
    }

    #[test]
    fn searches_pair_with_their_own_policy() {
        assert_eq!(PlannerKind::MpcGopt.partner(), PlannerKind::Gopt);
        assert_eq!(PlannerKind::Rtdp.partner(), PlannerKind::Policy);
        assert_eq!(PlannerKind::Policy.partner(), PlannerKind::Mpc);
        assert!(PlannerKind::Bfs.is_search() && !PlannerKind::PolicyReorder.is_search());
    }
}
