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
