//! What a placement is: a box where it stands in the bin, a way to place a parcel, why one is not
//! valid, and its rewards. Plain values, below the bin and its stability rules, which both use
//! them.

use serde::{Deserialize, Serialize};

use super::geometry::Rect;

/// A box in the bin: which parcel, where its min corner is, and its oriented size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlacedBox {
    /// The parcel's `seq` in its stream.
    pub parcel: u32,
    pub x: u16,
    pub y: u16,
    pub z: u16,
    pub dx: u16,
    pub dy: u16,
    pub dz: u16,
}

impl PlacedBox {
    /// Parcel `seq` placed at `p`.
    pub fn at(seq: u32, p: &Placement) -> PlacedBox {
        PlacedBox {
            parcel: seq,
            x: p.x,
            y: p.y,
            z: p.z,
            dx: p.dx,
            dy: p.dy,
            dz: p.dz,
        }
    }
    pub fn top(&self) -> u16 {
        self.z + self.dz
    }
    pub fn volume(&self) -> u64 {
        self.dx as u64 * self.dy as u64 * self.dz as u64
    }
    pub fn footprint(&self) -> Rect {
        Rect::new(
            self.x as i32,
            self.y as i32,
            (self.x + self.dx) as i32,
            (self.y + self.dy) as i32,
        )
    }
}

/// One feasible way to place a parcel: min corner, oriented size and orientation id.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct Placement {
    pub x: u16,
    pub y: u16,
    pub z: u16,
    #[schemars(range(min = 1))]
    pub dx: u16,
    #[schemars(range(min = 1))]
    pub dy: u16,
    #[schemars(range(min = 1))]
    pub dz: u16,
    /// Index into [`crate::packing::OrientationSet::of`] for the parcel.
    pub orientation: u8,
    /// The safety offset applied in the Realistic setting (0, 0 when none was needed).
    pub offset: [i16; 2],
}

impl Placement {
    pub fn sort_key(&self) -> (u16, u16, u16, u8) {
        (self.z, self.y, self.x, self.orientation)
    }
    pub fn footprint(&self) -> Rect {
        Rect::new(
            self.x as i32,
            self.y as i32,
            (self.x + self.dx) as i32,
            (self.y + self.dy) as i32,
        )
    }
    pub fn volume(&self) -> u64 {
        self.dx as u64 * self.dy as u64 * self.dz as u64
    }
}

/// Why a placement is not valid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error, Serialize, Deserialize)]
pub enum Infeasible {
    #[error("orientation {0} is not allowed for this parcel")]
    BadOrientation(u8),
    #[error("the parcel would stick out of the bin's sides")]
    OutOfBounds,
    #[error("the parcel would stick out of the bin's top")]
    TooTall,
    #[error("the parcel would not be stable")]
    Unstable,
    #[error("the gripper would leave the cage's safety envelope")]
    GripperOutsideCage,
    #[error("the gripper would hit a taller neighbouring stack")]
    GripperHitsNeighbour,
}

/// The rewards of one placement, as fractions of the bin's volume.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Rewards {
    /// Placed volume / bin volume.
    pub volume: f64,
    /// Wasted-space penalty R_p: the volume between the parcel's bottom and the height map under
    /// its footprint (unreachable from above from now on) / bin volume.
    pub waste: f64,
}

impl Rewards {
    /// The paper's shaped reward r′ = R_vol − λ·R_p.
    pub fn shaped(&self, lambda: f64) -> f64 {
        self.volume - lambda * self.waste
    }
}
