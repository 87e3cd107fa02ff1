//! `packline gen` and `packline eval` as a user runs them.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::packline;

fn gen_stream(dir: &Path, preset: &str, n: usize, seed: u64) -> PathBuf {
    let out = packline(&[
        "gen",
        "--preset",
        preset,
        "--n",
        &n.to_string(),
        "--seed",
        &seed.to_string(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = dir.join(format!("{preset}-{seed}.csv"));
    std::fs::write(&path, &out.stdout).unwrap();
    path
}

/// `packline eval --stream stream`, then `flags`, then `extra`.
fn eval_with(stream: &Path, flags: &[&str], extra: &[&str]) -> Output {
    let mut args = vec!["eval", "--stream", stream.to_str().unwrap()];
    args.extend_from_slice(flags);
    args.extend_from_slice(extra);
    packline(&args)
}

/// `packline eval` on `stream` cut into sequences of 150 for the 10³ bin, as the PCT benchmark
/// is, with `extra` flags.
fn eval_sequences(stream: &Path, extra: &[&str]) -> Output {
    let pct = ["--bin", "10x10x10", "--window", "150", "--stride", "150"];
    eval_with(stream, &pct, extra)
}

fn json_without_timing(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for m in v["methods"].as_array_mut().unwrap() {
        m.as_object_mut().unwrap().remove("ms_per_decision");
    }
    v
}

const HEURISTICS: &str = "lsah,onlinebph,macs,dbl,hm,br-rule,random,first-fit";

#[test]
fn gen_is_deterministic() {
    let a = packline(&["gen", "--preset", "jd-like", "--n", "300", "--seed", "4"]);
    let b = packline(&["gen", "--preset", "jd-like", "--n", "300", "--seed", "4"]);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    assert_eq!(String::from_utf8_lossy(&a.stdout).lines().count(), 301);
}

#[test]
fn eval_gives_identical_json_with_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let stream = gen_stream(dir.path(), "jd-like", 400, 9);
    for setting in ["virtual", "realistic"] {
        let mut runs = Vec::new();
        for threads in ["1", "2"] {
            let json = dir.path().join(format!("{setting}-{threads}.json"));
            let out = packline(&[
                "eval",
                "--stream",
                stream.to_str().unwrap(),
                "--methods",
                HEURISTICS,
                "--window",
                "60",
                "--stride",
                "7",
                "--setting",
                setting,
                "--seed",
                "3",
                "--threads",
                threads,
                "--json",
                json.to_str().unwrap(),
            ]);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            runs.push(json_without_timing(&json));
        }
        assert_eq!(runs[0], runs[1], "{setting}");
        let v = &runs[0];
        assert_eq!(v["setting"], setting);
        assert_eq!(v["bin"], serde_json::json!([94, 80, 160]));
        let methods = v["methods"].as_array().unwrap();
        assert_eq!(methods.len(), 8);
        for m in methods {
            assert_eq!(m["violations"], 0, "{}", m["name"]);
            let u = m["overall"]["utilization"].as_f64().unwrap();
            assert!(u > 0.1 && u < 1.0, "{} {u}", m["name"]);
            assert!(m["shift"]["bins"].as_u64().unwrap() >= 1);
        }
    }
}

#[test]
fn placements_files_let_anyone_check_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let stream = gen_stream(dir.path(), "pct-discrete", 600, 2);
    let places = dir.path().join("placements");
    let out = eval_sequences(
        &stream,
        &[
            "--methods",
            HEURISTICS,
            "--placements",
            places.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("4 windows"), "{table}");
    for name in HEURISTICS.split(',') {
        let csv = std::fs::read_to_string(places.join(format!("{name}.csv"))).unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some("window,parcel_id,x,y,z,dx,dy,dz"));
        // Our own check, from the file alone: boxes of one window stay in the bin and never overlap.
        let mut by_window: std::collections::BTreeMap<u32, Vec<[u32; 6]>> = Default::default();
        for l in lines {
            let f: Vec<u32> = l.split(',').map(|s| s.parse().unwrap()).collect();
            by_window
                .entry(f[0])
                .or_default()
                .push([f[2], f[3], f[4], f[5], f[6], f[7]]);
        }
        assert_eq!(by_window.len(), 4, "{name}");
        for boxes in by_window.values() {
            for (i, a) in boxes.iter().enumerate() {
                assert!(a[0] + a[3] <= 10 && a[1] + a[4] <= 10 && a[2] + a[5] <= 10);
                for b in &boxes[..i] {
                    let apart = (0..3).any(|k| a[k] + a[k + 3] <= b[k] || b[k] + b[k + 3] <= a[k]);
                    assert!(apart, "{name}: {a:?} overlaps {b:?}");
                }
            }
        }
    }
}

#[test]
fn per_window_rows_and_the_paired_comparison_agree_with_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let stream = gen_stream(dir.path(), "pct-discrete", 1500, 3);
    let rows = dir.path().join("windows.csv");
    let json = dir.path().join("r.json");
    let run = |extra: &[&str]| {
        let mut args = vec!["--train", stream.to_str().unwrap()];
        args.extend_from_slice(extra);
        eval_sequences(&stream, &args)
    };
    let out = run(&[
        "--methods",
        "dbl,lsah,macs",
        "--against",
        "dbl",
        "--per-window",
        rows.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("relative to dbl"), "{table}");
    // One row per method and window; the means of the rows are the table's.
    let text = std::fs::read_to_string(&rows).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("method,window,shift,utilization,items,bound")
    );
    let mut util: std::collections::BTreeMap<&str, (Vec<f64>, Vec<f64>)> = Default::default();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let u: f64 = f[3].parse().unwrap();
        let e = util.entry(f[0]).or_default();
        e.0.push(u);
        if f[2] == "true" {
            e.1.push(u);
        }
    }
    assert_eq!(util.len(), 3);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    for m in v["methods"].as_array().unwrap() {
        let (all, shift) = &util[m["name"].as_str().unwrap()];
        assert_eq!(all.len(), 10);
        assert_eq!(shift.len(), 2);
        let table_mean = m["overall"]["utilization"].as_f64().unwrap();
        assert!((mean(all) - table_mean).abs() < 1e-5);
    }
    // The comparison: each other method against dbl, its gain the ratio of the means, inside
    // its interval, and windows ahead and behind counted from the rows.
    let paired = v["paired"].as_array().unwrap();
    assert_eq!(paired.len(), 2);
    for p in paired {
        assert_eq!(p["against"], "dbl");
        let (m, r) = (&util[p["method"].as_str().unwrap()].0, &util["dbl"].0);
        let g = &p["overall"];
        let rel = g["relative"].as_f64().unwrap();
        assert!((rel - (mean(m) / mean(r) - 1.0)).abs() < 1e-4, "{g}");
        assert!(g["low"].as_f64().unwrap() <= rel && rel <= g["high"].as_f64().unwrap());
        let ahead = m.iter().zip(r).filter(|(a, b)| a > b).count();
        assert_eq!(g["ahead"].as_u64().unwrap() as usize, ahead);
        // Resampled in blocks of windows that share parcels: the blocks are counted.
        let blocks = g["blocks"].as_u64().unwrap();
        assert!((1..=10).contains(&blocks), "{g}");
        assert_eq!(p["blocks"].as_u64().unwrap(), blocks);
        assert!(p["block_parcels"].as_u64().unwrap() >= 1);
    }
    // A reference that is not run is refused before any work.
    let out = run(&["--methods", "dbl,lsah", "--against", "policy"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--against policy") && err.contains("dbl,lsah"),
        "{err}"
    );
}

