//! `C = op(A)·op(B) + β·C` for the small products both networks are made of, bit for bit the
//! numbers matrixmultiply's `sgemm` gives, without its packing.
//!
//! Why it is written here: a planner's network pass is a few dozen products whose sides are
//! 4–200 rows by 32–64 columns. matrixmultiply copies both operands into its panel layout on
//! every call and finishes every partial 8 × 8 tile through a side buffer; on the cage's MPC
//! decision that packing and the tile edges cost about a fifth of the network's time
//! (`perf`: `pack_avx2` 8% beside the kernel's 28%). Our operands are row-major already and
//! their right-hand sides fit the L1 cache, so this kernel reads them in place: 6 rows by 16
//! columns of `C` in registers, each a fused multiply-add chain over `k`, the last columns of a
//! row through masked loads and stores. A transposed operand is copied row-major first.
//!
//! Same numbers: matrixmultiply's AVX2 + FMA kernel (the one it picks on any x86-64 with both)
//! computes each `c_ij` as a fused multiply-add chain over `k` in order from 0, in blocks of
//! 256 (`S_KC`), and ends each block with `c ← β·c + ab` (β = 1 after the first block). This
//! kernel does the same operations in the same order, so every product, and with it every
//! model's numbers and every planner's decisions, is unchanged (the test
//! `the_kernel_gives_sgemms_bits`). On a CPU without AVX2 and FMA, matrixmultiply itself runs.

/// The depth of one block of the `k` sum, as matrixmultiply's `S_KC`.
const KC: usize = 256;

/// Rows of `C` per tile: 6 rows by 2 vectors is 12 accumulators, independent chains enough to
/// cover the FMA's latency (4 rows measured the same on the development machine, whose core is
/// the limit; 6 leaves room on one with more FMA throughput).
const ROWS: usize = 6;

/// A matrix operand read in place: element `(r, c)` at `ptr[r·rs + c·cs]`.
#[derive(Clone, Copy)]
pub struct Operand {
    pub ptr: *const f32,
    pub rs: isize,
    pub cs: isize,
}

impl Operand {
    /// `data` read with row stride `rs` and column stride `cs`.
    pub fn new(data: &[f32], rs: isize, cs: isize) -> Self {
        Operand {
            ptr: data.as_ptr(),
            rs,
            cs,
        }
    }
}

/// `c = a·b + beta·c`, `a` of `m × k`, `b` of `k × n`, `c` of `m × n` row-major.
///
/// # Safety
/// Every element of `a` (`i < m`, `l < k`) and of `b` (`l < k`, `j < n`), and `c[..m·n]`, must
/// lie inside the allocations the pointers point into, and `c` must not overlap `a` or `b`.
pub unsafe fn gemm(m: usize, k: usize, n: usize, a: Operand, b: Operand, beta: f32, c: *mut f32) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has both features; the caller's promises cover the reads.
            unsafe { fma::gemm(m, k, n, a, b, beta, c) };
            return;
        }
    }
    // SAFETY: the caller's promises are sgemm's.
    unsafe {
        matrixmultiply::sgemm(
            m, k, n, 1.0, a.ptr, a.rs, a.cs, b.ptr, b.rs, b.cs, beta, c, n as isize, 1,
        )
    };
}

#[cfg(target_arch = "x86_64")]
mod fma {
    use super::{KC, Operand, ROWS};
    use std::arch::x86_64::*;
    use std::cell::RefCell;

    thread_local! {
        /// Row-major copies of transposed operands, kept between calls.
        static SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
    }

