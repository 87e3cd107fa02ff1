//! GOPT's packing transformer (Xiong et al., RA-L 2024), written out by hand from the blocks in
//! [`super::blocks`], behind the same scorer interface as the PCT-style network: P(a|s) over
//! the candidate placements of the current parcel and V(s) of a bin.
//!
//! What the network sees ([`policy_input`], [`value_input`]); every length is over the bin's
//! largest side `S`, which is what lets one model carry over to other bin sizes:
//! * **item rows**, one per orientation of the current parcel that has a candidate:
//!   `(dx, dy, dz) / S` (GOPT's `[l, w, h]` and `[w, l, h]`);
//! * **placement rows**, GOPT's EMS-corner placements `(x1, y1, z1, x2, y2, H) / S`. For the
//!   policy, one row per distinct candidate position `(x, y, z)`: the corner is the position,
//!   `(x2, y2)` the far corner of the largest empty maximal space that holds it at that level,
//!   `H` the bin's height. For the critic, the bin's own EMS (lowest first, at most
//!   `max_ems`), which need no parcel: the critic values a bin before its next parcel is known.
//!
//! A candidate is the pair (its orientation's item row, its position's placement row), so the
//! candidate set stays the engine's (the same for every planner, with the Realistic offsets),
//! where GOPT's own generator pairs every EMS with every orientation.
//!
//! Each of `layers` blocks (post-LayerNorm, single-head attention, residual everywhere):
//! ```text
//! X1 = LN(X + SelfAttn(X))            P1 = LN(P + SelfAttn(P))
//! X2 = LN(X1 + Attn(X1 ← P1))         P2 = LN(P1 + Attn(P1 ← X1))
//! X3 = LN(X2 + FF(X2))                P3 = LN(P2 + FF(P2))
//! ```
//! Actor: `logit(o, j) = 10·tanh((X[o]·Wa)·(P[j]·Wb) / √d)`, one per candidate. Critic: an MLP on
//! `mean(X) + mean(P)`.
//!
//! Departures from GOPT, for two CPU cores: single-head attention (GOPT: multi-head), width 64
//! and 2 blocks by default (the paper under review: 3 layers of 128), the actor's logits clipped
//! by 10·tanh as in our PCT-style net, and projections `Wa`, `Wb` before the dot product.

use serde::{Deserialize, Serialize};

pub use super::features::gopt::{GoptInput, ITEM_F, PLACE_F};

use super::blocks::{
    Attention, AttnCache, Dense, FeedForward, LayerNorm, LnCache, NamedTensors, Shapes,
    TensorError, add_into, mean_rows, relu, relu_backward,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoptConfig {
    /// Embedding width.
    pub d: usize,
    /// Feed-forward and critic hidden width.
    pub hidden: usize,
    /// Transformer blocks.
    pub layers: usize,
    /// EMS rows the critic sees (GOPT: 80).
    pub max_ems: usize,
}

impl GoptConfig {
    /// Every size in a range a line controller can hold: checked before a model file's tensors
    /// are allocated.
    pub fn check(&self) -> Result<(), String> {
        use super::blocks::check_size;
        check_size("d", self.d, 1, 4096)?;
        check_size("hidden", self.hidden, 1, 16384)?;
        check_size("layers", self.layers, 1, 64)?;
        check_size("max_ems", self.max_ems, 1, 100_000)
    }
}

impl Default for GoptConfig {
    fn default() -> Self {
        GoptConfig {
            d: 64,
            hidden: 128,
            layers: 2,
            max_ems: 80,
        }
    }
}

/// One transformer block's layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Block {
    self_items: Attention,
    self_places: Attention,
    /// Placements attend to the items.
    cross_places: Attention,
    /// Items attend to the placements.
    cross_items: Attention,
    ff_items: FeedForward,
    ff_places: FeedForward,
    /// After self_items, self_places, cross_places, cross_items, ff_items, ff_places.
    ln: [LayerNorm; 6],
}

