//! The networks' matrix products, packline's kernel (`policy::gemm`) against matrixmultiply's
//! `sgemm`, which it reproduces bit for bit, at the shapes a planner's network pass runs: the
//! dense layers over a batch's rows (84 rows, 32 → 32, 32 → 64, 64 → 32) and one state's
//! attention (36 rows: `q·kᵀ` and `a·v`). Both sides are timed in the same run, so their ratio
//! holds on a machine whose speed drifts.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use packline::policy::gemm::{Operand, gemm};

fn products(c: &mut Criterion) {
    // (label, m, k, n, b read transposed)
    let shapes = [
        ("dense-84x32x32", 84, 32, 32, false),
        ("dense-84x32x64", 84, 32, 64, false),
        ("dense-84x64x32", 84, 64, 32, false),
        ("attn-qkT-36", 36, 32, 36, true),
        ("attn-av-36", 36, 36, 32, false),
    ];
    for (label, m, k, n, bt) in shapes {
        let a: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1 - 0.3).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.2 - 0.4).collect();
        let mut out = vec![0.0f32; m * n];
        let (rsb, csb) = if bt { (1, k as isize) } else { (n as isize, 1) };
        let (pa, pb) = (Operand::new(&a, k as isize, 1), Operand::new(&b, rsb, csb));
        c.bench_function(&format!("packline/{label}"), |bench| {
            bench.iter(|| {
                // SAFETY: a is m × k, b is k × n as read, out is m × n.
                unsafe { gemm(m, k, n, pa, pb, 0.0, out.as_mut_ptr()) };
                black_box(&mut out);
            })
        });
        c.bench_function(&format!("sgemm/{label}"), |bench| {
            bench.iter(|| {
                // SAFETY: as above.
                unsafe {
                    matrixmultiply::sgemm(
                        m,
                        k,
                        n,
                        1.0,
                        a.as_ptr(),
                        k as isize,
                        1,
                        b.as_ptr(),
                        rsb,
                        csb,
                        0.0,
                        out.as_mut_ptr(),
                        n as isize,
                        1,
                    )
                };
                black_box(&mut out);
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = products
}
criterion_main!(benches);
