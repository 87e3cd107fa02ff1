//! The policy/critic network (PCT-style), built from the layers in [`super::blocks`] as GOPT's
//! is: every tensor is registered once in [`Shapes`] by the layer that owns it (names and shapes
//! for the model file, initialisation, offsets), and the forward and backward passes are the
//! layers' own. Training uses the blocks' Adam.
//!
//! PCT-style graph attention: one node per packed box (the most recent `max_boxes`), one per
//! candidate placement and one per known parcel (the current one, plus the queued ones for the
//! lookahead variant). Each node type has its own linear embedding to width `d`; one
//! self-attention layer (single head, residual) and a feed-forward block (residual, ReLU) follow.
//! The pointer head scores candidate nodes against the pooled (mean) embedding, with logits
//! clipped by 10·tanh. The critic is an MLP on the pooled embedding of the bin alone (box nodes
//! and one blank parcel node), so it values a bin before the next parcel is known: V(B).

use serde::{Deserialize, Serialize};

use super::features::pct::Sight;
pub use super::features::pct::{BOX_F, CAND_F, ITEM_F, NetInput};

use super::blocks::{
    self, Attention, AttnCache, Dense, FeedForward, Mat, NamedTensors, Shapes, TensorError,
    add_into, mean_rows, mean_rows_into, relu,
};

/// The buffers of [`Net::infer`], kept per thread between calls: a search runs hundreds of
/// batched passes a decision, and allocating, zeroing and freeing fresh buffers for each cost
/// 8% of the median cage decision in `eval` (3% of the bench's single state).
#[derive(Default)]
struct InferBuffers {
    e: Vec<f32>,
    x: Vec<f32>,
    at: Vec<usize>,
    y: Vec<f32>,
    q: Vec<f32>,
    k: Vec<f32>,
    v: Vec<f32>,
    z: Vec<f32>,
    a: Vec<f32>,
    f: Vec<f32>,
    g: Vec<f32>,
    qp: Vec<f32>,
    rows: Vec<f32>,
    kp: Vec<f32>,
    hv: Vec<f32>,
}

thread_local! {
    static INFER: std::cell::RefCell<InferBuffers> = std::cell::RefCell::default();
}

