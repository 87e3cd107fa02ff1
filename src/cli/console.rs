//! `packline console` (and `packline` alone): the operator console on simulated or served lines.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;

use packline::packing::PackConfig;
use packline::planner::SearchOptions;

use super::args::*;

/// The demo's defaults, which the flags' defaults (and their help) are taken from.
fn demo() -> packline::console::DemoOptions {
    packline::console::DemoOptions::default()
}

/// The demo's wall-time budget per MPC decision, in ms.
fn demo_budget_ms() -> f64 {
    demo().budget.time.map_or(0.0, |t| t.as_secs_f64() * 1e3)
}

/// `--lines`' help, its default the demo's.
fn lines_help() -> String {
    format!(
        "Simulated lines, 1 to 9 (the first half on the production policy, the rest on MPC) \
         [default: the config file's, else {}]",
        demo().lines
    )
}

#[derive(Args)]
pub(crate) struct ConsoleArgs {
    /// Simulated lines, 1 to 9 (the first half on the production policy, the rest on MPC)
    /// [default: the config file's, else the demo's].
    #[arg(long, value_parser = super::values::console_lines, help = lines_help())]
    pub(crate) lines: Option<usize>,
    /// At most this many redraws a second.
    #[arg(long, default_value_t = demo().fps, value_parser = super::values::fps)]
    pub(crate) fps: u32,
    /// Seed of the demo's parcel streams and planners.
    #[arg(long, default_value_t = demo().seed)]
    pub(crate) seed: u64,
    /// Parcels per second per line at speed ×1.
    #[arg(long, default_value_t = demo().rate, value_parser = super::values::rate)]
    pub(crate) rate: f64,
    /// Wall-time budget of an MPC decision, in ms.
    #[arg(long, default_value_t = demo_budget_ms(), value_parser = super::values::millis)]
    pub(crate) budget_ms: f64,
    /// Record every line to this MCAP log while the console runs.
    #[arg(long)]
    pub(crate) record: Option<PathBuf>,
    /// Overwrite the `--record` log if it exists (without it, an existing log is refused).
    #[arg(long, requires = "record")]
    pub(crate) force: bool,
    /// Every line gets the same parcels, so the A/B panel compares the modes on the same parcels
    /// (the demo's default; kept so that older command lines work).
    #[arg(long, conflicts_with = "own_streams")]
    pub(crate) same_stream: bool,
    /// Each line gets its own parcels; the A/B panel then says its rows are not comparable.
    #[arg(long)]
    pub(crate) own_streams: bool,
    /// Watch the lines of a running `packline serve` at this address instead of simulated
    /// ones. Repeat it for a site (`NAME=ADDR`, e.g. `dock-3=10.0.0.7:7878`): the console then
    /// opens on the site overview, its lines named `NAME/LINE` (or the config's `[site]`).
    #[arg(long, value_name = "[NAME=]ADDR")]
    pub(crate) connect: Vec<packline::serve::site::Controller>,
    /// With --connect (or the config file's `connect`): the services' token file (`serve
    /// --token-file`), sent in `hello`.
    #[arg(long, value_name = "FILE")]
    pub(crate) token_file: Option<std::path::PathBuf>,
    /// The search the MPC lines run; the PROD lines run its policy (`gopt` for `mpc-gopt`,
    /// `policy` for the others).
    #[arg(long, default_value_t = demo().planner, value_parser = super::values::planner())]
    pub(crate) planner: packline::planner::PlannerKind,
    /// Stream the simulated lines live to Foxglove: a Foxglove WebSocket server on this
    /// loopback address (`127.0.0.1:8765`), with the log's topics and schemas (docs/foxglove.md).
    #[arg(long, value_name = "ADDR", value_parser = super::values::loopback_addr)]
    pub(crate) foxglove: Option<std::net::SocketAddr>,
    // The looks come after the console's own flags: a flattened group's heading (`Looks`)
    // would otherwise file the flags after it under its name.
    #[command(flatten)]
    pub(crate) look: LookArgs,
    // How the MPC lines' search values a plan's end past the queue, as `run`'s does.
    #[command(flatten)]
    pub(crate) end: PlanEndArgs,
    #[command(flatten)]
    pub(crate) models: ModelArgs,
}

