//! Training the policy and critic: behaviour cloning from the best heuristic (MACS, restricted to
//! the policy's own candidate set) as a warm start, then PPO with γ = 1, reward = volume ratio,
//! an entropy bonus and gradient clipping. Episodes draw parcels i.i.d. from the training pool.
//!
//! A trained model can stand in for MACS as the teacher (`teacher`): it scores the same
//! candidates, and the student is cloned on its whole distribution (soft targets), not only its
//! choice. `dagger` rounds then distil on the student's own states (DAgger, Ross et al. 2011: the
//! student plays greedily, and the teacher labels every state it reaches), before any PPO. This
//! is how a new backbone catches up with a trained one on a small compute budget; GOPT's paper
//! trains by PPO alone.
//!
//! Determinism: every episode has its own seed, gradients are summed over fixed chunks in a fixed
//! order, so a seed and a number of updates give the same model on any number of threads. A
//! wall-time budget only decides where that sequence stops.

mod critic_fit;
mod curve;
mod episode;
mod loss;
mod teacher;
#[cfg(test)]
mod tests;

use std::path::PathBuf;
use std::time::Instant;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::backbone::{Backbone, Network, NetworkConfig};
use super::blocks::{Adam, AdamConfig};
use super::model::{Model, Provenance};
use super::net::NetConfig;
use crate::data::ItemTypes;
use crate::packing::PackConfig;
use crate::parcel::Parcel;

use curve::Curve;
pub use curve::CurveRow;
pub use episode::EpisodeDraw;
use episode::{Actor, Pool, Sample, episodes, validate};
use loss::{Loss, Stats, blend, step};
use teacher::teacher_of;
pub use teacher::{Label, Teach, one_hot};

#[derive(Clone, Debug)]
pub struct TrainConfig {
    pub pack: PackConfig,
    /// The backbone and its size (ignored with `init`, whose configuration is kept).
    pub net: NetworkConfig,
    pub seed: u64,
    /// Stop after this much wall time (seconds), whatever `updates` says.
    pub budget_s: f64,
    /// PPO updates to run (at most).
    pub updates: u64,
    /// Teacher episodes for behaviour cloning, and passes over them.
    pub bc_episodes: usize,
    pub bc_epochs: usize,
    pub episodes_per_update: usize,
    pub epochs: usize,
    pub minibatch: usize,
    pub lr: f32,
    pub clip: f32,
    pub entropy: f32,
    pub value_coef: f32,
    pub max_grad_norm: f32,
    pub val_episodes: usize,
    /// Validate every this many updates.
    pub val_every: u64,
    /// Write the training curve here (CSV).
    pub curve: Option<PathBuf>,
    /// The command line, recorded in the model.
    pub command: String,
    /// Print one line per update to stderr.
    pub verbose: bool,
    /// Start from these weights (fine-tuning) instead of a fresh network and behaviour cloning.
    pub init: Option<Network>,
    /// A teacher to clone instead of MACS: a trained network (either backbone), or a search
    /// over one (`planner::teacher`); its distribution over the same candidates is the target.
    pub teacher: Option<std::sync::Arc<dyn Teach>>,
    /// Rounds of DAgger distillation from the teacher, after behaviour cloning and before PPO;
    /// each plays `episodes_per_update` episodes and runs `epochs` passes over them.
    pub dagger: u64,
    /// Keep the last weights, not the best validated: for a refit of the critic
    /// (`teacher` = `init`), where the greedy policy's validation does not see what changes.
    pub keep_last: bool,
    /// Keep an exponential moving average of the weights over PPO updates with this decay
    /// (e.g. 0.99) and validate and keep that average instead of the raw weights: PPO's policy
    /// swings from update to update, and the average sits nearer the middle of the swing.
    pub ema: Option<f32>,
    /// Refit only the critic's head on the returns of the teacher's episodes, `updates` rounds
    /// ([`critic_fit`]); needs `init`.
    pub fit_critic: bool,
    /// With `fit_critic`, the whole network learns from the value's error, not the head alone:
    /// the policy changes, so the result is for `--critic` (a critic apart from the prior).
    pub critic_backbone: bool,
    /// How episodes (training and validation) draw their parcels from the pool.
    pub episodes: EpisodeDraw,
    /// Set (by a signal handler) to stop after the current update and keep the best so far.
    pub stop: Option<&'static std::sync::atomic::AtomicBool>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            init: None,
            teacher: None,
            dagger: 0,
            keep_last: false,
            fit_critic: false,
            critic_backbone: false,
            ema: None,
            stop: None,
            episodes: EpisodeDraw::Iid,
            pack: PackConfig::default(),
            net: NetworkConfig::Pct(NetConfig::default()),
            seed: 0,
            budget_s: 600.0,
            updates: u64::MAX,
            bc_episodes: 256,
            bc_epochs: 8,
            episodes_per_update: 32,
            epochs: 4,
            minibatch: 256,
            lr: 3e-4,
            clip: 0.2,
            entropy: 0.01,
            value_coef: 0.5,
            max_grad_norm: 0.5,
            val_episodes: 128,
            val_every: 5,
            curve: None,
            command: String::new(),
            verbose: true,
        }
    }
}

