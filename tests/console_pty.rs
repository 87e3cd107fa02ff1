//! The console in a real terminal: a pseudo-terminal of 120×40 (or smaller) driven from the test
//! itself, its output read through a terminal emulator, keys sent as the bytes a terminal sends.
//! No tmux needed (`console_tmux.rs` adds one tmux run where tmux exists).

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::term::Term;

const BIN: &str = env!("CARGO_BIN_EXE_packline");
/// Generous: the suite runs these beside every other test binary on two busy cores.
const LONG: Duration = Duration::from_secs(60);
const SHORT: Duration = Duration::from_secs(20);

#[test]
fn operator_switches_line_one_to_mpc_and_quits() {
    let mut t = Term::start(BIN, &[], 120, 40);
    t.wait_for(
        &[
            "1 line 1 PROD",
            "2 line 2 PROD",
            "3 line 3 MPC",
            "4 line 4 MPC",
            "height map",
            "lookahead",
            "A/B",
        ],
        LONG,
    );
    t.send(&["1", "m"]);
    t.wait_for(&["Switch line 1 to MPC?"], SHORT);
    t.send(&["y"]);
    t.wait_for(&["1 line 1 MPC"], LONG);
    t.send(&["?"]);
    t.wait_for(&[" keys ", "switch the line between PROD and MPC"], SHORT);
    // Escape alone: a terminal reads Escape and a key at once as Alt and the key.
    t.send(&["Escape"]);
    t.wait_without(&["switch the line between PROD and MPC"], SHORT);
    t.send(&["q"]);
    assert_eq!(t.wait_exit(SHORT), Some(0), "packline exits 0 after q");
}

#[test]
fn a_small_terminal_gets_a_message_not_a_broken_layout() {
    let mut t = Term::start(BIN, &[], 60, 20);
    let screen = t.wait_for(&["at least 80×24", "Enlarge"], LONG);
    let flat = screen.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        flat.contains("packline needs a terminal of at least 80×24; this one is 60×20"),
        "{screen}"
    );
    t.send(&["q"]);
    assert_eq!(t.wait_exit(SHORT), Some(0));
}

#[test]
fn replay_steps_and_seeks_a_sample_log_and_quits() {
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sample-logs/jd-policy-then-mpc.mcap"
    );
    let mut t = Term::start(BIN, &["replay", log], 120, 40);
    t.wait_for(
        &[
            "replay: decision 1/300 · bin 0",
            "1 line 1 PROD",
            "height map",
        ],
        LONG,
    );
    t.send(&["."]);
    t.wait_for(&["replay: decision 2/300 · bin 0"], SHORT);
    t.send(&[">"]);
    t.wait_for(&["· bin 1"], SHORT);
    t.send(&["<"]);
    t.wait_for(&["replay: decision 1/300 · bin 0"], SHORT);
    t.send(&["End"]);
    t.wait_for(&["replay: decision 300/300", "1 line 1 MPC"], SHORT);
    t.send(&["q"]);
    assert_eq!(t.wait_exit(SHORT), Some(0));
}

fn packline_read(p: &std::path::Path) -> packline::record::LogContents {
    packline::record::read_log(p).expect("the console's log reads back")
}

/// `packline --record out.mcap --same-stream`: every line is recorded while the console runs,
/// the operator's switch is in the log, and all lines saw the same parcels.
#[test]
fn console_records_every_line_and_same_stream_pairs_them() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("console.mcap");
    let mut t = Term::start(
        BIN,
        &[
            "console",
            "--record",
            log.to_str().unwrap(),
            "--same-stream",
            "--rate",
            "20",
            "--budget-ms",
            "20",
            "--forecast",
            "2",
        ],
        120,
        40,
    );
    // The status bar says it records, and the A/B panel has its paired row.
    t.wait_for(&["4 line 4 MPC", "REC ", "A/B on the same parcels"], LONG);
    t.send(&["m"]);
    t.wait_for(&["Switch line 1"], SHORT);
    t.send(&["y"]);
    // Line 1's first decisions in MPC mode are on screen (its search's trajectories).
    t.wait_for(
        &["1 line 1 MPC", "height map: line 1", "trajectories for"],
        LONG,
    );
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));

    let out = Command::new(BIN)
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
    assert_eq!(
        c.config().unwrap()["forecast"],
        2,
        "the MPC lines' forecast"
    );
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
    // For Foxglove: the four cages stand side by side in `world`, a cage length and more apart.
    let frames = packline::record::frames(&c);
    let xs: Vec<f64> = (1..=4).map(|k| frames[&format!("line{k}")][0]).collect();
    assert_eq!(xs[0], 0.0, "{frames:?}");
    for k in 1..4 {
        assert!(
            xs[k] - xs[k - 1] >= 0.94,
            "cages 94 cm long overlap: {frames:?}"
        );
    }
    assert!(
        text.contains("frames in world (m): line1 at (0.000, 0.000, 0.000)"),
        "{text}"
    );
}

