//! The data checks on `../shared/data`: every file there loads as it is, and the generators that
//! read it work. The files are not in the repository (their terms forbid copies), so these tests
//! are ignored by a plain `cargo test`; `.ci/run` runs them with `--ignored` when
//! `../shared/data` is beside the checkout, and says so when it is not. `csv_files.rs` checks the
//! same reading rules on fixtures of our own.

use std::path::{Path, PathBuf};

use packline::data::{GenOptions, Preset, ReadOptions, Units, generate, oversized, read_parcels};
use packline::packing::{BinSpec, OrientationSet};

fn shared(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(name);
    assert!(
        p.exists(),
        "{} is missing: the tests read the shared data beside the checkout",
        p.display()
    );
    p
}

#[test]
#[ignore = "reads ../shared/data; .ci/run runs it when the data is there"]
fn casepick_log_loads_with_quantities_and_quoted_times() {
    let r = read_parcels(&shared("pg-casepick-train.csv"), &ReadOptions::default()).unwrap();
    assert_eq!(r.rows, 13_414);
    assert!(r.skipped.is_empty());
    // Quantities expand to about 23,000 cases.
    assert!(
        (20_000..26_000).contains(&r.parcels.len()),
        "{}",
        r.parcels.len()
    );
    assert!(
        r.parcels
            .iter()
            .all(|p| p.batch.is_some() && p.weight_kg.is_some())
    );
    let first = &r.parcels[0];
    // 32.3 × 21 × 19.6 cm rounds up to 33 × 21 × 20 cells.
    assert_eq!((first.dims.l, first.dims.w, first.dims.h), (33, 21, 20));
    assert_eq!(first.origin.line, 2);
    assert!(
        oversized(&r.parcels, |d| BinSpec::JD_CAGE
            .admits(d, OrientationSet::Horizontal))
        .is_empty()
    );
}

#[test]
#[ignore = "reads ../shared/data; .ci/run runs it when the data is there"]
fn bed_bpp_loads_in_millimetres() {
    let r = read_parcels(&shared("bed-bpp-sample.csv"), &ReadOptions::default()).unwrap();
    assert_eq!(r.parcels.len(), 200);
    // 600 × 400 × 220 mm.
    assert_eq!(
        (
            r.parcels[0].dims.l,
            r.parcels[0].dims.w,
            r.parcels[0].dims.h
        ),
        (60, 40, 22)
    );
    assert_eq!(r.parcels[0].batch.as_deref(), Some("00100408"));
    // --units mm does not change a column that says _mm.
    let mm = read_parcels(
        &shared("bed-bpp-sample.csv"),
        &ReadOptions {
            units: Units::Mm,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(mm.parcels[0].dims, r.parcels[0].dims);
}

#[test]
#[ignore = "reads ../shared/data; .ci/run runs it when the data is there"]
fn br_instances_feed_the_br_preset() {
    let opts = GenOptions {
        n: 2000,
        seed: 5,
        iid: false,
        br_file: Some(shared("br-instances.csv")),
    };
    let ps = generate(Preset::Br, &opts).unwrap();
    assert_eq!(ps.len(), 2000);
    assert!(
        ps.iter()
            .all(|p| BinSpec::JD_CAGE.admits(p.dims, OrientationSet::Horizontal))
    );
    let batches: std::collections::BTreeSet<_> =
        ps.iter().filter_map(|p| p.batch.clone()).collect();
    assert!(batches.len() > 5);
}

#[test]
#[ignore = "reads ../shared/data; .ci/run runs it when the data is there"]
fn br_instances_file_is_not_a_parcel_csv_and_says_why() {
    let e = read_parcels(&shared("br-instances.csv"), &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no length column"), "{e}");
}

#[test]
#[ignore = "reads ../shared/data; .ci/run runs it when the data is there"]
fn generated_br_classes_match_the_published_table_in_shape() {
    // Per class: the published table's types per instance, edge ranges and fill of the
    // container, against the classes the crate generates by the same procedure.
    let text = std::fs::read_to_string(shared("br-instances.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|s| s.to_string()).collect())
        .collect();
    rows.retain(|r| r.len() >= 8);
    let container: f64 = packline::data::br::CONTAINER
        .iter()
        .map(|&x| x as f64)
        .product();
    for (class, &n) in packline::data::br::TYPES_PER_CLASS.iter().enumerate() {
        let name = format!("BR{class}");
        let published: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == name).collect();
        assert_eq!(
            published.len(),
            n * 100,
            "{name}: {n} types × 100 instances"
        );
        let fill = |dims_qty: &mut dyn Iterator<Item = ([u32; 3], u32)>| -> (f64, u32, u32) {
            let (mut v, mut lo, mut hi) = (0.0, u32::MAX, 0);
            for (d, q) in dims_qty {
                v += d.iter().map(|&x| x as f64).product::<f64>() * q as f64;
                lo = lo.min(*d.iter().min().unwrap());
                hi = hi.max(*d.iter().max().unwrap());
            }
            (v / container / 100.0, lo, hi)
        };
        let (pub_fill, pub_lo, pub_hi) = fill(&mut published.iter().map(|r| {
            let d = [4, 5, 6].map(|i| r[i].parse::<u32>().unwrap());
            (d, r[7].parse::<u32>().unwrap())
        }));
        let ours: Vec<_> = (1..=100)
            .flat_map(|p| packline::data::br::instance(class, p))
            .collect();
        let (our_fill, our_lo, our_hi) = fill(&mut ours.iter().map(|t| (t.dims, t.quantity)));
        assert!(
            our_lo >= 20 && our_hi <= 120 && pub_lo >= 20 && pub_hi <= 120,
            "{name}"
        );
        assert!(
            (pub_fill - our_fill).abs() < 0.02,
            "{name}: the cargo fills {pub_fill:.3} of the container in the table, {our_fill:.3} generated"
        );
    }
}
