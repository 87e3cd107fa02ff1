//! What the integration tests share: the binary (`packline ARGS`), `packline serve` on a free
//! port, the tests' Python, and a real pseudo-terminal for the console.
#![allow(dead_code)]

pub mod term;

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Output, Stdio};

/// The packline binary under test.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_packline")
}

/// Runs `packline ARGS` to its end.
pub fn packline(args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .output()
        .expect("packline runs")
}

/// `packline gen --preset jd-like --n N --seed SEED`: the stream's CSV.
pub fn jd_like(n: usize, seed: u64) -> Vec<u8> {
    let out = packline(&[
        "gen",
        "--preset",
        "jd-like",
        "--n",
        &n.to_string(),
        "--seed",
        &seed.to_string(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// The first mode switch of `line` in the log at `log` (its `packline.ModeChange` as JSON).
pub fn first_mode_switch(log: &std::path::Path, line: u32) -> serde_json::Value {
    let c = packline::record::read_log(log).expect("the log reads");
    let topic = format!("/line/{line}/mode");
    let m = c
        .messages
        .iter()
        .find(|m| m.topic == topic)
        .expect("the switch is logged");
    serde_json::from_slice(&m.data).expect("a switch is JSON")
}

unsafe extern "C" {
    #[link_name = "kill"]
    pub fn libc_kill(pid: i32, sig: i32) -> i32;
}

/// A running `packline serve` on a free loopback port; killed on drop.
pub struct Server {
    pub child: Child,
    pub addr: String,
}

impl Server {
    /// Starts `packline serve --listen 127.0.0.1:0 ARGS` and reads where it listens.
    pub fn start(args: &[&str]) -> Server {
        Server::start_at("127.0.0.1:0", args)
    }

    /// Starts `packline serve --listen LISTEN ARGS` and reads where it listens.
    pub fn start_at(listen: &str, args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_packline"))
            .arg("serve")
            .args(["--listen", listen])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("packline serve starts");
        let mut first = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut first)
            .unwrap();
        let addr = first
            .split("listening on ")
            .nth(1)
            .and_then(|s| s.split(": ").next())
            .map(str::to_string);
        let Some(addr) = addr else {
            let out = child.wait_with_output().unwrap();
            panic!(
                "serve did not say where it listens ({:?}); its stderr: {}",
                first,
                String::from_utf8_lossy(&out.stderr)
            );
        };
        Server { child, addr }
    }

    /// SIGTERM: the service finishes its log and exits 0.
    pub fn stop(mut self) -> Output {
        // SAFETY: a signal to our own child.
        unsafe {
            libc_kill(self.child.id() as i32, 15);
        }
        let child = std::mem::replace(&mut self.child, Command::new("true").spawn().unwrap());
        child.wait_with_output().unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A hand-driven connection: one request, one reply.
pub struct Conn {
    pub r: BufReader<std::net::TcpStream>,
    pub w: std::net::TcpStream,
}

impl Conn {
    pub fn open(addr: &str) -> Conn {
        let w = std::net::TcpStream::connect(addr).unwrap();
        w.set_read_timeout(Some(std::time::Duration::from_secs(20)))
            .unwrap();
        Conn {
            r: BufReader::new(w.try_clone().unwrap()),
            w,
        }
    }
    pub fn raw(&mut self, line: &str) -> serde_json::Value {
        self.w.write_all(line.as_bytes()).unwrap();
        self.w.write_all(b"\n").unwrap();
        let mut s = String::new();
        self.r.read_line(&mut s).unwrap();
        serde_json::from_str(&s).unwrap_or_else(|e| panic!("{e}: {s}"))
    }
    pub fn call(&mut self, v: serde_json::Value) -> serde_json::Value {
        self.raw(&v.to_string())
    }
}

#[track_caller]
pub fn refused(v: &serde_json::Value, code: &str, field: Option<&str>) {
    assert_eq!(v["type"], "error", "{v}");
    assert_eq!(v["code"], code, "{v}");
    assert_eq!(v["field"].as_str(), field, "{v}");
    assert!(!v["message"].as_str().unwrap().is_empty(), "{v}");
}

/// A Python 3 with the pinned independent readers of `tests/requirements.txt` (the `mcap`
/// package, `jsonschema`): a virtual environment under the target directory, built on first use
/// (under a lock, so test binaries running at once build it once) and reused while the
/// requirements file is unchanged. Needs only `python3` on the PATH (and PyPI, the first time).
pub fn python() -> std::path::PathBuf {
    use std::path::Path;
    let reqs_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/requirements.txt");
    let reqs = std::fs::read_to_string(&reqs_path).expect("tests/requirements.txt");
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    std::fs::create_dir_all(tmp).expect("the target's tmp dir");
    let venv = tmp.join("py-venv");
    let stamp = venv.join("packline-requirements.txt");
    let python = venv.join("bin/python3");
    let lock = std::fs::File::create(tmp.join("py-venv.lock")).expect("the venv lock file");
    lock.lock().expect("locking the venv");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(reqs.as_str()) && python.exists() {
        return python;
    }
    let _ = std::fs::remove_dir_all(&venv);
    let run = |cmd: &mut Command, what: &str| {
        let out = cmd.output().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(
            out.status.success(),
            "{what} failed:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    };
    run(
        Command::new("python3").args(["-m", "venv"]).arg(&venv),
        "python3 -m venv (the tests' Python readers live in a venv under target/)",
    );
    run(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "-r",
            ])
            .arg(&reqs_path),
        "pip install -r tests/requirements.txt",
    );
    std::fs::write(&stamp, &reqs).expect("the venv's stamp");
    python
}
