//! The policy/critic network, written out by hand: forward and backward passes on f32 matrices
//! ([`blocks::mm`]); its tensors, their initialisation and the model file's names come from
//! [`Shapes`], and training uses the blocks' Adam, as GOPT does.
//!
//! PCT-style graph attention: one node per packed box (the most recent `max_boxes`), one per
//! candidate placement and one per known parcel (the current one, plus the queued ones for the
//! lookahead variant). Each node type has its own linear embedding to width `d`; one
//! self-attention layer (single head, residual) and a feed-forward block (residual, ReLU) follow.
//! The pointer head scores candidate nodes against the pooled (mean) embedding, with logits
//! clipped by 10·tanh. The critic is an MLP on the pooled embedding of the bin alone (box nodes
//! and one blank parcel node), so it values a bin before the next parcel is known: V(B).

use serde::{Deserialize, Serialize};

use super::blocks::{self, Init, Mat, NamedTensors, Shapes, TensorError};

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
/// so every use writes them in full before reading them (a product with β = 0 does).
fn kept(buf: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if buf.len() < n {
        buf.resize(n, 0.0);
    }
    &mut buf[..n]
}

/// Features of a packed-box node: x, y, z, dx, dy, dz, each over the bin's size.
pub const BOX_F: usize = 6;
/// Features of a candidate node: x, y, z, dx, dy, dz over the bin's size, its top over the bin's
/// height, and the wasted space under it over (footprint area × bin height).
pub const CAND_F: usize = 8;
/// Features of a parcel node: l, w, h over the bin's size, volume share, queue position.
pub const ITEM_F: usize = 5;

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

/// One state as the network sees it: row-major feature matrices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NetInput {
    pub boxes: Vec<f32>,
    pub cands: Vec<f32>,
    pub items: Vec<f32>,
}

