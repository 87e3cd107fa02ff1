//! The parcel CSV reader.
//!
//! Columns are found by name, case-insensitively, with aliases: `length|length_cm|length_mm|l`,
//! `width|width_cm|width_mm|w`, `height|height_cm|height_mm|h` (a `_mm` column is in millimetres,
//! a `_cm` one in centimetres, a bare one in `--units`), and optionally `id`,
//! `qty|quantity|pick_qty_cases` (a row of quantity q is q identical consecutive parcels),
//! `batch|order|po_number`, `grasp_x`, `grasp_y` (on the top face, from the parcel's corner, in
//! the same units as the bare dimension columns) and `weight|weight_kg|gross_weight_kg`.
//! Dimensions are rounded up to the grid. A bad row is an error naming file, line and column.

use std::io::Read;
use std::path::Path;

use crate::parcel::{Dims, Origin, Parcel};

/// Units of dimension columns that carry no `_cm`/`_mm` suffix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Units {
    #[default]
    Cm,
    Mm,
}

impl std::str::FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cm" => Ok(Units::Cm),
            "mm" => Ok(Units::Mm),
            _ => Err(format!("unknown units `{s}`; expected cm or mm")),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadOptions {
    pub units: Units,
    /// Grid cell edge in centimetres (1.0 by default).
    pub cell_cm: f64,
    /// Count and report bad rows instead of failing on the first.
    pub skip_bad_rows: bool,
    /// The most parcels a file may expand to, quantities counted ([`DEFAULT_MAX_PARCELS`]):
    /// a few kilobytes of rows with large quantities must not take the machine's memory.
    pub max_parcels: usize,
}

/// Parcels a file may expand to by default: two million, about 350 MB, ten times the largest
/// data set we read (`pct-discrete`'s 150,000 is the largest generated one).
pub const DEFAULT_MAX_PARCELS: usize = 2_000_000;

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            units: Units::Cm,
            cell_cm: 1.0,
            skip_bad_rows: false,
            max_parcels: DEFAULT_MAX_PARCELS,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file could not be opened or read; the cause is the `source`.
    #[error("{file}")]
    Open {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The header is not CSV; the cause is the `source`.
    #[error("{file}: cannot read the header")]
    Header {
        file: String,
        #[source]
        source: csv::Error,
    },
    /// The file holds nothing of what was asked for (`what`: e.g. `instances`).
    #[error("{file}: no {what}")]
    Empty { file: String, what: &'static str },
    #[error("{file}: no {what} column (looked for {aliases}); the header has: {found}")]
    MissingColumn {
        file: String,
        what: &'static str,
        aliases: &'static str,
        found: String,
    },
    #[error("{file}:{line}: column `{column}`: {message}")]
    Field {
        file: String,
        line: u64,
        column: String,
        message: String,
    },
    #[error("{file}: columns {columns} all give the {what}; keep one of them")]
    ConflictingColumns {
        file: String,
        what: &'static str,
        columns: String,
    },
    /// A row whose quantity would take the file past [`ReadOptions::max_parcels`].
    #[error(
        "{file}:{line}: column `{column}`: {qty} more parcels would make {total}, past the \
         limit of {max} parcels a file may expand to (--max-parcels)"
    )]
    TooMany {
        file: String,
        line: u64,
        column: String,
        qty: u64,
        total: u64,
        max: usize,
    },
    #[error("{file}:{line}: {message}")]
    Row {
        file: String,
        line: u64,
        message: String,
    },
}

impl DataError {
    /// A CSV error of `file` that ends the read (in the header, or a read error past it):
    /// [`DataError::Open`] with the I/O error when reading failed (an endless line included),
    /// else [`DataError::Header`].
    pub fn from_csv(file: &str, e: csv::Error) -> DataError {
        let file = file.to_string();
        if !e.is_io_error() {
            return DataError::Header { file, source: e };
        }
        match e.into_kind() {
            csv::ErrorKind::Io(source) => DataError::Open { file, source },
            _ => unreachable!("is_io_error() said it holds an I/O error"),
        }
    }
}

