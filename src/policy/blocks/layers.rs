//! The layers, each a forward/backward pair holding its tensors' offsets: [`Dense`],
//! [`LayerNorm`], single-head [`Attention`] and [`FeedForward`].

use super::shapes::{Init, Shapes};
use super::{Mat, mm, relu, relu_backward, softmax_rows};

/// `y = x·W + b` over `rows` rows; `W` is `inp × out` (tensor `w`), `b` is `1 × out` (tensor
/// `b`, when the layer has one).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dense {
    pub w: usize,
    pub b: Option<usize>,
    pub inp: usize,
    pub out: usize,
}

impl Dense {
    /// Registers `w_name` (and `b_name`, for a bias) in `s`.
    pub fn new(s: &mut Shapes, w_name: &str, b_name: Option<&str>, inp: usize, out: usize) -> Self {
        let w = s.take(w_name, inp, out, Init::Glorot);
        let b = b_name.map(|n| s.take(n, 1, out, Init::Zeros));
        Dense { w, b, inp, out }
    }

    /// A layer named `name` with tensors `name.w` and `name.b`.
    pub fn with_bias(s: &mut Shapes, name: &str, inp: usize, out: usize) -> Self {
        Self::new(
            s,
            &format!("{name}.w"),
            Some(&format!("{name}.b")),
            inp,
            out,
        )
    }

    fn weight<'a>(&self, p: &'a [f32]) -> Mat<'a> {
        Mat::new(&p[self.w..self.w + self.inp * self.out], self.inp, self.out)
    }

    /// `y (rows × out) = x (rows × inp)·W + b`, overwriting `y` (or adding to it with `add`).
    pub fn forward_into(&self, p: &[f32], x: &[f32], rows: usize, y: &mut [f32], add: bool) {
        let y = &mut y[..rows * self.out];
        let bias = self.b.map(|b| &p[b..b + self.out]);
        // Overwriting without a bias, the product writes `y` without reading it (β = 0);
        // with one, `y` starts as the bias rows. Either way no pass zeroes `y` first.
        let beta = match (add, bias) {
            (false, None) => 0.0,
            (false, Some(bias)) => {
                for row in y.chunks_mut(self.out) {
                    row.copy_from_slice(bias);
                }
                1.0
            }
            (true, Some(bias)) => {
                for row in y.chunks_mut(self.out) {
                    for (o, v) in row.iter_mut().zip(bias) {
                        *o += v;
                    }
                }
                1.0
            }
            (true, None) => 1.0,
        };
        mm(Mat::new(x, rows, self.inp), self.weight(p), y, beta);
    }

    pub fn forward(&self, p: &[f32], x: &[f32], rows: usize) -> Vec<f32> {
        let mut y = vec![0.0; rows * self.out];
        self.forward_into(p, x, rows, &mut y, true);
        y
    }

    /// Undoes `y = x·W + b`: adds dW = xᵀ·dy and db = Σ_rows dy into `g`, and dx = dy·Wᵀ into
    /// `dx` when given.
    pub fn backward(
        &self,
        p: &[f32],
        x: &[f32],
        dy: &[f32],
        rows: usize,
        g: &mut [f32],
        dx: Option<&mut [f32]>,
    ) {
        if rows == 0 {
            return;
        }
        let dyn_ = Mat::new(dy, rows, self.out);
        mm(
            Mat::new(x, rows, self.inp).t(),
            dyn_,
            &mut g[self.w..self.w + self.inp * self.out],
            1.0,
        );
        if let Some(b) = self.b {
            let db = &mut g[b..b + self.out];
            for row in dy.chunks(self.out).take(rows) {
                for (d, v) in db.iter_mut().zip(row) {
                    *d += v;
                }
            }
        }
        if let Some(dx) = dx {
            mm(dyn_, self.weight(p).t(), dx, 1.0);
        }
    }
}

const LN_EPS: f32 = 1e-5;

