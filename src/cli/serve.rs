//! `packline serve`: lines for a line controller over TCP.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use packline::serve::Limits;

use super::args::*;

#[derive(Args)]
pub(crate) struct ServeArgs {
    /// Address to listen on (loopback by default; port 0 picks a free port). An address
    /// beyond loopback needs --token-file.
    #[arg(long, default_value = "127.0.0.1:7878", value_parser = super::values::host_port)]
    pub(crate) listen: String,
    /// The tokens every connection must send in `hello` first: one bare token (it may do
    /// everything), or lines `ROLE NAME TOKEN` with roles viewer (watch, status), operator (also
    /// mode) and controller (also scan, plan, placed, bin_closed). Required when --listen is
    /// not a loopback address.
    #[arg(long, value_name = "FILE")]
    pub(crate) token_file: Option<PathBuf>,
    /// Connections open at once; more are refused with `too_many_connections` [default:
    /// 1024, or the open-file limit less 32 where that is lower].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub(crate) max_connections: Option<u32>,
    /// Seconds a connection may send nothing (watchers excepted) before it is closed.
    #[arg(long, default_value_t = 300.0, value_parser = super::values::seconds)]
    pub(crate) idle_timeout_s: f64,
    /// With --token-file: seconds a new connection has to say `hello` before it is closed
    /// (blank lines do not extend it).
    #[arg(long, default_value_t = Limits::default().hello_timeout.as_secs_f64(), value_parser = super::values::seconds)]
    pub(crate) hello_timeout_s: f64,
    /// With --token-file: connections open at once that have not said `hello` yet. They have
    /// seats of their own, apart from --max-connections, so they never lock a controller out.
    #[arg(long, default_value_t = Limits::default().max_unauthenticated as u32, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub(crate) max_unauthenticated: u32,
    /// fsync the --record log before each `placed` ack, so that no acknowledged placement is
    /// lost even if the machine crashes (without it, at most the last 2 s of the log may be).
    #[arg(long, requires = "record")]
    pub(crate) sync: bool,
    /// Parcels queued on one line; more scans are refused with `queue_full`.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub(crate) max_queue: u32,
    /// Lines served (ids 1..K), 1 to 64.
    #[arg(long, default_value_t = 1, value_parser = super::values::service_lines)]
    pub(crate) lines: usize,
    /// The planner each line starts on (`policy` and heuristics as PROD, searches as MPC).
    #[arg(long, default_value = "mpc", value_parser = super::values::planner_name())]
    pub(crate) planner: String,
    /// Record every line to an MCAP log.
    #[arg(long)]
    pub(crate) record: Option<PathBuf>,
    /// Overwrite the `--record` log if it exists (without it, an existing log is refused).
    #[arg(long, requires = "record")]
    pub(crate) force: bool,
    /// After a crash: rebuild every line (the cage's parcels, the queue, the last scan, the
    /// mode) from this log and the logs it resumed from, then record to --record, which names
    /// LOG as its predecessor.
    #[arg(long, value_name = "LOG", requires = "record")]
    pub(crate) resume: Option<PathBuf>,
    /// Resume from a log that lost messages in the middle (damage): parcels whose placement
    /// was lost leave the queue, and each line whose open bin may hold parcels the log does
    /// not closes it, so the next plan goes into a new cage. Without it such a resume is
    /// refused, naming what was lost.
    #[arg(long, requires = "resume")]
    pub(crate) accept_loss: bool,
    #[command(flatten)]
    pub(crate) plan: PlanArgs,
    /// The share of a line's measured scan interval a decision may search when its `plan`
    /// names no `deadline_ms` (0: not timed by the scans; then --budget-ms, else the model
    /// set's trials). A plan's deadline always comes first; --trials fixes a count instead.
    #[arg(long, default_value_t = packline::line::timing::TimePolicy::default().scan_share, value_parser = super::values::share)]
    pub(crate) scan_share: f64,
    /// The most a decision timed by the scan interval may search, in ms.
    #[arg(long, default_value_t = packline::line::timing::TimePolicy::default().ceiling_ms, value_parser = super::values::millis)]
    pub(crate) max_decision_ms: f64,
    /// Stream the lines live to Foxglove: a Foxglove WebSocket server on this loopback address
    /// (`127.0.0.1:8765`; reach it through `ssh -L 8765:127.0.0.1:8765`), with the log's topics
    /// and schemas (docs/foxglove.md).
    #[arg(long, value_name = "ADDR", value_parser = super::values::loopback_addr)]
    pub(crate) foxglove: Option<std::net::SocketAddr>,
    /// Cores the lines' searches share (earliest deadline first) [default: the machine's].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub(crate) cores: Option<u32>,
    /// Grid cell edge in cm (for the log's height maps).
    #[arg(long, default_value_t = 1.0, value_parser = super::values::cell_cm)]
    pub(crate) cell_cm: f64,
    #[command(flatten)]
    pub(crate) models: ModelArgs,
    #[command(flatten)]
    pub(crate) pack: PackArgs,
}

impl ServeArgs {
    fn timing(&self) -> packline::line::timing::TimePolicy {
        packline::line::timing::TimePolicy {
            scan_share: self.scan_share,
            ceiling_ms: self.max_decision_ms,
        }
    }
}

