//! Stage (d) of `packline fit`: the report on the sealed tail, run once.

use super::*;

/// Stage (d): the report on the sealed tail, run once.
pub(super) fn stage_report(f: &mut Fit, a: &FitArgs) -> Result<()> {
    if f.resumed("report") {
        return Ok(());
    }
    let t0 = Instant::now();
    let settings = f
        .done("settings")
        .ok_or_else(|| anyhow!("stage settings not done"))?;
    let prior = f
        .done("prior")
        .ok_or_else(|| anyhow!("stage prior not done"))?;
    let chosen: Measured = serde_json::from_value(settings.result["chosen"].clone())?;
    let dev: Vec<MethodLine> = serde_json::from_value(prior.result["dev"].clone())?;
    // Plan the windows: each method's seconds a window on dev, against the time left.
    let left = f.left_s().max(f.budget_s * 0.1);
    let per_window: f64 = dev
        .iter()
        .map(|m| m.ms * m.items.max(1.0) / 1e3)
        .sum::<f64>()
        + chosen.ms_median * chosen.items.max(1.0) / 1e3;
    let sealed_parcels = f
        .done("split")
        .and_then(|s| s.result["parts"][2]["parcels"].as_u64())
        .unwrap_or(0) as usize;
    let all = packline::eval::window_starts(sealed_parcels, a.window, 1, None).len();
    let [lo, hi] = f.plan.report_windows;
    let fit_in = ((left * 0.7 * f.threads as f64) / per_window.max(1e-6)) as usize;
    let windows = fit_in.clamp(lo, hi).min(all.max(1));
    if fit_in < lo {
        f.cut_by_budget = true;
    }
    let mut methods: Vec<&str> = HEURISTICS.to_vec();
    methods.extend(["policy", "policy-reorder", "mpc"]);
    let rest = {
        let mut v = windows_flags(a, windows);
        v.extend(flags(&["--per-window", "report-windows.csv"]));
        v
    };
    let args = f.eval_args(
        "sealed",
        &methods,
        &flags(&["--model", "set.json"]),
        &rest,
        "report.json",
    );
    let mut p = Progress::new("report", 1 + f.plan.ladder.len() as u64);
    let wall = f.run(
        "report",
        &[f.job("report", args.clone(), f.threads, None)],
        &mut p,
    )?;
    let mut commands = vec![Fit::command_line(&args)];
    let (lines, nwin) = read_report(&f.dir.join("report.json"))?;
    // The time curve: mpc at the ladder's rungs below the chosen trials, as time allows.
    let mut curve = Vec::new();
    for (k, &n) in f.plan.ladder.iter().enumerate() {
        if n >= chosen.candidate.trials {
            break;
        }
        let share = n as f64 / chosen.candidate.trials as f64;
        if f.left_s() < wall * share * 1.2 {
            break;
        }
        let c = Candidate {
            trials: n,
            ..chosen.candidate.clone()
        };
        let mut r = windows_flags(a, windows);
        r.extend(c.flags());
        let out = format!("marks/sealed-mpc-{n}.json");
        let args = f.eval_args(
            "sealed",
            &["mpc"],
            &flags(&["--model", "set.json"]),
            &r,
            &out,
        );
        f.run(
            "report",
            &[f.job(&format!("sealed-mpc-{n}"), args.clone(), f.threads, None)],
            &mut p,
        )?;
        p.set(k as u64 + 2);
        commands.push(Fit::command_line(&args));
        if let Some(m) = read_report(&f.dir.join(&out))?
            .0
            .into_iter()
            .find(|m| m.name == "mpc")
        {
            curve.push((n, m));
        }
    }
    p.finish(t0.elapsed().as_secs_f64());
    let windows_csv = read_per_window(&f.dir.join("report-windows.csv"))?;
    let rec = StageRecord {
        name: "report".into(),
        commands,
        wall_s: t0.elapsed().as_secs_f64(),
        seed: a.seed,
        updates: None,
        result: json!({"windows": nwin}),
    };
    let stages: Vec<StageRecord> = ["split", "prior", "critics", "settings"]
        .iter()
        .filter_map(|s| f.done(s))
        .chain(std::iter::once(rec.clone()))
        .collect();
    let md = super::markdown::markdown(&super::markdown::Inputs {
        log: &a.log,
        setting: &a.pack.setting.to_string(),
        bin: &a.pack.bin.to_string(),
        lookahead: a.lookahead,
        window: a.window,
        sealed: &lines,
        windows: &windows_csv,
        curve: &curve,
        chosen: &chosen,
        settings: &settings,
        prior: &prior,
        stages: &stages,
        cut_by_budget: f.cut_by_budget,
        decision_ms: a.trials.is_none().then_some(a.decision_ms),
    });
    std::fs::write(f.dir.join("report.md"), md)?;
    std::fs::write(
        f.dir.join("report.svg"),
        super::markdown::svg(&lines, &curve, &a.pack.setting.to_string()),
    )?;
    f.mark(&rec)
}

/// `report-windows.csv`: per method, its utilization by window start, in window order.
pub(crate) type PerWindow = Vec<(String, Vec<(usize, f64)>)>;

pub(super) fn read_per_window(path: &Path) -> Result<PerWindow> {
    let mut rdr =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out: PerWindow = Vec::new();
    for r in rdr.records() {
        let r = r.with_context(|| format!("reading {}", path.display()))?;
        let (m, w, u) = (
            r.get(0).unwrap_or(""),
            r.get(1).unwrap_or("0"),
            r.get(3).unwrap_or("0"),
        );
        let w: usize = w
            .parse()
            .with_context(|| format!("{}: field `window`", path.display()))?;
        let u: f64 = u
            .parse()
            .with_context(|| format!("{}: field `utilization`", path.display()))?;
        match out.iter_mut().find(|(n, _)| n == m) {
            Some((_, v)) => v.push((w, u)),
            None => out.push((m.to_string(), vec![(w, u)])),
        }
    }
    Ok(out)
}
