use super::episode::{draw, episode};
use super::*;
use crate::packing::BinSpec;
use crate::parcel::Dims;
use crate::policy::blocks::softmax;

fn pool() -> Vec<Parcel> {
    (0..50u32)
        .map(|i| {
            Parcel::new(
                i,
                Dims::new(
                    1 + (i % 5) as u16,
                    1 + (i / 5 % 5) as u16,
                    1 + (i / 25) as u16 * 2,
                ),
            )
        })
        .collect()
}

fn tiny() -> TrainConfig {
    TrainConfig {
        pack: PackConfig::for_bin(BinSpec { l: 6, w: 6, h: 6 }),
        net: NetworkConfig::Pct(NetConfig {
            d: 8,
            hidden: 8,
            max_boxes: 8,
            extra_items: 0,
        }),
        seed: 3,
        updates: 2,
        bc_episodes: 4,
        bc_epochs: 1,
        episodes_per_update: 4,
        epochs: 1,
        minibatch: 32,
        val_episodes: 4,
        val_every: 1,
        verbose: false,
        ..Default::default()
    }
}

#[test]
fn training_is_deterministic_for_a_seed_on_any_thread_count() {
    let p = pool();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| train(&p, &tiny())).unwrap();
    let b = two.install(|| train(&p, &tiny())).unwrap();
    assert_eq!(a.model.net.params(), b.model.net.params());
    assert_eq!(a.curve.len(), 3);
    assert!(
        a.curve
            .iter()
            .all(|r| r.value_loss.is_finite() && r.entropy >= 0.0)
    );
    // The saved model loads back and plays.
    let back = Model::from_json(&a.model.to_json(), "t").unwrap();
    assert_eq!(back.net.params(), a.model.net.params());
    assert!(back.provenance.validation_utilization > 0.0);
}

#[test]
fn episodes_in_runs_are_runs_and_training_in_runs_is_deterministic_for_a_seed() {
    let p = pool();
    let pool_of = |draw| Pool { parcels: &p, draw };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let runs = draw(pool_of(EpisodeDraw::Runs), &mut rng, 400);
    assert_eq!(runs.len(), 400);
    assert!(runs.iter().enumerate().all(|(i, q)| q.seq == i as u32));
    // Runs repeat a parcel far more often than i.i.d. draws from 50 kinds would
    // (about 1 in 50 consecutive pairs).
    let repeats = |v: &[Parcel]| v.windows(2).filter(|w| w[0].dims == w[1].dims).count();
    let iid = draw(pool_of(EpisodeDraw::Iid), &mut rng, 400);
    assert!(repeats(&runs) > 150, "{} repeats", repeats(&runs));
    assert!(repeats(&iid) < 40, "{} repeats", repeats(&iid));
    // A stream stretch keeps the pool's order.
    let stream = draw(pool_of(EpisodeDraw::Stream), &mut rng, 120);
    let start = p.iter().position(|q| q.id == stream[0].id).unwrap();
    for (i, q) in stream.iter().enumerate() {
        assert_eq!(q.id, p[(start + i) % p.len()].id);
    }
    // Training in runs: the same seed, the same weights; another seed, others.
    let cfg = TrainConfig {
        episodes: EpisodeDraw::Runs,
        ..tiny()
    };
    let a = train(&p, &cfg).unwrap();
    let b = train(&p, &cfg).unwrap();
    assert_eq!(a.model.net.params(), b.model.net.params());
    let played =
        |t: &TrainOutcome| -> Vec<f64> { t.curve.iter().map(|r| r.train_utilization).collect() };
    assert_eq!(played(&a), played(&b));
    let iid_model = train(&p, &tiny()).unwrap();
    assert_ne!(played(&a), played(&iid_model));
    let c = train(&p, &TrainConfig { seed: 4, ..cfg }).unwrap();
    assert_ne!(a.model.net.params(), c.model.net.params());
}

#[test]
fn the_weight_average_blends_and_a_zero_decay_keeps_the_raw_weights() {
    let cfg = tiny();
    let NetworkConfig::Pct(nc) = cfg.net else {
        unreachable!("tiny() is a PCT-style net")
    };
    let a = crate::policy::net::Net::new(nc, 1);
    let b = crate::policy::net::Net::new(nc, 2);
    let mut m = a.clone();
    blend(&mut m, &b, 0.75);
    for ((m, a), b) in m.params().iter().zip(a.params()).zip(b.params()) {
        assert!((m - (0.75 * a + 0.25 * b)).abs() < 1e-6);
    }
    // Averaging with decay 0 is the raw weights, so training gives the same model.
    let p = pool();
    let raw = train(&p, &cfg).unwrap();
    let avg = train(
        &p,
        &TrainConfig {
            ema: Some(0.0),
            ..tiny()
        },
    )
    .unwrap();
    assert_eq!(raw.model.net.params(), avg.model.net.params());
    assert_ne!(a.params(), b.params());
}

