//! The bin: height map, placed boxes, empty maximal spaces, candidates and placement.

use serde::{Deserialize, Serialize};

use super::config::{PackConfig, Setting, StabilityRule};
use super::ems::{Ems, EmsList};
use super::envelope::{grasp_in, gripper_cells, wall_shift};
use super::geometry::{HullScratch, Polygon, Rect};
use super::stability::{
    Contact, LoadDelta, SupportGraph, area_corners_stable, contacts_at, contacts_under, index_tops,
};
use crate::packing::BinSpec;
use crate::parcel::{Dims, Parcel};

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

/// The feasible placements of one parcel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CandidateSet {
    /// Sorted by (z, y, x, orientation); at most `candidate_cap` of them.
    pub placements: Vec<Placement>,
    /// How many feasible placements there were before the cap.
    pub feasible: usize,
    /// True when the cap dropped some (`feasible > placements.len()`).
    pub truncated: bool,
}

impl CandidateSet {
    pub fn is_empty(&self) -> bool {
        self.placements.is_empty()
    }
    pub fn len(&self) -> usize {
        self.placements.len()
    }
}

/// One cage: height map, the boxes in it and its empty maximal spaces.
#[derive(Debug, PartialEq)]
pub struct Bin {
    spec: BinSpec,
    /// Height of the pile at each cell, row-major: `heights[y * l + x]`.
    heights: Vec<u16>,
    boxes: Vec<PlacedBox>,
    ems: EmsList,
    support: SupportGraph,
    packed_volume: u64,
}

/// A copy with room for the next placements: a search clones a bin to place one more box in
/// it, and a copy only as long as the original regrew each of its lists at the first push.
impl Clone for Bin {
    fn clone(&self) -> Self {
        Bin {
            spec: self.spec,
            heights: self.heights.clone(),
            boxes: super::roomy(&self.boxes),
            ems: self.ems.clone(),
            support: self.support.clone(),
            packed_volume: self.packed_volume,
        }
    }
}

impl Bin {
    pub fn new(spec: BinSpec) -> Self {
        Bin {
            spec,
            heights: vec![0; spec.l as usize * spec.w as usize],
            boxes: Vec::new(),
            ems: EmsList::new(spec.l, spec.w, spec.h),
            support: SupportGraph::default(),
            packed_volume: 0,
        }
    }

    pub fn spec(&self) -> BinSpec {
        self.spec
    }
    /// The height map, row-major (`[y * l + x]`).
    pub fn heights(&self) -> &[u16] {
        &self.heights
    }
    pub fn height_at(&self, x: u16, y: u16) -> u16 {
        self.heights[y as usize * self.spec.l as usize + x as usize]
    }
    pub fn boxes(&self) -> &[PlacedBox] {
        &self.boxes
    }
    /// The empty maximal spaces (in no particular order).
    pub fn ems_count(&self) -> usize {
        self.ems.len()
    }