pub struct TrainOutcome {
    pub model: Model,
    pub curve: Vec<CurveRow>,
    /// Mean utilization of the teacher (MACS, or the teacher model) on the validation episodes,
    /// for reference.
    pub teacher_validation: f64,
}

/// What training one backbone gives back.
struct Trained<B> {
    best: B,
    best_val: f64,
    best_update: u64,
    curve: Vec<CurveRow>,
    teacher_validation: f64,
}

/// Trains a model on `pool` (the training parcels).
pub fn train(pool: &[Parcel], cfg: &TrainConfig) -> std::io::Result<TrainOutcome> {
    assert!(!pool.is_empty(), "the training pool is empty");
    let start = Instant::now();
    let draws = Pool {
        parcels: pool,
        draw: cfg.episodes,
    };
    let net = cfg
        .init
        .clone()
        .unwrap_or_else(|| Network::new(cfg.net, cfg.seed));
    let (best, t) = match net {
        Network::Pct(n) => {
            let t = train_backbone(n, draws, cfg, start)?;
            (Network::from(t.best.clone()), t.forget())
        }
        Network::Gopt(n) => {
            let t = train_backbone(n, draws, cfg, start)?;
            (Network::from(t.best.clone()), t.forget())
        }
    };
    let bucket = ItemTypes::default_bucket(cfg.pack.bin.l.min(cfg.pack.bin.w).min(cfg.pack.bin.h));
    let model = Model {
        net: best,
        bin: cfg.pack.bin.as_array(),
        setting: cfg.pack.setting.to_string(),
        stability: cfg.pack.stability.to_string(),
        item_types: ItemTypes::from_parcels(pool, bucket),
        provenance: Provenance {
            command: cfg.command.clone(),
            seed: cfg.seed,
            updates: t.best_update,
            wall_s: start.elapsed().as_secs_f64(),
            validation_utilization: t.best_val,
        },
    };
    Ok(TrainOutcome {
        model,
        curve: t.curve,
        teacher_validation: t.teacher_validation,
    })
}

impl<B> Trained<B> {
    /// The outcome without the network (moved out before).
    fn forget(self) -> Trained<()> {
        Trained {
            best: (),
            best_val: self.best_val,
            best_update: self.best_update,
            curve: self.curve,
            teacher_validation: self.teacher_validation,
        }
    }
}

/// Adam over every parameter of `net`, at `cfg`'s learning rate.
fn adam_for<B: Backbone>(net: &B, cfg: &TrainConfig) -> Adam {
    Adam::new(
        net.params().len(),
        AdamConfig {
            lr: cfg.lr,
            ..AdamConfig::default()
        },
    )
}

/// A line of the training log on stderr, when `cfg.verbose`.
fn say_if_verbose(cfg: &TrainConfig, s: String) {
    if cfg.verbose {
        eprintln!("{s}");
    }
}

