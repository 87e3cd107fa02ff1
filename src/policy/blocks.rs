//! The building blocks both backbones are made of, each a forward/backward pair over row-major
//! f32 matrices inside one flat parameter vector: matrix products ([`super::gemm`], sgemm's numbers),
//! [`Dense`] layers, [`LayerNorm`], single-head scaled dot-product [`Attention`], the
//! feed-forward block [`FeedForward`], the tensor registry [`Shapes`] (offsets, names for the
//! model file, initialisation) and [`Adam`].
//!
//! Conventions: a matrix of `rows × cols` is a slice of `rows * cols` values, row `r` at
//! `r * cols`. `x·W` is how every weight is applied, so a weight of `inp × out` maps rows of
//! width `inp` to rows of width `out`. Every `backward` *adds* into the parameter gradient `g`
//! and into the input gradient it is given, so gradients of paths that meet are summed by
//! calling each path's backward in turn.

use rand::{Rng, SeedableRng};

use super::gemm::Operand;
use rand_chacha::ChaCha8Rng;

/// A matrix operand of [`mm`]: `rows × cols` as stored, read transposed when `t`.
#[derive(Clone, Copy)]
pub struct Mat<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub t: bool,
}

impl<'a> Mat<'a> {
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Mat {
            data,
            rows,
            cols,
            t: false,
        }
    }

    /// The same matrix, read transposed.
    pub fn t(self) -> Self {
        Mat { t: !self.t, ..self }
    }

    /// (rows, cols) as read, and (row stride, column stride) into `data`.
    fn read(&self) -> (usize, usize, isize, isize) {
        if self.t {
            (self.cols, self.rows, 1, self.cols as isize)
        } else {
            (self.rows, self.cols, self.cols as isize, 1)
        }
    }
}

/// `c = a·b + beta·c`, with `c` row-major of (rows of `a`) × (cols of `b`), as read.
pub fn mm(a: Mat, b: Mat, c: &mut [f32], beta: f32) {
    let (m, k, rsa, csa) = a.read();
    let (k2, n, rsb, csb) = b.read();
    assert_eq!(k, k2, "inner dimensions");
    assert!(
        a.data.len() >= a.rows * a.cols && b.data.len() >= b.rows * b.cols && c.len() >= m * n,
        "matrix sizes"
    );
    // SAFETY: the asserts above guarantee every index the product touches lies inside the
    // slices, and `c` is borrowed mutably apart from `a` and `b`. Empty sides are the
    // kernel's to handle.
    unsafe {
        super::gemm::gemm(
            m,
            k,
            n,
            Operand::new(a.data, rsa, csa),
            Operand::new(b.data, rsb, csb),
            beta,
            c.as_mut_ptr(),
        );
    }
}

/// How a tensor is initialised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Init {
    /// Uniform in ±√(6 / (fan_in + fan_out)) (Glorot).
    Glorot,
    Zeros,
    Ones,
}

/// One tensor of the flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorSpec {
    pub name: String,
    pub offset: usize,
    pub rows: usize,
    pub cols: usize,
    pub init: Init,
}

/// Why a set of named tensors does not fit a network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TensorError {
    #[error("tensor `{0}` is missing")]
    Missing(String),
    #[error("tensor `{name}` has shape {got:?} ({values} values), expected [{rows}, {cols}]")]
    Shape {
        name: String,
        got: [usize; 2],
        values: usize,
        rows: usize,
        cols: usize,
    },
    #[error("tensor `{0}` holds a value that is not finite")]
    NotFinite(String),
}

/// Named tensors as the model file holds them: (name, [rows, cols], row-major values).
pub type NamedTensors = Vec<(String, [usize; 2], Vec<f32>)>;

/// The registry of a network's tensors: each block takes its tensors here, in order, and gets
/// their offsets into the flat parameter vector.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Shapes {
    pub tensors: Vec<TensorSpec>,
    pub total: usize,
}

impl Shapes {
    /// Takes a `rows × cols` tensor; returns its offset.
    pub fn take(&mut self, name: impl Into<String>, rows: usize, cols: usize, init: Init) -> usize {
        let offset = self.total;
        self.total += rows * cols;
        self.tensors.push(TensorSpec {
            name: name.into(),
            offset,
            rows,
            cols,
            init,
        });
        offset
    }

