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

#[test]
fn completions_and_the_man_page_name_every_command() {
    for shell in ["bash", "zsh", "fish"] {
        let (ok, text) = packline(&["completions", shell]);
        assert!(ok, "{shell}");
        for cmd in ["eval", "train", "replay", "serve", "inspect"] {
            assert!(text.contains(cmd), "{shell} completions lack {cmd}");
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
    for cmd in ["eval", "completions", "replay"] {
        assert!(man.contains(cmd), "the man page lacks {cmd}");
    }
    // A shell that does not exist is a usage error (exit 2), named.
    let out = Command::new(env!("CARGO_BIN_EXE_packline"))
        .args(["completions", "cmd.exe"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cmd.exe"));
}