/// `packline console --connect`: a service's lines, fed by `packline feed`, shown as simulated
/// ones are; a mode switch from the console goes to the service, which logs it.
#[test]
fn console_attached_to_a_service_switches_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("serve.mcap");
    let stream = dir.path().join("s.csv");
    let generated = Command::new(BIN)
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
    let mut feed = Command::new(BIN)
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
    let mut t = Term::start(BIN, &["console", "--connect", &addr], 120, 40);
    let service = format!("service {addr}");
    t.wait_for(&["1 line 1 MPC", "2 line 2 MPC", &service], LONG);
    t.send(&["m"]);
    t.wait_for(&["Switch line 1 to PROD?"], SHORT);
    t.send(&["y"]);
    // The service switched the line.
    t.wait_for(&["1 line 1 PROD"], LONG);
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
    let _ = feed.kill();
    let _ = feed.wait();
    assert!(server.stop().status.success());
    let v = common::first_mode_switch(&log, 1);
    assert_eq!(v["to"], "PROD", "{v}");
    // Who switched, and from which address.
    let by = v["by"].as_str().unwrap();
    assert!(by.starts_with("console operator from 127.0.0.1:"), "{v}");
}

/// The demo console recording to `log`, once it shows that it records.
fn recording_console(log: &std::path::Path) -> Term {
    let args = [
        "console",
        "--record",
        log.to_str().unwrap(),
        "--rate",
        "20",
        "--budget-ms",
        "10",
    ];
    let t = Term::start(BIN, &args, 120, 40);
    t.wait_for(&["REC "], LONG);
    t
}

/// A recording console that gets SIGHUP (its ssh session dropped) or SIGTERM quits as `q` does:
/// the log is finished, not cut off.
#[test]
fn a_hangup_finishes_the_consoles_recording() {
    for (sig, name) in [(1, "hup"), (15, "term")] {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("console.mcap");
        let mut t = recording_console(&log);
        // A line's first decisions reach the log.
        let start = Instant::now();
        while start.elapsed() < Duration::from_millis(500) {
            std::thread::sleep(Duration::from_millis(50));
        }
        // SAFETY: a signal to the console this test started.
        unsafe {
            common::libc_kill(t.pid() as i32, sig);
        }
        assert_eq!(t.wait_exit(LONG), Some(0), "{name}");
        let c = packline_read(&log);
        assert!(c.complete, "{name}: the log is finished");
        assert!(c.messages.iter().any(|m| m.topic == "/line/1/decision"));
    }
}

/// The terminal goes away under a running console (a dropped ssh session, `tmux kill-server`):
/// the pty's other end closes. The console ends by itself (crossterm's reader spins on a hung-up
/// tty and never returns, so this once left the console running at a full core for ever), and
/// its recording is finished.
#[test]
fn a_terminal_that_goes_away_ends_the_console_with_its_recording_finished() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("console.mcap");
    let mut t = recording_console(&log);
    t.hang_up();
    let code = t.wait_exit(LONG);
    assert!(
        code.is_some(),
        "the console is still running after its terminal went away"
    );
    let c = packline_read(&log);
    assert!(c.complete, "the log is finished (exit {code:?})");
}

