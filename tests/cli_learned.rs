//! `packline train` and the planners that use its model, end to end on a tiny budget.

use std::process::{Command, Output};

mod common;
use common::packline;

/// Asserts that a run succeeded, showing its stderr if not.
fn succeeded(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Writes `packline gen --preset PRESET --n N --seed SEED` to `dir/NAME` and returns its path.
fn generated(
    dir: &std::path::Path,
    name: &str,
    preset: &str,
    n: &str,
    seed: &str,
) -> std::path::PathBuf {
    let path = dir.join(name);
    let out = packline(&["gen", "--preset", preset, "--n", n, "--seed", seed]);
    succeeded(&out);
    std::fs::write(&path, &out.stdout).unwrap();
    path
}

/// Runs `packline eval ARGS --methods METHOD --threads 1 --placements DIR`, DIR a new folder of
/// `dir`, and returns the report and every placement the method made (`DIR/METHOD.csv`), the
/// finest record of what its search did.
fn eval_placing(dir: &std::path::Path, method: &str, args: &[&str]) -> (String, String) {
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let run = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let placed = dir.join(format!("placed-{run}"));
    let mut a = vec![
        "eval",
        "--methods",
        method,
        "--threads",
        "1",
        "--placements",
    ];
    a.push(placed.to_str().unwrap());
    a.extend_from_slice(args);
    let out = packline(&a);
    succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let row = std::fs::read_to_string(placed.join(format!("{method}.csv"))).unwrap();
    (text, row)
}

#[test]
fn train_then_evaluate_every_learned_and_search_planner() {
    let dir = tempfile::tempdir().unwrap();
    let stream = generated(dir.path(), "pct.csv", "pct-discrete", "600", "5");
    let model = dir.path().join("m.json");
    let s = stream.to_str().unwrap();
    let m = model.to_str().unwrap();
    let out = packline(&[
        "train",
        "--train",
        s,
        "--out",
        m,
        "--bin",
        "10x10x10",
        "--updates",
        "2",
        "--budget-s",
        "60",
        "--bc-episodes",
        "4",
        "--episodes-per-update",
        "4",
        "--seed",
        "2",
    ]);
    succeeded(&out);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("bc epoch") && log.contains("update    2/"),
        "{log}"
    );
    let curve = std::fs::read_to_string(dir.path().join("m.curve.csv")).unwrap();
    assert!(curve.starts_with("phase,update,elapsed_s,train_utilization"));
    assert!(curve.lines().count() >= 1 + 8 + 2);
    // The same seed and number of updates give the same model.
    let again = dir.path().join("m2.json");
    let out = packline(&[
        "train",
        "--train",
        s,
        "--out",
        again.to_str().unwrap(),
        "--bin",
        "10x10x10",
        "--updates",
        "2",
        "--budget-s",
        "60",
        "--bc-episodes",
        "4",
        "--episodes-per-update",
        "4",
        "--seed",
        "2",
    ]);
    assert!(out.status.success());
    let tensors = |p: &std::path::Path| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        v["tensors"].clone()
    };
    assert_eq!(tensors(&model), tensors(&again));

    // Fine-tune it with a moving average of the weights, then average the two (a model soup).
    let tuned = dir.path().join("tuned.json");
    let out = packline(&[
        "train",
        "--train",
        s,
        "--out",
        tuned.to_str().unwrap(),
        "--bin",
        "10x10x10",
        "--init",
        m,
        "--ema",
        "0.9",
        "--updates",
        "2",
        "--episodes-per-update",
        "4",
        "--seed",
        "3",
    ]);
    succeeded(&out);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("bc epoch"));
    let soup = dir.path().join("soup.json");
    let out = packline(&[
        "average",
        m,
        tuned.to_str().unwrap(),
        "--out",
        soup.to_str().unwrap(),
    ]);
    succeeded(&out);
    let (a, b, c) = (tensors(&model), tensors(&tuned), tensors(&soup));
    let first = |t: &serde_json::Value| t[0]["data"][0].as_f64().unwrap();
    assert!((first(&c) - (first(&a) + first(&b)) / 2.0).abs() < 1e-6);
    let out = packline(&[
        "train",
        "--train",
        s,
        "--out",
        tuned.to_str().unwrap(),
        "--ema",
        "1.5",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("below 1"));
    // Distil the fine-tuned model into the first (DAgger), before any PPO.
    let distilled = dir.path().join("distilled.json");
    let dagger = |teacher: Option<&str>, extra: &[&str]| {
        let mut args = vec![
            "train",
            "--train",
            s,
            "--out",
            distilled.to_str().unwrap(),
            "--bin",
            "10x10x10",
            "--init",
            m,
            "--dagger",
            "2",
            "--updates",
            "0",
            "--episodes-per-update",
            "4",
        ];
        if let Some(t) = teacher {
            args.extend_from_slice(&["--teacher", t]);
        }
        args.extend_from_slice(extra);
        packline(&args)
    };
    let out = dagger(Some(tuned.to_str().unwrap()), &[]);
    succeeded(&out);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("teacher (the pct model's policy") && log.contains("dagger    2/2"),
        "{log}"
    );
    // Expert iteration: MPC-3D-BP over the model teaches.
    let out = dagger(Some(tuned.to_str().unwrap()), &["--teacher-search", "8"]);
    succeeded(&out);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.contains("teacher (MPC-3D-BP (N = 4, n = 8) over the pct model")
            && log.contains("dagger    2/2"),
        "{log}"
    );
    let out = dagger(None, &[]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--dagger 2 needs --teacher MODEL"));
    let out = dagger(
        Some(concat!(env!("CARGO_MANIFEST_DIR"), "/models/default.json")),
        &[],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("was trained for a [94, 80, 160] bin"), "{err}");
    // The default model (another bin) is no kin of this one.
    let out = packline(&[
        "average",
        m,
        concat!(env!("CARGO_MANIFEST_DIR"), "/models/default.json"),
        "--out",
        soup.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("default.json: its bin differs"), "{err}");

    let methods = "policy,mpc,mpc-no-wsp,mpc-no-sapuct,mcts,random-walk,rtdp,bfs,policy-reorder";
    let json = dir.path().join("r.json");
    // Sequences of 150 of the stream in the 10³ bin.
    let sequences = |extra: &[&str]| {
        let mut args = vec![
            "eval", "--stream", s, "--bin", "10x10x10", "--window", "150", "--stride", "150",
        ];
        args.extend_from_slice(extra);
        packline(&args)
    };
    let out = sequences(&[
        "--limit",
        "2",
        "--methods",
        methods,
        "--model",
        soup.to_str().unwrap(),
        "--trials",
        "12",
        "--budget-ms",
        "30",
        // bfs is exhaustive: a small tree (10 + 10² + 10³ states per decision).
        "--candidate-cap",
        "10",
        "--lookahead",
        "3",
        "--json",
        json.to_str().unwrap(),
    ]);
    succeeded(&out);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let ms = v["methods"].as_array().unwrap();
    assert_eq!(ms.len(), 9);
    for r in ms {
        assert_eq!(r["violations"], 0, "{}", r["name"]);
        assert!(
            r["overall"]["items"].as_f64().unwrap() > 5.0,
            "{}",
            r["name"]
        );
    }
    // Without --train, Shift is measured against the model's training table (the one α uses);
    // --train F and --shift-from-stream say which table they used instead.
    let table = v["shift_table"].as_str().unwrap();
    assert!(
        table.starts_with("the model's training item types") && table.contains("soup.json"),
        "{table}"
    );
    // One sequence of the stream with the trained model: stdout of a run that must succeed.
    let one_window = |methods: &str, extra: &[&str]| {
        let mut args = vec!["--limit", "1", "--methods", methods, "--model", m];
        args.extend_from_slice(extra);
        let out = sequences(&args);
        succeeded(&out);
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let shift_line = |extra: &[&str]| {
        let text = one_window("policy", extra);
        text.lines()
            .find(|l| l.starts_with("Shift: "))
            .unwrap_or_else(|| panic!("{text}"))
            .to_string()
    };
    assert!(shift_line(&[]).contains("the model's training item types ("));
    assert!(shift_line(&["--train", s]).contains("the item types of --train"));
    assert!(shift_line(&["--shift-from-stream"]).contains("the evaluated stream's own item types"));
    // The leaf values of the MPC searches: the critic where the leaf stands, and the mix.
    for leaf in ["critic", "mix"] {
        assert!(one_window("mpc", &["--trials", "12", "--leaf", leaf]).contains("mpc "));
    }
    // The familiarity window w of α: any from 1 to 16 runs; 0 is refused by the flag's name.
    assert!(one_window("mpc", &["--trials", "12", "--alpha-window", "1"]).contains("mpc "));
    let out = packline(&["eval", "--stream", s, "--alpha-window", "0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--alpha-window") && err.contains("1 to 16"),
        "{err}"
    );
    let out = packline(&["eval", "--stream", s, "--methods", "mpc", "--leaf", "deep"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--leaf") && err.contains("rollout, critic, mix"),
        "{err}"
    );
    // bfs refuses a tree past its limit up front, and says how to shrink it.
    let out = packline(&[
        "eval",
        "--stream",
        s,
        "--bin",
        "10x10x10",
        "--methods",
        "bfs",
        "--model",
        m,
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`bfs` would build up to") && err.contains("--candidate-cap"),
        "{err}"
    );
    // policy-lookahead needs its own model.
    let out = packline(&[
        "eval",
        "--stream",
        s,
        "--bin",
        "10x10x10",
        "--methods",
        "policy-lookahead",
        "--model",
        m,
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lookahead-model"));
    // A broken model file is named.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"format\": \"x\"}").unwrap();
    let out = packline(&[
        "eval",
        "--stream",
        s,
        "--bin",
        "10x10x10",
        "--methods",
        "policy",
        "--model",
        bad.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.json"));
}

/// GOPT's planners with the shipped models: the compiled-in one on the cage, and the 10³ one
/// on its bin, where it refuses another bin unless asked.
#[test]
fn gopt_and_mpc_gopt_run_with_the_shipped_models() {
    let dir = tempfile::tempdir().unwrap();
    let jd = generated(dir.path(), "jd.csv", "jd-like", "300", "3");
    let out = packline(&[
        "eval",
        "--stream",
        jd.to_str().unwrap(),
        "--methods",
        "gopt,mpc-gopt",
        "--limit",
        "2",
        "--trials",
        "8",
    ]);
    succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("mpc-gopt") && text.contains("gopt"), "{text}");

    let pct = generated(dir.path(), "pct.csv", "pct-discrete", "300", "3");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/gopt-pct-discrete.json");
    let args = |bin: &'static str| {
        vec![
            "eval".to_string(),
            "--stream".into(),
            pct.to_str().unwrap().into(),
            "--bin".into(),
            bin.into(),
            "--window".into(),
            "150".into(),
            "--stride".into(),
            "150".into(),
            "--methods".into(),
            "gopt".into(),
            "--gopt-model".into(),
            model.into(),
        ]
    };
    let run = |a: Vec<String>| {
        Command::new(env!("CARGO_BIN_EXE_packline"))
            .args(a)
            .output()
            .unwrap()
    };
    succeeded(&run(args("10x10x10")));
    let other = run(args("12x12x12"));
    assert!(!other.status.success());
    assert!(
        String::from_utf8_lossy(&other.stderr).contains("--allow-other-bin"),
        "{}",
        String::from_utf8_lossy(&other.stderr)
    );
    let mut allowed = args("12x12x12");
    allowed.push("--allow-other-bin".into());
    succeeded(&run(allowed));
}

/// The compiled-in model's searches value their plan ends with the mean of the compiled-in
/// search critics: the same numbers as naming their files with --critic, others than the prior's
/// own critic (`--own-critic`, the paper's), and not on a bin they were not trained for.
#[test]
fn the_compiled_in_model_searches_with_the_compiled_in_search_critics() {
    let dir = tempfile::tempdir().unwrap();
    let jd = generated(dir.path(), "jd.csv", "jd-like", "160", "3");
    let critic = concat!(env!("CARGO_MANIFEST_DIR"), "/models/search-critic.json");
    let s14 = concat!(env!("CARGO_MANIFEST_DIR"), "/models/search-critic-s14.json");
    let s15 = concat!(env!("CARGO_MANIFEST_DIR"), "/models/search-critic-s15.json");
    // `trials`: `--trials` (`None`: the command names no budget).
    let eval_at = |trials: Option<&str>, extra: &[&str]| {
        let mut a = vec![
            "--stream",
            jd.to_str().unwrap(),
            "--window",
            "60",
            "--limit",
            "4",
        ];
        if let Some(t) = trials {
            a.extend_from_slice(&["--trials", t]);
        }
        a.extend_from_slice(extra);
        let (text, row) = eval_placing(dir.path(), "mpc", &a);
        assert!(row.lines().count() > 100, "{row}");
        (text, row)
    };
    let eval = |extra: &[&str]| eval_at(Some("16"), extra);
    let (default, row) = eval(&[]);
    assert!(
        default.contains(
            "valued by the mean of models/search-critic.json, \
             models/search-critic-s14.json, models/search-critic-s15.json, compiled in"
        ),
        "{default}"
    );
    let (named, named_row) = eval(&["--critic", critic, "--critic", s14, "--critic", s15]);
    assert!(named.contains("valued by") && named.contains("search-critic-s15.json"));
    assert!(row == named_row, "{default}\n{named}");
    // One of the three alone is another value.
    let (_, one_row) = eval(&["--critic", critic]);
    assert!(row != one_row, "{default}");
    let (own, own_row) = eval(&["--own-critic"]);
    assert!(own.contains("valued by the prior's own critic"), "{own}");
    assert!(row != own_row, "{default}\n{own}");
    // --own-critic and --critic say opposite things.
    let out = packline(&[
        "eval",
        "--stream",
        jd.to_str().unwrap(),
        "--own-critic",
        "--critic",
        critic,
    ]);
    assert_eq!(out.status.code(), Some(2));
    // Without --model the compiled-in set runs: the repository's models/default-set.json, its
    // trials and plan end too.
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/models/default-set.json");
    let (untold, untold_row) = eval_at(None, &[]);
    let (_, shipped_row) = eval_at(None, &["--model", shipped]);
    assert!(untold_row == shipped_row, "{untold}");
    let shipped: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shipped).unwrap()).unwrap();
    if let Some(k) = shipped["plan_end"]["forecast"].as_u64() {
        assert!(untold.contains(&format!("--forecast {k} ")), "{untold}");
    }
    // A model set names a prior and its critics; paths are relative to the set's folder. The
    // same three beside the same prior, with the compiled-in set's plan end, are the
    // compiled-in default's numbers.
    std::fs::copy(critic, dir.path().join("c13.json")).unwrap();
    let prior = concat!(env!("CARGO_MANIFEST_DIR"), "/models/default.json");
    let set_at = |name: &str, critics: &[&str], trials: Option<u32>| {
        let path = dir.path().join(name);
        let mut body = serde_json::json!({
            "format": "packline-model-set/1",
            "prior": prior,
            "critics": critics,
        });
        if let Some(end) = shipped.get("plan_end") {
            body["plan_end"] = end.clone();
        }
        if let Some(t) = trials {
            body["trials"] = t.into();
        }
        std::fs::write(&path, body.to_string()).unwrap();
        path.to_str().unwrap().to_string()
    };
    let set = |name: &str, critics: &[&str]| set_at(name, critics, None);
    let three = set("set.json", &["c13.json", s14, s15]);
    let (from_set, set_row) = eval(&["--model", &three]);
    assert!(row == set_row, "{default}\n{from_set}");
    assert!(
        from_set.contains("c13.json, ") && from_set.contains("(model set "),
        "{from_set}"
    );
    let (set_own, set_own_row) = eval(&["--model", &three, "--own-critic"]);
    assert!(
        set_own.contains("valued by the prior's own critic"),
        "{set_own}"
    );
    assert!(own_row == set_own_row, "{own}\n{set_own}");
    // A set's trials run where the command names no budget, and `--trials` overrides them.
    let three_at_8 = set_at("set8.json", &["c13.json", s14, s15], Some(8));
    let (at_8, at_8_row) = eval_at(None, &["--model", &three_at_8]);
    let (_, named_8_row) = eval_at(Some("8"), &["--model", &three]);
    assert!(at_8_row == named_8_row, "{at_8}");
    assert!(at_8_row != set_row, "8 trials place as 16 did: {at_8}");
    let (_, overridden_row) = eval(&["--model", &three_at_8]);
    assert!(
        overridden_row == set_row,
        "--trials 16 did not override the set's 8"
    );
    // A set without critics (nor anything else), one whose critic packs another bin, and one
    // that asks for no trials are refused by field.
    let bare_set = dir.path().join("none.json");
    let body = serde_json::json!({"format": "packline-model-set/1", "prior": prior});
    std::fs::write(&bare_set, body.to_string()).unwrap();
    let bare_set = bare_set.to_str().unwrap().to_string();
    let pct_model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/pct-discrete.json");
    for (bad, field) in [
        (bare_set, "field `critics`"),
        (set("other.json", &[s14, pct_model]), "field `critics[1]`"),
        (set_at("zero.json", &[s14], Some(0)), "field `trials`"),
    ] {
        let jd = jd.to_str().unwrap();
        let out = packline(&["eval", "--stream", jd, "--methods", "mpc", "--model", &bad]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(field), "{err}");
        assert!(err.contains(&bad), "the error names the set's file: {err}");
    }
    // On another bin the compiled-in critic stays out (the prior there is the user's).
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/pct-discrete.json");
    let pct = generated(dir.path(), "pct.csv", "pct-discrete", "40", "3");
    let out = packline(&[
        "eval",
        "--stream",
        pct.to_str().unwrap(),
        "--bin",
        "10x10x10",
        "--window",
        "20",
        "--methods",
        "mpc",
        "--model",
        model,
        "--trials",
        "8",
    ]);
    succeeded(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("valued by the prior's own critic"));
}

/// A model set may carry the settings its search was measured with, as `models/pct-set.json`
/// carries PCT's (`mix` with 32 continuations over GOPT's prior): its GOPT prior and its plan
/// end run where the command names none, each flag given overrides its field, the report and a
/// recording say which ran, and a wrong field is refused by name.
#[test]
fn a_model_sets_gopt_prior_and_plan_end_run_unless_a_flag_says_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let pct = generated(dir.path(), "pct.csv", "pct-discrete", "40", "3");
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/models");
    let prior = format!("{models}/pct-discrete.json");
    let gopt = format!("{models}/gopt-pct-discrete.json");
    let set_with = |name: &str, extra: serde_json::Value| {
        let path = dir.path().join(name);
        let mut body = serde_json::json!({"format": "packline-model-set/1", "prior": prior});
        for (k, v) in extra.as_object().unwrap() {
            body[k] = v.clone();
        }
        std::fs::write(&path, body.to_string()).unwrap();
        path.to_str().unwrap().to_string()
    };
    let set = set_with(
        "set.json",
        serde_json::json!({"gopt": gopt, "plan_end": {"plan_end": "mix", "mix_samples": 3}}),
    );
    let eval = |extra: &[&str]| {
        let mut a = vec!["--stream", pct.to_str().unwrap(), "--bin", "10x10x10"];
        a.extend_from_slice(&["--window", "20", "--limit", "2", "--trials", "8"]);
        a.extend_from_slice(extra);
        eval_placing(dir.path(), "mpc-gopt", &a)
    };
    let (from_set, set_row) = eval(&["--model", &set]);
    assert!(
        from_set.contains("--plan-end mix --forecast 4 --mix-samples 3 --end-moves 1"),
        "{from_set}"
    );
    // The same search named by flags, with `S` continuations.
    let by_flags = |samples: &str| {
        eval(&[
            "--model",
            &prior,
            "--gopt-model",
            &gopt,
            "--plan-end",
            "mix",
            "--mix-samples",
            samples,
        ])
        .1
    };
    let flags_row = by_flags("3");
    assert!(
        set_row == flags_row,
        "the set's settings are not the flags'"
    );
    // Without them the search is another one (the compiled-in GOPT prior is for another bin, so
    // the set's own prior is named, and the plan end is the default).
    let (plain, plain_row) = eval(&["--model", &prior, "--gopt-model", &gopt]);
    assert!(
        plain.contains("--plan-end run --forecast 4 --mix-samples 4"),
        "{plain}"
    );
    assert!(plain_row != set_row, "the set's plan end changed nothing");
    // A flag overrides its field and leaves the set's others.
    let (over, over_row) = eval(&["--model", &set, "--mix-samples", "2"]);
    assert!(
        over.contains("--plan-end mix --forecast 4 --mix-samples 2"),
        "{over}"
    );
    assert!(over_row == by_flags("2") && over_row != set_row);
    // `run` logs the plan end it ran, the set's.
    let log = dir.path().join("line.mcap");
    let out = packline(&[
        "run",
        "--stream",
        pct.to_str().unwrap(),
        "--bin",
        "10x10x10",
        "--planner",
        "mpc-gopt",
        "--trials",
        "4",
        "--model",
        &set,
        "--record",
        log.to_str().unwrap(),
    ]);
    succeeded(&out);
    let contents = packline::record::read_log(&log).unwrap();
    let config = contents.config().unwrap();
    assert_eq!(
        (config["plan_end"].as_str(), config["mix_samples"].as_u64()),
        (Some("mix"), Some(3)),
        "{config}"
    );
    // Wrong fields are refused by name, with the set's file.
    for (bad, field) in [
        (
            set_with(
                "e1.json",
                serde_json::json!({"plan_end": {"plan_end": "soon"}}),
            ),
            "field `plan_end`",
        ),
        (
            set_with(
                "e2.json",
                serde_json::json!({"plan_end": {"mix_samples": 0}}),
            ),
            "field `mix_samples`",
        ),
        (
            set_with("e3.json", serde_json::json!({"plan_end": {"samples": 3}})),
            "unknown field `samples`",
        ),
        (
            set_with("e4.json", serde_json::json!({"gopt": prior})),
            "field `gopt`",
        ),
    ] {
        let pct = pct.to_str().unwrap();
        let out = packline(&[
            "eval",
            "--stream",
            pct,
            "--bin",
            "10x10x10",
            "--methods",
            "mpc-gopt",
            "--model",
            &bad,
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(field), "{err}");
        assert!(err.contains(&bad), "the error names the set's file: {err}");
    }
}
