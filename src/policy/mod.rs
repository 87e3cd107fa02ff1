//! Scorers of placements: the heuristics of the literature, and the learned policy P(a|s) and
//! critic V(s) in two backbones (`net`: the PCT-style graph-attention network; `gopt`: GOPT's
//! packing transformer, from the shared layers of `blocks`, whose products `gemm` computes), behind one [`Backbone`] trait that
//! training (`train`, behaviour cloning then PPO) is written over. Model files (`model`) name
//! their backbone. Nothing here knows about `Planner`; the `planner` module turns any of these
//! into one.

pub mod backbone;
pub mod blocks;
pub mod expf;
pub mod features;
pub mod gemm;
pub mod gopt;
pub mod heuristics;
pub mod model;
pub mod net;
pub mod train;

pub use backbone::{Backbone, BackboneKind, Network, NetworkConfig, StateEval, StateQuery};
pub use heuristics::{Heuristic, HeuristicKind, Scored};
pub use model::{
    DEFAULT_SET, Loaded, MAX_TRIALS, Model, ModelError, ModelSlot, NoModel, Provenance, SET_FORMAT,
};

/// Index of the first largest value (0 for an empty slice).
pub fn argmax<T: PartialOrd + Copy>(v: &[T]) -> usize {
    argmax_of(v.iter().copied())
}

/// Index of the first largest of `items` (0 when there are none), for values not in a slice.
pub fn argmax_of<T: PartialOrd>(items: impl IntoIterator<Item = T>) -> usize {
    let mut best: Option<(usize, T)> = None;
    for (i, x) in items.into_iter().enumerate() {
        if best.as_ref().is_none_or(|(_, b)| x > *b) {
            best = Some((i, x));
        }
    }
    best.map_or(0, |(i, _)| i)
}
