//! A critic refit: the critic's head learns the returns of the episodes the teacher plays, with
//! every other tensor frozen (`--fit-critic`).
//!
//! Why: the search values each plan's end with V(s_N). PPO fits V to the returns of the
//! *sampled policy* on *i.i.d.* parcels, but the state after a plan is followed by the *search*
//! (which packs better than the policy) on the *line's* stream (runs and batches,
//! `--episodes runs|stream`). Fitting V to the returns of the search's own episodes, drawn as the
//! line draws, is fitted value iteration's first step towards the value the search needs.
//!
//! Only the head after the pooled embedding (`critic.*`) learns, so the policy's logits stay bit
//! for bit those of the `--init` model, and the model file is a drop-in `--model` whose prior is
//! the shipped one. With `critic_backbone` the whole network learns from the value's error (the
//! embeddings and attention too, so the policy changes): a critic apart from the prior, for
//! `--critic`. Each round plays `episodes_per_update` teacher episodes and takes `epochs`
//! passes over them plus as many samples again drawn from earlier rounds (search episodes are
//! dear, so they are reused). The best round by the value's squared error on fixed held-out
//! teacher episodes is kept (`keep_last` keeps the last); the curve's `validation_utilization`
//! column holds that held-out squared error on `critic` rows.

use std::time::Instant;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::super::backbone::Backbone;
use super::super::blocks::clip_grad;
use super::curve::{Curve, CurveRow};
use super::episode::{Actor, Pool, episodes};
use super::loss::CHUNK;
use super::teacher::teacher_of;
use super::{TrainConfig, Trained};

/// Most samples kept from earlier rounds for replay.
const REPLAY_CAP: usize = 200_000;

/// A critic's input and the return it should predict.
type Target<I> = (I, f32);

/// The teacher's episodes from `seed`, `n` of them, as (value input, return) pairs, and their
/// mean utilization.
fn teacher_targets<B: Backbone>(
    net: &B,
    cfg: &TrainConfig,
    pool: Pool<'_>,
    seed: u64,
    n: usize,
) -> (Vec<Target<B::Input>>, f64) {
    let teacher = teacher_of(cfg);
    let (samples, util) = episodes(net, cfg, pool, seed, n, Actor::Teacher, true, teacher);
    let targets = samples.into_iter().map(|s| (s.vinp, s.ret)).collect();
    (targets, util)
}

/// Mean squared error of the critic on `targets`.
pub(super) fn value_mse<B: Backbone>(net: &B, targets: &[Target<B::Input>]) -> f64 {
    let sum: f64 = targets
        .par_iter()
        .map(|(inp, ret)| {
            let e = (net.value_forward(inp).0 - ret) as f64;
            e * e
        })
        .sum();
    sum / targets.len().max(1) as f64
}

/// The squared error's gradient (summed) over `batch`, for the head's parameters only.
fn head_gradient<B: Backbone>(
    net: &B,
    batch: &[&Target<B::Input>],
    head: &[std::ops::Range<usize>],
) -> (Vec<f32>, f64) {
    let parts: Vec<(Vec<f32>, f64)> = batch
        .par_chunks(CHUNK)
        .map(|c| {
            let mut g = vec![0.0f32; net.params().len()];
            let mut loss = 0.0;
            for (inp, ret) in c {
                let (v, cache) = net.value_forward(inp);
                let err = v - ret;
                loss += (err * err) as f64;
                net.value_backward(inp, &cache, 2.0 * err, &mut g);
            }
            (g, loss)
        })
        .collect();
    let mut grad = vec![0.0f32; net.params().len()];
    let mut loss = 0.0;
    for (g, l) in parts {
        for r in head {
            for i in r.clone() {
                grad[i] += g[i];
            }
        }
        loss += l;
    }
    (grad, loss)
}

