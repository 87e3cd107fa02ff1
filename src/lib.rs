//! packline: the planner and terminal operator console for robotic parcel-packing lines.
//!
//! Modules follow the data flow of `DESIGN.md`: `data` reads and generates parcel streams,
//! `packing` is the engine every planner and the verifier stand on.

pub mod console;
pub mod data;
pub mod eval;
pub mod line;
pub mod packing;
pub mod parcel;
pub mod planner;
pub mod policy;
pub mod record;
pub mod serve;
