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
        assert!(man.contains(cmd.as_str()), "the man page lacks {cmd}");
    }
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
    // A shell that does not exist is a usage error (exit 2), named.
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["completions", "cmd.exe"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cmd.exe"));
}

/// Planner and colour names are checked while the flags are parsed: a wrong one is a usage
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
        &["run", "--stream", "x.csv", "--plan-end", "psychic"],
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