/// Layer normalisation over each row of width `d`: `y = γ ⊙ (x − μ)/σ + β`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LayerNorm {
    pub gamma: usize,
    pub beta: usize,
    pub d: usize,
}

/// What [`LayerNorm::backward`] needs: the normalised rows and 1/σ per row.
#[derive(Clone, Debug, Default)]
pub struct LnCache {
    /// (rows, d) normalised input.
    xhat: Vec<f32>,
    /// (rows) 1/σ.
    rstd: Vec<f32>,
}

impl LayerNorm {
    /// Registers `name.g` (ones) and `name.b` (zeros).
    pub fn new(s: &mut Shapes, name: &str, d: usize) -> Self {
        let gamma = s.take(format!("{name}.g"), 1, d, Init::Ones);
        let beta = s.take(format!("{name}.b"), 1, d, Init::Zeros);
        LayerNorm { gamma, beta, d }
    }

    pub fn forward(&self, p: &[f32], x: &[f32], rows: usize) -> (Vec<f32>, LnCache) {
        let d = self.d;
        let (g, b) = (&p[self.gamma..self.gamma + d], &p[self.beta..self.beta + d]);
        let mut y = vec![0.0; rows * d];
        let mut c = LnCache {
            xhat: vec![0.0; rows * d],
            rstd: vec![0.0; rows],
        };
        for r in 0..rows {
            let row = &x[r * d..(r + 1) * d];
            let mean = row.iter().sum::<f32>() / d as f32;
            let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d as f32;
            let rstd = 1.0 / (var + LN_EPS).sqrt();
            c.rstd[r] = rstd;
            for j in 0..d {
                let xh = (row[j] - mean) * rstd;
                c.xhat[r * d + j] = xh;
                y[r * d + j] = g[j] * xh + b[j];
            }
        }
        (y, c)
    }

    /// The forward pass without a cache, for inference.
    pub fn apply(&self, p: &[f32], x: &mut [f32], rows: usize) {
        let d = self.d;
        let (g, b) = (&p[self.gamma..self.gamma + d], &p[self.beta..self.beta + d]);
        for row in x.chunks_mut(d).take(rows) {
            let mean = row.iter().sum::<f32>() / d as f32;
            let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d as f32;
            let rstd = 1.0 / (var + LN_EPS).sqrt();
            for j in 0..d {
                row[j] = g[j] * (row[j] - mean) * rstd + b[j];
            }
        }
    }

    /// Adds dγ, dβ into `g` and dx into `dx`.
    pub fn backward(
        &self,
        p: &[f32],
        c: &LnCache,
        dy: &[f32],
        rows: usize,
        g: &mut [f32],
        dx: &mut [f32],
    ) {
        let d = self.d;
        let gamma = &p[self.gamma..self.gamma + d];
        for r in 0..rows {
            let xh = &c.xhat[r * d..(r + 1) * d];
            let dyr = &dy[r * d..(r + 1) * d];
            let mut mean_dxh = 0.0;
            let mut mean_dxh_xh = 0.0;
            for j in 0..d {
                g[self.gamma + j] += dyr[j] * xh[j];
                g[self.beta + j] += dyr[j];
                let dxh = dyr[j] * gamma[j];
                mean_dxh += dxh;
                mean_dxh_xh += dxh * xh[j];
            }
            mean_dxh /= d as f32;
            mean_dxh_xh /= d as f32;
            for j in 0..d {
                let dxh = dyr[j] * gamma[j];
                dx[r * d + j] += c.rstd[r] * (dxh - mean_dxh - xh[j] * mean_dxh_xh);
            }
        }
    }
}

/// Single-head scaled dot-product attention: queries from `xq` (nq × d), keys and values from
/// `xkv` (nk × d); `out = softmax(Q·Kᵀ/√d)·V·Wo` with `Q = xq·Wq`, `K = xkv·Wk`, `V = xkv·Wv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attention {
    pub q: Dense,
    pub k: Dense,
    pub v: Dense,
    pub o: Dense,
    pub d: usize,
}