pub(crate) fn exec(a: ServeArgs) -> Result<ExitCode> {
    use packline::line::VecSource;
    let pack = a.pack.config()?;
    let models = a.models.load_for(pack.bin)?;
    let spec = a
        .plan
        .spec(&a.planner, pack, &models, None, a.timing(), true);
    let mut lines = Vec::new();
    for id in 1..=a.lines as u32 {
        lines.push(spec.line(id, Box::new(VecSource::new(Vec::new())))?);
    }
    let token = security(&a)?;
    let mut history = Vec::new();
    let mut resumed_from = None;
    let mut lost = None;
    if let Some(old) = &a.resume {
        if a.record.as_ref().is_some_and(|r| same_file(r, old)) {
            anyhow::bail!(
                "--record {} is the log to resume from: record to a new file (it will name {} as its predecessor)",
                old.display(),
                old.display()
            );
        }
        let logs = packline::serve::resume::chain(old)?;
        let packline::serve::resume::Resumed {
            events,
            counts,
            loss,
        } = packline::serve::resume::rebuild(&mut lines, &logs, a.accept_loss)?;
        if !loss.is_empty() {
            eprintln!("resuming with --accept-loss from a log that lost messages:\n{loss}");
            lost = Some(loss.to_string());
        }
        eprint!("{}", loss.torn_report());
        for (k, c) in counts.iter().enumerate() {
            eprintln!(
                "line {}: rebuilt from {} log(s): {} scans, {} placements, {} bins closed{}; {} in the open bin, {} queued",
                k + 1,
                logs.len(),
                c.scans,
                c.placements,
                c.bins_closed,
                if c.blind > 0 {
                    format!(
                        "; {} placements into a cage that rests on lost records, off the queue with it",
                        c.blind
                    )
                } else {
                    String::new()
                },
                lines[k].bin().boxes().len(),
                lines[k].queue().count()
            );
        }
        history = events;
        resumed_from = Some(std::fs::canonicalize(old)?.display().to_string());
    }
    let recorder = match &a.record {
        Some(path) => {
            new_log(path, a.force)?;
            let mut own = spec.log_fields();
            if let Some(o) = own.as_object_mut() {
                o.extend(
                    serde_json::json!({
                        "source": "packline serve",
                        "listen": a.listen,
                        "lines": a.lines,
                        "scan_share": a.scan_share,
                        "max_decision_ms": a.max_decision_ms,
                        "cores": a.cores,
                        "resumed_from": resumed_from,
                        "accepted_loss": lost.is_some(),
                    })
                    .as_object()
                    .cloned()
                    .unwrap_or_default(),
                );
            }
            let config = packline::record::log_config(&pack, own);
            let mut r = packline::record::Recorder::create(path, &config, a.cell_cm)?;
            r.declare_lines(a.lines as u32)?;
            if let Some(l) = &lost {
                // Warning: the resume went on past lost records (`--accept-loss`).
                r.log(0, 3, &format!("resumed with --accept-loss: {l}"))?;
            }
            Some(r)
        }
        None => None,
    };
    let (listener, addr) =
        packline::serve::bind(&a.listen).with_context(|| format!("listening on {}", a.listen))?;
    catch_stop_signals();
    println!(
        "packline serve: listening on {addr}: {} line(s), planner {}{}",
        a.lines,
        a.planner,
        a.record
            .as_ref()
            .map(|p| format!(", recording to {}", p.display()))
            .unwrap_or_default()
    );
    std::io::stdout().flush()?;
    let limits = Limits {
        max_connections: a
            .max_connections
            .map(|n| n as usize)
            .unwrap_or_else(packline::serve::default_max_connections),
        idle_timeout: std::time::Duration::from_secs_f64(a.idle_timeout_s),
        max_queue: a.max_queue as usize,
        tokens: token,
        hello_timeout: std::time::Duration::from_secs_f64(a.hello_timeout_s),
        max_unauthenticated: a.max_unauthenticated as usize,
        sync: a.sync,
    };
    let mut service = packline::serve::Service::new(lines, recorder, limits)
        .with_history(history)
        .with_cores(a.cores.map_or_else(
            || {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            },
            |n| n as usize,
        ));
    if let Some(addr) = a.foxglove {
        let view = packline::record::live::LiveView::start(addr, "packline serve", a.cell_cm)?;
        eprintln!(
            "foxglove: live view on ws://{}:{} (open \"Foxglove WebSocket\" there)",
            addr.ip(),
            view.port()
        );
        service = service.with_live(view);
    }
    let service = std::sync::Arc::new(service);
    // The resume read the whole chain of logs and has let it go; give that memory back to the
    // system, so that a service resumed many times does not hold its history's peak (glibc
    // keeps freed small blocks otherwise).
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free memory of the allocator to the system.
    unsafe {
        libc::malloc_trim(0);
    }
    service
        .run(listener, stop_flag())
        .context("serving the lines")?;
    if a.record.is_some() {
        eprintln!("stopped by a signal; the log is finished");
    } else {
        eprintln!("stopped by a signal (no log was recorded)");
    }
    Ok(ExitCode::SUCCESS)
}

/// The token connections must present, read from --token-file; an address beyond loopback
/// without one is refused: anyone who reaches the port could switch modes and close bins.
fn security(a: &ServeArgs) -> Result<Option<packline::serve::roles::Tokens>> {
    let token = a
        .token_file
        .as_deref()
        .map(|f| {
            let text = std::fs::read_to_string(f)
                .with_context(|| format!("reading the token file {}", f.display()))?;
            {
                use std::os::unix::fs::PermissionsExt;
                let mode = std::fs::metadata(f)
                    .with_context(|| format!("reading the token file {}", f.display()))?
                    .permissions()
                    .mode();
                let name = f.display().to_string();
                if let Some(w) = packline::serve::roles::file_mode_check(&name, mode)
                    .map_err(anyhow::Error::msg)?
                {
                    eprintln!("{w}");
                }
            }
            packline::serve::roles::Tokens::parse(&text, &f.display().to_string())
                .map_err(anyhow::Error::msg)
        })
        .transpose()?;
    packline::serve::roles::require_tokens_beyond_loopback(&a.listen, token.as_ref())
        .map_err(anyhow::Error::msg)?;
    Ok(token)
}