    pub fn ems(&self) -> impl Iterator<Item = Ems> + '_ {
        self.ems.iter()
    }
    pub fn packed_volume(&self) -> u64 {
        self.packed_volume
    }
    pub fn utilization(&self) -> f64 {
        self.packed_volume as f64 / self.spec.volume() as f64
    }
    /// Height of the tallest stack.
    pub fn pile_height(&self) -> u16 {
        self.boxes.iter().map(|b| b.top()).max().unwrap_or(0)
    }

    /// The highest cell under the rectangle `[x, x+dx) × [y, y+dy)`: where a box dropped there lands.
    pub fn max_height(&self, x: u16, y: u16, dx: u16, dy: u16) -> u16 {
        let l = self.spec.l as usize;
        let (x, dx) = (x as usize, dx as usize);
        let mut m = 0u16;
        for row in y as usize..(y + dy) as usize {
            let s = &self.heights[row * l + x..row * l + x + dx];
            m = m.max(s.iter().fold(0u16, |a, &b| a.max(b)));
        }
        m
    }

    /// Where a box with the footprint `[x, x+dx) × [y, y+dy)` lands, as [`Bin::max_height`] gives
    /// it, read from the EMS instead of the footprint's cells: a search asks it for every
    /// candidate of every state, and a scan of the cells under a cage's footprint (hundreds of
    /// them) was a tenth of an MPC decision's instructions, where the EMS are a few dozen.
    ///
    /// Why it is the same number: let `m` be the highest cell under the footprint. Every EMS
    /// whose rectangle holds the footprint has its floor at or above `m` (an EMS's floor is the
    /// highest cell under all of its rectangle). The box footprint × `[m, ceiling)` is empty,
    /// so when `m` is under the ceiling it lies inside some maximal one, whose floor is then at
    /// most `m`: the lowest such floor is `m`. When `m` is the ceiling no EMS holds the footprint
    /// and the answer is the ceiling. The EMS are all the maximal spaces (see [`super::ems`]);
    /// the test `landing_heights_contacts_and_waste_from_the_ems_tops_and_lanes_are_the_scans`
    /// checks it on packed cages.
    pub fn landing_height(&self, x: u16, y: u16, dx: u16, dy: u16) -> u16 {
        self.ems.lowest_floor_over(x, y, x + dx, y + dy)
    }

    /// Wasted-space penalty of a box with footprint `fp` landing at `z` (in cells, not normalised).
    fn waste_cells(&self, fp: &Rect, z: u16) -> u64 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2; the footprint lies inside the height map.
                return unsafe { self.waste_cells_avx2(fp, z) };
            }
        }
        self.waste_cells_scan(fp, z)
    }

    fn waste_cells_scan(&self, fp: &Rect, z: u16) -> u64 {
        let l = self.spec.l as usize;
        let mut sum = 0u64;
        for row in fp.y0 as usize..fp.y1 as usize {
            let s = &self.heights[row * l + fp.x0 as usize..row * l + fp.x1 as usize];
            // Σ (z − h) as z·len − Σ h, the row's Σ h in a u32 so that it vectorises: a row
            // has at most 65,535 cells of at most 65,535 each, and 65,535² < 2³².
            let heights = s.iter().map(|&h| h as u32).sum::<u32>() as u64;
            sum += z as u64 * s.len() as u64 - heights;
        }
        sum
    }

    /// [`Bin::waste_cells`] with the footprint's columns summed eight at a time down its rows in
    /// 32-bit lanes, one reduction at the end instead of one per row (the policy's features ask
    /// it for every candidate: 4% of an MPC decision in `perf` with the row-by-row scan).
    /// Integers, so the same number; each lane adds at most `rows · ⌈columns / 8⌉` heights, and
    /// a footprint too large for that to fit 32 bits, or under 8 columns wide, takes the plain
    /// scan.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn waste_cells_avx2(&self, fp: &Rect, z: u16) -> u64 {
        use std::arch::x86_64::*;
        let l = self.spec.l as usize;
        let (x0, x1) = (fp.x0 as usize, fp.x1 as usize);
        let (y0, y1) = (fp.y0 as usize, fp.y1 as usize);
        let (dx, dy) = (x1 - x0, y1 - y0);
        let per_lane = dy as u64 * dx.div_ceil(8) as u64 * u16::MAX as u64;
        if dx < 8 || per_lane > u32::MAX as u64 {
            return self.waste_cells_scan(fp, z);
        }
        let full = dx / 8 * 8;
        // The last columns through the row's last 8, with the lanes already counted masked off.
        let rem = (dx - full) as i32;
        let keep = _mm256_cmpgt_epi32(
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
            _mm256_set1_epi32(7 - rem),
        );
        let row_sum = |row: usize, acc: __m256i| {
            let s = &self.heights[row * l + x0..row * l + x1];
            let mut acc = acc;
            let mut c = 0;
            while c < full {
                // SAFETY: `c + 8 ≤ dx`, so the 8 values read lie in `s`.
                let v = unsafe { _mm_loadu_si128(s.as_ptr().add(c) as *const __m128i) };
                acc = _mm256_add_epi32(acc, _mm256_cvtepu16_epi32(v));
                c += 8;
            }
            if rem > 0 {
                // SAFETY: `dx ≥ 8`, so `[dx − 8, dx)` lies in `s`.
                let v = unsafe { _mm_loadu_si128(s.as_ptr().add(dx - 8) as *const __m128i) };
                acc = _mm256_add_epi32(acc, _mm256_and_si256(_mm256_cvtepu16_epi32(v), keep));
            }
            acc
        };
        // Two sums, even and odd rows, so that the adds are two chains, not one.
        let (mut even, mut odd) = (_mm256_setzero_si256(), _mm256_setzero_si256());
        let mut row = y0;
        while row + 1 < y1 {
            even = row_sum(row, even);
            odd = row_sum(row + 1, odd);
            row += 2;
        }
        if row < y1 {
            even = row_sum(row, even);
        }
        // Both chains together still add at most `per_lane` a lane.
        let mut lanes = [0u32; 8];
        // SAFETY: `lanes` holds 8 u32.
        unsafe {
            _mm256_storeu_si256(
                lanes.as_mut_ptr() as *mut __m256i,
                _mm256_add_epi32(even, odd),
            );
        }
        let heights = lanes.iter().map(|&v| v as u64).sum::<u64>();
        z as u64 * (dx * dy) as u64 - heights
    }

    /// The rewards `placement` would earn, without placing it.
    pub fn rewards(&self, p: &Placement) -> Rewards {
        let v = self.spec.volume() as f64;
        Rewards {
            volume: p.volume() as f64 / v,
            waste: self.waste_cells(&p.footprint(), p.z) as f64 / v,
        }
    }

    /// All feasible placements of `parcel`: the 4 bottom corners of every EMS it fits in, for each
    /// allowed orientation, deduplicated, checked in full (and moved by the safety offset in the
    /// Realistic setting). At most `cfg.candidate_cap`, keeping the first by (z, y, x).
    pub fn candidates(&self, parcel: &Parcel, cfg: &PackConfig) -> CandidateSet {
        let sizes = cfg.orientations.of(parcel.dims);
        // (orientation, x, y) packed into one integer in that order, so that one comparison
        // sorts them as the tuples sort.
        let mut raw: Vec<u64> = Vec::with_capacity(self.ems.len() * 4 * sizes.as_slice().len());
        for e in self.ems.iter() {
            let [ex, ey, ez] = e.size();
            for (o, d) in sizes.iter().enumerate() {
                if d.l > ex || d.w > ey || d.h > ez {
                    continue;
                }
                let (xa, xb) = (e.x0, e.x1 - d.l);
                let (ya, yb) = (e.y0, e.y1 - d.w);
                for (x, y) in [(xa, ya), (xb, ya), (xa, yb), (xb, yb)] {
                    raw.push(((o as u64) << 32) | ((x as u64) << 16) | y as u64);
                }
            }
        }
        raw.sort_unstable();
        raw.dedup();
        let mut out: Vec<Placement> = Vec::with_capacity(raw.len());
        Scratch::with(|scratch| {
            if cfg.stability == StabilityRule::SupportPolygon {
                index_tops(&self.boxes, &mut scratch.by_top);
                scratch.indexed = true;
            }
            for &k in &raw {
                let (o, x, y) = ((k >> 32) as u8, (k >> 16) as u16, k as u16);
                if let Ok(p) =
                    self.evaluate(parcel, sizes.as_slice()[o as usize], o, x, y, cfg, scratch)
                {
                    out.push(p);
                }
            }
            // The index is this state's.
            scratch.indexed = false;
        });
        // The key packed into one integer orders as the tuple does, so the sort makes the same
        // moves (and keeps the same one of equal keys), with one comparison each.
        out.sort_unstable_by_key(|p| {
            let (z, y, x, o) = p.sort_key();
            ((z as u64) << 48) | ((y as u64) << 32) | ((x as u64) << 16) | o as u64
        });
        // A safety offset can move two corners onto the same spot: keep one. Equal (x, y,
        // orientation) means equal z, so duplicates are neighbours in this order.
        out.dedup_by_key(|p| (p.x, p.y, p.orientation));
        let feasible = out.len();
        let truncated = feasible > cfg.candidate_cap;
        out.truncate(cfg.candidate_cap);
        CandidateSet {
            placements: out,
            feasible,
            truncated,
        }
    }

    /// Checks one placement of `parcel` with its min corner at `(x, y)` in `orientation`, as a
    /// top-down drop; in the Realistic setting it may come back moved by the safety offset.
    pub fn check(
        &self,
        parcel: &Parcel,
        x: u16,
        y: u16,
        orientation: u8,
        cfg: &PackConfig,
    ) -> Result<Placement, Infeasible> {
        let sizes = cfg.orientations.of(parcel.dims);
        let d = *sizes
            .as_slice()
            .get(orientation as usize)
            .ok_or(Infeasible::BadOrientation(orientation))?;
        Scratch::with(|scratch| self.evaluate(parcel, d, orientation, x, y, cfg, scratch))
    }

    #[allow(clippy::too_many_arguments)]
    fn evaluate(
        &self,
        parcel: &Parcel,
        d: Dims,
        orientation: u8,
        mut x: u16,
        mut y: u16,
        cfg: &PackConfig,
        scratch: &mut Scratch,
    ) -> Result<Placement, Infeasible> {
        let spec = self.spec;
        if x as u32 + d.l as u32 > spec.l as u32 || y as u32 + d.w as u32 > spec.w as u32 {
            return Err(Infeasible::OutOfBounds);
        }
        let mut offset = [0i16; 2];
        let grasp = grasp_in(parcel, d);
        if cfg.setting == Setting::Realistic {
            let shift = wall_shift(x, y, grasp, &cfg.gripper, &spec)
                .ok_or(Infeasible::GripperOutsideCage)?;
            if shift != [0, 0] {
                let nx = x as i32 + shift[0];
                let ny = y as i32 + shift[1];
                if nx < 0
                    || ny < 0
                    || nx + d.l as i32 > spec.l as i32
                    || ny + d.w as i32 > spec.w as i32
                {
                    return Err(Infeasible::GripperOutsideCage);
                }
                x = nx as u16;
                y = ny as u16;
                offset = [shift[0] as i16, shift[1] as i16];
            }
        }
        let z = self.landing_height(x, y, d.l, d.w);
        if z as u32 + d.h as u32 > spec.h as u32 {
            return Err(Infeasible::TooTall);
        }
        let p = Placement {
            x,
            y,
            z,
            dx: d.l,
            dy: d.w,
            dz: d.h,
            orientation,
            offset,
        };
        if cfg.setting == Setting::Realistic && !self.gripper_clear(&p, grasp, cfg) {
            return Err(Infeasible::GripperHitsNeighbour);
        }
        if !self.stable(&p, cfg.stability, scratch) {
            return Err(Infeasible::Unstable);
        }
        Ok(p)
    }

    /// No cell under the gripper, outside the parcel's own footprint, stands above its top.
    /// Each row's cells are read as at most two runs, left and right of the footprint, each
    /// reduced by its highest cell: the same answer as asking cell by cell
    /// ([`Self::gripper_clear_scan`], the test's reference), without the footprint's cells,
    /// which the gripper mostly covers. Cell by cell it was 18% of a Realistic `mpc` decision
    /// in `perf` (docs/lab/2026-12-24-results.md, "Stop 48").
    fn gripper_clear(&self, p: &Placement, grasp: [f32; 2], cfg: &PackConfig) -> bool {
        let g = gripper_cells(p.x, p.y, grasp, &cfg.gripper, &self.spec);
        let fp = p.footprint();
        let top = p.z + p.dz;
        let l = self.spec.l as usize;
        if g.x0 >= g.x1 || g.y0 >= g.y1 {
            return true; // no cell under the gripper (as the scan finds none)
        }
        // `gripper_cells` clips the span to the cage, so it starts at 0 or more.
        let (gx0, gx1) = (g.x0 as usize, g.x1 as usize);
        // The footprint's columns, clipped to the gripper's (not empty, so `clamp` holds).
        let (fx0, fx1) = (
            fp.x0.clamp(g.x0, g.x1) as usize,
            fp.x1.clamp(g.x0, g.x1) as usize,
        );
        let above = |cells: &[u16]| cells.iter().copied().max().is_some_and(|h| h > top);
        (g.y0..g.y1).all(|row| {
            let line = &self.heights[row as usize * l..(row as usize + 1) * l];
            if row >= fp.y0 && row < fp.y1 && fx0 < fx1 {
                !above(&line[gx0..fx0]) && !above(&line[fx1..gx1])
            } else {
                !above(&line[gx0..gx1])
            }
        })
    }

    /// [`Self::gripper_clear`] asked cell by cell.
    #[cfg(test)]
    fn gripper_clear_scan(&self, p: &Placement, grasp: [f32; 2], cfg: &PackConfig) -> bool {
        let g = gripper_cells(p.x, p.y, grasp, &cfg.gripper, &self.spec);
        let fp = p.footprint();
        let top = p.z + p.dz;
        let l = self.spec.l as usize;
        for row in g.y0..g.y1 {
            let inside_rows = row >= fp.y0 && row < fp.y1;
            let line = &self.heights[row as usize * l..(row as usize + 1) * l];
            for col in g.x0..g.x1 {
                if inside_rows && col >= fp.x0 && col < fp.x1 {
                    continue;
                }
                if line[col as usize] > top {
                    return false;
                }
            }
        }
        true
    }

    fn stable(&self, p: &Placement, rule: StabilityRule, scratch: &mut Scratch) -> bool {
        if p.z == 0 {
            return true;
        }
        match rule {
            StabilityRule::None => true,
            StabilityRule::AreaCorners => {
                let l = self.spec.l as usize;
                let mut supported = 0u32;
                for row in p.y as usize..(p.y + p.dy) as usize {
                    let s = &self.heights[row * l + p.x as usize..row * l + (p.x + p.dx) as usize];
                    supported += s.iter().filter(|&&h| h == p.z).count() as u32;
                }
                let (x1, y1) = (p.x + p.dx - 1, p.y + p.dy - 1);
                let corners = [(p.x, p.y), (x1, p.y), (p.x, y1), (x1, y1)]
                    .iter()
                    .filter(|&&(cx, cy)| self.height_at(cx, cy) == p.z)
                    .count() as u32;
                area_corners_stable(supported, p.dx as u32 * p.dy as u32, corners)
            }
            StabilityRule::SupportPolygon => {
                self.supported(p.footprint(), p.z, p.volume() as f64, scratch)
            }
        }
    }

    /// The support-polygon rule for a box of `mass` over `footprint` landing at `z`; leaves its
    /// contacts, support polygon and load increments in `scratch`.
    fn supported(&self, footprint: Rect, z: u16, mass: f64, scratch: &mut Scratch) -> bool {
        if scratch.indexed {
            contacts_at(
                &self.boxes,
                &scratch.by_top,
                footprint,
                z,
                &mut scratch.contacts,
            );
        } else {
            contacts_under(&self.boxes, footprint, z, &mut scratch.contacts);
        }
        self.support.check(
            &self.boxes,
            footprint,
            mass,
            &scratch.contacts,
            &mut scratch.hull,
            &mut scratch.hull_scratch,
            &mut scratch.deltas,
            &mut scratch.pending,
        )
    }

    /// Places `parcel` as `p` (a placement from [`Bin::candidates`] or [`Bin::check`]) and returns
    /// the rewards it earned.
    pub fn place(&mut self, parcel: &Parcel, p: &Placement) -> Rewards {
        let rewards = self.rewards(p);
        let placed = PlacedBox {
            parcel: parcel.seq,
            x: p.x,
            y: p.y,
            z: p.z,
            dx: p.dx,
            dy: p.dy,
            dz: p.dz,
        };
        Scratch::with(|scratch| {
            // Commit the load this box passes down (computed the same way the rule checks it).
            self.supported(placed.footprint(), p.z, placed.volume() as f64, scratch);
            self.support
                .push(&placed, &scratch.contacts, &scratch.hull, &scratch.deltas);
        });
        let l = self.spec.l as usize;
        let top = placed.top();
        for row in p.y as usize..(p.y + p.dy) as usize {
            self.heights[row * l + p.x as usize..row * l + (p.x + p.dx) as usize].fill(top);
        }
        self.ems
            .subtract_column(p.x, p.y, p.x + p.dx, p.y + p.dy, top);
        self.boxes.push(placed);
        self.packed_volume += placed.volume();
        rewards
    }

    /// Validates and places; the error says why the placement is not valid.
    pub fn try_place(
        &mut self,
        parcel: &Parcel,
        x: u16,
        y: u16,
        orientation: u8,
        cfg: &PackConfig,
    ) -> Result<(Placement, Rewards), Infeasible> {
        let p = self.check(parcel, x, y, orientation, cfg)?;
        let r = self.place(parcel, &p);
        Ok((p, r))
    }
}

