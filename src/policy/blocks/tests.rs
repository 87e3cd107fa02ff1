use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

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
