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

    fn contains(&self, o: &Ems) -> bool {
        self.x0 <= o.x0
            && self.y0 <= o.y0
            && self.z0 <= o.z0
            && self.x1 >= o.x1
            && self.y1 >= o.y1
            && self.z1 >= o.z1
    }

    fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0 || self.z1 <= self.z0
    }
}

/// Cuts the column `[x0, x1) × [y0, y1) × [0, top)` out of the EMS list.
pub(crate) fn subtract_column(list: &mut Vec<Ems>, x0: u16, y0: u16, x1: u16, y1: u16, top: u16) {
    let mut pieces: Vec<Ems> = Vec::new();
    let mut i = 0;
    while i < list.len() {
        let e = list[i];
        let cuts = e.x0 < x1 && x0 < e.x1 && e.y0 < y1 && y0 < e.y1 && e.z0 < top;
        if !cuts {
            i += 1;
            continue;
        }
        list.swap_remove(i);
        let candidates = [
            Ems { x1: x0, ..e },
            Ems { x0: x1, ..e },
            Ems { y1: y0, ..e },
            Ems { y0: y1, ..e },
            Ems { z0: top, ..e },
        ];
        for p in candidates {
            if !p.is_empty() {
                pieces.push(p);
            }
        }
    }
    // A new piece is a part of a removed EMS, so no surviving old EMS can lie inside it; only the
    // new pieces need the maximality test, against each other and against the survivors.
    pieces.sort_unstable_by_key(|p| std::cmp::Reverse(p.volume()));
    pieces.dedup();
    let survivors = list.len();
    for p in pieces {
        let covered = list.iter().any(|o| o.contains(&p));
        if !covered {
            list.push(p);
        }
    }
    debug_assert!(list[..survivors].iter().all(|e| !e.is_empty()));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_box_leaves_three_spaces() {
        let mut l = vec![Ems {
            x0: 0,
            y0: 0,
            z0: 0,
            x1: 10,
            y1: 10,
            z1: 10,
        }];
        subtract_column(&mut l, 0, 0, 4, 3, 2);
        l.sort();
        assert_eq!(
            l,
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
        let mut l = vec![Ems {
            x0: 0,
            y0: 0,
            z0: 0,
            x1: 10,
            y1: 10,
            z1: 10,
        }];
        subtract_column(&mut l, 0, 0, 10, 10, 4);
        assert_eq!(
            l,
            vec![Ems {
                x0: 0,
                y0: 0,
                z0: 4,
                x1: 10,
                y1: 10,
                z1: 10
            }]
        );
        subtract_column(&mut l, 0, 0, 10, 10, 10);
        assert!(l.is_empty());
    }
}
