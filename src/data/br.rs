//! The Bischoff–Ratcliff container-loading classes, generated in the crate so `gen --preset br`
//! needs no file: BR1–BR7 (Bischoff & Ratcliff 1995, 3 to 20 box types per instance), BR0 (one
//! type) and BR8–BR15 (Davies & Bischoff 1999, 30 to 100 types), 100 instances each.
//!
//! The published procedure, for instance p of a class with n box types, in a 587 × 233 × 220 cm
//! container: seed 2502505 + 100·(p − 1); discard the first 10 random numbers; for each type draw
//! three numbers r_j and set d_j = a_j + ⌊r_j·(b_j − a_j + 1)⌋ with a = (30, 25, 20) and
//! b = (120, 100, 80), sorted longest first; an edge may stand vertical when it is less than
//! L = 2 times the shortest; every type starts with one box; then, while the cargo volume plus
//! one more box of a randomly drawn type k = ⌊r·n⌋ stays within the container's, add it.
//!
//! Departure: the random numbers come from our seeded ChaCha8, not the 1995 paper's generator, so
//! the instances follow the same procedure and distribution but are not the published numbers.
//! `gen --preset br --br-file br-instances.csv` reads the published table (a CSV of its rows,
//! as the project's development data holds it).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Box types per instance of BR0..BR15.
pub const TYPES_PER_CLASS: [usize; 16] =
    [1, 3, 5, 8, 10, 12, 15, 20, 30, 40, 50, 60, 70, 80, 90, 100];
/// Instances per class.
pub const INSTANCES: usize = 100;
/// The container, in cm.
pub const CONTAINER: [u32; 3] = [587, 233, 220];
const LOWER: [u32; 3] = [30, 25, 20];
const UPPER: [u32; 3] = [120, 100, 80];
/// An edge may stand vertical when it is under this many times the shortest edge.
const STABILITY_LIMIT: f64 = 2.0;
const DISCARDED: usize = 10;

/// One box type of an instance: edges in cm (longest first), which edges may stand vertical,
/// and how many boxes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BoxType {
    pub dims: [u32; 3],
    pub may_be_vertical: [bool; 3],
    pub quantity: u32,
}

/// Instance `p` (1-based) of class BR`class`.
pub fn instance(class: usize, p: usize) -> Vec<BoxType> {
    let n = TYPES_PER_CLASS[class];
    let seed = 2_502_505 + 100 * (p as u64 - 1);
    // One stream per (class, seed): the published classes share their seeds across classes.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((class as u64) << 40));
    for _ in 0..DISCARDED {
        let _: f64 = rng.r#gen();
    }
    let mut types: Vec<BoxType> = (0..n)
        .map(|_| {
            let mut d = [0u32; 3];
            for (j, x) in d.iter_mut().enumerate() {
                let r: f64 = rng.r#gen();
                *x = LOWER[j] + (r * (UPPER[j] - LOWER[j] + 1) as f64).floor() as u32;
            }
            d.sort_unstable_by(|a, b| b.cmp(a));
            let min = d[2] as f64;
            BoxType {
                dims: d,
                may_be_vertical: d.map(|x| (x as f64 / min) < STABILITY_LIMIT),
                quantity: 1,
            }
        })
        .collect();
    let volume = |t: &BoxType| t.dims.iter().map(|&x| x as u64).product::<u64>();
    let target: u64 = CONTAINER.iter().map(|&x| x as u64).product();
    let mut cargo: u64 = types.iter().map(volume).sum();
    loop {
        let r: f64 = rng.r#gen();
        let k = ((r * n as f64).floor() as usize).min(n - 1);
        let v = volume(&types[k]);
        if cargo + v > target {
            break;
        }
        types[k].quantity += 1;
        cargo += v;
    }
    types
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instances_follow_the_published_procedure() {
        for class in [0, 1, 7, 15] {
            for p in [1, 50, 100] {
                let types = instance(class, p);
                assert_eq!(types.len(), TYPES_PER_CLASS[class]);
                let cargo: u64 = types
                    .iter()
                    .map(|t| t.quantity as u64 * t.dims.iter().map(|&x| x as u64).product::<u64>())
                    .sum();
                let container: u64 = CONTAINER.iter().map(|&x| x as u64).product();
                assert!(
                    cargo <= container,
                    "BR{class}/{p}: the cargo fits the container"
                );
                assert!(
                    cargo * 10 > container * 8,
                    "BR{class}/{p}: it nearly fills it"
                );
                for t in &types {
                    assert!(t.dims[0] >= t.dims[1] && t.dims[1] >= t.dims[2]);
                    assert!((20..=120).contains(&t.dims[2]) && t.dims[0] <= 120);
                    assert!(t.may_be_vertical[2], "the shortest edge can always stand");
                    assert!(t.quantity >= 1);
                }
            }
        }
        // Seeded: the same instance every time, another one for another p or class.
        assert_eq!(instance(3, 7), instance(3, 7));
        assert_ne!(instance(3, 7), instance(3, 8));
        assert_ne!(instance(3, 7)[0], instance(4, 7)[0]);
    }
}
