//! `e^x` over a slice of f32, bit for bit what glibc's `expf` gives on an x86-64 with FMA, four
//! lanes at a time.
//!
//! Why it is written here: the attention's softmax takes one `expf` per pair of rows of a state,
//! about 27,000 per state on a cage's MPC decision, and called one by one through libm they were
//! an eighth of the decision's instructions (callgrind: `__expf_fma` 12.9% inclusive on
//! `eval --stream jd-dev.csv --limit 1 --window 60 --threads 1 --methods mpc`). libm has no
//! vector entry point that Rust reaches, and the `libm` crate is scalar and follows the build
//! without FMA, which rounds a few near-halfway results the other way. So this is the same
//! algorithm as glibc's and musl's `expf` (ARM's optimized-routines, Szabolcs Nagy, MIT
//! licence), written over four doubles per step:
//!
//! `x·32/ln 2 = k + r` with `k` an integer and `|r| ≤ 1/2`, then
//! `e^x = 2^(k/32) · 2^(r/32) ≈ s · (C0·r³ + C1·r² + C2·r + 1)`, with `s` built from a table of
//! `2^(i/32)` and the exponent bits of `k`. Every step is in double precision and the one
//! rounding to f32 is at the end. Every product that only feeds a sum is fused with it, as GCC
//! compiles glibc's C for a CPU with FMA (its `__expf_fma`, which glibc picks on such a CPU):
//! the polynomial's three multiply-adds, and `x·32/ln 2` into both the rounding of `k` and
//! `r = x·32/ln 2 − k`. With `r` unfused, 2 floats of the 2.2 billion came out one unit off
//! (e^32.564632 and e^−63.09946); fused, none.
//!
//! The table is `2^(i/32)` rounded to the nearest double, less `i·2^47` (so that adding
//! `k·2^47` puts `k`'s whole part into the exponent); it was computed with Python's `decimal`
//! at 60 digits, and the test `the_table_is_two_to_the_i_over_32` checks it against
//! [`f64::exp2`]. The polynomial is the published minimax one of that algorithm.
//!
//! Same numbers: `the_slice_gives_libms_bits` compares it with `f32::exp` (glibc) on a dense
//! sample of every float that reaches the main path, and `--ignored` runs it on all of them
//! (2.2 billion; run on the development machine, none differed). Because the numbers no longer
//! come from the machine's libm, a planner's decisions are the same on a machine whose libm
//! rounds otherwise. Without AVX2 and FMA the same steps run one value at a time
//! (`f64::mul_add` is a correctly rounded fused multiply-add on every target); the compiler
//! does not vectorise that loop by itself (the table read and the edge cases keep it scalar),
//! so the AVX2 one is written with intrinsics.

/// `2^(i/32)` as a double's bits, less `i << 47`.
const TABLE: [u64; 32] = [
    0x3ff0000000000000,
    0x3fefd9b0d3158574,
    0x3fefb5586cf9890f,
    0x3fef9301d0125b51,
    0x3fef72b83c7d517b,
    0x3fef54873168b9aa,
    0x3fef387a6e756238,
    0x3fef1e9df51fdee1,
    0x3fef06fe0a31b715,
    0x3feef1a7373aa9cb,
    0x3feedea64c123422,
    0x3feece086061892d,
    0x3feebfdad5362a27,
    0x3feeb42b569d4f82,
    0x3feeab07dd485429,
    0x3feea47eb03a5585,
    0x3feea09e667f3bcd,
    0x3fee9f75e8ec5f74,
    0x3feea11473eb0187,
    0x3feea589994cce13,
    0x3feeace5422aa0db,
    0x3feeb737b0cdc5e5,
    0x3feec49182a3f090,
    0x3feed503b23e255d,
    0x3feee89f995ad3ad,
    0x3feeff76f2fb5e47,
    0x3fef199bdd85529c,
    0x3fef3720dcef9069,
    0x3fef5818dcfba487,
    0x3fef7c97337b9b5f,
    0x3fefa4afa2a490da,
    0x3fefd0765b6e4540,
];
/// 32 / ln 2.
const INV_LN2_N: f64 = f64::from_bits(0x40471547652b82fe);
/// The polynomial of `2^(r/32)`, scaled for `r` in units of 1/32: C0 = 0x1.c6af84b912394p-5 / 32³,
/// C1 = 0x1.ebfce50fac4f3p-3 / 32², C2 = 0x1.62e42ff0c52d6p-1 / 32.
const C0: f64 = f64::from_bits(0x3ebc6af84b912394);
const C1: f64 = f64::from_bits(0x3f2ebfce50fac4f3);
const C2: f64 = f64::from_bits(0x3f962e42ff0c52d6);
/// 1.5·2^52: adding it rounds a double of magnitude under 2^51 to an integer, ties to even.
const SHIFT: f64 = f64::from_bits(0x4338000000000000);
/// Above this `e^x` overflows f32 (0x1.62e42ep6 ≈ 88.72).
const HIGH: f32 = f32::from_bits(0x42b17217);
/// Below this `e^x` rounds to 0 (−0x1.9fe368p6 ≈ −103.97).
const LOW: f32 = f32::from_bits(0xc2cff1b4);

