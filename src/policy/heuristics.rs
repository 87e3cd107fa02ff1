//! The heuristic baselines the paper and PCT compare against, each as a rule that ranks the
//! placements of the current parcel. Scores are "higher is better"; a rule that minimises a cost
//! scores its negative.

use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::packing::{Bin, PackConfig, Placement, Position};
use crate::parcel::{Dims, Parcel};

/// A placement with the score a rule gave it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    pub placement: Placement,
    pub score: f64,
}

/// The heuristic rules, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HeuristicKind {
    Lsah,
    OnlineBph,
    Macs,
    Dbl,
    Hm,
    BrRule,
    Random,
    FirstFit,
}

impl HeuristicKind {
    pub const ALL: [HeuristicKind; 8] = [
        HeuristicKind::Lsah,
        HeuristicKind::OnlineBph,
        HeuristicKind::Macs,
        HeuristicKind::Dbl,
        HeuristicKind::Hm,
        HeuristicKind::BrRule,
        HeuristicKind::Random,
        HeuristicKind::FirstFit,
    ];

    pub fn name(self) -> &'static str {
        match self {
            HeuristicKind::Lsah => "lsah",
            HeuristicKind::OnlineBph => "onlinebph",
            HeuristicKind::Macs => "macs",
            HeuristicKind::Dbl => "dbl",
            HeuristicKind::Hm => "hm",
            HeuristicKind::BrRule => "br-rule",
            HeuristicKind::Random => "random",
            HeuristicKind::FirstFit => "first-fit",
        }
    }
}

impl FromStr for HeuristicKind {
    type Err = ();
    fn from_str(s: &str) -> Result<Self, ()> {
        HeuristicKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or(())
    }
}

/// One heuristic, ready to rank placements.
pub struct Heuristic {
    pub kind: HeuristicKind,
    rng: ChaCha8Rng,
    /// Sizes of the item types known from training data (for `br-rule`).
    known: Vec<Dims>,
}

impl Heuristic {
    pub fn new(kind: HeuristicKind, seed: u64, known: Vec<Dims>) -> Self {
        Heuristic {
            kind,
            rng: ChaCha8Rng::seed_from_u64(seed),
            known,
        }
    }

    /// The rule's best placements of `parcel`, best first, at most `k`; empty when nothing fits.
    pub fn rank(&mut self, bin: &Bin, parcel: &Parcel, cfg: &PackConfig, k: usize) -> Vec<Scored> {
        let uncapped = PackConfig {
            candidate_cap: usize::MAX,
            ..*cfg
        };
        let k = k.max(1);
        match self.kind {
            HeuristicKind::Lsah => lsah(bin, parcel, cfg, k),
            HeuristicKind::OnlineBph => onlinebph(bin, parcel, cfg),
            HeuristicKind::Macs => {
                let set = bin.candidates(parcel, &uncapped);
                top_k(macs_scores(bin, &set.placements), k)
            }
            HeuristicKind::Dbl => {
                let pos = bin.positions(parcel, cfg);
                best_of(
                    bin,
                    parcel,
                    cfg,
                    &pos,
                    |p| (p.z, p.x, p.y, p.orientation),
                    |p| -(p.z as f64),
                )
            }
            HeuristicKind::Hm => {
                // Sum of the height map after placement = now + area·(z + dz) − (heights under
                // the footprint); only the change matters. k = L + W + 1 makes one cell-unit of
                // height outweigh any shift in x + y.
                let kw = (cfg.bin.l as u64 + cfg.bin.w as u64 + 1) as u128;
                let pos = bin.positions(parcel, cfg);
                let cost = move |p: &Position| {
                    let area = p.dx as u64 * p.dy as u64;
                    let added = area * (p.z + p.dz) as u64 - p.height_sum;
                    kw * added as u128 + p.x as u128 + p.y as u128
                };
                best_of(
                    bin,
                    parcel,
                    cfg,
                    &pos,
                    move |p| (cost(p), p.orientation),
                    move |p| -(cost(p) as f64),
                )
            }
            HeuristicKind::BrRule => br_rule(bin, parcel, cfg, &self.known, k),
            HeuristicKind::Random => {
                // Uniform over every valid grid position: visit the positions in a seeded random
                // order (a lazy Fisher–Yates shuffle) and take the first valid one.
                let mut pos = bin.positions(parcel, cfg);
                let n = pos.len();
                for i in 0..n {
                    let j = self.rng.gen_range(i..n);
                    pos.swap(i, j);
                    let p = pos[i];
                    if let Ok(pl) = bin.check(parcel, p.x, p.y, p.orientation, cfg) {
                        return vec![Scored {
                            placement: pl,
                            score: 0.0,
                        }];
                    }
                }
                Vec::new()
            }
            HeuristicKind::FirstFit => {
                let set = bin.candidates(parcel, cfg);
                set.placements
                    .iter()
                    .take(k)
                    .enumerate()
                    .map(|(i, p)| Scored {
                        placement: *p,
                        score: -(i as f64),
                    })
                    .collect()
            }
        }
    }
}

