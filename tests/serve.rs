//! The live line feed on loopback: `packline serve` driven by `packline feed` and by hand.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use serde_json::{Value, json};

mod common;
use common::{Conn, Server, refused};
use common::{bin, packline};

/// The learned policy trained for the 10x10x10 bin these tests pack.
const PCT_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/pct-discrete.json");

fn stream(dir: &Path, n: usize, seed: u64) -> PathBuf {
    let p = dir.join(format!("s{seed}.csv"));
    std::fs::write(&p, common::jd_like(n, seed)).unwrap();
    p
}

/// (bin, items, utilization, reason) of each closed bin in `--json` output.
/// The stdout of a command that must have succeeded (else its stdout and stderr are shown).
#[track_caller]
fn ok_stdout(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

fn bins(out: &Output) -> Vec<(u64, u64, String, String)> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap();
            (
                v["bin"].as_u64().unwrap(),
                v["items"].as_u64().unwrap(),
                format!("{:.12}", v["utilization"].as_f64().unwrap()),
                v["reason"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn a_stream_fed_over_the_protocol_packs_as_run_does() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 260, 3);
    let s = s.to_str().unwrap();
    for (planner, extra) in [("mpc", vec!["--trials", "20"]), ("policy", vec![])] {
        let log = dir.path().join(format!("{planner}.mcap"));
        let mut args = vec!["--planner", planner, "--record", log.to_str().unwrap()];
        args.extend(&extra);
        let server = Server::start(&args);
        let fed = packline(&["feed", "--stream", s, "--connect", &server.addr, "--json"]);
        assert!(
            fed.status.success(),
            "{}",
            String::from_utf8_lossy(&fed.stderr)
        );
        let mut run_args = vec!["run", "--stream", s, "--planner", planner, "--json"];
        run_args.extend(&extra);
        let ran = packline(&run_args);
        assert!(ran.status.success());
        let (f, r) = (bins(&fed), bins(&ran));
        assert!(f.len() >= 2, "{f:?}");
        assert_eq!(f, r, "{planner}: the same bins, items and utilization");
        let out = server.stop();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let c = packline::record::read_log(&log).unwrap();
        assert!(c.complete, "SIGTERM finishes the service's log");
        assert_eq!(packline::record::parcels_of_line(&c, 1).len(), 260);
    }
}

#[test]
fn every_malformed_message_gets_an_error_and_the_connection_stays_up() {
    let server = Server::start(&[
        "--lines",
        "2",
        "--bin",
        "10x10x10",
        "--planner",
        "policy",
        "--model",
        PCT_MODEL,
    ]);
    let mut c = Conn::open(&server.addr);
    refused(&c.raw("{\"type\": \"scan\", "), "bad_json", None);
    refused(&c.raw("[1, 2, 3]"), "bad_json", None);
    refused(&c.raw("{\"id\": \"A\"}"), "missing_field", Some("type"));
    refused(
        &c.call(json!({"type": "teleport"})),
        "unknown_type",
        Some("type"),
    );
    refused(
        &c.call(json!({"type": "status", "line": 3})),
        "unknown_line",
        Some("line"),
    );
    refused(
        &c.call(json!({"type": "scan", "dims": [2, 2, 2]})),
        "missing_field",
        Some("id"),
    );
    refused(
        &c.call(json!({"type": "scan", "id": "A", "dims": [2, 0, 2]})),
        "bad_field",
        Some("dims[1]"),
    );
    refused(
        &c.call(json!({"type": "scan", "id": "A", "dims": [2, -3, 2]})),
        "bad_field",
        Some("dims[1]"),
    );
    refused(
        &c.call(json!({"type": "scan", "id": "A", "dims": "large"})),
        "bad_field",
        Some("dims"),
    );
    refused(
        &c.call(json!({"type": "scan", "id": "BIG", "dims": [11, 2, 2]})),
        "oversized_parcel",
        Some("dims"),
    );
    refused(&c.call(json!({"type": "plan"})), "empty_queue", None);
    refused(
        &c.call(json!({"type": "plan", "deadline_ms": 0})),
        "bad_field",
        Some("deadline_ms"),
    );
    let v = c.call(json!({"type": "scan", "id": "A", "dims": [4, 4, 4], "req": "r1"}));
    assert_eq!(
        (v["type"].as_str(), v["req"].as_str()),
        (Some("ack"), Some("r1")),
        "{v}"
    );
    refused(
        &c.call(json!({"type": "scan", "id": "A", "dims": [4, 4, 4]})),
        "duplicate_scan",
        Some("id"),
    );
    c.call(json!({"type": "scan", "id": "B", "dims": [4, 4, 4]}));
    refused(
        &c.call(json!({"type": "placed", "id": "nope", "x": 0, "y": 0, "orientation": 0})),
        "unknown_parcel",
        Some("id"),
    );
    refused(
        &c.call(json!({"type": "placed", "id": "A", "x": 0, "orientation": 0})),
        "missing_field",
        Some("y"),
    );
    refused(
        &c.call(json!({"type": "placed", "id": "A", "x": 8, "y": 0, "orientation": 0})),
        "infeasible",
        Some("x"),
    );
    refused(
        &c.call(json!({"type": "placed", "id": "A", "x": 0, "y": 0, "orientation": 7})),
        "bad_field",
        Some("orientation"),
    );
    refused(&c.call(json!({"type": "bin_closed"})), "empty_bin", None);
    refused(
        &c.call(json!({"type": "mode", "mode": "turbo"})),
        "bad_field",
        Some("mode"),
    );
    // A valid placement, then one that would go through it.
    let v = c.call(json!({"type": "placed", "id": "A", "x": 0, "y": 0, "orientation": 0}));
    assert_eq!(v["type"], "ack", "{v}");
    refused(
        &c.call(json!({"type": "placed", "id": "B", "x": 2, "y": 2, "z": 0, "orientation": 0})),
        "collision",
        Some("z"),
    );
    refused(&c.raw(&"x".repeat(70_000)), "line_too_long", None);
    // Still up: plan and place B as planned.
    let p = c.call(json!({"type": "plan", "deadline_ms": 200}));
    assert_eq!(
        (p["type"].as_str(), p["parcel"].as_str()),
        (Some("placement"), Some("B")),
        "{p}"
    );
    assert!(p["explanation"]["trajectories"].is_array(), "{p}");
    let pl = &p["placement"];
    let v = c.call(json!({"type": "placed", "id": "B", "x": pl["x"], "y": pl["y"], "orientation": pl["orientation"]}));
    assert_eq!(v["type"], "ack", "{v}");
    assert_eq!(v["items"], 2, "{v}");
    let v = c.call(json!({"type": "status"}));
    assert_eq!(v["queue"], json!([]), "{v}");
    assert_eq!(v["last_scan"], "B", "{v}");
    let v = c.call(json!({"type": "mode", "mode": "MPC", "line": 2}));
    assert_eq!(
        (v["type"].as_str(), v["changed"].as_bool()),
        (Some("ack"), Some(true)),
        "{v}"
    );
    assert!(server.stop().status.success());
}

#[test]
fn a_controller_killed_mid_stream_reconnects_and_the_log_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 400, 4);
    let log = dir.path().join("kill.mcap");
    let server = Server::start(&[
        "--planner",
        "mpc",
        "--trials",
        "10",
        "--record",
        log.to_str().unwrap(),
    ]);
    let feed = |extra: &[&str]| {
        let mut c = Command::new(bin());
        c.args([
            "feed",
            "--stream",
            s.to_str().unwrap(),
            "--connect",
            &server.addr,
        ]);
        c.args(extra);
        c
    };
    let mut first = feed(&["--rate", "100"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Kill the feed once the line has placed a few parcels (not after a guessed time).
    let mut c = Conn::open(&server.addr);
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while c.call(json!({"type": "status"}))["steps"].as_u64().unwrap() <= 10 {
        assert!(
            std::time::Instant::now() < deadline,
            "the feed placed nothing"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    first.kill().unwrap();
    first.wait().unwrap();
    // The line kept its state: status shows where it stands.
    let st = c.call(json!({"type": "status"}));
    let steps = st["steps"].as_u64().unwrap();
    assert!(steps > 10 && steps < 400, "killed mid-stream: {st}");
    drop(c);
    let text = ok_stdout(&feed(&[]).output().unwrap());
    assert!(text.contains("resumed at parcel"), "{text}");
    assert!(server.stop().status.success());
    let c = packline::record::read_log(&log).unwrap();
    assert!(c.complete);
    // Every parcel of the stream is in the log exactly once, in stream order.
    let want: Vec<String> = packline::data::read_parcels(&s, &Default::default())
        .unwrap()
        .parcels
        .into_iter()
        .map(|p| p.id)
        .collect();
    let got: Vec<String> = packline::record::parcels_of_line(&c, 1)
        .into_iter()
        .map(|p| p.id)
        .collect();
    assert_eq!(got, want);
    // And the bins' items add up to it.
    let mut items = BTreeMap::new();
    for m in c.messages.iter().filter(|m| m.topic == "/line/1/bin") {
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        items.insert(v["bin"].as_u64().unwrap(), v["items"].as_u64().unwrap());
    }
    assert_eq!(items.values().sum::<u64>(), 400);
}

#[test]
fn every_message_matches_its_schema() {
    let server = Server::start(&[
        "--lines",
        "2",
        "--bin",
        "10x10x10",
        "--planner",
        "mpc",
        "--model",
        PCT_MODEL,
        "--trials",
        "10",
    ]);
    let mut c = Conn::open(&server.addr);
    let mut w = Conn::open(&server.addr);
    let mut pairs: Vec<(String, Value)> = Vec::new();
    let mut ask = |c: &mut Conn, v: Value| {
        let kind = v["type"].as_str().unwrap().to_string();
        // A request of no known type has no schema; its error reply does.
        if kind != "teleport" {
            pairs.push((kind, v.clone()));
        }
        let r = c.call(v);
        pairs.push((r["type"].as_str().unwrap().to_string(), r.clone()));
        r
    };
    ask(&mut w, json!({"type": "watch", "req": 1}));
    ask(
        &mut c,
        json!({"type": "scan", "id": "A", "dims": [4, 3, 2], "grasp": [2, 1.5], "weight_kg": 1.2}),
    );
    ask(
        &mut c,
        json!({"type": "scan", "id": "B", "dims": [5, 5, 5], "line": 1}),
    );
    let p = ask(
        &mut c,
        json!({"type": "plan", "deadline_ms": 100, "req": "p1"}),
    );
    let pl = p["placement"].clone();
    ask(
        &mut c,
        json!({"type": "placed", "id": "A", "x": pl["x"], "y": pl["y"], "z": pl["z"], "orientation": pl["orientation"]}),
    );
    // A deadline too short for any search: the policy's move, marked as a fallback.
    let f = ask(&mut c, json!({"type": "plan", "deadline_ms": 1}));
    assert_eq!(f["fallback"], true, "{f}");
    ask(&mut c, json!({"type": "status"}));
    ask(
        &mut c,
        json!({"type": "mode", "mode": "PROD", "by": "test"}),
    );
    ask(&mut c, json!({"type": "bin_closed", "reason": "operator"}));
    ask(
        &mut c,
        json!({"type": "scan", "id": "C", "dims": [40, 3, 2]}),
    );
    ask(&mut c, json!({"type": "teleport"}));
    // Views the watcher got meanwhile.
    let mut s = String::new();
    w.r.read_line(&mut s).unwrap();
    let v: Value = serde_json::from_str(&s).unwrap();
    assert_eq!(v["type"], "view", "{v}");
    pairs.push(("view".into(), v));
    let input: String = pairs
        .iter()
        .map(|(k, m)| json!({"schema": k, "message": m}).to_string() + "\n")
        .collect();
    let mut py = Command::new(common::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/check_protocol.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    py.stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = py.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "messages off their schema:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("\"checked\": 22"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(server.stop().status.success());
}

#[test]
fn a_placed_parcel_reported_above_where_it_lands_is_refused() {
    let server = Server::start(&["--lines", "1", "--planner", "first-fit"]);
    let mut c = Conn::open(&server.addr);
    let r = c.call(json!({"type": "scan", "line": 1, "id": "A", "dims": [10, 10, 10]}));
    assert_eq!(r["type"], "ack", "{r}");
    let placed = |z: u64| json!({"type": "placed", "line": 1, "id": "A", "x": 0, "y": 0, "z": z, "orientation": 0});
    refused(&c.call(placed(65535)), "floating", Some("z"));
    let r = c.call(placed(0));
    assert_eq!(r["type"], "ack", "{r}");
    assert!(server.stop().status.success());
}

fn topic_count(log: &Path, topic: &str) -> usize {
    packline::record::read_log(log)
        .map(|c| c.messages.iter().filter(|m| m.topic == topic).count())
        .unwrap_or(0)
}

/// The service is killed (`kill -9`) after a feed's 30th placement and a quiet spell. A new one
/// started with `--resume` shows the cage's items, the queue and the last scan; a feed finishes
/// the stream into the same bins; and a second restart, from the second log, rebuilds from both
/// logs (the second names the first).
#[test]
fn a_service_killed_after_a_quiet_spell_resumes_every_line_from_its_log() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 200, 9);
    let (log1, log2, log3) = (
        dir.path().join("one.mcap"),
        dir.path().join("two.mcap"),
        dir.path().join("three.mcap"),
    );
    let feed = |addr: &str, extra: &[&str]| {
        let out = Command::new(bin())
            .args(["feed", "--stream", s.to_str().unwrap(), "--connect", addr])
            .args(extra)
            .output()
            .unwrap();
        ok_stdout(&out)
    };
    let mut first = Server::start(&["--trials", "10", "--record", log1.to_str().unwrap()]);
    feed(&first.addr, &["--max-placements", "30"]);
    let start = std::time::Instant::now();
    while topic_count(&log1, "/line/1/decision") < 30 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(100));
    }
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    let c1 = packline::record::read_log(&log1).unwrap();
    assert!(!c1.complete, "killed: the log has no footer");
    assert_eq!(
        topic_count(&log1, "/line/1/decision"),
        30,
        "every placement is on disk"
    );
    let closed_items: u64 = c1
        .messages
        .iter()
        .filter(|m| m.topic == "/line/1/bin")
        .map(|m| m.json().unwrap()["items"].as_u64().unwrap())
        .sum();
    let scans = topic_count(&log1, "/line/1/scan");

    let second = Server::start(&[
        "--trials",
        "10",
        "--resume",
        log1.to_str().unwrap(),
        "--record",
        log2.to_str().unwrap(),
    ]);
    let st = Conn::open(&second.addr).call(json!({"type": "status"}));
    assert_eq!(st["items"].as_u64().unwrap(), 30 - closed_items, "{st}");
    assert_eq!(st["queue"].as_array().unwrap().len(), scans - 30, "{st}");
    assert_eq!(st["steps"], 30, "{st}");
    let ids: Vec<String> = packline::data::read_parcels(&s, &Default::default())
        .unwrap()
        .parcels
        .into_iter()
        .map(|p| p.id)
        .collect();
    assert_eq!(
        st["last_scan"].as_str(),
        Some(ids[scans - 1].as_str()),
        "{st}"
    );
    let text = feed(&second.addr, &[]);
    assert!(text.contains("resumed at parcel"), "{text}");
    assert!(second.stop().status.success());

    // Both logs together hold every parcel once, in stream order, and the bins add up.
    let c2 = packline::record::read_log(&log2).unwrap();
    assert!(c2.complete);
    let mut got: Vec<String> = packline::record::parcels_of_line(&c1, 1)
        .into_iter()
        .map(|p| p.id)
        .collect();
    got.extend(
        packline::record::parcels_of_line(&c2, 1)
            .into_iter()
            .map(|p| p.id),
    );
    assert_eq!(got, ids);
    let bins = |c: &packline::record::LogContents| {
        c.messages
            .iter()
            .filter(|m| m.topic == "/line/1/bin")
            .map(|m| m.json().unwrap()["items"].as_u64().unwrap())
            .collect::<Vec<_>>()
    };
    let all: u64 = bins(&c1).iter().chain(bins(&c2).iter()).sum();
    assert_eq!(all, 200);
    assert_eq!(
        packline::serve::resume::predecessor(&c2).map(|p| p.file_name().unwrap().to_owned()),
        Some("one.mcap".into())
    );

    // From the second log, the chain: every bin of both logs is counted.
    let third = Server::start(&[
        "--resume",
        log2.to_str().unwrap(),
        "--record",
        log3.to_str().unwrap(),
    ]);
    let st = Conn::open(&third.addr).call(json!({"type": "status"}));
    assert_eq!(st["items"], 0, "the stream ended with its bin closed: {st}");
    assert_eq!(
        st["bins_closed"].as_u64().unwrap() as usize,
        bins(&c1).len() + bins(&c2).len(),
        "{st}"
    );
    assert_eq!(st["steps"].as_u64().unwrap(), 200, "{st}");
    // Resuming into the log it reads is refused.
    let out = Command::new(bin())
        .args(["serve", "--listen", "127.0.0.1:0", "--resume"])
        .arg(&log2)
        .arg("--record")
        .arg(&log2)
        .output()
        .unwrap();
    assert!(!out.status.success());
}