/// Refits the critic's head of `net` (see the module's doc).
pub(super) fn fit_critic<B: Backbone>(
    mut net: B,
    pool: Pool<'_>,
    cfg: &TrainConfig,
    start: Instant,
) -> std::io::Result<Trained<B>> {
    let head = if cfg.critic_backbone {
        std::iter::once(0..net.params().len()).collect()
    } else {
        net.critic_head()
    };
    let mut adam = super::adam_for(&net, cfg);
    let mut curve = Curve::new(&cfg.curve)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xc417_1c00);
    let say = |s: String| super::say_if_verbose(cfg, s);
    let (held_out, teacher_validation) = teacher_targets(
        &net,
        cfg,
        pool,
        cfg.seed ^ 0x7a11_da7e_5eed,
        cfg.val_episodes,
    );
    let mut best_mse = value_mse(&net, &held_out);
    say(format!(
        "critic refit: {} ({teacher_validation:.4} on the validation episodes) plays; \
         held-out squared error of the value {best_mse:.5} over {} states",
        teacher_of(cfg).describe(),
        held_out.len()
    ));
    let mut best = net.clone();
    let mut best_update = 0;
    let mut replay: Vec<Target<B::Input>> = Vec::new();
    let mut update = 0u64;
    let stopped = || {
        cfg.stop
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst))
    };
    while update < cfg.updates && start.elapsed().as_secs_f64() < cfg.budget_s && !stopped() {
        update += 1;
        let seed = cfg
            .seed
            .wrapping_mul(1_000_003)
            .wrapping_add(update * 10_007);
        let (fresh, util) = teacher_targets(&net, cfg, pool, seed, cfg.episodes_per_update);
        let mut loss = 0.0;
        let mut seen = 0usize;
        for _ in 0..cfg.epochs {
            let mut order: Vec<&Target<B::Input>> = fresh.iter().collect();
            if !replay.is_empty() {
                order.extend((0..fresh.len()).map(|_| &replay[rng.gen_range(0..replay.len())]));
            }
            order.shuffle(&mut rng);
            for batch in order.chunks(cfg.minibatch) {
                let (mut grad, l) = head_gradient(&net, batch, &head);
                let n = batch.len().max(1) as f32;
                grad.iter_mut().for_each(|g| *g /= n);
                clip_grad(&mut grad, cfg.max_grad_norm);
                // Adam leaves a parameter whose gradient was always 0 exactly as it was.
                adam.step(net.params_mut(), &grad);
                loss += l;
                seen += batch.len();
            }
        }
        for t in fresh {
            if replay.len() < REPLAY_CAP {
                replay.push(t);
            } else {
                let i = rng.gen_range(0..REPLAY_CAP);
                replay[i] = t;
            }
        }
        let val = update
            .is_multiple_of(cfg.val_every)
            .then(|| value_mse(&net, &held_out));
        if let Some(v) = val
            && v < best_mse
        {
            best_mse = v;
            best = net.clone();
            best_update = update;
        }
        let train_mse = loss / seen.max(1) as f64;
        say(format!(
            "critic {update:>4} | teacher utilization {util:.4} | squared error {train_mse:.5}{} | {} in replay | {:.1} s of {:.0}",
            val.map(|v| format!(" | held out {v:.5} (best {best_mse:.5} at {best_update})"))
                .unwrap_or_default(),
            replay.len(),
            start.elapsed().as_secs_f64(),
            cfg.budget_s
        ));
        curve.push(CurveRow {
            phase: "critic",
            update,
            elapsed_s: start.elapsed().as_secs_f64(),
            train_utilization: util,
            entropy: 0.0,
            policy_loss: 0.0,
            value_loss: train_mse,
            validation: val,
        })?;
    }
    let last = value_mse(&net, &held_out);
    if last < best_mse || cfg.keep_last {
        best_mse = last;
        best = net;
        best_update = update;
    }
    say(format!(
        "kept the critic of round {best_update}: held-out squared error {best_mse:.5}; {:.1} s",
        start.elapsed().as_secs_f64()
    ));
    // The policy is the init model's, so its validation is too; measured again all the same.
    let best_val = super::episode::validate(&best, cfg, pool);
    Ok(Trained {
        best,
        best_val,
        best_update,
        curve: curve.rows,
        teacher_validation,
    })
}