    /// The ranges of `params` that the tensors named `prefix…` occupy (e.g. `critic.`: the
    /// critic's own head, which a critic refit trains with every other tensor frozen).
    pub fn ranges(&self, prefix: &str) -> Vec<std::ops::Range<usize>> {
        self.tensors
            .iter()
            .filter(|t| t.name.starts_with(prefix))
            .map(|t| t.offset..t.offset + t.rows * t.cols)
            .collect()
    }

    /// Fresh parameters from `seed`.
    pub fn init(&self, seed: u64) -> Vec<f32> {
        let mut params = vec![0.0f32; self.total];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for t in &self.tensors {
            let slot = &mut params[t.offset..t.offset + t.rows * t.cols];
            match t.init {
                Init::Zeros => {}
                Init::Ones => slot.fill(1.0),
                Init::Glorot => {
                    let lim = (6.0 / (t.rows + t.cols) as f32).sqrt();
                    for p in slot {
                        *p = rng.gen_range(-lim..lim);
                    }
                }
            }
        }
        params
    }

    /// The tensors of `params`, named, for the model file.
    pub fn named(&self, params: &[f32]) -> NamedTensors {
        self.tensors
            .iter()
            .map(|t| {
                let n = t.rows * t.cols;
                (
                    t.name.clone(),
                    [t.rows, t.cols],
                    params[t.offset..t.offset + n].to_vec(),
                )
            })
            .collect()
    }

    /// Parameters from named tensors: every tensor present, with its shape, every value finite.
    pub fn from_named(
        &self,
        tensors: &[(String, [usize; 2], Vec<f32>)],
    ) -> Result<Vec<f32>, TensorError> {
        let mut params = vec![0.0f32; self.total];
        for t in &self.tensors {
            let (r, c) = (t.rows, t.cols);
            let found = tensors
                .iter()
                .find(|x| x.0 == t.name)
                .ok_or_else(|| TensorError::Missing(t.name.clone()))?;
            if found.1 != [r, c] || found.2.len() != r * c {
                return Err(TensorError::Shape {
                    name: t.name.clone(),
                    got: found.1,
                    values: found.2.len(),
                    rows: r,
                    cols: c,
                });
            }
            if found.2.iter().any(|v| !v.is_finite()) {
                return Err(TensorError::NotFinite(t.name.clone()));
            }
            params[t.offset..t.offset + r * c].copy_from_slice(&found.2);
        }
        Ok(params)
    }
}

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
        if !add {
            y.fill(0.0);
        }
        if let Some(b) = self.b {
            let bias = &p[b..b + self.out];
            for row in y.chunks_mut(self.out) {
                for (o, v) in row.iter_mut().zip(bias) {
                    *o += v;
                }
            }
        }
        mm(Mat::new(x, rows, self.inp), self.weight(p), y, 1.0);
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

