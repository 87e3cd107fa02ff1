//! The search's tests: determinism, reuse, plans to the queue's end, explanations, budgets.

use super::tree::Node;
use super::*;
use crate::data::{GenOptions, ItemTypes, Preset, generate};
use crate::packing::BinSpec;
use crate::packing::Placement;
use crate::policy::Provenance;
use crate::policy::StateQuery;
use crate::policy::net::{Net, NetConfig};
use std::time::Duration;

fn model(stream: &[Parcel]) -> Arc<Model> {
    other_model(stream, 7)
}

/// The test model with the weights of seed `seed` (7 is [`model`]'s), for a critic apart from
/// the prior.
fn other_model(stream: &[Parcel], seed: u64) -> Arc<Model> {
    Arc::new(Model {
        net: Net::new(
            NetConfig {
                d: 16,
                hidden: 16,
                max_boxes: 16,
                extra_items: 0,
            },
            seed,
        )
        .into(),
        bin: [10, 10, 10],
        setting: "virtual".into(),
        stability: "support-polygon".into(),
        item_types: ItemTypes::from_parcels(stream, 1),
        provenance: Provenance::default(),
    })
}

/// Packs `stream` into one bin with `planner`, queue of 4; returns the decisions.
fn pack(planner: &mut dyn Planner, stream: &[Parcel], budget: &Budget) -> Vec<Decision> {
    pack_watched(planner, stream, budget, |_, _, _| {})
}

