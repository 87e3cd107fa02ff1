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

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::argmax;
use super::backbone::{Backbone, Network, NetworkConfig};
use super::blocks::{Adam, AdamConfig, clip_grad, softmax};
use super::heuristics::macs_scores;
use super::model::{Model, Provenance};
use super::net::NetConfig;
use crate::data::ItemTypes;
use crate::packing::{Bin, PackConfig, Placement};
use crate::parcel::Parcel;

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

/// One decision of an episode, ready for a gradient.
#[derive(Clone, Debug)]
struct Sample<I> {
    inp: I,
    vinp: I,
    action: usize,
    /// The teacher's distribution over the candidates (cloned samples; PPO's have none).
    target: Option<Vec<f32>>,
    old_logp: f32,
    ret: f32,
    adv: f32,
}

#[derive(Clone, Copy, PartialEq)]
enum Actor {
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

/// A teacher's answer for one state at a time, within one episode.
pub trait Label {
    /// A distribution over `cands`, the candidates of `queue[0]` in `bin`; `None` when it has
    /// none to give (the state is then not cloned).
    fn label(&mut self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Option<Vec<f32>>;
}

/// A teacher for behaviour cloning and DAgger: MACS (the default), a trained network, or
/// whatever the caller builds (`policy` knows no planner; `planner::teacher` makes MPC-3D-BP
/// one). Each episode gets its own labeller, so a teacher with state (a search tree) starts each
/// bin afresh.
pub trait Teach: Send + Sync + std::fmt::Debug {
    /// Queued parcels it sees after the current one.
    fn lookahead(&self) -> usize;
    fn labeller(&self) -> Box<dyn Label + '_>;
    /// What it is, for the training log.
    fn describe(&self) -> String;
}

struct NetLabel<'a>(&'a Network);

impl Label for NetLabel<'_> {
    fn label(&mut self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Option<Vec<f32>> {
        Some(self.0.policy(bin, cands, queue))
    }
}

/// The label of a teacher that names one move: `i` of `n` candidates.
pub fn one_hot(n: usize, i: usize) -> Vec<f32> {
    (0..n).map(|j| f32::from(j == i)).collect()
}

/// MACS's choice among the policy's own candidates, as a one-hot label: the default teacher.
#[derive(Debug)]
struct Macs;

impl Label for Macs {
    fn label(&mut self, bin: &Bin, cands: &[Placement], _queue: &[Parcel]) -> Option<Vec<f32>> {
        let scores: Vec<f64> = macs_scores(bin, cands).iter().map(|s| s.score).collect();
        Some(one_hot(cands.len(), argmax(&scores)))
    }
}

impl Teach for Macs {
    fn lookahead(&self) -> usize {
        0
    }

    fn labeller(&self) -> Box<dyn Label + '_> {
        Box::new(Macs)
    }

    fn describe(&self) -> String {
        "MACS".into()
    }
}

impl Teach for Network {
    fn lookahead(&self) -> usize {
        self.extra_items()
    }

    fn labeller(&self) -> Box<dyn Label + '_> {
        Box::new(NetLabel(self))
    }

    fn describe(&self) -> String {
        format!("the {} model's policy", self.kind())
    }
}

/// Who plays `Actor::Teacher` and labels the cloned samples: `cfg.teacher`, else MACS.
fn teacher_of(cfg: &TrainConfig) -> &dyn Teach {
    cfg.teacher.as_deref().unwrap_or(&Macs)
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
struct Pool<'a> {
    parcels: &'a [Parcel],
    draw: EpisodeDraw,
}

