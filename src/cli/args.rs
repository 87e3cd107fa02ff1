//! The flag groups several commands share (packing, reading, models, looks, budget), and the
//! stop signals.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Result, anyhow, bail};
use clap::Args;

use packline::data::{self, ReadOptions, Units};
use packline::packing::{BinSpec, Gripper, OrientationSet, PackConfig, Setting, StabilityRule};
use packline::planner::{PlanEnd, PlanEndFields, PlanEndOptions, SearchOptions};

/// Options shared by every command that packs.
#[derive(Args, Clone, Debug)]
#[command(next_help_heading = "Packing")]
pub(crate) struct PackArgs {
    /// Bin size in grid cells, LxWxH.
    #[arg(long, default_value_t = PackConfig::default().bin)]
    pub(crate) bin: BinSpec,
    /// virtual or realistic (adds the gripper's safety envelope).
    #[arg(long, default_value_t = PackConfig::default().setting, value_parser = super::values::setting())]
    pub(crate) setting: Setting,
    /// Stability rule: support-polygon, area-corners or none.
    #[arg(long, default_value_t = PackConfig::default().stability, value_parser = super::values::stability())]
    pub(crate) stability: StabilityRule,
    /// Allowed orientations: 2 (horizontal rotations) or 6.
    #[arg(long, default_value_t = 2, value_parser = super::values::orientations())]
    pub(crate) orientations: u8,
    /// Gripper footprint in grid cells, XxY (Realistic setting).
    #[arg(long, default_value = "20x20", value_parser = super::values::gripper)]
    pub(crate) gripper: (u16, u16),
    /// Safety margin between the gripper and the cage walls, in grid cells (Realistic setting).
    #[arg(long, default_value_t = PackConfig::default().gripper.margin)]
    pub(crate) margin: u16,
    /// At most this many candidate placements per decision.
    #[arg(long, default_value_t = PackConfig::default().candidate_cap, value_parser = super::values::candidate_cap)]
    pub(crate) candidate_cap: usize,
}

