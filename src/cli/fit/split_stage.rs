//! Stage 0 of `packline fit`: the log cut by time into train, dev and sealed files.

use super::*;

/// Stage 0: the log as CSV, cut into data/train.csv, data/dev.csv, data/sealed.csv.
pub(super) fn stage_split(
    f: &mut Fit,
    a: &FitArgs,
    pack: &packline::packing::PackConfig,
) -> Result<()> {
    if f.resumed("split") {
        return Ok(());
    }
    let t0 = Instant::now();
    // An MCAP log: the parcels its line decided, as CSV (no timestamps: no day boundaries).
    let csv_path = if packline::record::is_log(&a.log) {
        let (parcels, stopped) = packline::record::logged_line(&a.log, a.line)?;
        if let Some(stop) = stopped {
            eprintln!(
                "{}: read up to byte {} ({}); fitting on what was read",
                a.log.display(),
                stop.offset,
                stop.reason
            );
        }
        let path = f.dir.join("data/log.csv");
        let mut w = csv::Writer::from_path(&path)?;
        w.write_record(["id", "length_cm", "width_cm", "height_cm"])?;
        for p in &parcels {
            let cm = |c: u16| format!("{}", c as f64 * a.read.cell_cm);
            w.write_record([p.id.clone(), cm(p.dims.l), cm(p.dims.w), cm(p.dims.h)])?;
        }
        w.flush()?;
        path
    } else {
        a.log.clone()
    };
    // Every parcel checked as the stages will read them (bad rows are named here, first).
    let report = packline::data::read_parcels(&csv_path, &a.read.options()?)?;
    let oversized =
        packline::data::oversized(&report.parcels, |d| pack.bin.admits(d, pack.orientations));
    if let Some(first) = oversized.first()
        && !a.read.skip_bad_rows
    {
        bail!(
            "{first} (and {} more such parcels; --skip-bad-rows drops them)",
            oversized.len() - 1
        );
    }
    // Parcels that fit the bin, per parcel's line (an oversized one is dropped, as the stages'
    // readers drop it under --skip-bad-rows).
    let mut fitting: std::collections::HashMap<u64, usize> = Default::default();
    for p in &report.parcels {
        if pack.bin.admits(p.dims, pack.orientations) {
            *fitting.entry(p.origin.line).or_default() += 1;
        }
    }
    let bytes = std::fs::read(&csv_path)?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(&bytes[..]);
    let header: Vec<String> = rdr
        .byte_headers()
        .with_context(|| format!("{}: reading the header", csv_path.display()))?
        .iter()
        .map(|h| String::from_utf8_lossy(h).trim().to_string())
        .collect();
    let tcol = split::time_column(header.iter().map(String::as_str));
    let mut rows = Vec::new();
    let mut offsets = Vec::new();
    let mut lines = Vec::new();
    let mut times = Vec::new();
    let mut rec = csv::ByteRecord::new();
    // The k-th record here is the reader's k-th row (its line numbers are the reader's, which
    // reads CRLF files as LF ones).
    let mut read = report.row_parcels.iter();
    loop {
        let pos = rdr.position().clone();
        if !rdr
            .read_byte_record(&mut rec)
            .with_context(|| format!("{}: row {}", csv_path.display(), rows.len() + 1))?
        {
            break;
        }
        let (line, _) = read.next().copied().ok_or_else(|| {
            anyhow!(
                "{}: row {}: not among the rows the parcel reader read",
                csv_path.display(),
                rows.len() + 1
            )
        })?;
        let stamp = tcol
            .and_then(|c| rec.get(c))
            .map(|b| String::from_utf8_lossy(b).to_string())
            .unwrap_or_default();
        rows.push(split::Row {
            parcels: fitting.get(&line).copied().unwrap_or(0),
            day: tcol.and_then(|_| split::day_of(&stamp)),
        });
        offsets.push(rec.position().map_or(pos.byte(), |p| p.byte()) as usize);
        lines.push(line);
        times.push(stamp);
    }
    let cuts = split::cuts(&rows, a.split)
        .map_err(|why| anyhow!("{}: cannot split: {why}", csv_path.display()))?;
    let header_end = *offsets.first().unwrap_or(&bytes.len());
    let bounds = [0, cuts[0].row, cuts[1].row, rows.len()];
    // Dev and sealed each hold at least one window (and train two), or the dev choices and the
    // sealed report would rest on nothing.
    let need = a.window + a.lookahead;
    for (k, name) in ["train", "dev", "sealed"].into_iter().enumerate() {
        let got: usize = rows[bounds[k]..bounds[k + 1]]
            .iter()
            .map(|r| r.parcels)
            .sum();
        let least = if k == 0 { 2 * need } else { need };
        if got < least {
            bail!(
                "{}: {} parcels that fit the bin, so the {name} part ({}% of them) holds {got}; a fit needs at least {least} there (--window {} + --lookahead {}{}): give a longer log, or a smaller --window",
                csv_path.display(),
                rows.iter().map(|r| r.parcels).sum::<usize>(),
                [a.split.train, a.split.dev, a.split.sealed][k] * 100.0,
                a.window,
                a.lookahead,
                if k == 0 { ", twice" } else { "" }
            );
        }
    }
    let mut parts = Vec::new();
    for (k, name) in ["train", "dev", "sealed"].into_iter().enumerate() {
        let (lo, hi) = (bounds[k], bounds[k + 1]);
        let start = offsets[lo];
        let end = offsets.get(hi).copied().unwrap_or(bytes.len());
        let mut out = bytes[..header_end].to_vec();
        out.extend_from_slice(&bytes[start..end]);
        if !out.ends_with(b"\n") {
            out.push(b'\n');
        }
        std::fs::write(f.dir.join(format!("data/{name}.csv")), &out)?;
        let parcels: usize = rows[lo..hi].iter().map(|r| r.parcels).sum();
        parts.push(json!({
            "part": name,
            "file": format!("data/{name}.csv"),
            "rows": hi - lo,
            "parcels": parcels,
            "first_line": lines[lo],
            "last_line": lines[hi - 1],
            "first_time": (!times[lo].is_empty()).then(|| times[lo].clone()),
            "last_time": (!times[hi - 1].is_empty()).then(|| times[hi - 1].clone()),
        }));
    }
    let rec = StageRecord {
        name: "split".into(),
        commands: vec![],
        wall_s: t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: None,
        result: json!({
            "time_column": tcol.map(|c| header[c].clone()),
            "cuts": [
                {"before_line": lines[cuts[0].row], "at_day_boundary": cuts[0].at_day},
                {"before_line": lines[cuts[1].row], "at_day_boundary": cuts[1].at_day},
            ],
            "parts": parts,
            "rows": rows.len(),
            "parcels": rows.iter().map(|r| r.parcels).sum::<usize>(),
        }),
    };
    eprintln!(
        "fit: split {} rows into train / dev / sealed at lines {} and {}{}",
        rows.len(),
        lines[cuts[0].row],
        lines[cuts[1].row],
        if cuts[0].at_day && cuts[1].at_day {
            " (day boundaries)"
        } else {
            ""
        }
    );
    f.mark(&rec)
}
