//! What a packing run is configured with: bin size, orientations, stability rule, setting.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::parcel::Dims;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    #[error("bin size `{0}`: expected LxWxH with three positive integers, e.g. 94x80x160")]
    BadBin(String),
    #[error("unknown {what} `{value}`; expected one of: {expected}")]
    Unknown {
        what: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error(
        "bin {bin} has a height map of {cells} cells: {mib:.0} MiB for every copy of the bin, and a search keeps one per tree node; at most {max} cells (e.g. 1024x1024) are allowed; use a coarser grid (--cell-cm)"
    )]
    BinTooLarge {
        bin: BinSpec,
        cells: u64,
        mib: f64,
        max: u64,
    },
    #[error(
        "gripper {gx}x{gy} with a {margin}-cell safety margin does not fit in a {l}x{w} cage: the realistic setting would allow no placement"
    )]
    GripperTooLarge {
        gx: u16,
        gy: u16,
        margin: u16,
        l: u16,
        w: u16,
    },
}

/// The largest height map a bin may have, in cells (L × W): 2 MiB per copy of the bin.
pub const MAX_BIN_CELLS: u64 = 1 << 20;

/// Bin size in grid cells: length (x), width (y), height (z).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct BinSpec {
    pub l: u16,
    pub w: u16,
    pub h: u16,
}

impl BinSpec {
    /// The JD cage of the paper: 94 × 80 × 160 cm.
    pub const JD_CAGE: BinSpec = BinSpec {
        l: 94,
        w: 80,
        h: 160,
    };

    pub fn volume(&self) -> u64 {
        self.l as u64 * self.w as u64 * self.h as u64
    }

    pub fn as_array(&self) -> [u16; 3] {
        [self.l, self.w, self.h]
    }

    /// Whether a parcel of these dimensions fits the empty bin in at least one allowed orientation.
    pub fn admits(&self, dims: Dims, orientations: OrientationSet) -> bool {
        orientations
            .of(dims)
            .iter()
            .any(|d| d.l <= self.l && d.w <= self.w && d.h <= self.h)
    }
}

impl FromStr for BinSpec {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(['x', 'X', '*']).collect();
        if parts.len() != 3 {
            return Err(ConfigError::BadBin(s.to_string()));
        }
        let mut v = [0u16; 3];
        for (slot, p) in v.iter_mut().zip(&parts) {
            *slot = p
                .trim()
                .parse::<u16>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or_else(|| ConfigError::BadBin(s.to_string()))?;
        }
        Ok(BinSpec {
            l: v[0],
            w: v[1],
            h: v[2],
        })
    }
}

impl fmt::Display for BinSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}x{}", self.l, self.w, self.h)
    }
}

/// Which orientations a parcel may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OrientationSet {
    /// The two horizontal rotations: the parcel keeps its height axis vertical (default).
    #[default]
    Horizontal,
    /// All six axis-aligned orientations.
    All,
}

impl OrientationSet {
    /// The distinct oriented sizes (dx, dy, dz) of a parcel, in a fixed order; index = orientation id.
    /// Orientation 0 is the parcel as given, 1 is rotated 90° about the vertical axis.
    pub fn of(self, d: Dims) -> OrientedSizes {
        let mut out = OrientedSizes::default();
        let push = |out: &mut OrientedSizes, x: Dims| {
            if !out.as_slice().contains(&x) {
                out.items[out.len] = x;
                out.len += 1;
            }
        };
        push(&mut out, d);
        push(&mut out, Dims::new(d.w, d.l, d.h));
        if self == OrientationSet::All {
            push(&mut out, Dims::new(d.l, d.h, d.w));
            push(&mut out, Dims::new(d.h, d.l, d.w));
            push(&mut out, Dims::new(d.w, d.h, d.l));
            push(&mut out, Dims::new(d.h, d.w, d.l));
        }
        out
    }

    pub fn count(self) -> usize {
        match self {
            OrientationSet::Horizontal => 2,
            OrientationSet::All => 6,
        }
    }
}

/// Up to six oriented sizes, without allocating.
#[derive(Clone, Copy, Debug, Default)]
pub struct OrientedSizes {
    items: [Dims; 6],
    len: usize,
}

impl OrientedSizes {
    pub fn as_slice(&self) -> &[Dims] {
        &self.items[..self.len]
    }
    pub fn iter(&self) -> std::slice::Iter<'_, Dims> {
        self.as_slice().iter()
    }
}

/// The stability rule a placement must pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum StabilityRule {
    /// PCT Setting 1: the centre of mass lies in the convex hull of the contact patches shrunk 10%
    /// towards its centroid, and every supporting stack stays stable under the load passed down.
    #[default]
    SupportPolygon,
    /// Zhao et al. (AAAI 2021) as implemented in their code: supported share > 0.95, or > 0.85
    /// with exactly 3 footprint corners supported, or > 0.5 with all 4.
    AreaCorners,
    /// PCT Setting 2: no stability check (the box still lands on what is under it).
    None,
}

impl StabilityRule {
    pub const NAMES: &'static str = "support-polygon, area-corners, none";
}