#[test]
fn dagger_rounds_bring_a_gopt_student_towards_a_pct_teacher() {
    let cfg = tiny();
    let teacher = Network::new(cfg.net, 9);
    let gopt = crate::policy::gopt::GoptConfig {
        d: 8,
        hidden: 8,
        layers: 1,
        max_ems: 8,
    };
    let mut student = crate::policy::gopt::GoptNet::new(gopt, 4);
    // One DAgger episode: the student plays, the teacher labels every state with its
    // distribution over the same candidates.
    let (samples, _) = episode(
        &student,
        &cfg.pack,
        Pool {
            parcels: &pool(),
            draw: EpisodeDraw::Iid,
        },
        5,
        Actor::Dagger,
        true,
        &teacher,
    );
    assert!(samples.len() > 3);
    for s in &samples {
        let t = s
            .target
            .as_ref()
            .expect("a model teacher labels every state");
        assert_eq!(t.len(), Backbone::policy_forward(&student, &s.inp).0.len());
        assert!((t.iter().sum::<f32>() - 1.0).abs() < 1e-4);
    }
    // KL(teacher ‖ student), mean over the states.
    let kl = |net: &crate::policy::gopt::GoptNet| {
        samples
            .iter()
            .map(|s| {
                let p = softmax(&Backbone::policy_forward(net, &s.inp).0);
                let t = s.target.as_ref().unwrap();
                t.iter()
                    .zip(&p)
                    .filter(|(t, _)| **t > 0.0)
                    .map(|(t, p)| {
                        let (t, p) = (f64::from(*t), f64::from(p.max(1e-12)));
                        t * (t.ln() - p.ln())
                    })
                    .sum::<f64>()
            })
            .sum::<f64>()
            / samples.len() as f64
    };
    let before = kl(&student);
    let mut adam = Adam::new(
        student.params().len(),
        AdamConfig {
            lr: 1e-2,
            ..AdamConfig::default()
        },
    );
    let batch: Vec<&Sample<_>> = samples.iter().collect();
    for _ in 0..30 {
        step(&mut student, &mut adam, &batch, Loss::Clone, &cfg);
    }
    let after = kl(&student);
    assert!(
        after < before * 0.5,
        "KL from the teacher went from {before:.4} to {after:.4}"
    );

    // In `train`, the rounds come before PPO and are numbered with it.
    let run = |teacher: Option<Network>| {
        train(
            &pool(),
            &TrainConfig {
                teacher: teacher.map(|t| std::sync::Arc::new(t) as std::sync::Arc<dyn Teach>),
                dagger: 3,
                updates: 2,
                ..tiny()
            },
        )
        .unwrap()
    };
    let phases: Vec<&str> = run(Some(Network::new(cfg.net, 9)))
        .curve
        .iter()
        .map(|r| r.phase)
        .collect();
    assert_eq!(phases, ["bc", "dagger", "dagger", "dagger", "ppo", "ppo"]);
    // `keep_last` saves the weights of the last update, whatever validation said.
    let last = train(
        &pool(),
        &TrainConfig {
            teacher: Some(std::sync::Arc::new(Network::new(cfg.net, 9))),
            dagger: 3,
            updates: 2,
            keep_last: true,
            ..tiny()
        },
    )
    .unwrap();
    assert_eq!(last.model.provenance.updates, 5);
    // Without a teacher there is nothing to distil: PPO alone.
    let phases: Vec<&str> = run(None).curve.iter().map(|r| r.phase).collect();
    assert_eq!(phases, ["bc", "ppo", "ppo"]);
}

#[test]
fn a_critic_refit_moves_the_critic_alone_and_lowers_its_held_out_error() {
    let p = pool();
    let base = train(&p, &tiny()).unwrap().model.net;
    let cfg = TrainConfig {
        init: Some(base.clone()),
        fit_critic: true,
        updates: 6,
        episodes: EpisodeDraw::Runs,
        lr: 3e-3,
        ..tiny()
    };
    let a = train(&p, &cfg).unwrap();
    let b = train(&p, &cfg).unwrap();
    // Deterministic for a seed.
    assert_eq!(a.model.net.params(), b.model.net.params());
    let head = match &base {
        Network::Pct(n) => Backbone::critic_head(n),
        Network::Gopt(_) => unreachable!("tiny() is pct"),
    };
    let in_head = |i: usize| head.iter().any(|r| r.contains(&i));
    let (old, new) = (base.params(), a.model.net.params());
    // Every tensor outside the critic's head is bit for bit the init model's ...
    assert!(
        (0..old.len())
            .filter(|&i| !in_head(i))
            .all(|i| old[i].to_bits() == new[i].to_bits())
    );
    // ... and the head learnt: the rows are critic rows, and a kept round beat the init critic.
    assert!((0..old.len()).any(|i| in_head(i) && old[i] != new[i]));
    assert!(a.curve.iter().all(|r| r.phase == "critic"));
    let held_out: Vec<f64> = a.curve.iter().filter_map(|r| r.validation).collect();
    assert_eq!(held_out.len(), 6);
    assert!(
        a.model.provenance.updates > 0,
        "no round beat the init critic: {held_out:?}"
    );
}

#[test]
fn a_critic_refit_with_its_backbone_moves_the_shared_layers_too() {
    let p = pool();
    let base = train(&p, &tiny()).unwrap().model.net;
    let cfg = TrainConfig {
        init: Some(base.clone()),
        fit_critic: true,
        critic_backbone: true,
        updates: 3,
        lr: 3e-3,
        ..tiny()
    };
    let a = train(&p, &cfg).unwrap();
    let head = match &base {
        Network::Pct(n) => Backbone::critic_head(n),
        Network::Gopt(_) => unreachable!("tiny() is pct"),
    };
    let (old, new) = (base.params(), a.model.net.params());
    let moved_outside =
        (0..old.len()).any(|i| !head.iter().any(|r| r.contains(&i)) && old[i] != new[i]);
    assert!(
        a.model.provenance.updates > 0,
        "a round beat the init critic"
    );
    assert!(moved_outside, "the shared layers learnt too");
    assert!(a.curve.iter().all(|r| r.phase == "critic"));
}
