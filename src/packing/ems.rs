//! Empty maximal spaces (EMS) over the height map.
//!
//! Parcels are placed top-down, so the space under a placed parcel can never be used again: each
//! placed box acts as a column obstacle from the floor to its top. The free region is then exactly
//! `{(x, y, z) : z >= height(x, y)}`, and its empty maximal spaces are the maximal boxes inside it.
//! They are kept up to date with the difference process of Lai & Chan (1997): each EMS the new
//! column cuts is replaced by its (up to five) remaining pieces, and pieces contained in another
//! EMS are dropped. Every EMS reaches the ceiling, and its floor `z0` is the highest cell of the
//! height map under it.

use serde::{Deserialize, Serialize};

/// A half-open box `[x0, x1) × [y0, y1) × [z0, z1)` of empty space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Ems {
    pub x0: u16,
    pub y0: u16,
    pub z0: u16,
    pub x1: u16,
    pub y1: u16,
    pub z1: u16,
}

impl Ems {
    pub fn volume(&self) -> u64 {
        (self.x1 - self.x0) as u64 * (self.y1 - self.y0) as u64 * (self.z1 - self.z0) as u64
    }

    pub fn size(&self) -> [u16; 3] {
        [self.x1 - self.x0, self.y1 - self.y0, self.z1 - self.z0]
    }

    fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0 || self.z1 <= self.z0
    }
}

/// The EMS of one bin, stored as columns so the maximality scan vectorises. Every EMS reaches
/// the ceiling, so only `z0` is stored.
#[derive(Debug, PartialEq, Eq)]
pub(crate) struct EmsList {
    ceiling: u16,
    x0: Vec<u16>,
    y0: Vec<u16>,
    z0: Vec<u16>,
    x1: Vec<u16>,
    y1: Vec<u16>,
}

/// A copy with room to grow (see [`super::roomy`]).
impl Clone for EmsList {
    fn clone(&self) -> Self {
        EmsList {
            ceiling: self.ceiling,
            x0: super::roomy(&self.x0),
            y0: super::roomy(&self.y0),
            z0: super::roomy(&self.z0),
            x1: super::roomy(&self.x1),
            y1: super::roomy(&self.y1),
        }
    }
}

impl EmsList {
    /// The EMS list of an empty bin: the whole bin.
    pub fn new(l: u16, w: u16, h: u16) -> Self {
        EmsList {
            ceiling: h,
            x0: vec![0],
            y0: vec![0],
            z0: vec![0],
            x1: vec![l],
            y1: vec![w],
        }
    }

    pub fn len(&self) -> usize {
        self.x0.len()
    }