/// `packline replay` in a terminal: `?` shows the replay's own keys, not the live console's.
#[test]
fn replay_help_lists_the_replay_keys() {
    let log = concat!(env!("CARGO_MANIFEST_DIR"), "/sample-logs/jd-mpc.mcap");
    let mut t = Term::start(BIN, &["replay", log], 120, 40);
    t.wait_for(&["replay: decision 1/150"], LONG);
    t.send(&["?"]);
    let screen = t.wait_for(
        &["next / previous decision", "first / last decision"],
        SHORT,
    );
    assert!(!screen.contains("pause / resume"), "{screen}");
    assert!(!screen.contains("switch the line"), "{screen}");
    // Escape alone (an Escape followed at once by `.` reads as Alt-.).
    t.send(&["Escape"]);
    t.wait_without(&["next / previous decision"], SHORT);
    t.send(&["."]);
    t.wait_for(&["replay: decision 2/150"], SHORT);
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
}

/// `packline eval` in a terminal draws its progress on stderr: runs done of the total.
#[test]
fn eval_shows_its_progress_in_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let stream = dir.path().join("s.csv");
    let out = Command::new(BIN)
        .args(["gen", "--preset", "jd-like", "--n", "400", "--seed", "4"])
        .output()
        .unwrap();
    std::fs::write(&stream, out.stdout).unwrap();
    let mut t = Term::start(
        BIN,
        &[
            "eval",
            "--stream",
            stream.to_str().unwrap(),
            "--methods",
            "dbl,policy",
            "--limit",
            "6",
        ],
        120,
        40,
    );
    t.wait_for(&["12/12 windows × methods"], LONG);
    assert_eq!(t.wait_exit(LONG), Some(0));
}

/// A mouse click (the terminal's SGR escape sequence) on tab 2 selects line 2.
#[test]
fn a_click_on_a_tab_selects_its_line() {
    let mut t = Term::start(BIN, &["--rate", "20"], 120, 40);
    let screen = t.wait_for(&["2 line 2", "height map: line 1"], LONG);
    let top = screen.lines().next().unwrap_or_default().to_string();
    let col = top[..top.find("2 line 2").unwrap()].chars().count() + 3;
    // Press and release of the left button at (col, row 1), 1-based.
    t.send_bytes(format!("\x1b[<0;{};1M\x1b[<0;{};1m", col + 1, col + 1).as_bytes());
    t.wait_for(&["height map: line 2"], SHORT);
    // j picks the first candidate (its row reversed), j again the second, k back to the first.
    for (k, row) in [("j", "1"), ("j", "2"), ("k", "1")] {
        t.send(&[k]);
        t.wait_reversed(&format!("candidate row {row}"), SHORT);
    }
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
}

/// The operator's own config: `$XDG_CONFIG_HOME/packline/config.toml` sets the lines and the
/// theme (a user theme from `themes/`), and the status bar names it; a flag still wins; a
/// config that does not parse is refused with its file and line.
#[test]
fn the_config_file_sets_defaults_and_adds_themes() {
    let dir = tempfile::tempdir().unwrap();
    let conf = dir.path().join("packline");
    std::fs::create_dir_all(conf.join("themes")).unwrap();
    std::fs::write(
        conf.join("config.toml"),
        "[console]\nlines = 2\ntheme = \"plant\"\n",
    )
    .unwrap();
    let light = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/themes/light.toml"))
        .unwrap()
        .replace("name = \"light\"", "name = \"plant\"");
    std::fs::write(conf.join("themes/plant.toml"), light).unwrap();
    let env = [("XDG_CONFIG_HOME", dir.path().to_str().unwrap())];
    let mut t = Term::start_with(BIN, &["--budget-ms", "10"], 120, 40, &env);
    let screen = t.wait_for(&["theme plant", "2 line 2"], LONG);
    assert!(
        !screen.contains("3 line 3"),
        "two lines, as the config says:\n{screen}"
    );
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
    // A flag wins over the config.
    let mut t = Term::start_with(BIN, &["--lines", "3", "--theme", "mono"], 120, 40, &env);
    t.wait_for(&["theme mono", "3 line 3"], LONG);
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
    // A bad config names its file and line.
    std::fs::write(
        conf.join("config.toml"),
        "[console]\nlines = 2\ntheme = 7\n",
    )
    .unwrap();
    let out = Command::new(BIN)
        .args(["console", "--lines", "2"])
        .env("XDG_CONFIG_HOME", dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("config.toml: line 3"), "{err}");
}

