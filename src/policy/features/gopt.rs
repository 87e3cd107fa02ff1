//! What GOPT's transformer sees of a state: item rows (the current parcel's orientations) and
//! placement rows (EMS corners), every length over the bin's largest side.

use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;

/// Features of an item row: dx, dy, dz over the bin's largest side.
pub const ITEM_F: usize = 3;
/// Features of a placement row: x1, y1, z1, x2, y2, H over the bin's largest side.
pub const PLACE_F: usize = 6;

/// One state as GOPT sees it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GoptInput {
    /// (n_items, ITEM_F).
    pub items: Vec<f32>,
    /// (n_places, PLACE_F).
    pub places: Vec<f32>,
    /// Per candidate: (item row, placement row). Empty for the critic's input.
    pub pairs: Vec<(u16, u16)>,
}

impl GoptInput {
    pub fn n_items(&self) -> usize {
        self.items.len() / ITEM_F
    }
    pub fn n_places(&self) -> usize {
        self.places.len() / PLACE_F
    }
}

fn largest_side(bin: &Bin) -> f32 {
    let s = bin.spec();
    s.l.max(s.w).max(s.h) as f32
}

/// The policy's input for placing `parcel` at one of `cands`.
pub fn policy_input(bin: &Bin, cands: &[Placement], _parcel: &Parcel) -> GoptInput {
    let s = largest_side(bin);
    let h = bin.spec().h as f32 / s;
    let ems: Vec<_> = bin.ems().collect();
    let mut inp = GoptInput::default();
    let mut orients: Vec<(u8, usize)> = Vec::new();
    let mut places: Vec<((u16, u16, u16), usize)> = Vec::new();
    for c in cands {
        let o = match orients.iter().find(|(o, _)| *o == c.orientation) {
            Some(&(_, i)) => i,
            None => {
                let i = orients.len();
                orients.push((c.orientation, i));
                inp.items
                    .extend_from_slice(&[c.dx as f32 / s, c.dy as f32 / s, c.dz as f32 / s]);
                i
            }
        };
        let key = (c.x, c.y, c.z);
        let j = match places.iter().find(|(k, _)| *k == key) {
            Some(&(_, j)) => j,
            None => {
                let j = places.len();
                places.push((key, j));
                // The far corner of the largest EMS holding the position at its level.
                let (mut x2, mut y2, mut best) = (c.x + 1, c.y + 1, 0u64);
                for e in &ems {
                    if e.x0 <= c.x && c.x < e.x1 && e.y0 <= c.y && c.y < e.y1 && e.z0 <= c.z {
                        let area = (e.x1 - c.x) as u64 * (e.y1 - c.y) as u64;
                        if area > best {
                            (x2, y2, best) = (e.x1, e.y1, area);
                        }
                    }
                }
                inp.places.extend_from_slice(&[
                    c.x as f32 / s,
                    c.y as f32 / s,
                    c.z as f32 / s,
                    x2 as f32 / s,
                    y2 as f32 / s,
                    h,
                ]);
                j
            }
        };
        inp.pairs.push((o as u16, j as u16));
    }
    inp
}

/// The critic's input: the bin's EMS (lowest first, at most `max_ems`) and one blank item row.
pub fn value_input(bin: &Bin, max_ems: usize) -> GoptInput {
    let s = largest_side(bin);
    let h = bin.spec().h as f32 / s;
    let mut ems: Vec<_> = bin.ems().collect();
    ems.sort_unstable_by_key(|e| (e.z0, e.y0, e.x0, e.x1, e.y1));
    ems.truncate(max_ems);
    let mut inp = GoptInput {
        items: vec![0.0; ITEM_F],
        ..Default::default()
    };
    for e in ems {
        inp.places.extend_from_slice(&[
            e.x0 as f32 / s,
            e.y0 as f32 / s,
            e.z0 as f32 / s,
            e.x1 as f32 / s,
            e.y1 as f32 / s,
            h,
        ]);
    }
    inp
}
