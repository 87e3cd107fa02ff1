//! Property: random streams placed by a random valid policy never give a verifier violation, in
//! both settings and under all three stability rules.

use packline::packing::{
    Bin, BinSpec, Gripper, OrientationSet, PackConfig, Setting, StabilityRule, verify,
};
use packline::parcel::{Dims, Parcel};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn run(cfg: &PackConfig, seed: u64, max_edge: u16, grasp: bool) -> Result<(), TestCaseError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut bin = Bin::new(cfg.bin);
    let mut parcels: Vec<Parcel> = Vec::new();
    for seq in 0..400u32 {
        let dims = Dims::new(
            rng.gen_range(1..=max_edge),
            rng.gen_range(1..=max_edge),
            rng.gen_range(1..=max_edge),
        );
        let mut p = Parcel::new(seq, dims);
        if grasp {
            p.grasp = Some([
                rng.gen_range(0.0..=dims.l as f32),
                rng.gen_range(0.0..=dims.w as f32),
            ]);
        }
        let set = bin.candidates(&p, cfg);
        if set.is_empty() {
            break;
        }
        let choice = set.placements[rng.gen_range(0..set.len())];
        // The engine agrees with itself: re-checking the chosen spot gives the same placement.
        // (A candidate moved by the safety offset is already safe where it now stands.)
        let again = bin.check(&p, choice.x, choice.y, choice.orientation, cfg);
        prop_assert_eq!(
            again.map(|a| (a.x, a.y, a.z, a.dx, a.dy, a.dz)),
            Ok((
                choice.x, choice.y, choice.z, choice.dx, choice.dy, choice.dz
            ))
        );
        bin.place(&p, &choice);
        parcels.push(p);
    }
    prop_assert!(!bin.boxes().is_empty());
    let placed: Vec<_> = bin.boxes().iter().copied().zip(parcels.iter()).collect();
    let report = verify(cfg, &placed);
    if std::env::var("PROPS_VERBOSE").is_ok() {
        eprintln!("{} boxes, util {:.3}", report.boxes, report.utilization);
    }
    prop_assert!(report.is_ok(), "violations: {:?}", report.violations);
    prop_assert!((report.utilization - bin.utilization()).abs() < 1e-12);
    Ok(())
}

fn rules() -> impl Strategy<Value = StabilityRule> {
    prop_oneof![
        Just(StabilityRule::SupportPolygon),
        Just(StabilityRule::AreaCorners),
        Just(StabilityRule::None)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn virtual_small_bins(seed in any::<u64>(), rule in rules(), six in any::<bool>()) {
        let cfg = PackConfig {
            stability: rule,
            orientations: if six { OrientationSet::All } else { OrientationSet::Horizontal },
            ..PackConfig::for_bin(BinSpec { l: 10, w: 10, h: 10 })
        };
        run(&cfg, seed, 5, false)?;
    }

    #[test]
    fn realistic_bins(seed in any::<u64>(), rule in rules(), grasp in any::<bool>()) {
        let cfg = PackConfig {
            stability: rule,
            setting: Setting::Realistic,
            gripper: Gripper { size_x: 8, size_y: 6, margin: 2 },
            ..PackConfig::for_bin(BinSpec { l: 40, w: 30, h: 30 })
        };
        run(&cfg, seed, 12, grasp)?;
    }

    #[test]
    fn jd_cage_both_settings(seed in any::<u64>(), rule in rules(), realistic in any::<bool>()) {
        let cfg = PackConfig {
            stability: rule,
            setting: if realistic { Setting::Realistic } else { Setting::Virtual },
            ..PackConfig::default()
        };
        run(&cfg, seed, 48, true)?;
    }
}
