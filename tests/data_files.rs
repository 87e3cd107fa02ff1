//! Every file in ../shared/data loads as it is, and the generators that read it work.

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
fn br_instances_feed_the_br_preset() {
    let opts = GenOptions {
        n: 2000,
        seed: 5,
        iid: false,
        br_file: shared("br-instances.csv"),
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
fn br_instances_file_is_not_a_parcel_csv_and_says_why() {
    let e = read_parcels(&shared("br-instances.csv"), &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no length column"), "{e}");
}

#[test]
fn a_bad_row_in_a_file_names_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.csv");
    std::fs::write(
        &path,
        "id,t,length,width,height\na,\"2022/06/09, 00:21:39\",1,2,3\nb,\"x, y\",1,2,3\nc,z,1,2,3\nd,z,4,-5,6\n",
    )
    .unwrap();
    let e = read_parcels(&path, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "{}:5: column `width`: dimension must be positive, got -5",
            path.display()
        )
    );
    let r = read_parcels(
        &path,
        &ReadOptions {
            skip_bad_rows: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((r.parcels.len(), r.skipped.len()), (3, 1));
}