#[test]
fn a_report_that_cannot_be_written_is_an_error_naming_its_path() {
    if !Path::new("/dev/full").exists() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let s = gen_stream(dir.path(), "pct-discrete", 300, 3);
    let out = eval_sequences(&s, &["--methods", "dbl", "--json", "/dev/full"]);
    assert_eq!(out.status.code(), Some(1), "a full disk is not a success");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("writing /dev/full"), "{err}");
}

#[test]
fn bad_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "length,width,height\n10,10,10\n10,abc,10\n").unwrap();
    let out = packline(&[
        "eval",
        "--stream",
        bad.to_str().unwrap(),
        "--methods",
        "dbl",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.csv:3: column `width`: `abc` is not a number"),
        "{err}"
    );

    std::fs::write(&bad, "length,width,height\n10,10,10\n200,10,10\n").unwrap();
    let out = packline(&[
        "eval",
        "--stream",
        bad.to_str().unwrap(),
        "--methods",
        "dbl",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.csv:3: parcel 1 (200x10x10 cells) does not fit the bin"),
        "{err}"
    );
    // With --skip-bad-rows it is reported and the rest is evaluated.
    let out = packline(&[
        "eval",
        "--stream",
        bad.to_str().unwrap(),
        "--methods",
        "dbl",
        "--skip-bad-rows",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 oversized parcels skipped"));

    let good = gen_stream(dir.path(), "pct-discrete", 50, 1);
    let out = packline(&[
        "eval",
        "--stream",
        good.to_str().unwrap(),
        "--methods",
        "dbl,nope",
        "--bin",
        "10x10x10",
    ]);
    // A usage error, named as clap names it, while the flags are parsed.
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("invalid value 'nope' for '--methods"), "{err}");
    // The message lists every planner of the PlannerKind table, the searches included.
    let known = err
        .split("[possible values: ")
        .nth(1)
        .and_then(|s| s.split(']').next())
        .unwrap_or_default();
    let names: Vec<&str> = known.split(", ").collect();
    assert_eq!(names.len(), 20, "{err}");
    for name in [
        "bfs",
        "random-walk",
        "rtdp",
        "policy-reorder",
        "mpc-gopt",
        "gopt",
    ] {
        assert!(names.contains(&name), "{name} missing: {err}");
    }
    let out = packline(&[
        "eval",
        "--stream",
        good.to_str().unwrap(),
        "--methods",
        "dbl",
        "--bin",
        "10x0x10",
    ]);
    assert!(!out.status.success());
    let out = packline(&["eval", "--stream", "/nonexistent.csv", "--methods", "dbl"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.csv"));
    // The Realistic setting needs room for the gripper.
    let out = packline(&[
        "eval",
        "--stream",
        good.to_str().unwrap(),
        "--methods",
        "dbl",
        "--bin",
        "10x10x10",
        "--setting",
        "realistic",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("gripper"));
}

/// `--keep-visits` counts the kept subtree's visits towards the trials, so a search runs
/// fewer new trials per decision on average than the `--trials` it is given (at least a
/// quarter of them); it cannot be asked for without reuse.
#[test]
fn kept_visits_run_fewer_new_trials_per_decision() {
    let dir = tempfile::tempdir().unwrap();
    let stream = gen_stream(dir.path(), "jd-like", 60, 3);
    let eval = |extra: &[&str]| eval_with(&stream, &["--window", "30"], extra);
    let trials_per_decision = |extra: &[&str]| {
        let json = dir.path().join("k.json");
        let mut args = vec![
            "--methods",
            "mpc",
            "--trials",
            "24",
            "--limit",
            "1",
            "--json",
            json.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = eval(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        v["methods"][0]["trials_per_decision"].as_f64().unwrap()
    };
    let all = trials_per_decision(&[]);
    let kept = trials_per_decision(&["--keep-visits"]);
    // Without it a decision runs its 24 (fewer only where the queue's last parcels leave no
    // more to search).
    assert!(all > 20.0 && all <= 24.0, "{all}");
    assert!(kept >= 6.0 && kept < all - 2.0, "{kept} against {all}");
    let out = eval(&["--methods", "mpc", "--keep-visits", "--no-reuse"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--no-reuse"));
}

#[test]
fn eval_pareto_sweeps_the_searches_over_time_and_draws_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let stream = gen_stream(dir.path(), "jd-like", 120, 3);
    let svg = dir.path().join("pareto.svg");
    let json = dir.path().join("pareto.json");
    let out = eval_with(
        &stream,
        // Five windows in five blocks: enough for a paired interval.
        &[
            "--methods",
            "policy,policy-reorder,mpc",
            "--window",
            "20",
            "--limit",
            "5",
        ],
        &[
            "--pareto",
            "1,4",
            "--pareto-svg",
            svg.to_str().unwrap(),
            "--pareto-json",
            json.to_str().unwrap(),
            "--threads",
            "1",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("time sweep"), "{text}");
    // The method table counts the plan ends each decision valued.
    assert!(
        text.lines()
            .any(|l| l.starts_with("method") && l.contains("ends"))
    );
    let figure = std::fs::read_to_string(&svg).unwrap();
    assert!(figure.starts_with("<svg") && figure.contains("policy-reorder"));
    let sweep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let steps = sweep[0]["steps"].as_array().unwrap();
    assert_eq!(sweep[0]["method"], "mpc");
    assert_eq!(steps.len(), 2);
    assert_eq!(steps[0]["budget_ms"], 1.0);
    assert!(steps[0]["over_previous"].is_null());
    assert!(steps[1]["over_previous"]["relative"].is_number());
    // Greedy methods alone have nothing to sweep: said, not an empty table.
    let none = eval_with(
        &stream,
        &["--methods", "policy", "--window", "20", "--limit", "1"],
        &["--pareto", "2"],
    );
    assert!(!none.status.success());
    assert!(String::from_utf8_lossy(&none.stderr).contains("none of --methods"));
}