/// [`pack`], showing `watch` the planner after each placed decision, with the decision's index.
fn pack_watched<P: Planner + ?Sized>(
    planner: &mut P,
    stream: &[Parcel],
    budget: &Budget,
    mut watch: impl FnMut(&P, usize, &Decision),
) -> Vec<Decision> {
    let cfg = PackConfig::for_bin(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    let mut bin = Bin::new(cfg.bin);
    let mut out = Vec::new();
    planner.new_bin();
    for t in 0..stream.len() {
        let queue = &stream[t..(t + 4).min(stream.len())];
        let d = planner.decide(&bin, queue, budget);
        let Some(p) = d.placement else { break };
        watch(planner, t, &d);
        bin.place(&stream[t], &p);
        out.push(d);
    }
    out
}

fn stream() -> Vec<Parcel> {
    generate(
        Preset::PctDiscrete,
        &GenOptions {
            n: 60,
            seed: 4,
            ..Default::default()
        },
    )
    .unwrap()
}

fn planner(m: &Arc<Model>, reuse: bool) -> MctsPlanner {
    let cfg = PackConfig::for_bin(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    MctsPlanner::new(
        "mpc",
        m.clone(),
        cfg,
        SearchOptions {
            reuse,
            ..Default::default()
        },
    )
}

/// A budget of `n` trials, nothing else.
fn trials(n: u32) -> Budget {
    Budget {
        trials: Some(n),
        ..Budget::default()
    }
}

fn placements(ds: &[Decision]) -> Vec<Placement> {
    ds.iter().filter_map(|d| d.placement).collect()
}

#[test]
fn same_seed_same_decisions() {
    let s = stream();
    let m = model(&s);
    let budget = trials(40);
    let a = pack(&mut planner(&m, true), &s, &budget);
    let b = pack(&mut planner(&m, true), &s, &budget);
    assert!(a.len() > 10);
    assert_eq!(placements(&a), placements(&b));
    let trajectories = |ds: &[Decision]| {
        ds.iter()
            .map(|d| d.explanation.trajectories.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(trajectories(&a), trajectories(&b));
}

#[test]
fn subtree_reuse_changes_nothing_but_the_work() {
    let s = stream();
    let m = model(&s);
    let budget = trials(60);
    for (leaf, forecast) in [
        (LeafValue::Rollout, 0),
        (LeafValue::Mix, 0),
        (LeafValue::Critic, 0),
        (LeafValue::Rollout, 2),
    ] {
        let with = |reuse| {
            let mut p = planner(&m, reuse);
            p.opts.leaf = leaf;
            p.opts.end.plan_end = PlanEnd::Forecast;
            p.opts.end.forecast = forecast;
            let d = pack(&mut p, &s, &budget);
            (d, p.valued.into_inner())
        };
        let ((fresh, fresh_work), (reused, reused_work)) = (with(false), with(true));
        // The kept subtree's states are not valued again: a reused rollout walks the
        // states the old one left (with the critic at the leaf there is no rollout, and
        // a kept node's V stands).
        assert!(
            reused_work * 10 < fresh_work * 9,
            "{leaf:?}: {reused_work} states valued with the tree reused, {fresh_work} without"
        );
        assert_eq!(placements(&fresh), placements(&reused), "{leaf:?}");
        for (f, r) in fresh.iter().zip(&reused) {
            assert_eq!(f.explanation.trajectories, r.explanation.trajectories);
            assert_eq!(f.explanation.trials, r.explanation.trials);
        }
        assert!(
            reused.iter().skip(1).all(|d| d.explanation.reused),
            "every later decision reuses the tree"
        );
        assert!(fresh.iter().all(|d| !d.explanation.reused));
    }
}

/// `keep_visits` carries the chosen child's statistics into the next tree, less the reward of
/// its own placement, and counts them towards the next decision's trials (at least a quarter
/// of them run anew); it is deterministic.
#[test]
fn kept_visits_count_towards_the_next_decisions_trials() {
    let s = stream();
    let m = model(&s);
    let n = 40;
    let budget = trials(n);
    let run = |keep: bool| {
        let mut p = planner(&m, true);
        p.opts.keep_visits = keep;
        let mut kept: Vec<u32> = Vec::new();
        let ds = pack_watched(&mut p, &s, &budget, |p, t, d| {
            if keep {
                let tree = p.cache.as_ref().expect("the chosen subtree is kept");
                let chosen = &d.explanation.trajectories[0];
                assert_eq!(tree[ROOT].visits, chosen.visits, "decision {t}");
                let q = tree[ROOT].q() + tree[ROOT].reward;
                assert!(
                    (q - chosen.q).abs() < 1e-9,
                    "decision {t}: {q} against {}",
                    chosen.q
                );
                kept.push(chosen.visits);
            }
        });
        (ds, kept)
    };
    let (fresh, _) = run(false);
    let (a, kept) = run(true);
    let fresh_trials: u32 = fresh.iter().map(|d| d.explanation.trials).sum();
    assert_eq!(
        fresh_trials,
        n * fresh.len() as u32,
        "without, every decision runs n"
    );
    let (b, _) = run(true);
    assert_eq!(placements(&a), placements(&b), "deterministic");
    assert!(a.len() > 10 && fresh.len() > 10);
    for (d, k) in a.iter().skip(1).zip(&kept) {
        assert_eq!(
            d.explanation.trials,
            n.saturating_sub(*k).max(n.div_ceil(4))
        );
    }
    assert!(a.iter().skip(1).any(|d| d.explanation.trials < n));
}

/// The q of each trajectory one fresh decision lists, in an empty 10³ bin with `queue`,
/// `n` trials and the options `set` gives the planner.
fn root_qs(m: &Arc<Model>, queue: &[Parcel], n: u32, set: impl Fn(&mut MctsPlanner)) -> Vec<f64> {
    let mut p = planner(m, false);
    set(&mut p);
    let bin = Bin::new(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    let d = p.decide(&bin, queue, &trials(n));
    d.explanation.trajectories.iter().map(|t| t.q).collect()
}

/// With 3 trials the tree holds the root and two of its children. The critic values them
/// where they stand, so parcels further down the queue change nothing; a rollout plans them
/// to the end of the queue, so they change the values the decision is ranked by.
#[test]
fn a_rollout_plans_to_the_end_of_the_queue() {
    let s = stream();
    let m = model(&s);
    let qs = |leaf, n: usize| {
        root_qs(&m, &s[..n], 3, |p| {
            p.opts.leaf = leaf;
            p.opts.batch = 1;
        })
    };
    let critic = qs(LeafValue::Critic, 3);
    assert!(!critic.is_empty());
    assert_eq!(critic, qs(LeafValue::Critic, 8));
    for leaf in [LeafValue::Rollout, LeafValue::Mix] {
        let (short, long) = (qs(leaf, 3), qs(leaf, 8));
        assert!(!short.is_empty() && !long.is_empty());
        assert_ne!(
            short[0], long[0],
            "{leaf:?}: the five more parcels are in the plan"
        );
    }
}

/// The forecast copies of the queue's last parcel are in a plan's value: the same search
/// ranks its moves by other values with them. The default is `run`'s gated forecast of four.
#[test]
fn a_forecast_values_the_parcels_behind_the_queue() {
    let d = SearchOptions::default();
    assert_eq!((d.end.plan_end, d.end.forecast), (PlanEnd::Run, 4));
    let s = stream();
    let m = model(&s);
    let qs = |forecast| {
        root_qs(&m, &s[..3], 12, |p| {
            p.opts.end.plan_end = PlanEnd::Forecast;
            p.opts.end.forecast = forecast
        })
    };
    let (none, two) = (qs(0), qs(2));
    assert!(!none.is_empty() && !two.is_empty());
    assert_ne!(none, two);
    assert_eq!(two, qs(2), "deterministic");
}

/// `--plan-end blend` on a tiny instance, by hand: the history and queue are A A X (one repeat
/// in two pairs, p = 1/3); the queue's last, X, fills the 10³ bin. From an empty bin the
/// forecast places one copy (r′ = 1: the whole bin, no waste) and the second has no place, so
/// the bin is done there, with no V after it. The plan's end is
/// p · 1 + (1 − p) · V(empty bin).
#[test]
fn the_blend_plan_end_weighs_the_forecast_by_the_share_of_repeats() {
    let s = stream();
    let m = model(&s);
    let mut p = planner(&m, false);
    let a = |seq| Parcel {
        seq,
        dims: crate::parcel::Dims::new(2, 3, 4),
        ..s[0].clone()
    };
    let x = Parcel {
        seq: 2,
        dims: crate::parcel::Dims::new(10, 10, 10),
        ..s[0].clone()
    };
    let mut recent = Recent::default();
    recent.arrived(&a(0));
    recent.arrived(&a(1));
    p.ends = continuations(PlanEnd::Blend, 2, 4, &recent, std::slice::from_ref(&x), &[]);
    let empty = Bin::new(p.cfg.bin);
    let v = m.value(&empty) as f64;
    let by_hand = 1.0 / 3.0 * 1.0 + 2.0 / 3.0 * v;
    let got = p.plan_end(vec![empty.clone()]);
    assert_eq!(got.len(), 1);
    assert!(
        (got[0] - by_hand).abs() < 1e-6,
        "{} against {by_hand}",
        got[0]
    );
    // Forecast alone is the copy's r′ (the weight 1), and so is run's past its gate (1/3);
    // paper's end is V alone.
    for end in [PlanEnd::Forecast, PlanEnd::Run] {
        p.ends = continuations(end, 2, 4, &recent, std::slice::from_ref(&x), &[]);
        assert_eq!(p.plan_end(vec![empty.clone()]), vec![1.0]);
    }
    p.ends = vec![Continuation {
        weight: 1.0,
        parcels: Vec::new(),
    }];
    assert_eq!(p.plan_end(vec![empty]), vec![v as f32 as f64]);
}

/// `--end-moves M` on a tiny instance, by hand: a continuation of one parcel, valued from a bin
/// holding two. With M = 1 its parcel goes where the policy likes it best; with the policy's
/// M most likely placements, the plan's end is the most r′ + V over them. Each is computed here from the candidates, the
/// policy and V directly.
#[test]
fn end_moves_take_the_best_of_the_policys_likeliest_placements_by_r_and_v() {
    let s = stream();
    let m = model(&s);
    let mut p = planner(&m, false);
    let mut bin = Bin::new(p.cfg.bin);
    for parcel in &s[..2] {
        let c = bin.candidates(parcel, &p.cfg).placements;
        bin.place(parcel, &c[0]);
    }
    let next = &s[2];
    p.ends = vec![Continuation {
        weight: 1.0,
        parcels: vec![next.clone()],
    }];
    let cands = bin.candidates(next, &p.cfg).placements;
    assert!(cands.len() > 2, "the instance has a choice");
    let policy = m.policy(&bin, &cands, std::slice::from_ref(next));
    let after = |c: &Placement| {
        let mut b = bin.clone();
        let r = b.place(next, c).shaped(p.opts.lambda);
        r + m.value(&b) as f64
    };
    let by_hand: Vec<f64> = cands.iter().map(after).collect();
    let mut likeliest: Vec<usize> = (0..cands.len()).collect();
    likeliest.sort_by(|&a, &b| policy[b].total_cmp(&policy[a]).then(a.cmp(&b)));
    let best_of = |k: usize| {
        likeliest[..k]
            .iter()
            .map(|&i| by_hand[i])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let close = |got: f64, want: f64| (got - want).abs() < 1e-5;
    for (moves, want) in [
        (1, by_hand[crate::policy::argmax(&policy)]),
        (2, best_of(2)),
        // The best of the 8 likeliest (of every placement, where there are no more).
        (8, best_of(cands.len().min(8))),
    ] {
        p.opts.end.end_moves = moves;
        let got = p.plan_end(vec![bin.clone()]);
        assert!(
            close(got[0], want),
            "M = {moves}: {} against {want}",
            got[0]
        );
    }
    // More moves never value the plan's end less: each M's set holds the smaller M's.
    let at = |p: &mut MctsPlanner, moves| {
        p.opts.end.end_moves = moves;
        p.plan_end(vec![bin.clone()])[0]
    };
    let (one, two, three) = (at(&mut p, 1), at(&mut p, 2), at(&mut p, 3));
    assert!(one <= two && two <= three, "{one} {two} {three}");
    // And here the third likeliest is better than the policy's first: the moves matter.
    assert!(one < three, "{one} {three}");
}

/// Every plan end decides the same with and without the subtree kept from the last decision,
/// and the same on a second run.
#[test]
fn every_plan_end_reuses_its_tree_exactly() {
    let s = stream();
    let m = model(&s);
    let budget = trials(24);
    for end in [PlanEnd::Run, PlanEnd::Blend, PlanEnd::Mix] {
        let run = |reuse| {
            let mut p = planner(&m, reuse);
            p.opts.end.plan_end = end;
            p.opts.end.forecast = 2;
            p.table = m.item_types.representatives();
            pack(&mut p, &s[..20], &budget)
                .iter()
                .map(|d| d.placement)
                .collect::<Vec<_>>()
        };
        let fresh = run(false);
        assert!(!fresh.is_empty());
        assert_eq!(fresh, run(true), "{end:?}");
        assert_eq!(fresh, run(false), "{end:?}: deterministic");
    }
}

#[test]
fn decisions_explain_themselves() {
    let s = stream();
    let m = model(&s);
    let ds = pack(&mut planner(&m, true), &s, &trials(50));
    let d = &ds[0];
    assert_eq!(d.explanation.alpha.len(), 4);
    assert!(d.explanation.alpha.iter().all(|a| (0.0..=1.0).contains(a)));
    assert_eq!(d.explanation.trials, 50);
    assert!(!d.explanation.trajectories.is_empty() && d.explanation.trajectories.len() <= 5);
    let best = &d.explanation.trajectories[0];
    assert_eq!(Some(best.actions[0].placement), d.placement);
    assert!(
        best.actions.len() > 1,
        "the best trajectory looks past the first parcel"
    );
    let visits: u32 = d.explanation.trajectories.iter().map(|t| t.visits).sum();
    assert!(visits <= 50);
}

#[test]
fn a_spent_budget_falls_back_to_the_policy() {
    let s = stream();
    let m = model(&s);
    let mut p = planner(&m, true);
    let bin = Bin::new(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    let d = p.decide(
        &bin,
        &s[..4],
        &Budget {
            trials: None,
            time: Some(Duration::from_nanos(1)),
            cap: None,
        },
    );
    assert!(d.explanation.fell_back);
    assert!(d.placement.is_some());
    // With no budget at all it still answers, with the default trials.
    let d = planner(&m, false).decide(&bin, &s[..4], &Budget::default());
    assert_eq!(
        d.explanation.trials,
        SearchOptions::default().default_trials
    );
}

fn decisions_under(
    opts: SearchOptions,
    scale: f64,
    s: &[Parcel],
    m: &Arc<Model>,
) -> Vec<(Placement, Vec<u32>)> {
    let cfg = PackConfig::for_bin(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    let mut p = MctsPlanner::new("mpc", m.clone(), cfg, opts);
    p.value_scale = scale;
    let budget = trials(48);
    pack(&mut p, s, &budget)
        .into_iter()
        .take(8)
        .map(|d| {
            let visits = d
                .explanation
                .trajectories
                .iter()
                .map(|t| t.visits)
                .collect();
            (d.placement.unwrap(), visits)
        })
        .collect()
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(12))]
    /// Scaling every reward and value by k > 0 leaves every choice and visit count as it
    /// was, with Q normalised over the tree or over siblings. k is a power of two, so the
    /// scaled arithmetic is exact and the test needs no tolerance.
    #[test]
    fn scaling_rewards_and_values_leaves_the_choice_unchanged(
        exp in -12i32..12,
        seed in 0u64..1000,
        siblings in proptest::bool::ANY,
        batch in 1usize..6,
    ) {
        let s = generate(Preset::PctDiscrete, &GenOptions { n: 40, seed, ..Default::default() }).unwrap();
        let m = model(&s);
        let opts = SearchOptions {
            q_norm: if siblings { QNorm::Siblings } else { QNorm::Tree },
            batch,
            ..Default::default()
        };
        let k = 2f64.powi(exp);
        proptest::prop_assert_eq!(decisions_under(opts, 1.0, &s, &m), decisions_under(opts, k, &s, &m));
    }
}

#[test]
fn the_raw_formula_is_not_scale_free() {
    // With the paper's raw Q, shrinking the values hands the choice to the prior: some
    // decision changes. (The normalised default does not move: the property test above.)
    let s = stream();
    let m = model(&s);
    let raw = SearchOptions {
        q_norm: QNorm::Raw,
        ..Default::default()
    };
    let changed = (0..6).any(|e| {
        decisions_under(raw, 1.0, &s, &m) != decisions_under(raw, 2f64.powi(-4 * e - 4), &s, &m)
    });
    assert!(changed);
}

#[test]
fn batches_decide_the_same_on_any_number_of_threads() {
    let s = stream();
    let m = model(&s);
    let opts = SearchOptions {
        batch: 8,
        ..Default::default()
    };
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| decisions_under(opts, 1.0, &s, &m))
    };
    assert_eq!(on(1), on(3));
}

/// A root child visited often with middling plans, and one visited twice that found the
/// best plan: the robust child is the first, the best plan's first move the second.
#[test]
fn the_move_is_the_most_visited_child_or_the_best_plans_first() {
    let s = stream();
    let bin = Bin::new(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    let mut t = Tree::new(&bin, &s[..2]);
    for (visits, sum, best) in [(10, 3.0, 0.4), (2, 0.8, 0.5)] {
        let mut c = Node::child(Some(ROOT), Placement::default(), 1, 0.5);
        c.visits = visits;
        c.value_sum = sum;
        c.best = best;
        t.nodes.push(c);
        t.bins.push(None);
    }
    t[ROOT].first_child = 1;
    t[ROOT].n_children = 2;
    let pick = |choose| {
        t.children(ROOT)
            .max_by(|&a, &b| t.better(a, b, choose))
            .unwrap()
    };
    assert_eq!(pick(Choose::Visits), NodeId(1));
    assert_eq!(pick(Choose::BestPlan), NodeId(2));
}

#[test]
fn familiarity_modes() {
    let s = stream();
    let types = ItemTypes::from_parcels(&s, 1);
    let paper = familiarity(&types, &s[..4], 3, AlphaMode::Paper);
    let cal = familiarity(&types, &s[..4], 3, AlphaMode::Calibrated);
    // Full windows of three: a product of three small probabilities. Near the end of the
    // queue the window holds fewer parcels, so the paper's product has fewer factors.
    assert!(
        paper[..2].iter().all(|a| *a > 0.0 && *a < 1e-3),
        "{paper:?}"
    );
    assert!(paper[3] > paper[1]);
    assert!(cal.iter().all(|a| *a > 0.05 && *a <= 1.0), "{cal:?}");
    assert_eq!(
        familiarity(&types, &s[..4], 3, AlphaMode::Off),
        vec![1.0; 4]
    );
    // w = 1: each position's own parcel alone.
    let own: Vec<f64> = s[..4].iter().map(|p| types.prob(p.dims)).collect();
    assert_eq!(familiarity(&types, &s[..4], 1, AlphaMode::Paper), own);
}

#[test]
fn critics_apart_value_the_plan_end_by_their_ensemble() {
    let s = stream();
    let m = model(&s);
    let (a, b) = (other_model(&s, 11), other_model(&s, 12));
    let cfg = PackConfig::for_bin(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    // A bin with two parcels in it, and the candidates of the third.
    let mut bin = Bin::new(cfg.bin);
    for p in &s[..2] {
        let c = bin.candidates(p, &cfg).placements;
        bin.place(p, &c[0]);
    }
    let cands = bin.candidates(&s[2], &cfg).placements;
    let q = [
        StateQuery {
            bin: &bin,
            cands: &cands,
            queue: &s[2..4],
            value: true,
        },
        StateQuery {
            bin: &bin,
            cands: &[],
            queue: &[],
            value: true,
        },
        StateQuery {
            bin: &bin,
            cands: &cands,
            queue: &s[2..4],
            value: false,
        },
    ];
    let own = planner(&m, false).infer(&q);
    let (va, vb) = (a.value(&bin) as f64, b.value(&bin) as f64);
    assert_ne!(va, vb);
    for kappa in [0.0, 1.0] {
        let mut p = planner(&m, false).with_critics(vec![a.clone(), b.clone()]);
        p.opts.pessimism = kappa;
        let got = p.infer(&q);
        // By hand: two critics, mean (va + vb) / 2, sd |va − vb| / 2.
        let want = (va + vb) / 2.0 - kappa * (va - vb).abs() / 2.0;
        for (i, e) in got[..2].iter().enumerate() {
            assert!((e.value as f64 - want).abs() < 1e-5, "{kappa} {i}");
        }
        assert!(got[2].value.is_nan(), "no value asked, none given");
        // The prior is the prior's model's, whatever the critics.
        for (e, o) in got.iter().zip(&own) {
            assert_eq!(e.policy, o.policy);
        }
    }
    // One critic, the prior's own model: what the search without critics does.
    let budget = trials(30);
    let mine = pack(&mut planner(&m, true), &s, &budget);
    let same = pack(
        &mut planner(&m, true).with_critics(vec![m.clone()]),
        &s,
        &budget,
    );
    assert_eq!(placements(&mine), placements(&same));
    // Another critic changes what the search prefers somewhere.
    let other = pack(&mut planner(&m, true).with_critics(vec![a]), &s, &budget);
    assert_ne!(placements(&mine), placements(&other));
}

/// Plan ends count what informs: each is at most one trial, and a fresh search values at least
/// one. On the stream's last parcel (a queue of one: every child of the root is a plan end) they
/// are at most the root's candidates however many trials run: re-visits are not counted.
#[test]
fn plan_ends_count_new_ends_not_re_visits() {
    let s = stream();
    let m = model(&s);
    let ds = pack(&mut planner(&m, false), &s, &trials(40));
    for d in &ds {
        let e = &d.explanation;
        assert!(
            e.plan_ends <= e.trials,
            "{} ends in {} trials",
            e.plan_ends,
            e.trials
        );
        if e.trials > 0 {
            assert!(e.plan_ends > 0);
        }
    }
    let cfg = PackConfig::for_bin(BinSpec {
        l: 10,
        w: 10,
        h: 10,
    });
    let last = &s[s.len() - 1..];
    let bin = Bin::new(cfg.bin);
    let cands = bin.candidates(&last[0], &cfg).placements.len() as u32;
    let d = planner(&m, false).decide(&bin, last, &trials(4000));
    let e = &d.explanation;
    assert_eq!(e.trials, 4000);
    assert!(
        e.plan_ends > 0 && e.plan_ends <= cands,
        "{} ends, {cands} candidates",
        e.plan_ends
    );
}
