//! Stages (a) and (b) of `packline fit`: the prior with its levers, and the search critics.

use super::*;

/// Stage (a): the prior, and the levers that lift it where it packs less than a heuristic.
pub(super) fn stage_prior(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("prior") {
        return Ok(());
    }
    let t0 = Instant::now();
    let budget = f.budget_s * f.plan.shares[0];
    let mut commands = Vec::new();
    // The base training has its own mark: it is the stage's long part. Its wall time counts
    // once: in `t0`'s when it runs now, from its mark when an earlier run did it.
    let earlier = f.done("prior-base");
    let base_before = earlier.as_ref().map_or(0.0, |r| r.wall_s);
    let base = match earlier {
        Some(r) => r,
        None => {
            let mut args = flags(&[
                "train",
                "--train",
                "data/train.csv",
                "--out",
                "prior-base.json",
                "--updates",
                &f.plan.prior_updates.to_string(),
                "--budget-s",
                &format!("{:.0}", (budget * 0.8).max(1.0)),
                "--seed",
                &a.seed.to_string(),
            ]);
            args.extend(f.plan.bc_flags.iter().cloned());
            args.extend(f.plan.prior_flags.iter().cloned());
            args.extend(f.pack_flags.iter().cloned());
            let mut p = Progress::new("prior", f.plan.prior_updates);
            let job = f.job(
                "prior-base",
                args.clone(),
                f.threads,
                Some("prior-base.curve.csv"),
            );
            let wall = f.run("prior", &[job], &mut p)?;
            p.finish(wall);
            let updates = last_update(&f.dir.join("prior-base.curve.csv"));
            if updates < f.plan.prior_updates {
                f.cut_by_budget = true;
            }
            let rec = StageRecord {
                name: "prior-base".into(),
                commands: vec![Fit::command_line(&args)],
                wall_s: wall,
                seed: a.seed,
                updates: Some(updates),
                result: json!({}),
            };
            f.mark(&rec)?;
            rec
        }
    };
    commands.extend(base.commands.iter().cloned());
    // Policy against every heuristic (and reordering, timed for the report's plan) on dev.
    let mut methods: Vec<&str> = HEURISTICS.to_vec();
    methods.extend(["policy", "policy-reorder"]);
    let rest = windows_flags(a, f.plan.dev_greedy_windows);
    let check = f.eval_args(
        "dev",
        &methods,
        &flags(&["--model", "prior-base.json"]),
        &rest,
        "marks/dev-prior-base.json",
    );
    let mut p = Progress::new("prior-dev", 1);
    f.run(
        "prior",
        &[f.job("dev-prior-base", check.clone(), f.threads, None)],
        &mut p,
    )?;
    p.finish(0.0);
    commands.push(Fit::command_line(&check));
    let (lines, _) = read_report(&f.dir.join("marks/dev-prior-base.json"))?;
    let (heur, heur_u) = best_heuristic(&lines);
    let mut candidates = vec![("prior-base.json".to_string(), util_of(&lines, "policy"))];
    let mut levers = Vec::new();
    let base_wall = base.wall_s.max(1.0);
    let per_update = base_wall / base.updates.unwrap_or(1).max(1) as f64;
    // The first of equals: a lever that packs no more is not taken.
    let best = |c: &[(String, f64)]| {
        c.iter()
            .rev()
            .max_by(|x, y| x.1.total_cmp(&y.1))
            .cloned()
            .expect("the base prior")
    };
    // The levers, in order, each only while the policy is still behind and time is left.
    let policy_dev = |f: &Fit, model: &str, label: &str, cmds: &mut Vec<String>| -> Result<f64> {
        let out = format!("marks/dev-{label}.json");
        let args = f.eval_args("dev", &["policy"], &flags(&["--model", model]), &rest, &out);
        let mut p = Progress::new(&format!("dev-{label}"), 1);
        f.run(
            "prior",
            &[f.job(&format!("dev-{label}"), args.clone(), f.threads, None)],
            &mut p,
        )?;
        p.finish(0.0);
        cmds.push(Fit::command_line(&args));
        Ok(util_of(&read_report(&f.dir.join(out))?.0, "policy"))
    };
    let spent = |t0: &Instant| t0.elapsed().as_secs_f64();
    if best(&candidates).1 < heur_u {
        // 1. More updates: PPO on from the base, its weights averaged over the updates.
        let more = f.plan.more_updates;
        if spent(&t0) + per_update * more as f64 <= budget {
            let mut args = flags(&[
                "train",
                "--train",
                "data/train.csv",
                "--init",
                "prior-base.json",
                "--out",
                "prior-more.json",
                "--updates",
                &more.to_string(),
                "--ema",
                "0.99",
                "--budget-s",
                &format!("{:.0}", (budget - spent(&t0)).max(1.0)),
                "--seed",
                &(a.seed + 1).to_string(),
            ]);
            args.extend(f.plan.prior_flags.iter().cloned());
            args.extend(f.pack_flags.iter().cloned());
            let mut p = Progress::new("prior-more", more);
            f.run(
                "prior",
                &[f.job(
                    "prior-more",
                    args.clone(),
                    f.threads,
                    Some("prior-more.curve.csv"),
                )],
                &mut p,
            )?;
            p.finish(0.0);
            commands.push(Fit::command_line(&args));
            let u = policy_dev(f, "prior-more.json", "prior-more", &mut commands)?;
            levers.push(json!({"lever": "more updates", "updates": more, "model": "prior-more.json", "dev_policy": u}));
            candidates.push(("prior-more.json".into(), u));
            // 2. Weight averaging of the base and the longer run.
            if best(&candidates).1 < heur_u {
                let args = flags(&[
                    "average",
                    "prior-base.json",
                    "prior-more.json",
                    "--out",
                    "prior-soup.json",
                ]);
                let mut p = Progress::new("prior-soup", 1);
                f.run(
                    "prior",
                    &[f.job("prior-soup", args.clone(), 1, None)],
                    &mut p,
                )?;
                p.finish(0.0);
                commands.push(Fit::command_line(&args));
                let u = policy_dev(f, "prior-soup.json", "prior-soup", &mut commands)?;
                levers.push(json!({"lever": "weight averaging", "model": "prior-soup.json", "dev_policy": u}));
                candidates.push(("prior-soup.json".into(), u));
            }
        } else {
            levers.push(
                json!({"lever": "more updates", "skipped": "no time left in the stage's budget"}),
            );
            f.cut_by_budget = true;
        }
        // 3. Distillation from the search over the best so far (DAgger, the search labels).
        if best(&candidates).1 < heur_u && spent(&t0) < budget * 0.85 {
            let from = best(&candidates).0;
            let mut args = flags(&[
                "train",
                "--train",
                "data/train.csv",
                "--init",
                &from,
                "--teacher",
                &from,
                "--teacher-search",
                &f.plan.distil_trials.to_string(),
                "--teacher-lookahead",
                &a.lookahead.to_string(),
                "--dagger",
                &f.plan.distil_rounds.to_string(),
                "--updates",
                "0",
                "--episodes-per-update",
                "16",
                "--out",
                "prior-distil.json",
                "--budget-s",
                &format!("{:.0}", (budget - spent(&t0)).max(1.0)),
                "--seed",
                &(a.seed + 2).to_string(),
            ]);
            args.extend(f.pack_flags.iter().cloned());
            let mut p = Progress::new("prior-distil", f.plan.distil_rounds);
            f.run(
                "prior",
                &[f.job(
                    "prior-distil",
                    args.clone(),
                    f.threads,
                    Some("prior-distil.curve.csv"),
                )],
                &mut p,
            )?;
            p.finish(0.0);
            commands.push(Fit::command_line(&args));
            let u = policy_dev(f, "prior-distil.json", "prior-distil", &mut commands)?;
            levers.push(json!({"lever": "distillation from the search", "rounds": f.plan.distil_rounds, "model": "prior-distil.json", "dev_policy": u}));
            candidates.push(("prior-distil.json".into(), u));
        } else if best(&candidates).1 < heur_u {
            levers.push(json!({"lever": "distillation from the search", "skipped": "no time left in the stage's budget"}));
            f.cut_by_budget = true;
        }
    }
    let (chosen, chosen_u) = best(&candidates);
    std::fs::copy(f.dir.join(&chosen), f.dir.join("prior.json"))
        .with_context(|| format!("copying {chosen} to prior.json"))?;
    let rec = StageRecord {
        name: "prior".into(),
        commands,
        wall_s: base_before + t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: base.updates,
        result: json!({
            "chosen": chosen,
            "dev_policy": chosen_u,
            "dev_best_heuristic": {"name": heur, "utilization": heur_u},
            "beats_every_heuristic_on_dev": chosen_u >= heur_u,
            "levers": levers,
            "dev": lines,
        }),
    };
    f.mark(&rec)
}

