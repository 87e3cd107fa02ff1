//! `packline run`: one line headless over a stream or a logged line.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;

use packline::packing::PackConfig;

use super::args::*;

#[derive(Args)]
pub(crate) struct RunArgs {
    /// The parcel stream: a CSV file, or an MCAP log with --line K (re-runs what that line saw).
    #[arg(long)]
    pub(crate) stream: PathBuf,
    /// With an MCAP --stream: which logged line's parcels to re-run.
    #[arg(long)]
    pub(crate) line: Option<u32>,
    /// Switch the line to the other mode before this decision (logged as by `command line`).
    #[arg(long)]
    pub(crate) switch_at: Option<u64>,
    /// The planner the line runs (`policy` and the heuristics run as PROD, the searches as MPC).
    #[arg(long, default_value = "policy", value_parser = super::values::planner_name())]
    pub(crate) planner: String,
    /// Print one JSON object per closed bin.
    #[arg(long)]
    pub(crate) json: bool,
    /// The conveyor's parcels per second: the log's clock (`--record` stamps decision k at k /
    /// RATE seconds after the start, so Foxglove plays it back at line speed), and with
    /// `--realtime` the run's pace.
    #[arg(long, default_value_t = packline::line::LINE_RATE, value_parser = super::values::rate)]
    pub(crate) rate: f64,
    /// Wait for each parcel in real time at `--rate` (without it, the run goes as fast as the
    /// planner does, on the simulated clock).
    #[arg(long)]
    pub(crate) realtime: bool,
    /// Record the line to an MCAP log.
    #[arg(long)]
    pub(crate) record: Option<PathBuf>,
    /// Overwrite the `--record` log if it exists (without it, an existing log is refused).
    #[arg(long, requires = "record")]
    pub(crate) force: bool,
    #[command(flatten)]
    pub(crate) plan: PlanArgs,
    #[command(flatten)]
    pub(crate) models: ModelArgs,
    #[command(flatten)]
    pub(crate) read: ReadArgs,
    #[command(flatten)]
    pub(crate) pack: PackArgs,
}

/// The parcels of a run: a CSV stream, or the parcels one line of an MCAP log saw.
pub(crate) fn run_stream(a: &RunArgs, pack: &PackConfig) -> Result<Vec<packline::parcel::Parcel>> {
    use packline::record::{StreamChoice, logged_line};
    match StreamChoice::of(&a.stream, a.line)? {
        StreamChoice::Csv => load_stream(&a.stream, &a.read, pack),
        StreamChoice::LoggedLine(line) => {
            let (parcels, stopped) = logged_line(&a.stream, line)?;
            if let Some(stop) = stopped {
                eprintln!(
                    "{}: read up to byte {} ({}); re-running what was read",
                    a.stream.display(),
                    stop.offset,
                    stop.reason
                );
            }
            Ok(parcels)
        }
    }
}

pub(crate) fn exec(a: RunArgs) -> Result<ExitCode> {
    use packline::line::{Event, VecSource};
    let pack = a.pack.config()?;
    let stream = run_stream(&a, &pack)?;
    let models = a.models.load_for(pack.bin)?;
    // br-rule's known sizes and α's table: the model's training table's; the stream's own only
    // without a model.
    let spec = a.plan.spec(
        &a.planner,
        pack,
        &models,
        Some(&stream),
        Default::default(),
        false,
    );
    let mut recorder = match &a.record {
        Some(path) => {
            new_log(path, a.force)?;
            let mut own = spec.log_fields();
            own["stream"] = serde_json::json!(a.stream.display().to_string());
            let config = packline::record::log_config(&pack, own);
            catch_stop_signals();
            Some(packline::record::Recorder::create(
                path,
                &config,
                a.read.cell_cm,
            )?)
        }
        None => None,
    };
    let mut line = spec.line(1, Box::new(VecSource::new(stream)))?;
    let mode = line.mode();
    let how = packline::line::headless::Drive {
        switch_at: a.switch_at,
        period: a
            .realtime
            .then(|| std::time::Duration::from_secs_f64(1.0 / a.rate)),
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let start_ns = packline::record::now_ns();
    let stats = packline::line::headless::drive(&mut line, how, stop_flag(), |line, events| {
        if let Some(r) = recorder.as_mut() {
            // The conveyor clock: decision k at k / rate seconds from the start.
            let t = start_ns + (line.steps() as f64 / a.rate * 1e9) as u64;
            for e in events {
                r.record(e, line.bin(), line.bin_index(), t)?;
            }
        }
        for e in events {
            match e {
                Event::BinClosed(b) if a.json => writeln!(out, "{}", serde_json::to_string(b)?)?,
                Event::Rejected { parcel, reason, .. } => {
                    eprintln!("rejected parcel {}: {reason}", parcel.id)
                }
                _ => {}
            }
        }
        anyhow::Ok(())
    })?;
    if stats.stopped {
        eprintln!("stopped by a signal; finished the log");
    }
    if let Some(mut r) = recorder {
        r.finish()?;
    }
    let summary = stats.summary(&a.stream.display().to_string(), &a.planner, mode);
    summarise(&mut out, a.json, &summary)?;
    Ok(ExitCode::SUCCESS)
}
