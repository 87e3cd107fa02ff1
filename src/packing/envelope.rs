//! The Realistic setting's safety envelope for the gripper.
//!
//! The gripper's footprint (`size_x × size_y`, centred on the grasp point) must lie inside the cage
//! inset by `margin`, and no height-map cell under the gripper but outside the parcel may stand
//! above the parcel's top: the gripper would hit that neighbouring stack on the way down.

use super::config::{BinSpec, Gripper};
use super::geometry::Rect;
use crate::parcel::{Dims, Parcel};

/// The grasp point of `parcel` in the frame of its oriented size `o`.
///
/// Rotating the parcel 90° about the vertical axis maps its own `(u, v)` to `(w − v, u)`; an
/// orientation that tips the parcel on its side shows another face on top, so the grasp point is
/// the centre of that face.
pub(crate) fn grasp_in(parcel: &Parcel, o: Dims) -> [f32; 2] {
    let d = parcel.dims;
    let g = parcel.grasp_or_centre();
    if o == d {
        g
    } else if o == Dims::new(d.w, d.l, d.h) {
        [d.w as f32 - g[1], g[0]]
    } else {
        [o.l as f32 / 2.0, o.w as f32 / 2.0]
    }
}

/// The smallest shift along one axis that moves `[lo, hi)` inside `[margin, side − margin]`.
/// `None` when the span is too wide to fit at all.
fn axis_shift(lo: f32, hi: f32, margin: u16, side: u16) -> Option<i32> {
    let min = margin as f32;
    let max = side as f32 - margin as f32;
    if hi - lo > max - min + 1e-4 {
        return None;
    }
    if lo < min - 1e-4 {
        Some((min - lo).ceil() as i32)
    } else if hi > max + 1e-4 {
        Some(-((hi - max).ceil() as i32))
    } else {
        Some(0)
    }
}

/// The gripper's footprint in absolute coordinates for a parcel at `(x, y)` with grasp `g`.
pub(crate) fn gripper_span(x: u16, y: u16, g: [f32; 2], gr: &Gripper) -> [f32; 4] {
    let cx = x as f32 + g[0];
    let cy = y as f32 + g[1];
    let hx = gr.size_x as f32 / 2.0;
    let hy = gr.size_y as f32 / 2.0;
    [cx - hx, cy - hy, cx + hx, cy + hy]
}

/// The smallest shift, away from the walls, that brings the gripper inside the inset cage.
pub(crate) fn wall_shift(
    x: u16,
    y: u16,
    g: [f32; 2],
    gr: &Gripper,
    bin: &BinSpec,
) -> Option<[i32; 2]> {
    let [x0, y0, x1, y1] = gripper_span(x, y, g, gr);
    Some([
        axis_shift(x0, x1, gr.margin, bin.l)?,
        axis_shift(y0, y1, gr.margin, bin.w)?,
    ])
}

/// The grid cells the gripper covers (rounded outwards), clipped to the cage.
pub(crate) fn gripper_cells(x: u16, y: u16, g: [f32; 2], gr: &Gripper, bin: &BinSpec) -> Rect {
    let [x0, y0, x1, y1] = gripper_span(x, y, g, gr);
    let clip = |v: f32, side: u16| (v.max(0.0).min(side as f32)) as i32;
    Rect::new(
        clip((x0 + 1e-4).floor(), bin.l),
        clip((y0 + 1e-4).floor(), bin.w),
        clip((x1 - 1e-4).ceil(), bin.l),
        clip((y1 - 1e-4).ceil(), bin.w),
    )
}
