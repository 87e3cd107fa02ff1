//! Stage (c) of `packline fit`: the search settings, chosen on dev alone.

use super::*;

/// A search configuration stage (c) tries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Candidate {
    pub(crate) plan_end: String,
    pub(crate) forecast: usize,
    pub(crate) lambda: Option<f64>,
    pub(crate) trials: u32,
}

impl Candidate {
    pub(super) fn flags(&self) -> Vec<String> {
        let mut v = flags(&[
            "--plan-end",
            &self.plan_end,
            "--forecast",
            &self.forecast.to_string(),
            "--trials",
            &self.trials.to_string(),
        ]);
        if let Some(l) = self.lambda {
            v.extend(flags(&["--lambda", &l.to_string()]));
        }
        v
    }

    pub(super) fn label(&self) -> String {
        format!(
            "{}-k{}-l{}-t{}",
            self.plan_end,
            self.forecast,
            self.lambda.map_or("d".into(), |l| l.to_string()),
            self.trials
        )
    }
}

/// One candidate measured on dev.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct Measured {
    pub(crate) candidate: Candidate,
    pub(crate) utilization: f64,
    pub(crate) ms_median: f64,
    pub(crate) items: f64,
    pub(crate) fits_time: bool,
}

pub(super) fn critic_models(f: &Fit, a: &FitArgs) -> Vec<String> {
    let mut v = flags(&["--model", "prior.json"]);
    for k in 0..f.plan.critics {
        v.extend(flags(&[
            "--critic",
            &format!("critic-{}.json", critic_seed(a, k)),
        ]));
    }
    v
}

/// Stage (c)'s runs on dev: each candidate measured once.
struct DevRuns {
    measured: Vec<Measured>,
    commands: Vec<String>,
    step: u64,
    p: Progress,
    rest: Vec<String>,
    models: Vec<String>,
    timed: bool,
    limit_ms: f64,
}

impl DevRuns {
    fn measure(&mut self, f: &mut Fit, c: &Candidate) -> Result<Measured> {
        if let Some(m) = self.measured.iter().find(|m| m.candidate == *c) {
            return Ok(m.clone());
        }
        let out = format!("marks/dev-{}.json", c.label());
        let mut r = self.rest.clone();
        r.extend(c.flags());
        let args = f.eval_args("dev", &["mpc"], &self.models, &r, &out);
        let job = f.job(&format!("dev-{}", c.label()), args.clone(), f.threads, None);
        f.run("settings", &[job], &mut self.p)?;
        self.step += 1;
        self.p.set(self.step);
        self.commands.push(Fit::command_line(&args));
        let (lines, _) = read_report(&f.dir.join(&out))?;
        let m = lines
            .iter()
            .find(|m| m.name == "mpc")
            .ok_or_else(|| anyhow!("{out}: no mpc line"))?;
        let got = Measured {
            candidate: c.clone(),
            utilization: m.utilization,
            ms_median: m.ms,
            items: m.items,
            fits_time: !self.timed || m.ms <= self.limit_ms,
        };
        self.measured.push(got.clone());
        Ok(got)
    }
}

