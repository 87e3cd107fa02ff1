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
    let mut c = Checker {
        cfg,
        placed,
        violations: Vec::new(),
        mass: Vec::with_capacity(placed.len()),
        moment: Vec::with_capacity(placed.len()),
    };
    for (i, (b, _)) in placed.iter().enumerate() {
        c.shape(i);
        let patches = c.contacts(i);
        c.stability(i, &patches);
        let own = b.volume() as f64;
        c.mass.push(own);
        c.moment.push(b.footprint().centre().coords * own);
        if cfg.setting == Setting::Realistic {
            c.envelope(i);
        }
    }
    let volume: u64 = placed.iter().map(|(b, _)| b.volume()).sum();
    VerifyReport {
        boxes: placed.len(),
        utilization: volume as f64 / cfg.bin.volume() as f64,
        violations: c.violations,
    }
}

/// The verifier's state over one bin: the violations found so far, and for `support-polygon`
/// each checked box's mass (its own and the load on it) and first moment.
struct Checker<'a> {
    cfg: &'a PackConfig,
    placed: &'a [(PlacedBox, &'a Parcel)],
    violations: Vec<Violation>,
    mass: Vec<f64>,
    moment: Vec<Vector2<f64>>,
}

impl Checker<'_> {
    fn flag(&mut self, i: usize, rule: &'static str, detail: String) {
        self.violations.push(Violation {
            index: i,
            parcel: self.placed[i].0.parcel,
            rule,
            detail,
        });
    }

    /// Box `i`'s size is an allowed orientation of its parcel, and it lies inside the bin.
    fn shape(&mut self, i: usize) {
        let (b, parcel) = self.placed[i];
        let bin = self.cfg.bin;
        let oriented = crate::parcel::Dims::new(b.dx, b.dy, b.dz);
        if !self
            .cfg
            .orientations
            .of(parcel.dims)
            .as_slice()
            .contains(&oriented)
        {
            self.flag(
                i,
                "orientation",
                format!(
                    "{oriented} is not an allowed orientation of {}",
                    parcel.dims
                ),
            );
        }
        if b.dx == 0 || b.dy == 0 || b.dz == 0 {
            self.flag(i, "bounds", "zero size".into());
        }
        if b.x as u32 + b.dx as u32 > bin.l as u32
            || b.y as u32 + b.dy as u32 > bin.w as u32
            || b.z as u32 + b.dz as u32 > bin.h as u32
        {
            self.flag(
                i,
                "bounds",
                format!(
                    "box at ({}, {}, {}) size {oriented} leaves the {bin} bin",
                    b.x, b.y, b.z
                ),
            );
        }
    }

    /// Box `i` overlaps no earlier box, nothing earlier lies above its footprint, and it rests
    /// on the floor or on box tops: the patches of earlier boxes' tops it rests on.
    fn contacts(&mut self, i: usize) -> Vec<(usize, Rect)> {
        let b = self.placed[i].0;
        let fp = b.footprint();
        let mut patches: Vec<(usize, Rect)> = Vec::new();
        for (j, (e, _)) in self.placed[..i].iter().enumerate() {
            let xy = fp.intersect(&e.footprint());
            if xy.is_empty() {
                continue;
            }
            let z_overlap = b.z < e.top() && e.z < b.top();
            if z_overlap {
                self.flag(
                    i,
                    "overlap",
                    format!("overlaps box {j} (parcel {})", e.parcel),
                );
            } else if e.z >= b.top() {
                self.flag(
                    i,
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
            self.flag(
                i,
                "support",
                format!("floats at z = {} with nothing under it", b.z),
            );
        }
        patches
    }

    /// Box `i` passes the stability rule on the `patches` it rests on.
    fn stability(&mut self, i: usize, patches: &[(usize, Rect)]) {
        let b = self.placed[i].0;
        match self.cfg.stability {
            StabilityRule::AreaCorners if b.z > 0 => self.area_corners(i, patches),
            StabilityRule::SupportPolygon if b.z > 0 && !patches.is_empty() => {
                self.support_polygon(i, patches)
            }
            StabilityRule::None | StabilityRule::AreaCorners | StabilityRule::SupportPolygon => {}
        }
    }

    /// `area-corners`: supported over 95% of its area, or 85% with 3 corners, or 50% with 4.
    fn area_corners(&mut self, i: usize, patches: &[(usize, Rect)]) {
        let fp = self.placed[i].0.footprint();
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
        let share = supported as f64 / fp.area() as f64;
        let ok = share > 0.95 || (corners == 3 && share > 0.85) || (corners == 4 && share > 0.5);
        if !ok {
            self.flag(
                i,
                "stability",
                format!(
                    "area-corners: {:.0}% supported, {corners} corners",
                    share * 100.0
                ),
            );
        }
    }

    /// `support-polygon`: the centre of mass over the support polygon, then the box's weight
    /// passed down, every box it loads checked with the load on it.
    fn support_polygon(&mut self, i: usize, patches: &[(usize, Rect)]) {
        let placed = self.placed;
        let b = placed[i].0;
        let fp = b.footprint();
        let rects: Vec<Rect> = patches.iter().map(|(_, r)| *r).collect();
        let poly = support_polygon(&rects, HULL_SHRINK);
        if !poly.contains(fp.centre()) {
            self.flag(
                i,
                "stability",
                "centre of mass outside the support polygon".into(),
            );
        }
        let own = b.volume() as f64;
        let mut pending: Vec<(usize, f64, Vector2<f64>)> = Vec::new();
        let total: f64 = patches.iter().map(|(_, r)| r.area() as f64).sum();
        for (j, r) in patches {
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
            self.mass[j] += dm;
            self.moment[j] += dmo;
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
            let com = Point2::from(self.moment[j] / self.mass[j]);
            if rects.is_empty() || !support_polygon(&rects, HULL_SHRINK).contains(com) {
                self.flag(
                    i,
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

    /// The Realistic gripper's safety envelope: inside the inset cage, clear of every taller
    /// earlier box beside the parcel's footprint.
    fn envelope(&mut self, i: usize) {
        let (b, parcel) = self.placed[i];
        let (bin, gr) = (self.cfg.bin, self.cfg.gripper);
        let fp = b.footprint();
        let g = grasp_in(parcel, crate::parcel::Dims::new(b.dx, b.dy, b.dz));
        let (cx, cy) = (b.x as f32 + g[0], b.y as f32 + g[1]);
        let (hx, hy) = (gr.size_x as f32 / 2.0, gr.size_y as f32 / 2.0);
        let m = gr.margin as f32;
        let eps = 1e-4;
        if cx - hx < m - eps
            || cy - hy < m - eps
            || cx + hx > bin.l as f32 - m + eps
            || cy + hy > bin.w as f32 - m + eps
        {
            self.flag(
                i,
                "envelope",
                format!(
                    "gripper at ({cx:.1}, {cy:.1}) leaves the cage inset by {}",
                    gr.margin
                ),
            );
        }
        let cells = gripper_cells(b.x, b.y, g, &gr, &bin);
        for (j, (e, _)) in self.placed[..i].iter().enumerate() {
            let under = cells.intersect(&e.footprint());
            if !under.is_empty() && !fp.contains_rect(&under) && e.top() > b.top() {
                self.flag(
                    i,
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
