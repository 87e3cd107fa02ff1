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

mod adam;
#[cfg(test)]
mod fd;
mod layers;
mod shapes;
#[cfg(test)]
mod tests;

use super::expf;
use super::gemm::Operand;

pub use adam::{Adam, AdamConfig, clip_grad};
#[cfg(test)]
pub use fd::{fd_errors, worst};
pub use layers::{Attention, AttnCache, Dense, FeedForward, LayerNorm, LnCache};
pub(crate) use shapes::check_size;
pub use shapes::{Init, NamedTensors, Shapes, TensorError, TensorSpec};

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

/// Row-wise softmax of a `rows × cols` matrix, in place.
///
/// Each row's numbers are those of the plain loop (max, `e^(s − max)` by libm's bits, the sum
/// left to right, each value over it), computed faster: the max in eight lanes (a max is the
/// same in any order), `e^x` four at a time ([`expf`]), and the sums of eight rows side by side,
/// each still left to right. A sum alone is a chain of dependent adds, as long as the row,
/// and the rows of a cage's state are a hundred and more long.
pub fn softmax_rows(m: &mut [f32], cols: usize) {
    if cols == 0 {
        return;
    }
    const ROWS: usize = 8;
    for block in m.chunks_mut(cols * ROWS) {
        let rows = block.len() / cols;
        for row in block.chunks_mut(cols) {
            let mx = max_of(row);
            for s in row.iter_mut() {
                *s -= mx;
            }
            expf::exp_in_place(row);
        }
        let mut sums = [0.0f32; ROWS];
        if rows == ROWS {
            // A fixed count, so the eight sums stay in registers.
            for j in 0..cols {
                for (r, sum) in sums.iter_mut().enumerate() {
                    *sum += block[r * cols + j];
                }
            }
        } else {
            for (row, sum) in block.chunks(cols).zip(sums.iter_mut()) {
                *sum = row.iter().fold(0.0, |a, &s| a + s);
            }
        }
        for (row, &sum) in block.chunks_mut(cols).zip(&sums) {
            for s in row.iter_mut() {
                *s /= sum;
            }
        }
    }
}

/// The largest of `v` as `fold(−∞, f32::max)` gives it, in eight independent lanes: `max`
/// ignores NaN and is exact, so the order does not change the value (a −0 against a +0 may
/// come out either way, which no caller can tell apart after `s − max`).
fn max_of(v: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut acc = [f32::NEG_INFINITY; LANES];
    let mut chunks = v.chunks_exact(LANES);
    for c in &mut chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a = a.max(x);
        }
    }
    let tail = chunks
        .remainder()
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, f32::max);
    acc.iter().copied().fold(tail, f32::max)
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
    mean_rows_into(x, rows, &mut m);
    m
}

/// [`mean_rows`] into `m` (its length is the width `d`), which is overwritten.
pub fn mean_rows_into(x: &[f32], rows: usize, m: &mut [f32]) {
    let d = m.len();
    m.fill(0.0);
    for row in x.chunks(d).take(rows) {
        add_into(m, row);
    }
    for v in m.iter_mut() {
        *v /= rows.max(1) as f32;
    }
}

/// Softmax of logits (numerically stable).
pub fn softmax(logits: &[f32]) -> Vec<f32> {
    let mut v = logits.to_vec();
    softmax_rows(&mut v, logits.len());
    v
}