impl FromStr for StabilityRule {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "support-polygon" => Ok(Self::SupportPolygon),
            "area-corners" => Ok(Self::AreaCorners),
            "none" => Ok(Self::None),
            _ => Err(ConfigError::Unknown {
                what: "stability rule",
                value: s.to_string(),
                expected: Self::NAMES,
            }),
        }
    }
}

impl fmt::Display for StabilityRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::SupportPolygon => "support-polygon",
            Self::AreaCorners => "area-corners",
            Self::None => "none",
        })
    }
}

/// Virtual (PCT Setting 1 style) or Realistic (plus the gripper's safety envelope).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Setting {
    #[default]
    Virtual,
    Realistic,
}

impl FromStr for Setting {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "virtual" => Ok(Self::Virtual),
            "realistic" => Ok(Self::Realistic),
            _ => Err(ConfigError::Unknown {
                what: "setting",
                value: s.to_string(),
                expected: "virtual, realistic",
            }),
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Virtual => "virtual",
            Self::Realistic => "realistic",
        })
    }
}

/// The end effector, for the Realistic setting. Sizes in grid cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Gripper {
    /// Footprint of the gripper along x and y, centred on the grasp point (default 20 × 20).
    pub size_x: u16,
    pub size_y: u16,
    /// The gripper's footprint must stay inside the cage inset by this margin (default 5).
    pub margin: u16,
}

impl Default for Gripper {
    fn default() -> Self {
        Gripper {
            size_x: 20,
            size_y: 20,
            margin: 5,
        }
    }
}

/// Everything the engine needs to decide whether a placement is valid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackConfig {
    pub bin: BinSpec,
    pub orientations: OrientationSet,
    pub stability: StabilityRule,
    pub setting: Setting,
    pub gripper: Gripper,
    /// At most this many candidates per decision, the first by (z, y, x) (default 120).
    pub candidate_cap: usize,
}

impl Default for PackConfig {
    fn default() -> Self {
        PackConfig {
            bin: BinSpec::JD_CAGE,
            orientations: OrientationSet::Horizontal,
            stability: StabilityRule::SupportPolygon,
            setting: Setting::Virtual,
            gripper: Gripper::default(),
            candidate_cap: 120,
        }
    }
}

impl PackConfig {
    /// A configuration for this bin with every other choice at its default.
    pub fn for_bin(bin: BinSpec) -> Self {
        PackConfig {
            bin,
            ..Default::default()
        }
    }

    /// Checks that the configuration can place anything at all.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let cells = self.bin.l as u64 * self.bin.w as u64;
        if cells > MAX_BIN_CELLS {
            return Err(ConfigError::BinTooLarge {
                bin: self.bin,
                cells,
                mib: (cells * 2) as f64 / (1 << 20) as f64,
                max: MAX_BIN_CELLS,
            });
        }
        if self.setting == Setting::Realistic {
            let g = self.gripper;
            let fits = |size: u16, side: u16| size as u32 + 2 * g.margin as u32 <= side as u32;
            if !fits(g.size_x, self.bin.l) || !fits(g.size_y, self.bin.w) {
                return Err(ConfigError::GripperTooLarge {
                    gx: g.size_x,
                    gy: g.size_y,
                    margin: g.margin,
                    l: self.bin.l,
                    w: self.bin.w,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_huge_bin_is_refused_with_its_memory_before_anything_is_allocated() {
        let cfg = PackConfig::for_bin("65535x65535x10".parse().unwrap());
        let e = cfg.validate().unwrap_err().to_string();
        assert!(
            e.contains("4294836225 cells") && e.contains("8192 MiB"),
            "{e}"
        );
        assert!(
            PackConfig::for_bin("1024x1024x10".parse().unwrap())
                .validate()
                .is_ok()
        );
    }

    #[test]
    fn parses_bin_sizes() {
        assert_eq!("94x80x160".parse::<BinSpec>().unwrap(), BinSpec::JD_CAGE);
        assert!("94x80".parse::<BinSpec>().is_err());
        assert!("94x0x160".parse::<BinSpec>().is_err());
        assert!("94x-1x160".parse::<BinSpec>().is_err());
    }

    #[test]
    fn orientations_are_distinct() {
        let d = Dims::new(3, 2, 1);
        assert_eq!(OrientationSet::Horizontal.of(d).as_slice().len(), 2);
        assert_eq!(OrientationSet::All.of(d).as_slice().len(), 6);
        let cube = Dims::new(2, 2, 2);
        assert_eq!(OrientationSet::All.of(cube).as_slice().len(), 1);
        assert_eq!(
            OrientationSet::Horizontal
                .of(Dims::new(2, 2, 5))
                .as_slice()
                .len(),
            1
        );
    }

    #[test]
    fn gripper_must_fit_the_inset_cage() {
        let mut c = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        assert!(c.validate().is_ok());
        c.setting = Setting::Realistic;
        assert!(matches!(
            c.validate(),
            Err(ConfigError::GripperTooLarge { .. })
        ));
    }
}
