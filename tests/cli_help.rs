//! The command line's own documentation: shell completions and the man page come from the
//! same definition as the parser, so they name every command and planner.

use std::process::Command;

fn packline(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(args)
        .output()
        .expect("packline runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

/// The commands `packline --help` lists (but `help`).
fn commands() -> Vec<String> {
    let (ok, help) = packline(&["--help"]);
    assert!(ok);
    let list = help
        .split("Commands:")
        .nth(1)
        .and_then(|s| s.split("\n\n").next())
        .expect("--help lists the commands");
    let cmds: Vec<String> = list
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect();
    assert!(cmds.len() >= 13, "{cmds:?}");
    cmds
}

#[test]
fn completions_and_the_man_page_name_every_command() {
    let cmds = commands();
    for shell in ["bash", "zsh", "fish"] {
        let (ok, text) = packline(&["completions", shell]);
        assert!(ok, "{shell}");
        for cmd in &cmds {
            assert!(
                text.contains(cmd.as_str()),
                "{shell} completions lack {cmd}"
            );
        }
        // The planner names are a value enum, so the shells complete them.
        assert!(text.contains("mpc-no-sapuct"), "{shell}: no planner names");
    }
    let (ok, man) = packline(&["man"]);
    assert!(ok);
    assert!(
        man.starts_with(".ie") || man.contains(".TH packline"),
        "{}",
        &man[..200.min(man.len())]
    );
    for cmd in &cmds {
        // roff writes a hyphen as `\-`.
        let roffed = cmd.replace('-', "\\-");
        assert!(man.contains(&roffed), "the man page lacks {cmd}");
    }
    // Nothing is escaped twice (`\\\-\\\-token-file` read literally by man).
    assert!(!man.contains("\\\\\\-"), "a doubly escaped hyphen");
    for section in [
        ".SH KEYS",
        ".SH FILES",
        ".SH ENVIRONMENT",
        ".SH EXIT STATUS",
    ] {
        assert!(man.contains(section), "the man page lacks {section}");
    }
    assert!(
        man.contains(":mode NAME prod|mpc"),
        "the site overview's keys"
    );
    // With --dir, every page the main one names is there.
    let dir = tempfile::tempdir().unwrap();
    let (ok, _) = packline(&["man", "--dir", dir.path().to_str().unwrap()]);
    assert!(ok);
    let main = std::fs::read_to_string(dir.path().join("packline.1")).unwrap();
    assert_eq!(main, man, "the same main page either way");
    let mut named = 0;
    for part in main.split("packline\\-").skip(1) {
        let Some((page, _)) = part.split_once("(1)") else {
            continue;
        };
        let file = format!("packline-{}.1", page.replace("\\-", "-"));
        assert!(
            dir.path().join(&file).exists(),
            "{file} is named and missing"
        );
        named += 1;
    }
    assert!(named >= cmds.len(), "{named} pages named");
    assert!(dir.path().join("packline-site-status.1").exists());
    // Every page says how it exits; the console's and replay's pages carry their screens' keys.
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let text = std::fs::read_to_string(e.unwrap().path()).unwrap();
        assert!(text.contains(".SH EXIT STATUS"));
    }
    let page = |n: &str| std::fs::read_to_string(dir.path().join(n)).unwrap();
    let console = page("packline-console.1");
    assert!(console.contains(".SH KEYS (the site overview") && console.contains(".SH ENVIRONMENT"));
    assert!(!console.contains("KEYS (packline replay)"));
    assert!(page("packline-replay.1").contains(".SH KEYS (packline replay)"));
    assert!(!page("packline-eval.1").contains(".SH KEYS"));
    // A shell that does not exist is a usage error (exit 2), named.
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["completions", "cmd.exe"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cmd.exe"));
}

/// Planner, theme and colour names are checked while the flags are parsed: a wrong one is a usage
/// error (exit 2) that names the flag and lists the names.
#[test]
fn names_are_checked_at_the_door() {
    for args in [
        &["run", "--stream", "x.csv", "--planner", "foo"][..],
        &["serve", "--planner", "foo"],
        &["console", "--planner", "foo"],
        &["eval", "--stream", "x.csv", "--methods", "policy,bogus"],
        &[
            "eval",
            "--stream",
            "x.csv",
            "--methods",
            "policy",
            "--against",
            "bogus",
        ],
        &["console", "--color", "purple"],
        &["console", "--theme", "neon"],
        &["replay", "x.mcap", "--theme", "neon"],
        &["run", "--stream", "x.csv", "--plan-end", "psychic"],
        &["run", "--stream", "x.csv", "--setting", "moon"],
        &["run", "--stream", "x.csv", "--stability", "glue"],
        &["run", "--stream", "x.csv", "--orientations", "5"],
        &["gen", "--preset", "foo"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_packline"))
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        let flag = args[args.len() - 2];
        assert!(
            err.contains(flag) && err.contains("possible values"),
            "{args:?}: {err}"
        );
    }
    let (_, help) = packline(&["eval", "--help"]);
    assert!(
        help.contains("mpc-no-sapuct") && help.contains("BPP-k"),
        "--methods lists the planners"
    );
}

/// The user's themes are names `--theme` takes too: listed when the command line is parsed.
#[test]
fn the_users_themes_are_listed_at_the_door() {
    let home = tempfile::tempdir().unwrap();
    let themes = home.path().join("packline/themes");
    std::fs::create_dir_all(&themes).unwrap();
    let dark =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/themes/dark.toml")).unwrap();
    std::fs::write(themes.join("plant.toml"), dark).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["console", "--theme", "neon"])
        .env("XDG_CONFIG_HOME", home.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("plant") && err.contains("high-contrast"),
        "{err}"
    );
}

/// The plan-end flags' help gives their defaults as text (a flag not given is a model set's,
/// else the default's, so clap cannot show one): each must be the library's default.
#[test]
fn the_plan_end_flags_help_gives_the_librarys_defaults() {
    let d = packline::planner::PlanEndOptions::default();
    let name = serde_json::to_value(d.plan_end).unwrap();
    // What the compiled-in set carries is said beside the field (the same file the build
    // compiles in).
    let set: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/default-set.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let compiled = |field: &str, at: &serde_json::Value| match at.get(field) {
        Some(v) => format!(
            " (without --model, models/default-set.json's: {})",
            v.to_string().trim_matches('"')
        ),
        None => String::new(),
    };
    let end = set.get("plan_end").cloned().unwrap_or_default();
    let wanted = [
        ("plan_end", name.as_str().unwrap().to_string()),
        ("forecast", d.forecast.to_string()),
        ("mix_samples", d.mix_samples.to_string()),
        ("end_moves", d.end_moves.to_string()),
    ]
    .map(|(field, default)| (field, compiled(field, &end), default));
    let trials = packline::planner::SearchOptions::default().default_trials;
    let trials_says = format!(
        "[default: a model set's `trials`{}, else {trials}]",
        compiled("trials", &set)
    );
    for cmd in ["eval", "run", "serve", "console"] {
        let (ok, help) = packline(&[cmd, "--help"]);
        assert!(ok, "{cmd}");
        // clap wraps long help to the terminal's width; join it back to one line.
        let flat = help.split_whitespace().collect::<Vec<_>>().join(" ");
        for (field, compiled, default) in &wanted {
            let says = format!("[default: a model set's `{field}`{compiled}, else {default}]");
            assert!(flat.contains(&says), "{cmd} --help lacks {says}");
        }
        if cmd != "console" {
            assert!(
                flat.contains(&trials_says),
                "{cmd} --help lacks {trials_says}"
            );
        }
    }
}

/// A full stdout (`> /dev/full`) is an error that says so, exit 1, not a panic (exit 101).
#[test]
fn a_full_stdout_is_a_named_error_not_a_panic() {
    use std::process::Stdio;
    if !std::path::Path::new("/dev/full").exists() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("packline-full-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("s.csv");
    let log = dir.join("s.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["gen", "--preset", "jd-like", "--n", "40", "--seed", "1"])
        .output()
        .unwrap();
    std::fs::write(&csv, &out.stdout).unwrap();
    let (ok, _) = packline(&[
        "run",
        "--stream",
        csv.to_str().unwrap(),
        "--planner",
        "dbl",
        "--record",
        log.to_str().unwrap(),
    ]);
    assert!(ok);
    let (c, l) = (csv.to_str().unwrap(), log.to_str().unwrap());
    for args in [
        vec!["check", "--stream", c],
        vec!["inspect", l],
        vec!["inspect", "--json", l],
        vec!["completions", "bash"],
        vec!["gen", "--preset", "jd-like", "--n", "40"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_packline"))
            .args(&args)
            .stdout(Stdio::from(std::fs::File::create("/dev/full").unwrap()))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("stdout") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_text_has_no_rustdoc_links() {
    for cmd in commands() {
        let (ok, text) = packline(&[cmd.as_str(), "--help"]);
        assert!(ok, "{cmd}");
        assert!(!text.contains("[`"), "{cmd} --help shows a rustdoc link");
    }
}

/// Each bad value of an address is a usage error (exit 2) that names it.
#[test]
fn bad_addresses_and_service_names_exit_2() {
    for (args, says) in [
        (&["serve", "--listen", "127.0.0.1:nope"][..], "not a number"),
        (
            &["serve", "--listen", "127.0.0.1:99999"][..],
            "not a number",
        ),
        (&["serve", "--foxglove", "0.0.0.0:8765"][..], "ssh -L"),
        (&["console", "--planner", "mcp"][..], "did you mean `mpc`?"),
        (
            &["console", "--foxglove", "127.0.0.1:x"][..],
            "not a number",
        ),
        (
            &["console", "--connect", "a=127.0.0.1:99999"][..],
            "port from 1 to 65535",
        ),
        (
            &["console", "--connect", "a/b=127.0.0.1:7878"][..],
            "may not hold `/`",
        ),
        (
            &["console", "--connect", "a b=127.0.0.1:7878"][..],
            "may not hold",
        ),
        (
            &[
                "console",
                "--connect",
                "a=127.0.0.1:1",
                "--connect",
                "a=127.0.0.1:2",
            ][..],
            "two services are named `a`",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_packline"))
            .args(args)
            .env("XDG_CONFIG_HOME", "/nonexistent")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}