/// Row-wise softmax of a `rows × cols` matrix, in place.
pub fn softmax_rows(m: &mut [f32], cols: usize) {
    if cols == 0 {
        return;
    }
    for row in m.chunks_mut(cols) {
        let mx = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        for s in row.iter_mut() {
            *s = (*s - mx).exp();
            sum += *s;
        }
        for s in row.iter_mut() {
            *s /= sum;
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

pub fn relu(x: &mut [f32]) {
    for v in x.iter_mut() {
        *v = v.max(0.0);
    }
}

/// Zeroes the gradient where the ReLU's output `y` was 0.
pub fn relu_backward(y: &[f32], dy: &mut [f32]) {
    for (d, v) in dy.iter_mut().zip(y) {
        if *v <= 0.0 {
            *d = 0.0;
        }
    }
}

/// Adds row block `src` into `dst` (same length).
pub fn add_into(dst: &mut [f32], src: &[f32]) {
    for (a, b) in dst.iter_mut().zip(src) {
        *a += b;
    }
}

/// Mean of the rows of a `rows × d` matrix (zeros for no rows).
pub fn mean_rows(x: &[f32], rows: usize, d: usize) -> Vec<f32> {
    let mut m = vec![0.0; d];
    for row in x.chunks(d).take(rows) {
        add_into(&mut m, row);
    }
    for v in m.iter_mut() {
        *v /= rows.max(1) as f32;
    }
    m
}

/// Softmax of logits (numerically stable).
pub fn softmax(logits: &[f32]) -> Vec<f32> {
    let mut v = logits.to_vec();
    softmax_rows(&mut v, logits.len());
    v
}

/// Adam's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 3e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Adam with bias correction.
#[derive(Clone, Debug)]
pub struct Adam {
    pub lr: f32,
    cfg: AdamConfig,
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
}

impl Adam {
    pub fn new(n: usize, cfg: AdamConfig) -> Self {
        Adam {
            lr: cfg.lr,
            cfg,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) {
        let AdamConfig {
            beta1, beta2, eps, ..
        } = self.cfg;
        self.t += 1;
        let c1 = 1.0 - beta1.powi(self.t);
        let c2 = 1.0 - beta2.powi(self.t);
        for i in 0..params.len() {
            self.m[i] = beta1 * self.m[i] + (1.0 - beta1) * grad[i];
            self.v[i] = beta2 * self.v[i] + (1.0 - beta2) * grad[i] * grad[i];
            params[i] -= self.lr * (self.m[i] / c1) / ((self.v[i] / c2).sqrt() + eps);
        }
    }
}

/// Scales `grad` so its L2 norm is at most `max_norm`; returns the norm before clipping.
pub fn clip_grad(grad: &mut [f32], max_norm: f32) -> f32 {
    let norm = grad
        .iter()
        .map(|g| (*g as f64) * (*g as f64))
        .sum::<f64>()
        .sqrt() as f32;
    if norm > max_norm && norm > 0.0 {
        let s = max_norm / norm;
        for g in grad.iter_mut() {
            *g *= s;
        }
    }
    norm
}

/// A finite-difference check of a backward pass, shared by both backbones' tests: `loss` is a
/// scalar function of the parameters and `grad` the analytic gradient at `params`. Returns, per
/// tensor of `shapes`, the relative error of the gradient as a vector,
/// ‖numeric − analytic‖ / max(‖numeric‖ + ‖analytic‖, 1): one entry at a time would drown the
/// small entries of a deep net in f32 rounding, while a wrong formula shows in the whole tensor.
/// Checks one size of a network's configuration (both backbones'; here, beside the blocks they
/// are built of, so that the networks need not import the model file's module): `Err("name`: what")` when out of range.
pub(crate) fn check_size(name: &str, v: usize, lo: usize, hi: usize) -> Result<(), String> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(format!("{name}`: {v} is out of range ({lo} to {hi})"))
    }
}

#[cfg(test)]
pub fn fd_errors(
    params: &mut [f32],
    grad: &[f32],
    shapes: &Shapes,
    loss: &dyn Fn(&[f32]) -> f64,
) -> Vec<(String, f64)> {
    let eps = 3e-3f32;
    shapes
        .tensors
        .iter()
        .map(|t| {
            let (mut diff, mut norm_n, mut norm_a) = (0.0f64, 0.0f64, 0.0f64);
            for i in t.offset..t.offset + t.rows * t.cols {
                let orig = params[i];
                params[i] = orig + eps;
                let up = loss(params);
                params[i] = orig - eps;
                let down = loss(params);
                params[i] = orig;
                let numeric = (up - down) / (2.0 * eps as f64);
                let analytic = grad[i] as f64;
                diff += (numeric - analytic).powi(2);
                norm_n += numeric * numeric;
                norm_a += analytic * analytic;
            }
            // Below a norm of 1 the error is taken as absolute: f32 rounding leaves about 1e-2
            // of noise in every tensor's finite differences, whatever its size.
            let denom = (norm_n.sqrt() + norm_a.sqrt()).max(1.0);
            (t.name.clone(), diff.sqrt() / denom)
        })
        .collect()
}

/// The worst entry of [`fd_errors`].
#[cfg(test)]
pub fn worst(errors: &[(String, f64)]) -> (String, f64) {
    errors
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .cloned()
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rand_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.gen_range(-1.0f32..1.0)).collect()
    }

    #[test]
    fn mm_matches_a_naive_product_in_every_transposition() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let a = rand_vec(&mut rng, 6); // 2 × 3
        let b = rand_vec(&mut rng, 12); // 3 × 4
        let mut c = vec![0.0; 8];
        mm(Mat::new(&a, 2, 3), Mat::new(&b, 3, 4), &mut c, 0.0);
        for i in 0..2 {
            for j in 0..4 {
                let want: f32 = (0..3).map(|k| a[i * 3 + k] * b[k * 4 + j]).sum();
                assert!((c[i * 4 + j] - want).abs() < 1e-5);
            }
        }
        // (aᵀ)ᵀ·b through a stored transpose.
        let mut at = vec![0.0; 6];
        for i in 0..2 {
            for k in 0..3 {
                at[k * 2 + i] = a[i * 3 + k];
            }
        }
        let mut c2 = vec![0.0; 8];
        mm(Mat::new(&at, 3, 2).t(), Mat::new(&b, 3, 4), &mut c2, 0.0);
        assert_eq!(c, c2);
    }

    /// Every block's backward against finite differences, on one composite loss.
    #[test]
    fn blocks_backward_match_finite_differences() {
        let d = 6;
        let mut s = Shapes::default();
        let dense = Dense::with_bias(&mut s, "dense", 4, d);
        let ln = LayerNorm::new(&mut s, "ln", d);
        let sa = Attention::new(&mut s, "self", d);
        let ca = Attention::new(&mut s, "cross", d);
        let ff = FeedForward::new(&mut s, "ff", d, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut params = s.init(2);
        for p in params.iter_mut() {
            *p += rng.gen_range(-0.1..0.1);
        }
        let (na, nb) = (3, 4);
        let xa = rand_vec(&mut rng, na * 4);
        let xb = rand_vec(&mut rng, nb * d);
        let w = rand_vec(&mut rng, na * d);
        // loss = Σ w ⊙ ff(ln(h + cross(h ← xb))) with h = dense(xa) + self(dense(xa))
        let forward = |p: &[f32]| {
            let e = dense.forward(p, &xa, na);
            let (s1, c1) = sa.forward(p, &e, na, &e, na);
            let mut h = e.clone();
            add_into(&mut h, &s1);
            let (s2, c2) = ca.forward(p, &h, na, &xb, nb);
            let mut h2 = h.clone();
            add_into(&mut h2, &s2);
            let (y, cl) = ln.forward(p, &h2, na);
            let (f, fh) = ff.forward(p, &y, na);
            (e, c1, h, c2, cl, y, f, fh)
        };
        let loss = |p: &[f32]| {
            let f = forward(p).6;
            f.iter()
                .zip(&w)
                .map(|(a, b)| (*a as f64) * (*b as f64))
                .sum::<f64>()
        };
        let (e, c1, h, c2, cl, y, _f, fh) = forward(&params);
        let mut g = vec![0.0; s.total];
        let mut dy = vec![0.0; na * d];
        ff.backward(&params, &y, &fh, &w, na, &mut g, &mut dy);
        let mut dh2 = vec![0.0; na * d];
        ln.backward(&params, &cl, &dy, na, &mut g, &mut dh2);
        let mut dh = dh2.clone();
        let mut dxb = vec![0.0; nb * d];
        ca.backward(
            &params,
            &c2,
            &h,
            na,
            &xb,
            nb,
            &dh2,
            &mut g,
            &mut dh,
            Some(&mut dxb),
        );
        let mut de = dh.clone();
        sa.backward(&params, &c1, &e, na, &e, na, &dh, &mut g, &mut de, None);
        dense.backward(&params, &xa, &de, na, &mut g, None);
        let errors = fd_errors(&mut params, &g, &s, &loss);
        let (name, err) = worst(&errors);
        assert!(
            err < 0.01,
            "worst relative error {err} in `{name}`: {errors:?}"
        );
    }

    #[test]
    fn named_tensors_round_trip_and_name_what_is_wrong() {
        let mut s = Shapes::default();
        Dense::with_bias(&mut s, "a", 2, 3);
        LayerNorm::new(&mut s, "n", 3);
        let p = s.init(1);
        assert_eq!(&p[s.tensors[2].offset..s.tensors[2].offset + 3], &[1.0; 3]);
        let named = s.named(&p);
        assert_eq!(s.from_named(&named).unwrap(), p);
        let mut bad = named.clone();
        bad[1].2[0] = f32::NAN;
        assert_eq!(
            s.from_named(&bad).unwrap_err(),
            TensorError::NotFinite("a.b".into())
        );
        assert_eq!(
            s.from_named(&named[1..]).unwrap_err(),
            TensorError::Missing("a.w".into())
        );
    }
}
