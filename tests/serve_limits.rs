//! The service under what a plant network and a tired operator do to it: a search that must
//! not hold its line, limits that refuse by name, a token beyond loopback, logs that survive
//! `kill -9` and are never overwritten, and exactly one reply per request.

mod common;

use std::io::{BufRead, Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use serde_json::{Value, json};

use common::{Conn, Server, refused};

const BIN: &str = env!("CARGO_BIN_EXE_packline");

fn scan(c: &mut Conn, line: u32, id: &str) -> Value {
    c.call(json!({"type": "scan", "line": line, "id": id, "dims": [20, 20, 20]}))
}

/// The next message that is not a `view`.
fn next_reply(c: &mut Conn) -> Value {
    loop {
        let mut s = String::new();
        c.r.read_line(&mut s).unwrap();
        let v: Value = serde_json::from_str(&s).unwrap_or_else(|e| panic!("{e}: {s:?}"));
        if v["type"] != "view" {
            return v;
        }
    }
}

/// Whether the service has sent `c` nothing yet (its reply is still being worked on).
fn nothing_yet(c: &mut Conn) -> bool {
    if !c.r.buffer().is_empty() {
        return false;
    }
    c.w.set_nonblocking(true).unwrap();
    let mut b = [0u8; 1];
    let r = c.w.peek(&mut b);
    c.w.set_nonblocking(false).unwrap();
    matches!(r, Err(e) if e.kind() == std::io::ErrorKind::WouldBlock)
}

/// A 5 s search on line 1: meanwhile a `status` of line 1, a scan on line 1 and a plan on line
/// 2 are answered, and a second plan on line 1 with a 50 ms deadline gets the policy's move,
/// marked as a fallback, all before the search ends. (Order, not time, is asserted; the
/// closing note measures the latencies.)
#[test]
fn a_search_does_not_hold_its_line_or_the_others() {
    // The scans come faster than a line's pace: --scan-share 0 keeps them from timing the
    // search (a plan without a deadline is timed by the scan interval before --budget-ms).
    let s = Server::start(&["--lines", "2", "--budget-ms", "5000", "--scan-share", "0"]);
    let mut a = Conn::open(&s.addr);
    for i in 0..5 {
        assert_eq!(scan(&mut a, 1, &format!("p{i}"))["type"], "ack");
    }
    a.w.write_all(b"{\"type\": \"plan\", \"line\": 1, \"req\": \"slow\"}\n")
        .unwrap();
    // The search has begun once line 1's plan is out of the reader; a status can tell only by
    // answering, so ask until it does, then check the slow plan is still running.
    let mut b = Conn::open(&s.addr);
    let status = b.call(json!({"type": "status", "line": 1}));
    assert_eq!(status["type"], "ack", "{status}");
    assert_eq!(scan(&mut b, 1, "late-scan")["type"], "ack");
    assert_eq!(scan(&mut b, 2, "q0")["type"], "ack");
    let other = b.call(json!({"type": "plan", "line": 2, "deadline_ms": 2000}));
    assert_eq!(other["type"], "placement", "{other}");
    let second = b.call(json!({"type": "plan", "line": 1, "deadline_ms": 50}));
    assert_eq!(second["type"], "placement", "{second}");

    assert_eq!(
        second["fallback"], true,
        "a plan that cannot get the line's search falls back: {second}"
    );
    assert!(
        nothing_yet(&mut a),
        "the 5 s search ended before the other requests were answered"
    );
    let slow = next_reply(&mut a);
    assert_eq!(slow["type"], "placement", "{slow}");
    assert_eq!(slow["req"], "slow");
    assert_eq!(slow["fallback"], false, "{slow}");
}

#[test]
fn each_limit_refuses_by_name() {
    let s = Server::start(&[
        "--max-connections",
        "3",
        "--max-queue",
        "2",
        "--trials",
        "10",
    ]);
    let mut c1 = Conn::open(&s.addr);
    let mut c2 = Conn::open(&s.addr);
    let mut c3 = Conn::open(&s.addr);
    for c in [&mut c1, &mut c2, &mut c3] {
        assert_eq!(c.call(json!({"type": "status"}))["type"], "ack");
    }
    // A fourth connection is told why, then closed.
    let mut c4 = Conn::open(&s.addr);
    let mut line = String::new();
    c4.r.read_line(&mut line).unwrap();
    refused(
        &serde_json::from_str(&line).unwrap(),
        "too_many_connections",
        None,
    );
    let mut rest = Vec::new();
    assert_eq!(
        c4.r.read_to_end(&mut rest).unwrap(),
        0,
        "then the connection closes"
    );
    drop(c4);

    // Ids: at most 128 bytes; never twice while queued (however long ago they were scanned).
    refused(&scan(&mut c1, 1, &"x".repeat(129)), "bad_field", Some("id"));
    assert_eq!(scan(&mut c1, 1, &"x".repeat(128))["type"], "ack");
    refused(
        &scan(&mut c1, 1, &"x".repeat(128)),
        "duplicate_scan",
        Some("id"),
    );
    // The queue: at most 2 parcels.
    assert_eq!(scan(&mut c1, 1, "b")["type"], "ack");
    refused(&scan(&mut c1, 1, "c"), "queue_full", Some("id"));

    // One watch per connection.
    let w = c2.call(json!({"type": "watch", "req": 1}));
    assert_eq!(w["type"], "ack", "{w}");
    c2.w.write_all(b"{\"type\": \"watch\", \"req\": 2}\n")
        .unwrap();
    let again = next_reply(&mut c2);
    refused(&again, "already_watching", None);
    assert_eq!(again["req"], 2);
}

#[test]
fn an_idle_connection_is_closed_and_told_why() {
    let s = Server::start(&["--idle-timeout-s", "0.5"]);
    let mut c = Conn::open(&s.addr);
    assert_eq!(c.call(json!({"type": "status"}))["type"], "ack");
    let mut line = String::new();
    c.r.read_line(&mut line).unwrap();
    refused(&serde_json::from_str(&line).unwrap(), "idle_timeout", None);
    let mut rest = Vec::new();
    assert_eq!(c.r.read_to_end(&mut rest).unwrap(), 0);
    // A watcher sends nothing by design, and stays.
    let mut w = Conn::open(&s.addr);
    assert_eq!(w.call(json!({"type": "watch"}))["type"], "ack");
    // A connection opened after the watch, and silent, is closed: by then the watcher has been
    // silent past the timeout too (a condition, not a sleep).
    let mut quiet = Conn::open(&s.addr);
    assert_eq!(quiet.call(json!({"type": "status"}))["type"], "ack");
    let mut line = String::new();
    quiet.r.read_line(&mut line).unwrap();
    refused(&serde_json::from_str(&line).unwrap(), "idle_timeout", None);
    let mut b = Conn::open(&s.addr);
    assert_eq!(scan(&mut b, 1, "seen-by-the-watcher")["type"], "ack");
    let mut got = false;
    for _ in 0..10 {
        let mut s = String::new();
        w.r.read_line(&mut s).unwrap();
        if s.contains("seen-by-the-watcher") {
            got = true;
            break;
        }
    }
    assert!(got, "the watcher still gets views after the idle timeout");
}

#[test]
fn beyond_loopback_a_token_is_required_and_checked() {
    let out = Command::new(BIN)
        .args(["serve", "--listen", "0.0.0.0:0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--token-file"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short");
    std::fs::write(&short, "abc\n").unwrap();
    let out = Command::new(BIN)
        .args(["serve", "--listen", "0.0.0.0:0", "--token-file"])
        .arg(&short)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("line 1"), "{err}");

    let file = dir.path().join("token");
    std::fs::write(&file, "0123456789abcdef0123456789abcdef\n").unwrap();
    let s = Server::start(&["--token-file", file.to_str().unwrap()]);
    // No hello: refused and closed.
    let mut c = Conn::open(&s.addr);
    refused(&c.call(json!({"type": "status"})), "unauthorized", None);
    let mut rest = Vec::new();
    assert_eq!(c.r.read_to_end(&mut rest).unwrap(), 0);
    // A wrong token: refused and closed.
    let mut c = Conn::open(&s.addr);
    refused(
        &c.call(json!({"type": "hello", "token": "guess"})),
        "unauthorized",
        Some("token"),
    );
    // The right one: served.
    let mut c = Conn::open(&s.addr);
    let hello = c.call(json!({"type": "hello", "token": "0123456789abcdef0123456789abcdef"}));
    assert_eq!(hello["type"], "ack", "{hello}");
    assert_eq!(c.call(json!({"type": "status"}))["type"], "ack");
}

/// With a token, connections that have not said `hello` sit in seats of their own: silent ones
/// cannot take the controller's, are refused by name past their limit, and are closed when
/// `hello` is overdue, blank lines or not.
#[test]
fn silent_connections_never_take_the_controllers_seats() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("token");
    let token = "0123456789abcdef0123456789abcdef";
    std::fs::write(&file, format!("{token}\n")).unwrap();
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    let s = Server::start(&[
        "--token-file",
        file.to_str().unwrap(),
        "--max-connections",
        "1",
        "--max-unauthenticated",
        "2",
        "--hello-timeout-s",
        "1",
    ]);
    let mut controller = Conn::open(&s.addr);
    assert_eq!(
        controller.call(json!({"type": "hello", "token": token}))["type"],
        "ack"
    );
    // Seats are taken in the order connections are accepted: these two take both
    // unauthenticated seats, and the third is refused.
    let mut silent = Conn::open(&s.addr);
    let mut second = Conn::open(&s.addr);
    let mut third = Conn::open(&s.addr);
    let mut line = String::new();
    third.r.read_line(&mut line).unwrap();
    refused(
        &serde_json::from_str(&line).unwrap(),
        "too_many_unauthenticated",
        None,
    );
    // Blank lines are not activity: `hello` is overdue all the same, and the connection is
    // told so and closed.
    silent.w.write_all(b"\n \n\n").unwrap();
    let mut line = String::new();
    silent.r.read_line(&mut line).unwrap();
    refused(&serde_json::from_str(&line).unwrap(), "hello_timeout", None);
    let mut rest = Vec::new();
    assert_eq!(silent.r.read_to_end(&mut rest).unwrap(), 0);
    let mut line = String::new();
    second.r.read_line(&mut line).unwrap();
    refused(&serde_json::from_str(&line).unwrap(), "hello_timeout", None);
    assert_eq!(second.r.read_to_end(&mut rest).unwrap(), 0);
    // The controller is served throughout; a second controller, seated among the
    // unauthenticated now that the silent ones are gone, finds the one seat taken.
    assert_eq!(controller.call(json!({"type": "status"}))["type"], "ack");
    refused(
        &Conn::open(&s.addr).call(json!({"type": "hello", "token": token})),
        "too_many_connections",
        None,
    );
}

fn decisions(path: &std::path::Path) -> usize {
    match packline::record::read_log(path) {
        Ok(c) => c
            .messages
            .iter()
            .filter(|m| m.topic == "/line/1/decision")
            .count(),
        Err(_) => 0,
    }
}

/// Five placements, then the line goes quiet: within the flush interval the log holds all five
/// without another event, so `kill -9` loses none. And a log is never overwritten unasked.
#[test]
fn a_quiet_line_is_on_disk_before_a_kill_and_logs_are_not_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("serve.mcap");
    let mut s = Server::start(&["--record", log.to_str().unwrap(), "--trials", "10"]);
    let mut c = Conn::open(&s.addr);
    for i in 0..5 {
        assert_eq!(scan(&mut c, 1, &format!("p{i}"))["type"], "ack");
        let p = c.call(json!({"type": "plan"}));
        let pl = &p["placement"];
        let placed = c.call(json!({"type": "placed", "id": format!("p{i}"),
            "x": pl["x"], "y": pl["y"], "orientation": pl["orientation"]}));
        assert_eq!(placed["type"], "ack", "{placed}");
    }
    // Wait on the condition (the flusher runs every 250 ms and flushes what is 2 s old).
    let start = Instant::now();
    while decisions(&log) < 5 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(100));
    }
    s.child.kill().unwrap();
    s.child.wait().unwrap();
    assert_eq!(decisions(&log), 5, "every placement survives kill -9");

    let out = Command::new(BIN)
        .args(["serve", "--listen", "127.0.0.1:0", "--record"])
        .arg(&log)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--force"), "{err}");
    assert_eq!(decisions(&log), 5, "the refused start left the log alone");
    let mut forced = Command::new(BIN)
        .args(["serve", "--listen", "127.0.0.1:0", "--force", "--record"])
        .arg(&log)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufReader::new(forced.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.contains("listening on"), "{first}");
    forced.kill().unwrap();
    forced.wait().unwrap();
}