/// Sums of a height map over any rectangle, from its summed-area table: entry `(x, y)` holds the
/// sum of the cells `[0, x) × [0, y)`. Integers, so a footprint's sum is the scan's exactly. For
/// the scan of every grid position; a state's few dozen candidates scan their footprints instead
/// (the table cost more, `perf` 8.6% against 4.4%).
pub(crate) struct HeightSums {
    l1: usize,
    table: Vec<u64>,
}

impl HeightSums {
    pub(crate) fn of(bin: &Bin) -> Self {
        let (l, w) = (bin.spec.l as usize, bin.spec.w as usize);
        let l1 = l + 1;
        let mut table = vec![0u64; l1 * (w + 1)];
        for y in 0..w {
            let mut row = 0u64;
            for x in 0..l {
                row += bin.heights[y * l + x] as u64;
                table[(y + 1) * l1 + x + 1] = table[y * l1 + x + 1] + row;
            }
        }
        HeightSums { l1, table }
    }

    /// The sum of the heights over `[x0, x1) × [y0, y1)`.
    pub(crate) fn over(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> u64 {
        let at = |x: usize, y: usize| self.table[y * self.l1 + x];
        at(x1, y1) + at(x0, y0) - at(x0, y1) - at(x1, y0)
    }
}

/// Buffers of the stability check, kept per thread between calls: a search checks thousands of
/// placements a decision, and fresh buffers grew by reallocation in every one.
#[derive(Default)]
struct Scratch {
    contacts: Vec<Contact>,
    hull: Polygon,
    hull_scratch: HullScratch,
    deltas: Vec<LoadDelta>,
    pending: Vec<LoadDelta>,
    /// While [`Bin::candidates`] checks one state's placements (`indexed`): its boxes'
    /// `(top << 32) | index` sorted, so that the contacts at a height are found without reading
    /// every box.
    by_top: Vec<u64>,
    indexed: bool,
}

impl Scratch {
    /// Runs `f` with this thread's buffers (each use clears what it fills).
    fn with<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
        thread_local! {
            static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
        }
        SCRATCH.with(|s| f(&mut s.borrow_mut()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::{Gripper, OrientationSet, verify};

    fn cfg(bin: BinSpec, rule: StabilityRule) -> PackConfig {
        PackConfig {
            stability: rule,
            ..PackConfig::for_bin(bin)
        }
    }

    fn parcel(seq: u32, l: u16, w: u16, h: u16) -> Parcel {
        Parcel::new(seq, Dims::new(l, w, h))
    }

    const B20: BinSpec = BinSpec {
        l: 20,
        w: 10,
        h: 20,
    };

    /// Places boxes at fixed spots, checking each placement is valid.
    fn build(c: &PackConfig, boxes: &[(u16, u16, u16, u16, u16)]) -> (Bin, Vec<Parcel>) {
        let mut bin = Bin::new(c.bin);
        let mut ps = Vec::new();
        for (i, &(x, y, l, w, h)) in boxes.iter().enumerate() {
            let p = parcel(i as u32, l, w, h);
            bin.try_place(&p, x, y, 0, c)
                .unwrap_or_else(|e| panic!("box {i}: {e}"));
            ps.push(p);
        }
        (bin, ps)
    }

    #[test]
    fn bridge_over_two_equal_stacks_is_stable() {
        for rule in [StabilityRule::SupportPolygon, StabilityRule::AreaCorners] {
            let c = cfg(B20, rule);
            let (bin, _) = build(&c, &[(0, 0, 4, 10, 5), (6, 0, 4, 10, 5)]);
            let p = bin
                .check(&parcel(9, 10, 10, 3), 0, 0, 0, &c)
                .expect("bridge is stable");
            assert_eq!(p.z, 5);
        }
    }

    #[test]
    fn overhang_tips() {
        for rule in [StabilityRule::SupportPolygon, StabilityRule::AreaCorners] {
            let c = cfg(B20, rule);
            let (bin, _) = build(&c, &[(0, 0, 4, 10, 5)]);
            assert_eq!(
                bin.check(&parcel(9, 10, 10, 3), 0, 0, 0, &c),
                Err(Infeasible::Unstable),
                "{rule}"
            );
        }
        // Without a rule the same overhang is allowed.
        let c = cfg(B20, StabilityRule::None);
        let (bin, _) = build(&c, &[(0, 0, 4, 10, 5)]);
        assert!(bin.check(&parcel(9, 10, 10, 3), 0, 0, 0, &c).is_ok());
    }

    #[test]
    fn load_on_an_edge_tips_the_stack_below() {
        let c = cfg(B20, StabilityRule::SupportPolygon);
        // A on the floor, B overhangs A's right edge but its own centre (x = 9) is inside A's
        // shrunk contact patch [4.3, 9.7].
        let (bin, _) = build(&c, &[(0, 0, 10, 10, 2), (4, 0, 10, 10, 2)]);
        // C rests on B alone, far right: C itself is stable on B ...
        let top = parcel(2, 5, 10, 2);
        let r = bin.check(&top, 9, 0, 0, &c);
        // ... but B with C's load has its centre of mass at x = 9.83, outside [4.3, 9.7].
        assert_eq!(r, Err(Infeasible::Unstable));
        // The area rule looks only at C's own support, so it accepts it.
        let ca = cfg(B20, StabilityRule::AreaCorners);
        assert!(bin.check(&top, 9, 0, 0, &ca).is_ok());
        // A lighter box nearer B's centre keeps the stack up.
        let small = parcel(2, 2, 10, 1);
        assert!(bin.check(&small, 8, 0, 0, &c).is_ok());
    }

    fn realistic() -> PackConfig {
        PackConfig {
            setting: Setting::Realistic,
            ..PackConfig::default()
        }
    }

    #[test]
    fn gripper_at_the_wall_is_moved_by_the_minimal_offset() {
        let c = realistic();
        let bin = Bin::new(c.bin);
        let p = parcel(0, 10, 10, 10);
        // Grasp at the centre (5, 5): the 20×20 gripper spans [-5, 15); it must start at 5.
        let placed = bin.check(&p, 0, 0, 0, &c).unwrap();
        assert_eq!((placed.x, placed.y, placed.offset), (10, 10, [10, 10]));
        // One cell less would not do, and the far wall shifts the other way.
        assert!(bin.check(&p, 10, 10, 0, &c).unwrap().offset == [0, 0]);
        let far = bin.check(&p, 84, 70, 0, &c).unwrap();
        assert_eq!((far.x, far.y, far.offset), (74, 60, [-10, -10]));
        // An off-centre grasp point moves the gripper with it.
        let mut q = p.clone();
        q.grasp = Some([2.0, 5.0]);
        assert_eq!(bin.check(&q, 0, 10, 0, &c).unwrap().x, 13);
        // The offset is re-checked in full: landing height follows the new spot.
        let mut bin2 = Bin::new(c.bin);
        bin2.try_place(&parcel(1, 30, 30, 7), 10, 10, 0, &c)
            .unwrap();
        let moved = bin2.check(&p, 0, 0, 0, &c).unwrap();
        assert_eq!((moved.x, moved.y, moved.z), (10, 10, 7));
    }

    #[test]
    fn the_gripper_check_by_runs_of_a_row_is_the_check_cell_by_cell() {
        // Seeded piles in the cage, Realistic; after each placement, parcels smaller and larger
        // than the 20 × 20 gripper, grasped at the centre and off it, at every spot a grid of
        // positions reaches (the gripper's cells clipped at the walls too), for two grippers.
        let c = realistic();
        let small = PackConfig {
            gripper: Gripper {
                size_x: 3,
                size_y: 2,
                margin: 0,
            },
            ..c
        };
        let mut seed = 0x51ed_2701_9e37_79b9u64;
        let mut next = |n: u64| {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 33) % n
        };
        let mut bin = Bin::new(c.bin);
        let (mut clear, mut blocked) = (0, 0);
        for i in 0..40 {
            let [a, b, h] = [(); 3].map(|_| 4 + next(30) as u16);
            let set = bin.candidates(&parcel(i, a, b, h), &c);
            if let Some(&pick) = set.placements.get(next(set.len().max(1) as u64) as usize) {
                bin.place(&parcel(i, a, b, h), &pick);
            }
            for (l, w) in [(6, 9), (20, 20), (35, 12)] {
                for grasp in [[l as f32 / 2.0, w as f32 / 2.0], [1.5, w as f32 - 2.0]] {
                    for y in (0..=c.bin.w - w).step_by(7) {
                        for x in (0..=c.bin.l - l).step_by(5) {
                            let z = bin.landing_height(x, y, l, w);
                            let p = Placement {
                                x,
                                y,
                                z,
                                dx: l,
                                dy: w,
                                dz: 5,
                                orientation: 0,
                                offset: [0, 0],
                            };
                            // The cage's 20 × 20 gripper, and one narrower than most parcels.
                            for g in [c, small] {
                                let by_runs = bin.gripper_clear(&p, grasp, &g);
                                let by_cells = bin.gripper_clear_scan(&p, grasp, &g);
                                assert_eq!(by_runs, by_cells, "{p:?} {:?}", g.gripper);
                                if by_runs { clear += 1 } else { blocked += 1 }
                            }
                        }
                    }
                }
            }
        }
        // Both answers were asked for, many times.
        assert!(
            clear > 1000 && blocked > 1000,
            "{clear} clear, {blocked} blocked"
        );
    }

    #[test]
    fn gripper_that_would_hit_a_taller_neighbour_is_rejected() {
        let c = realistic();
        let mut bin = Bin::new(c.bin);
        bin.try_place(&parcel(0, 10, 10, 50), 30, 30, 0, &c)
            .unwrap();
        let small = parcel(1, 10, 10, 10);
        // Gripper centred at (45, 35) covers x in [35, 55): over the 50-high stack at [30, 40).
        assert_eq!(
            bin.check(&small, 40, 30, 0, &c),
            Err(Infeasible::GripperHitsNeighbour)
        );
        // Far enough away it is fine.
        assert!(bin.check(&small, 46, 30, 0, &c).is_ok());
        // A parcel as tall as the neighbour clears it.
        assert!(bin.check(&parcel(2, 10, 10, 50), 40, 30, 0, &c).is_ok());
    }

    #[test]
    fn candidates_are_sorted_capped_and_valid() {
        let c = PackConfig {
            candidate_cap: 5,
            ..Default::default()
        };
        let mut bin = Bin::new(c.bin);
        bin.try_place(&parcel(0, 30, 20, 10), 0, 0, 0, &c).unwrap();
        let set = bin.candidates(&parcel(1, 20, 10, 5), &c);
        assert!(set.truncated && set.feasible > 5 && set.len() == 5);
        let keys: Vec<_> = set.placements.iter().map(|p| p.sort_key()).collect();
        let mut sorted = keys.clone();
        sorted.sort();
        assert_eq!(keys, sorted);
        assert_eq!(set.placements[0].z, 0);
    }

    #[test]
    fn landing_heights_contacts_and_waste_from_the_ems_tops_and_lanes_are_the_scans() {
        // Irregular piles: parcels of seeded sizes, each placed at a seeded one of its
        // candidates, in a small bin and in the cage; after every placement every footprint of a
        // few sizes is checked at every position.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = |n: u64| {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 33) % n
        };
        for (c, sizes, parcels) in [
            (
                cfg(BinSpec { l: 12, w: 9, h: 14 }, StabilityRule::None),
                5,
                60,
            ),
            (PackConfig::default(), 30, 40),
        ] {
            let mut bin = Bin::new(c.bin);
            let (l, w) = (c.bin.l, c.bin.w);
            // Enough EMS that the vector path of the scan runs, with a tail.
            let mut most_ems = 0;
            for i in 0..parcels {
                let [a, b, h] = [(); 3].map(|_| 1 + next(sizes) as u16);
                let p = parcel(i, a, b, h);
                let set = bin.candidates(&p, &c);
                if set.is_empty() {
                    continue;
                }
                let pick = set.placements[next(set.len() as u64) as usize];
                // Each candidate's waste from the lanes and its contacts found through the
                // index of tops are the plain scans'.
                let mut by_top = Vec::new();
                index_tops(bin.boxes(), &mut by_top);
                let (mut all, mut indexed) = (Vec::new(), Vec::new());
                for q in &set.placements {
                    let (fp, z) = (q.footprint(), q.z);
                    assert_eq!(
                        bin.waste_cells(&fp, z),
                        bin.waste_cells_scan(&fp, z),
                        "{q:?}"
                    );
                    contacts_under(bin.boxes(), fp, z, &mut all);
                    contacts_at(bin.boxes(), &by_top, fp, z, &mut indexed);
                    assert_eq!(all, indexed, "contacts under {q:?}");
                }
                bin.place(&p, &pick);
                most_ems = most_ems.max(bin.ems_count());
                for (dx, dy) in [(1, 1), (2, 3), (l / 3, w / 4), (l / 2, w / 2), (l, w)] {
                    for y in 0..=w - dy {
                        for x in 0..=l - dx {
                            assert_eq!(
                                bin.landing_height(x, y, dx, dy),
                                bin.max_height(x, y, dx, dy),
                                "{dx}x{dy} at ({x}, {y}) after {} boxes",
                                bin.boxes().len()
                            );
                        }
                    }
                }
            }
            assert!(bin.boxes().len() > 10, "{} boxes", bin.boxes().len());
            assert!(most_ems > 20, "at most {most_ems} EMS");
        }
    }

