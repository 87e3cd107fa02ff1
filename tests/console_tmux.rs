//! The console in a real terminal: tmux at 120×40, keys sent as an operator types them.

use std::process::Command;

mod common;
use std::time::{Duration, Instant};

fn tmux(args: &[&str]) -> String {
    let out = Command::new("tmux")
        .args(args)
        .output()
        .expect("tmux runs (.ci/run installs it)");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Waits until the pane shows every one of `needles` at once and returns that screen. A frame can
/// be captured while it is being written, so a test waits for all it checks, never for one part
/// of a frame and then asserts on another part.
fn wait_for(session: &str, needles: &[&str], timeout: Duration) -> String {
    let start = Instant::now();
    loop {
        let screen = tmux(&["capture-pane", "-t", session, "-p"]);
        if needles.iter().all(|n| screen.contains(n)) {
            return screen;
        }
        if start.elapsed() > timeout {
            let missing: Vec<&&str> = needles.iter().filter(|n| !screen.contains(**n)).collect();
            panic!("after {timeout:?} the screen lacks {missing:?}:\n{screen}");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn operator_switches_line_one_to_mpc_and_quits() {
    let session = format!("packline-e2e-{}", std::process::id());
    let exit = std::env::temp_dir().join(format!("{session}.exit"));
    let _ = std::fs::remove_file(&exit);
    let cmd = format!(
        "{}; echo $? > {}",
        env!("CARGO_BIN_EXE_packline"),
        exit.display()
    );
    tmux(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "120",
        "-y",
        "40",
        &cmd,
    ]);
    wait_for(
        &session,
        &[
            "1 line 1 PROD",
            "2 line 2 PROD",
            "3 line 3 MPC",
            "4 line 4 MPC",
            "height map",
            "lookahead",
            "A/B",
        ],
        Duration::from_secs(30),
    );
    tmux(&["send-keys", "-t", &session, "1"]);
    tmux(&["send-keys", "-t", &session, "m"]);
    wait_for(&session, &["Switch line 1 to MPC?"], Duration::from_secs(5));
    tmux(&["send-keys", "-t", &session, "y"]);
    wait_for(&session, &["1 line 1 MPC"], Duration::from_secs(15));
    tmux(&["send-keys", "-t", &session, "?"]);
    wait_for(
        &session,
        &[" keys ", "switch the line between PROD and MPC"],
        Duration::from_secs(5),
    );
    tmux(&["send-keys", "-t", &session, "Escape"]);
    tmux(&["send-keys", "-t", &session, "q"]);
    let start = Instant::now();
    while !exit.exists() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let code = std::fs::read_to_string(&exit).unwrap_or_default();
    tmux(&["kill-session", "-t", &session]);
    assert_eq!(code.trim(), "0", "packline exits 0 after q");
}

#[test]
fn a_small_terminal_gets_a_message_not_a_broken_layout() {
    let session = format!("packline-small-{}", std::process::id());
    tmux(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "60",
        "-y",
        "20",
        env!("CARGO_BIN_EXE_packline"),
    ]);
    let screen = wait_for(
        &session,
        &["at least 80×24", "Enlarge"],
        Duration::from_secs(20),
    );
    tmux(&["send-keys", "-t", &session, "q"]);
    std::thread::sleep(Duration::from_millis(300));
    tmux(&["kill-session", "-t", &session]);
    let flat = screen.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        flat.contains("packline needs a terminal of at least 80×24; this one is 60×20"),
        "{screen}"
    );
}

#[test]
fn replay_steps_and_seeks_a_sample_log_and_quits() {
    let session = format!("packline-replay-{}", std::process::id());
    let exit = std::env::temp_dir().join(format!("{session}.exit"));
    let _ = std::fs::remove_file(&exit);
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sample-logs/jd-policy-then-mpc.mcap"
    );
    let cmd = format!(
        "{} replay {log}; echo $? > {}",
        env!("CARGO_BIN_EXE_packline"),
        exit.display()
    );
    tmux(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "120",
        "-y",
        "40",
        &cmd,
    ]);
    wait_for(
        &session,
        &[
            "replay: decision 1/300 · bin 0",
            "1 line 1 PROD",
            "height map",
        ],
        Duration::from_secs(20),
    );
    tmux(&["send-keys", "-t", &session, "."]);
    wait_for(
        &session,
        &["replay: decision 2/300 · bin 0"],
        Duration::from_secs(5),
    );
    tmux(&["send-keys", "-t", &session, ">"]);
    wait_for(&session, &["· bin 1"], Duration::from_secs(5));
    tmux(&["send-keys", "-t", &session, "<"]);
    wait_for(
        &session,
        &["replay: decision 1/300 · bin 0"],
        Duration::from_secs(5),
    );
    tmux(&["send-keys", "-t", &session, "End"]);
    wait_for(
        &session,
        &["replay: decision 300/300", "1 line 1 MPC"],
        Duration::from_secs(5),
    );
    tmux(&["send-keys", "-t", &session, "q"]);
    let start = Instant::now();
    while !exit.exists() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let code = std::fs::read_to_string(&exit).unwrap_or_default();
    tmux(&["kill-session", "-t", &session]);
    assert_eq!(code.trim(), "0");
}