    pub fn get(&self, i: usize) -> Ems {
        Ems {
            x0: self.x0[i],
            y0: self.y0[i],
            z0: self.z0[i],
            x1: self.x1[i],
            y1: self.y1[i],
            z1: self.ceiling,
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = Ems> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    fn push(&mut self, e: Ems) {
        self.x0.push(e.x0);
        self.y0.push(e.y0);
        self.z0.push(e.z0);
        self.x1.push(e.x1);
        self.y1.push(e.y1);
    }

    fn swap_remove(&mut self, i: usize) {
        self.x0.swap_remove(i);
        self.y0.swap_remove(i);
        self.z0.swap_remove(i);
        self.x1.swap_remove(i);
        self.y1.swap_remove(i);
    }

    /// Whether some EMS in the list contains `p` (branch-free over columns, so it vectorises).
    fn covers(&self, p: &Ems) -> bool {
        const LANES: usize = 32;
        let n = self.len();
        let (x0, y0, z0) = (&self.x0[..n], &self.y0[..n], &self.z0[..n]);
        let (x1, y1) = (&self.x1[..n], &self.y1[..n]);
        let mut start = 0;
        while start < n {
            let end = (start + LANES).min(n);
            let hit = x0[start..end]
                .iter()
                .zip(&y0[start..end])
                .zip(&z0[start..end])
                .zip(&x1[start..end])
                .zip(&y1[start..end])
                .fold(false, |acc, ((((&a, &b), &c), &d), &e)| {
                    acc | ((a <= p.x0) & (b <= p.y0) & (c <= p.z0) & (d >= p.x1) & (e >= p.y1))
                });
            if hit {
                return true;
            }
            start = end;
        }
        false
    }

    /// The lowest floor among the EMS whose `x`–`y` rectangle holds `[x0, x1) × [y0, y1)`, or the
    /// ceiling when none does: the height a box with that footprint lands at (see
    /// [`super::Bin::landing_height`]). Sixteen EMS a step with AVX2 (the compiler kept the
    /// plain loop scalar, a tenth of an MPC decision's time in `perf`).
    pub fn lowest_floor_over(&self, x0: u16, y0: u16, x1: u16, y1: u16) -> u16 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2.
                return unsafe { self.lowest_floor_avx2(x0, y0, x1, y1) };
            }
        }
        self.lowest_floor_scan(x0, y0, x1, y1)
    }

    /// [`EmsList::lowest_floor_over`] one EMS at a time.
    fn lowest_floor_scan(&self, x0: u16, y0: u16, x1: u16, y1: u16) -> u16 {
        (0..self.len()).fold(self.ceiling, |m, i| {
            let holds =
                (self.x0[i] <= x0) & (self.y0[i] <= y0) & (self.x1[i] >= x1) & (self.y1[i] >= y1);
            if holds { m.min(self.z0[i]) } else { m }
        })
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn lowest_floor_avx2(&self, x0: u16, y0: u16, x1: u16, y1: u16) -> u16 {
        use std::arch::x86_64::*;
        const LANES: usize = 16;
        let n = self.len();
        if n < LANES {
            return self.lowest_floor_scan(x0, y0, x1, y1);
        }
        // SAFETY: every load reads 16 values at `i ≤ len − 16` of a column of `len`.
        unsafe {
            let load =
                |v: &[u16], i: usize| _mm256_loadu_si256(v.as_ptr().add(i) as *const __m256i);
            let (qx0, qy0) = (_mm256_set1_epi16(x0 as i16), _mm256_set1_epi16(y0 as i16));
            let (qx1, qy1) = (_mm256_set1_epi16(x1 as i16), _mm256_set1_epi16(y1 as i16));
            let ceiling = _mm256_set1_epi16(self.ceiling as i16);
            let mut m = ceiling;
            // The last 16 again when the count is not a multiple: a min does not mind seeing an
            // EMS twice.
            let tail = (!n.is_multiple_of(LANES)).then(|| n - LANES);
            for i in (0..n / LANES).map(|s| s * LANES).chain(tail) {
                // a ≤ q as max(a, q) = q, and c ≥ q as min(c, q) = q, unsigned.
                let le = |a: __m256i, q: __m256i| _mm256_cmpeq_epi16(_mm256_max_epu16(a, q), q);
                let ge = |c: __m256i, q: __m256i| _mm256_cmpeq_epi16(_mm256_min_epu16(c, q), q);
                let holds = _mm256_and_si256(
                    _mm256_and_si256(le(load(&self.x0, i), qx0), le(load(&self.y0, i), qy0)),
                    _mm256_and_si256(ge(load(&self.x1, i), qx1), ge(load(&self.y1, i), qy1)),
                );
                let z = _mm256_blendv_epi8(ceiling, load(&self.z0, i), holds);
                m = _mm256_min_epu16(m, z);
            }
            let half = _mm_min_epu16(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
            // The smallest of eight unsigned 16-bit lanes is the first of minpos.
            _mm_extract_epi16::<0>(_mm_minpos_epu16(half)) as u16
        }
    }

    /// Cuts the column `[x0, x1) × [y0, y1) × [0, top)` out of the list.
    pub fn subtract_column(&mut self, x0: u16, y0: u16, x1: u16, y1: u16, top: u16) {
        let mut pieces: Vec<Ems> = Vec::new();
        let mut i = 0;
        while i < self.len() {
            let cuts = (self.x0[i] < x1)
                & (x0 < self.x1[i])
                & (self.y0[i] < y1)
                & (y0 < self.y1[i])
                & (self.z0[i] < top);
            if !cuts {
                i += 1;
                continue;
            }
            let e = self.get(i);
            self.swap_remove(i);
            for p in [
                Ems { x1: x0, ..e },
                Ems { x0: x1, ..e },
                Ems { y1: y0, ..e },
                Ems { y0: y1, ..e },
                Ems { z0: top, ..e },
            ] {
                if !p.is_empty() {
                    pieces.push(p);
                }
            }
        }
        // A new piece is a part of a removed EMS, so no surviving old EMS can lie inside it; only
        // the new pieces need the maximality test, against each other and the survivors. Larger
        // pieces go first, so a piece inside another is caught by it.
        pieces.sort_unstable_by_key(|p| std::cmp::Reverse(p.volume()));
        pieces.dedup();
        for p in pieces {
            if !self.covers(&p) {
                self.push(p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(l: &EmsList) -> Vec<Ems> {
        let mut v: Vec<Ems> = l.iter().collect();
        v.sort();
        v
    }

    #[test]
    fn corner_box_leaves_three_spaces() {
        let mut l = EmsList::new(10, 10, 10);
        l.subtract_column(0, 0, 4, 3, 2);
        assert_eq!(
            sorted(&l),
            vec![
                Ems {
                    x0: 0,
                    y0: 0,
                    z0: 2,
                    x1: 10,
                    y1: 10,
                    z1: 10
                },
                Ems {
                    x0: 0,
                    y0: 3,
                    z0: 0,
                    x1: 10,
                    y1: 10,
                    z1: 10
                },
                Ems {
                    x0: 4,
                    y0: 0,
                    z0: 0,
                    x1: 10,
                    y1: 10,
                    z1: 10
                },
            ]
        );
    }

    #[test]
    fn full_floor_leaves_one_space() {
        let mut l = EmsList::new(10, 10, 10);
        l.subtract_column(0, 0, 10, 10, 4);
        assert_eq!(
            sorted(&l),
            vec![Ems {
                x0: 0,
                y0: 0,
                z0: 4,
                x1: 10,
                y1: 10,
                z1: 10
            }]
        );
        l.subtract_column(0, 0, 10, 10, 10);
        assert_eq!(l.len(), 0);
    }

    #[test]
    fn spaces_stay_maximal_and_free() {
        // Brute force on a small grid: every EMS is free above the height map, and none lies
        // inside another.
        let mut l = EmsList::new(8, 6, 9);
        let mut h = [[0u16; 6]; 8];
        let cols = [
            (0, 0, 3, 2, 4),
            (3, 0, 5, 3, 2),
            (1, 2, 4, 6, 6),
            (5, 3, 8, 6, 1),
            (6, 0, 8, 3, 7),
        ];
        for &(x0, y0, x1, y1, dz) in &cols {
            let mut top = 0;
            for row in h.iter().take(x1 as usize).skip(x0 as usize) {
                for &v in row.iter().take(y1 as usize).skip(y0 as usize) {
                    top = top.max(v);
                }
            }
            let top = top + dz;
            for row in h.iter_mut().take(x1 as usize).skip(x0 as usize) {
                for v in row.iter_mut().take(y1 as usize).skip(y0 as usize) {
                    *v = top;
                }
            }
            l.subtract_column(x0, y0, x1, y1, top);
            let all: Vec<Ems> = l.iter().collect();
            for e in &all {
                let floor = (e.x0..e.x1)
                    .flat_map(|x| (e.y0..e.y1).map(move |y| (x, y)))
                    .map(|(x, y)| h[x as usize][y as usize])
                    .max()
                    .unwrap();
                assert_eq!(floor, e.z0, "{e:?} must sit on the height map");
                for o in &all {
                    let inside = o != e
                        && o.x0 <= e.x0
                        && o.y0 <= e.y0
                        && o.z0 <= e.z0
                        && o.x1 >= e.x1
                        && o.y1 >= e.y1;
                    assert!(!inside, "{e:?} lies inside {o:?}");
                }
            }
        }
    }
}