impl Block {
    fn new(s: &mut Shapes, i: usize, d: usize, hidden: usize) -> Self {
        let n = |x: &str| format!("block{i}.{x}");
        Block {
            self_items: Attention::new(s, &n("self_items"), d),
            self_places: Attention::new(s, &n("self_places"), d),
            cross_places: Attention::new(s, &n("cross_places"), d),
            cross_items: Attention::new(s, &n("cross_items"), d),
            ff_items: FeedForward::new(s, &n("ff_items"), d, hidden),
            ff_places: FeedForward::new(s, &n("ff_places"), d, hidden),
            ln: std::array::from_fn(|k| LayerNorm::new(s, &n(&format!("ln{k}")), d)),
        }
    }
}

/// Every tensor's place in the flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Layout {
    shapes: Shapes,
    item_embed: Dense,
    place_embed: Dense,
    blocks: Vec<Block>,
    actor_items: Dense,
    actor_places: Dense,
    critic1: Dense,
    critic2: Dense,
}

impl Layout {
    fn new(c: &GoptConfig) -> Self {
        let (d, h) = (c.d, c.hidden);
        let mut s = Shapes::default();
        let item_embed = Dense::with_bias(&mut s, "item_embed", ITEM_F, d);
        let place_embed = Dense::with_bias(&mut s, "place_embed", PLACE_F, d);
        let blocks = (0..c.layers).map(|i| Block::new(&mut s, i, d, h)).collect();
        let actor_items = Dense::new(&mut s, "actor.items", None, d, d);
        let actor_places = Dense::new(&mut s, "actor.places", None, d, d);
        let critic1 = Dense::with_bias(&mut s, "critic.1", d, h);
        let critic2 = Dense::with_bias(&mut s, "critic.2", h, 1);
        Layout {
            shapes: s,
            item_embed,
            place_embed,
            blocks,
            actor_items,
            actor_places,
            critic1,
            critic2,
        }
    }
}

/// What one block's backward needs.
#[derive(Clone, Debug, Default)]
struct BlockCache {
    /// Inputs (items, places).
    x: Vec<f32>,
    p: Vec<f32>,
    sa_x: AttnCache,
    ln0: LnCache,
    x1: Vec<f32>,
    sa_p: AttnCache,
    ln1: LnCache,
    p1: Vec<f32>,
    ca_p: AttnCache,
    ln2: LnCache,
    p2: Vec<f32>,
    ca_x: AttnCache,
    ln3: LnCache,
    x2: Vec<f32>,
    ff_x: Vec<f32>,
    ln4: LnCache,
    ff_p: Vec<f32>,
    ln5: LnCache,
}

/// Everything the backward pass needs from the forward pass.
#[derive(Clone, Debug, Default)]
pub struct GoptCache {
    blocks: Vec<BlockCache>,
    /// (n_items, d), (n_places, d): the last block's outputs.
    x: Vec<f32>,
    p: Vec<f32>,
    // actor
    ax: Vec<f32>,
    ap: Vec<f32>,
    tanh: Vec<f32>,
    // critic
    pooled: Vec<f32>,
    hv: Vec<f32>,
    /// Logits over the candidates (policy).
    pub logits: Vec<f32>,
    /// The critic's value.
    pub value: f32,
}

/// The GOPT network: configuration and flat parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct GoptNet {
    pub cfg: GoptConfig,
    pub params: Vec<f32>,
    /// Boxed, as the PCT-style net's: a `Network` enum need not carry every offset inline.
    layout: Box<Layout>,
}

impl GoptNet {
    /// Fresh weights from `seed` (Glorot; biases 0; LayerNorm γ = 1).
    pub fn new(cfg: GoptConfig, seed: u64) -> Self {
        let layout = Box::new(Layout::new(&cfg));
        GoptNet {
            cfg,
            params: layout.shapes.init(seed),
            layout,
        }
    }

