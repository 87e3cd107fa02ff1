//! `packline replay`: the console on an MCAP log.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::args::*;

#[derive(Args)]
pub(crate) struct ReplayArgs {
    /// The log (MCAP).
    pub(crate) log: PathBuf,
    #[command(flatten)]
    pub(crate) look: LookArgs,
}

pub(crate) fn exec(a: ReplayArgs) -> Result<ExitCode> {
    let ReplayArgs { log, look } = a;
    let config = packline::console::config::load()?;
    let look = look.resolve(&config)?;
    let contents = packline::record::read_log(&log)?;
    if let Some(stop) = &contents.stopped {
        eprintln!(
            "{}: read up to byte {} ({}); replaying what was read",
            log.display(),
            stop.offset,
            stop.reason
        );
    }
    let replay = packline::console::replay::ReplayLog::from_contents(&contents);
    if !contents.damaged.is_empty() || !replay.losses.is_empty() {
        let bytes: u64 = contents
            .damaged
            .iter()
            .map(|d| d.range.end - d.range.start)
            .sum();
        let lost: usize = replay.losses.iter().map(|g| g.missing.len()).sum();
        eprintln!(
            "{}: damaged ({} stretch(es), {bytes} bytes skipped, {lost} messages lost); replaying what was read, each bin after a loss marked",
            log.display(),
            contents.damaged.len().max(replay.losses.len()),
        );
    }
    if replay.lines.is_empty() {
        bail!("{}: no line decisions to replay", log.display());
    }
    catch_stop_signals();
    packline::console::replay::run(
        replay,
        look.theme,
        look.color,
        look.themes,
        Some(stop_flag()),
    )
    .context("running the console")?;
    Ok(ExitCode::SUCCESS)
}