/// Stage (c): the search settings, chosen on dev alone.
pub(super) fn stage_settings(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("settings") {
        return Ok(());
    }
    let t0 = Instant::now();
    let budget = f.budget_s * f.plan.shares[2];
    let models = critic_models(f, a);
    let limit_ms = a.decision_ms * 0.8;
    let timed = a.trials.is_none();
    let rest = windows_flags(a, f.plan.dev_windows);
    let mut skipped = Vec::new();
    let steps = 4 + 2 + f.plan.ladder.len() as u64;
    let mut dev = DevRuns {
        measured: Vec::new(),
        commands: Vec::new(),
        step: 0,
        p: Progress::new("settings", steps),
        rest,
        models,
        timed,
        limit_ms,
    };
    let better = |x: &Measured, best: &Measured| x.utilization > best.utilization;
    // 1. The plan end (and its forecast K), at the selection's trials.
    let t = f.plan.select_trials;
    let ends = [("run", 4), ("run", 8), ("forecast", 4), ("paper", 4)];
    let mut best: Option<Measured> = None;
    for (e, k) in ends {
        if best.is_some() && t0.elapsed().as_secs_f64() > budget * 0.5 {
            skipped.push(format!(
                "--plan-end {e} --forecast {k}: the stage's time was spent"
            ));
            f.cut_by_budget = true;
            continue;
        }
        let c = Candidate {
            plan_end: e.into(),
            forecast: k,
            lambda: None,
            trials: t,
        };
        let m = dev.measure(f, &c)?;
        if best.as_ref().is_none_or(|b| better(&m, b)) {
            best = Some(m);
        }
    }
    let mut best = best.expect("a plan end measured");
    // 2. λ, the wasted-space penalty's weight, about the setting's default.
    let default_lambda = packline::planner::SearchOptions::for_setting(a.pack.setting).lambda;
    for l in [default_lambda * 0.5, default_lambda * 2.0] {
        if t0.elapsed().as_secs_f64() > budget * 0.6 {
            skipped.push(format!("--lambda {l}: the stage's time was spent"));
            f.cut_by_budget = true;
            continue;
        }
        let c = Candidate {
            lambda: Some(l),
            ..best.candidate.clone()
        };
        let m = dev.measure(f, &c)?;
        if better(&m, &best) {
            best = m;
        }
    }
    // 3. The trials: the ladder, up to the line's time (or the --trials given).
    let mut chosen: Option<Measured> = None;
    for n in f.plan.ladder.clone() {
        let c = Candidate {
            trials: n,
            ..best.candidate.clone()
        };
        // The cost of this rung, from the last one's (time grows with the trials).
        let last = dev
            .measured
            .iter()
            .filter(|m| m.candidate.trials < n && m.candidate.plan_end == c.plan_end)
            .max_by_key(|m| m.candidate.trials);
        if let Some(l) = last
            && timed
            && l.ms_median * (n as f64 / l.candidate.trials as f64) > limit_ms * 2.0
        {
            skipped.push(format!(
                "--trials {n}: past the line's time (from {} trials' {:.1} ms)",
                l.candidate.trials, l.ms_median
            ));
            break;
        }
        if chosen.is_some() && t0.elapsed().as_secs_f64() > budget {
            skipped.push(format!("--trials {n}: the stage's time was spent"));
            f.cut_by_budget = true;
            break;
        }
        let m = dev.measure(f, &c)?;
        if !m.fits_time {
            skipped.push(format!(
                "--trials {n}: {:.1} ms a decision, past {limit_ms:.1}",
                m.ms_median
            ));
            break;
        }
        if chosen
            .as_ref()
            .is_none_or(|b| m.utilization > b.utilization)
        {
            chosen = Some(m);
        }
    }
    let chosen = match chosen {
        Some(c) => c,
        None => {
            // Not even the first rung fits: the fewest trials, said in the report.
            skipped.push("even the fewest trials are past the line's time".into());
            dev.measured
                .iter()
                .filter(|m| m.candidate.plan_end == best.candidate.plan_end)
                .min_by_key(|m| m.candidate.trials)
                .cloned()
                .unwrap_or(best.clone())
        }
    };
    let DevRuns {
        measured,
        commands,
        p,
        ..
    } = dev;
    p.finish(t0.elapsed().as_secs_f64());
    let critics: Vec<String> = (0..f.plan.critics)
        .map(|k| format!("critic-{}.json", critic_seed(a, k)))
        .collect();
    let c = &chosen.candidate;
    let mut set = json!({
        "format": packline::policy::SET_FORMAT,
        "prior": "prior.json",
        "critics": critics,
        "trials": c.trials,
        "plan_end": {"plan_end": c.plan_end, "forecast": c.forecast},
    });
    if let Some(l) = c.lambda {
        set["lambda"] = json!(l);
    }
    write_atomic(
        &f.dir.join("set.json"),
        &(serde_json::to_string_pretty(&set)? + "\n"),
    )?;
    f.mark(&StageRecord {
        name: "settings".into(),
        commands,
        wall_s: t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: None,
        result: json!({
            "chosen": chosen,
            "measured": measured,
            "skipped": skipped,
            "timed": timed,
            "decision_ms": a.decision_ms,
            "limit_ms": limit_ms,
            "reproduce": format!("--trials {} (the plan end and λ are chosen at {} trials, untimed)", c.trials, f.plan.select_trials),
        }),
    })
}