/// A request of any kind, valid or not.
fn request() -> impl Strategy<Value = String> {
    let id = prop::sample::select(vec!["a", "b", "c", "d"]);
    prop_oneof![
        (id.clone(), 0u16..120)
            .prop_map(|(id, d)| json!({"type": "scan", "id": id, "dims": [d, 20, 10]}).to_string()),
        (0u32..4).prop_map(|l| json!({"type": "plan", "line": l, "deadline_ms": 30}).to_string()),
        (id, 0u16..100, 0u16..100, 0u8..8).prop_map(|(id, x, y, o)| {
            json!({"type": "placed", "id": id, "x": x, "y": y, "orientation": o}).to_string()
        }),
        Just(json!({"type": "bin_closed"}).to_string()),
        prop::sample::select(vec!["PROD", "MPC", "x"])
            .prop_map(|m| json!({"type": "mode", "mode": m}).to_string()),
        Just(json!({"type": "status"}).to_string()),
        Just(json!({"type": "watch"}).to_string()),
        Just(json!({"type": "hello", "token": "t"}).to_string()),
        Just(json!({"type": "nope"}).to_string()),
        "[ -~]{0,20}".prop_map(|s| format!("{{\"type\": {s}")),
    ]
}

/// However a controller mixes valid and invalid requests, each gets exactly one reply, in order
/// (views aside), and the connection stays up. The service is this test's own (a static one
/// would never be dropped, so never killed: it outlived the test process).
#[test]
fn every_request_gets_exactly_one_reply() {
    let service = Server::start(&["--lines", "2", "--trials", "10"]);
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: 24,
        ..ProptestConfig::default()
    });
    let sequences = prop::collection::vec(request(), 1..30);
    let result = runner.run(&sequences, |reqs| {
        let mut c = Conn::open(&service.addr);
        for (i, r) in reqs.iter().enumerate() {
            // Tag each request that parses as an object, so replies can be matched.
            let tagged = match serde_json::from_str::<Value>(r) {
                Ok(Value::Object(mut o)) => {
                    o.insert("req".into(), json!(i));
                    Value::Object(o).to_string()
                }
                _ => r.clone(),
            };
            c.w.write_all(tagged.as_bytes()).unwrap();
            c.w.write_all(b"\n").unwrap();
        }
        c.w.write_all(b"{\"type\": \"status\", \"req\": \"last\"}\n")
            .unwrap();
        let mut replies = Vec::new();
        loop {
            let v = next_reply(&mut c);
            if v["req"] == "last" {
                break;
            }
            replies.push(v);
        }
        prop_assert_eq!(replies.len(), reqs.len(), "{:?}", replies);
        for (i, v) in replies.iter().enumerate() {
            if !v["req"].is_null() {
                prop_assert_eq!(&v["req"], &json!(i));
            }
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// `inspect` lists a line's mode changes one per row, and past ten only the first and last
/// five with the count between (a day of switches was one line of 6,545).
#[test]
fn inspect_lists_many_mode_changes_in_rows() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("modes.mcap");
    let s = Server::start(&[
        "--planner",
        "mpc",
        "--trials",
        "5",
        "--record",
        log.to_str().unwrap(),
    ]);
    let mut c = Conn::open(&s.addr);
    for i in 0..30 {
        let mode = if i % 2 == 0 { "prod" } else { "mpc" };
        let r = c.call(json!({"type": "mode", "mode": mode}));
        assert_eq!(r["type"], "ack", "{r}");
    }
    drop(c);
    assert!(s.stop().status.success());
    let out = Command::new(BIN).arg("inspect").arg(&log).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("  line 1 mode changes: 30\n"), "{text}");
    let rows: Vec<&str> = text.lines().filter(|l| l.contains(" at step ")).collect();
    assert_eq!(rows.len(), 10, "{text}");
    assert!(rows.iter().all(|r| r.starts_with("    ")));
    assert!(text.contains("    … 20 more …\n"), "{text}");
}
