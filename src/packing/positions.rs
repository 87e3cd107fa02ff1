//! Other ways to enumerate placements, for the heuristics that the literature defines over them:
//! per EMS corner (keeping which EMS a placement came from) and over every grid position.

use super::bin::{Bin, HeightSums, Placement};
use super::config::{PackConfig, Setting};
use super::ems::Ems;
use super::envelope::{grasp_in, wall_shift};
use crate::parcel::Parcel;

/// One placement reached from a corner of an EMS.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmsPlacement {
    pub ems: Ems,
    /// 0 = bottom-left (x0, y0), 1 = (x1 − dx, y0), 2 = (x0, y1 − dy), 3 = (x1 − dx, y1 − dy).
    pub corner: u8,
    pub placement: Placement,
}

/// A grid position with its landing height, before the full check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Position {
    pub x: u16,
    pub y: u16,
    /// Where the parcel lands: the highest cell under its footprint.
    pub z: u16,
    pub orientation: u8,
    pub dx: u16,
    pub dy: u16,
    pub dz: u16,
    /// Sum of the height map under the footprint.
    pub height_sum: u64,
}

/// Sliding-window maximum of `v` with window `k` (`v.len() − k + 1` outputs), monotone deque.
fn sliding_max(v: &[u16], k: usize, out: &mut Vec<u16>) {
    out.clear();
    let mut dq: std::collections::VecDeque<usize> =
        std::collections::VecDeque::with_capacity(k + 1);
    for (i, &x) in v.iter().enumerate() {
        while dq.back().is_some_and(|&j| v[j] <= x) {
            dq.pop_back();
        }
        dq.push_back(i);
        if dq.front().is_some_and(|&j| j + k <= i) {
            dq.pop_front();
        }
        if i + 1 >= k {
            out.push(v[*dq.front().expect("deque holds i")]);
        }
    }
}

impl Bin {
    /// Visits every feasible placement reached from an EMS corner, EMS by EMS in (z, y, x) order
    /// when `sorted`, corners in the order of [`EmsPlacement::corner`] (only the bottom-left one
    /// with `bottom_left_only`), orientations in order. Not deduplicated: the same spot can come
    /// from several EMS. `visit` returns false to stop.
    pub fn ems_placements(
        &self,
        parcel: &Parcel,
        cfg: &PackConfig,
        sorted: bool,
        bottom_left_only: bool,
        mut visit: impl FnMut(&EmsPlacement) -> bool,
    ) {
        let mut list: Vec<Ems> = self.ems().collect();
        if sorted {
            list.sort_unstable_by_key(|e| (e.z0, e.y0, e.x0, e.x1, e.y1));
        }
        let sizes = cfg.orientations.of(parcel.dims);
        for e in list {
            let [ex, ey, ez] = e.size();
            let corners = if bottom_left_only { 1 } else { 4 };
            for corner in 0..corners {
                for (o, d) in sizes.iter().enumerate() {
                    if d.l > ex || d.w > ey || d.h > ez {
                        continue;
                    }
                    let x = if corner % 2 == 0 { e.x0 } else { e.x1 - d.l };
                    let y = if corner < 2 { e.y0 } else { e.y1 - d.w };
                    if let Ok(p) = self.check(parcel, x, y, o as u8, cfg)
                        && !visit(&EmsPlacement {
                            ems: e,
                            corner,
                            placement: p,
                        })
                    {
                        return;
                    }
                }
            }
        }
    }

