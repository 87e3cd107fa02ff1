//! `packline inspect`: what a log holds, and `--recover`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Args;

#[derive(Args)]
pub(crate) struct InspectArgs {
    /// The log (MCAP).
    pub(crate) log: PathBuf,
    /// Write a clean, indexed copy of what can be read to OUT.mcap.
    #[arg(long, requires = "out")]
    pub(crate) recover: bool,
    /// Where --recover writes.
    #[arg(value_name = "OUT.mcap")]
    pub(crate) out: Option<PathBuf>,
    /// Print the summary as one JSON object (file, complete, lines, topics with schemas and
    /// counts, frames, time span, where it stops, damaged ranges).
    #[arg(long, conflicts_with = "recover")]
    pub(crate) json: bool,
    /// Overwrite an existing OUT (without it, an existing OUT, or a link there, is refused).
    #[arg(long, requires = "recover")]
    pub(crate) force: bool,
}

pub(crate) fn exec(a: InspectArgs) -> Result<ExitCode> {
    let InspectArgs {
        log,
        recover,
        out,
        json,
        force,
    } = a;
    if out.is_some() && !recover {
        bail!(
            "a second file is only taken with --recover: packline inspect --recover LOG.mcap OUT.mcap"
        );
    }
    if json {
        let contents = packline::record::read_log(&log)?;
        super::stdout::println(&packline::record::inspect_json(&contents).to_string())?;
        return Ok(if contents.complete {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        });
    }
    inspect(&log, out.as_deref(), force)
}

fn inspect(
    log: &std::path::Path,
    recover: Option<&std::path::Path>,
    force: bool,
) -> Result<ExitCode> {
    if let Some(out) = recover {
        if super::args::same_file(log, out) {
            bail!(
                "{}: the recovered copy's path is the damaged file itself (or a link to it); write it elsewhere",
                out.display()
            );
        }
        super::args::new_log(out, force)?;
    }
    let contents = packline::record::read_log(log)?;
    let (text, whole) = packline::record::inspect(&contents);
    super::stdout::print(&text)?;
    if let Some(out) = recover {
        let n = packline::record::recover(&contents, out)?;
        super::stdout::println(&format!(
            "wrote {} ({} messages, indexed)",
            out.display(),
            n
        ))?;
        return Ok(ExitCode::SUCCESS);
    }
    Ok(if whole {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
