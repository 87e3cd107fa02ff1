//! MCAP recording: other tools read our logs, crashes lose only what was not flushed, truncated
//! files are inspected and recovered, and a logged line can be re-run under another planner.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{bin, packline};
use packline::record::Topic;

fn python(args: &[&str]) -> serde_json::Value {
    let out = Command::new(common::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_mcap.py"))
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "the Python mcap reader failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_mcap.py prints JSON")
}

fn root(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

const TOPICS: [&str; 7] = [
    "/line/1/bin",
    "/line/1/decision",
    "/line/1/heightmap",
    "/line/1/mode",
    "/line/1/scene",
    "/log",
    "/tf",
];
const SCHEMAS: [&str; 8] = [
    "foxglove.FrameTransform",
    "foxglove.Grid",
    "foxglove.Log",
    "foxglove.SceneUpdate",
    "packline.BinSummary",
    "packline.Decision",
    "packline.ModeChange",
    "packline.Scan",
];

#[test]
fn python_reads_every_sample_log_with_crc_checks_and_finds_every_topic_and_schema() {
    let mut topics = std::collections::BTreeSet::new();
    let logs: Vec<PathBuf> = std::fs::read_dir(root("sample-logs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    assert!(logs.len() >= 2);
    let total: u64 = logs
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().len())
        .sum();
    assert!(total < 2 << 20, "sample logs take {total} bytes");
    for log in &logs {
        let v = python(&[
            "--validate",
            log.to_str().unwrap(),
            root("schemas").to_str().unwrap(),
        ]);
        for s in SCHEMAS {
            assert!(
                v["schemas"].as_array().unwrap().iter().any(|x| x == s),
                "{}: no schema {s}",
                log.display()
            );
        }
        // The configuration, and the end record a finished log closes with.
        assert_eq!(
            v["metadata"],
            serde_json::json!(["packline", "packline-end"])
        );
        for t in v["topics"].as_array().unwrap() {
            topics.insert(t.as_str().unwrap().to_string());
        }
        let counts = &v["counts"];
        assert_eq!(counts["/line/1/decision"], counts["/line/1/heightmap"]);
        assert_eq!(counts["/line/1/decision"], counts["/line/1/scene"]);
        // Our own reader agrees with theirs.
        let out = packline(&["inspect", log.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("complete (indexed)"));
        let n = counts["/line/1/decision"].as_u64().unwrap();
        assert!(
            text.contains(&format!(
                "/line/1/decision         packline.Decision      {n:>7} messages"
            )),
            "{text}"
        );
    }
    for t in TOPICS {
        assert!(topics.contains(t), "no sample log has {t}");
    }
}

fn stream(dir: &Path, n: usize) -> PathBuf {
    let out = packline(&[
        "gen",
        "--preset",
        "jd-like",
        "--n",
        &n.to_string(),
        "--seed",
        "8",
    ]);
    let p = dir.join("s.csv");
    std::fs::write(&p, out.stdout).unwrap();
    p
}

#[test]
fn a_killed_recording_can_be_read_up_to_its_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 5000);
    let log = dir.path().join("killed.mcap");
    let mut child = Command::new(bin())
        .args([
            "run",
            "--stream",
            s.to_str().unwrap(),
            "--planner",
            "mpc",
            "--trials",
            "30",
            "--record",
            log.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until a few bins have been closed (each close flushes a chunk), then SIGKILL.
    let start = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(200));
        let size = std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0);
        if size > 300_000 || start.elapsed() > Duration::from_secs(120) {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let out = packline(&["inspect", log.to_str().unwrap()]);
    assert!(!out.status.success(), "a cut-off file is reported as such");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("NOT complete") && text.contains("stopped reading at byte"),
        "{text}"
    );
    let ours = packline::record::read_log(&log).unwrap();
    let decisions = ours
        .messages
        .iter()
        .filter(|m| m.kind() == Some(Topic::Decision))
        .count();
    let bins = ours
        .messages
        .iter()
        .filter(|m| m.kind() == Some(Topic::Bin))
        .count();
    assert!(
        bins >= 1 && decisions > 10,
        "{bins} bins, {decisions} decisions read"
    );
    // Every flushed decision is whole.
    for m in ours
        .messages
        .iter()
        .filter(|m| m.kind() == Some(Topic::Decision))
    {
        let v = m.json().expect("decision messages are JSON");
        assert!(v["placement"].is_object());
    }
    // The reference reader, streaming, reads the same messages before the cut.
    let theirs = python(&["--stream", log.to_str().unwrap()]);
    assert_eq!(
        theirs["messages"].as_u64().unwrap() as usize,
        ours.messages.len()
    );
    // --recover writes a clean copy that readers accept whole.
    let fixed = dir.path().join("fixed.mcap");
    let out = packline(&[
        "inspect",
        "--recover",
        log.to_str().unwrap(),
        fixed.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let v = python(&[fixed.to_str().unwrap()]);
    let n: u64 = v["counts"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| c.as_u64().unwrap())
        .sum();
    assert_eq!(n as usize, ours.messages.len());
    assert!(
        packline(&["inspect", fixed.to_str().unwrap()])
            .status
            .success()
    );
}

#[test]
fn sigterm_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 5000);
    let log = dir.path().join("term.mcap");
    let child = Command::new(bin())
        .args([
            "run",
            "--stream",
            s.to_str().unwrap(),
            "--planner",
            "policy",
            "--rate",
            "200",
            "--realtime",
            "--record",
            log.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Signal it once its log has its first chunks on disk (it runs 25 s at --realtime 200/s).
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::metadata(&log).map_or(0, |m| m.len()) < 4096 {
        assert!(Instant::now() < deadline, "the log never grew");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: sending a signal to our own child process.
    unsafe {
        libc_kill(child.id() as i32, 15);
    }
    let out = child.wait_with_output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("stopped by a signal"));
    let out = packline(&["inspect", log.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("complete (indexed)"));
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

#[test]
fn truncated_and_corrupt_files_are_inspected_and_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let good = root("sample-logs/jd-policy-then-mpc.mcap");
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = packline(&["inspect", cut.to_str().unwrap()]);
    assert!(!out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("stopped reading at byte") && text.contains("cut off"),
        "{text}"
    );
    let fixed = dir.path().join("fixed.mcap");
    assert!(
        packline(&[
            "inspect",
            "--recover",
            cut.to_str().unwrap(),
            fixed.to_str().unwrap()
        ])
        .status
        .success()
    );
    let a = packline::record::read_log(&cut).unwrap();
    let b = packline::record::read_log(&fixed).unwrap();
    assert!(b.complete && b.stopped.is_none());
    assert_eq!(a.messages, b.messages);
    // A flipped byte inside a chunk fails its CRC: that chunk is skipped, named by its bytes,
    // and every chunk after it is still read.
    let mut bad = bytes.clone();
    let mid = bytes.len() / 2;
    bad[mid] ^= 0xff;
    let corrupt = dir.path().join("corrupt.mcap");
    std::fs::write(&corrupt, &bad).unwrap();
    let out = packline(&["inspect", corrupt.to_str().unwrap()]);
    assert!(!out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("damaged bytes") && text.contains("chunk:"),
        "{text}"
    );
    let whole = packline::record::read_log(&good).unwrap();
    let damaged = packline::record::read_log(&corrupt).unwrap();
    assert!(damaged.messages.len() < whole.messages.len());
    let last = whole.messages.last().unwrap();
    assert_eq!(
        damaged.messages.last(),
        Some(last),
        "the chunks after the damage are read"
    );
    // --recover refuses to overwrite the damaged file with its copy.
    let out = packline(&[
        "inspect",
        "--recover",
        corrupt.to_str().unwrap(),
        corrupt.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("the damaged file itself"));
    // A hard link to it is the same file; an existing OUT, or a link there, is not
    // overwritten without --force.
    let hard = dir.path().join("hard.mcap");
    std::fs::hard_link(&corrupt, &hard).unwrap();
    let recover = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["inspect", "--recover", corrupt.to_str().unwrap()];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        packline(&args)
    };
    let out = recover(&hard, &[]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("the damaged file itself"));
    let kept = dir.path().join("kept.txt");
    std::fs::write(&kept, b"keep me").unwrap();
    let link = dir.path().join("link.mcap");
    std::os::unix::fs::symlink(&kept, &link).unwrap();
    for target in [&kept, &link] {
        let out = recover(target, &[]);
        assert_eq!(out.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    }
    assert_eq!(std::fs::read(&kept).unwrap(), b"keep me");
    assert!(recover(&kept, &["--force"]).status.success());
    assert!(packline::record::read_log(&kept).unwrap().complete);
    // Not MCAP at all.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"hello").unwrap();
    let out = packline(&["inspect", junk.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.mcap: not an MCAP file"));
}

#[test]
fn a_logged_line_is_re_run_under_another_planner() {
    let log = root("sample-logs/jd-policy-then-mpc.mcap");
    let contents = packline::record::read_log(&log).unwrap();
    let parcels = packline::record::parcels_of_line(&contents, 1);
    assert_eq!(parcels.len(), 300);
    let out = packline(&[
        "run",
        "--stream",
        log.to_str().unwrap(),
        "--line",
        "1",
        "--planner",
        "first-fit",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("300 decisions"));
    let out = packline(&[
        "run",
        "--stream",
        log.to_str().unwrap(),
        "--line",
        "7",
        "--planner",
        "first-fit",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 7 has no decisions"));
}

#[test]
fn the_replay_cursor_seeks_by_time_and_steps_both_ways() {
    let contents = packline::record::read_log(&root("sample-logs/pct-policy.mcap")).unwrap();
    let mut r = packline::record::Replay::new(contents.messages.clone());
    let (t0, t1) = r.time_span().unwrap();
    r.seek_time((t0 + t1) / 2);
    let mid = r.cursor;
    assert!(mid > 0 && mid < r.messages.len());
    let fwd = r.step_forward().unwrap().log_time;
    let back = r.step_back().unwrap().log_time;
    assert_eq!(fwd, back);
    assert_eq!(r.cursor, mid);
    let d1 = r
        .forward_to(|m| m.kind() == Some(Topic::Decision))
        .unwrap()
        .log_time;
    let d2 = r
        .forward_to(|m| m.kind() == Some(Topic::Decision))
        .unwrap()
        .log_time;
    assert!(d2 >= d1);
    let b = r
        .back_to(|m| m.kind() == Some(Topic::Decision))
        .unwrap()
        .log_time;
    assert_eq!(b, d1);
    r.seek_time(0);
    assert!(r.step_back().is_none());
    assert_eq!(r.cursor, 0);
}

/// What Foxglove's JSON-schema parser needs of a field: a single known `type` (or, for an
/// enumeration of numbers, a `oneOf` of `const` values), `items` on an array and `properties`
/// on an object, all the way down, and no `$ref` anywhere. Returns every field that breaks a rule.
fn foxglove_rule_errors(field: &serde_json::Value, path: &str, errors: &mut Vec<String>) {
    let Some(o) = field.as_object() else {
        errors.push(format!("{path}: not an object"));
        return;
    };
    if o.contains_key("$ref") {
        errors.push(format!("{path}: $ref"));
    }
    if let Some(alts) = o.get("oneOf") {
        let consts = alts.as_array().is_some_and(|a| {
            !a.is_empty()
                && a.iter()
                    .all(|x| x.get("const").is_some_and(|c| c.is_number()))
        });
        if !consts {
            errors.push(format!(
                "{path}: oneOf that is not an enumeration of numbers"
            ));
        }
        return;
    }
    match o.get("type").and_then(|t| t.as_str()) {
        Some("boolean" | "string" | "number" | "integer") => {}
        Some("array") => match o.get("items") {
            Some(items) => foxglove_rule_errors(items, &format!("{path}[]"), errors),
            None => errors.push(format!("{path}: array without items")),
        },
        Some("object") => match o.get("properties").and_then(|p| p.as_object()) {
            Some(props) => {
                for (k, v) in props {
                    foxglove_rule_errors(v, &format!("{path}.{k}"), errors);
                }
            }
            None => errors.push(format!("{path}: object without properties")),
        },
        _ => errors.push(format!(
            "{path}: no single known type ({:?})",
            o.get("type")
        )),
    }
}

#[test]
fn every_schema_in_every_sample_log_passes_foxglove_rules() {
    // The checker catches what Foxglove rejects.
    let bad = serde_json::json!({"type": "object", "properties": {
        "a": {"$ref": "#/$defs/x"}, "b": {"enum": ["PROD", "MPC"]},
        "c": {"type": "array"}, "d": {"type": ["integer", "null"]},
        "e": {"oneOf": [{"$ref": "#/$defs/x"}, {"type": "null"}]}}});
    let mut errors = Vec::new();
    foxglove_rule_errors(&bad, "bad", &mut errors);
    for field in ["a", "b", "c", "d", "e"] {
        let at = format!("bad.{field}:");
        assert!(
            errors.iter().any(|e| e.starts_with(&at)),
            "{field}: {errors:?}"
        );
    }

    let logs: Vec<PathBuf> = std::fs::read_dir(root("sample-logs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    assert!(logs.len() >= 2);
    for log in &logs {
        let c = packline::record::read_log(log).unwrap();
        assert_eq!(
            c.schemas.len(),
            packline::record::SCHEMAS.len(),
            "{}",
            log.display()
        );
        for (name, text) in &c.schemas {
            let schema: serde_json::Value = serde_json::from_slice(text).unwrap();
            let mut errors = Vec::new();
            foxglove_rule_errors(&schema, name, &mut errors);
            assert!(errors.is_empty(), "{}: {errors:?}", log.display());
            assert!(!String::from_utf8_lossy(text).contains("$ref"));
        }
    }
}

#[test]
fn the_schema_files_are_what_schemas_make_py_writes() {
    let out = Command::new("python3")
        .arg(root("schemas/make.py"))
        .arg("--check")
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn inspect_json_summarises_a_log() {
    let log = root("sample-logs/jd-policy-then-mpc.mcap");
    let out = packline(&["inspect", "--json", log.to_str().unwrap()]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["complete"], true);
    assert_eq!(v["lines"], serde_json::json!([1]));
    let topics = v["topics"].as_array().unwrap();
    let decisions = topics
        .iter()
        .find(|t| t["topic"] == "/line/1/decision")
        .unwrap();
    assert_eq!(decisions["schema"], "packline.Decision");
    assert_eq!(decisions["messages"], 300);
    assert!(
        topics
            .iter()
            .any(|t| t["schema"] == "foxglove.FrameTransform")
    );
    assert_eq!(v["frames"]["line1"], serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(v["damaged"], serde_json::json!([]));
    // Per line: each mode's bins as the A/B counts them, the switch and the alarms.
    let line = &v["per_line"][0];
    assert_eq!(line["line"], 1);
    assert_eq!(line["bins_closed"], 8);
    assert_eq!(line["modes"]["PROD"]["bins"], 6);
    assert_eq!(line["modes"]["MPC"]["bins"], 0);
    assert_eq!(line["mixed"][0]["bin"], 6);
    assert_eq!(line["cut_short"][0]["reason"], "end of stream");
    assert_eq!(line["mode_changes"][0]["to"], "MPC");
    assert_eq!(line["mode_changes"][0]["step"], 150);
    assert_eq!(line["alarms"].as_array().unwrap().len(), 2);
    assert_eq!(line["searches"]["decisions"], 150);
}

/// `packline run --stream S --planner mpc --record LOG --force` with `flags`, into `dir`; the log
/// it wrote, read back.
fn run_recorded(
    dir: &std::path::Path,
    s: &std::path::Path,
    name: &str,
    flags: &[&str],
) -> packline::record::LogContents {
    let log = dir.join(format!("{name}-{}.mcap", flags.join("-")));
    let mut args = vec![
        "run",
        "--stream",
        s.to_str().unwrap(),
        "--planner",
        "mpc",
        "--record",
        log.to_str().unwrap(),
        "--force",
    ];
    args.extend_from_slice(flags);
    let out = packline(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    packline::record::read_log(&log).unwrap()
}

#[test]
fn a_line_runs_the_plan_end_it_is_given_and_logs_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 200);
    let run = |flags: &[&str]| {
        let mut all = vec!["--trials", "10"];
        all.extend_from_slice(flags);
        let contents = run_recorded(dir.path(), &s, "plan-end", &all);
        let config = contents.config().unwrap();
        for pair in flags.chunks(2) {
            let key = pair[0].trim_start_matches("--").replace('-', "_");
            let logged = match pair[1].parse::<u64>() {
                Ok(n) => serde_json::json!(n),
                Err(_) => serde_json::json!(pair[1]),
            };
            assert_eq!(config[&key], logged, "{key} is logged");
        }
        // Where each parcel went (not the decision times, which differ from run to run).
        contents
            .messages
            .iter()
            .filter(|m| m.kind() == Some(Topic::Decision))
            .map(|m| m.json().unwrap()["placement"].to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(run(&["--forecast", "0"]), run(&["--forecast", "0"]));
    // The forecast reaches the line's search: the same parcels, packed otherwise.
    assert_ne!(run(&["--forecast", "0"]), run(&["--forecast", "3"]));
    // So does the number of continuations `mix` averages over.
    let mix = |s| run(&["--plan-end", "mix", "--mix-samples", s]);
    assert_ne!(mix("1"), mix("8"));
    // And the placements each continuation parcel tries.
    let moves = |m| run(&["--plan-end", "forecast", "--end-moves", m]);
    assert_ne!(moves("1"), moves("4"));
    for bad in [
        ["--forecast", "17"],
        ["--mix-samples", "0"],
        ["--end-moves", "9"],
    ] {
        let out = packline(&["run", "--stream", s.to_str().unwrap(), bad[0], bad[1]]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("out of range") && err.contains(bad[0]),
            "{err}"
        );
    }
}

/// The configuration a log records is the one its line ran (both come from one `LineSpec`):
/// its trials are each searched decision's (the set's 35 by default, `--trials` when given,
/// `null` under a time alone, where the decisions say their budget), and its plan end, λ and
/// critics are the run's; the configuration read back rebuilds the same budget.
#[test]
fn a_log_records_the_trials_its_line_ran() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 60);
    let run = |flags: &[&str]| {
        let contents = run_recorded(dir.path(), &s, "spec", flags);
        let config = contents.config().unwrap();
        let decisions: Vec<serde_json::Value> = contents
            .messages
            .iter()
            .filter(|m| m.kind() == Some(Topic::Decision))
            .map(|m| m.json().unwrap())
            .filter(|d| d["decision"]["explanation"]["trials"].as_u64() > Some(0))
            .collect();
        assert!(!decisions.is_empty());
        (config, decisions)
    };
    for (flags, trials) in [(&[][..], 35u64), (&["--trials", "12"][..], 12)] {
        let (config, decisions) = run(flags);
        assert_eq!(config["trials"], trials, "{flags:?}: {config}");
        assert_eq!(config["trial_floor"], 35);
        assert_eq!(config["planner"], "mpc");
        assert_eq!(config["lookahead"], 4);
        assert!(config["budget_ms"].is_null());
        for d in &decisions {
            let e = &d["decision"]["explanation"];
            // A search that ran to its count (none fell back to the policy here).
            assert_eq!(e["trials"], trials, "{flags:?}: {e}");
        }
        // The plan end the log names is the search's.
        assert_eq!(
            config["plan_end"],
            serde_json::to_value(packline::planner::PlanEndOptions::default()).unwrap()["plan_end"]
        );
    }
    // A time alone: no fixed count (the set's 35 a floor), and the budget is logged.
    let (config, decisions) = run(&["--budget-ms", "3"]);
    assert!(config["trials"].is_null(), "{config}");
    assert_eq!(config["budget_ms"], 3.0);
    assert!(
        decisions
            .iter()
            .all(|d| d["decision"]["explanation"]["budget_ms"] == 3.0),
        "{:?}",
        decisions.first()
    );
    // Read back, the configuration rebuilds the budget that ran.
    let back = packline::planner::Budget {
        trials: config["trials"].as_u64().map(|t| t as u32),
        time: config["budget_ms"]
            .as_f64()
            .map(|ms| std::time::Duration::from_secs_f64(ms / 1e3)),
        cap: None,
    };
    assert_eq!(
        back.trials_run(config["trial_floor"].as_u64().unwrap() as u32),
        None
    );
}