impl PackArgs {
    pub(crate) fn config(&self) -> Result<PackConfig> {
        if self.orientations != 2 && self.orientations != 6 {
            bail!("--orientations must be 2 or 6, got {}", self.orientations);
        }
        let (gx, gy) = self.gripper;
        let cfg = PackConfig {
            bin: self.bin,
            orientations: if self.orientations == 6 {
                OrientationSet::All
            } else {
                OrientationSet::Horizontal
            },
            stability: self.stability,
            setting: self.setting,
            gripper: Gripper {
                size_x: gx,
                size_y: gy,
                margin: self.margin,
            },
            candidate_cap: self.candidate_cap.max(1),
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Options for reading parcel CSV.
#[derive(Args, Clone, Debug)]
#[command(next_help_heading = "Reading parcel CSV")]
pub(crate) struct ReadArgs {
    /// Units of dimension columns without a _cm/_mm suffix.
    #[arg(long, default_value = "cm")]
    pub(crate) units: Units,
    /// Grid cell edge in cm.
    #[arg(long, default_value_t = 1.0, value_parser = super::values::cell_cm)]
    pub(crate) cell_cm: f64,
    /// Count and report bad rows (and parcels too large for the bin) instead of stopping.
    #[arg(long)]
    pub(crate) skip_bad_rows: bool,
    /// The most parcels a file may expand to, row quantities counted (a named error past it).
    #[arg(long, default_value_t = data::DEFAULT_MAX_PARCELS)]
    pub(crate) max_parcels: usize,
}

impl ReadArgs {
    pub(crate) fn options(&self) -> Result<ReadOptions> {
        Ok(ReadOptions {
            units: self.units,
            cell_cm: self.cell_cm,
            skip_bad_rows: self.skip_bad_rows,
            max_parcels: self.max_parcels,
        })
    }
}

/// Which learned models the planners use.
#[derive(Args, Clone, Debug)]
#[command(next_help_heading = "Models")]
pub(crate) struct ModelArgs {
    /// The policy and critic (default: the model compiled into packline, models/default.json),
    /// or a model set (`{"format": "packline-model-set/1", "prior": FILE, "critics": [FILE, …]}`,
    /// paths relative to the set) whose critics' mean values the searches' plan ends.
    #[arg(long)]
    pub(crate) model: Option<PathBuf>,
    /// The policy that also sees the queued parcels, for `policy-lookahead`.
    #[arg(long)]
    pub(crate) lookahead_model: Option<PathBuf>,
    /// GOPT's network, for `gopt` and `mpc-gopt` (made with `packline train --backbone gopt`).
    #[arg(long)]
    pub(crate) gopt_model: Option<PathBuf>,
    /// A model whose critic values the searches' plan ends instead of the prior's own; repeat it
    /// for an ensemble (`mean − κ·sd`, κ from --pessimism). The prior's critic takes part only
    /// if its file is listed too. Without it, a model set's critics value them, and without
    /// --model the compiled-in search critics do (models/search-critic*.json, on the cage they
    /// were trained for). A departure:
    /// docs/lab/2026-12-24-results.md, "Critics apart" and "Stop 41".
    #[arg(long = "critic", value_name = "FILE")]
    pub(crate) critics: Vec<PathBuf>,
    /// Value the plan ends with the prior's own critic, as the paper does, not with the
    /// compiled-in search critics (models/search-critic*.json) that go with the compiled-in model,
    /// nor with a model set's critics.
    #[arg(long, conflicts_with = "critics")]
    pub(crate) own_critic: bool,
    /// Use a model trained for another bin size (GOPT's inputs are normalised to the bin, so it
    /// may carry over; the PCT-style net's are too, but it was not built to).
    #[arg(long)]
    pub(crate) allow_other_bin: bool,
}

impl ModelArgs {
    /// The policy model's file, as a report names it.
    pub(crate) fn model_name(&self) -> String {
        match &self.model {
            Some(p) => p.display().to_string(),
            None => "models/default.json, compiled in".to_string(),
        }
    }

    /// Whether the compiled-in search critics go with this run's models: the compiled-in model,
    /// no --critic and no --own-critic.
    fn default_critic(&self) -> bool {
        self.model.is_none() && self.critics.is_empty() && !self.own_critic
    }

    /// The models, each checked against the bin this run packs: one trained for another bin
    /// (without --allow-other-bin) is refused by name when a planner asks for it, so runs that
    /// need no model are not held up by the compiled-in one.
    pub(crate) fn load_for(&self, bin: BinSpec) -> Result<packline::eval::Models> {
        use packline::policy::{Model, NoModel};
        use std::sync::Arc;
        let mut models = self.load()?;
        // The compiled-in critics go with the compiled-in model on the bin all were trained for;
        // on another bin (--allow-other-bin) the prior's own critic values the plan ends.
        if self.default_critic() && models.critics.iter().any(|c| c.bin != bin.as_array()) {
            models.critics.clear();
            models.critic_source = "the prior's own critic".into();
        }
        if self.allow_other_bin {
            return Ok(models);
        }
        let other = |m: &Model, name: String| -> Option<NoModel> {
            (m.bin != bin.as_array()).then(|| NoModel::OtherBin {
                name,
                trained: m.bin,
                bin: bin.to_string(),
            })
        };
        if let Some(why) = models
            .policy
            .as_ref()
            .ok()
            .and_then(|m| other(m, self.model_name()))
        {
            models.policy = Err(Arc::new(why));
        }
        let gopt_name = models.gopt_source.clone();
        if let Some(why) = models.gopt.as_ref().ok().and_then(|m| other(m, gopt_name)) {
            models.gopt = Err(Arc::new(why));
        }
        // --critic files, or a model set's critics (checked against its prior's bin on load).
        for (m, p) in models.critics.iter().zip(&self.critics) {
            if let Some(why) = other(m, p.display().to_string()) {
                bail!(why);
            }
        }
        if let (Some(m), Some(p)) = (&models.lookahead, &self.lookahead_model)
            && let Some(why) = other(m, p.display().to_string())
        {
            bail!(why);
        }
        Ok(models)
    }

    fn load(&self) -> Result<packline::eval::Models> {
        use packline::policy::Model;
        use std::sync::Arc;
        // --model names a model file, or a model set: a prior, the critics that go with it,
        // and the settings its search was measured with.
        // Without it, the compiled-in set (models/default-set.json) is the model: default.json
        // with its search critics and settings; its errors wait for a planner that asks.
        let loaded = match &self.model {
            Some(p) => Ok(Model::load_any(p)?),
            None => Model::default_set(),
        };
        let (policy, set_critics, trials, set_gopt, set_end, lambda) = match loaded {
            Ok(packline::policy::Loaded {
                prior,
                critics,
                trials,
                gopt,
                plan_end,
                lambda,
            }) => (Ok(Arc::new(prior)), critics, trials, gopt, plan_end, lambda),
            Err(e) => (Err(Arc::new(e.into())), Vec::new(), None, None, None, None),
        };
        let plan_end = match &set_end {
            Some(fields) => PlanEndOptions::default()
                .with_fields(fields)
                .map_err(|why| anyhow!("{}: field `plan_end`: {why}", self.model_name()))?,
            None => PlanEndOptions::default(),
        };
        let lookahead = match &self.lookahead_model {
            Some(p) => Some(Arc::new(Model::load(p)?)),
            None => None,
        };
        // --gopt-model, else the model set's, else the compiled-in one.
        let (gopt, gopt_source) = match (&self.gopt_model, set_gopt) {
            (Some(p), _) => (Ok(Arc::new(Model::load(p)?)), p.display().to_string()),
            (None, Some((file, m))) => (
                Ok(Arc::new(m)),
                format!("{file} (model set {})", self.model_name()),
            ),
            (None, None) => (
                Model::default_gopt_model()
                    .map(Arc::new)
                    .map_err(|e| Arc::new(e.into())),
                "models/gopt-default.json, compiled in".into(),
            ),
        };
        let own = "the prior's own critic".to_string();
        let (critics, critic_source) = if !self.critics.is_empty() {
            let critics = self
                .critics
                .iter()
                .map(|p| Ok(Arc::new(Model::load(p)?)))
                .collect::<Result<_>>()?;
            let files: Vec<String> = self
                .critics
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            (critics, files.join(", "))
        } else if self.own_critic || set_critics.is_empty() {
            (Vec::new(), own)
        } else {
            let files: Vec<&str> = set_critics.iter().map(|(f, _)| f.as_str()).collect();
            let named = match files.as_slice() {
                [one] => one.to_string(),
                many => format!("the mean of {}", many.join(", ")),
            };
            let critics = set_critics.into_iter().map(|(_, m)| Arc::new(m)).collect();
            let source = match &self.model {
                Some(set) => format!("{named} (model set {})", set.display()),
                None => format!("{named}, compiled in"),
            };
            (critics, source)
        };
        Ok(packline::eval::Models {
            policy,
            lookahead,
            gopt,
            critics,
            critic_source,
            gopt_source,
            trials,
            plan_end,
            lambda,
        })
    }
}

/// How the console looks.
#[derive(Args, Clone, Debug, Default)]
#[command(next_help_heading = "Looks")]
pub(crate) struct LookArgs {
    /// Theme: dark, light, high-contrast, mono (the TOML files in themes/) or one of the user's
    /// ($XDG_CONFIG_HOME/packline/themes/NAME.toml) [default: the config file's, else dark].
    #[arg(long, value_parser = super::values::theme())]
    pub(crate) theme: Option<String>,
    /// Colour depth: auto, truecolor, 256, 16 or none (auto honours NO_COLOR) [default: the
    /// config file's, else auto].
    #[arg(long, value_parser = super::values::color())]
    pub(crate) color: Option<String>,
}

/// What the console looks like: the theme, the colour depth, and every theme `t` cycles.
pub(crate) struct Look {
    pub(crate) theme: packline::console::theme::Theme,
    pub(crate) color: packline::console::theme::ColorMode,
    pub(crate) themes: Vec<packline::console::theme::Theme>,
}

impl LookArgs {
    /// The flags, else the config file's `[console]` defaults, else the built-in ones.
    pub(crate) fn resolve(&self, config: &packline::console::config::Config) -> Result<Look> {
        use packline::console::config;
        let user = config::user_themes()?;
        let themes = config::all_themes(&user);
        let name = self
            .theme
            .as_deref()
            .or(config.console.theme.as_deref())
            .unwrap_or("dark");
        let theme = config::find(&themes, name)?;
        let depth = self
            .color
            .as_deref()
            .or(config.console.color.as_deref())
            .unwrap_or("auto");
        let mut color: packline::console::theme::ColorMode =
            depth.parse().map_err(anyhow::Error::msg)?;
        if std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty()) {
            color = packline::console::theme::ColorMode::None;
        }
        Ok(Look {
            theme,
            color,
            themes,
        })
    }
}

/// Reads a stream and refuses parcels that fit the bin in no orientation (or, with
/// `--skip-bad-rows`, drops and reports them); `seq` is renumbered to the stream position.
pub(crate) fn load_stream(
    path: &std::path::Path,
    read: &ReadArgs,
    cfg: &PackConfig,
) -> Result<Vec<packline::parcel::Parcel>> {
    let report = data::read_parcels(path, &read.options()?)?;
    for e in &report.skipped {
        eprintln!("skipped: {e}");
    }
    let oversized = data::oversized(&report.parcels, |d| cfg.bin.admits(d, cfg.orientations));
    if !oversized.is_empty() {
        if !read.skip_bad_rows {
            bail!(
                "{} (and {} more such parcels; --skip-bad-rows drops them)",
                oversized[0],
                oversized.len() - 1
            );
        }
        for e in &oversized {
            eprintln!("skipped: {e}");
        }
    }
    if !report.skipped.is_empty() || !oversized.is_empty() {
        eprintln!(
            "{}: {} bad rows and {} oversized parcels skipped",
            path.display(),
            report.skipped.len(),
            oversized.len()
        );
    }
    let mut parcels: Vec<_> = report
        .parcels
        .into_iter()
        .filter(|p| cfg.bin.admits(p.dims, cfg.orientations))
        .collect();
    for (i, p) in parcels.iter_mut().enumerate() {
        p.seq = i as u32;
    }
    if parcels.is_empty() {
        bail!("{}: no parcels", path.display());
    }
    Ok(parcels)
}

/// A run's summary line: on stdout, or on stderr under `--json` so that stdout stays JSON.
pub(crate) fn summarise(out: &mut impl Write, json: bool, text: &str) -> Result<()> {
    if json {
        eprintln!("{text}");
    } else {
        writeln!(out, "{text}")?;
    }
    Ok(())
}

/// `--trials`' help, its default taken from the search options.
fn trials_help() -> String {
    let compiled = packline::policy::Model::default_set_trials()
        .map(|n| format!(" (without --model, models/default-set.json's: {n})"))
        .unwrap_or_default();
    format!(
        "Search trials per decision (searches only), when no --budget-ms is given [default: a model set's `trials`{compiled}, else {}]",
        packline::planner::SearchOptions::default().default_trials
    )
}

/// How a planner plans: the lookahead it sees, its budget per decision (trials, wall time, or
/// both: whichever ends first) and the seed of its random choices.
#[derive(Args, Clone, Copy, Debug)]
#[command(next_help_heading = "Planning")]
pub(crate) struct PlanArgs {
    /// Lookahead queue length N (the current parcel included).
    #[arg(long, default_value_t = 4, value_parser = super::values::lookahead)]
    pub(crate) lookahead: usize,
    /// Search trials per decision (searches only), when no --budget-ms is given: the search
    /// options' default (the help shows it from there).
    #[arg(long, value_parser = super::values::trials, help = trials_help())]
    pub(crate) trials: Option<u32>,
    /// Wall-time budget per decision, in ms (the search stops at whichever ends first).
    #[arg(long, value_parser = super::values::millis)]
    pub(crate) budget_ms: Option<f64>,
    /// Seed of every random choice (the same seed gives the same run).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    #[command(flatten)]
    pub(crate) end: PlanEndArgs,
    /// κ of the --critic ensemble's value, `mean − κ·sd` over the critics (0: their mean).
    #[arg(long, default_value_t = SearchOptions::default().pessimism, value_parser = super::values::pessimism)]
    pub(crate) pessimism: f64,
}

/// How the searches value a plan's end past the queue: the flags of `eval`, `run`, `serve` and
/// the console alike. Each flag not given is the model set's (`plan_end` in a set named by
/// `--model`), else the default's.
#[derive(Args, Clone, Copy, Debug)]
#[command(next_help_heading = "The plan's end")]
pub(crate) struct PlanEndArgs {
    /// How the searches value a plan's end past the queue: `paper` (Σ r′ + V, the paper's
    /// formula), `forecast` (K copies of the queue's last parcel, then V), `run` (the forecast
    /// where the stream's parcels came in runs lately, else V), `blend` (the forecast weighted
    /// by how often they did) or `mix` (the mean over continuations drawn from the recent
    /// parcels and the training table). A departure: docs/lab/2026-12-24-results.md, "The plan's end"
    /// [default: a model set's `plan_end`, else run].
    #[arg(long, value_enum)]
    pub(crate) plan_end: Option<PlanEnd>,
    /// Parcels in each continuation past the queue (0: the paper's value, whatever --plan-end)
    /// [default: a model set's `forecast` (without --model, models/default-set.json's: 8), else
    /// 4].
    #[arg(long, value_parser = super::values::forecast)]
    pub(crate) forecast: Option<usize>,
    /// Continuations `--plan-end mix` averages over (each of --forecast parcels) [default: a
    /// model set's `mix_samples`, else 4].
    #[arg(long, value_parser = super::values::mix_samples)]
    pub(crate) mix_samples: Option<usize>,
    /// Placements of each continuation parcel tried: the policy's M most likely, the one with
    /// the most r′ + V after it taken (1: the policy's most likely alone) [default: a model
    /// set's `end_moves`, else 1].
    #[arg(long, value_parser = super::values::end_moves)]
    pub(crate) end_moves: Option<usize>,
}

impl PlanEndArgs {
    /// The fields these flags give, to lay over a model set's plan end, else the default.
    pub(crate) fn fields(&self) -> PlanEndFields {
        PlanEndFields {
            plan_end: self.plan_end,
            forecast: self.forecast,
            mix_samples: self.mix_samples,
            end_moves: self.end_moves,
        }
    }
}

/// The flags that name `end`: what a report says the searches ran, and what reruns them.
pub(crate) fn plan_end_flags(end: &PlanEndOptions) -> String {
    format!(
        "--plan-end {} --forecast {} --mix-samples {} --end-moves {}",
        plan_end_name(end.plan_end),
        end.forecast,
        end.mix_samples,
        end.end_moves
    )
}

/// A plan end's name, as `--plan-end` and a model set's `plan_end` take it.
fn plan_end_name(p: PlanEnd) -> String {
    use clap::ValueEnum;
    p.to_possible_value()
        .map(|v| v.get_name().to_string())
        .unwrap_or_default()
}

impl PlanArgs {
    pub(crate) fn budget(&self) -> packline::planner::Budget {
        budget_of(self.trials, self.budget_ms)
    }

    /// The search's settings: the setting's defaults, with this command's plan end (its flags
    /// over the model set's), and the trials a model set asks for where no budget is named
    /// (`models.trials`).
    pub(crate) fn search(
        &self,
        setting: Setting,
        models: &packline::eval::Models,
    ) -> SearchOptions {
        let defaults = SearchOptions::for_setting(setting);
        SearchOptions {
            pessimism: self.pessimism,
            default_trials: models.trials.unwrap_or(defaults.default_trials),
            lambda: models.lambda.unwrap_or(defaults.lambda),
            end: self.end.fields().over(models.plan_end),
            ..defaults
        }
    }

    /// The one resolution of a line ([`packline::line::LineSpec`]): the planner `planner` on
    /// `pack`, with `models`, this command's budget, search and lookahead, and the item types
    /// of the model's training table (else of `stream`, the parcels the line will pack; else
    /// none). `controller_timed`: a controller times each decision (`serve`).
    pub(crate) fn spec(
        &self,
        planner: &str,
        pack: PackConfig,
        models: &packline::eval::Models,
        stream: Option<&[packline::parcel::Parcel]>,
        timing: packline::line::timing::TimePolicy,
        controller_timed: bool,
    ) -> packline::line::LineSpec {
        use std::sync::Arc;
        let (types, known) = match (&models.policy, stream) {
            (Ok(m), _) => (
                m.item_types.clone(),
                packline::eval::known_sizes(&m.item_types),
            ),
            (Err(_), Some(s)) => packline::eval::training_tables(s, &pack),
            (Err(_), None) => packline::eval::training_tables(&[], &pack),
        };
        packline::line::LineSpec {
            pack,
            planner: planner.to_string(),
            seed: self.seed,
            lookahead: self.lookahead.max(1),
            budget: self.budget(),
            timing,
            controller_timed,
            search: self.search(pack.setting, models),
            models: models.spec_models(),
            item_types: Arc::new(types),
            known_items: known,
        }
    }
}

pub(crate) fn budget_of(trials: Option<u32>, budget_ms: Option<f64>) -> packline::planner::Budget {
    packline::planner::Budget {
        trials,
        // In range by its value parser (`super::values::millis`).
        time: budget_ms.map(|ms| std::time::Duration::from_secs_f64(ms / 1e3)),
        cap: None,
    }
}

/// Set by SIGINT, SIGTERM or SIGHUP: finish the log and stop.
pub(crate) static STOP_FLAG: std::sync::LazyLock<std::sync::Arc<std::sync::atomic::AtomicBool>> =
    std::sync::LazyLock::new(Default::default);

/// The flag the signals set, for as long as the program runs.
pub(crate) fn stop_flag() -> &'static std::sync::atomic::AtomicBool {
    &STOP_FLAG
}

pub(crate) fn catch_stop_signals() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    // An operator's ssh session that drops hangs up the console: finish the log then too. A
    // second SIGINT or SIGTERM, while the first is still being acted on, exits at once (code
    // 130): an operator or a supervisor can always end the process.
    for sig in [SIGINT, SIGTERM] {
        if let Err(e) =
            signal_hook::flag::register_conditional_shutdown(sig, 130, STOP_FLAG.clone())
        {
            eprintln!("packline: cannot catch signal {sig}: {e}");
        }
    }
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        if let Err(e) = signal_hook::flag::register(sig, std::sync::Arc::clone(&STOP_FLAG)) {
            eprintln!("packline: cannot catch signal {sig}: {e}");
        }
    }
}