    /// Every grid position of every allowed orientation where the parcel would stay under the
    /// ceiling, with its landing height and the height-map sum under it. In the Realistic
    /// setting, positions whose gripper would need the safety offset are left out: the offset
    /// moves them onto another position of the scan.
    pub fn positions(&self, parcel: &Parcel, cfg: &PackConfig) -> Vec<Position> {
        let spec = self.spec();
        let (l, w) = (spec.l as usize, spec.w as usize);
        let heights = self.heights();
        let sums = HeightSums::of(self);
        let mut out = Vec::new();
        let mut rowmax: Vec<Vec<u16>> = Vec::with_capacity(w);
        let mut buf = Vec::new();
        let mut col: Vec<u16> = Vec::with_capacity(w);
        let mut colmax = Vec::new();
        for (o, d) in cfg.orientations.of(parcel.dims).iter().enumerate() {
            let (dx, dy) = (d.l as usize, d.w as usize);
            if dx > l || dy > w || d.h > spec.h {
                continue;
            }
            rowmax.clear();
            for y in 0..w {
                sliding_max(&heights[y * l..(y + 1) * l], dx, &mut buf);
                rowmax.push(buf.clone());
            }
            let grasp = grasp_in(parcel, *d);
            for x in 0..=(l - dx) {
                col.clear();
                col.extend(rowmax.iter().map(|r| r[x]));
                sliding_max(&col, dy, &mut colmax);
                for (y, &z) in colmax.iter().enumerate() {
                    if z + d.h > spec.h {
                        continue;
                    }
                    if cfg.setting == Setting::Realistic
                        && wall_shift(x as u16, y as u16, grasp, &cfg.gripper, &spec)
                            != Some([0, 0])
                    {
                        continue;
                    }
                    let height_sum = sums.over(x, y, x + dx, y + dy);
                    out.push(Position {
                        x: x as u16,
                        y: y as u16,
                        z,
                        orientation: o as u8,
                        dx: d.l,
                        dy: d.w,
                        dz: d.h,
                        height_sum,
                    });
                }
            }
        }
        out
    }

    /// The feasible placement among `positions` with the lowest `key`, checking in key order.
    pub fn best_position<K: Ord>(
        &self,
        parcel: &Parcel,
        cfg: &PackConfig,
        positions: &[Position],
        key: impl Fn(&Position) -> K,
    ) -> Option<(Position, Placement)> {
        let mut order: Vec<(K, usize)> = positions
            .iter()
            .enumerate()
            .map(|(i, p)| (key(p), i))
            .collect();
        order.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
        order.into_iter().find_map(|(_, i)| {
            let p = positions[i];
            self.check(parcel, p.x, p.y, p.orientation, cfg)
                .ok()
                .map(|pl| (p, pl))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::BinSpec;
    use crate::parcel::Dims;

    #[test]
    fn sliding_max_matches_brute_force() {
        let v = [3u16, 1, 4, 1, 5, 9, 2, 6, 5, 3];
        let mut out = Vec::new();
        for k in 1..=v.len() {
            sliding_max(&v, k, &mut out);
            let brute: Vec<u16> = v.windows(k).map(|w| *w.iter().max().unwrap()).collect();
            assert_eq!(out, brute);
        }
    }

    #[test]
    fn positions_land_where_the_engine_lands() {
        let cfg = PackConfig::for_bin(BinSpec { l: 12, w: 9, h: 20 });
        let mut bin = Bin::new(cfg.bin);
        bin.try_place(&Parcel::new(0, Dims::new(5, 4, 3)), 0, 0, 0, &cfg)
            .unwrap();
        bin.try_place(&Parcel::new(1, Dims::new(3, 6, 7)), 7, 2, 0, &cfg)
            .unwrap();
        let p = Parcel::new(2, Dims::new(4, 3, 2));
        let pos = bin.positions(&p, &cfg);
        assert_eq!(
            pos.len(),
            (12 - 4 + 1) * (9 - 3 + 1) + (12 - 3 + 1) * (9 - 4 + 1)
        );
        for q in &pos {
            assert_eq!(q.z, bin.max_height(q.x, q.y, q.dx, q.dy));
            let brute: u64 = (q.y..q.y + q.dy)
                .flat_map(|y| (q.x..q.x + q.dx).map(move |x| (x, y)))
                .map(|(x, y)| bin.height_at(x, y) as u64)
                .sum();
            assert_eq!(q.height_sum, brute);
        }
    }
}