/// Parcels for one episode, drawn as `pool.draw` says, renumbered from 0.
fn draw(pool: Pool<'_>, rng: &mut ChaCha8Rng, n: usize) -> Vec<Parcel> {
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
fn episode<B: Backbone>(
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

#[derive(Clone, Copy)]
enum Loss {
    /// Cross-entropy on the teacher's action, MSE on the teacher's returns.
    Clone,
    /// PPO's clipped surrogate, entropy bonus, value MSE.
    Ppo { clip: f32, entropy: f32 },
}

#[derive(Clone, Copy, Default)]
struct Stats {
    policy_loss: f64,
    value_loss: f64,
    entropy: f64,
}

impl Stats {
    fn add(&mut self, o: Stats) {
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
    }
}

/// Gradient (summed, not averaged) and statistics over `samples`.
fn gradient<B: Backbone>(
    net: &B,
    samples: &[&Sample<B::Input>],
    loss: Loss,
    value_coef: f32,
) -> (Vec<f32>, Stats) {
    let mut grad = vec![0.0f32; net.params().len()];
    let mut st = Stats::default();
    for s in samples {
        let (logits, c) = net.policy_forward(&s.inp);
        let probs = softmax(&logits);
        let n = probs.len();
        let logp: Vec<f32> = probs.iter().map(|p| p.max(1e-12).ln()).collect();
        let ent: f32 = -probs.iter().zip(&logp).map(|(p, l)| p * l).sum::<f32>();
        st.entropy += ent as f64;
        let mut dlogits = vec![0.0f32; n];
        match loss {
            Loss::Clone => {
                let target = s
                    .target
                    .as_ref()
                    .expect("cloned samples carry their teacher's label");
                for j in 0..n {
                    st.policy_loss += -(target[j] * logp[j]) as f64;
                    dlogits[j] = probs[j] - target[j];
                }
            }
            Loss::Ppo { clip, entropy } => {
                let ratio = (logp[s.action] - s.old_logp).exp();
                let unclipped = ratio * s.adv;
                let clipped = ratio.clamp(1.0 - clip, 1.0 + clip) * s.adv;
                st.policy_loss += -(unclipped.min(clipped)) as f64;
                // The surrogate's gradient flows only where the unclipped term is the minimum.
                let coef = if unclipped <= clipped {
                    -ratio * s.adv
                } else {
                    0.0
                };
                for j in 0..n {
                    let dlogp = if j == s.action { 1.0 } else { 0.0 } - probs[j];
                    dlogits[j] = coef * dlogp + entropy * probs[j] * (logp[j] + ent);
                }
            }
        }
        if n > 1 {
            net.policy_backward(&s.inp, &c, &dlogits, &mut grad);
        }
        let (value, cv) = net.value_forward(&s.vinp);
        let err = value - s.ret;
        st.value_loss += (err * err) as f64;
        net.value_backward(&s.vinp, &cv, 2.0 * value_coef * err, &mut grad);
    }
    (grad, st)
}

/// Samples are split into chunks of this size for the worker threads; fixed, so the sum is the
/// same on any number of threads.
const CHUNK: usize = 16;

/// One optimiser step on a minibatch; returns its statistics (means).
fn step<B: Backbone>(
    net: &mut B,
    adam: &mut Adam,
    batch: &[&Sample<B::Input>],
    loss: Loss,
    cfg: &TrainConfig,
) -> Stats {
    let parts: Vec<(Vec<f32>, Stats)> = batch
        .par_chunks(CHUNK)
        .map(|c| gradient(&*net, c, loss, cfg.value_coef))
        .collect();
    let mut grad = vec![0.0f32; net.params().len()];
    let mut st = Stats::default();
    for (g, s) in parts {
        for (a, b) in grad.iter_mut().zip(&g) {
            *a += b;
        }
        st.add(s);
    }
    let n = batch.len().max(1) as f32;
    for g in grad.iter_mut() {
        *g /= n;
    }
    clip_grad(&mut grad, cfg.max_grad_norm);
    adam.step(net.params_mut(), &grad);
    let n = n as f64;
    Stats {
        policy_loss: st.policy_loss / n,
        value_loss: st.value_loss / n,
        entropy: st.entropy / n,
    }
}

/// Mean utilization of the greedy policy on the fixed validation episodes.
fn validate<B: Backbone>(net: &B, cfg: &TrainConfig, pool: Pool<'_>) -> f64 {
    let base = cfg.seed ^ 0x7a11_da7e_5eed;
    let utils: Vec<f64> = (0..cfg.val_episodes as u64)
        .into_par_iter()
        .map(|i| {
            episode(
                net,
                &cfg.pack,
                pool,
                base.wrapping_add(i),
                Actor::Greedy,
                false,
                &Macs,
            )
            .1
        })
        .collect();
    utils.iter().sum::<f64>() / utils.len().max(1) as f64
}

/// A row of the training curve.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    pub phase: &'static str,
    pub update: u64,
    pub elapsed_s: f64,
    pub train_utilization: f64,
    pub entropy: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    /// Validation utilization, when measured at this update.
    pub validation: Option<f64>,
}

pub struct TrainOutcome {
    pub model: Model,
    pub curve: Vec<CurveRow>,
    /// Mean utilization of the teacher (MACS, or the teacher model) on the validation episodes,
    /// for reference.
    pub teacher_validation: f64,
}

struct Curve {
    rows: Vec<CurveRow>,
    file: Option<std::io::BufWriter<std::fs::File>>,
}

impl Curve {
    fn new(path: &Option<PathBuf>) -> std::io::Result<Self> {
        let file = match path {
            Some(p) => {
                let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
                writeln!(
                    f,
                    "phase,update,elapsed_s,train_utilization,entropy,policy_loss,value_loss,validation_utilization"
                )?;
                Some(f)
            }
            None => None,
        };
        Ok(Curve {
            rows: Vec::new(),
            file,
        })
    }

    fn push(&mut self, r: CurveRow) -> std::io::Result<()> {
        if let Some(f) = &mut self.file {
            writeln!(
                f,
                "{},{},{:.2},{:.5},{:.5},{:.6},{:.6},{}",
                r.phase,
                r.update,
                r.elapsed_s,
                r.train_utilization,
                r.entropy,
                r.policy_loss,
                r.value_loss,
                r.validation.map(|v| format!("{v:.5}")).unwrap_or_default()
            )?;
            f.flush()?;
        }
        self.rows.push(r);
        Ok(())
    }
}

/// One step of the weights' moving average: `avg ← decay·avg + (1 − decay)·net`.
fn blend<B: Backbone>(avg: &mut B, net: &B, decay: f32) {
    for (m, p) in avg.params_mut().iter_mut().zip(net.params()) {
        *m = decay * *m + (1.0 - decay) * p;
    }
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

/// Behaviour cloning (unless fine-tuning `init`), then PPO, on one backbone.
fn train_backbone<B: Backbone>(
    mut net: B,
    pool: Pool<'_>,
    cfg: &TrainConfig,
    start: Instant,
) -> std::io::Result<Trained<B>> {
    let fine_tune = cfg.init.is_some();
    let mut adam = Adam::new(
        net.params().len(),
        AdamConfig {
            lr: cfg.lr,
            ..AdamConfig::default()
        },
    );
    let mut curve = Curve::new(&cfg.curve)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5a3b_1e00);
    let say = |s: String| {
        if cfg.verbose {
            eprintln!("{s}");
        }
    };
    let teacher = teacher_of(cfg);
    let teacher_validation = {
        let base = cfg.seed ^ 0x7a11_da7e_5eed;
        let u: Vec<f64> = (0..cfg.val_episodes as u64)
            .into_par_iter()
            .map(|i| {
                episode(
                    &net,
                    &cfg.pack,
                    pool,
                    base.wrapping_add(i),
                    Actor::Teacher,
                    false,
                    teacher,
                )
                .1
            })
            .collect();
        u.iter().sum::<f64>() / u.len().max(1) as f64
    };
    say(format!(
        "teacher ({} over the policy's candidates) on the validation episodes: {teacher_validation:.4}",
        teacher.describe()
    ));

    // Behaviour cloning (not when fine-tuning a trained network).
    let bc_episodes = if fine_tune { 0 } else { cfg.bc_episodes };
    let bc: Vec<(Vec<Sample<B::Input>>, f64)> = (0..bc_episodes as u64)
        .into_par_iter()
        .map(|i| {
            episode(
                &net,
                &cfg.pack,
                pool,
                cfg.seed.wrapping_mul(31).wrapping_add(i),
                Actor::Teacher,
                true,
                teacher,
            )
        })
        .collect();
    let bc_util = bc.iter().map(|e| e.1).sum::<f64>() / bc.len().max(1) as f64;
    let bc_samples: Vec<Sample<B::Input>> = bc.into_iter().flat_map(|e| e.0).collect();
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
        let eps: Vec<(Vec<Sample<B::Input>>, f64)> = (0..cfg.episodes_per_update as u64)
            .into_par_iter()
            .map(|i| {
                episode(
                    &net,
                    &cfg.pack,
                    pool,
                    base.wrapping_add(i),
                    if distil { Actor::Dagger } else { Actor::Sample },
                    true,
                    teacher,
                )
            })
            .collect();
        let train_util = eps.iter().map(|e| e.1).sum::<f64>() / eps.len().max(1) as f64;
        let mut samples: Vec<Sample<B::Input>> = eps.into_iter().flat_map(|e| e.0).collect();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::BinSpec;
    use crate::parcel::Dims;

    fn pool() -> Vec<Parcel> {
        (0..50u32)
            .map(|i| {
                Parcel::new(
                    i,
                    Dims::new(
                        1 + (i % 5) as u16,
                        1 + (i / 5 % 5) as u16,
                        1 + (i / 25) as u16 * 2,
                    ),
                )
            })
            .collect()
    }

    fn tiny() -> TrainConfig {
        TrainConfig {
            pack: PackConfig::for_bin(BinSpec { l: 6, w: 6, h: 6 }),
            net: NetworkConfig::Pct(NetConfig {
                d: 8,
                hidden: 8,
                max_boxes: 8,
                extra_items: 0,
            }),
            seed: 3,
            updates: 2,
            bc_episodes: 4,
            bc_epochs: 1,
            episodes_per_update: 4,
            epochs: 1,
            minibatch: 32,
            val_episodes: 4,
            val_every: 1,
            verbose: false,
            ..Default::default()
        }
    }

    #[test]
    fn training_is_deterministic_for_a_seed_on_any_thread_count() {
        let p = pool();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = one.install(|| train(&p, &tiny())).unwrap();
        let b = two.install(|| train(&p, &tiny())).unwrap();
        assert_eq!(a.model.net.params(), b.model.net.params());
        assert_eq!(a.curve.len(), 3);
        assert!(
            a.curve
                .iter()
                .all(|r| r.value_loss.is_finite() && r.entropy >= 0.0)
        );
        // The saved model loads back and plays.
        let back = Model::from_json(&a.model.to_json(), "t").unwrap();
        assert_eq!(back.net.params(), a.model.net.params());
        assert!(back.provenance.validation_utilization > 0.0);
    }

    #[test]
    fn episodes_in_runs_are_runs_and_training_in_runs_is_deterministic_for_a_seed() {
        let p = pool();
        let pool_of = |draw| Pool { parcels: &p, draw };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let runs = draw(pool_of(EpisodeDraw::Runs), &mut rng, 400);
        assert_eq!(runs.len(), 400);
        assert!(runs.iter().enumerate().all(|(i, q)| q.seq == i as u32));
        // Runs repeat a parcel far more often than i.i.d. draws from 50 kinds would
        // (about 1 in 50 consecutive pairs).
        let repeats = |v: &[Parcel]| v.windows(2).filter(|w| w[0].dims == w[1].dims).count();
        let iid = draw(pool_of(EpisodeDraw::Iid), &mut rng, 400);
        assert!(repeats(&runs) > 150, "{} repeats", repeats(&runs));
        assert!(repeats(&iid) < 40, "{} repeats", repeats(&iid));
        // A stream stretch keeps the pool's order.
        let stream = draw(pool_of(EpisodeDraw::Stream), &mut rng, 120);
        let start = p.iter().position(|q| q.id == stream[0].id).unwrap();
        for (i, q) in stream.iter().enumerate() {
            assert_eq!(q.id, p[(start + i) % p.len()].id);
        }
        // Training in runs: the same seed, the same weights; another seed, others.
        let cfg = TrainConfig {
            episodes: EpisodeDraw::Runs,
            ..tiny()
        };
        let a = train(&p, &cfg).unwrap();
        let b = train(&p, &cfg).unwrap();
        assert_eq!(a.model.net.params(), b.model.net.params());
        let played = |t: &TrainOutcome| -> Vec<f64> {
            t.curve.iter().map(|r| r.train_utilization).collect()
        };
        assert_eq!(played(&a), played(&b));
        let iid_model = train(&p, &tiny()).unwrap();
        assert_ne!(played(&a), played(&iid_model));
        let c = train(&p, &TrainConfig { seed: 4, ..cfg }).unwrap();
        assert_ne!(a.model.net.params(), c.model.net.params());
    }

    #[test]
    fn the_weight_average_blends_and_a_zero_decay_keeps_the_raw_weights() {
        let cfg = tiny();
        let NetworkConfig::Pct(nc) = cfg.net else {
            unreachable!("tiny() is a PCT-style net")
        };
        let a = crate::policy::net::Net::new(nc, 1);
        let b = crate::policy::net::Net::new(nc, 2);
        let mut m = a.clone();
        blend(&mut m, &b, 0.75);
        for ((m, a), b) in m.params().iter().zip(a.params()).zip(b.params()) {
            assert!((m - (0.75 * a + 0.25 * b)).abs() < 1e-6);
        }
        // Averaging with decay 0 is the raw weights, so training gives the same model.
        let p = pool();
        let raw = train(&p, &cfg).unwrap();
        let avg = train(
            &p,
            &TrainConfig {
                ema: Some(0.0),
                ..tiny()
            },
        )
        .unwrap();
        assert_eq!(raw.model.net.params(), avg.model.net.params());
        assert_ne!(a.params(), b.params());
    }

    #[test]
    fn dagger_rounds_bring_a_gopt_student_towards_a_pct_teacher() {
        let cfg = tiny();
        let teacher = Network::new(cfg.net, 9);
        let gopt = crate::policy::gopt::GoptConfig {
            d: 8,
            hidden: 8,
            layers: 1,
            max_ems: 8,
        };
        let mut student = crate::policy::gopt::GoptNet::new(gopt, 4);
        // One DAgger episode: the student plays, the teacher labels every state with its
        // distribution over the same candidates.
        let (samples, _) = episode(
            &student,
            &cfg.pack,
            Pool {
                parcels: &pool(),
                draw: EpisodeDraw::Iid,
            },
            5,
            Actor::Dagger,
            true,
            &teacher,
        );
        assert!(samples.len() > 3);
        for s in &samples {
            let t = s
                .target
                .as_ref()
                .expect("a model teacher labels every state");
            assert_eq!(t.len(), Backbone::policy_forward(&student, &s.inp).0.len());
            assert!((t.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        }
        // KL(teacher ‖ student), mean over the states.
        let kl = |net: &crate::policy::gopt::GoptNet| {
            samples
                .iter()
                .map(|s| {
                    let p = softmax(&Backbone::policy_forward(net, &s.inp).0);
                    let t = s.target.as_ref().unwrap();
                    t.iter()
                        .zip(&p)
                        .filter(|(t, _)| **t > 0.0)
                        .map(|(t, p)| {
                            let (t, p) = (f64::from(*t), f64::from(p.max(1e-12)));
                            t * (t.ln() - p.ln())
                        })
                        .sum::<f64>()
                })
                .sum::<f64>()
                / samples.len() as f64
        };
        let before = kl(&student);
        let mut adam = Adam::new(
            student.params().len(),
            AdamConfig {
                lr: 1e-2,
                ..AdamConfig::default()
            },
        );
        let batch: Vec<&Sample<_>> = samples.iter().collect();
        for _ in 0..30 {
            step(&mut student, &mut adam, &batch, Loss::Clone, &cfg);
        }
        let after = kl(&student);
        assert!(
            after < before * 0.5,
            "KL from the teacher went from {before:.4} to {after:.4}"
        );

        // In `train`, the rounds come before PPO and are numbered with it.
        let run = |teacher: Option<Network>| {
            train(
                &pool(),
                &TrainConfig {
                    teacher: teacher.map(|t| std::sync::Arc::new(t) as std::sync::Arc<dyn Teach>),
                    dagger: 3,
                    updates: 2,
                    ..tiny()
                },
            )
            .unwrap()
        };
        let phases: Vec<&str> = run(Some(Network::new(cfg.net, 9)))
            .curve
            .iter()
            .map(|r| r.phase)
            .collect();
        assert_eq!(phases, ["bc", "dagger", "dagger", "dagger", "ppo", "ppo"]);
        // `keep_last` saves the weights of the last update, whatever validation said.
        let last = train(
            &pool(),
            &TrainConfig {
                teacher: Some(std::sync::Arc::new(Network::new(cfg.net, 9))),
                dagger: 3,
                updates: 2,
                keep_last: true,
                ..tiny()
            },
        )
        .unwrap();
        assert_eq!(last.model.provenance.updates, 5);
        // Without a teacher there is nothing to distil: PPO alone.
        let phases: Vec<&str> = run(None).curve.iter().map(|r| r.phase).collect();
        assert_eq!(phases, ["bc", "ppo", "ppo"]);
    }
}
