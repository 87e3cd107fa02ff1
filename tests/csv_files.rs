//! Parcel CSVs as real files come: quoted fields with commas, quantities, millimetres, bad rows
//! named by file, line and column. Fixtures of our own, in `tests/data/`.

use std::path::{Path, PathBuf};

use packline::data::{ReadOptions, read_parcels};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

#[test]
fn a_case_pick_style_log_loads_with_quantities_and_quoted_times() {
    let r = read_parcels(&fixture("case-picks.csv"), &ReadOptions::default()).unwrap();
    assert_eq!(r.rows, 6);
    assert!(r.skipped.is_empty());
    // Quantities 3 + 1 + 2 + 1 + 4 + 1 expand to 12 cases, in arrival order.
    assert_eq!(r.parcels.len(), 12);
    assert!(
        r.parcels
            .iter()
            .all(|p| p.batch.is_some() && p.weight_kg.is_some())
    );
    let first = &r.parcels[0];
    // 32.3 × 21 × 19.6 cm rounds up to 33 × 21 × 20 cells.
    assert_eq!((first.dims.l, first.dims.w, first.dims.h), (33, 21, 20));
    assert_eq!(first.origin.line, 2);
    assert_eq!(
        r.parcels[3].origin.line, 3,
        "the second row starts after 3 cases"
    );
    assert_eq!(r.parcels[0].batch.as_deref(), Some("PO-1001"));
}

#[test]
fn millimetre_orders_load_in_order() {
    let r = read_parcels(&fixture("orders-mm.csv"), &ReadOptions::default()).unwrap();
    assert_eq!(r.parcels.len(), 5);
    // 305 × 200 × 151 mm rounds up to 31 × 20 × 16 cm cells.
    let d = r.parcels[0].dims;
    assert_eq!((d.l, d.w, d.h), (31, 20, 16));
    assert_eq!(r.parcels[4].batch.as_deref(), Some("order-2"));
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