    pub fn len(&self) -> usize {
        self.layout.shapes.total
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The registry of its tensors: names, shapes and offsets.
    pub fn shapes(&self) -> &Shapes {
        &self.layout.shapes
    }

    pub fn named(&self) -> NamedTensors {
        self.layout.shapes.named(&self.params)
    }

    pub fn from_named(
        cfg: GoptConfig,
        tensors: &[(String, [usize; 2], Vec<f32>)],
    ) -> Result<Self, TensorError> {
        let layout = Box::new(Layout::new(&cfg));
        Ok(GoptNet {
            cfg,
            params: layout.shapes.from_named(tensors)?,
            layout,
        })
    }

    /// The encoder: embeddings and every block. Returns the cache with `x`, `p` filled.
    fn encode(&self, inp: &GoptInput) -> GoptCache {
        let p = &self.params;
        let (ni, np) = (inp.n_items(), inp.n_places());
        let mut x = self.layout.item_embed.forward(p, &inp.items, ni);
        let mut pl = self.layout.place_embed.forward(p, &inp.places, np);
        let mut c = GoptCache::default();
        for b in &self.layout.blocks {
            let (bc, x3, p3) = block_forward(b, p, x, pl, ni, np);
            c.blocks.push(bc);
            x = x3;
            pl = p3;
        }
        c.x = x;
        c.p = pl;
        c
    }

    /// Back through every block and the embeddings, from the gradients at the encoder's output.
    fn encode_backward(
        &self,
        inp: &GoptInput,
        c: &GoptCache,
        mut dx: Vec<f32>,
        mut dp: Vec<f32>,
        g: &mut [f32],
    ) {
        let p = &self.params;
        let (ni, np) = (inp.n_items(), inp.n_places());
        for (b, bc) in self.layout.blocks.iter().zip(&c.blocks).rev() {
            (dx, dp) = block_backward(b, p, bc, &dx, &dp, ni, np, g);
        }
        self.layout
            .item_embed
            .backward(p, &inp.items, &dx, ni, g, None);
        self.layout
            .place_embed
            .backward(p, &inp.places, &dp, np, g, None);
    }

    /// Logits over the candidates of `inp.pairs`.
    pub fn policy_forward(&self, inp: &GoptInput) -> GoptCache {
        let d = self.cfg.d;
        let mut c = self.encode(inp);
        let (ni, np) = (inp.n_items(), inp.n_places());
        c.ax = self.layout.actor_items.forward(&self.params, &c.x, ni);
        c.ap = self.layout.actor_places.forward(&self.params, &c.p, np);
        let scale = 1.0 / (d as f32).sqrt();
        c.tanh = inp
            .pairs
            .iter()
            .map(|&(o, j)| {
                let (o, j) = (o as usize, j as usize);
                let u: f32 = c.ax[o * d..(o + 1) * d]
                    .iter()
                    .zip(&c.ap[j * d..(j + 1) * d])
                    .map(|(a, b)| a * b)
                    .sum();
                (u * scale).tanh()
            })
            .collect();
        c.logits = c.tanh.iter().map(|t| 10.0 * t).collect();
        c
    }

    pub fn policy_backward(&self, inp: &GoptInput, c: &GoptCache, dlogits: &[f32], g: &mut [f32]) {
        let d = self.cfg.d;
        let (ni, np) = (inp.n_items(), inp.n_places());
        let scale = 1.0 / (d as f32).sqrt();
        let mut dax = vec![0.0; ni * d];
        let mut dap = vec![0.0; np * d];
        for ((&(o, j), t), dl) in inp.pairs.iter().zip(&c.tanh).zip(dlogits) {
            let (o, j) = (o as usize, j as usize);
            let du = dl * 10.0 * (1.0 - t * t) * scale;
            for k in 0..d {
                dax[o * d + k] += du * c.ap[j * d + k];
                dap[j * d + k] += du * c.ax[o * d + k];
            }
        }
        let mut dx = vec![0.0; ni * d];
        let mut dp = vec![0.0; np * d];
        self.layout
            .actor_items
            .backward(&self.params, &c.x, &dax, ni, g, Some(&mut dx));
        self.layout
            .actor_places
            .backward(&self.params, &c.p, &dap, np, g, Some(&mut dp));
        self.encode_backward(inp, c, dx, dp, g);
    }

    /// V of the state of `inp` (a [`value_input`]).
    pub fn value_forward(&self, inp: &GoptInput) -> GoptCache {
        let d = self.cfg.d;
        let mut c = self.encode(inp);
        let (ni, np) = (inp.n_items(), inp.n_places());
        let mut pooled = mean_rows(&c.x, ni, d);
        if np > 0 {
            add_into(&mut pooled, &mean_rows(&c.p, np, d));
        }
        let mut hv = self.layout.critic1.forward(&self.params, &pooled, 1);
        relu(&mut hv);
        c.value = self.layout.critic2.forward(&self.params, &hv, 1)[0];
        c.pooled = pooled;
        c.hv = hv;
        c
    }

    pub fn value_backward(&self, inp: &GoptInput, c: &GoptCache, dvalue: f32, g: &mut [f32]) {
        let d = self.cfg.d;
        let (ni, np) = (inp.n_items(), inp.n_places());
        let mut dh = vec![0.0; self.cfg.hidden];
        self.layout
            .critic2
            .backward(&self.params, &c.hv, &[dvalue], 1, g, Some(&mut dh));
        relu_backward(&c.hv, &mut dh);
        let mut dpool = vec![0.0; d];
        self.layout
            .critic1
            .backward(&self.params, &c.pooled, &dh, 1, g, Some(&mut dpool));
        let spread = |rows: usize| {
            let mut out = vec![0.0; rows * d];
            for row in out.chunks_mut(d) {
                for (o, v) in row.iter_mut().zip(&dpool) {
                    *o = v / rows as f32;
                }
            }
            out
        };
        self.encode_backward(inp, c, spread(ni), spread(np), g);
    }
}

impl GoptNet {
    /// Inference on many states at once, each with its head: the numbers of
    /// [`GoptNet::policy_forward`] / [`GoptNet::value_forward`] (up to f32 rounding), with every
    /// row-wise layer one product over the rows of all states and attention per state, and no
    /// cache kept. Returns (logits, value) per input.
    pub fn infer(&self, inputs: &[(&GoptInput, bool)]) -> Vec<(Vec<f32>, f32)> {
        let p = &self.params;
        let d = self.cfg.d;
        let segs = |rows: &dyn Fn(&GoptInput) -> usize| -> Vec<(usize, usize)> {
            let mut at = 0;
            inputs
                .iter()
                .map(|(inp, _)| {
                    let n = rows(inp);
                    at += n;
                    (at - n, n)
                })
                .collect()
        };
        let si = segs(&|i| i.n_items());
        let sp = segs(&|i| i.n_places());
        let ni: usize = si.iter().map(|s| s.1).sum();
        let np: usize = sp.iter().map(|s| s.1).sum();
        let items: Vec<f32> = inputs
            .iter()
            .flat_map(|(i, _)| i.items.iter().copied())
            .collect();
        let places: Vec<f32> = inputs
            .iter()
            .flat_map(|(i, _)| i.places.iter().copied())
            .collect();
        let mut x = self.layout.item_embed.forward(p, &items, ni);
        let mut pl = self.layout.place_embed.forward(p, &places, np);
        let residual = |base: &mut Vec<f32>, delta: &[f32], ln: &LayerNorm, rows: usize| {
            add_into(base, delta);
            ln.apply(p, base, rows);
        };
        for b in &self.layout.blocks {
            let sx = b.self_items.forward_segments(p, &x, &si, &x, &si);
            residual(&mut x, &sx, &b.ln[0], ni);
            let spl = b.self_places.forward_segments(p, &pl, &sp, &pl, &sp);
            residual(&mut pl, &spl, &b.ln[1], np);
            let cp = b.cross_places.forward_segments(p, &pl, &sp, &x, &si);
            let cx = b.cross_items.forward_segments(p, &x, &si, &pl, &sp);
            residual(&mut pl, &cp, &b.ln[2], np);
            residual(&mut x, &cx, &b.ln[3], ni);
            let (fx, _) = b.ff_items.forward(p, &x, ni);
            residual(&mut x, &fx, &b.ln[4], ni);
            let (fp, _) = b.ff_places.forward(p, &pl, np);
            residual(&mut pl, &fp, &b.ln[5], np);
        }
        let mut out = vec![(Vec::new(), 0.0f32); inputs.len()];
        if inputs.iter().any(|x| x.1) {
            let ax = self.layout.actor_items.forward(p, &x, ni);
            let ap = self.layout.actor_places.forward(p, &pl, np);
            let scale = 1.0 / (d as f32).sqrt();
            for (k, (inp, policy)) in inputs.iter().enumerate() {
                if !*policy {
                    continue;
                }
                let (i0, p0) = (si[k].0, sp[k].0);
                out[k].0 = inp
                    .pairs
                    .iter()
                    .map(|&(o, j)| {
                        let (o, j) = (i0 + o as usize, p0 + j as usize);
                        let u: f32 = ax[o * d..(o + 1) * d]
                            .iter()
                            .zip(&ap[j * d..(j + 1) * d])
                            .map(|(a, b)| a * b)
                            .sum();
                        10.0 * (u * scale).tanh()
                    })
                    .collect();
            }
        }
        let values: Vec<usize> = (0..inputs.len()).filter(|&k| !inputs[k].1).collect();
        if !values.is_empty() {
            let mut pooled = Vec::with_capacity(values.len() * d);
            for &k in &values {
                let mut g = mean_rows(&x[si[k].0 * d..], si[k].1, d);
                if sp[k].1 > 0 {
                    add_into(&mut g, &mean_rows(&pl[sp[k].0 * d..], sp[k].1, d));
                }
                pooled.extend_from_slice(&g);
            }
            let mut h = self.layout.critic1.forward(p, &pooled, values.len());
            relu(&mut h);
            let v = self.layout.critic2.forward(p, &h, values.len());
            for (i, &k) in values.iter().enumerate() {
                out[k].1 = v[i];
            }
        }
        out
    }
}

/// One block forward; returns its cache and its outputs (items, places).
fn block_forward(
    b: &Block,
    p: &[f32],
    x: Vec<f32>,
    pl: Vec<f32>,
    ni: usize,
    np: usize,
) -> (BlockCache, Vec<f32>, Vec<f32>) {
    let residual_ln = |ln: &LayerNorm, base: &[f32], delta: &[f32], rows: usize| {
        let mut s = base.to_vec();
        add_into(&mut s, delta);
        ln.forward(p, &s, rows)
    };
    let (sx, sa_x) = b.self_items.forward(p, &x, ni, &x, ni);
    let (x1, ln0) = residual_ln(&b.ln[0], &x, &sx, ni);
    let (sp, sa_p) = b.self_places.forward(p, &pl, np, &pl, np);
    let (p1, ln1) = residual_ln(&b.ln[1], &pl, &sp, np);
    let (cp, ca_p) = b.cross_places.forward(p, &p1, np, &x1, ni);
    let (p2, ln2) = residual_ln(&b.ln[2], &p1, &cp, np);
    let (cx, ca_x) = b.cross_items.forward(p, &x1, ni, &p1, np);
    let (x2, ln3) = residual_ln(&b.ln[3], &x1, &cx, ni);
    let (fx, ff_x) = b.ff_items.forward(p, &x2, ni);
    let (x3, ln4) = residual_ln(&b.ln[4], &x2, &fx, ni);
    let (fp, ff_p) = b.ff_places.forward(p, &p2, np);
    let (p3, ln5) = residual_ln(&b.ln[5], &p2, &fp, np);
    (
        BlockCache {
            x,
            p: pl,
            sa_x,
            ln0,
            x1,
            sa_p,
            ln1,
            p1,
            ca_p,
            ln2,
            p2,
            ca_x,
            ln3,
            x2,
            ff_x,
            ln4,
            ff_p,
            ln5,
        },
        x3,
        p3,
    )
}

/// One block backward, from the gradients at its outputs to those at its inputs.
#[allow(clippy::too_many_arguments)]
fn block_backward(
    b: &Block,
    p: &[f32],
    c: &BlockCache,
    dx3: &[f32],
    dp3: &[f32],
    ni: usize,
    np: usize,
    g: &mut [f32],
) -> (Vec<f32>, Vec<f32>) {
    let d = b.ln[0].d;
    let zeros = |rows: usize| vec![0.0f32; rows * d];
    // p3 = LN5(p2 + FF(p2))
    let mut ds = zeros(np);
    b.ln[5].backward(p, &c.ln5, dp3, np, g, &mut ds);
    let mut dp2 = ds.clone();
    b.ff_places
        .backward(p, &c.p2, &c.ff_p, &ds, np, g, &mut dp2);
    // x3 = LN4(x2 + FF(x2))
    let mut ds = zeros(ni);
    b.ln[4].backward(p, &c.ln4, dx3, ni, g, &mut ds);
    let mut dx2 = ds.clone();
    b.ff_items.backward(p, &c.x2, &c.ff_x, &ds, ni, g, &mut dx2);
    // x2 = LN3(x1 + Attn(x1 ← p1))
    let mut ds = zeros(ni);
    b.ln[3].backward(p, &c.ln3, &dx2, ni, g, &mut ds);
    let mut dx1 = ds.clone();
    let mut dp1 = zeros(np);
    b.cross_items.backward(
        p,
        &c.ca_x,
        &c.x1,
        ni,
        &c.p1,
        np,
        &ds,
        g,
        &mut dx1,
        Some(&mut dp1),
    );
    // p2 = LN2(p1 + Attn(p1 ← x1))
    let mut ds = zeros(np);
    b.ln[2].backward(p, &c.ln2, &dp2, np, g, &mut ds);
    add_into(&mut dp1, &ds);
    b.cross_places.backward(
        p,
        &c.ca_p,
        &c.p1,
        np,
        &c.x1,
        ni,
        &ds,
        g,
        &mut dp1,
        Some(&mut dx1),
    );
    // p1 = LN1(p + SelfAttn(p))
    let mut ds = zeros(np);
    b.ln[1].backward(p, &c.ln1, &dp1, np, g, &mut ds);
    let mut dp = ds.clone();
    b.self_places
        .backward(p, &c.sa_p, &c.p, np, &c.p, np, &ds, g, &mut dp, None);
    // x1 = LN0(x + SelfAttn(x))
    let mut ds = zeros(ni);
    b.ln[0].backward(p, &c.ln0, &dx1, ni, g, &mut ds);
    let mut dx = ds.clone();
    b.self_items
        .backward(p, &c.sa_x, &c.x, ni, &c.x, ni, &ds, g, &mut dx, None);
    (dx, dp)
}

#[cfg(test)]
mod tests {
    use super::super::blocks::{fd_errors, softmax, worst};
    use super::super::features::gopt::{policy_input, value_input};
    use super::*;
    use crate::packing::Bin;
    use crate::packing::{BinSpec, PackConfig};
    use crate::parcel::Dims;
    use crate::parcel::Parcel;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_input(rng: &mut ChaCha8Rng, ni: usize, np: usize, pairs: usize) -> GoptInput {
        let mut v = |n: usize| {
            (0..n)
                .map(|_| rng.gen_range(0.0f32..1.0))
                .collect::<Vec<_>>()
        };
        let items = v(ni * ITEM_F);
        let places = v(np * PLACE_F);
        let pairs = (0..pairs)
            .map(|k| ((k % ni) as u16, ((k * 3 + 1) % np) as u16))
            .collect();
        GoptInput {
            items,
            places,
            pairs,
        }
    }

