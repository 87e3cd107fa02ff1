//! The parcel: the one domain type every module shares.
//!
//! A parcel's dimensions are already on the packing grid (integer cells, 1 cm by default). The
//! grasp point, if the scanner gave one, is on the parcel's top face in its own frame: `x` along
//! its length, `y` along its width, in grid cells from the corner at the origin.

use serde::{Deserialize, Serialize};

/// The most a parcel may weigh, in kg: a CSV row or a `scan` past it is refused (a value past
/// f32's range would become an infinite weight).
pub const MAX_WEIGHT_KG: f64 = 10_000.0;

/// Length × width × height in grid cells.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
pub struct Dims {
    #[schemars(range(min = 1))]
    pub l: u16,
    #[schemars(range(min = 1))]
    pub w: u16,
    #[schemars(range(min = 1))]
    pub h: u16,
}

impl Dims {
    pub const fn new(l: u16, w: u16, h: u16) -> Self {
        Dims { l, w, h }
    }

    /// Volume in grid cells.
    pub fn volume(&self) -> u64 {
        self.l as u64 * self.w as u64 * self.h as u64
    }

    /// The edges sorted from longest to shortest: the parcel's shape regardless of orientation.
    pub fn sorted_desc(&self) -> [u16; 3] {
        let mut e = [self.l, self.w, self.h];
        e.sort_unstable_by(|a, b| b.cmp(a));
        e
    }
}

impl std::fmt::Display for Dims {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}x{}", self.l, self.w, self.h)
    }
}

/// Where a parcel came from, so that an error about it can name the file and line.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Origin {
    pub file: String,
    /// 1-based line of the CSV row (the header is line 1); 0 when generated.
    pub line: u64,
}

/// One parcel on the conveyor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Parcel {
    /// Position of the parcel in its stream (0-based). Placed boxes refer to parcels by this.
    pub seq: u32,
    /// The id the data gave, or the stream position when it gave none.
    pub id: String,
    pub dims: Dims,
    /// Grasp point on the top face, in grid cells in the parcel's own (l, w) frame.
    pub grasp: Option<[f32; 2]>,
    pub weight_kg: Option<f32>,
    /// Batch (purchase order, order, truck) the parcel arrived in, when the data names one.
    pub batch: Option<String>,
    #[serde(default)]
    pub origin: Origin,
}

impl Parcel {
    /// A parcel with only dimensions, as generators and tests make them.
    pub fn new(seq: u32, dims: Dims) -> Self {
        Parcel {
            seq,
            id: seq.to_string(),
            dims,
            grasp: None,
            weight_kg: None,
            batch: None,
            origin: Origin::default(),
        }
    }

    /// The grasp point in the parcel's own frame: the data's, or the centre of the top face.
    pub fn grasp_or_centre(&self) -> [f32; 2] {
        self.grasp
            .unwrap_or([self.dims.l as f32 / 2.0, self.dims.w as f32 / 2.0])
    }
}