/// A feed whose service dies and comes back (resumed from its log) reconnects by itself and
/// finishes the stream; its counts carry across the broken connection.
#[test]
fn a_feed_reconnects_when_its_service_comes_back() {
    let dir = tempfile::tempdir().unwrap();
    let s = stream(dir.path(), 120, 11);
    let (log1, log2) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let mut first = Server::start(&["--trials", "10", "--record", log1.to_str().unwrap()]);
    let addr = first.addr.clone();
    let feeder = Command::new(bin())
        .args([
            "feed",
            "--stream",
            s.to_str().unwrap(),
            "--connect",
            &addr,
            "--rate",
            "40",
        ])
        .args(["--reconnect-s", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while topic_count(&log1, "/line/1/decision") < 10 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(100));
    }
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    // The same address again, resumed from the log.
    let mut again = Command::new(bin())
        .args(["serve", "--listen", &addr, "--trials", "10", "--resume"])
        .arg(&log1)
        .arg("--record")
        .arg(&log2)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let text = ok_stdout(&feeder.wait_with_output().unwrap());
    assert!(text.contains("line 1: 120 placed"), "{text}");
    // SAFETY: a signal to our own child.
    unsafe {
        common::libc_kill(again.id() as i32, 15);
    }
    assert!(again.wait().unwrap().success());
}