/// The main path, for `x` in `[LOW, HIGH]`.
#[inline(always)]
fn main_path(x: f32) -> f32 {
    let xd = x as f64;
    // z = x·32/ln 2 is used only in sums, so GCC fuses its product into both.
    let kd = INV_LN2_N.mul_add(xd, SHIFT);
    let ki = kd.to_bits();
    let r = INV_LN2_N.mul_add(xd, -(kd - SHIFT));
    let s = f64::from_bits(TABLE[(ki % 32) as usize].wrapping_add(ki << 47));
    let p = C0.mul_add(r, C1);
    let y = C2.mul_add(r, 1.0);
    let y = p.mul_add(r * r, y);
    (y * s) as f32
}

/// `e^x` of one value, as `f32::exp` gives it on glibc with FMA: the main path, and libm's
/// answers outside it: 0 below [`LOW`] (and at −∞), +∞ above [`HIGH`], NaN for NaN.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let y = main_path(x.clamp(LOW, HIGH));
    if x > HIGH {
        f32::INFINITY
    } else if x < LOW {
        0.0
    } else if x.is_nan() {
        x + x
    } else {
        y
    }
}

/// Replaces every value of `v` by its `e^x`.
pub fn exp_in_place(v: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has both features.
            unsafe { exp_avx2(v) };
            return;
        }
    }
    for x in v.iter_mut() {
        *x = exp(*x);
    }
}

