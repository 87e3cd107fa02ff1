//! Who may do what on a service: the tokens of `--token-file`, each with a role and a name.
//!
//! The file holds one token per line, `ROLE NAME TOKEN` (`#` starts a comment):
//!
//! ```text
//! # role      name      token
//! controller  plc-dock3 9f2c4e1a7b3d5f60a1b2c3d4
//! operator    alice     0d1e2f3a4b5c6d7e8f901234
//! viewer      wallboard 5a6b7c8d9e0f1a2b3c4d5e6f
//! ```
//!
//! - `viewer`: `watch`, `status`;
//! - `operator`: also `mode` (switch a line between PROD and MPC);
//! - `controller`: also `scan`, `plan`, `placed`, `bin_closed` (a line controller; it may switch
//!   modes too, as `feed --switch` and a controller's own logic do).
//!
//! A file of one bare token (the first line, one word) is the old form: that token may do
//! everything, with the name `token`. A request beyond the token's role is refused with
//! `forbidden`; every mode switch is logged with the role and the token's name (never the token)
//! beside the peer's address.

use super::protocol::Request;

/// Characters a token needs at least.
pub const MIN_TOKEN: usize = 16;

/// What a token may do: each role may what the ones before it may, and more.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    Viewer,
    Operator,
    Controller,
    /// A single-token file's token: everything.
    All,
}

impl Role {
    pub fn label(self) -> &'static str {
        match self {
            Role::Viewer => "viewer",
            Role::Operator => "operator",
            Role::Controller => "controller",
            Role::All => "all",
        }
    }

    /// Whether the role may switch a line's mode.
    pub fn may_switch(self) -> bool {
        self >= Role::Operator
    }

    /// Whether the role may make `request`.
    pub fn permits(self, request: &Request) -> bool {
        self >= Role::needed(request)
    }

    /// The least role that may make `request`.
    pub fn needed(request: &Request) -> Role {
        match request {
            Request::Hello { .. } | Request::Watch | Request::Status => Role::Viewer,
            Request::Mode { .. } => Role::Operator,
            Request::Scan { .. }
            | Request::Plan { .. }
            | Request::Placed { .. }
            | Request::BinClosed { .. } => Role::Controller,
        }
    }
}

impl std::str::FromStr for Role {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "viewer" => Ok(Role::Viewer),
            "operator" => Ok(Role::Operator),
            "controller" => Ok(Role::Controller),
            _ => Err(format!(
                "unknown role `{s}`; expected viewer, operator or controller"
            )),
        }
    }
}

/// One token of the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grant {
    pub role: Role,
    pub name: String,
    token: String,
}

/// The tokens a service accepts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Tokens(Vec<Grant>);

impl Tokens {
    /// One token that may do everything (a single-token file, or `Limits` built in code).
    pub fn single(token: &str) -> Tokens {
        Tokens(vec![Grant {
            role: Role::All,
            name: "token".into(),
            token: token.to_string(),
        }])
    }

    /// The tokens of `text`, the contents of `file` (named, with the line, in errors).
    pub fn parse(text: &str, file: &str) -> Result<Tokens, String> {
        let rows: Vec<(usize, Vec<&str>)> = text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                (
                    i + 1,
                    l.split('#')
                        .next()
                        .unwrap_or("")
                        .split_whitespace()
                        .collect(),
                )
            })
            .filter(|(_, w): &(usize, Vec<&str>)| !w.is_empty())
            .collect();
        let short = |n: usize, t: &str| {
            format!(
                "{file}: line {n}: the token is {} characters; use at least {MIN_TOKEN} (e.g. `openssl rand -hex 16`)",
                t.chars().count()
            )
        };
        match rows.as_slice() {
            [] => Err(format!("{file}: no token in the file")),
            [(n, w)] if w.len() == 1 => {
                if w[0].chars().count() < MIN_TOKEN {
                    return Err(short(*n, w[0]));
                }
                Ok(Tokens::single(w[0]))
            }
            _ => {
                let mut out: Vec<Grant> = Vec::new();
                for (n, w) in &rows {
                    let [role, name, token] = w.as_slice() else {
                        return Err(format!(
                            "{file}: line {n}: expected `ROLE NAME TOKEN` (role viewer, operator or controller), found {} fields",
                            w.len()
                        ));
                    };
                    let role: Role = role.parse().map_err(|e| format!("{file}: line {n}: {e}"))?;
                    if token.chars().count() < MIN_TOKEN {
                        return Err(short(*n, token));
                    }
                    if out.iter().any(|g| g.token == *token) {
                        return Err(format!(
                            "{file}: line {n}: this token is already on an earlier line"
                        ));
                    }
                    if out.iter().any(|g| g.name == *name) {
                        return Err(format!(
                            "{file}: line {n}: the name `{name}` is already on an earlier line"
                        ));
                    }
                    out.push(Grant {
                        role,
                        name: name.to_string(),
                        token: token.to_string(),
                    });
                }
                Ok(Tokens(out))
            }
        }
    }

    /// The grant of `token`, if it is one of these (compared in full, not by prefix). Every
    /// grant is compared, each in time that depends on the lengths alone ([`same_bytes`]), so
    /// how long a refusal takes says nothing of how much of a token was right.
    pub fn find(&self, token: &str) -> Option<&Grant> {
        let mut found = None;
        for g in &self.0 {
            if same_bytes(g.token.as_bytes(), token.as_bytes()) && found.is_none() {
                found = Some(g);
            }
        }
        found
    }
}