/// `serve --sync`: a placement is on the disk when its ack is sent. The service is killed
/// (SIGKILL) right after the third ack, well inside the log's 2 s flush window, and the log
/// still holds all three placements.
#[test]
fn with_sync_every_acked_placement_is_in_the_log_after_a_kill() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("sync.mcap");
    let mut server = Server::start(&["--record", log.to_str().unwrap(), "--sync"]);
    let mut c = Conn::open(&server.addr);
    for i in 0..3 {
        let id = format!("p{i}");
        let r = c.call(json!({"type": "scan", "id": id, "dims": [20, 20, 20]}));
        assert_eq!(r["type"], "ack", "{r}");
        let r = c.call(json!({"type": "placed", "id": id, "x": i * 20, "y": 0, "orientation": 0}));
        assert_eq!(r["type"], "ack", "{r}");
    }
    // SAFETY: a signal to our own child.
    unsafe {
        common::libc_kill(server.child.id() as i32, 9);
    }
    let _ = server.child.wait();
    let c = packline::record::read_log(&log).expect("the log reads up to where it stops");
    let placed = c
        .messages
        .iter()
        .filter(|m| m.topic == "/line/1/decision")
        .count();
    assert_eq!(placed, 3, "every acknowledged placement is in the log");
}

/// A tokens file with roles: a viewer watches but may not switch (`forbidden`, named), an
/// operator switches and the log says who (role and token name, never the token), a controller
/// places; a bare one-token file keeps working as before (tested throughout `serve_limits`).
#[test]
fn roles_bound_what_a_token_may_do_and_the_log_names_who_switched() {
    let dir = tempfile::tempdir().unwrap();
    let tokens = dir.path().join("tokens.txt");
    std::fs::write(
        &tokens,
        "# role name token\ncontroller plc 0123456789abcdef01\noperator alice 1123456789abcdef01\nviewer wall 2123456789abcdef01\n",
    )
    .unwrap();
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&tokens, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    let log = dir.path().join("roles.mcap");
    let server = Server::start(&[
        "--token-file",
        tokens.to_str().unwrap(),
        "--record",
        log.to_str().unwrap(),
    ]);
    let hello = |c: &mut Conn, t: &str| c.call(json!({"type": "hello", "token": t}));
    let mut viewer = Conn::open(&server.addr);
    let h = hello(&mut viewer, "2123456789abcdef01");
    assert_eq!(
        (h["role"].as_str(), h["name"].as_str()),
        (Some("viewer"), Some("wall")),
        "{h}"
    );
    assert_eq!(viewer.call(json!({"type": "status"}))["type"], "ack");
    let r = viewer.call(json!({"type": "mode", "mode": "PROD"}));
    refused(&r, "forbidden", None);
    assert!(
        r["message"].as_str().unwrap().contains("role viewer")
            && r["message"]
                .as_str()
                .unwrap()
                .contains("needs the operator role"),
        "{r}"
    );
    refused(
        &viewer.call(json!({"type": "scan", "id": "a", "dims": [10, 10, 10]})),
        "forbidden",
        None,
    );
    let mut op = Conn::open(&server.addr);
    assert_eq!(hello(&mut op, "1123456789abcdef01")["role"], "operator");
    refused(&op.call(json!({"type": "plan"})), "forbidden", None);
    let r = op.call(json!({"type": "mode", "mode": "PROD", "by": "shift lead"}));
    assert_eq!(r["type"], "ack", "{r}");
    let mut plc = Conn::open(&server.addr);
    assert_eq!(hello(&mut plc, "0123456789abcdef01")["role"], "controller");
    let r = plc.call(json!({"type": "scan", "id": "a", "dims": [10, 10, 10]}));
    assert_eq!(r["type"], "ack", "{r}");
    drop((viewer, op, plc));
    assert!(server.stop().status.success());
    let v = common::first_mode_switch(&log, 1);
    let by = v["by"].as_str().unwrap();
    assert!(
        by.starts_with("shift lead from 127.0.0.1:")
            && by.ends_with("(role operator, token alice)"),
        "{v}"
    );
    let text = String::from_utf8_lossy(&std::fs::read(&log).unwrap()).into_owned();
    assert!(
        !text.contains("1123456789abcdef01"),
        "the token itself is never logged"
    );
}