/// Four values a step: the steps of [`main_path`] on four doubles, the table read by four loads.
/// A step with a value outside `[LOW, HIGH]` (or NaN) goes through [`exp`] instead.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_avx2(v: &mut [f32]) {
    use std::arch::x86_64::*;
    let inv = _mm256_set1_pd(INV_LN2_N);
    let shift = _mm256_set1_pd(SHIFT);
    let (c0, c1, c2) = (_mm256_set1_pd(C0), _mm256_set1_pd(C1), _mm256_set1_pd(C2));
    let one = _mm256_set1_pd(1.0);
    let low = _mm_set1_ps(LOW);
    let high = _mm_set1_ps(HIGH);
    let mask = _mm256_set1_epi64x(31);
    let mut steps = v.chunks_exact_mut(4);
    for c in &mut steps {
        // SAFETY: `c` holds 4 floats; the table's indices are under 32, its length.
        unsafe {
            let x = _mm_loadu_ps(c.as_ptr());
            let inside = _mm_and_ps(
                _mm_cmp_ps::<_CMP_GE_OQ>(x, low),
                _mm_cmp_ps::<_CMP_LE_OQ>(x, high),
            );
            if _mm_movemask_ps(inside) != 0b1111 {
                for e in c.iter_mut() {
                    *e = exp(*e);
                }
                continue;
            }
            let xd = _mm256_cvtps_pd(x);
            let kd = _mm256_fmadd_pd(inv, xd, shift);
            let ki = _mm256_castpd_si256(kd);
            // fmsub(a, b, c) = a·b − c rounded once: main_path's mul_add(a, b, −c).
            let r = _mm256_fmsub_pd(inv, xd, _mm256_sub_pd(kd, shift));
            // Four loads, not a gather: AMD's Zen cores take longer over `vpgatherqq`.
            let mut at = [0u64; 4];
            _mm256_storeu_si256(at.as_mut_ptr() as *mut __m256i, _mm256_and_si256(ki, mask));
            let t = _mm256_set_epi64x(
                TABLE[at[3] as usize] as i64,
                TABLE[at[2] as usize] as i64,
                TABLE[at[1] as usize] as i64,
                TABLE[at[0] as usize] as i64,
            );
            let s = _mm256_castsi256_pd(_mm256_add_epi64(t, _mm256_slli_epi64::<47>(ki)));
            let p = _mm256_fmadd_pd(c0, r, c1);
            let y = _mm256_fmadd_pd(c2, r, one);
            let y = _mm256_fmadd_pd(p, _mm256_mul_pd(r, r), y);
            _mm_storeu_ps(c.as_mut_ptr(), _mm256_cvtpd_ps(_mm256_mul_pd(y, s)));
        }
    }
    for e in steps.into_remainder() {
        *e = exp(*e);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_two_to_the_i_over_32() {
        for (i, &t) in TABLE.iter().enumerate() {
            let bits = t.wrapping_add((i as u64) << 47);
            let exact = (i as f64 / 32.0).exp2();
            assert_eq!(f64::from_bits(bits), exact, "entry {i}");
        }
    }

    #[test]
    fn the_edges_are_libms() {
        let cases = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            HIGH,
            f32::from_bits(HIGH.to_bits() + 1),
            LOW,
            f32::from_bits(LOW.to_bits() + 1),
            -88.0,
            -100.0,
            -103.9,
            -200.0,
            f32::NEG_INFINITY,
            f32::INFINITY,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
        ];
        for x in cases {
            assert_eq!(exp(x).to_bits(), x.exp().to_bits(), "e^{x}");
        }
        assert!(exp(f32::NAN).is_nan());
        let mut v = cases.to_vec();
        exp_in_place(&mut v);
        for (x, y) in cases.iter().zip(&v) {
            assert_eq!(y.to_bits(), x.exp().to_bits(), "e^{x} in a slice");
        }
    }

    /// Every `stride`-th float in the main path, through the slice kernel, against `f32::exp`.
    /// Where libm is not glibc's FMA build (another libc, a CPU without FMA) its results may
    /// differ in the last bit near a halfway case, so there it checks one unit in the last place.
    fn against_libm(stride: u32) -> usize {
        let exact = cfg!(all(
            target_os = "linux",
            target_env = "gnu",
            target_arch = "x86_64"
        )) && {
            #[cfg(target_arch = "x86_64")]
            {
                std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                false
            }
        };
        let ranges = [(0u32, HIGH.to_bits()), (0x8000_0000u32, LOW.to_bits())];
        let mut checked = 0;
        let mut buf = Vec::with_capacity(4096);
        for (a, b) in ranges {
            let mut bits = a;
            while bits <= b {
                buf.clear();
                while buf.len() < 4096 && bits <= b {
                    buf.push(f32::from_bits(bits));
                    bits = bits.saturating_add(stride);
                }
                let mut y = buf.clone();
                exp_in_place(&mut y);
                for (x, y) in buf.iter().zip(&y) {
                    let want = x.exp();
                    if exact {
                        assert_eq!(y.to_bits(), want.to_bits(), "e^{x:e}");
                    } else {
                        assert!(y.to_bits().abs_diff(want.to_bits()) <= 1, "e^{x:e}");
                    }
                }
                checked += buf.len();
            }
        }
        checked
    }

    #[test]
    fn the_slice_gives_libms_bits() {
        // A prime stride reaches every exponent and scatters the low mantissa bits.
        assert!(against_libm(9_973) > 200_000);
    }

    #[test]
    #[ignore = "2.2 billion values: run with --release -- --ignored"]
    fn every_float_gives_libms_bits() {
        assert!(against_libm(1) > 2_000_000_000);
    }
}
