//! Engine speed: all feasible candidates of one decision on a half-full JD cage (Realistic), and
//! one placement.

use criterion::{BatchSize, Criterion, black_box, criterion_group, criterion_main};
use packline::data::{GenOptions, Preset, generate};
use packline::packing::{Bin, PackConfig, Placement, Setting};
use packline::parcel::Parcel;

/// Packs a jd-like stream lowest-first (skipping parcels that fit nowhere) until the cage is
/// `target` full; returns the bin and the rest of the stream. Lowest-first ends its episodes near
/// 38% in the Realistic setting and 50% in the Virtual one, so those are the mid-episode cages.
fn half_full(cfg: &PackConfig, target: f64) -> (Bin, Vec<Parcel>) {
    let parcels = generate(
        Preset::JdLike,
        &GenOptions {
            n: 2000,
            seed: 11,
            ..Default::default()
        },
    )
    .unwrap();
    let mut bin = Bin::new(cfg.bin);
    let mut i = 0;
    while bin.utilization() < target && i < parcels.len() {
        let set = bin.candidates(&parcels[i], cfg);
        if let Some(p) = set.placements.first() {
            bin.place(&parcels[i], p);
        }
        i += 1;
    }
    (bin, parcels[i..].to_vec())
}

fn engine(c: &mut Criterion) {
    for (setting, target) in [(Setting::Realistic, 0.38), (Setting::Virtual, 0.5)] {
        let cfg = PackConfig {
            setting,
            ..PackConfig::default()
        };
        let (bin, rest) = half_full(&cfg, target);
        // Time decisions that have something to decide: upcoming parcels that still fit.
        let probe: Vec<&Parcel> = rest
            .iter()
            .filter(|p| !bin.candidates(p, &cfg).is_empty())
            .take(16)
            .collect();
        let mean: f64 = probe
            .iter()
            .map(|p| bin.candidates(p, &cfg).feasible as f64)
            .sum::<f64>()
            / probe.len() as f64;
        eprintln!(
            "{setting}: cage with {} boxes, utilization {:.3}, {} EMS; {} probe parcels, {mean:.1} feasible candidates each on average",
            bin.boxes().len(),
            bin.utilization(),
            bin.ems_count(),
            probe.len(),
        );
        c.bench_function(&format!("candidates/{setting}/half-full-cage"), |b| {
            let mut k = 0;
            b.iter(|| {
                k = (k + 1) % probe.len();
                black_box(bin.candidates(black_box(probe[k]), &cfg))
            })
        });
        // One placement each of the probe parcels (their first candidate), in turn.
        let moves: Vec<(Parcel, Placement)> = probe
            .iter()
            .map(|p| ((*p).clone(), bin.candidates(p, &cfg).placements[0]))
            .collect();
        c.bench_function(&format!("place/{setting}/half-full-cage"), |b| {
            let mut k = 0;
            b.iter_batched_ref(
                || {
                    k = (k + 1) % moves.len();
                    (bin.clone(), k)
                },
                |(bin, k)| black_box(bin.place(&moves[*k].0, &moves[*k].1)),
                BatchSize::SmallInput,
            )
        });
        c.bench_function(&format!("clone/{setting}/half-full-cage"), |b| {
            b.iter(|| black_box(bin.clone()))
        });
    }
}

criterion_group!(benches, engine);
criterion_main!(benches);