/// `site status --json` against two services, one of whose lines was switched to PROD, and a
/// third address where nothing listens: every line of the two, with its mode, and one `down`
/// row; exit 1 because one controller is down. The table form has the same rows.
#[test]
fn site_status_lists_every_line_of_every_controller_with_its_mode() {
    let a = Server::start(&["--lines", "2"]);
    let b = Server::start(&["--lines", "1", "--planner", "policy"]);
    let mut c = Conn::open(&a.addr);
    let r = c.call(json!({"type": "mode", "line": 2, "mode": "PROD"}));
    assert_eq!(r["type"], "ack", "{r}");
    // A port that was free a moment ago: nothing listens there.
    let gone = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let dead = gone.local_addr().unwrap().to_string();
    drop(gone);
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["site", "status", "--json", "--wait-s", "2"])
        .args(["--connect", &format!("dock-1={}", a.addr)])
        .args(["--connect", &format!("dock-2={}", b.addr)])
        .args(["--connect", &format!("dock-3={dead}")])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "a controller is down: {text}");
    let rows: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let mode = |line: &str| {
        rows.iter()
            .find(|r| r["line"] == line)
            .map(|r| r["mode"].clone())
            .unwrap_or_else(|| panic!("no row for {line}: {text}"))
    };
    assert_eq!(mode("dock-1/1"), "MPC");
    assert_eq!(mode("dock-1/2"), "PROD");
    assert_eq!(mode("dock-2/1"), "PROD");
    let down = rows.iter().find(|r| r["controller"] == "dock-3").unwrap();
    assert!(
        down["state"].as_str().unwrap().starts_with("down"),
        "{down}"
    );
    assert_eq!(rows.len(), 4, "{text}");
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["site", "status", "--connect", &format!("dock-1={}", a.addr)])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{table}");
    assert!(
        table.starts_with("line ") && table.contains("dock-1/2") && table.contains("PROD"),
        "{table}"
    );
}

/// A feed stopped by Ctrl-C (SIGINT) or SIGTERM stops as at the end of its duration: it prints
/// its report and exits 0.
#[test]
fn a_feed_stopped_by_a_signal_still_reports() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s.csv");
    let g = packline(&["gen", "--preset", "jd-like", "--n", "3000", "--seed", "4"]);
    std::fs::write(&s, &g.stdout).unwrap();
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let server = Server::start(&["--planner", "policy"]);
        let feed = Command::new(bin())
            .args([
                "feed",
                "--stream",
                s.to_str().unwrap(),
                "--connect",
                &server.addr,
            ])
            .args(["--rate", "50"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut c = Conn::open(&server.addr);
        let deadline = std::time::Instant::now() + Duration::from_secs(60);
        while c.call(json!({"type": "status"}))["steps"].as_u64().unwrap() <= 5 {
            assert!(
                std::time::Instant::now() < deadline,
                "the feed placed nothing"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: a signal to the child this test started.
        unsafe {
            libc::kill(feed.id() as i32, signal);
        }
        let out = feed.wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{signal}: {text}");
        assert!(
            text.contains("all lines:") && text.contains("(stream not finished)"),
            "{signal}: {text}"
        );
        drop(server);
    }
}