/// What [`Attention::backward`] needs.
#[derive(Clone, Debug, Default)]
pub struct AttnCache {
    /// (nq, d) queries, (nk, d) keys and values.
    q: Vec<f32>,
    k: Vec<f32>,
    v: Vec<f32>,
    /// (nq, nk) attention weights.
    a: Vec<f32>,
    /// (nq, d) attended values, before Wo.
    z: Vec<f32>,
}

impl Attention {
    /// Registers `name.q`, `name.k`, `name.v`, `name.o` (d × d, no bias).
    pub fn new(s: &mut Shapes, name: &str, d: usize) -> Self {
        let mut w = |x: &str| Dense::new(s, &format!("{name}.{x}"), None, d, d);
        let (q, k, v, o) = (w("q"), w("k"), w("v"), w("o"));
        Attention { q, k, v, o, d }
    }

    /// The attention weights `a (nq × nk) = softmax(q·kᵀ/√d)` of projected queries `q`
    /// (nq × d) and keys `k` (nk × d), row by row.
    pub fn weights(&self, q: &[f32], nq: usize, k: &[f32], nk: usize, a: &mut [f32]) {
        let d = self.d;
        let a = &mut a[..nq * nk];
        mm(Mat::new(q, nq, d), Mat::new(k, nk, d).t(), a, 0.0);
        let scale = 1.0 / (d as f32).sqrt();
        for s in a.iter_mut() {
            *s *= scale;
        }
        softmax_rows(a, nk);
    }

    /// The attention output (nq × d), without residual.
    pub fn forward(
        &self,
        p: &[f32],
        xq: &[f32],
        nq: usize,
        xkv: &[f32],
        nk: usize,
    ) -> (Vec<f32>, AttnCache) {
        let d = self.d;
        let c_q = self.q.forward(p, xq, nq);
        let c_k = self.k.forward(p, xkv, nk);
        let c_v = self.v.forward(p, xkv, nk);
        let mut a = vec![0.0; nq * nk];
        self.weights(&c_q, nq, &c_k, nk, &mut a);
        let mut z = vec![0.0; nq * d];
        mm(Mat::new(&a, nq, nk), Mat::new(&c_v, nk, d), &mut z, 0.0);
        let out = self.o.forward(p, &z, nq);
        (
            out,
            AttnCache {
                q: c_q,
                k: c_k,
                v: c_v,
                a,
                z,
            },
        )
    }

    /// Inference over many independent states at once: `xq` and `xkv` hold the rows of every
    /// state one after another, `segq[s]` and `segkv[s]` give state s's (first row, rows). The
    /// projections are one product over all rows; attention stays within each state.
    pub fn forward_segments(
        &self,
        p: &[f32],
        xq: &[f32],
        segq: &[(usize, usize)],
        xkv: &[f32],
        segkv: &[(usize, usize)],
    ) -> Vec<f32> {
        let d = self.d;
        let nq: usize = segq.iter().map(|s| s.1).sum();
        let nk: usize = segkv.iter().map(|s| s.1).sum();
        let q = self.q.forward(p, xq, nq);
        let k = self.k.forward(p, xkv, nk);
        let v = self.v.forward(p, xkv, nk);
        let mut z = vec![0.0; nq * d];
        let mut a = Vec::new();
        for (&(q0, qn), &(k0, kn)) in segq.iter().zip(segkv) {
            if qn == 0 || kn == 0 {
                continue;
            }
            a.clear();
            a.resize(qn * kn, 0.0);
            let (qs, ks) = (&q[q0 * d..(q0 + qn) * d], &k[k0 * d..(k0 + kn) * d]);
            self.weights(qs, qn, ks, kn, &mut a);
            mm(
                Mat::new(&a, qn, kn),
                Mat::new(&v[k0 * d..(k0 + kn) * d], kn, d),
                &mut z[q0 * d..(q0 + qn) * d],
                0.0,
            );
        }
        self.o.forward(p, &z, nq)
    }