/// What a read produced: the parcels, and the rows skipped with `skip_bad_rows`.
#[derive(Debug, Default)]
pub struct ReadReport {
    pub parcels: Vec<Parcel>,
    pub skipped: Vec<DataError>,
    /// Number of CSV data rows read (before quantity expansion).
    pub rows: usize,
    /// Each data row read, in file order: its line and the parcels it gave (0 for a row
    /// skipped as bad), so that a tool that cuts the file by rows can count its parcels.
    pub row_parcels: Vec<(u64, usize)>,
}

struct Columns {
    l: (usize, f64),
    w: (usize, f64),
    h: (usize, f64),
    id: Option<usize>,
    qty: Option<usize>,
    batch: Option<usize>,
    grasp: Option<(usize, usize)>,
    weight: Option<usize>,
    /// cm per unit of the bare columns (grasp points).
    bare_scale: f64,
}

/// The one column named any of `names`; two such columns are an error, not a silent pick.
fn find(
    file: &str,
    headers: &[String],
    what: &'static str,
    names: &[&str],
) -> Result<Option<usize>, DataError> {
    let found: Vec<usize> = (0..headers.len())
        .filter(|&i| names.contains(&headers[i].as_str()))
        .collect();
    match found.as_slice() {
        [] => Ok(None),
        [i] => Ok(Some(*i)),
        many => Err(DataError::ConflictingColumns {
            file: file.to_string(),
            what,
            columns: many
                .iter()
                .map(|&i| format!("`{}` (column {})", headers[i], i + 1))
                .collect::<Vec<_>>()
                .join(", "),
        }),
    }
}

fn dim_column(
    file: &str,
    headers: &[String],
    base: &'static str,
    short: &'static str,
    aliases: &'static str,
    bare_scale: f64,
) -> Result<(usize, f64), DataError> {
    let cm = format!("{base}_cm");
    let mm = format!("{base}_mm");
    if let Some(i) = find(file, headers, base, &[base, short, &cm, &mm])? {
        let scale = match headers[i].as_str() {
            h if h == cm => 1.0,
            h if h == mm => 0.1,
            _ => bare_scale,
        };
        return Ok((i, scale));
    }
    Err(DataError::MissingColumn {
        file: file.to_string(),
        what: base,
        aliases,
        found: headers.join(", "),
    })
}

impl Columns {
    fn from_headers(file: &str, headers: &[String], units: Units) -> Result<Self, DataError> {
        let bare_scale = match units {
            Units::Cm => 1.0,
            Units::Mm => 0.1,
        };
        let l = dim_column(
            file,
            headers,
            "length",
            "l",
            "length|length_cm|length_mm|l",
            bare_scale,
        )?;
        let w = dim_column(
            file,
            headers,
            "width",
            "w",
            "width|width_cm|width_mm|w",
            bare_scale,
        )?;
        let h = dim_column(
            file,
            headers,
            "height",
            "h",
            "height|height_cm|height_mm|h",
            bare_scale,
        )?;
        let gx = find(file, headers, "grasp x", &["grasp_x"])?;
        let gy = find(file, headers, "grasp y", &["grasp_y"])?;
        Ok(Columns {
            l,
            w,
            h,
            id: find(file, headers, "id", &["id"])?,
            qty: find(
                file,
                headers,
                "quantity",
                &["qty", "quantity", "pick_qty_cases"],
            )?,
            batch: find(file, headers, "batch", &["batch", "order", "po_number"])?,
            grasp: gx.zip(gy),
            weight: find(
                file,
                headers,
                "weight",
                &["weight", "weight_kg", "gross_weight_kg"],
            )?,
            bare_scale,
        })
    }
}

/// Reads a parcel CSV file.
pub fn read_parcels(path: &Path, opts: &ReadOptions) -> Result<ReadReport, DataError> {
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|source| DataError::Open {
        file: name.clone(),
        source,
    })?;
    read_parcels_from(f, &name, opts)
}

