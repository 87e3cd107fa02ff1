//! `packline feed`: a line-controller stand-in that plays a stream into a service.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;

use packline::data::{self};

use super::args::*;

#[derive(Args)]
pub(crate) struct FeedArgs {
    /// The parcel stream (CSV).
    #[arg(long)]
    pub(crate) stream: PathBuf,
    /// The service's address.
    #[arg(long, default_value = "127.0.0.1:7878")]
    pub(crate) connect: String,
    /// The service's token file (`serve --token-file`): each connection says `hello` with it.
    #[arg(long, value_name = "FILE")]
    pub(crate) token_file: Option<PathBuf>,
    /// Parcels per second per line (default: as fast as the service answers).
    #[arg(long, value_parser = super::values::rate)]
    pub(crate) rate: Option<f64>,
    /// Feed the same stream to lines 1..K at once (1 to 64).
    #[arg(long, default_value_t = 1, value_parser = super::values::service_lines)]
    pub(crate) lines: usize,
    /// Feed only this line (instead of 1..K).
    #[arg(long, conflicts_with = "lines")]
    pub(crate) line: Option<u32>,
    /// Deadline sent with every plan, in ms.
    #[arg(long, value_parser = super::values::millis)]
    pub(crate) deadline_ms: Option<f64>,
    /// Stop after this many seconds.
    #[arg(long, value_parser = super::values::seconds)]
    pub(crate) duration_s: Option<f64>,
    /// Stop after this many placements per line.
    #[arg(long, value_parser = super::values::windows)]
    pub(crate) max_placements: Option<usize>,
    /// When the service goes away, keep trying to reconnect for this many seconds, then go on
    /// after the line's last scan (0: give up at once).
    #[arg(long, default_value_t = 30.0, value_parser = super::values::non_negative_seconds)]
    pub(crate) reconnect_s: f64,
    /// Print one JSON object per closed bin.
    #[arg(long)]
    pub(crate) json: bool,
    #[command(flatten)]
    pub(crate) read: ReadArgs,
}

pub(crate) fn exec(a: FeedArgs) -> Result<ExitCode> {
    use packline::serve::{FeedOptions, feed_line};
    let report = data::read_parcels(&a.stream, &a.read.options()?)?;
    for e in &report.skipped {
        eprintln!("skipped: {e}");
    }
    let parcels = std::sync::Arc::new(report.parcels);
    let opts = FeedOptions {
        rate: a.rate,
        deadline_ms: a.deadline_ms,
        duration: a.duration_s.map(std::time::Duration::from_secs_f64),
        max_placements: a.max_placements,
        reconnect: (a.reconnect_s > 0.0).then(|| std::time::Duration::from_secs_f64(a.reconnect_s)),
        token: a.token_file.as_deref().map(read_token).transpose()?,
        stop: Some(super::args::stop_flag()),
    };
    // Ctrl-C, SIGTERM and SIGHUP stop the feed as its duration's end does: the report follows.
    super::args::catch_stop_signals();
    let lines: Vec<u32> = match a.line {
        Some(l) => vec![l],
        None => (1..=a.lines as u32).collect(),
    };
    // One tokio task per line, each with its own connection.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let results: Vec<_> = rt.block_on(async {
        let tasks: Vec<_> = lines
            .into_iter()
            .map(|line| {
                let (addr, parcels, opts) = (a.connect.clone(), parcels.clone(), opts.clone());
                tokio::spawn(async move { feed_line(&addr, line, &parcels, &opts).await })
            })
            .collect();
        let mut out = Vec::new();
        for t in tasks {
            out.push(t.await);
        }
        out
    });
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut all_ms = Vec::new();
    let (mut missed, mut failed) = (0usize, false);
    let (mut trials, mut ends, mut used) = (Vec::new(), Vec::new(), Vec::new());
    for h in results {
        match h {
            Ok(Ok(r)) => {
                for (id, why) in &r.rejected {
                    eprintln!("line {}: parcel {id} rejected: {why}", r.line);
                }
                if a.json {
                    for b in &r.bins {
                        writeln!(out, "{b}")?;
                    }
                }
                all_ms.extend_from_slice(&r.plan_ms);
                missed += r.missed;
                trials.extend_from_slice(&r.trials);
                ends.extend_from_slice(&r.plan_ends);
                used.extend_from_slice(&r.used);
                summarise(&mut out, a.json, &r.summary())?;
            }
            Ok(Err(e)) => {
                eprintln!(
                    "error: feeding {} at {}: {e}",
                    a.stream.display(),
                    a.connect
                );
                failed = true;
            }
            Err(_) => failed = true,
        }
    }
    all_ms.sort_by(f64::total_cmp);
    let total = format!(
        "all lines: {} plans, round trip ms p50 {:.3} p99 {:.3} max {:.3}, {} past the deadline; {}",
        all_ms.len(),
        packline::line::stats::quantile(&all_ms, 0.5),
        packline::line::stats::quantile(&all_ms, 0.99),
        all_ms.last().copied().unwrap_or(0.0),
        missed,
        packline::serve::client::search_counts(&trials, &ends, &used)
    );
    summarise(&mut out, a.json, &total)?;
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
