//! `packline train`: behaviour cloning then PPO for the policy and critic.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::args::*;

#[derive(Args)]
pub(crate) struct TrainArgs {
    /// Training parcels (CSV); episodes draw from them as `--episodes` says.
    #[arg(long)]
    pub(crate) train: PathBuf,
    /// How episodes draw their parcels: `iid` (each parcel at random from the file, the
    /// paper's training), `runs` (batches of 20–150 parcels over 2–12 of the file's parcels,
    /// each in runs of 1–4 identical ones, as lines see them) or `stream` (a contiguous stretch
    /// of the file in its order, for a time-ordered log).
    #[arg(long, value_enum, default_value = "iid")]
    pub(crate) episodes: packline::policy::train::EpisodeDraw,
    /// Where to write the model.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Wall-time budget in seconds.
    #[arg(long, default_value_t = 600.0, value_parser = super::values::seconds)]
    pub(crate) budget_s: f64,
    /// At most this many PPO updates (with a seed, the same count gives the same model).
    #[arg(long)]
    pub(crate) updates: Option<u64>,
    /// Seed of every random choice (the same seed gives the same output).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Write the training curve as CSV (default: OUT with .curve.csv).
    #[arg(long)]
    pub(crate) curve: Option<PathBuf>,
    /// Train the lookahead variant that sees N − 1 queued parcels (policy-lookahead).
    #[arg(long, default_value_t = 1, value_parser = super::values::lookahead)]
    pub(crate) lookahead: usize,
    /// Fine-tune this model (no behaviour cloning; its network configuration is kept).
    #[arg(long)]
    pub(crate) init: Option<PathBuf>,
    /// A trained model (either backbone) to learn from instead of MACS: behaviour cloning and
    /// `--dagger` copy its distribution over the same candidates.
    #[arg(long)]
    pub(crate) teacher: Option<PathBuf>,
    /// Rounds of DAgger distillation from `--teacher` before PPO (the student plays greedily,
    /// the teacher labels each state it reaches; `--episodes-per-update` episodes a round).
    #[arg(long, default_value_t = 0)]
    pub(crate) dagger: u64,
    /// MPC-3D-BP over the `--teacher` model teaches instead of the model alone, with this many
    /// trials per decision (expert iteration: the label is the search's move).
    #[arg(long, value_name = "TRIALS")]
    pub(crate) teacher_search: Option<u32>,
    /// The queue that `--teacher-search` sees, the current parcel included (N).
    #[arg(long, default_value_t = 4, value_parser = super::values::lookahead)]
    pub(crate) teacher_lookahead: usize,
    /// Save the last weights instead of the best validated (validation measures the greedy
    /// policy; a critic refit, `--teacher` the `--init` model, changes the critic).
    #[arg(long)]
    pub(crate) keep_last: bool,
    /// Refit only the critic of `--init` on the returns of the episodes the teacher plays
    /// (`--teacher`, with `--teacher-search` the search over it; MACS without one), drawn as
    /// `--episodes` says; `--updates` rounds of `--episodes-per-update` episodes. The policy
    /// stays bit for bit the `--init` model's.
    #[arg(long, requires = "init")]
    pub(crate) fit_critic: bool,
    /// With --fit-critic, the whole network learns from the value's error, not the critic's
    /// head alone: the policy changes, so use the result as `--critic` beside the shipped prior.
    #[arg(long, requires = "fit_critic")]
    pub(crate) critic_backbone: bool,
    /// Teacher episodes for the behaviour-cloning warm start.
    #[arg(long, default_value_t = 256)]
    pub(crate) bc_episodes: usize,
    /// Episodes per PPO update.
    #[arg(long, default_value_t = 32, value_parser = super::values::episodes)]
    pub(crate) episodes_per_update: usize,
    #[arg(long, default_value_t = 3e-4, value_parser = super::values::learning_rate)]
    pub(crate) lr: f32,
    #[arg(long, default_value_t = 0.01, value_parser = super::values::entropy)]
    pub(crate) entropy: f32,
    /// The network to train: `pct` (PCT-style graph attention) or `gopt` (GOPT's packing
    /// transformer).
    #[arg(long, default_value = "pct")]
    pub(crate) backbone: packline::policy::BackboneKind,
    /// Embedding width of a new network (default: 32 for pct, 64 for gopt).
    #[arg(long, value_parser = super::values::width)]
    pub(crate) width: Option<usize>,
    /// Feed-forward and critic hidden width of a new network (default: 64 for pct, 128 for gopt).
    #[arg(long, value_parser = super::values::width)]
    pub(crate) hidden: Option<usize>,
    /// Transformer blocks of a new gopt network.
    #[arg(long, default_value_t = 2, value_parser = super::values::layers)]
    pub(crate) layers: usize,
    /// EMS rows a new gopt network's critic sees.
    #[arg(long, default_value_t = 80, value_parser = super::values::ems_rows)]
    pub(crate) max_ems: usize,
    /// Validation episodes (fixed, seeded) that pick the best checkpoint.
    #[arg(long, default_value_t = 128, value_parser = super::values::episodes)]
    pub(crate) val_episodes: usize,
    /// Average the weights over PPO updates (exponential, this decay, e.g. 0.99); the average is
    /// what is validated and saved.
    #[arg(long, value_parser = super::values::ema_decay)]
    pub(crate) ema: Option<f32>,
    #[command(flatten)]
    pub(crate) read: ReadArgs,
    #[command(flatten)]
    pub(crate) pack: PackArgs,
}