/// The `k` best by score; ties keep the earlier one (the input's (z, y, x) order).
fn top_k(mut v: Vec<Scored>, k: usize) -> Vec<Scored> {
    v.sort_by(|a, b| b.score.total_cmp(&a.score));
    v.truncate(k);
    v
}

fn best_of<K: Ord>(
    bin: &Bin,
    parcel: &Parcel,
    cfg: &PackConfig,
    positions: &[Position],
    key: impl Fn(&Position) -> K,
    score: impl Fn(&Position) -> f64,
) -> Vec<Scored> {
    bin.best_position(parcel, cfg, positions, key)
        .map(|(p, pl)| {
            vec![Scored {
                placement: pl,
                score: score(&p),
            }]
        })
        .unwrap_or_default()
}

/// LSAH (Hu et al. 2017, least surface area): over the bottom-left corner of every EMS and each
/// orientation, minimise dX·dY + z_top·(dX + dY), where dX, dY are the x and y extents of the
/// packed boxes plus the candidate and z_top is the candidate's top; ties go to the tightest EMS
/// (least slack along its tightest axis, as PCT's code breaks them). PCT's code starts the search
/// from a cap (L·W + W·H + H·L) and finds nothing once every score exceeds it, which ends its
/// episodes early; we keep the score uncapped.
fn lsah(bin: &Bin, parcel: &Parcel, cfg: &PackConfig, k: usize) -> Vec<Scored> {
    let (mut x0, mut y0, mut x1, mut y1) = (u16::MAX, u16::MAX, 0u16, 0u16);
    for b in bin.boxes() {
        x0 = x0.min(b.x);
        y0 = y0.min(b.y);
        x1 = x1.max(b.x + b.dx);
        y1 = y1.max(b.y + b.dy);
    }
    let mut best: Vec<(f64, u64, Scored)> = Vec::new();
    bin.ems_placements(parcel, cfg, true, true, |ep| {
        let p = ep.placement;
        let dx = (x1.max(p.x + p.dx) - x0.min(p.x)) as f64;
        let dy = (y1.max(p.y + p.dy) - y0.min(p.y)) as f64;
        let ztop = (p.z + p.dz) as f64;
        let cost = dx * dy + ztop * (dx + dy);
        best.push((
            cost,
            ep.ems.volume(),
            Scored {
                placement: p,
                score: -cost,
            },
        ));
        true
    });
    best.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    dedup_spots(best.into_iter().map(|t| t.2), k)
}

/// OnlineBPH (Ha et al. 2017): EMSs sorted deepest-bottom-left, (z, y, x); the first feasible
/// corner (bottom-left first) and orientation is taken (first fit).
fn onlinebph(bin: &Bin, parcel: &Parcel, cfg: &PackConfig) -> Vec<Scored> {
    let mut out = Vec::new();
    bin.ems_placements(parcel, cfg, true, false, |ep| {
        out.push(Scored {
            placement: ep.placement,
            score: 0.0,
        });
        false
    });
    out
}