    #[test]
    fn rewards_measure_volume_and_wasted_space() {
        let c = cfg(
            BinSpec {
                l: 10,
                w: 10,
                h: 10,
            },
            StabilityRule::None,
        );
        let mut bin = Bin::new(c.bin);
        bin.try_place(&parcel(0, 5, 10, 4), 0, 0, 0, &c).unwrap();
        // A 10×10×1 slab on top of it leaves 5×10×4 = 200 cells unreachable below it.
        let (_, r) = bin.try_place(&parcel(1, 10, 10, 1), 0, 0, 0, &c).unwrap();
        assert!((r.volume - 0.1).abs() < 1e-12);
        assert!((r.waste - 0.2).abs() < 1e-12);
        assert!((bin.utilization() - 0.3).abs() < 1e-12);
    }

    #[test]
    fn six_orientations_reach_more_placements() {
        let bin_spec = BinSpec { l: 10, w: 10, h: 3 };
        let mut c = cfg(bin_spec, StabilityRule::None);
        let tall = parcel(0, 2, 2, 8);
        assert!(Bin::new(bin_spec).candidates(&tall, &c).is_empty());
        c.orientations = OrientationSet::All;
        let set = Bin::new(bin_spec).candidates(&tall, &c);
        assert!(!set.is_empty() && set.placements.iter().all(|p| p.dz <= 3));
    }