    /// Adds the weights' gradients into `g`, dxq into `dxq` and dxkv into `dxkv` (pass the same
    /// kind of buffer twice for self-attention by calling with `dxkv = None` and adding to `dxq`).
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        p: &[f32],
        c: &AttnCache,
        xq: &[f32],
        nq: usize,
        xkv: &[f32],
        nk: usize,
        dout: &[f32],
        g: &mut [f32],
        dxq: &mut [f32],
        dxkv: Option<&mut [f32]>,
    ) {
        let d = self.d;
        if nq == 0 || nk == 0 {
            return;
        }
        // out = z·Wo
        let mut dz = vec![0.0; nq * d];
        self.o.backward(p, &c.z, dout, nq, g, Some(&mut dz));
        // z = a·v
        let mut da = vec![0.0; nq * nk];
        mm(
            Mat::new(&dz, nq, d),
            Mat::new(&c.v, nk, d).t(),
            &mut da,
            0.0,
        );
        let mut dv = vec![0.0; nk * d];
        mm(
            Mat::new(&c.a, nq, nk).t(),
            Mat::new(&dz, nq, d),
            &mut dv,
            0.0,
        );
        // a = softmax(s): ds = a ⊙ (da − Σ_j da·a), then s = q·kᵀ/√d
        let scale = 1.0 / (d as f32).sqrt();
        for r in 0..nq {
            let ar = &c.a[r * nk..(r + 1) * nk];
            let dar = &mut da[r * nk..(r + 1) * nk];
            let dot: f32 = ar.iter().zip(dar.iter()).map(|(x, y)| x * y).sum();
            for (x, y) in dar.iter_mut().zip(ar) {
                *x = y * (*x - dot) * scale;
            }
        }
        let ds = da;
        let mut dq = vec![0.0; nq * d];
        mm(Mat::new(&ds, nq, nk), Mat::new(&c.k, nk, d), &mut dq, 0.0);
        let mut dk = vec![0.0; nk * d];
        mm(
            Mat::new(&ds, nq, nk).t(),
            Mat::new(&c.q, nq, d),
            &mut dk,
            0.0,
        );
        self.q.backward(p, xq, &dq, nq, g, Some(dxq));
        match dxkv {
            Some(dkv) => {
                self.k.backward(p, xkv, &dk, nk, g, Some(&mut *dkv));
                self.v.backward(p, xkv, &dv, nk, g, Some(dkv));
            }
            None => {
                self.k.backward(p, xkv, &dk, nk, g, Some(&mut *dxq));
                self.v.backward(p, xkv, &dv, nk, g, Some(dxq));
            }
        }
    }
}

/// `y = relu(x·W1 + b1)·W2 + b2`, without residual.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeedForward {
    pub l1: Dense,
    pub l2: Dense,
}

impl FeedForward {
    pub fn new(s: &mut Shapes, name: &str, d: usize, hidden: usize) -> Self {
        FeedForward {
            l1: Dense::with_bias(s, &format!("{name}.1"), d, hidden),
            l2: Dense::with_bias(s, &format!("{name}.2"), hidden, d),
        }
    }

    /// Returns (y, the hidden activations after ReLU).
    pub fn forward(&self, p: &[f32], x: &[f32], rows: usize) -> (Vec<f32>, Vec<f32>) {
        let mut h = self.l1.forward(p, x, rows);
        relu(&mut h);
        (self.l2.forward(p, &h, rows), h)
    }

    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        p: &[f32],
        x: &[f32],
        h: &[f32],
        dy: &[f32],
        rows: usize,
        g: &mut [f32],
        dx: &mut [f32],
    ) {
        let mut dh = vec![0.0; rows * self.l1.out];
        self.l2.backward(p, h, dy, rows, g, Some(&mut dh));
        relu_backward(h, &mut dh);
        self.l1.backward(p, x, &dh, rows, g, Some(dx));
    }
}