/// BR (the rule of Zhao et al. 2021's baseline as PCT implements it): over the bottom-left corner
/// of every EMS and each orientation, maximise the EMS's volume (in cells) plus the number of
/// known item types (the training data's sizes) that fit in that EMS, plus 10 when all of them
/// do. The volume term dominates, so the rule fills the largest space first.
fn br_rule(bin: &Bin, parcel: &Parcel, cfg: &PackConfig, known: &[Dims], k: usize) -> Vec<Scored> {
    let mut all: Vec<Scored> = Vec::new();
    bin.ems_placements(parcel, cfg, true, true, |ep| {
        let [ex, ey, ez] = ep.ems.size();
        let fits = known
            .iter()
            .filter(|d| {
                cfg.orientations
                    .of(**d)
                    .iter()
                    .any(|o| o.l <= ex && o.w <= ey && o.h <= ez)
            })
            .count();
        let bonus = if !known.is_empty() && fits == known.len() {
            10.0
        } else {
            0.0
        };
        all.push(Scored {
            placement: ep.placement,
            score: ep.ems.volume() as f64 + fits as f64 + bonus,
        });
        true
    });
    let mut idx: Vec<usize> = (0..all.len()).collect();
    idx.sort_by(|&a, &b| all[b].score.total_cmp(&all[a].score).then(a.cmp(&b)));
    dedup_spots(idx.into_iter().map(|i| all[i]), k)
}

/// Keeps the first occurrence of each spot, up to `k`.
fn dedup_spots(iter: impl Iterator<Item = Scored>, k: usize) -> Vec<Scored> {
    let mut out: Vec<Scored> = Vec::with_capacity(k);
    for s in iter {
        let p = s.placement;
        if !out.iter().any(|o| {
            (o.placement.x, o.placement.y, o.placement.orientation) == (p.x, p.y, p.orientation)
        }) {
            out.push(s);
            if out.len() == k {
                break;
            }
        }
    }
    out
}

/// Largest rectangle of cells with `height <= level` (cells inside `blocked` never count).
/// Returns its area and the rectangle `[x0, x1) × [y0, y1)`.
fn largest_empty_rect(
    heights: &[u16],
    l: usize,
    w: usize,
    level: u16,
    blocked: Option<[usize; 4]>,
    hist: &mut Vec<u32>,
    stack: &mut Vec<(usize, u32)>,
) -> (u64, [usize; 4]) {
    hist.clear();
    hist.resize(l, 0);
    let mut best = (0u64, [0usize; 4]);
    for y in 0..w {
        let row = &heights[y * l..(y + 1) * l];
        for x in 0..l {
            let inside = blocked
                .is_some_and(|[bx0, by0, bx1, by1]| x >= bx0 && x < bx1 && y >= by0 && y < by1);
            hist[x] = if row[x] <= level && !inside {
                hist[x] + 1
            } else {
                0
            };
        }
        // Largest rectangle in the histogram ending at row y.
        stack.clear();
        for (x, &hx) in hist.iter().chain(std::iter::once(&0)).enumerate() {
            let mut start = x;
            while let Some(&(s, hs)) = stack.last() {
                if hs < hx {
                    break;
                }
                stack.pop();
                let area = hs as u64 * (x - s) as u64;
                if area > best.0 {
                    best = (area, [s, y + 1 - hs as usize, x, y + 1]);
                }
                start = s;
            }
            if hx > 0 {
                stack.push((start, hx));
            }
        }
    }
    best
}

