//! Decision time of the learned policies (PCT-style and GOPT) and of MPC-3D-BP over each
//! (n = 100 trials, N = 4), mid-episode, on the PCT benchmark bin and on the JD cage. Run with
//! `RAYON_NUM_THREADS=1` for one core's numbers. `mpc-reused` is the decision a line makes most:
//! the one after a decision for the parcel before, with that decision's subtree kept.
//! `mpc-default-N4` is what `packline run --planner mpc` does: on the cage it runs the
//! compiled-in model set's trials and plan end (`models/default-set.json`), its plan ends valued
//! by the mean of the set's search critics (`models/search-critic*.json`), as the CLI does with
//! the compiled-in model; `mpc-one-critic-N4` by the first of them alone, and
//! `mpc-own-critic-N4` by the prior's own critic (`--own-critic`). On the 10³ bin the CLI's model
//! is the user's, so the default there is the library's trials and plan end, and the prior's own
//! critic. `jd-cage-realistic` is the cage in the Realistic setting (the gripper's envelope and
//! safety offset, as `eval --setting realistic`), with the policy and the default alone.

use std::sync::Arc;

use criterion::{BatchSize, Criterion, black_box, criterion_group, criterion_main};
use packline::data::{GenOptions, Preset, generate};
use packline::packing::{Bin, BinSpec, PackConfig, Setting};
use packline::parcel::Parcel;
use packline::planner::{
    Budget, LeafValue, MctsPlanner, PlanEnd, PlanEndOptions, Planner, PolicyPlanner, SearchOptions,
};
use packline::policy::Model;

/// A bin packed by the policy up to `stop` parcels, and the stream.
fn mid_episode(
    model: &Arc<Model>,
    cfg: &PackConfig,
    preset: Preset,
    stop: usize,
) -> (Bin, Vec<Parcel>, usize) {
    let stream = generate(
        preset,
        &GenOptions {
            n: 400,
            seed: 21,
            ..Default::default()
        },
    )
    .unwrap();
    let mut p = PolicyPlanner::new("policy", model.clone(), *cfg);
    let mut bin = Bin::new(cfg.bin);
    let mut t = 0;
    while t < stop {
        let d = p.decide(&bin, &stream[t..t + 4], &Budget::default());
        match d.placement {
            Some(pl) => bin.place(&stream[t], &pl),
            None => break,
        };
        t += 1;
    }
    (bin, stream, t)
}

/// One bench state's bin, models and which planners it times.
struct Case {
    label: &'static str,
    model: &'static str,
    gopt: &'static str,
    cfg: PackConfig,
    preset: Preset,
    stop: usize,
    /// The CLI runs the compiled-in model set here (`models/default-set.json`): its critics,
    /// trials and plan end are the default's.
    compiled_set: bool,
    /// Every planner and the reused/fresh pair; else `policy` and the default alone.
    all: bool,
}