/// The longest line a parcel CSV may have: far more than any real row, and a bound on what one
/// row can make us hold (a file of one endless line, `/dev/zero`, stops here).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// Passes bytes through with every CRLF turned into LF (the csv crate then reports each record's
/// own line, where after a CRLF it would report the line before), and refuses a line longer than
/// [`MAX_LINE_BYTES`].
struct LineGuard<R> {
    inner: R,
    input: Vec<u8>,
    pos: usize,
    len: usize,
    /// A CR not yet known to end a line (its LF may come in the next read).
    held_cr: bool,
    since_newline: usize,
    line: u64,
}

impl<R: Read> LineGuard<R> {
    fn new(inner: R) -> Self {
        LineGuard {
            inner,
            input: vec![0; 1 << 16],
            pos: 0,
            len: 0,
            held_cr: false,
            since_newline: 0,
            line: 1,
        }
    }
}

impl<R: Read> Read for LineGuard<R> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let mut w = 0;
        while w < out.len() {
            if self.pos == self.len {
                if w > 0 {
                    break;
                }
                self.len = self.inner.read(&mut self.input)?;
                self.pos = 0;
                if self.len == 0 {
                    if std::mem::take(&mut self.held_cr) {
                        out[w] = b'\r';
                        w += 1;
                    }
                    break;
                }
            }
            if self.held_cr && self.input[self.pos] != b'\n' {
                // A lone CR: pass it on, then look at this byte again.
                self.held_cr = false;
                out[w] = b'\r';
                w += 1;
                continue;
            }
            self.held_cr = false;
            // Copy the run up to the next CR or LF at once.
            let avail = &self.input[self.pos..self.len];
            let span = &avail[..avail.len().min(out.len() - w)];
            let k = memchr::memchr2(b'\r', b'\n', span).unwrap_or(span.len());
            if self.since_newline + k > MAX_LINE_BYTES {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("line {} is longer than {MAX_LINE_BYTES} bytes", self.line),
                ));
            }
            out[w..w + k].copy_from_slice(&span[..k]);
            w += k;
            self.pos += k;
            self.since_newline += k;
            if k < span.len() {
                self.pos += 1;
                if span[k] == b'\r' {
                    self.held_cr = true;
                } else {
                    out[w] = b'\n';
                    w += 1;
                    self.since_newline = 0;
                    self.line += 1;
                }
            }
        }
        Ok(w)
    }
}

/// Reads parcel CSV from any reader, one row at a time (memory stays bounded by what the rows
/// give, whatever the input); `name` is used in error messages.
pub fn read_parcels_from<R: Read>(
    reader: R,
    name: &str,
    opts: &ReadOptions,
) -> Result<ReadReport, DataError> {
    let guard = LineGuard::new(reader);
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(std::io::BufReader::with_capacity(1 << 16, guard));
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| DataError::from_csv(name, e))?
        .iter()
        .map(|h| h.trim().trim_start_matches('\u{feff}').to_ascii_lowercase())
        .collect();
    let cols = Columns::from_headers(name, &headers, opts.units)?;
    let mut report = ReadReport::default();
    let mut record = csv::StringRecord::new();
    loop {
        let line = rdr.position().line() + 1;
        match rdr.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                if e.is_io_error() {
                    // A read error (or an endless line) ends the file: nothing after it can be
                    // read, whatever --skip-bad-rows says.
                    return Err(DataError::from_csv(name, e));
                }
                let line = e.position().map(|p| p.line()).unwrap_or(line);
                let err = DataError::Row {
                    file: name.to_string(),
                    line,
                    message: format!("malformed CSV: {e}"),
                };
                if opts.skip_bad_rows {
                    report.skipped.push(err);
                    continue;
                }
                return Err(err);
            }
        }
        let line = record.position().map(|p| p.line()).unwrap_or(line);
        report.rows += 1;
        match parse_row(
            &record,
            &headers,
            &cols,
            name,
            line,
            opts,
            report.parcels.len(),
        ) {
            Ok(mut ps) => {
                report.row_parcels.push((line, ps.len()));
                report.parcels.append(&mut ps)
            }
            // A limit on the file, not a bad row: --skip-bad-rows does not pass it.
            Err(e @ DataError::TooMany { .. }) => return Err(e),
            Err(e) if opts.skip_bad_rows => {
                report.row_parcels.push((line, 0));
                report.skipped.push(e)
            }
            Err(e) => return Err(e),
        }
    }
    Ok(report)
}

