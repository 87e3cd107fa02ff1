//! Episodes: how their parcels are drawn from the training pool, and one bin packed by an actor
//! into samples with their returns.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::super::argmax;
use super::super::backbone::Backbone;
use super::super::blocks::softmax;
use super::TrainConfig;
use super::teacher::{Macs, Teach};
use crate::packing::{Bin, PackConfig};
use crate::parcel::Parcel;

/// One decision of an episode, ready for a gradient.
#[derive(Clone, Debug)]
pub(super) struct Sample<I> {
    pub(super) inp: I,
    pub(super) vinp: I,
    pub(super) action: usize,
    /// The teacher's distribution over the candidates (cloned samples; PPO's have none).
    pub(super) target: Option<Vec<f32>>,
    pub(super) old_logp: f32,
    pub(super) ret: f32,
    pub(super) adv: f32,
}

#[derive(Clone, Copy, PartialEq)]
pub(super) enum Actor {
    /// Sample from the policy.
    Sample,
    /// Take the most probable candidate.
    Greedy,
    /// Take the teacher's choice among the candidates.
    Teacher,
    /// Take the most probable candidate, and record the teacher's distribution as the target
    /// (DAgger). Greedy, as the planner plays the policy: sampling from a student still far from
    /// the teacher visited states neither would reach (on PCT, a round of it took the training
    /// utilization from 0.71 to 0.54).
    Dagger,
}

/// How an episode's parcels are drawn from the training parcels.
///
/// The paper trains on i.i.d. parcels. A line's stream comes in batches (a truck, a purchase
/// order) of a few SKUs, each in runs of identical cases, and a critic trained on i.i.d. bins
/// values a plan's end as if the next parcels were as mixed as the training table. `Runs` and
/// `Stream` draw episodes the way lines see parcels (`--episodes`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum EpisodeDraw {
    /// Each parcel i.i.d. from the pool (the paper's training; the default).
    #[default]
    Iid,
    /// Batches and runs made from an i.i.d. pool, as the jd-like generator makes them: a batch
    /// of 20–150 parcels draws from 2–12 SKUs picked from the pool, each SKU in a run of 1–4
    /// identical parcels.
    Runs,
    /// A contiguous stretch of the pool in its file order, from a random start (wrapping at the
    /// end): the arrival order of a time-ordered log, runs and batches as they came.
    Stream,
}

/// The training parcels and how episodes draw from them.
#[derive(Clone, Copy)]
pub(super) struct Pool<'a> {
    pub(super) parcels: &'a [Parcel],
    pub(super) draw: EpisodeDraw,
}

/// Parcels for one episode, drawn as `pool.draw` says, renumbered from 0.
pub(super) fn draw(pool: Pool<'_>, rng: &mut ChaCha8Rng, n: usize) -> Vec<Parcel> {
    let parcels = pool.parcels;
    let mut out: Vec<Parcel> = Vec::with_capacity(n);
    match pool.draw {
        EpisodeDraw::Iid => {
            for _ in 0..n {
                out.push(parcels[rng.gen_range(0..parcels.len())].clone());
            }
        }
        EpisodeDraw::Runs => {
            while out.len() < n {
                let batch = rng.gen_range(20..=150);
                let skus: Vec<usize> = (0..rng.gen_range(2..=12))
                    .map(|_| rng.gen_range(0..parcels.len()))
                    .collect();
                let mut k = 0;
                while k < batch && out.len() < n {
                    let p = &parcels[skus[rng.gen_range(0..skus.len())]];
                    for _ in 0..rng.gen_range(1..=4) {
                        if k < batch && out.len() < n {
                            out.push(p.clone());
                            k += 1;
                        }
                    }
                }
            }
        }
        EpisodeDraw::Stream => {
            let start = rng.gen_range(0..parcels.len());
            out.extend((0..n).map(|i| parcels[(start + i) % parcels.len()].clone()));
        }
    }
    for (i, p) in out.iter_mut().enumerate() {
        p.seq = i as u32;
    }
    out
}

