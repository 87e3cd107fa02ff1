//! `packline site`: every line of a site's controllers, headless (`status`, `watch`).

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use packline::serve::site::{self, Controller};

use super::args::{catch_stop_signals, read_token, stop_flag};

#[derive(Args)]
pub(crate) struct SiteArgs {
    #[command(subcommand)]
    pub(crate) what: SiteCommand,
}

#[derive(Subcommand)]
pub(crate) enum SiteCommand {
    /// One row per line of every controller (mode, bins, utilization, familiarity, shift
    /// alarm, late plans, state), then exit; a controller that does not answer is one `down`
    /// row.
    Status(SiteOptions),
    /// A row each time a line's row changes (every line once at the start), until SIGINT.
    Watch(SiteOptions),
}

#[derive(Args)]
pub(crate) struct SiteOptions {
    /// A controller: NAME=HOST:PORT or HOST:PORT (again for each).
    #[arg(long = "connect", required = true, value_name = "NAME=ADDR")]
    pub(crate) controllers: Vec<Controller>,
    /// The token file for every controller (its first token; a `ROLE NAME TOKEN` line works).
    #[arg(long, value_name = "FILE")]
    pub(crate) token_file: Option<std::path::PathBuf>,
    /// One JSON object per line (per row), not a table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Seconds to wait for each controller (`status`).
    #[arg(long, default_value_t = 3.0, value_parser = super::values::seconds)]
    pub(crate) wait_s: f64,
}

pub(crate) fn exec(a: SiteArgs) -> Result<ExitCode> {
    match a.what {
        SiteCommand::Status(o) => status(o),
        SiteCommand::Watch(o) => watch(o),
    }
}

fn status(o: SiteOptions) -> Result<ExitCode> {
    let token = o.token_file.as_deref().map(read_token).transpose()?;
    let rows = site::status(
        &o.controllers,
        token.as_deref(),
        Duration::from_secs_f64(o.wait_s),
    )?;
    let mut out = std::io::stdout().lock();
    if !o.json {
        writeln!(out, "{}", site::header())?;
    }
    for r in &rows {
        if o.json {
            writeln!(out, "{}", serde_json::to_string(r)?)?;
        } else {
            writeln!(out, "{}", r.text())?;
        }
    }
    out.flush().context("writing to stdout")?;
    // Exit 1 where a controller is down: a monitoring script sees it without parsing.
    Ok(if rows.iter().any(|r| r.state != "up") {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

fn watch(o: SiteOptions) -> Result<ExitCode> {
    let token = o.token_file.as_deref().map(read_token).transpose()?;
    let json = o.json;
    catch_stop_signals();
    if !json {
        println!("{}", site::header());
    }
    site::watch(&o.controllers, token.as_deref(), stop_flag(), move |r| {
        let mut out = std::io::stdout().lock();
        if json {
            writeln!(
                out,
                "{}",
                serde_json::to_string(r).map_err(std::io::Error::other)?
            )?;
        } else {
            writeln!(out, "{}", r.text())?;
        }
        out.flush()
    })?;
    Ok(ExitCode::SUCCESS)
}