fn parse_row(
    rec: &csv::StringRecord,
    headers: &[String],
    cols: &Columns,
    file: &str,
    line: u64,
    opts: &ReadOptions,
    first_seq: usize,
) -> Result<Vec<Parcel>, DataError> {
    let field_err = |col: usize, message: String| DataError::Field {
        file: file.to_string(),
        line,
        column: headers.get(col).cloned().unwrap_or_default(),
        message,
    };
    if rec.iter().all(|f| f.is_empty()) {
        return Err(DataError::Row {
            file: file.to_string(),
            line,
            message: "empty row".into(),
        });
    }
    let get = |col: usize| -> Result<&str, DataError> {
        match rec.get(col) {
            Some(s) if !s.is_empty() => Ok(s),
            _ => Err(field_err(col, "missing value".into())),
        }
    };
    let number = |col: usize| -> Result<f64, DataError> {
        let s = get(col)?;
        let v: f64 = s
            .parse()
            .map_err(|_| field_err(col, format!("`{s}` is not a number")))?;
        if !v.is_finite() {
            return Err(field_err(col, format!("`{s}` is not a finite number")));
        }
        Ok(v)
    };
    let dim = |(col, scale): (usize, f64)| -> Result<(u16, f64), DataError> {
        let v = number(col)?;
        if v <= 0.0 {
            return Err(field_err(
                col,
                format!("dimension must be positive, got {v}"),
            ));
        }
        let cells = (v * scale / opts.cell_cm - 1e-9).ceil();
        if cells > u16::MAX as f64 {
            return Err(field_err(
                col,
                format!("dimension {v} is too large for the grid"),
            ));
        }
        Ok((cells.max(1.0) as u16, v * scale / opts.cell_cm))
    };
    let (l, _) = dim(cols.l)?;
    let (w, _) = dim(cols.w)?;
    let (h, _) = dim(cols.h)?;
    let qty = match cols.qty {
        Some(c) => {
            let s = get(c)?;
            let q: u64 = s
                .parse()
                .map_err(|_| field_err(c, format!("`{s}` is not a whole number of parcels")))?;
            if q == 0 {
                return Err(field_err(c, "quantity must be at least 1".into()));
            }
            if q > 100_000 {
                return Err(field_err(c, format!("quantity {q} is implausibly large")));
            }
            q
        }
        None => 1,
    };
    let total = first_seq as u64 + qty;
    if total > opts.max_parcels as u64 {
        return Err(DataError::TooMany {
            file: file.to_string(),
            line,
            column: cols
                .qty
                .and_then(|c| headers.get(c))
                .cloned()
                .unwrap_or_else(|| "-".into()),
            qty,
            total,
            max: opts.max_parcels,
        });
    }
    let grasp = match cols.grasp {
        Some((cx, cy)) => {
            let gx = number(cx)? * cols.bare_scale / opts.cell_cm;
            let gy = number(cy)? * cols.bare_scale / opts.cell_cm;
            if gx < 0.0 || gx > l as f64 {
                return Err(field_err(
                    cx,
                    format!("grasp point {gx:.1} lies outside the parcel's length {l}"),
                ));
            }
            if gy < 0.0 || gy > w as f64 {
                return Err(field_err(
                    cy,
                    format!("grasp point {gy:.1} lies outside the parcel's width {w}"),
                ));
            }
            Some([gx as f32, gy as f32])
        }
        None => None,
    };
    let weight = match cols.weight {
        Some(c) if rec.get(c).is_some_and(|s| !s.is_empty()) => {
            let v = number(c)?;
            if v < 0.0 {
                return Err(field_err(
                    c,
                    format!("weight must not be negative, got {v}"),
                ));
            }
            if v > crate::parcel::MAX_WEIGHT_KG {
                return Err(field_err(
                    c,
                    format!(
                        "weight {v} kg is past the {} kg a parcel may weigh",
                        crate::parcel::MAX_WEIGHT_KG
                    ),
                ));
            }
            Some(v as f32)
        }
        _ => None,
    };
    let id = cols.id.and_then(|c| rec.get(c)).filter(|s| !s.is_empty());
    let batch = cols
        .batch
        .and_then(|c| rec.get(c))
        .filter(|s| !s.is_empty())
        .map(str::to_string);
    let out = (0..qty)
        .map(|k| {
            let seq = (first_seq + k as usize) as u32;
            Parcel {
                seq,
                id: match (id, qty) {
                    (Some(id), 1) => id.to_string(),
                    (Some(id), _) => format!("{id}.{}", k + 1),
                    (None, _) => seq.to_string(),
                },
                dims: Dims::new(l, w, h),
                grasp,
                weight_kg: weight,
                batch: batch.clone(),
                origin: Origin {
                    file: file.to_string(),
                    line,
                },
            }
        })
        .collect();
    Ok(out)
}