pub(super) fn critic_seed(a: &FitArgs, k: u64) -> u64 {
    a.seed * 100 + 13 + k
}

/// Stage (b): the search critics, several seeds side by side, one core each.
pub(super) fn stage_critics(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("critics") {
        return Ok(());
    }
    let t0 = Instant::now();
    let budget = f.budget_s * f.plan.shares[1];
    let seeds: Vec<u64> = (0..f.plan.critics).map(|k| critic_seed(a, k)).collect();
    let todo: Vec<u64> = seeds
        .iter()
        .copied()
        .filter(|s| f.done(&format!("critic-{s}")).is_none())
        .collect();
    let (teacher_trials, rounds, critic_flags, pack) = (
        f.plan.teacher_trials,
        f.plan.critic_rounds,
        f.plan.critic_flags.clone(),
        f.pack_flags.clone(),
    );
    let args_of = |s: u64| {
        let mut v = flags(&[
            "train",
            "--train",
            "data/train.csv",
            "--init",
            "prior.json",
            "--teacher",
            "prior.json",
            "--teacher-search",
            &teacher_trials.to_string(),
            "--teacher-lookahead",
            &a.lookahead.to_string(),
            "--fit-critic",
            "--critic-backbone",
            "--episodes",
            "runs",
            "--lr",
            "3e-4",
            "--updates",
            &rounds.to_string(),
            "--budget-s",
            &format!("{:.0}", budget.max(1.0)),
            "--seed",
            &s.to_string(),
            "--out",
            &format!("critic-{s}.json"),
        ]);
        v.extend(critic_flags.iter().cloned());
        v.extend(pack.iter().cloned());
        v
    };
    // As many side by side as there are cores, each on one.
    let mut p = Progress::new("critics", f.plan.critic_rounds * todo.len() as u64);
    for batch in todo.chunks(f.threads.max(1)) {
        let jobs: Vec<Job> = batch
            .iter()
            .map(|&s| {
                f.job(
                    &format!("critic-{s}"),
                    args_of(s),
                    1,
                    Some(&format!("critic-{s}.curve.csv")),
                )
            })
            .collect();
        let wall = f.run("critics", &jobs, &mut p)?;
        for &s in batch {
            let updates = last_update(&f.dir.join(format!("critic-{s}.curve.csv")));
            if updates < f.plan.critic_rounds {
                f.cut_by_budget = true;
            }
            f.mark(&StageRecord {
                name: format!("critic-{s}"),
                commands: vec![Fit::command_line(&args_of(s))],
                wall_s: wall,
                seed: s,
                updates: Some(updates),
                result: json!({"model": format!("critic-{s}.json")}),
            })?;
        }
    }
    p.finish(t0.elapsed().as_secs_f64());
    let records: Vec<StageRecord> = seeds
        .iter()
        .filter_map(|s| f.done(&format!("critic-{s}")))
        .collect();
    f.mark(&StageRecord {
        name: "critics".into(),
        commands: records.iter().flat_map(|r| r.commands.clone()).collect(),
        wall_s: records.iter().map(|r| r.wall_s).fold(0.0, f64::max) * (seeds.len() as f64 / f.threads as f64).ceil(),
        seed: a.seed,
        updates: records.iter().filter_map(|r| r.updates).min(),
        result: json!({"seeds": seeds, "models": seeds.iter().map(|s| format!("critic-{s}.json")).collect::<Vec<_>>()}),
    })
}