/// The demo's A/B on the same parcels (its default): `too few bins` while fewer than five
/// blocks of bins are compared, then a verdict in words. A tiny budget and a fast feed.
#[test]
fn the_same_stream_ab_says_too_few_bins_then_gives_a_verdict() {
    let mut t = Term::start(
        BIN,
        &[
            "console",
            "--rate",
            "300",
            "--budget-ms",
            "2",
            "--forecast",
            "0",
        ],
        120,
        40,
    );
    t.wait_for(&["A/B on the same parcels", "too few bins: "], LONG);
    // Some verdict, whichever it is: the one-liner names the compared bins.
    let start = Instant::now();
    let verdict = loop {
        let s = t.screen();
        if let Some(l) = s.lines().find(|l| {
            l.contains("MPC ahead: ")
                || l.contains("MPC behind: ")
                || l.contains("not yet: the interval holds 0")
        }) {
            break l.to_string();
        }
        assert!(start.elapsed() < LONG * 2, "no verdict:\n{s}");
        std::thread::sleep(Duration::from_millis(200));
    };
    // Ahead or behind names its figures; `not yet` may be its words alone where the panel is
    // narrow (the verdict depends on how many trials the machine's load left the 2 ms).
    assert!(
        verdict.contains("not yet: the interval holds 0")
            || (verdict.contains(" pp [") && verdict.contains(" bins")),
        "{verdict}"
    );
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
}

/// The data age of the status bar, in seconds.
fn data_age(screen: &str) -> Option<f64> {
    let at = screen.find("data age ")? + "data age ".len();
    let rest = &screen[at..];
    rest[..rest.find('s')?].parse().ok()
}