fn planners(c: &mut Criterion) {
    let cage = |setting| PackConfig {
        setting,
        ..PackConfig::default()
    };
    let cases = [
        Case {
            label: "pct-10x10x10",
            model: "models/pct-discrete.json",
            gopt: "models/gopt-pct-discrete.json",
            cfg: PackConfig::for_bin(BinSpec {
                l: 10,
                w: 10,
                h: 10,
            }),
            preset: Preset::PctDiscrete,
            stop: 12,
            compiled_set: false,
            all: true,
        },
        Case {
            label: "jd-cage",
            model: "models/default.json",
            gopt: "models/gopt-default.json",
            cfg: cage(Setting::Virtual),
            preset: Preset::JdLike,
            stop: 25,
            compiled_set: true,
            all: true,
        },
        Case {
            label: "jd-cage-realistic",
            model: "models/default.json",
            gopt: "models/gopt-default.json",
            cfg: cage(Setting::Realistic),
            preset: Preset::JdLike,
            stop: 25,
            compiled_set: true,
            all: false,
        },
    ];
    for Case {
        label,
        model: path,
        gopt: gopt_path,
        cfg,
        preset,
        stop,
        compiled_set,
        all,
    } in cases
    {
        let model = Arc::new(Model::load(std::path::Path::new(path)).expect("shipped model"));
        let gopt = Arc::new(Model::load(std::path::Path::new(gopt_path)).expect("shipped model"));
        let (bin, stream, t) = mid_episode(&model, &cfg, preset, stop);
        let queue = &stream[t..t + 4];
        eprintln!(
            "{label}: {} boxes, utilization {:.3}, {} candidates",
            bin.boxes().len(),
            bin.utilization(),
            bin.candidates(&queue[0], &cfg).len()
        );
        let mut policy = PolicyPlanner::new("policy", model.clone(), cfg);
        c.bench_function(&format!("policy/{label}"), |b| {
            b.iter(|| black_box(policy.decide(&bin, queue, &Budget::default())))
        });
        let budget = Budget {
            trials: Some(100),
            time: None,
            cap: None,
        };
        let mut gopt_policy = PolicyPlanner::new("gopt", gopt.clone(), cfg);
        if all {
            c.bench_function(&format!("gopt/{label}"), |b| {
                b.iter(|| black_box(gopt_policy.decide(&bin, queue, &Budget::default())))
            });
        }
        // The default (`--plan-end run`'s gated forecast of four, 50 trials), the paper's value
        // at its 100 trials, the critic at the leaf (`--leaf critic`), the forecast wherever
        // the stream (`--plan-end forecast`), and MPC over GOPT's prior and critic.
        let d = SearchOptions::default();
        // On the cage the CLI's default is the compiled-in set's: its critics, trials and plan end.
        let (search_critics, d_trials, d_end): (Vec<Arc<Model>>, u32, PlanEndOptions) =
            if compiled_set {
                let set = Model::default_set().expect("the compiled-in model set");
                let end = match &set.plan_end {
                    Some(fields) => d.end.with_fields(fields).expect("its plan end"),
                    None => d.end,
                };
                let critics = set.critics.into_iter().map(|(_, c)| Arc::new(c)).collect();
                (critics, set.trials.unwrap_or(d.default_trials), end)
            } else {
                (Vec::new(), d.default_trials, d.end)
            };
        let end_of = |plan_end| PlanEndOptions {
            plan_end,
            ..Default::default()
        };
        for (name, leaf, end, trials, m) in [
            ("mpc-default-N4", d.leaf, d_end, d_trials, &model),
            ("mpc-one-critic-N4", d.leaf, d_end, d_trials, &model),
            ("mpc-own-critic-N4", d.leaf, d_end, d_trials, &model),
            (
                "mpc-n100-N4",
                LeafValue::Rollout,
                end_of(PlanEnd::Paper),
                100,
                &model,
            ),
            (
                "mpc-critic-n100-N4",
                LeafValue::Critic,
                end_of(PlanEnd::Paper),
                100,
                &model,
            ),
            (
                "mpc-forecast4-n100-N4",
                LeafValue::Rollout,
                end_of(PlanEnd::Forecast),
                100,
                &model,
            ),
            (
                "mpc-gopt-n100-N4",
                LeafValue::Rollout,
                end_of(PlanEnd::Paper),
                100,
                &gopt,
            ),
        ] {
            if !all && name != "mpc-default-N4" {
                continue;
            }
            let budget = Budget {
                trials: Some(trials),
                ..budget
            };
            let mut mpc = MctsPlanner::new(
                "mpc",
                m.clone(),
                cfg,
                SearchOptions {
                    reuse: false,
                    leaf,
                    end,
                    ..Default::default()
                },
            );
            match name {
                "mpc-default-N4" => mpc = mpc.with_critics(search_critics.clone()),
                "mpc-one-critic-N4" | "mpc-own-critic-N4" if search_critics.is_empty() => continue,
                "mpc-one-critic-N4" => mpc = mpc.with_critics(search_critics[..1].to_vec()),
                _ => {}
            }
            c.bench_function(&format!("{name}/{label}"), |b| {
                b.iter(|| black_box(mpc.decide(&bin, queue, &budget)))
            });
        }
        // A line's steady state: the decision after the one for the parcel before, which left
        // its chosen subtree behind (`reuse`, the default); and the same decision, on the same
        // bin, searched afresh. Both take the same decision; only the work differs.
        if !all {
            continue;
        }
        let (before, stream, t0) = mid_episode(&model, &cfg, preset, stop - 1);
        for (name, reuse) in [("mpc-reused", true), ("mpc-fresh", false)] {
            let after = || {
                let mut mpc = MctsPlanner::new(
                    "mpc",
                    model.clone(),
                    cfg,
                    SearchOptions {
                        reuse,
                        ..Default::default()
                    },
                );
                let d = mpc.decide(&before, &stream[t0..t0 + 4], &budget);
                let mut bin = before.clone();
                bin.place(&stream[t0], &d.placement.expect("room for it"));
                (mpc, bin)
            };
            c.bench_function(&format!("{name}-n100-N4/{label}"), |b| {
                b.iter_batched(
                    after,
                    |(mut mpc, bin)| black_box(mpc.decide(&bin, &stream[t0 + 1..t0 + 5], &budget)),
                    BatchSize::PerIteration,
                )
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = planners
}
criterion_main!(benches);
