//! `packline serve`: lines for a line controller over TCP.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

use super::args::*;

#[derive(Args)]
pub(crate) struct ServeArgs {
    /// Address to listen on (loopback by default; port 0 picks a free port).
    #[arg(long, default_value = "127.0.0.1:7878")]
    pub(crate) listen: String,
    /// Lines served (ids 1..K), 1 to 64.
    #[arg(long, default_value_t = 1, value_parser = super::values::service_lines)]
    pub(crate) lines: usize,
    /// The planner each line starts on (`policy` and heuristics as PROD, searches as MPC).
    #[arg(long, default_value = "mpc")]
    pub(crate) planner: String,
    /// Record every line to an MCAP log.
    #[arg(long)]
    pub(crate) record: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) plan: PlanArgs,
    /// Grid cell edge in cm (for the log's height maps).
    #[arg(long, default_value_t = 1.0, value_parser = super::values::cell_cm)]
    pub(crate) cell_cm: f64,
    #[command(flatten)]
    pub(crate) models: ModelArgs,
    #[command(flatten)]
    pub(crate) pack: PackArgs,
}

pub(crate) fn exec(a: ServeArgs) -> Result<ExitCode> {
    use packline::line::{Line, LineConfig, VecSource};
    use packline::planner::{PlannerContext, SearchOptions};
    let pack = a.pack.config()?;
    let models = a.models.load_for(pack.bin)?;
    let budget = a.plan.budget();
    let types = std::sync::Arc::new(match &models.policy {
        Ok(m) => m.item_types.clone(),
        Err(_) => packline::data::ItemTypes::from_parcels(&[], 5),
    });
    let mut lines = Vec::new();
    for id in 1..=a.lines as u32 {
        let ctx = PlannerContext {
            cfg: pack,
            seed: a.plan.seed,
            known_items: Vec::new(),
            model: models.policy.clone(),
            lookahead_model: models.lookahead.clone(),
            gopt_model: models.gopt.clone(),
            search: SearchOptions::default(),
            lookahead: a.plan.lookahead.max(1),
        };
        let (mode, prod, mpc) = packline::line::planners(&a.planner, &ctx)?;
        lines.push(Line::new(
            LineConfig {
                id,
                name: format!("line {id}"),
                pack,
                lookahead: a.plan.lookahead.max(1),
                budget,
            },
            Box::new(VecSource::new(Vec::new())),
            prod,
            mpc,
            mode,
            types.clone(),
        ));
    }
    let recorder = match &a.record {
        Some(path) => {
            let config = packline::record::log_config(
                &pack,
                serde_json::json!({
                    "source": "packline serve",
                    "listen": a.listen,
                    "lines": a.lines,
                    "planner": a.planner,
                    "lookahead": a.plan.lookahead,
                    "trials": a.plan.trials,
                    "budget_ms": a.plan.budget_ms,
                    "model_hash": models.policy.as_ref().map(|m| m.hash()).unwrap_or_default(),
                }),
            );
            Some(packline::record::Recorder::create(
                path, &config, a.cell_cm,
            )?)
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
    let service = std::sync::Arc::new(packline::serve::Service::new(lines, recorder));
    service
        .run(listener, stop_flag())
        .context("serving the lines")?;
    eprintln!("stopped by a signal; the log is finished");
    Ok(ExitCode::SUCCESS)
}