/// Packs one bin with `actor`; returns the samples (with returns) and the final utilization.
pub(super) fn episode<B: Backbone>(
    net: &B,
    pack: &PackConfig,
    pool: Pool<'_>,
    seed: u64,
    actor: Actor,
    keep: bool,
    teacher: &dyn Teach,
) -> (Vec<Sample<B::Input>>, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Enough parcels that the bin always fills first: the bin's volume over the smallest parcel.
    let min_vol = pool
        .parcels
        .iter()
        .map(|p| p.dims.volume())
        .min()
        .unwrap_or(1)
        .max(1);
    let n = ((pack.bin.volume() / min_vol) as usize + 2).min(5000);
    let parcels = draw(pool, &mut rng, n);
    let mut bin = Bin::new(pack.bin);
    let mut samples = Vec::new();
    let mut rewards = Vec::new();
    let mut labeller = matches!(actor, Actor::Teacher | Actor::Dagger)
        .then(|| (teacher.labeller(), teacher.lookahead()));
    for t in 0..parcels.len() {
        let queue = &parcels[t..(t + 1 + net.extra_items()).min(parcels.len())];
        let cands = bin.candidates(&queue[0], pack);
        if cands.is_empty() {
            break;
        }
        let inp = net.policy_input(&bin, &cands.placements, queue);
        let logits = net.policy_forward(&inp).0;
        let probs = softmax(&logits);
        let target = labeller.as_mut().and_then(|(l, look)| {
            let q = &parcels[t..(t + 1 + *look).min(parcels.len())];
            l.label(&bin, &cands.placements, q)
        });
        let action = match actor {
            Actor::Greedy | Actor::Dagger => argmax(&probs),
            // A state the teacher has no label for is played by the student.
            Actor::Teacher => argmax(target.as_deref().unwrap_or(&probs)),
            Actor::Sample => {
                let u: f32 = rng.r#gen();
                let mut acc = 0.0;
                let mut a = probs.len() - 1;
                for (i, p) in probs.iter().enumerate() {
                    acc += p;
                    if u < acc {
                        a = i;
                        break;
                    }
                }
                a
            }
        };
        // A state its teacher had no label for is not cloned.
        let unlabelled = labeller.is_some() && target.is_none();
        if keep && !unlabelled {
            samples.push(Sample {
                vinp: net.value_input(&bin),
                inp,
                action,
                target,
                old_logp: probs[action].max(1e-12).ln(),
                ret: 0.0,
                adv: 0.0,
            });
        }
        let r = bin.place(&queue[0], &cands.placements[action]);
        rewards.push(r.volume as f32);
    }
    // γ = 1: the return is the utilization still to be gained from each decision on.
    let mut g = 0.0f32;
    for (s, r) in samples.iter_mut().zip(rewards.iter()).rev() {
        g += r;
        s.ret = g;
    }
    (samples, bin.utilization())
}

/// `n` episodes with seeds `base`, `base + 1`, … played in parallel: their samples in seed order
/// and their mean utilization.
#[allow(clippy::too_many_arguments)]
pub(super) fn episodes<B: Backbone>(
    net: &B,
    cfg: &TrainConfig,
    pool: Pool<'_>,
    base: u64,
    n: usize,
    actor: Actor,
    keep: bool,
    teacher: &dyn Teach,
) -> (Vec<Sample<B::Input>>, f64) {
    let eps: Vec<(Vec<Sample<B::Input>>, f64)> = (0..n as u64)
        .into_par_iter()
        .map(|i| {
            episode(
                net,
                &cfg.pack,
                pool,
                base.wrapping_add(i),
                actor,
                keep,
                teacher,
            )
        })
        .collect();
    let util = eps.iter().map(|e| e.1).sum::<f64>() / eps.len().max(1) as f64;
    (eps.into_iter().flat_map(|e| e.0).collect(), util)
}

/// Mean utilization of the greedy policy on the fixed validation episodes.
pub(super) fn validate<B: Backbone>(net: &B, cfg: &TrainConfig, pool: Pool<'_>) -> f64 {
    let base = cfg.seed ^ 0x7a11_da7e_5eed;
    episodes(
        net,
        cfg,
        pool,
        base,
        cfg.val_episodes,
        Actor::Greedy,
        false,
        &Macs,
    )
    .1
}