/// Refuses to overwrite the log at `path` unless `force`: a log is the record of what a line
/// did, and a restarted service or a repeated command must not erase it without a word.
pub(crate) fn new_log(path: &std::path::Path, force: bool) -> anyhow::Result<()> {
    // `symlink_metadata`: a link (even one to nowhere) is there too, and writing through it
    // would overwrite whatever it names.
    if !force && std::fs::symlink_metadata(path).is_ok() {
        anyhow::bail!(
            "{} exists: give another path, or --force to overwrite it",
            path.display()
        );
    }
    Ok(())
}

/// Whether two paths name the same file: the same device and inode (a hard link or a symlink
/// to it counts), else the same canonical path.
pub(crate) fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => a == b,
        },
    }
}

/// The token in the first line of `f` (`serve --token-file`, and the clients' `--token-file`).
pub(crate) fn read_token(f: &std::path::Path) -> anyhow::Result<String> {
    use anyhow::Context;
    let text = std::fs::read_to_string(f)
        .with_context(|| format!("reading the token file {}", f.display()))?;
    // The first line that is not a comment; in a service's roles file (`ROLE NAME TOKEN`) the
    // token is its last word.
    let t = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .find(|l| !l.is_empty())
        .and_then(|l| l.split_whitespace().last())
        .unwrap_or("")
        .to_string();
    if t.len() < 16 {
        anyhow::bail!(
            "{}: line 1: the token is {} characters; use at least 16 (e.g. `openssl rand -hex 16`)",
            f.display(),
            t.len()
        );
    }
    Ok(t)
}
