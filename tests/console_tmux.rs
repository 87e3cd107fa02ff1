//! One extra run of the console under tmux, where tmux exists (the console's end-to-end tests
//! are in `console_pty.rs` and need no tmux): the same keys through a second terminal emulator.

use std::process::Command;
use std::time::{Duration, Instant};

fn tmux(args: &[&str]) -> Option<String> {
    let out = Command::new("tmux").args(args).output().ok()?;
    Some(String::from_utf8_lossy(&out.stdout).into_owned())
}

fn wait_for(session: &str, needles: &[&str], timeout: Duration) -> String {
    let start = Instant::now();
    loop {
        let screen = tmux(&["capture-pane", "-t", session, "-p"]).unwrap_or_default();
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
fn under_tmux_the_operator_switches_a_line_and_quits() {
    if tmux(&["-V"]).is_none() {
        eprintln!(
            "tmux is not installed: skipping the tmux run (console_pty.rs covers the console)"
        );
        return;
    }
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
        &["1 line 1 PROD", "4 line 4 MPC", "A/B"],
        Duration::from_secs(60),
    );
    tmux(&["send-keys", "-t", &session, "m"]);
    wait_for(
        &session,
        &["Switch line 1 to MPC?"],
        Duration::from_secs(20),
    );
    tmux(&["send-keys", "-t", &session, "y"]);
    wait_for(&session, &["1 line 1 MPC"], Duration::from_secs(60));
    tmux(&["send-keys", "-t", &session, "q"]);
    let start = Instant::now();
    while !exit.exists() && start.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let code = std::fs::read_to_string(&exit).unwrap_or_default();
    tmux(&["kill-session", "-t", &session]);
    assert_eq!(code.trim(), "0", "packline exits 0 after q");
}

/// `tmux kill-server` under a running console, as a dropped ssh session does to its pty: the
/// console is gone within a few seconds (the closing note times it: under 2 s on an idle
/// machine) and its recording is complete. Its own tmux server (`-L`), so no other is touched.
#[test]
fn tmux_kill_server_ends_the_console_and_its_recording_is_complete() {
    if tmux(&["-V"]).is_none() {
        eprintln!("tmux is not installed: skipping (console_pty.rs hangs up a pty itself)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("console.mcap");
    let pidfile = dir.path().join("pid");
    let socket = format!("packline-kill-{}", std::process::id());
    // `exec`, so the pane's process is the console itself and its pid is the pane's.
    let cmd = format!(
        "echo $$ > {}; exec {} console --record {} --rate 20 --budget-ms 10",
        pidfile.display(),
        env!("CARGO_BIN_EXE_packline"),
        log.display()
    );
    let t = |args: &[&str]| {
        let mut all = vec!["-L", socket.as_str()];
        all.extend_from_slice(args);
        tmux(&all)
    };
    t(&[
        "new-session",
        "-d",
        "-s",
        "k",
        "-x",
        "120",
        "-y",
        "40",
        &cmd,
    ]);
    let start = Instant::now();
    let screen = loop {
        let screen = t(&["capture-pane", "-t", "k", "-p"]).unwrap_or_default();
        if screen.contains("REC ") || start.elapsed() > Duration::from_secs(60) {
            break screen;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert!(
        screen.contains("REC "),
        "the console did not start:\n{screen}"
    );
    let pid: i32 = std::fs::read_to_string(&pidfile)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    t(&["kill-server"]);
    let killed = Instant::now();
    // SAFETY: signal 0 only asks whether the process exists.
    let alive = || unsafe { libc_kill(pid, 0) } == 0 && !zombie(pid);
    while alive() && killed.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!alive(), "the console outlived its terminal by 30 s");
    eprintln!(
        "the console was gone {:?} after tmux kill-server",
        killed.elapsed()
    );
    let c = packline::record::read_log(&log).expect("the recording reads");
    assert!(c.complete, "the recording is complete");
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

/// A process that exited but was not reaped yet (tmux's server is gone, so nobody may reap it).
fn zombie(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            s.rsplit(')')
                .next()
                .is_some_and(|r| r.trim_start().starts_with('Z'))
        })
        .unwrap_or(false)
}