impl NetInput {
    pub fn n_boxes(&self) -> usize {
        self.boxes.len() / BOX_F
    }
    pub fn n_cands(&self) -> usize {
        self.cands.len() / CAND_F
    }
    pub fn n_items(&self) -> usize {
        self.items.len() / ITEM_F
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Head {
    /// Pointer logits over the candidate nodes.
    Policy,
    /// The critic's value.
    Value,
}

/// Offsets of every tensor in the flat parameter vector, and the registry they were taken from
/// ([`Shapes`]: names and shapes for the model file, initialisation).
#[derive(Clone, Debug, PartialEq, Eq)]
struct Layout {
    wb: usize,
    bb: usize,
    wc: usize,
    bc: usize,
    wi: usize,
    bi: usize,
    wq: usize,
    wk: usize,
    wv: usize,
    wo: usize,
    w1: usize,
    b1: usize,
    w2: usize,
    b2: usize,
    wpq: usize,
    wpk: usize,
    wv1: usize,
    bv1: usize,
    wv2: usize,
    bv2: usize,
    shapes: Shapes,
}

impl Layout {
    /// The tensors in the order (and with the names) of the model files: weights Glorot,
    /// biases zero.
    fn new(c: &NetConfig) -> Self {
        let (d, h) = (c.d, c.hidden);
        let mut shapes = Shapes::default();
        let mut w = |name: &str, r: usize, c: usize| {
            let bias = name.ends_with(".b") || name.ends_with(".b1") || name.ends_with(".b2");
            let init = if bias { Init::Zeros } else { Init::Glorot };
            shapes.take(name, r, c, init)
        };
        let wb = w("box_embed.w", BOX_F, d);
        let bb = w("box_embed.b", 1, d);
        let wc = w("cand_embed.w", CAND_F, d);
        let bc = w("cand_embed.b", 1, d);
        let wi = w("item_embed.w", ITEM_F, d);
        let bi = w("item_embed.b", 1, d);
        let wq = w("attn.q", d, d);
        let wk = w("attn.k", d, d);
        let wv = w("attn.v", d, d);
        let wo = w("attn.o", d, d);
        let w1 = w("ff.w1", d, h);
        let b1 = w("ff.b1", 1, h);
        let w2 = w("ff.w2", h, d);
        let b2 = w("ff.b2", 1, d);
        let wpq = w("pointer.q", d, d);
        let wpk = w("pointer.k", d, d);
        let wv1 = w("critic.w1", d, h);
        let bv1 = w("critic.b1", 1, h);
        let wv2 = w("critic.w2", h, 1);
        let bv2 = w("critic.b2", 1, 1);
        Layout {
            wb,
            bb,
            wc,
            bc,
            wi,
            bi,
            wq,
            wk,
            wv,
            wo,
            w1,
            b1,
            w2,
            b2,
            wpq,
            wpk,
            wv1,
            bv1,
            wv2,
            bv2,
            shapes,
        }
    }
}

/// C = op(A)·op(B) + beta·C, all row-major: [`blocks::mm`] with the operands spelled out, as
/// the hand-written passes below read. `a` is `ar × ac` and `b` is `br × bc` as stored.
#[allow(clippy::too_many_arguments)]
fn mm(
    a: &[f32],
    ar: usize,
    ac: usize,
    ta: bool,
    b: &[f32],
    br: usize,
    bc: usize,
    tb: bool,
    c: &mut [f32],
    beta: f32,
) {
    fn op(m: Mat<'_>, t: bool) -> Mat<'_> {
        if t { m.t() } else { m }
    }
    blocks::mm(
        op(Mat::new(a, ar, ac), ta),
        op(Mat::new(b, br, bc), tb),
        c,
        beta,
    );
}

/// Everything the backward pass needs from the forward pass.
#[derive(Clone, Debug, Default)]
pub struct Cache {
    n: usize,
    e: Vec<f32>,
    q: Vec<f32>,
    k: Vec<f32>,
    v: Vec<f32>,
    a: Vec<f32>,
    z: Vec<f32>,
    h1: Vec<f32>,
    f: Vec<f32>,
    h2: Vec<f32>,
    g: Vec<f32>,
    // policy head
    qp: Vec<f32>,
    kp: Vec<f32>,
    tanh: Vec<f32>,
    /// Pointer logits over the candidates (policy head).
    pub logits: Vec<f32>,
    // value head
    hv: Vec<f32>,
    /// The critic's value (value head).
    pub value: f32,
}

/// The network: configuration and flat parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Net {
    pub cfg: NetConfig,
    pub params: Vec<f32>,
    layout: Layout,
}

impl Net {
    /// Fresh weights: uniform in ±√(6 / (fan_in + fan_out)), biases zero ([`Shapes::init`]).
    pub fn new(cfg: NetConfig, seed: u64) -> Self {
        let layout = Layout::new(&cfg);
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
        let layout = Layout::new(&cfg);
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

    fn p(&self, off: usize, len: usize) -> &[f32] {
        &self.params[off..off + len]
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
        use super::blocks::{Mat, mm as mat_mm, softmax_rows};
        let (d, hdim) = (self.cfg.d, self.cfg.hidden);
        let l = &self.layout;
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
        let counts: Vec<(usize, usize, usize)> = inputs
            .iter()
            .map(|(inp, head)| {
                let nc = if *head == Head::Policy {
                    inp.n_cands()
                } else {
                    0
                };
                (inp.n_boxes(), nc, inp.n_items())
            })
            .collect();
        let starts: Vec<usize> = counts
            .iter()
            .scan(0, |at, &(b, c, i)| {
                let s = *at;
                *at += b + c + i;
                Some(s)
            })
            .collect();
        let n: usize = counts.iter().map(|&(b, c, i)| b + c + i).sum();
        // Every row of `e` is some node's embedding, written below.
        let e = kept(e, n * d);
        // Embeddings: gather each node type's features, one product per type, scatter back.
        let mut embed =
            |e: &mut [f32], fdim: usize, w: usize, b: usize, parts: &[(usize, &[f32], usize)]| {
                x.clear();
                at.clear();
                for &(rows, feats, first) in parts {
                    x.extend_from_slice(&feats[..rows * fdim]);
                    at.extend((0..rows).map(|r| first + r));
                }
                if at.is_empty() {
                    return;
                }
                let y = kept(y, at.len() * d);
                for row in y.chunks_mut(d) {
                    row.copy_from_slice(&self.params[b..b + d]);
                }
                mat_mm(
                    Mat::new(x, at.len(), fdim),
                    Mat::new(&self.params[w..w + fdim * d], fdim, d),
                    y,
                    1.0,
                );
                for (r, &dst) in at.iter().enumerate() {
                    e[dst * d..(dst + 1) * d].copy_from_slice(&y[r * d..(r + 1) * d]);
                }
            };
        let boxes: Vec<(usize, &[f32], usize)> = (0..inputs.len())
            .map(|k| (counts[k].0, &inputs[k].0.boxes[..], starts[k]))
            .collect();
        let cands: Vec<(usize, &[f32], usize)> = (0..inputs.len())
            .map(|k| (counts[k].1, &inputs[k].0.cands[..], starts[k] + counts[k].0))
            .collect();
        let items: Vec<(usize, &[f32], usize)> = (0..inputs.len())
            .map(|k| {
                let first = starts[k] + counts[k].0 + counts[k].1;
                (counts[k].2, &inputs[k].0.items[..], first)
            })
            .collect();
        embed(e, BOX_F, l.wb, l.bb, &boxes);
        embed(e, CAND_F, l.wc, l.bc, &cands);
        embed(e, ITEM_F, l.wi, l.bi, &items);
        let w = |off: usize, r: usize, c: usize| Mat::new(&self.params[off..off + r * c], r, c);
        // Products with β = 0 write their output without reading it.
        let (q, k, v) = (kept(q, n * d), kept(k, n * d), kept(v, n * d));
        let en = Mat::new(e, n, d);
        mat_mm(en, w(l.wq, d, d), q, 0.0);
        mat_mm(en, w(l.wk, d, d), k, 0.0);
        mat_mm(en, w(l.wv, d, d), v, 0.0);
        let scale = 1.0 / (d as f32).sqrt();
        let z = kept(z, n * d);
        for (idx, &(b, c, i)) in counts.iter().enumerate() {
            let (s0, m) = (starts[idx], b + c + i);
            if m == 0 {
                continue;
            }
            let a = kept(a, m * m);
            mat_mm(
                Mat::new(&q[s0 * d..(s0 + m) * d], m, d),
                Mat::new(&k[s0 * d..(s0 + m) * d], m, d).t(),
                a,
                0.0,
            );
            for x in a.iter_mut() {
                *x *= scale;
            }
            softmax_rows(a, m);
            mat_mm(
                Mat::new(a, m, m),
                Mat::new(&v[s0 * d..(s0 + m) * d], m, d),
                &mut z[s0 * d..(s0 + m) * d],
                0.0,
            );
        }
        // h1 = e + z·Wo, in place of e.
        let h1 = e;
        mat_mm(Mat::new(z, n, d), w(l.wo, d, d), h1, 1.0);
        let f = kept(f, n * hdim);
        for row in f.chunks_mut(hdim) {
            row.copy_from_slice(self.p(l.b1, hdim));
        }
        mat_mm(Mat::new(h1, n, d), w(l.w1, d, hdim), f, 1.0);
        for x in f.iter_mut() {
            *x = x.max(0.0);
        }
        // h2 = h1 + b2 + f·W2, in place of h1.
        let h2 = h1;
        for row in h2.chunks_mut(d) {
            for (o, b) in row.iter_mut().zip(self.p(l.b2, d)) {
                *o += b;
            }
        }
        mat_mm(Mat::new(f, n, hdim), w(l.w2, hdim, d), h2, 1.0);
        // Pool per state.
        g.clear();
        g.resize(inputs.len() * d, 0.0);
        for (idx, &(b, c, i)) in counts.iter().enumerate() {
            let m = b + c + i;
            let gi = &mut g[idx * d..(idx + 1) * d];
            for r in starts[idx]..starts[idx] + m {
                for (x, y) in gi.iter_mut().zip(&h2[r * d..(r + 1) * d]) {
                    *x += y;
                }
            }
            for x in gi.iter_mut() {
                *x /= m.max(1) as f32;
            }
        }
        let gm = Mat::new(g, inputs.len(), d);
        let mut out: Vec<(Vec<f32>, f32)> = vec![(Vec::new(), 0.0); inputs.len()];
        // Policy heads: one product for every state's pointer query, one for every candidate's key.
        if inputs.iter().any(|x| x.1 == Head::Policy) {
            let qp = kept(qp, inputs.len() * d);
            mat_mm(gm, w(l.wpq, d, d), qp, 0.0);
            rows.clear();
            for (idx, &(b, c, _)) in counts.iter().enumerate() {
                let s0 = starts[idx] + b;
                rows.extend_from_slice(&h2[s0 * d..(s0 + c) * d]);
            }
            let nc_all = rows.len() / d;
            let kp = kept(kp, nc_all * d);
            mat_mm(Mat::new(rows, nc_all, d), w(l.wpk, d, d), kp, 0.0);
            let mut at = 0;
            for (idx, &(_, c, _)) in counts.iter().enumerate() {
                let qv = &qp[idx * d..(idx + 1) * d];
                out[idx].0 = (0..c)
                    .map(|j| {
                        let u: f32 = kp[(at + j) * d..(at + j + 1) * d]
                            .iter()
                            .zip(qv)
                            .map(|(a, b)| a * b)
                            .sum::<f32>()
                            * scale;
                        10.0 * u.tanh()
                    })
                    .collect();
                at += c;
            }
        }
        if inputs.iter().any(|x| x.1 == Head::Value) {
            let hv = kept(hv, inputs.len() * hdim);
            for row in hv.chunks_mut(hdim) {
                row.copy_from_slice(self.p(l.bv1, hdim));
            }
            mat_mm(gm, w(l.wv1, d, hdim), hv, 1.0);
            for (idx, (_, head)) in inputs.iter().enumerate() {
                if *head == Head::Value {
                    out[idx].1 = hv[idx * hdim..(idx + 1) * hdim]
                        .iter()
                        .zip(self.p(l.wv2, hdim))
                        .map(|(a, b)| a.max(0.0) * b)
                        .sum::<f32>()
                        + self.params[l.bv2];
                }
            }
        }
        out
    }

    /// The forward pass. With [`Head::Value`] only the box and parcel nodes of `inp` are used.
    pub fn forward(&self, inp: &NetInput, head: Head) -> Cache {
        let (d, hdim) = (self.cfg.d, self.cfg.hidden);
        let l = &self.layout;
        let nb = inp.n_boxes();
        let nc = if head == Head::Policy {
            inp.n_cands()
        } else {
            0
        };
        let ni = inp.n_items();
        let n = nb + nc + ni;
        let mut c = Cache {
            n,
            ..Default::default()
        };
        // Embeddings.
        c.e = vec![0.0; n * d];
        let mut embed = |rows: usize, x: &[f32], fdim: usize, w: usize, b: usize, start: usize| {
            if rows == 0 {
                return;
            }
            let out = &mut c.e[start * d..(start + rows) * d];
            for r in 0..rows {
                out[r * d..(r + 1) * d].copy_from_slice(&self.params[b..b + d]);
            }
            mm(
                x,
                rows,
                fdim,
                false,
                &self.params[w..w + fdim * d],
                fdim,
                d,
                false,
                out,
                1.0,
            );
        };
        embed(nb, &inp.boxes, BOX_F, l.wb, l.bb, 0);
        embed(nc, &inp.cands, CAND_F, l.wc, l.bc, nb);
        embed(ni, &inp.items, ITEM_F, l.wi, l.bi, nb + nc);
        // Attention.
        c.q = vec![0.0; n * d];
        c.k = vec![0.0; n * d];
        c.v = vec![0.0; n * d];
        mm(
            &c.e,
            n,
            d,
            false,
            self.p(l.wq, d * d),
            d,
            d,
            false,
            &mut c.q,
            0.0,
        );
        mm(
            &c.e,
            n,
            d,
            false,
            self.p(l.wk, d * d),
            d,
            d,
            false,
            &mut c.k,
            0.0,
        );
        mm(
            &c.e,
            n,
            d,
            false,
            self.p(l.wv, d * d),
            d,
            d,
            false,
            &mut c.v,
            0.0,
        );
        c.a = vec![0.0; n * n];
        mm(&c.q, n, d, false, &c.k, n, d, true, &mut c.a, 0.0);
        let scale = 1.0 / (d as f32).sqrt();
        for row in c.a.chunks_mut(n) {
            let mut mx = f32::NEG_INFINITY;
            for s in row.iter_mut() {
                *s *= scale;
                mx = mx.max(*s);
            }
            let mut sum = 0.0;
            for s in row.iter_mut() {
                *s = (*s - mx).exp();
                sum += *s;
            }
            for s in row.iter_mut() {
                *s /= sum;
            }
        }
        c.z = vec![0.0; n * d];
        mm(&c.a, n, n, false, &c.v, n, d, false, &mut c.z, 0.0);
        c.h1 = c.e.clone();
        mm(
            &c.z,
            n,
            d,
            false,
            self.p(l.wo, d * d),
            d,
            d,
            false,
            &mut c.h1,
            1.0,
        );
        // Feed-forward.
        c.f = vec![0.0; n * hdim];
        for r in 0..n {
            c.f[r * hdim..(r + 1) * hdim].copy_from_slice(self.p(l.b1, hdim));
        }
        mm(
            &c.h1,
            n,
            d,
            false,
            self.p(l.w1, d * hdim),
            d,
            hdim,
            false,
            &mut c.f,
            1.0,
        );
        for v in c.f.iter_mut() {
            *v = v.max(0.0);
        }
        c.h2 = c.h1.clone();
        for r in 0..n {
            for (o, b) in c.h2[r * d..(r + 1) * d].iter_mut().zip(self.p(l.b2, d)) {
                *o += b;
            }
        }
        mm(
            &c.f,
            n,
            hdim,
            false,
            self.p(l.w2, hdim * d),
            hdim,
            d,
            false,
            &mut c.h2,
            1.0,
        );
        // Pool.
        c.g = vec![0.0; d];
        for r in 0..n {
            for (g, v) in c.g.iter_mut().zip(&c.h2[r * d..(r + 1) * d]) {
                *g += v;
            }
        }
        for g in c.g.iter_mut() {
            *g /= n.max(1) as f32;
        }
        match head {
            Head::Policy => {
                c.qp = vec![0.0; d];
                mm(
                    &c.g,
                    1,
                    d,
                    false,
                    self.p(l.wpq, d * d),
                    d,
                    d,
                    false,
                    &mut c.qp,
                    0.0,
                );
                c.kp = vec![0.0; nc * d];
                mm(
                    &c.h2[nb * d..(nb + nc) * d],
                    nc,
                    d,
                    false,
                    self.p(l.wpk, d * d),
                    d,
                    d,
                    false,
                    &mut c.kp,
                    0.0,
                );
                c.tanh = (0..nc)
                    .map(|j| {
                        let u: f32 = c.kp[j * d..(j + 1) * d]
                            .iter()
                            .zip(&c.qp)
                            .map(|(a, b)| a * b)
                            .sum::<f32>()
                            * scale;
                        u.tanh()
                    })
                    .collect();
                c.logits = c.tanh.iter().map(|t| 10.0 * t).collect();
            }
            Head::Value => {
                c.hv = self.p(l.bv1, hdim).to_vec();
                mm(
                    &c.g,
                    1,
                    d,
                    false,
                    self.p(l.wv1, d * hdim),
                    d,
                    hdim,
                    false,
                    &mut c.hv,
                    1.0,
                );
                for v in c.hv.iter_mut() {
                    *v = v.max(0.0);
                }
                c.value =
                    c.hv.iter()
                        .zip(self.p(l.wv2, hdim))
                        .map(|(a, b)| a * b)
                        .sum::<f32>()
                        + self.params[l.bv2];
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
        let (d, hdim) = (self.cfg.d, self.cfg.hidden);
        let l = &self.layout;
        let n = c.n;
        let nb = inp.n_boxes();
        let nc = if head == Head::Policy {
            inp.n_cands()
        } else {
            0
        };
        let ni = inp.n_items();
        let scale = 1.0 / (d as f32).sqrt();
        let mut dg = vec![0.0f32; d];
        let mut dh2 = vec![0.0f32; n * d];
        match head {
            Head::Policy => {
                // logit = 10·tanh(u), u = kp·qp·scale.
                let du: Vec<f32> = (0..nc)
                    .map(|j| dlogits[j] * 10.0 * (1.0 - c.tanh[j] * c.tanh[j]) * scale)
                    .collect();
                let mut dqp = vec![0.0f32; d];
                mm(&du, 1, nc, false, &c.kp, nc, d, false, &mut dqp, 0.0);
                let mut dkp = vec![0.0f32; nc * d];
                mm(&du, nc, 1, false, &c.qp, 1, d, false, &mut dkp, 0.0);
                mm(
                    &c.g,
                    d,
                    1,
                    false,
                    &dqp,
                    1,
                    d,
                    false,
                    &mut grad[l.wpq..l.wpq + d * d],
                    1.0,
                );
                mm(
                    &dqp,
                    1,
                    d,
                    false,
                    self.p(l.wpq, d * d),
                    d,
                    d,
                    true,
                    &mut dg,
                    1.0,
                );
                mm(
                    &c.h2[nb * d..(nb + nc) * d],
                    nc,
                    d,
                    true,
                    &dkp,
                    nc,
                    d,
                    false,
                    &mut grad[l.wpk..l.wpk + d * d],
                    1.0,
                );
                mm(
                    &dkp,
                    nc,
                    d,
                    false,
                    self.p(l.wpk, d * d),
                    d,
                    d,
                    true,
                    &mut dh2[nb * d..(nb + nc) * d],
                    1.0,
                );
            }
            Head::Value => {
                grad[l.bv2] += dvalue;
                let mut dpre = vec![0.0f32; hdim];
                for j in 0..hdim {
                    grad[l.wv2 + j] += c.hv[j] * dvalue;
                    if c.hv[j] > 0.0 {
                        dpre[j] = self.params[l.wv2 + j] * dvalue;
                    }
                }
                for j in 0..hdim {
                    grad[l.bv1 + j] += dpre[j];
                }
                mm(
                    &c.g,
                    d,
                    1,
                    false,
                    &dpre,
                    1,
                    hdim,
                    false,
                    &mut grad[l.wv1..l.wv1 + d * hdim],
                    1.0,
                );
                mm(
                    &dpre,
                    1,
                    hdim,
                    false,
                    self.p(l.wv1, d * hdim),
                    d,
                    hdim,
                    true,
                    &mut dg,
                    1.0,
                );
            }
        }
        // Mean pool.
        let inv = 1.0 / n.max(1) as f32;
        for r in 0..n {
            for (o, g) in dh2[r * d..(r + 1) * d].iter_mut().zip(&dg) {
                *o += g * inv;
            }
        }
        // Feed-forward: h2 = h1 + relu(h1 w1 + b1) w2 + b2.
        let mut dh1 = dh2.clone();
        for r in 0..n {
            for j in 0..d {
                grad[l.b2 + j] += dh2[r * d + j];
            }
        }
        mm(
            &c.f,
            n,
            hdim,
            true,
            &dh2,
            n,
            d,
            false,
            &mut grad[l.w2..l.w2 + hdim * d],
            1.0,
        );
        let mut dpre1 = vec![0.0f32; n * hdim];
        mm(
            &dh2,
            n,
            d,
            false,
            self.p(l.w2, hdim * d),
            hdim,
            d,
            true,
            &mut dpre1,
            0.0,
        );
        for (dp, f) in dpre1.iter_mut().zip(&c.f) {
            if *f <= 0.0 {
                *dp = 0.0;
            }
        }
        for r in 0..n {
            for j in 0..hdim {
                grad[l.b1 + j] += dpre1[r * hdim + j];
            }
        }
        mm(
            &c.h1,
            n,
            d,
            true,
            &dpre1,
            n,
            hdim,
            false,
            &mut grad[l.w1..l.w1 + d * hdim],
            1.0,
        );
        mm(
            &dpre1,
            n,
            hdim,
            false,
            self.p(l.w1, d * hdim),
            d,
            hdim,
            true,
            &mut dh1,
            1.0,
        );
        // Attention: h1 = e + (softmax(q kᵀ·scale) v) wo.
        let mut de = dh1.clone();
        mm(
            &c.z,
            n,
            d,
            true,
            &dh1,
            n,
            d,
            false,
            &mut grad[l.wo..l.wo + d * d],
            1.0,
        );
        let mut dz = vec![0.0f32; n * d];
        mm(
            &dh1,
            n,
            d,
            false,
            self.p(l.wo, d * d),
            d,
            d,
            true,
            &mut dz,
            0.0,
        );
        let mut da = vec![0.0f32; n * n];
        mm(&dz, n, d, false, &c.v, n, d, true, &mut da, 0.0);
        let mut dv = vec![0.0f32; n * d];
        mm(&c.a, n, n, true, &dz, n, d, false, &mut dv, 0.0);
        // Softmax backward, row by row, folding in the score scale.
        let mut ds = da;
        for (drow, arow) in ds.chunks_mut(n).zip(c.a.chunks(n)) {
            let dot: f32 = drow.iter().zip(arow).map(|(x, y)| x * y).sum();
            for (x, y) in drow.iter_mut().zip(arow) {
                *x = y * (*x - dot) * scale;
            }
        }
        let mut dq = vec![0.0f32; n * d];
        mm(&ds, n, n, false, &c.k, n, d, false, &mut dq, 0.0);
        let mut dk = vec![0.0f32; n * d];
        mm(&ds, n, n, true, &c.q, n, d, false, &mut dk, 0.0);
        for (w, dx) in [(l.wq, &dq), (l.wk, &dk), (l.wv, &dv)] {
            mm(
                &c.e,
                n,
                d,
                true,
                dx,
                n,
                d,
                false,
                &mut grad[w..w + d * d],
                1.0,
            );
            mm(dx, n, d, false, self.p(w, d * d), d, d, true, &mut de, 1.0);
        }
        // Embeddings.
        let mut embed_back =
            |rows: usize, x: &[f32], fdim: usize, w: usize, b: usize, start: usize| {
                if rows == 0 {
                    return;
                }
                let dpart = &de[start * d..(start + rows) * d];
                for r in 0..rows {
                    for j in 0..d {
                        grad[b + j] += dpart[r * d + j];
                    }
                }
                mm(
                    x,
                    rows,
                    fdim,
                    true,
                    dpart,
                    rows,
                    d,
                    false,
                    &mut grad[w..w + fdim * d],
                    1.0,
                );
            };
        embed_back(nb, &inp.boxes, BOX_F, l.wb, l.bb, 0);
        embed_back(nc, &inp.cands, CAND_F, l.wc, l.bc, nb);
        embed_back(ni, &inp.items, ITEM_F, l.wi, l.bi, nb + nc);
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
        let pin =
            super::super::features::policy_input(&bin, &cands.placements, &parcels[12..], &net.cfg);
        let vin = super::super::features::value_input(&bin, &net.cfg);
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
