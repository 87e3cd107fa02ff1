//! `packline layout`: the Foxglove layout for a log of K lines.

use std::io::Write;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use packline::packing::BinSpec;

#[derive(Args)]
pub(crate) struct LayoutArgs {
    /// Lines in the log (1 to 64): each gets its scene and height map in the 3D panel and a
    /// series in the utilization plot.
    #[arg(long, default_value_t = 4, value_parser = super::values::service_lines)]
    pub(crate) lines: usize,
    /// The cage, LxWxH in grid cells (the height map's colour range is its height).
    #[arg(long, default_value = "94x80x160")]
    pub(crate) bin: BinSpec,
    /// Grid cell edge in cm, as the log was recorded with.
    #[arg(long, default_value_t = 1.0, value_parser = super::values::cell_cm)]
    pub(crate) cell_cm: f64,
}

pub(crate) fn exec(a: LayoutArgs) -> Result<ExitCode> {
    let v = packline::record::foxglove_layout(a.lines as u32, a.bin, a.cell_cm / 100.0);
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, &v)?;
    writeln!(out)?;
    out.flush().context("writing the layout to stdout")?;
    Ok(ExitCode::SUCCESS)
}