    #[test]
    fn backward_matches_finite_differences() {
        let cfg = GoptConfig {
            d: 6,
            hidden: 5,
            layers: 2,
            max_ems: 8,
        };
        let mut net = GoptNet::new(cfg, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for p in net.params.iter_mut() {
            *p += rng.gen_range(-0.05..0.05);
        }
        let inp = random_input(&mut rng, 3, 5, 7);
        let vinp = random_input(&mut rng, 2, 4, 0);
        let w: Vec<f32> = (0..7)
            .map(|i| [0.7, -1.3, 0.4, 2.0, -0.2, 0.9, -0.6][i])
            .collect();
        let mut grad = vec![0.0f32; net.len()];
        let cp = net.policy_forward(&inp);
        net.policy_backward(&inp, &cp, &w, &mut grad);
        let cv = net.value_forward(&vinp);
        net.value_backward(&vinp, &cv, 3.0, &mut grad);
        let mut params = net.params.clone();
        let probe = net.clone();
        let loss = |p: &[f32]| {
            let mut n = probe.clone();
            n.params.copy_from_slice(p);
            let l = n.policy_forward(&inp).logits;
            l.iter()
                .zip(&w)
                .map(|(a, b)| (*a as f64) * (*b as f64))
                .sum::<f64>()
                + 3.0 * n.value_forward(&vinp).value as f64
        };
        let errors = fd_errors(&mut params, &grad, &net.layout.shapes, &loss);
        let (name, err) = worst(&errors);
        assert!(
            err < 0.02,
            "worst relative error {err} in `{name}`: {errors:?}"
        );
        assert!(grad.iter().filter(|g| **g != 0.0).count() > net.len() * 9 / 10);
    }

    #[test]
    fn candidates_map_to_their_orientation_and_position() {
        let cfg = PackConfig::for_bin(BinSpec { l: 10, w: 8, h: 6 });
        let mut bin = Bin::new(cfg.bin);
        let first = Parcel::new(0, Dims::new(4, 3, 2));
        let c0 = bin.candidates(&first, &cfg);
        bin.place(&first, &c0.placements[0]);
        let parcel = Parcel::new(1, Dims::new(3, 2, 2));
        let cands = bin.candidates(&parcel, &cfg).placements;
        let inp = policy_input(&bin, &cands, &parcel);
        assert_eq!(inp.pairs.len(), cands.len());
        assert_eq!(
            inp.n_items(),
            2,
            "both horizontal orientations have candidates"
        );
        for (c, &(o, j)) in cands.iter().zip(&inp.pairs) {
            let item = &inp.items[o as usize * ITEM_F..][..ITEM_F];
            assert_eq!(
                item,
                &[c.dx as f32 / 10.0, c.dy as f32 / 10.0, c.dz as f32 / 10.0]
            );
            let place = &inp.places[j as usize * PLACE_F..][..PLACE_F];
            assert_eq!(
                &place[..3],
                &[c.x as f32 / 10.0, c.y as f32 / 10.0, c.z as f32 / 10.0]
            );
            assert!(
                place[3] > place[0] && place[4] > place[1],
                "the EMS extends past the corner"
            );
            assert_eq!(place[5], 0.6);
        }
        let net = GoptNet::new(GoptConfig::default(), 1);
        let probs = softmax(&net.policy_forward(&inp).logits);
        assert_eq!(probs.len(), cands.len());
        assert!((probs.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        let v = value_input(&bin, GoptConfig::default().max_ems);
        assert_eq!(v.n_items(), 1);
        assert_eq!(v.n_places(), bin.ems_count());
        assert!(net.value_forward(&v).value.is_finite());
    }

    #[test]
    fn a_full_bin_has_no_ems_and_still_gets_a_value() {
        let cfg = PackConfig::for_bin(BinSpec { l: 2, w: 2, h: 2 });
        let mut bin = Bin::new(cfg.bin);
        let p = Parcel::new(0, Dims::new(2, 2, 2));
        let c = bin.candidates(&p, &cfg);
        bin.place(&p, &c.placements[0]);
        let v = value_input(&bin, GoptConfig::default().max_ems);
        assert_eq!(v.n_places(), 0);
        let net = GoptNet::new(GoptConfig::default(), 1);
        assert!(net.value_forward(&v).value.is_finite());
    }

    #[test]
    fn batched_inference_gives_the_forward_pass_numbers() {
        let net = GoptNet::new(
            GoptConfig {
                d: 8,
                hidden: 6,
                layers: 2,
                max_ems: 8,
            },
            4,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let inputs: Vec<GoptInput> = (0..5)
            .map(|i| {
                random_input(
                    &mut rng,
                    1 + i % 2,
                    2 + i,
                    if i % 2 == 0 { 3 + i } else { 0 },
                )
            })
            .collect();
        let batch: Vec<(&GoptInput, bool)> =
            inputs.iter().map(|i| (i, !i.pairs.is_empty())).collect();
        let got = net.infer(&batch);
        for ((inp, policy), (logits, value)) in batch.iter().zip(&got) {
            if *policy {
                let want = net.policy_forward(inp).logits;
                assert_eq!(logits.len(), want.len());
                for (a, b) in logits.iter().zip(&want) {
                    assert!((a - b).abs() < 1e-4, "{a} vs {b}");
                }
            } else {
                assert!((value - net.value_forward(inp).value).abs() < 1e-5);
            }
        }
        // A state with no placement rows (a full bin) among others.
        let empty = GoptInput {
            items: vec![0.0; ITEM_F],
            ..Default::default()
        };
        let got = net.infer(&[(&empty, false), (&inputs[1], false)]);
        assert!((got[0].1 - net.value_forward(&empty).value).abs() < 1e-5);
        assert!((got[1].1 - net.value_forward(&inputs[1]).value).abs() < 1e-5);
    }

    #[test]
    fn named_tensors_round_trip() {
        let net = GoptNet::new(GoptConfig::default(), 3);
        let back = GoptNet::from_named(net.cfg, &net.named()).unwrap();
        assert_eq!(back, net);
    }
}