/// MACS (Hu et al. 2020, maximise accessible convex space): for each candidate (EMS corners ×
/// orientations), the sum over the height layers up to the pile's height after placement of the
/// largest empty rectangle left in that layer (cells under the placed parcel count as used).
/// A layer's free set only changes at heights present in the map, so the sum runs over those
/// levels weighted by thickness, and a level is recomputed only when the candidate can change it.
pub fn macs_scores(bin: &Bin, cands: &[Placement]) -> Vec<Scored> {
    let spec = bin.spec();
    let (l, w) = (spec.l as usize, spec.w as usize);
    let heights = bin.heights();
    let mut levels: Vec<u16> = heights.to_vec();
    levels.sort_unstable();
    levels.dedup();
    let (mut hist, mut stack) = (Vec::new(), Vec::new());
    let before: Vec<(u64, [usize; 4])> = levels
        .iter()
        .map(|&lv| largest_empty_rect(heights, l, w, lv, None, &mut hist, &mut stack))
        .collect();
    let pile = bin.pile_height();
    cands
        .iter()
        .map(|p| {
            let top = p.z + p.dz;
            let pile_after = pile.max(top);
            let fp = [
                p.x as usize,
                p.y as usize,
                (p.x + p.dx) as usize,
                (p.y + p.dy) as usize,
            ];
            let mut min_fp = u16::MAX;
            for y in fp[1]..fp[3] {
                for &h in &heights[y * l + fp[0]..y * l + fp[2]] {
                    min_fp = min_fp.min(h);
                }
            }
            let mut breaks: Vec<u16> = levels
                .iter()
                .copied()
                .filter(|&lv| lv < pile_after)
                .collect();
            if !levels.contains(&top) && top < pile_after {
                breaks.push(top);
                breaks.sort_unstable();
            }
            let mut total = 0u64;
            for (i, &lv) in breaks.iter().enumerate() {
                let next = breaks
                    .get(i + 1)
                    .copied()
                    .unwrap_or(pile_after)
                    .min(pile_after);
                let j = levels.partition_point(|&v| v <= lv) - 1;
                let (area, rect) = before[j];
                let changed = lv >= min_fp
                    && lv < top
                    && rect[0] < fp[2]
                    && fp[0] < rect[2]
                    && rect[1] < fp[3]
                    && fp[1] < rect[3];
                let area = if changed {
                    largest_empty_rect(heights, l, w, lv, Some(fp), &mut hist, &mut stack).0
                } else {
                    area
                };
                total += area * (next - lv) as u64;
            }
            Scored {
                placement: *p,
                score: total as f64,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::BinSpec;

    #[test]
    fn largest_empty_rectangle_brute_force() {
        let (l, w) = (7usize, 5usize);
        let heights: Vec<u16> = (0..l * w).map(|i| ((i * 7919) % 5) as u16).collect();
        let (mut h, mut s) = (Vec::new(), Vec::new());
        for level in 0..5u16 {
            for blocked in [None, Some([1, 1, 4, 3])] {
                let (area, r) = largest_empty_rect(&heights, l, w, level, blocked, &mut h, &mut s);
                let free = |x: usize, y: usize| {
                    heights[y * l + x] <= level
                        && !blocked.is_some_and(|[a, b, c, d]: [usize; 4]| {
                            x >= a && x < c && y >= b && y < d
                        })
                };
                let mut brute = 0;
                for x0 in 0..l {
                    for x1 in x0 + 1..=l {
                        for y0 in 0..w {
                            for y1 in y0 + 1..=w {
                                if (x0..x1).all(|x| (y0..y1).all(|y| free(x, y))) {
                                    brute = brute.max((x1 - x0) * (y1 - y0));
                                }
                            }
                        }
                    }
                }
                assert_eq!(area as usize, brute, "level {level} blocked {blocked:?}");
                if area > 0 {
                    assert!((r[0]..r[2]).all(|x| (r[1]..r[3]).all(|y| free(x, y))));
                    assert_eq!((r[2] - r[0]) * (r[3] - r[1]), brute);
                }
            }
        }
    }

    #[test]
    fn every_rule_places_on_an_empty_bin_and_stops_when_full() {
        let cfg = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let p = Parcel::new(0, Dims::new(3, 2, 4));
        let huge = Parcel::new(1, Dims::new(10, 10, 10));
        for kind in HeuristicKind::ALL {
            let mut h = Heuristic::new(kind, 1, vec![Dims::new(2, 2, 2)]);
            let mut bin = Bin::new(cfg.bin);
            let r = h.rank(&bin, &p, &cfg, 3);
            assert!(!r.is_empty(), "{}", kind.name());
            bin.place(&p, &r[0].placement);
            assert!(h.rank(&bin, &huge, &cfg, 3).is_empty(), "{}", kind.name());
        }
    }

    #[test]
    fn dbl_and_first_fit_go_deepest_first() {
        let cfg = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let mut bin = Bin::new(cfg.bin);
        bin.try_place(&Parcel::new(0, Dims::new(10, 5, 3)), 0, 0, 0, &cfg)
            .unwrap();
        let p = Parcel::new(1, Dims::new(4, 4, 2));
        for kind in [HeuristicKind::Dbl, HeuristicKind::FirstFit] {
            let r = Heuristic::new(kind, 0, vec![]).rank(&bin, &p, &cfg, 1);
            assert_eq!(
                (r[0].placement.z, r[0].placement.y),
                (0, 5),
                "{}",
                kind.name()
            );
        }
    }
}
