//! A real pseudo-terminal for end-to-end tests of the console, without tmux: the program runs on
//! the slave side of a pty of a given size; everything it writes goes through a terminal
//! emulator (`vt100`), so a test reads the screen as an operator would see it, and keys are the
//! bytes a terminal sends for them.

use std::io::{Read, Write};
use std::os::fd::FromRawFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use portable_pty::{Child, CommandBuilder, PtySize, native_pty_system};

/// A program running in a pty, with the emulated screen it draws.
pub struct Term {
    child: Box<dyn Child + Send + Sync>,
    writer: Option<Box<dyn Write + Send>>,
    screen: Arc<Mutex<vt100::Parser>>,
    /// The first bytes the program wrote (up to [`RAW_KEPT`]), for checks on its escapes.
    raw: Arc<Mutex<Vec<u8>>>,
    /// Keeps the pty open until the test is done with it (or hangs it up).
    master: Option<Box<dyn portable_pty::MasterPty + Send>>,
    /// The screen reader: told to stop, it closes its copy of the pty's master side.
    reading: Arc<AtomicBool>,
    reader: Option<std::thread::JoinHandle<()>>,
}

/// Bytes of the program's output kept raw.
const RAW_KEPT: usize = 1 << 16;

/// The bytes a terminal sends for a key, by the name tmux uses for it (or the text itself).
pub fn key(name: &str) -> Vec<u8> {
    match name {
        "Escape" => b"\x1b".to_vec(),
        "Enter" => b"\r".to_vec(),
        "Tab" => b"\t".to_vec(),
        "BTab" => b"\x1b[Z".to_vec(),
        "Up" => b"\x1b[A".to_vec(),
        "Down" => b"\x1b[B".to_vec(),
        "Right" => b"\x1b[C".to_vec(),
        "Left" => b"\x1b[D".to_vec(),
        "Home" => b"\x1b[H".to_vec(),
        "End" => b"\x1b[F".to_vec(),
        "PageUp" => b"\x1b[5~".to_vec(),
        "PageDown" => b"\x1b[6~".to_vec(),
        "C-c" => b"\x03".to_vec(),
        "C-l" => b"\x0c".to_vec(),
        text => text.as_bytes().to_vec(),
    }
}

impl Term {
    /// Starts `program args` in a `cols × rows` terminal (TERM=xterm-256color).
    pub fn start(program: &str, args: &[&str], cols: u16, rows: u16) -> Term {
        Self::start_with(program, args, cols, rows, &[])
    }

