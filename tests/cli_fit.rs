//! `packline fit`, end to end on a tiny budget (`--quick`, a fixed `--trials`, so nothing is
//! timed and two runs give the same bytes): the set it writes loads and plans; nothing of
//! stages (a)–(c) reads the sealed tail; a fit stopped by a signal goes on from its marks; a
//! fit of another log refuses the folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{libc_kill, packline};

fn succeeded(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A generated jd-like stream of `n` parcels with a `pick_time` column: `per_day` parcels a
/// day from 2022/06/01, so that the split has days to cut at. `seed` draws the parcels.
fn site_log(n: usize, per_day: usize, seed: u64) -> Vec<String> {
    let text = String::from_utf8(common::jd_like(n, seed)).unwrap();
    let mut lines = text.lines();
    let mut rows = vec![format!("{},pick_time", lines.next().unwrap())];
    for (i, l) in lines.enumerate() {
        let day = 1 + i / per_day;
        let (h, m) = ((i % per_day) / 60 % 24, i % 60);
        rows.push(format!("{l},\"2022/06/{day:02}, {h:02}:{m:02}:00\""));
    }
    rows
}

fn write(path: &Path, rows: &[String]) {
    std::fs::write(path, rows.join("\n") + "\n").unwrap();
}

/// The fit's command: quick, untimed, one thread.
fn fit_args(log: &Path, out: &Path) -> Vec<String> {
    [
        "fit",
        "--log",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quick",
        "--trials",
        "6",
        "--threads",
        "1",
        "--budget-s",
        "100000",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn fit(log: &Path, out: &Path) -> Output {
    let a = fit_args(log, out);
    packline(&a.iter().map(String::as_str).collect::<Vec<_>>())
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// What stages (a)–(c) wrote: set.json byte for byte, and its prior and critics whole but
/// for what their provenance says of the clock: the wall time, and the `--budget-s` its
/// command got (the stage's time left, which never cut a run here). Each as (file, a digest of it), so that a mismatch
/// names the file.
fn artefacts(dir: &Path) -> Vec<(String, String)> {
    let bytes = std::fs::read(dir.join("set.json")).unwrap();
    let set: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    let mut out = vec![("set.json".to_string(), String::from_utf8(bytes).unwrap())];
    let mut models = vec!["prior.json".to_string()];
    for c in set["critics"].as_array().unwrap() {
        models.push(c.as_str().unwrap().to_string());
    }
    for m in models {
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join(&m)).unwrap()).unwrap();
        let prov = v["provenance"]
            .as_object_mut()
            .expect("a fitted model says how it was made");
        prov.remove("wall_s");
        let cmd = prov["command"].as_str().unwrap().to_string();
        let words: Vec<&str> = cmd.split(' ').collect();
        let unclocked: Vec<&str> = words
            .iter()
            .enumerate()
            .map(|(i, w)| {
                if i > 0 && words[i - 1] == "--budget-s" {
                    "_"
                } else {
                    w
                }
            })
            .collect();
        prov["command"] = unclocked.join(" ").into();
        let text = v.to_string();
        let digest = format!("{} bytes, {:x}", text.len(), fnv(text.as_bytes()));
        out.push((m, digest));
    }
    out
}

fn fnv(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf29ce484222325u64, |h, x| {
        (h ^ *x as u64).wrapping_mul(0x100000001b3)
    })
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("packline-fit-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_site_log_fits_to_a_set_that_plans_and_the_sealed_tail_changes_nothing() {
    let dir = tmp("site");
    // 2,400 parcels over 8 days: train 06-01..06-06 (1,800), dev 06-07, sealed 06-08.
    let rows = site_log(2400, 300, 3);
    let log = dir.join("site.csv");
    write(&log, &rows);

    // The fit, uninterrupted.
    let a = dir.join("a");
    let out = fit(&log, &a);
    succeeded(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("set.json, report.md"), "{stdout}");
    let m = manifest(&a);
    let split = &m["stages"]["split"]["result"];
    assert_eq!(split["time_column"], "pick_time");
    let cuts = split["cuts"].as_array().unwrap();
    assert!(cuts.iter().all(|c| c["at_day_boundary"] == true), "{split}");
    // Line 2 is the first row: a day of 300 rows ends every 300 lines.
    let sealed_from = cuts[1]["before_line"].as_u64().unwrap() as usize;
    assert_eq!((sealed_from - 2) % 300, 0, "{split}");
    for part in split["parts"].as_array().unwrap() {
        assert!(part["parcels"].as_u64().unwrap() > 0, "{part}");
    }
    // No stage (a)–(c) command names the sealed part; the report's does.
    for (name, stage) in m["stages"].as_object().unwrap() {
        let cmds = stage["commands"].as_array().unwrap();
        let reads_sealed = cmds.iter().any(|c| c.as_str().unwrap().contains("sealed"));
        assert_eq!(reads_sealed, name == "report", "{name}: {cmds:?}");
    }
    assert_eq!(m["log"]["sha256"].as_str().unwrap().len(), 64);

    // The report says on its first line whether the policy beats every heuristic on dev, and
    // gives the sealed tail's results with intervals.
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    let first = report.lines().next().unwrap();
    assert!(
        first.contains("packs less than") || first.contains("beats every heuristic"),
        "{first}"
    );
    assert!(report.contains("sealed"), "{report}");
    assert!(report.contains('['), "intervals: {report}");
    assert!(a.join("report.svg").exists());

    // The set plans: a headless MPC line on it, over the sealed part, at the set's trials.
    let run = packline(&[
        "run",
        "--stream",
        a.join("data/sealed.csv").to_str().unwrap(),
        "--model",
        a.join("set.json").to_str().unwrap(),
        "--planner",
        "mpc",
        "--lookahead",
        "4",
        "--bin",
        "94x80x160",
        "--units",
        "cm",
    ]);
    succeeded(&run);
    let said = String::from_utf8_lossy(&run.stdout);
    assert!(
        said.contains("planner mpc") && said.contains("300 decisions"),
        "{said}"
    );

    // The same log with other sealed rows (another stream's parcels at the same times),
    // stopped by a signal once the prior is done and run again: every artefact of
    // stages (a)–(c) is the same byte for byte.
    let other = site_log(2400, 300, 99);
    let mut swapped = rows.clone();
    let first_sealed = sealed_from - 1; // rows[0] is line 1
    swapped[first_sealed..].clone_from_slice(&other[first_sealed..]);
    assert_ne!(swapped, rows);
    let log_b = dir.join("site-other-tail.csv");
    write(&log_b, &swapped);
    let b = dir.join("b");
    let mut child = Command::new(common::bin())
        .args(fit_args(&log_b, &b))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !b.join("marks/prior.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "the prior stage never ended"
        );
        assert!(child.try_wait().unwrap().is_none(), "the fit ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    unsafe { libc_kill(child.id() as i32, 15) };
    let stopped = child.wait_with_output().unwrap();
    assert_eq!(
        stopped.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&stopped.stderr)
    );
    assert!(!b.join("marks/report.json").exists());
    assert!(!b.join("set.json").exists());

    let resumed = fit(&log_b, &b);
    succeeded(&resumed);
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert!(err.contains("stage split: done before"), "{err}");
    assert!(err.contains("stage prior: done before"), "{err}");
    assert_eq!(artefacts(&a), artefacts(&b));
    // The sealed results differ (other parcels), so the report is not copied.
    assert_ne!(
        std::fs::read(a.join("data/sealed.csv")).unwrap(),
        std::fs::read(b.join("data/sealed.csv")).unwrap()
    );

    // The folder of one log refuses another, and other options, naming them.
    let refused = fit(&log, &b);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("another log") && err.contains("--restart"),
        "{err}"
    );
    let mut other_opts = fit_args(&log_b, &b);
    other_opts.extend(["--lookahead".into(), "6".into()]);
    let refused = packline(&other_opts.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("other options") && err.contains("lookahead"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_log_too_short_to_split_is_refused_with_its_counts() {
    let dir = tmp("short");
    let log = dir.join("short.csv");
    write(&log, &site_log(12, 300, 1));
    let out = fit(&log, &dir.join("out"));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("short.csv"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