    /// Copies the `rows × cols` operand `x` row-major into `into`, walking the source in its
    /// own order (a transposed operand column by column).
    unsafe fn copy(x: Operand, rows: usize, cols: usize, into: &mut Vec<f32>) {
        let (p, rs, cs) = (x.ptr, x.rs, x.cs);
        into.clear();
        into.resize(rows * cols, 0.0);
        let out = into.as_mut_ptr();
        let (outer, inner, so, si, wo, wi) = if rs.unsigned_abs() < cs.unsigned_abs() {
            (cols, rows, cs, rs, 1, cols)
        } else {
            (rows, cols, rs, cs, cols, 1)
        };
        for o in 0..outer {
            for i in 0..inner {
                // SAFETY: inside the operand by the caller's promise, and inside `into`.
                unsafe { *out.add(o * wo + i * wi) = *p.offset(o as isize * so + i as isize * si) };
            }
        }
    }

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        a: Operand,
        b: Operand,
        beta: f32,
        c: *mut f32,
    ) {
        if m == 0 || n == 0 {
            return;
        }
        if k == 0 {
            // C ← β·C, as sgemm does.
            for i in 0..m * n {
                // SAFETY: `c` holds m·n values.
                unsafe { *c.add(i) = if beta == 0.0 { 0.0 } else { *c.add(i) * beta } };
            }
            return;
        }
        SCRATCH.with(|s| {
            let (sa, sb) = &mut *s.borrow_mut();
            let a = if a.cs == 1 && a.rs == k as isize {
                a.ptr
            } else {
                // SAFETY: the caller's promise covers the operand.
                unsafe { copy(a, m, k, sa) };
                sa.as_ptr()
            };
            let b = if b.cs == 1 && b.rs == n as isize {
                b.ptr
            } else {
                // SAFETY: as above.
                unsafe { copy(b, k, n, sb) };
                sb.as_ptr()
            };
            let mut l0 = 0;
            while l0 < k {
                let kc = KC.min(k - l0);
                let beta = if l0 == 0 { beta } else { 1.0 };
                // SAFETY: rows of `a` from column l0 and rows l0.. of `b` lie inside them.
                unsafe { block(m, kc, n, a.add(l0), k, b.add(l0 * n), n, beta, c) };
                l0 += kc;
            }
        });
    }

    /// One `k` block over all of `C`: tiles of [`ROWS`] rows (fewer at the bottom) by 16
    /// columns (8, and a masked rest, at the right).
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn block(
        m: usize,
        kc: usize,
        n: usize,
        a: *const f32,
        lda: usize,
        b: *const f32,
        ldb: usize,
        beta: f32,
        c: *mut f32,
    ) {
        let mut i = 0;
        while i < m {
            let rows = (m - i).min(ROWS);
            // SAFETY: row i of `a` and of `c` exist.
            let (ai, ci) = unsafe { (a.add(i * lda), c.add(i * n)) };
            let mut j = 0;
            while j < n {
                let cols = (n - j).min(16);
                // SAFETY: columns j..j+cols of `b` and `c` exist.
                let (bj, cij) = unsafe { (b.add(j), ci.add(j)) };
                unsafe {
                    match (rows, cols > 8) {
                        (6, true) => tile::<6, 2>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (5, true) => tile::<5, 2>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (4, true) => tile::<4, 2>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (3, true) => tile::<3, 2>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (2, true) => tile::<2, 2>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (1, true) => tile::<1, 2>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (6, false) => tile::<6, 1>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (5, false) => tile::<5, 1>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (4, false) => tile::<4, 1>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (3, false) => tile::<3, 1>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        (2, false) => tile::<2, 1>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                        _ => tile::<1, 1>(kc, ai, lda, bj, ldb, cij, n, beta, cols),
                    }
                }
                j += cols;
            }
            i += rows;
        }
    }

    /// Lanes `0..left` of a vector of 8 on (`left` ≥ 8: all).
    #[target_feature(enable = "avx2,fma")]
    fn mask(left: usize) -> __m256i {
        let l = left.min(8) as i32;
        let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        _mm256_cmpgt_epi32(_mm256_set1_epi32(l), lanes)
    }

    /// An `R × (8·V)` tile of `C` (its last vector cut to `cols`): `acc = Σ_l a_il·b_lj` as a
    /// fused chain in `l` order from 0, then `c ← β·c + acc` (β = 0: `c ← acc`, `c` unread).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tile<const R: usize, const V: usize>(
        kc: usize,
        a: *const f32,
        lda: usize,
        b: *const f32,
        ldb: usize,
        c: *mut f32,
        ldc: usize,
        beta: f32,
        cols: usize,
    ) {
        let masks: [__m256i; V] = std::array::from_fn(|v| mask(cols - 8 * v));
        let full = cols == 8 * V;
        let mut acc = [[_mm256_setzero_ps(); V]; R];
        for l in 0..kc {
            // SAFETY: row l of the block's `b`, its columns up to `cols` (masked past them).
            let bl = unsafe { b.add(l * ldb) };
            let bv: [__m256; V] = std::array::from_fn(|v| unsafe {
                if full {
                    _mm256_loadu_ps(bl.add(8 * v))
                } else {
                    _mm256_maskload_ps(bl.add(8 * v), masks[v])
                }
            });
            for (r, row) in acc.iter_mut().enumerate() {
                // SAFETY: a_rl lies inside `a`.
                let av = _mm256_set1_ps(unsafe { *a.add(r * lda + l) });
                for v in 0..V {
                    row[v] = _mm256_fmadd_ps(av, bv[v], row[v]);
                }
            }
        }
        let betav = _mm256_set1_ps(beta);
        for (r, row) in acc.iter().enumerate() {
            for v in 0..V {
                // SAFETY: row r of the tile, columns up to `cols` (masked past them).
                unsafe {
                    let p = c.add(r * ldc + 8 * v);
                    let out = if beta == 0.0 {
                        row[v]
                    } else {
                        let old = if full {
                            _mm256_loadu_ps(p)
                        } else {
                            _mm256_maskload_ps(p, masks[v])
                        };
                        _mm256_add_ps(_mm256_mul_ps(old, betav), row[v])
                    };
                    if full {
                        _mm256_storeu_ps(p, out);
                    } else {
                        _mm256_maskstore_ps(p, masks[v], out);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Every shape class the networks use (tails of rows and columns, k past one block,
    /// transposed operands, β of 0, 1 and neither) gives sgemm's bits. (On a CPU without AVX2
    /// and FMA both sides are sgemm.)
    #[test]
    fn the_kernel_gives_sgemms_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let sizes = [1usize, 3, 4, 7, 8, 9, 16, 17, 32, 45, 64, 70];
        for trial in 0..400 {
            let m = sizes[rng.gen_range(0..sizes.len())];
            let n = sizes[rng.gen_range(0..sizes.len())];
            let k = if trial % 10 == 0 {
                rng.gen_range(250..600)
            } else {
                sizes[rng.gen_range(0..sizes.len())]
            };
            let (ta, tb) = (rng.gen_bool(0.3), rng.gen_bool(0.3));
            let beta = [0.0f32, 1.0, 0.5][rng.gen_range(0..3)];
            let a: Vec<f32> = (0..m * k).map(|_| rng.gen_range(-2.0..2.0)).collect();
            let b: Vec<f32> = (0..k * n).map(|_| rng.gen_range(-2.0..2.0)).collect();
            let c0: Vec<f32> = (0..m * n).map(|_| rng.gen_range(-2.0..2.0)).collect();
            let (rsa, csa) = if ta { (1, m as isize) } else { (k as isize, 1) };
            let (rsb, csb) = if tb { (1, k as isize) } else { (n as isize, 1) };
            let (mut ours, mut theirs) = (c0.clone(), c0);
            unsafe {
                let op = |x: &[f32], rs, cs| Operand {
                    ptr: x.as_ptr(),
                    rs,
                    cs,
                };
                gemm(
                    m,
                    k,
                    n,
                    op(&a, rsa, csa),
                    op(&b, rsb, csb),
                    beta,
                    ours.as_mut_ptr(),
                );
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    rsa,
                    csa,
                    b.as_ptr(),
                    rsb,
                    csb,
                    beta,
                    theirs.as_mut_ptr(),
                    n as isize,
                    1,
                );
            }
            for (x, y) in ours.iter().zip(&theirs) {
                // The same value; a zero's sign may differ (sgemm's full tiles add +0 to it).
                assert!(
                    x.to_bits() == y.to_bits() || (*x == 0.0 && *y == 0.0),
                    "m {m} k {k} n {n} ta {ta} tb {tb} beta {beta}: {x} against {y}"
                );
            }
        }
    }
}
