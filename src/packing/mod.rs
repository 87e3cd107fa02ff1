//! The packing engine: one cage (bin) on an integer grid, the placements a parcel can take in it,
//! and the rules that make a placement valid.
//!
//! * [`Bin`] holds the height map, the placed boxes and the empty maximal spaces (EMS).
//! * [`Bin::candidates`] lists the feasible placements of one parcel (EMS corners × orientations).
//! * [`Bin::place`] applies one and returns its rewards (volume ratio and wasted-space penalty).
//! * [`verify`] re-checks a packed bin from the list of boxes alone, independently of the height map.
//!
//! This module knows nothing about policies, time or I/O.

mod bin;
mod config;
mod ems;
mod envelope;
pub mod geometry;
mod placement;
mod positions;
mod stability;
mod verify;

pub use bin::{Bin, CandidateSet, Infeasible, PlacedBox, Placement, Rewards};
pub use config::{
    BinSpec, ConfigError, Gripper, OrientationSet, PackConfig, Setting, StabilityRule,
};
pub use ems::Ems;
pub use positions::{EmsPlacement, Position};
pub use verify::{VerifyReport, Violation, verify};

/// A copy of `v` with room for a few more: the lists of a bin grow with each placement, and a
/// search clones a bin to place one more box in it, so a copy exactly as long as the original
/// would be reallocated at its first push (an eighth more, at least 8).
fn roomy<T: Clone>(v: &[T]) -> Vec<T> {
    let mut out = Vec::with_capacity(v.len() + (v.len() / 8).max(8));
    out.extend_from_slice(v);
    out
}
