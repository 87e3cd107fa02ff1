//! Scorers of placements: the heuristics of the literature, and (later) the learned policy
//! P(a|s) and critic V(s). Nothing here knows about `Planner`; the `planner` module turns any of
//! these into one.

pub mod heuristics;
pub mod net;

pub use heuristics::{Heuristic, HeuristicKind, Scored};