/// The service goes away: within a few seconds the console marks its lines `STALE`, and the
/// data age counts up while it stays away.
#[test]
fn a_lost_service_makes_the_console_show_stale_data() {
    let server = common::Server::start(&["--lines", "1", "--trials", "5"]);
    let addr = server.addr.clone();
    let mut t = Term::start(BIN, &["console", "--connect", &addr], 120, 40);
    t.wait_for(&["1 line 1", "data age"], LONG);
    drop(server);
    let s = t.wait_for(&["STALE since", "lost; reconnecting"], SHORT);
    let first = data_age(&s).unwrap_or_else(|| panic!("no data age:\n{s}"));
    let start = Instant::now();
    loop {
        let s = t.screen();
        if data_age(&s).is_some_and(|a| a >= first + 1.0) && s.contains("STALE since") {
            break;
        }
        assert!(
            start.elapsed() < SHORT,
            "the data age stays at {first}:\n{s}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
}

/// A replay of a log with a shift alarm (`sample-logs/jd-shift-alarm.mcap`: the jd-like pool,
/// then boxes the model never saw, then the pool): the alarm shows on the tab and under the
/// lookahead while it is on, and is gone once it has cleared.
#[test]
fn a_replay_shows_the_shift_alarm_of_its_log() {
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sample-logs/jd-shift-alarm.mcap"
    );
    let mut t = Term::start(BIN, &["replay", log], 120, 40);
    t.wait_for(&["replay: decision 1/400 · bin 0", "1 line 1 MPC"], LONG);
    assert!(!t.screen().contains("SHIFT"), "{}", t.screen());
    // Bin by bin into the unusual stretch.
    let start = Instant::now();
    loop {
        let s = t.screen();
        if s.contains("SHIFT ALARM since decision 158") {
            assert!(s.contains("1 line 1 MPC") && s.contains(" SHIFT"), "{s}");
            break;
        }
        assert!(start.elapsed() < LONG, "no alarm:\n{s}");
        t.send(&[">"]);
        std::thread::sleep(Duration::from_millis(300));
    }
    t.send(&["End"]);
    t.wait_for(&["replay: decision 400/400"], SHORT);
    t.wait_without(&["SHIFT"], SHORT);
    t.send(&["q"]);
    assert_eq!(t.wait_exit(SHORT), Some(0));
}

/// `TERM=dumb` gets a plain message and exit 1, not a full screen of escapes; a real terminal
/// gets click-and-drag mouse reporting (1000, 1002, 1006), never any-motion tracking (1003),
/// and Ctrl-L redraws rather than moving to the next line.
#[test]
fn a_dumb_terminal_gets_a_message_and_the_mouse_never_tracks_motion() {
    let mut t = Term::start_with(BIN, &[], 120, 40, &[("TERM", "dumb")]);
    let s = t.wait_for(&["TERM=dumb"], LONG);
    assert!(!s.contains("height map"), "{s}");
    assert_eq!(t.wait_exit(SHORT), Some(1));

    let mut t = Term::start(BIN, &["--rate", "20"], 120, 40);
    t.wait_for(&["1 line 1 PROD", "height map"], LONG);
    let raw = t.raw();
    assert!(
        raw.contains("\x1b[?1000h") && raw.contains("\x1b[?1006h"),
        "{raw:?}"
    );
    assert!(!raw.contains("\x1b[?1003h"), "any-motion tracking is on");
    // Ctrl-L then `l`: line 2 (were Ctrl-L `l`, line 3), as the mode question says.
    t.send(&["C-l", "l"]);
    t.wait_for(&["height map: line 2 bin"], SHORT);
    t.send(&["m"]);
    t.wait_for(&["Switch line 2 to MPC?"], SHORT);
    t.send(&["n"]);
    t.send(&["q"]);
    assert_eq!(t.wait_exit(SHORT), Some(0));
}

/// A console whose token is a viewer's: the status bar says so, the `m` key is not offered,
/// and pressing it asks nothing (the events list says why).
#[test]
fn a_viewer_console_shows_its_role_and_cannot_switch_modes() {
    let dir = tempfile::tempdir().unwrap();
    let tokens = dir.path().join("tokens.txt");
    std::fs::write(
        &tokens,
        "operator alice 1123456789abcdef01\nviewer wall 2123456789abcdef01\n",
    )
    .unwrap();
    let mine = dir.path().join("wall.txt");
    std::fs::write(&mine, "2123456789abcdef01\n").unwrap();
    let server = common::Server::start(&["--token-file", tokens.to_str().unwrap()]);
    let mut t = Term::start(
        BIN,
        &[
            "console",
            "--connect",
            &server.addr,
            "--token-file",
            mine.to_str().unwrap(),
        ],
        120,
        40,
    );
    let s = t.wait_for(&["1 line 1 MPC", "role viewer (no mode switches)"], LONG);
    assert!(!s.contains("m mode"), "{s}");
    t.send(&["m"]);
    t.send(&["e"]);
    t.wait_for(&["may not switch modes"], SHORT);
    assert!(!t.screen().contains("Switch line 1"), "{}", t.screen());
    t.send(&["Escape", "q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
}

/// The site console over three services: `:mode dock-2/3 prod` (Tab completing the name)
/// switches that line on that service only, whose log records the switch with the role and the
/// token's name; a service that goes down is shown down, its lines STALE, the rest live.
#[test]
fn a_site_console_switches_one_line_of_one_service_and_shows_a_service_down() {
    let dir = tempfile::tempdir().unwrap();
    let tokens = dir.path().join("tokens.txt");
    std::fs::write(&tokens, "operator lead 3123456789abcdef01\n").unwrap();
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&tokens, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    let mine = dir.path().join("lead.txt");
    std::fs::write(&mine, "3123456789abcdef01\n").unwrap();
    let logs: Vec<_> = (1..=3)
        .map(|k| dir.path().join(format!("dock-{k}.mcap")))
        .collect();
    let servers: Vec<common::Server> = logs
        .iter()
        .map(|log| {
            common::Server::start(&[
                "--lines",
                "3",
                "--token-file",
                tokens.to_str().unwrap(),
                "--record",
                log.to_str().unwrap(),
            ])
        })
        .collect();
    let connects: Vec<String> = servers
        .iter()
        .enumerate()
        .map(|(k, s)| format!("dock-{}={}", k + 1, s.addr))
        .collect();
    let mut args = vec!["console", "--token-file", mine.to_str().unwrap()];
    for c in &connects {
        args.extend(["--connect", c.as_str()]);
    }
    let mut t = Term::start(BIN, &args, 120, 40);
    t.wait_for(
        &["site: 3 services (3 up), 9 lines", "dock-2/3", "dock-3/1"],
        LONG,
    );
    t.send(&[":mode dock-2/", "Tab"]);
    t.wait_for(&[":mode dock-2/"], SHORT);
    t.send(&["3 prod", "Enter"]);
    // `:mode` asks as `m` does.
    t.wait_for(&["dock-2/3: switch to PROD? y/n"], SHORT);
    t.send(&["y"]);
    let s = t.wait_for(&["dock-2/3       PROD"], LONG);
    for other in [
        "dock-1/3       MPC",
        "dock-2/2       MPC",
        "dock-3/3       MPC",
    ] {
        assert!(s.contains(other), "{other}:\n{s}");
    }
    // dock-3 goes down: its rows say so, the others stay up.
    let mut servers = servers;
    let third = servers.pop().unwrap();
    assert!(third.stop().status.success());
    let s = t.wait_for(&["site: 3 services (2 up)", "STALE"], LONG);
    let rows: Vec<&str> = s.lines().filter(|l| l.contains("dock-")).collect();
    for r in &rows {
        assert_eq!(r.contains("dock-3/"), r.contains("down"), "{r}");
    }
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
    for s in servers {
        assert!(s.stop().status.success());
    }
    let v = common::first_mode_switch(&logs[1], 3);
    assert_eq!(v["to"], "PROD", "{v}");
    let by = v["by"].as_str().unwrap();
    assert!(
        by.contains("role operator") && by.contains("token lead"),
        "{v}"
    );
    let c = packline::record::read_log(&logs[0]).unwrap();
    assert!(
        !c.messages.iter().any(|m| m.topic.ends_with("/mode")),
        "dock-1 not switched"
    );
}

/// A service that is down when the site console starts is one row, `NAME/*`; when it comes up,
/// its lines take that row's place and take `:mode`.
#[test]
fn a_service_down_at_the_start_joins_the_site_console_when_it_comes_up() {
    let up = common::Server::start(&["--lines", "2"]);
    // A free port, for a service that is not there yet.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let late_addr = format!("127.0.0.1:{port}");
    let (a, b) = (format!("dock-1={}", up.addr), format!("dock-2={late_addr}"));
    let mut t = Term::start(BIN, &["console", "--connect", &a, "--connect", &b], 120, 40);
    t.wait_for(
        &["site: 2 services (1 up), 3 lines", "dock-2/*", "down"],
        LONG,
    );
    let late = common::Server::start_at(&late_addr, &["--lines", "2"]);
    t.wait_for(&["site: 2 services (2 up), 4 lines", "dock-2/2"], LONG);
    t.send(&[":mode dock-2/2 prod", "Enter"]);
    t.wait_for(&["switch to PROD? y/n"], SHORT);
    t.send(&["y"]);
    let s = t.wait_for(&["dock-2/2       PROD"], LONG);
    assert!(
        s.contains("dock-2/1       MPC") && !s.contains("dock-2/*"),
        "{s}"
    );
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
    assert!(late.stop().status.success());
    assert!(up.stop().status.success());
}

/// A site console whose services are all down opens on their `NAME/*` rows, retrying each, and
/// `q` quits it as usual (it does not exit 1 at the start).
#[test]
fn a_site_console_with_every_service_down_shows_their_rows() {
    let free = || {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    };
    let (a, b) = (
        format!("dock-1=127.0.0.1:{}", free()),
        format!("dock-2=127.0.0.1:{}", free()),
    );
    let mut t = Term::start(
        env!("CARGO_BIN_EXE_packline"),
        &["console", "--connect", &a, "--connect", &b],
        120,
        40,
    );
    t.wait_for(
        &[
            "site: 2 services (0 up), 2 lines",
            "dock-1/*",
            "dock-2/*",
            "down",
        ],
        LONG,
    );
    t.send(&["q"]);
    assert_eq!(t.wait_exit(LONG), Some(0));
}