/// The parcels that fit nowhere, as errors naming file and line (`fits` says whether a parcel of
/// these dimensions fits the empty bin in some allowed orientation).
pub fn oversized(parcels: &[Parcel], fits: impl Fn(Dims) -> bool) -> Vec<DataError> {
    parcels
        .iter()
        .filter(|p| !fits(p.dims))
        .map(|p| DataError::Row {
            file: p.origin.file.clone(),
            line: p.origin.line,
            message: format!(
                "parcel {} ({} cells) does not fit the bin in any allowed orientation",
                p.id, p.dims
            ),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crlf_becomes_lf_and_lone_crs_stay_whatever_the_reads_cut() {
        let text = b"a,b\r\n1,\"x\ry\"\r\n2,3\r";
        for chunk in 1..8 {
            struct Chunks<'a>(&'a [u8], usize);
            impl Read for Chunks<'_> {
                fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
                    let n = self.1.min(self.0.len()).min(out.len());
                    out[..n].copy_from_slice(&self.0[..n]);
                    self.0 = &self.0[n..];
                    Ok(n)
                }
            }
            let mut g = LineGuard::new(Chunks(text, chunk));
            let mut got = Vec::new();
            g.read_to_end(&mut got).unwrap();
            assert_eq!(got, b"a,b\n1,\"x\ry\"\n2,3\r", "reads of {chunk}");
        }
    }

    #[test]
    fn an_endless_line_stops_the_read_by_name() {
        let e =
            read_parcels_from(std::io::repeat(b'0'), "zeros", &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, DataError::Open { .. }), "{e:?}");
        // As the CLI prints it: the error, then its cause.
        let e = format!("{:#}", anyhow::Error::from(e));
        assert_eq!(
            e,
            format!("zeros: line 1 is longer than {MAX_LINE_BYTES} bytes")
        );
    }

    #[test]
    fn two_columns_for_one_thing_are_an_error_not_a_silent_pick() {
        for header in [
            "length,length_mm,width,height",
            "length,width,height,length",
            "l,w,h,qty,quantity",
        ] {
            let text = format!("{header}\n1,2,3,4,5\n");
            let e = read_parcels_from(text.as_bytes(), "t.csv", &ReadOptions::default())
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("t.csv: columns `"), "{header}: {e}");
            assert!(e.contains("keep one of them"), "{e}");
        }
    }

    fn read(s: &str) -> Result<ReadReport, DataError> {
        read_parcels_from(s.as_bytes(), "t.csv", &ReadOptions::default())
    }

    #[test]
    fn aliases_units_quantity_and_rounding() {
        let r = read("L,Width_cm,height_mm,qty,id\n10.2,5,45,2,a\n").unwrap();
        assert_eq!(r.parcels.len(), 2);
        assert_eq!(r.parcels[0].dims, Dims::new(11, 5, 5));
        assert_eq!(r.parcels[1].id, "a.2");
        assert_eq!(r.parcels[1].seq, 1);
        let mm = read_parcels_from(
            "length,width,height\n600,400,220\n".as_bytes(),
            "m.csv",
            &ReadOptions {
                units: Units::Mm,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(mm.parcels[0].dims, Dims::new(60, 40, 22));
    }

    /// A few bytes of rows with large quantities stop at the limit, with a named error that
    /// --skip-bad-rows does not pass; a weight past f32's range is refused, not infinite.
    #[test]
    fn quantities_stop_at_max_parcels_and_weights_stay_finite() {
        let rows = "l,w,h,qty\n1,1,1,60000\n1,1,1,60000\n";
        let opts = |skip| ReadOptions {
            max_parcels: 100_000,
            skip_bad_rows: skip,
            ..Default::default()
        };
        for skip in [false, true] {
            let e = read_parcels_from(rows.as_bytes(), "q.csv", &opts(skip)).unwrap_err();
            assert_eq!(
                e.to_string(),
                "q.csv:3: column `qty`: 60000 more parcels would make 120000, past the limit \
                 of 100000 parcels a file may expand to (--max-parcels)"
            );
        }
        let r = read_parcels_from("l,w,h,qty\n1,1,1,60000\n".as_bytes(), "q.csv", &opts(false));
        assert_eq!(r.unwrap().parcels.len(), 60_000);
        let e = read("l,w,h,weight_kg\n1,1,1,1e39\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.csv:2: column `weight_kg`: weight 1000000000000000000000000000000000000000 kg is past"),
            "{e}"
        );
    }

    #[test]
    fn quoted_fields_with_commas() {
        let r = read("t,length,width,height\n\"2022/06/09, 00:21:39\",3,4,5\n").unwrap();
        assert_eq!(r.parcels[0].dims, Dims::new(3, 4, 5));
    }

    #[test]
    fn bad_rows_name_file_line_and_column() {
        let e = read("length,width,height\n1,2,3\n1,x,3\n")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "t.csv:3: column `width`: `x` is not a number");
        let e = read("length,width,height\n1,0,3\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.csv:2: column `width`: dimension must be positive"),
            "{e}"
        );
        let e = read("length,width,height\n1,-2,3\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("column `width`") && e.contains("positive"),
            "{e}"
        );
        let e = read("length,width,height\n1,2\n").unwrap_err().to_string();
        assert_eq!(e, "t.csv:2: column `height`: missing value");
        let e = read("length,width,height,qty\n1,2,3,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("column `qty`"), "{e}");
        let e = read("len,width,height\n1,2,3\n").unwrap_err().to_string();
        assert!(e.contains("no length column"), "{e}");
        let e = read("length,width,height\n1,2,NaN\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("finite"), "{e}");
    }

    #[test]
    fn skip_bad_rows_counts_them() {
        let opts = ReadOptions {
            skip_bad_rows: true,
            ..Default::default()
        };
        let r = read_parcels_from(
            "length,width,height\n1,2,3\n1,x,3\n\n4,5,6\n".as_bytes(),
            "t.csv",
            &opts,
        )
        .unwrap();
        assert_eq!(r.parcels.len(), 2);
        assert_eq!(r.skipped.len(), 1);
        assert_eq!(r.parcels[1].seq, 1);
    }

    #[test]
    fn oversized_parcels_are_reported() {
        let r = read("length,width,height\n1,2,3\n100,2,3\n").unwrap();
        let bad = oversized(&r.parcels, |d| d.l <= 10);
        assert_eq!(bad.len(), 1);
        assert!(
            bad[0].to_string().starts_with("t.csv:3: parcel 1"),
            "{}",
            bad[0]
        );
    }
}