/// `packline --record out.mcap --same-stream`: every line is recorded while the console runs,
/// the operator's switch is in the log, and all lines saw the same parcels.
#[test]
fn console_records_every_line_and_same_stream_pairs_them() {
    let session = format!("packline-rec-{}", std::process::id());
    let dir = std::env::temp_dir().join(&session);
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("console.mcap");
    let exit = dir.join("exit");
    let cmd = format!(
        "{} console --record {} --same-stream --rate 20 --budget-ms 20; echo $? > {}",
        env!("CARGO_BIN_EXE_packline"),
        log.display(),
        exit.display()
    );
    tmux(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "120",
        "-y",
        "40",
        &cmd,
    ]);
    // The status bar says it records, and the A/B panel has its paired row.
    wait_for(
        &session,
        &["4 line 4 MPC", "REC ", "MPC − PROD, same parcels"],
        Duration::from_secs(30),
    );
    tmux(&["send-keys", "-t", &session, "m"]);
    wait_for(&session, &["Switch line 1"], Duration::from_secs(5));
    tmux(&["send-keys", "-t", &session, "y"]);
    wait_for(&session, &["1 line 1 MPC"], Duration::from_secs(15));
    std::thread::sleep(Duration::from_secs(2));
    tmux(&["send-keys", "-t", &session, "q"]);
    let start = Instant::now();
    while !exit.exists() && start.elapsed() < Duration::from_secs(15) {
        std::thread::sleep(Duration::from_millis(100));
    }
    tmux(&["kill-session", "-t", &session]);
    assert_eq!(std::fs::read_to_string(&exit).unwrap().trim(), "0");

    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["inspect", log.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    for k in 1..=4 {
        assert!(text.contains(&format!("/line/{k}/decision")), "{text}");
    }
    assert!(
        text.contains("/line/1/mode"),
        "the switch is logged: {text}"
    );
    // Same stream: the first parcels each line placed are the same parcels.
    let c = packline_read(&log);
    assert!(c.complete, "q finishes the log");
    let firsts: Vec<Vec<(String, [u16; 3])>> = (1..=4)
        .map(|k| {
            packline::record::parcels_of_line(&c, k)
                .into_iter()
                .take(5)
                .map(|p| (p.id, [p.dims.l, p.dims.w, p.dims.h]))
                .collect()
        })
        .collect();
    assert!(firsts[0].len() == 5, "{firsts:?}");
    assert!(firsts.iter().all(|f| f == &firsts[0]), "{firsts:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn packline_read(p: &std::path::Path) -> packline::record::LogContents {
    packline::record::read_log(p).expect("the console's log reads back")
}

/// `packline console --connect`: a service's lines, fed by `packline feed`, shown as simulated
/// ones are; a mode switch from the console goes to the service, which logs it.
#[test]
fn console_attached_to_a_service_switches_its_line() {
    let session = format!("packline-connect-{}", std::process::id());
    let dir = std::env::temp_dir().join(&session);
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("serve.mcap");
    let stream = dir.join("s.csv");
    let generated = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["gen", "--preset", "jd-like", "--n", "3000", "--seed", "2"])
        .output()
        .unwrap();
    std::fs::write(&stream, generated.stdout).unwrap();
    let server = common::Server::start(&[
        "--lines",
        "2",
        "--trials",
        "20",
        "--record",
        log.to_str().unwrap(),
    ]);
    let addr = server.addr.clone();
    let mut feed = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args([
            "feed",
            "--stream",
            stream.to_str().unwrap(),
            "--connect",
            &addr,
        ])
        .args(["--lines", "2", "--rate", "10"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let exit = dir.join("exit");
    let cmd = format!(
        "{} console --connect {addr}; echo $? > {}",
        env!("CARGO_BIN_EXE_packline"),
        exit.display()
    );
    tmux(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "120",
        "-y",
        "40",
        &cmd,
    ]);
    let service = format!("service {addr}");
    wait_for(
        &session,
        &["1 line 1 MPC", "2 line 2 MPC", &service],
        Duration::from_secs(30),
    );
    tmux(&["send-keys", "-t", &session, "m"]);
    wait_for(
        &session,
        &["Switch line 1 to PROD?"],
        Duration::from_secs(5),
    );
    tmux(&["send-keys", "-t", &session, "y"]);
    // The service switched the line.
    wait_for(&session, &["1 line 1 PROD"], Duration::from_secs(15));
    tmux(&["send-keys", "-t", &session, "q"]);
    let start = Instant::now();
    while !exit.exists() && start.elapsed() < Duration::from_secs(15) {
        std::thread::sleep(Duration::from_millis(100));
    }
    tmux(&["kill-session", "-t", &session]);
    assert_eq!(std::fs::read_to_string(&exit).unwrap().trim(), "0");
    let _ = feed.kill();
    let _ = feed.wait();
    assert!(server.stop().status.success());
    let c = packline::record::read_log(&log).unwrap();
    let switch = c
        .messages
        .iter()
        .find(|m| m.topic == "/line/1/mode")
        .expect("the switch is logged");
    let v: serde_json::Value = serde_json::from_slice(&switch.data).unwrap();
    assert_eq!(
        (v["to"].as_str(), v["by"].as_str()),
        (Some("PROD"), Some("console operator")),
        "{v}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A recording console that gets SIGHUP (its ssh session dropped) or SIGTERM quits as `q` does:
/// the log is finished, not cut off.
#[test]
fn a_hangup_finishes_the_consoles_recording() {
    for (sig, name) in [(1, "hup"), (15, "term")] {
        let session = format!("packline-{name}-{}", std::process::id());
        let dir = std::env::temp_dir().join(&session);
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("console.mcap");
        let pid = dir.join("pid");
        let exit = dir.join("exit");
        let cmd = format!(
            "{} console --record {} --rate 20 --budget-ms 10 & echo $! > {}; wait $!; echo $? > {}",
            env!("CARGO_BIN_EXE_packline"),
            log.display(),
            pid.display(),
            exit.display()
        );
        tmux(&[
            "new-session",
            "-d",
            "-s",
            &session,
            "-x",
            "120",
            "-y",
            "40",
            &cmd,
        ]);
        wait_for(&session, &["REC "], Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(500));
        let p: i32 = std::fs::read_to_string(&pid)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        // SAFETY: a signal to the console this test started.
        unsafe {
            common::libc_kill(p, sig);
        }
        let start = Instant::now();
        while !exit.exists() && start.elapsed() < Duration::from_secs(15) {
            std::thread::sleep(Duration::from_millis(100));
        }
        tmux(&["kill-session", "-t", &session]);
        assert_eq!(
            std::fs::read_to_string(&exit).unwrap().trim(),
            "0",
            "{name}"
        );
        let c = packline_read(&log);
        assert!(c.complete, "{name}: the log is finished");
        assert!(c.messages.iter().any(|m| m.topic == "/line/1/decision"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