/// Trains one backbone: the policy and critic, or the critic's head alone.
fn train_backbone<B: Backbone>(
    net: B,
    pool: Pool<'_>,
    cfg: &TrainConfig,
    start: Instant,
) -> std::io::Result<Trained<B>> {
    if cfg.fit_critic {
        critic_fit::fit_critic(net, pool, cfg, start)
    } else {
        policy_and_critic(net, pool, cfg, start)
    }
}

/// Behaviour cloning (unless fine-tuning `init`), then PPO, on one backbone.
fn policy_and_critic<B: Backbone>(
    mut net: B,
    pool: Pool<'_>,
    cfg: &TrainConfig,
    start: Instant,
) -> std::io::Result<Trained<B>> {
    let fine_tune = cfg.init.is_some();
    let mut adam = adam_for(&net, cfg);
    let mut curve = Curve::new(&cfg.curve)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5a3b_1e00);
    let say = |s: String| say_if_verbose(cfg, s);
    let teacher = teacher_of(cfg);
    let teacher_validation = {
        let base = cfg.seed ^ 0x7a11_da7e_5eed;
        episodes(
            &net,
            cfg,
            pool,
            base,
            cfg.val_episodes,
            Actor::Teacher,
            false,
            teacher,
        )
        .1
    };
    say(format!(
        "teacher ({} over the policy's candidates) on the validation episodes: {teacher_validation:.4}",
        teacher.describe()
    ));

    // Behaviour cloning (not when fine-tuning a trained network).
    let bc_episodes = if fine_tune { 0 } else { cfg.bc_episodes };
    let (bc_samples, bc_util) = episodes(
        &net,
        cfg,
        pool,
        cfg.seed.wrapping_mul(31),
        bc_episodes,
        Actor::Teacher,
        true,
        teacher,
    );
    for epoch in 0..if fine_tune { 0 } else { cfg.bc_epochs } {
        if start.elapsed().as_secs_f64() > cfg.budget_s * 0.5 {
            break;
        }
        let mut order: Vec<&Sample<B::Input>> = bc_samples.iter().collect();
        order.shuffle(&mut rng);
        let mut acc = Stats::default();
        let mut batches = 0;
        for batch in order.chunks(cfg.minibatch) {
            let s = step(&mut net, &mut adam, batch, Loss::Clone, cfg);
            acc.add(s);
            batches += 1;
        }
        let b = batches.max(1) as f64;
        let last = epoch + 1 == cfg.bc_epochs;
        let val = last.then(|| validate(&net, cfg, pool));
        say(format!(
            "bc epoch {:>2} | {} samples | cross-entropy {:.4} | entropy {:.3} | value loss {:.5}{} | {:.1} s of {:.0}",
            epoch + 1,
            bc_samples.len(),
            acc.policy_loss / b,
            acc.entropy / b,
            acc.value_loss / b,
            val.map(|v| format!(" | validation {v:.4}"))
                .unwrap_or_default(),
            start.elapsed().as_secs_f64(),
            cfg.budget_s
        ));
        curve.push(CurveRow {
            phase: "bc",
            update: epoch as u64 + 1,
            elapsed_s: start.elapsed().as_secs_f64(),
            train_utilization: bc_util,
            entropy: acc.entropy / b,
            policy_loss: acc.policy_loss / b,
            value_loss: acc.value_loss / b,
            validation: val,
        })?;
    }
    let mut best_val = validate(&net, cfg, pool);
    let mut best = net.clone();
    let mut best_update = 0;
    // The averaged weights (with `cfg.ema`); it is what is validated and kept.
    let mut avg = cfg.ema.map(|decay| (decay, net.clone()));

    // DAgger rounds (with a teacher model), then PPO; one numbering for both.
    let dagger = if cfg.teacher.is_some() { cfg.dagger } else { 0 };
    let total = dagger.saturating_add(cfg.updates);
    let mut update = 0u64;
    let stopped = || {
        cfg.stop
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst))
    };
    while update < total && start.elapsed().as_secs_f64() < cfg.budget_s && !stopped() {
        update += 1;
        let distil = update <= dagger;
        // With a known number of updates PPO's learning rate decays linearly to a tenth (by
        // update count, not wall time, so the run stays deterministic).
        if !distil && cfg.updates != u64::MAX {
            let ppo = update - dagger;
            adam.lr = cfg.lr * (1.0 - 0.9 * (ppo as f32 / cfg.updates as f32));
        }
        let base = cfg
            .seed
            .wrapping_mul(1_000_003)
            .wrapping_add(update * 10_007);
        let actor = if distil { Actor::Dagger } else { Actor::Sample };
        let (mut samples, train_util) = episodes(
            &net,
            cfg,
            pool,
            base,
            cfg.episodes_per_update,
            actor,
            true,
            teacher,
        );
        // Advantages against the critic, normalised over the update.
        let values: Vec<f32> = samples
            .par_iter()
            .map(|s| net.value_forward(&s.vinp).0)
            .collect();
        for (s, v) in samples.iter_mut().zip(&values) {
            s.adv = s.ret - v;
        }
        let n = samples.len().max(1) as f32;
        let mean = samples.iter().map(|s| s.adv).sum::<f32>() / n;
        let std = (samples
            .iter()
            .map(|s| (s.adv - mean) * (s.adv - mean))
            .sum::<f32>()
            / n)
            .sqrt()
            .max(1e-6);
        for s in samples.iter_mut() {
            s.adv = (s.adv - mean) / std;
        }
        let mut acc = Stats::default();
        let mut batches = 0;
        for _ in 0..cfg.epochs {
            let mut order: Vec<&Sample<B::Input>> = samples.iter().collect();
            order.shuffle(&mut rng);
            for batch in order.chunks(cfg.minibatch) {
                let loss = if distil {
                    Loss::Clone
                } else {
                    Loss::Ppo {
                        clip: cfg.clip,
                        entropy: cfg.entropy,
                    }
                };
                let s = step(&mut net, &mut adam, batch, loss, cfg);
                acc.add(s);
                batches += 1;
            }
        }
        let b = batches.max(1) as f64;
        if let Some((decay, a)) = avg.as_mut() {
            blend(a, &net, *decay);
        }
        let kept = avg.as_ref().map_or(&net, |(_, a)| a);
        let val = update
            .is_multiple_of(cfg.val_every)
            .then(|| validate(kept, cfg, pool));
        if let Some(v) = val
            && v > best_val
        {
            best_val = v;
            best = kept.clone();
            best_update = update;
        }
        say(format!(
            "{} {update:>4}/{total} | {} steps | utilization {train_util:.4} | entropy {:.3} | {} {:.4} | value loss {:.5}{} | {:.1} s of {:.0}",
            if distil { "dagger" } else { "update" },
            samples.len(),
            acc.entropy / b,
            if distil { "cross-entropy" } else { "surrogate" },
            acc.policy_loss / b,
            acc.value_loss / b,
            val.map(|v| format!(" | validation {v:.4} (best {best_val:.4} at {best_update})"))
                .unwrap_or_default(),
            start.elapsed().as_secs_f64(),
            cfg.budget_s
        ));
        curve.push(CurveRow {
            phase: if distil { "dagger" } else { "ppo" },
            update,
            elapsed_s: start.elapsed().as_secs_f64(),
            train_utilization: train_util,
            entropy: acc.entropy / b,
            policy_loss: acc.policy_loss / b,
            value_loss: acc.value_loss / b,
            validation: val,
        })?;
    }
    let kept = avg.as_ref().map_or(&net, |(_, a)| a);
    let final_val = validate(kept, cfg, pool);
    if final_val > best_val || cfg.keep_last {
        best_val = final_val;
        best = kept.clone();
        best_update = update;
    }
    if stopped() {
        say(format!(
            "stopped by a signal after update {update}; keeping {}",
            if cfg.keep_last {
                "the last weights"
            } else {
                "the best so far"
            }
        ));
    }
    say(format!(
        "best validation utilization {best_val:.4} (update {best_update}); {:.1} s",
        start.elapsed().as_secs_f64()
    ));
    Ok(Trained {
        best,
        best_val,
        best_update,
        curve: curve.rows,
        teacher_validation,
    })
}