pub(crate) fn exec(a: ConsoleArgs) -> Result<ExitCode> {
    use packline::console::{DemoOptions, RecordTo, demo_lines, run, start};
    // $XDG_CONFIG_HOME/packline/config.toml: the operator's defaults (flags win).
    let config = packline::console::config::load()?;
    let look = a.look.resolve(&config)?;
    let (theme, color, themes) = (look.theme, look.color, look.themes);
    let lines = a.lines.or(config.console.lines).unwrap_or(demo().lines);
    // The config's `connect` is a default for the plain console, not for a recording demo.
    let token = a.token_file.as_deref().map(read_token).transpose()?;
    let plain = a.record.is_none() && !a.same_stream && !a.own_streams;
    let mut site: Vec<packline::console::Watched> = a
        .connect
        .iter()
        .map(|c| (c.clone(), token.clone()))
        .collect();
    if site.is_empty() && plain {
        if !config.site.controllers.is_empty() {
            for c in &config.site.controllers {
                let t = c.token_file.as_deref().map(read_token).transpose()?;
                let ctl = packline::serve::site::Controller {
                    name: c.name.clone(),
                    addr: c.addr.clone(),
                };
                site.push((ctl, t.or_else(|| token.clone())));
            }
        } else if let Some(addr) = &config.console.connect {
            site.push((addr.parse().map_err(anyhow::Error::msg)?, token.clone()));
        }
    }
    let mut names = std::collections::HashSet::new();
    if let Some(dup) = site.iter().find(|c| !names.insert(c.0.name.clone())) {
        eprintln!(
            "packline: two services are named `{}`: give each --connect its own NAME=ADDR",
            dup.0.name
        );
        return Ok(ExitCode::from(2));
    }
    if !site.is_empty() {
        if a.record.is_some() || a.same_stream || a.own_streams {
            bail!(
                "--connect shows a service's lines: record them with `packline serve --record`, and feed them what you like"
            );
        }
        let opts = DemoOptions {
            theme,
            color,
            themes,
            fps: a.fps.max(1),
            ..DemoOptions::default()
        };
        let addrs: Vec<&str> = site.iter().map(|c| c.0.addr.as_str()).collect();
        let links = packline::console::connect_site(&site)
            .with_context(|| format!("connecting to packline serve at {}", addrs.join(", ")))?;
        run(links, &opts).context("running the console")?;
        return Ok(ExitCode::SUCCESS);
    }
    if !a.planner.is_search() {
        bail!(
            "--planner {} is not a search; the MPC lines run a search (mpc, mpc-gopt, ...) and the PROD lines its policy",
            a.planner
        );
    }
    let models = a.models.load_for(PackConfig::default().bin)?;
    let model = models.policy.clone().map_err(anyhow::Error::msg)?;
    let opts = DemoOptions {
        theme,
        color,
        themes,
        lines,
        fps: a.fps.max(1),
        seed: a.seed,
        rate: a.rate,
        // The demo's lines run the model set's trials, else the search's default, or what
        // the budget allows first.
        budget: budget_of(
            Some(
                models
                    .trials
                    .unwrap_or(SearchOptions::default().default_trials),
            ),
            Some(a.budget_ms),
        ),
        same_stream: !a.own_streams,
        planner: a.planner,
        end: a.end.fields().over(models.plan_end),
        ..DemoOptions::default()
    };
    if let Some(path) = &a.record {
        new_log(path, a.force)?;
    }
    // The demo's line, resolved once: its planners, the log's configuration and α's table
    // (that of the model the MPC lines' search runs on) all come from it.
    let types = match opts.planner.needs_model() {
        Some(packline::policy::BackboneKind::Gopt) => models.gopt.clone(),
        _ => models.policy.clone(),
    }
    .map(|m| m.item_types.clone())
    .unwrap_or_else(|_| model.item_types.clone());
    let spec = packline::line::LineSpec {
        pack: opts.pack,
        planner: a.planner.name().to_string(),
        seed: opts.seed,
        lookahead: 4,
        budget: opts.budget,
        timing: Default::default(),
        controller_timed: false,
        search: SearchOptions {
            end: opts.end,
            ..SearchOptions::for_setting(opts.pack.setting)
        },
        // The demo runs no `policy-lookahead`.
        models: packline::line::SpecModels {
            lookahead: None,
            ..models.spec_models()
        },
        known_items: packline::eval::known_sizes(&types),
        item_types: std::sync::Arc::new(types),
    };
    let record = a.record.as_ref().map(|path| {
        let mut own = spec.log_fields();
        own["source"] = serde_json::json!("console demo (jd-like generator)");
        own["lines"] = serde_json::json!(opts.lines);
        own["same_stream"] = serde_json::json!(opts.same_stream);
        own["seed"] = serde_json::json!(opts.seed);
        RecordTo {
            path: path.clone(),
            config: packline::record::log_config(&opts.pack, own),
            cell_cm: 1.0,
        }
    });
    // SIGTERM, SIGHUP (a dropped ssh session) and SIGINT quit as `q` does: the terminal is
    // restored and the recording finished.
    catch_stop_signals();
    let live = match a.foxglove {
        Some(addr) => {
            let view = packline::record::live::LiveView::start(addr, "packline console", 1.0)?;
            eprintln!(
                "foxglove: live view on ws://{}:{} (open \"Foxglove WebSocket\" there)",
                addr.ip(),
                view.port()
            );
            Some(view)
        }
        None => None,
    };
    let opts = DemoOptions {
        stop: Some(stop_flag()),
        live,
        ..opts
    };
    let lines = demo_lines(&spec, &opts)?;
    let links = start(lines, &opts, record).with_context(|| match &a.record {
        Some(p) => format!("starting the lines, recording to {}", p.display()),
        None => "starting the lines".to_string(),
    })?;
    run(links, &opts).context("running the console")?;
    Ok(ExitCode::SUCCESS)
}
