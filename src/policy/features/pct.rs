//! What the PCT-style network sees of a state: feature rows for packed boxes, candidate
//! placements and known parcels, every length over the bin's size.

use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;

/// Features of a packed-box node: x, y, z, dx, dy, dz, each over the bin's size.
pub const BOX_F: usize = 6;
/// Features of a candidate node: x, y, z, dx, dy, dz over the bin's size, its top over the bin's
/// height, and the wasted space under it over (footprint area × bin height).
pub const CAND_F: usize = 8;
/// Features of a parcel node: l, w, h over the bin's size, volume share, queue position.
pub const ITEM_F: usize = 5;

/// One state as the network sees it: row-major feature matrices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NetInput {
    pub boxes: Vec<f32>,
    pub cands: Vec<f32>,
    pub items: Vec<f32>,
}

impl NetInput {
    pub fn n_boxes(&self) -> usize {
        self.boxes.len() / BOX_F
    }
    pub fn n_cands(&self) -> usize {
        self.cands.len() / CAND_F
    }
    pub fn n_items(&self) -> usize {
        self.items.len() / ITEM_F
    }
}

/// How much of a state a network is shown (its configuration's part that features need).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sight {
    /// Packed boxes shown: the most recent ones.
    pub max_boxes: usize,
    /// Queued parcels shown besides the current one.
    pub extra_items: usize,
}

fn push_boxes(bin: &Bin, cfg: Sight, out: &mut Vec<f32>) {
    let s = bin.spec();
    let (l, w, h) = (s.l as f32, s.w as f32, s.h as f32);
    let boxes = bin.boxes();
    let from = boxes.len().saturating_sub(cfg.max_boxes);
    out.reserve((boxes.len() - from) * BOX_F);
    for b in &boxes[from..] {
        out.extend_from_slice(&[
            b.x as f32 / l,
            b.y as f32 / w,
            b.z as f32 / h,
            b.dx as f32 / l,
            b.dy as f32 / w,
            b.dz as f32 / h,
        ]);
    }
}

fn item_row(bin: &Bin, p: &Parcel, position: usize, n: usize) -> [f32; ITEM_F] {
    let s = bin.spec();
    let d = p.dims;
    [
        d.l as f32 / s.l as f32,
        d.w as f32 / s.w as f32,
        d.h as f32 / s.h as f32,
        (d.volume() as f64 / s.volume() as f64 * 10.0) as f32,
        position as f32 / n.max(1) as f32,
    ]
}

/// The policy's input: boxes, the candidates of `queue[0]`, and `queue[0]` plus up to
/// `cfg.extra_items` queued parcels.
pub fn policy_input(bin: &Bin, cands: &[Placement], queue: &[Parcel], cfg: Sight) -> NetInput {
    let mut inp = NetInput::default();
    push_boxes(bin, cfg, &mut inp.boxes);
    let s = bin.spec();
    let (l, w, h) = (s.l as f32, s.w as f32, s.h as f32);
    let vol = s.volume() as f64;
    inp.cands.reserve(cands.len() * CAND_F);
    for p in cands {
        let waste_cells = bin.rewards(p).waste * vol;
        let waste = (waste_cells / (p.dx as f64 * p.dy as f64 * s.h as f64)) as f32;
        inp.cands.extend_from_slice(&[
            p.x as f32 / l,
            p.y as f32 / w,
            p.z as f32 / h,
            p.dx as f32 / l,
            p.dy as f32 / w,
            p.dz as f32 / h,
            (p.z + p.dz) as f32 / h,
            waste,
        ]);
    }
    let shown = queue.len().min(1 + cfg.extra_items);
    for (k, p) in queue[..shown].iter().enumerate() {
        inp.items
            .extend_from_slice(&item_row(bin, p, k, 1 + cfg.extra_items));
    }
    inp
}

/// The critic's input: the boxes and one blank parcel node (the next parcel is not known).
pub fn value_input(bin: &Bin, cfg: Sight) -> NetInput {
    let mut inp = NetInput::default();
    push_boxes(bin, cfg, &mut inp.boxes);
    inp.items.extend_from_slice(&[0.0; ITEM_F]);
    inp
}
