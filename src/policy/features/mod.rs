//! What each network sees of a state: the feature rows made from a bin, its candidates and the
//! known parcels. Apart from the networks, so a network is layers over inputs, and the inputs
//! depend on the packing engine alone.

pub mod gopt;
pub mod pct;