/// Whether `a` and `b` are equal, in time that depends on their lengths only (no early exit at
/// the first differing byte).
pub fn same_bytes(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let diff = a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

/// What a token file's permissions allow others (Unix mode bits): `Err` where anyone may write
/// it (they could give themselves a token), a warning where others may read it (as ssh says of
/// a private key).
pub fn file_mode_check(file: &str, mode: u32) -> Result<Option<String>, String> {
    if mode & 0o002 != 0 {
        return Err(format!(
            "{file}: the token file can be written by anyone (mode {:04o}); chmod 600 {file}",
            mode & 0o7777
        ));
    }
    Ok((mode & 0o077 != 0).then(|| {
        format!(
            "warning: {file}: the token file can be read by others (mode {:04o}), and its tokens with it; chmod 600 {file}",
            mode & 0o7777
        )
    }))
}

/// The rule of who may reach a service: an address beyond loopback must have tokens (every
/// connection then says `hello` with one first). `Err` says why, naming `listen`.
pub fn require_tokens_beyond_loopback(listen: &str, tokens: Option<&Tokens>) -> Result<(), String> {
    use std::net::ToSocketAddrs;
    let addrs: Vec<std::net::SocketAddr> = listen
        .to_socket_addrs()
        .map(Iterator::collect)
        .unwrap_or_default();
    let loopback = !addrs.is_empty() && addrs.iter().all(|x| x.ip().is_loopback());
    if !loopback && tokens.is_none() {
        return Err(format!(
            "--listen {listen} is reachable beyond this machine: give --token-file F, so that every connection must send `hello` with its token first (see docs/reference/protocol.md)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_whole_and_a_file_others_may_write_is_refused() {
        assert!(same_bytes(b"abcdefgh", b"abcdefgh"));
        assert!(!same_bytes(b"abcdefgh", b"abcdefgx"));
        assert!(!same_bytes(b"abcdefgh", b"abcdefg"));
        let t = Tokens::single("0123456789abcdef");
        assert!(t.find("0123456789abcdef").is_some());
        assert!(t.find("0123456789abcde").is_none());
        assert!(file_mode_check("t", 0o100600).unwrap().is_none());
        assert!(
            file_mode_check("t", 0o100644)
                .unwrap()
                .unwrap()
                .contains("chmod 600 t")
        );
        let e = file_mode_check("t", 0o100666).unwrap_err();
        assert!(e.contains("written by anyone") && e.contains("0666"), "{e}");
    }

    #[test]
    fn beyond_loopback_tokens_are_required() {
        let t = Tokens::parse("a123456789abcdef01\n", "t").unwrap();
        assert!(require_tokens_beyond_loopback("127.0.0.1:0", None).is_ok());
        assert!(require_tokens_beyond_loopback("0.0.0.0:0", Some(&t)).is_ok());
        let e = require_tokens_beyond_loopback("0.0.0.0:0", None).unwrap_err();
        assert!(
            e.contains("--listen 0.0.0.0:0") && e.contains("--token-file"),
            "{e}"
        );
    }
    use crate::line::Mode;

    #[test]
    fn a_roles_file_parses_and_each_role_may_what_it_says() {
        let t = Tokens::parse(
            "# role name token\ncontroller plc 0123456789abcdef01\noperator alice 1123456789abcdef01 # the shift lead\n\nviewer wall 2123456789abcdef01\n",
            "tokens.txt",
        )
        .unwrap();
        let g = t.find("1123456789abcdef01").unwrap();
        assert_eq!((g.role, g.name.as_str()), (Role::Operator, "alice"));
        assert!(t.find("1123456789abcdef0").is_none(), "no prefix match");
        let mode = Request::Mode {
            mode: Mode::Mpc,
            by: "x".into(),
        };
        let plan = Request::Plan { deadline_ms: None };
        assert!(!Role::Viewer.permits(&mode) && Role::Viewer.permits(&Request::Status));
        assert!(Role::Operator.permits(&mode) && !Role::Operator.permits(&plan));
        assert!(Role::Controller.permits(&plan) && Role::Controller.permits(&mode));
        assert!(Role::All.permits(&plan));
        assert_eq!(Role::needed(&mode), Role::Operator);
    }

    #[test]
    fn a_single_token_file_still_works_and_bad_files_name_the_line() {
        let t = Tokens::parse("0123456789abcdef01\n", "t").unwrap();
        assert_eq!(t.find("0123456789abcdef01").unwrap().role, Role::All);
        let e = Tokens::parse("viewer wall short\n", "t.txt").unwrap_err();
        assert!(
            e.starts_with("t.txt: line 1: the token is 5 characters"),
            "{e}"
        );
        let e = Tokens::parse(
            "viewer a 0123456789abcdef01\nboss b 1123456789abcdef01\n",
            "t",
        )
        .unwrap_err();
        assert!(e.contains("line 2: unknown role `boss`"), "{e}");
        let e = Tokens::parse("viewer a 0123456789abcdef01\nviewer b\n", "t").unwrap_err();
        assert!(e.contains("line 2: expected `ROLE NAME TOKEN`"), "{e}");
        let e = Tokens::parse(
            "viewer a 0123456789abcdef01\noperator b 0123456789abcdef01\n",
            "t",
        )
        .unwrap_err();
        assert!(e.contains("already on an earlier line"), "{e}");
        assert!(Tokens::parse("# nothing\n", "t").is_err());
    }
}