    /// A placed box of parcel `parcel` at (x, y, z) with extent (dx, dy, dz).
    fn boxed(parcel: u32, [x, y, z]: [u16; 3], [dx, dy, dz]: [u16; 3]) -> PlacedBox {
        PlacedBox {
            parcel,
            x,
            y,
            z,
            dx,
            dy,
            dz,
        }
    }

    /// Whether `verify` reports a violation of `rule` for `placed`.
    fn breaks(c: &PackConfig, placed: &[(PlacedBox, &Parcel)], rule: &str) -> bool {
        verify(c, placed).violations.iter().any(|v| v.rule == rule)
    }

    #[test]
    fn verifier_catches_what_the_engine_forbids() {
        let c = cfg(B20, StabilityRule::SupportPolygon);
        let a = parcel(0, 4, 10, 5);
        let top = parcel(1, 10, 10, 3);
        let base = boxed(0, [0, 0, 0], [4, 10, 5]);
        let overhang = [(base, &a), (boxed(1, [0, 0, 5], [10, 10, 3]), &top)];
        let r = verify(&c, &overhang);
        assert_eq!(r.violations.len(), 1);
        assert_eq!(r.violations[0].rule, "stability");
        let floating = [(boxed(1, [0, 0, 2], [10, 10, 3]), &top)];
        assert_eq!(verify(&c, &floating).violations[0].rule, "support");
        let overlap = [(base, &a), (boxed(0, [2, 0, 0], [4, 10, 5]), &a)];
        assert!(breaks(&c, &overlap, "overlap"));
        let wrong_size = [(boxed(0, [0, 0, 0], [5, 10, 4]), &a)];
        assert!(breaks(&c, &wrong_size, "orientation"));
        let outside = [(boxed(0, [18, 0, 0], [4, 10, 5]), &a)];
        assert!(breaks(&c, &outside, "bounds"));
        // Load passing: the edge-load case from above.
        let (b0, b1, b2) = (
            parcel(0, 10, 10, 2),
            parcel(1, 10, 10, 2),
            parcel(2, 5, 10, 2),
        );
        let tipping = [
            (boxed(0, [0, 0, 0], [10, 10, 2]), &b0),
            (boxed(1, [4, 0, 2], [10, 10, 2]), &b1),
            (boxed(2, [9, 0, 4], [5, 10, 2]), &b2),
        ];
        let r = verify(&c, &tipping);
        assert_eq!(r.violations.len(), 1, "{:?}", r.violations);
        assert!(r.violations[0].detail.contains("tips box 1"));
        // Realistic envelope.
        let rc = realistic();
        let small = parcel(0, 10, 10, 10);
        let at_wall = [(boxed(0, [0, 0, 0], [10, 10, 10]), &small)];
        assert_eq!(verify(&rc, &at_wall).violations[0].rule, "envelope");
        let _ = Gripper::default();
    }
}