pub(crate) fn exec(a: TrainArgs) -> Result<ExitCode> {
    use packline::planner::SearchOptions;
    use packline::planner::teacher::SearchTeacher;
    use packline::policy::gopt::GoptConfig;
    use packline::policy::net::NetConfig;
    use packline::policy::train::{Teach, TrainConfig, train};
    use packline::policy::{BackboneKind, NetworkConfig};
    use std::sync::Arc;
    let pack = a.pack.config()?;
    let pool = load_stream(&a.train, &a.read, &pack)?;
    let curve = a
        .curve
        .clone()
        .unwrap_or_else(|| a.out.with_extension("curve.csv"));
    let init = match &a.init {
        Some(p) => Some(packline::policy::Model::load(p)?.net),
        None => None,
    };
    if a.dagger > 0 && a.teacher.is_none() {
        bail!(
            "--dagger {} needs --teacher MODEL: DAgger distils a trained model",
            a.dagger
        );
    }
    let teacher = match &a.teacher {
        Some(p) => {
            let m = packline::policy::Model::load(p)?;
            if m.bin != pack.bin.as_array() {
                bail!(
                    "--teacher {} was trained for a {:?} bin, not this {:?} one",
                    p.display(),
                    m.bin,
                    pack.bin.as_array()
                );
            }
            let t: Arc<dyn Teach> = match a.teacher_search {
                Some(trials) => Arc::new(SearchTeacher {
                    model: Arc::new(m),
                    cfg: pack,
                    opts: SearchOptions::for_setting(pack.setting),
                    trials: trials.max(1),
                    lookahead: a.teacher_lookahead,
                }),
                None => Arc::new(m.net),
            };
            Some(t)
        }
        None if a.teacher_search.is_some() => {
            bail!("--teacher-search needs --teacher MODEL: the model the search runs over")
        }
        None => None,
    };
    let cfg = TrainConfig {
        teacher,
        dagger: a.dagger,
        keep_last: a.keep_last,
        fit_critic: a.fit_critic,
        critic_backbone: a.critic_backbone,
        pack,
        net: match &init {
            Some(n) => n.config(),
            None => match a.backbone {
                BackboneKind::Pct => NetworkConfig::Pct(NetConfig {
                    extra_items: a.lookahead.max(1) - 1,
                    d: a.width.unwrap_or(32).max(4),
                    hidden: a.hidden.unwrap_or(64).max(4),
                    ..NetConfig::default()
                }),
                BackboneKind::Gopt => {
                    if a.lookahead > 1 {
                        bail!(
                            "--lookahead is for the pct backbone; gopt sees the current parcel only"
                        );
                    }
                    NetworkConfig::Gopt(GoptConfig {
                        d: a.width.unwrap_or(64).max(4),
                        hidden: a.hidden.unwrap_or(128).max(4),
                        layers: a.layers.max(1),
                        max_ems: a.max_ems.max(1),
                    })
                }
            },
        },
        init,
        val_episodes: a.val_episodes.max(1),
        seed: a.seed,
        budget_s: a.budget_s,
        updates: a.updates.unwrap_or(u64::MAX),
        bc_episodes: a.bc_episodes,
        episodes_per_update: a.episodes_per_update.max(1),
        lr: a.lr,
        entropy: a.entropy,
        ema: a.ema,
        episodes: a.episodes,
        stop: Some(stop_flag()),
        curve: Some(curve.clone()),
        command: std::env::args().collect::<Vec<_>>().join(" "),
        ..TrainConfig::default()
    };
    // SIGINT or SIGTERM stops after the current update and still writes the best model.
    catch_stop_signals();
    let outcome =
        train(&pool, &cfg).with_context(|| format!("writing the curve {}", curve.display()))?;
    outcome
        .model
        .save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {} (validation utilization {:.4}, teacher {:.4}; curve {})",
        a.out.display(),
        outcome.model.provenance.validation_utilization,
        outcome.teacher_validation,
        curve.display()
    );
    Ok(ExitCode::SUCCESS)
}
