//! The bin's tests: stability, the gripper, candidates, rewards and the verifier.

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
