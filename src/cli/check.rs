//! `packline check`: a parcel CSV against a bin.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;

use packline::data::{self};

use super::args::*;

#[derive(Args)]
pub(crate) struct CheckArgs {
    /// The parcel CSV.
    #[arg(long)]
    pub(crate) stream: PathBuf,
    #[command(flatten)]
    pub(crate) read: ReadArgs,
    #[command(flatten)]
    pub(crate) pack: PackArgs,
}

pub(crate) fn exec(a: CheckArgs) -> Result<ExitCode> {
    let cfg = a.pack.config()?;
    let report = data::read_parcels(&a.stream, &a.read.options()?)?;
    let oversized = data::oversized(&report.parcels, |d| cfg.bin.admits(d, cfg.orientations));
    let mut text = format!(
        "{}: {} rows, {} parcels, {} bad rows, {} parcels too large for a {} bin\n",
        a.stream.display(),
        report.rows,
        report.parcels.len(),
        report.skipped.len(),
        oversized.len(),
        cfg.bin
    );
    for e in report.skipped.iter().chain(&oversized) {
        text.push_str(&format!("  {e}\n"));
    }
    super::stdout::print(&text)?;
    Ok(if oversized.is_empty() || a.read.skip_bad_rows {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