    /// As [`Term::start`], with extra environment variables.
    pub fn start_with(
        program: &str,
        args: &[&str],
        cols: u16,
        rows: u16,
        env: &[(&str, &str)],
    ) -> Term {
        let pair = native_pty_system()
            .openpty(PtySize {
                rows,
                cols,
                pixel_width: 0,
                pixel_height: 0,
            })
            .expect("a pty opens");
        let mut cmd = CommandBuilder::new(program);
        cmd.args(args);
        cmd.env("TERM", "xterm-256color");
        cmd.cwd(env!("CARGO_MANIFEST_DIR"));
        for (k, v) in env {
            cmd.env(k, v);
        }
        let child = pair
            .slave
            .spawn_command(cmd)
            .expect("the program starts in the pty");
        // Only the child holds the slave now: its exit closes the pty.
        drop(pair.slave);
        // The screen is read from a copy of the master's descriptor, polled so that the
        // reader can be stopped: `hang_up` must close every copy of the master.
        let fd = pair
            .master
            .as_raw_fd()
            .expect("a unix pty has a descriptor");
        // SAFETY: `dup` of a descriptor this process holds; the File owns the copy.
        let mut reader = unsafe { std::fs::File::from_raw_fd(libc_dup(fd)) };
        let writer = pair.master.take_writer().expect("the pty writes");
        let screen = Arc::new(Mutex::new(vt100::Parser::new(rows, cols, 0)));
        let sink = screen.clone();
        let raw = Arc::new(Mutex::new(Vec::new()));
        let raw_sink = raw.clone();
        let reading = Arc::new(AtomicBool::new(true));
        let go_on = reading.clone();
        let reader_fd = std::os::fd::AsRawFd::as_raw_fd(&reader);
        let handle = std::thread::spawn(move || {
            let mut buf = [0u8; 1 << 16];
            while go_on.load(Ordering::SeqCst) {
                if !readable(reader_fd, 100) {
                    continue;
                }
                match reader.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => {
                        let mut r = raw_sink.lock().expect("the raw lock");
                        let room = RAW_KEPT.saturating_sub(r.len());
                        r.extend_from_slice(&buf[..n.min(room)]);
                        drop(r);
                        sink.lock().expect("the screen lock").process(&buf[..n]);
                    }
                }
            }
        });
        Term {
            child,
            writer: Some(writer),
            screen,
            raw,
            master: Some(pair.master),
            reading,
            reader: Some(handle),
        }
    }

    /// Closes the terminal's other end, as a dropped ssh session or `tmux kill-server` does:
    /// the program's tty hangs up.
    pub fn hang_up(&mut self) {
        self.reading.store(false, Ordering::SeqCst);
        if let Some(h) = self.reader.take() {
            let _ = h.join();
        }
        self.writer = None;
        self.master = None;
    }

    /// The screen's text now, one line per row.
    pub fn screen(&self) -> String {
        self.screen
            .lock()
            .expect("the screen lock")
            .screen()
            .contents()
    }

    /// The text drawn in reverse video, one line per row that has any (a selection).
    /// The first bytes the program wrote, escapes and all (lossy UTF-8).
    pub fn raw(&self) -> String {
        String::from_utf8_lossy(&self.raw.lock().expect("the raw lock")).into_owned()
    }

    pub fn reversed(&self) -> String {
        let parser = self.screen.lock().expect("the screen lock");
        let screen = parser.screen();
        let (rows, cols) = screen.size();
        let mut out = Vec::new();
        for r in 0..rows {
            let line: String = (0..cols)
                .filter_map(|c| screen.cell(r, c))
                .filter(|cell| cell.inverse())
                .map(|cell| cell.contents())
                .collect();
            if !line.trim().is_empty() {
                out.push(line);
            }
        }
        out.join("\n")
    }

    /// Waits until the reversed text ([`Term::reversed`]) contains `needle`. A reversed
    /// candidate row (`▶1 13@(0,18)o1 …` or ` 2 …`) reads as `candidate row N`.
    pub fn wait_reversed(&self, needle: &str, timeout: Duration) -> String {
        let start = Instant::now();
        loop {
            let r = self.reversed();
            let rows = r.lines().filter_map(|l| {
                let l = l.trim_start_matches(['▶', ' ']);
                let (n, rest) = l.split_once(' ')?;
                (n.parse::<u32>().is_ok() && rest.contains('@'))
                    .then(|| format!("candidate row {n}"))
            });
            if r.contains(needle) || rows.into_iter().any(|x| x == needle) {
                return r;
            }
            assert!(
                start.elapsed() < timeout,
                "after {timeout:?} nothing reversed shows {needle:?}; reversed:\n{r}\nscreen:\n{}",
                self.screen()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Types keys (see [`key`]) one after another.
    pub fn send(&mut self, keys: &[&str]) {
        for k in keys {
            let w = self.writer.as_mut().expect("the terminal is open");
            w.write_all(&key(k)).expect("keys reach the program");
            w.flush().expect("keys reach the program");
        }
    }

    /// Sends raw bytes (a mouse report, say).
    pub fn send_bytes(&mut self, bytes: &[u8]) {
        let w = self.writer.as_mut().expect("the terminal is open");
        w.write_all(bytes).expect("bytes reach the program");
        w.flush().expect("bytes reach the program");
    }

    /// Waits until the screen shows every one of `needles` at once and returns that screen. A
    /// frame can be read while it is being written, so a test waits for all it checks, never for
    /// one part of a frame and then asserts on another part.
    pub fn wait_for(&self, needles: &[&str], timeout: Duration) -> String {
        let start = Instant::now();
        loop {
            let screen = self.screen();
            if needles.iter().all(|n| screen.contains(n)) {
                return screen;
            }
            if start.elapsed() > timeout {
                let missing: Vec<&&str> =
                    needles.iter().filter(|n| !screen.contains(**n)).collect();
                panic!("after {timeout:?} the screen lacks {missing:?}:\n{screen}");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Waits until none of `needles` is on the screen (an overlay closed, say).
    pub fn wait_without(&self, needles: &[&str], timeout: Duration) -> String {
        let start = Instant::now();
        loop {
            let screen = self.screen();
            if !needles.iter().any(|n| screen.contains(n)) {
                return screen;
            }
            if start.elapsed() > timeout {
                panic!("after {timeout:?} the screen still shows one of {needles:?}:\n{screen}");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.process_id().expect("the child has a pid")
    }

    /// Waits for the program to exit; its exit code, or `None` if it is still running.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<u32> {
        let start = Instant::now();
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status.exit_code());
            }
            if start.elapsed() > timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Term {
    fn drop(&mut self) {
        self.reading.store(false, Ordering::SeqCst);
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

unsafe extern "C" {
    #[link_name = "dup"]
    fn libc_dup(fd: i32) -> i32;
    #[link_name = "poll"]
    fn libc_poll(fds: *mut PollFd, n: u64, timeout_ms: i32) -> i32;
}

#[repr(C)]
struct PollFd {
    fd: i32,
    events: i16,
    revents: i16,
}

/// Whether `fd` has something to read (or hung up) within `ms`.
fn readable(fd: i32, ms: i32) -> bool {
    let mut p = PollFd {
        fd,
        events: 1, // POLLIN
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    unsafe { libc_poll(&mut p, 1, ms) > 0 }
}
