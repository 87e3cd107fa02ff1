//! An independent verifier: it re-checks a packed bin from the list of placed boxes alone, in
//! placement order, without the height map, the EMS list or the engine's support graph.

use nalgebra::{Point2, Vector2};
use serde::Serialize;

use super::PlacedBox;
use super::config::{PackConfig, Setting, StabilityRule};
use super::envelope::{grasp_in, gripper_cells};
use super::geometry::{Rect, support_polygon};
use super::stability::HULL_SHRINK;
use crate::parcel::Parcel;

/// One rule a placed box breaks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Violation {
    /// Index of the box in placement order.
    pub index: usize,
    pub parcel: u32,
    pub rule: &'static str,
    pub detail: String,
}

/// What the verifier found for one bin.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VerifyReport {
    pub boxes: usize,
    /// Recomputed from the boxes: sum of volumes / bin volume.
    pub utilization: f64,
    pub violations: Vec<Violation>,
}

impl VerifyReport {
    pub fn is_ok(&self) -> bool {
        self.violations.is_empty()
    }
}

/// Checks every box of a bin, in placement order: its size is an allowed orientation of its
/// parcel, it lies inside the bin, overlaps no other box, rests on the floor or on box tops at its
/// `z` with nothing placed earlier above its footprint, passes the stability rule (with load
/// passing for `support-polygon`, against the boxes placed before it), and in the Realistic
/// setting keeps the gripper in the inset cage and clear of taller neighbours.
pub fn verify(cfg: &PackConfig, placed: &[(PlacedBox, &Parcel)]) -> VerifyReport {
    let mut v = Vec::new();
    let bin = cfg.bin;
    let mut flag = |i: usize, b: &PlacedBox, rule: &'static str, detail: String| {
        v.push(Violation {
            index: i,
            parcel: b.parcel,
            rule,
            detail,
        });
    };
    // Load state for support-polygon: own mass + load, and first moments.
    let mut mass: Vec<f64> = Vec::with_capacity(placed.len());
    let mut moment: Vec<Vector2<f64>> = Vec::with_capacity(placed.len());
    let mut volume = 0u64;
    for (i, (b, parcel)) in placed.iter().enumerate() {
        volume += b.volume();
        let fp = b.footprint();
        let oriented = crate::parcel::Dims::new(b.dx, b.dy, b.dz);
        if !cfg
            .orientations
            .of(parcel.dims)
            .as_slice()
            .contains(&oriented)
        {
            flag(
                i,
                b,
                "orientation",
                format!(
                    "{oriented} is not an allowed orientation of {}",
                    parcel.dims
                ),
            );
        }
        if b.dx == 0 || b.dy == 0 || b.dz == 0 {
            flag(i, b, "bounds", "zero size".into());
        }
        if b.x as u32 + b.dx as u32 > bin.l as u32
            || b.y as u32 + b.dy as u32 > bin.w as u32
            || b.z as u32 + b.dz as u32 > bin.h as u32
        {
            flag(
                i,
                b,
                "bounds",
                format!(
                    "box at ({}, {}, {}) size {oriented} leaves the {bin} bin",
                    b.x, b.y, b.z
                ),
            );
        }
        // Overlap with every earlier box, and nothing earlier above the footprint.
        let mut patches: Vec<(usize, Rect)> = Vec::new();
        for (j, (e, _)) in placed[..i].iter().enumerate() {
            let xy = fp.intersect(&e.footprint());
            if xy.is_empty() {
                continue;
            }
            let z_overlap = b.z < e.top() && e.z < b.top();
            if z_overlap {
                flag(
                    i,
                    b,
                    "overlap",
                    format!("overlaps box {j} (parcel {})", e.parcel),
                );
            } else if e.z >= b.top() {
                flag(
                    i,
                    b,
                    "top-down",
                    format!(
                        "placed under box {j} (parcel {}), which was already there",
                        e.parcel
                    ),
                );
            }
            if e.top() == b.z {
                patches.push((j, xy));
            }
        }
        if b.z > 0 && patches.is_empty() {
            flag(
                i,
                b,
                "support",
                format!("floats at z = {} with nothing under it", b.z),
            );
        }
        // Stability.
        let area = fp.area() as f64;
        match cfg.stability {
            StabilityRule::None => {}
            StabilityRule::AreaCorners if b.z > 0 => {
                let supported: i64 = patches.iter().map(|(_, r)| r.area()).sum();
                let corner_cells = [
                    (fp.x0, fp.y0),
                    (fp.x1 - 1, fp.y0),
                    (fp.x0, fp.y1 - 1),
                    (fp.x1 - 1, fp.y1 - 1),
                ];
                let corners = corner_cells
                    .iter()
                    .filter(|&&(cx, cy)| {
                        patches
                            .iter()
                            .any(|(_, r)| cx >= r.x0 && cx < r.x1 && cy >= r.y0 && cy < r.y1)
                    })
                    .count();
                let share = supported as f64 / area;
                let ok =
                    share > 0.95 || (corners == 3 && share > 0.85) || (corners == 4 && share > 0.5);
                if !ok {
                    flag(
                        i,
                        b,
                        "stability",
                        format!(
                            "area-corners: {:.0}% supported, {corners} corners",
                            share * 100.0
                        ),
                    );
                }
            }
            StabilityRule::AreaCorners => {}
            StabilityRule::SupportPolygon if b.z > 0 && !patches.is_empty() => {
                let rects: Vec<Rect> = patches.iter().map(|(_, r)| *r).collect();
                let poly = support_polygon(&rects, HULL_SHRINK);
                if !poly.contains(fp.centre()) {
                    flag(
                        i,
                        b,
                        "stability",
                        "centre of mass outside the support polygon".into(),
                    );
                }
                // Pass this box's weight down and check every box it loads.
                let own = b.volume() as f64;
                let mut pending: Vec<(usize, f64, Vector2<f64>)> = Vec::new();
                let total: f64 = patches.iter().map(|(_, r)| r.area() as f64).sum();
                for (j, r) in &patches {
                    let m = own * r.area() as f64 / total;
                    pending.push((*j, m, r.centre().coords * m));
                }
                while let Some(pos) =
                    (0..pending.len()).max_by_key(|&k| (placed[pending[k].0].0.top(), pending[k].0))
                {
                    let j = pending[pos].0;
                    let (mut dm, mut dmo) = (0.0, Vector2::zeros());
                    pending.retain(|p| {
                        if p.0 == j {
                            dm += p.1;
                            dmo += p.2;
                            false
                        } else {
                            true
                        }
                    });
                    mass[j] += dm;
                    moment[j] += dmo;
                    let s = &placed[j].0;
                    if s.z == 0 {
                        continue;
                    }
                    let under: Vec<(usize, Rect)> = placed[..j]
                        .iter()
                        .enumerate()
                        .filter(|(_, (e, _))| e.top() == s.z)
                        .map(|(k, (e, _))| (k, e.footprint().intersect(&s.footprint())))
                        .filter(|(_, r)| !r.is_empty())
                        .collect();
                    let rects: Vec<Rect> = under.iter().map(|(_, r)| *r).collect();
                    let com = Point2::from(moment[j] / mass[j]);
                    if rects.is_empty() || !support_polygon(&rects, HULL_SHRINK).contains(com) {
                        flag(
                            i,
                            b,
                            "stability",
                            format!("the load it passes down tips box {j} (parcel {})", s.parcel),
                        );
                        break;
                    }
                    let ua: f64 = rects.iter().map(|r| r.area() as f64).sum();
                    for (k, r) in under {
                        let m = dm * r.area() as f64 / ua;
                        pending.push((k, m, r.centre().coords * m));
                    }
                }
            }
            StabilityRule::SupportPolygon => {}
        }
        let own = b.volume() as f64;
        mass.push(own);
        moment.push(fp.centre().coords * own);
        // The gripper's safety envelope.
        if cfg.setting == Setting::Realistic {
            let g = grasp_in(parcel, oriented);
            let gr = cfg.gripper;
            let (cx, cy) = (b.x as f32 + g[0], b.y as f32 + g[1]);
            let (hx, hy) = (gr.size_x as f32 / 2.0, gr.size_y as f32 / 2.0);
            let m = gr.margin as f32;
            let eps = 1e-4;
            if cx - hx < m - eps
                || cy - hy < m - eps
                || cx + hx > bin.l as f32 - m + eps
                || cy + hy > bin.w as f32 - m + eps
            {
                flag(
                    i,
                    b,
                    "envelope",
                    format!(
                        "gripper at ({cx:.1}, {cy:.1}) leaves the cage inset by {}",
                        gr.margin
                    ),
                );
            }
            let cells = gripper_cells(b.x, b.y, g, &gr, &bin);
            for (j, (e, _)) in placed[..i].iter().enumerate() {
                let under = cells.intersect(&e.footprint());
                if !under.is_empty() && !fp.contains_rect(&under) && e.top() > b.top() {
                    flag(
                        i,
                        b,
                        "envelope",
                        format!(
                            "gripper would hit box {j} (parcel {}), top {} > {}",
                            e.parcel,
                            e.top(),
                            b.top()
                        ),
                    );
                }
            }
        }
    }
    VerifyReport {
        boxes: placed.len(),
        utilization: volume as f64 / bin.volume() as f64,
        violations: v,
    }
}
