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
