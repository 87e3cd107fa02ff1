//! The bin: height map, placed boxes, empty maximal spaces, candidates and placement.

use super::config::{PackConfig, Setting, StabilityRule};
use super::ems::{Ems, EmsList};
use super::envelope::{grasp_in, gripper_cells, wall_shift};
use super::geometry::{HullScratch, Polygon, Rect};
pub use super::placement::{Infeasible, PlacedBox, Placement, Rewards};
use super::stability::{
    Contact, LoadDelta, SupportGraph, area_corners_stable, contacts_at, contacts_under, index_tops,
};
use crate::packing::BinSpec;
use crate::parcel::{Dims, Parcel};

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
        let placed = PlacedBox::at(parcel.seq, p);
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
mod tests;