/// The first `n` floats of a kept buffer, grown when short. They hold what the last pass left,
/// so every use writes them in full before reading them.
fn kept(buf: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if buf.len() < n {
        buf.resize(n, 0.0);
    }
    &mut buf[..n]
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetConfig {
    /// Embedding width.
    pub d: usize,
    /// Feed-forward and critic hidden width.
    pub hidden: usize,
    /// Packed boxes shown to the network: the most recent ones.
    pub max_boxes: usize,
    /// Queued parcels shown besides the current one (0 for `policy`, N − 1 for
    /// `policy-lookahead`).
    pub extra_items: usize,
}

impl NetConfig {
    /// Every size in a range a line controller can hold: checked before a model file's tensors
    /// are allocated.
    pub fn check(&self) -> Result<(), String> {
        use super::blocks::check_size;
        check_size("d", self.d, 1, 4096)?;
        check_size("hidden", self.hidden, 1, 16384)?;
        check_size("max_boxes", self.max_boxes, 1, 4096)?;
        check_size("extra_items", self.extra_items, 0, 64)
    }
}

impl NetConfig {
    /// How much of a state the network is shown.
    pub fn sight(&self) -> Sight {
        Sight {
            max_boxes: self.max_boxes,
            extra_items: self.extra_items,
        }
    }
}

impl Default for NetConfig {
    fn default() -> Self {
        NetConfig {
            d: 32,
            hidden: 64,
            max_boxes: 32,
            extra_items: 0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Head {
    /// Pointer logits over the candidate nodes.
    Policy,
    /// The critic's value.
    Value,
}

/// The network's layers, each holding the offsets of its tensors, and the registry they were
/// taken from. The tensors' names and order are the model files' (`ff.w1`, not blocks'
/// `ff.1.w`), so every shipped model loads unchanged.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Layout {
    box_embed: Dense,
    cand_embed: Dense,
    item_embed: Dense,
    attn: Attention,
    ff: FeedForward,
    pointer_q: Dense,
    pointer_k: Dense,
    critic1: Dense,
    critic2: Dense,
    shapes: Shapes,
}

impl Layout {
    /// The tensors in the order (and with the names) of the model files: weights Glorot,
    /// biases zero.
    fn new(c: &NetConfig) -> Self {
        let (d, h) = (c.d, c.hidden);
        let mut s = Shapes::default();
        let box_embed = Dense::with_bias(&mut s, "box_embed", BOX_F, d);
        let cand_embed = Dense::with_bias(&mut s, "cand_embed", CAND_F, d);
        let item_embed = Dense::with_bias(&mut s, "item_embed", ITEM_F, d);
        let attn = Attention::new(&mut s, "attn", d);
        let ff = FeedForward {
            l1: Dense::new(&mut s, "ff.w1", Some("ff.b1"), d, h),
            l2: Dense::new(&mut s, "ff.w2", Some("ff.b2"), h, d),
        };
        let pointer_q = Dense::new(&mut s, "pointer.q", None, d, d);
        let pointer_k = Dense::new(&mut s, "pointer.k", None, d, d);
        let critic1 = Dense::new(&mut s, "critic.w1", Some("critic.b1"), d, h);
        let critic2 = Dense::new(&mut s, "critic.w2", Some("critic.b2"), h, 1);
        Layout {
            box_embed,
            cand_embed,
            item_embed,
            attn,
            ff,
            pointer_q,
            pointer_k,
            critic1,
            critic2,
            shapes: s,
        }
    }

    /// The three node types in node order: their embedding, their features' width, and where
    /// an input keeps them.
    fn node_types(&self) -> [NodeType<'_>; 3] {
        [
            (&self.box_embed, BOX_F, |i| &i.boxes),
            (&self.cand_embed, CAND_F, |i| &i.cands),
            (&self.item_embed, ITEM_F, |i| &i.items),
        ]
    }
}

/// A node type: its embedding, its features' width, and where an input keeps its features.
type NodeType<'a> = (&'a Dense, usize, fn(&NetInput) -> &[f32]);

/// Node counts of one state for `head`: (boxes, candidates, parcels); the critic sees no
/// candidates.
fn counts(inp: &NetInput, head: Head) -> [usize; 3] {
    let nc = match head {
        Head::Policy => inp.n_cands(),
        Head::Value => 0,
    };
    [inp.n_boxes(), nc, inp.n_items()]
}

/// Everything the backward pass needs from the forward pass.
#[derive(Clone, Debug, Default)]
pub struct Cache {
    n: usize,
    /// Node embeddings, (n, d).
    e: Vec<f32>,
    attn: AttnCache,
    /// After attention's residual, (n, d).
    h1: Vec<f32>,
    /// The feed-forward's hidden activations, (n, hidden).
    f: Vec<f32>,
    /// After the feed-forward's residual, (n, d).
    h2: Vec<f32>,
    /// The pooled embedding, (d).
    g: Vec<f32>,
    // policy head
    qp: Vec<f32>,
    kp: Vec<f32>,
    tanh: Vec<f32>,
    /// Pointer logits over the candidates (policy head).
    pub logits: Vec<f32>,
    // value head: the critic's hidden activations (after ReLU)
    hv: Vec<f32>,
    /// The critic's value (value head).
    pub value: f32,
}

/// The network: configuration and flat parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Net {
    pub cfg: NetConfig,
    pub params: Vec<f32>,
    /// Boxed: its layers' offsets are 600 bytes, which a `Network` enum need not carry inline.
    layout: Box<Layout>,
}

impl Net {
    /// Fresh weights: uniform in ±√(6 / (fan_in + fan_out)), biases zero ([`Shapes::init`]).
    pub fn new(cfg: NetConfig, seed: u64) -> Self {
        let layout = Box::new(Layout::new(&cfg));
        Net {
            cfg,
            params: layout.shapes.init(seed),
            layout,
        }
    }

    pub fn len(&self) -> usize {
        self.layout.shapes.total
    }

    pub fn is_empty(&self) -> bool {
        self.layout.shapes.total == 0
    }

    /// Named tensors (name, shape, values), for saving.
    pub fn named(&self) -> NamedTensors {
        self.layout.shapes.named(&self.params)
    }

    /// Rebuilds a net from named tensors; every tensor must be present with its shape.
    pub fn from_named(
        cfg: NetConfig,
        tensors: &[(String, [usize; 2], Vec<f32>)],
    ) -> Result<Self, TensorError> {
        let layout = Box::new(Layout::new(&cfg));
        Ok(Net {
            cfg,
            params: layout.shapes.from_named(tensors)?,
            layout,
        })
    }

    /// The registry of its tensors: names, shapes and offsets.
    pub fn shapes(&self) -> &Shapes {
        &self.layout.shapes
    }

    /// A pointer logit, `10·tanh(k·q·scale)` with `scale = 1/√d`, before the clip's 10
    /// (returns the tanh).
    fn pointer(k: &[f32], q: &[f32], scale: f32) -> f32 {
        (k.iter().zip(q).map(|(a, b)| a * b).sum::<f32>() * scale).tanh()
    }

    /// The critic's output from its hidden pre-activations `h` (ReLU applied here): the last
    /// layer as a dot product, in the order every shipped number was computed.
    fn critic_out(&self, h: &[f32]) -> f32 {
        let l2 = &self.layout.critic2;
        let w = &self.params[l2.w..l2.w + l2.inp];
        let b = l2.b.map_or(0.0, |b| self.params[b]);
        h.iter().zip(w).map(|(a, b)| a.max(0.0) * b).sum::<f32>() + b
    }

    /// Inference on many states at once, each with its head: the same numbers as [`Net::forward`]
    /// (up to f32 rounding), with every row-wise layer (embeddings, attention projections,
    /// feed-forward, heads) one matrix product over the rows of all states, and attention per
    /// state. Returns (logits, value) per input: logits for [`Head::Policy`], the value for
    /// [`Head::Value`] (the other left empty / 0).
    pub fn infer(&self, inputs: &[(&NetInput, Head)]) -> Vec<(Vec<f32>, f32)> {
        INFER.with(|b| self.infer_in(inputs, &mut b.borrow_mut()))
    }

    fn infer_in(
        &self,
        inputs: &[(&NetInput, Head)],
        buf: &mut InferBuffers,
    ) -> Vec<(Vec<f32>, f32)> {
        let (d, hdim) = (self.cfg.d, self.cfg.hidden);
        let (l, p) = (&self.layout, &self.params[..]);
        let InferBuffers {
            e,
            x,
            at,
            y,
            q,
            k,
            v,
            z,
            a,
            f,
            g,
            qp,
            rows,
            kp,
            hv,
        } = buf;
        // Rows of each state: boxes, then candidates (policy only), then parcels.
        let counts: Vec<[usize; 3]> = inputs.iter().map(|(i, h)| counts(i, *h)).collect();
        let starts: Vec<usize> = counts
            .iter()
            .scan(0, |at, c| {
                let s = *at;
                *at += c.iter().sum::<usize>();
                Some(s)
            })
            .collect();
        let n: usize = counts.iter().flatten().sum();
        // Every row of `e` is some node's embedding, written below.
        let e = kept(e, n * d);
        // Embeddings: gather each node type's features, one product per type, scatter back.
        for (t, (layer, fdim, feats)) in l.node_types().into_iter().enumerate() {
            x.clear();
            at.clear();
            for (s, (inp, _)) in inputs.iter().enumerate() {
                let rows = counts[s][t];
                x.extend_from_slice(&feats(inp)[..rows * fdim]);
                let first = starts[s] + counts[s][..t].iter().sum::<usize>();
                at.extend(first..first + rows);
            }
            if at.is_empty() {
                continue;
            }
            let y = kept(y, at.len() * d);
            layer.forward_into(p, x, at.len(), y, false);
            for (r, &dst) in at.iter().enumerate() {
                e[dst * d..(dst + 1) * d].copy_from_slice(&y[r * d..(r + 1) * d]);
            }
        }
        // Attention within each state, its projections one product over every state's rows.
        let (q, k, v) = (kept(q, n * d), kept(k, n * d), kept(v, n * d));
        l.attn.q.forward_into(p, e, n, q, false);
        l.attn.k.forward_into(p, e, n, k, false);
        l.attn.v.forward_into(p, e, n, v, false);
        let z = kept(z, n * d);
        for (idx, c) in counts.iter().enumerate() {
            let (s0, m) = (starts[idx], c.iter().sum::<usize>());
            if m == 0 {
                continue;
            }
            let span = s0 * d..(s0 + m) * d;
            let a = kept(a, m * m);
            l.attn.weights(&q[span.clone()], m, &k[span.clone()], m, a);
            blocks::mm(
                Mat::new(a, m, m),
                Mat::new(&v[span.clone()], m, d),
                &mut z[span],
                0.0,
            );
        }
        // h1 = e + z·Wo, in place of e.
        let h1 = e;
        l.attn.o.forward_into(p, z, n, h1, true);
        let f = kept(f, n * hdim);
        l.ff.l1.forward_into(p, h1, n, f, false);
        relu(f);
        // h2 = h1 + b2 + f·W2, in place of h1.
        let h2 = h1;
        l.ff.l2.forward_into(p, f, n, h2, true);
        // Pool per state.
        g.clear();
        g.resize(inputs.len() * d, 0.0);
        for (idx, c) in counts.iter().enumerate() {
            let m = c.iter().sum::<usize>();
            mean_rows_into(&h2[starts[idx] * d..], m, &mut g[idx * d..(idx + 1) * d]);
        }
        let mut out: Vec<(Vec<f32>, f32)> = vec![(Vec::new(), 0.0); inputs.len()];
        // Policy heads: one product for every state's pointer query, one for every candidate's key.
        if inputs.iter().any(|x| x.1 == Head::Policy) {
            let qp = kept(qp, inputs.len() * d);
            l.pointer_q.forward_into(p, g, inputs.len(), qp, false);
            rows.clear();
            for (idx, c) in counts.iter().enumerate() {
                let s0 = starts[idx] + c[0];
                rows.extend_from_slice(&h2[s0 * d..(s0 + c[1]) * d]);
            }
            let nc_all = rows.len() / d;
            let kp = kept(kp, nc_all * d);
            l.pointer_k.forward_into(p, rows, nc_all, kp, false);
            let mut at = 0;
            let scale = 1.0 / (d as f32).sqrt();
            for (idx, c) in counts.iter().enumerate() {
                let qv = &qp[idx * d..(idx + 1) * d];
                out[idx].0 = (0..c[1])
                    .map(|j| 10.0 * Self::pointer(&kp[(at + j) * d..(at + j + 1) * d], qv, scale))
                    .collect();
                at += c[1];
            }
        }
        if inputs.iter().any(|x| x.1 == Head::Value) {
            let hv = kept(hv, inputs.len() * hdim);
            l.critic1.forward_into(p, g, inputs.len(), hv, false);
            for (idx, (_, head)) in inputs.iter().enumerate() {
                if *head == Head::Value {
                    out[idx].1 = self.critic_out(&hv[idx * hdim..(idx + 1) * hdim]);
                }
            }
        }
        out
    }

    /// The forward pass. With [`Head::Value`] only the box and parcel nodes of `inp` are used.
    pub fn forward(&self, inp: &NetInput, head: Head) -> Cache {
        let d = self.cfg.d;
        let (l, p) = (&self.layout, &self.params[..]);
        let counts = counts(inp, head);
        let n: usize = counts.iter().sum();
        let mut e = vec![0.0; n * d];
        let mut first = 0;
        for ((layer, fdim, feats), rows) in l.node_types().into_iter().zip(counts) {
            if rows > 0 {
                let x = &feats(inp)[..rows * fdim];
                layer.forward_into(p, x, rows, &mut e[first * d..(first + rows) * d], false);
            }
            first += rows;
        }
        let (att, attn) = l.attn.forward(p, &e, n, &e, n);
        let mut h1 = e.clone();
        add_into(&mut h1, &att);
        // h2 = h1 + b2 + relu(h1·W1 + b1)·W2, the bias added before the product as `infer` does.
        let mut f = l.ff.l1.forward(p, &h1, n);
        relu(&mut f);
        let mut h2 = h1.clone();
        l.ff.l2.forward_into(p, &f, n, &mut h2, true);
        let g = mean_rows(&h2, n, d);
        let mut c = Cache {
            n,
            e,
            attn,
            h1,
            f,
            h2,
            g,
            ..Default::default()
        };
        match head {
            Head::Policy => {
                let [nb, nc, _] = counts;
                c.qp = l.pointer_q.forward(p, &c.g, 1);
                c.kp = l.pointer_k.forward(p, &c.h2[nb * d..(nb + nc) * d], nc);
                let scale = 1.0 / (d as f32).sqrt();
                c.tanh =
                    c.kp.chunks(d)
                        .map(|k| Self::pointer(k, &c.qp, scale))
                        .collect();
                c.logits = c.tanh.iter().map(|t| 10.0 * t).collect();
            }
            Head::Value => {
                let h = l.critic1.forward(p, &c.g, 1);
                c.value = self.critic_out(&h);
                c.hv = h;
                relu(&mut c.hv);
            }
        }
        c
    }

    /// Adds to `grad` the gradient of a loss whose derivative is `dlogits` (policy head) or
    /// `dvalue` (value head) at the outputs of the forward pass that gave `c`.
    pub fn backward(
        &self,
        inp: &NetInput,
        c: &Cache,
        head: Head,
        dlogits: &[f32],
        dvalue: f32,
        grad: &mut [f32],
    ) {
        let d = self.cfg.d;
        let (l, p) = (&self.layout, &self.params[..]);
        let counts = counts(inp, head);
        let [nb, nc, _] = counts;
        let n = c.n;
        let mut dg = vec![0.0f32; d];
        let mut dh2 = vec![0.0f32; n * d];
        match head {
            Head::Policy => {
                // logit = 10·tanh(u), u = kp·qp / √d.
                let scale = 1.0 / (d as f32).sqrt();
                let du: Vec<f32> = (0..nc)
                    .map(|j| dlogits[j] * 10.0 * (1.0 - c.tanh[j] * c.tanh[j]) * scale)
                    .collect();
                let mut dqp = vec![0.0f32; d];
                blocks::mm(Mat::new(&du, 1, nc), Mat::new(&c.kp, nc, d), &mut dqp, 0.0);
                let mut dkp = vec![0.0f32; nc * d];
                blocks::mm(Mat::new(&du, nc, 1), Mat::new(&c.qp, 1, d), &mut dkp, 0.0);
                l.pointer_q.backward(p, &c.g, &dqp, 1, grad, Some(&mut dg));
                let cands = nb * d..(nb + nc) * d;
                let dcands = &mut dh2[cands.clone()];
                l.pointer_k
                    .backward(p, &c.h2[cands], &dkp, nc, grad, Some(dcands));
            }
            Head::Value => {
                let mut dh = vec![0.0f32; l.critic2.inp];
                l.critic2
                    .backward(p, &c.hv, &[dvalue], 1, grad, Some(&mut dh));
                blocks::relu_backward(&c.hv, &mut dh);
                l.critic1.backward(p, &c.g, &dh, 1, grad, Some(&mut dg));
            }
        }
        // Mean pool.
        let inv = 1.0 / n.max(1) as f32;
        for row in dh2.chunks_mut(d) {
            for (o, g) in row.iter_mut().zip(&dg) {
                *o += g * inv;
            }
        }
        // h2 = h1 + FF(h1).
        let mut dh1 = dh2.clone();
        l.ff.backward(p, &c.h1, &c.f, &dh2, n, grad, &mut dh1);
        // h1 = e + SelfAttn(e).
        let mut de = dh1.clone();
        l.attn
            .backward(p, &c.attn, &c.e, n, &c.e, n, &dh1, grad, &mut de, None);
        // Embeddings.
        let mut first = 0;
        for ((layer, fdim, feats), rows) in l.node_types().into_iter().zip(counts) {
            let x = &feats(inp)[..rows * fdim];
            layer.backward(p, x, &de[first * d..(first + rows) * d], rows, grad, None);
            first += rows;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::blocks::softmax;
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_input(rng: &mut ChaCha8Rng, nb: usize, nc: usize, ni: usize) -> NetInput {
        let mut v = |n: usize| {
            (0..n)
                .map(|_| rng.gen_range(0.0f32..1.0))
                .collect::<Vec<f32>>()
        };
        NetInput {
            boxes: v(nb * BOX_F),
            cands: v(nc * CAND_F),
            items: v(ni * ITEM_F),
        }
    }

    /// A scalar loss of both heads: Σ wᵢ·logitᵢ + 3·V, so every path gets a gradient.
    fn loss(net: &Net, inp: &NetInput, w: &[f32]) -> f64 {
        let p = net.forward(inp, Head::Policy);
        let v = net.forward(inp, Head::Value);
        p.logits
            .iter()
            .zip(w)
            .map(|(a, b)| (*a as f64) * (*b as f64))
            .sum::<f64>()
            + 3.0 * v.value as f64
    }

    #[test]
    fn backward_matches_finite_differences() {
        let cfg = NetConfig {
            d: 8,
            hidden: 12,
            max_boxes: 8,
            extra_items: 2,
        };
        let mut net = Net::new(cfg, 5);
        // Make the biases non-zero so their paths are exercised too.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for p in net.params.iter_mut() {
            *p += rng.gen_range(-0.05..0.05);
        }
        let inp = random_input(&mut rng, 5, 4, 3);
        let w: Vec<f32> = (0..4).map(|i| [0.7, -1.3, 0.4, 2.0][i]).collect();
        let mut grad = vec![0.0f32; net.len()];
        let cp = net.forward(&inp, Head::Policy);
        net.backward(&inp, &cp, Head::Policy, &w, 0.0, &mut grad);
        let cv = net.forward(&inp, Head::Value);
        net.backward(&inp, &cv, Head::Value, &[], 3.0, &mut grad);
        let eps = 1e-3f32;
        let mut checked = 0;
        let mut worst = 0.0f64;
        for (i, &g) in grad.iter().enumerate() {
            let orig = net.params[i];
            net.params[i] = orig + eps;
            let up = loss(&net, &inp, &w);
            net.params[i] = orig - eps;
            let down = loss(&net, &inp, &w);
            net.params[i] = orig;
            let numeric = (up - down) / (2.0 * eps as f64);
            let analytic = g as f64;
            let err = (numeric - analytic).abs() / (numeric.abs() + analytic.abs()).max(1e-2);
            worst = worst.max(err);
            assert!(
                err < 0.05,
                "parameter {i}: numeric {numeric} vs analytic {analytic}"
            );
            checked += 1;
        }
        assert_eq!(checked, net.len());
        assert!(worst < 0.05, "worst relative error {worst}");
    }

    #[test]
    fn batched_inference_gives_the_forward_pass_numbers() {
        let cfg = NetConfig {
            d: 8,
            hidden: 12,
            max_boxes: 8,
            extra_items: 1,
        };
        let net = Net::new(cfg, 4);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let inputs: Vec<NetInput> = (0..5)
            .map(|i| random_input(&mut rng, i % 3 + 1, 2 + i, 1 + i % 2))
            .collect();
        let heads = [
            Head::Policy,
            Head::Value,
            Head::Policy,
            Head::Policy,
            Head::Value,
        ];
        let batch: Vec<(&NetInput, Head)> = inputs.iter().zip(heads).collect();
        let got = net.infer(&batch);
        for ((inp, head), (logits, value)) in batch.iter().zip(&got) {
            let c = net.forward(inp, *head);
            match head {
                Head::Policy => {
                    assert_eq!(logits.len(), c.logits.len());
                    for (a, b) in logits.iter().zip(&c.logits) {
                        assert!((a - b).abs() < 1e-4, "{a} vs {b}");
                    }
                }
                Head::Value => assert!((value - c.value).abs() < 1e-5),
            }
        }
        assert!(net.infer(&[]).is_empty());
    }

    #[test]
    fn named_tensors_round_trip() {
        let net = Net::new(NetConfig::default(), 1);
        let back = Net::from_named(net.cfg, &net.named()).unwrap();
        assert_eq!(back, net);
        let mut t = net.named();
        t.pop();
        assert!(
            Net::from_named(net.cfg, &t)
                .unwrap_err()
                .to_string()
                .contains("critic.b2")
        );
    }

    #[test]
    fn logits_are_clipped_and_softmax_sums_to_one() {
        let net = Net::new(NetConfig::default(), 2);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let inp = random_input(&mut rng, 20, 30, 1);
        let c = net.forward(&inp, Head::Policy);
        assert_eq!(c.logits.len(), 30);
        assert!(c.logits.iter().all(|l| l.abs() <= 10.0));
        let p = softmax(&c.logits);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }

    /// The shipped cage model's numbers on a fixed mid-episode state, written down from the
    /// network as it stood before it was rebuilt on `blocks` (stop 40): the rebuild's gate.
    #[test]
    fn the_shipped_model_gives_the_numbers_it_always_gave() {
        use crate::packing::{Bin, PackConfig};
        use crate::parcel::{Dims, Parcel};
        use crate::policy::Model;
        let m = Model::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/default.json"
        )))
        .unwrap();
        let crate::policy::Network::Pct(net) = &m.net else {
            panic!("default.json is a pct model")
        };
        let cfg = PackConfig::default();
        let mut bin = Bin::new(cfg.bin);
        let parcels: Vec<Parcel> = (0..40u32)
            .map(|i| {
                let d = |k: u32, lo: u16| lo + ((i * k + 7) % 23) as u16;
                Parcel::new(i, Dims::new(d(5, 12), d(11, 10), d(3, 8)))
            })
            .collect();
        for p in &parcels[..12] {
            let c = bin.candidates(p, &cfg);
            if let Some(first) = c.placements.first() {
                bin.place(p, first);
            }
        }
        let cands = bin.candidates(&parcels[12], &cfg);
        let pin = super::super::features::pct::policy_input(
            &bin,
            &cands.placements,
            &parcels[12..],
            net.cfg.sight(),
        );
        let vin = super::super::features::pct::value_input(&bin, net.cfg.sight());
        let out = net.infer(&[(&pin, Head::Policy), (&vin, Head::Value)]);
        let fw = (
            net.forward(&pin, Head::Policy),
            net.forward(&vin, Head::Value),
        );
        // Written down from the hand-written passes of stop 39.
        let logits = [
            0.64846456f32,
            0.68316424,
            6.5708456,
            0.95970154,
            6.7137737,
            4.126776,
            1.2154758,
            1.2247151,
            1.234188,
            -7.4696264,
            -5.692837,
            -7.9300156,
            -5.920494,
            -8.379953,
            -8.009928,
            -9.393772,
            -9.354387,
            -9.464292,
            -9.740537,
            -9.757235,
            -9.762198,
            -9.744058,
            -9.890608,
            -9.617247,
            -9.841553,
            -9.828577,
            -9.921432,
            -8.918314,
        ];
        let value = 0.41214195f32;
        assert_eq!(bin.boxes().len(), 12);
        for got in [&out[0].0, &fw.0.logits] {
            assert_eq!(got.len(), logits.len());
            for (a, b) in got.iter().zip(&logits) {
                assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "{a} vs {b}");
            }
        }
        for got in [out[1].1, fw.1.value] {
            assert!((got - value).abs() <= 1e-6, "{got} vs {value}");
        }
    }
}
