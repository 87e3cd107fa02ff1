//! The losses (cloning, PPO) and one optimiser step over a minibatch, summed in fixed chunks so
//! the step is the same on any number of threads.

use rayon::prelude::*;

use super::super::backbone::Backbone;
use super::super::blocks::{Adam, clip_grad, softmax};
use super::TrainConfig;
use super::episode::Sample;

#[derive(Clone, Copy)]
pub(super) enum Loss {
    /// Cross-entropy on the teacher's action, MSE on the teacher's returns.
    Clone,
    /// PPO's clipped surrogate, entropy bonus, value MSE.
    Ppo { clip: f32, entropy: f32 },
}

#[derive(Clone, Copy, Default)]
pub(super) struct Stats {
    pub(super) policy_loss: f64,
    pub(super) value_loss: f64,
    pub(super) entropy: f64,
}

impl Stats {
    pub(super) fn add(&mut self, o: Stats) {
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
    }
}

/// Gradient (summed, not averaged) and statistics over `samples`.
pub(super) fn gradient<B: Backbone>(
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
pub(super) const CHUNK: usize = 16;

/// One optimiser step on a minibatch; returns its statistics (means).
pub(super) fn step<B: Backbone>(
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

/// One step of the weights' moving average: `avg ← decay·avg + (1 − decay)·net`.
pub(super) fn blend<B: Backbone>(avg: &mut B, net: &B, decay: f32) {
    for (m, p) in avg.params_mut().iter_mut().zip(net.params()) {
        *m = decay * *m + (1.0 - decay) * p;
    }
}
