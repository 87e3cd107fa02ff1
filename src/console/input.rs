//! The console's input: terminal events read on their own thread, and the checks that end the
//! console when its terminal goes away.
//!
//! crossterm's `event::poll` never returns once the terminal is hung up (a dropped ssh session,
//! `tmux kill-server`): its reader retries the failing `read` of the tty in a loop. A console
//! that polled on its UI thread therefore kept running, at a full core, for ever, and never saw
//! the SIGHUP or SIGTERM flag it had set. Here the read runs on a thread of its own, and the UI
//! thread waits on a channel with a timeout. Between events it asks [`Input::gone`], which
//! checks the stop flag (SIGINT, SIGTERM, SIGHUP) and polls the tty for a hang-up. The UI then
//! returns normally, so the lines stop and the recording is finished. The reader thread is
//! left behind and ends with the process.

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::Duration;

use crossterm::event::Event;

/// Why the console stops without the operator asking.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gone {
    /// SIGINT, SIGTERM or SIGHUP set the stop flag.
    Signal,
    /// The terminal hung up or its reads fail.
    Terminal,
}

/// Terminal events, read on a thread of their own.
pub struct Input {
    events: Receiver<io::Result<Event>>,
    stop: Option<&'static AtomicBool>,
    failed: bool,
}

impl Input {
    /// Starts the reader. `stop` is the flag the signal handlers set, if any.
    pub fn start(stop: Option<&'static AtomicBool>) -> Input {
        note_ttys();
        let (tx, rx) = mpsc::channel();
        std::thread::Builder::new()
            .name("tty-input".into())
            .spawn(move || {
                loop {
                    let e = crossterm::event::read();
                    let failed = e.is_err();
                    if tx.send(e).is_err() || failed {
                        return;
                    }
                }
            })
            .expect("spawning the terminal reader");
        Input {
            events: rx,
            stop,
            failed: false,
        }
    }

    /// Why the console must stop now, if it must.
    pub fn gone(&self) -> Option<Gone> {
        // The terminal first: a hang-up also sends SIGHUP, and a dead terminal must be let go
        // of before anything writes to it.
        if self.failed || detach_if_hung_up() {
            return Some(Gone::Terminal);
        }
        if self.stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
            return Some(Gone::Signal);
        }
        None
    }

    /// The next event, waiting at most `wait`; `Ok(None)` when none came.
    pub fn next(&mut self, wait: Duration) -> Result<Option<Event>, Gone> {
        if let Some(g) = self.gone() {
            return Err(g);
        }
        // Wait in short slices, so that a signal or a hang-up is seen within 100 ms.
        let slice = Duration::from_millis(100);
        let end = std::time::Instant::now() + wait;
        loop {
            let left = end.saturating_duration_since(std::time::Instant::now());
            match self.events.recv_timeout(left.min(slice)) {
                Ok(Ok(e)) => return Ok(Some(e)),
                Ok(Err(_)) | Err(RecvTimeoutError::Disconnected) => {
                    self.failed = true;
                    detach_from_terminal();
                    return Err(Gone::Terminal);
                }
                Err(RecvTimeoutError::Timeout) => {
                    if let Some(g) = self.gone() {
                        return Err(g);
                    }
                    if left <= slice {
                        return Ok(None);
                    }
                }
            }
        }
    }
}

/// Points stdin, stdout and stderr that are a terminal at `/dev/null`, once that terminal is
/// gone: `eprintln!` panics when its write fails, and ratatui and the CLI still write a line or
/// two while the console winds down. Nothing is lost: there is nobody left to read it.
pub fn detach_from_terminal() {
    use std::os::fd::AsRawFd;
    let Ok(null) = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open("/dev/null")
    else {
        return;
    };
    // A hung-up terminal is no longer a tty to `isatty` (its ioctl fails with EIO): use what
    // was a terminal when the console started.
    let ttys = TTYS.load(Ordering::SeqCst);
    for fd in 0..=2 {
        if ttys & (1 << fd) != 0 {
            // SAFETY: dup2 of an open file's descriptor onto a standard descriptor.
            unsafe {
                libc::dup2(null.as_raw_fd(), fd);
            }
        }
    }
}

/// Which of stdin, stdout and stderr (bits 0, 1, 2) were a terminal when the console started.
static TTYS: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

fn note_ttys() {
    let mut mask = 0u8;
    for fd in 0..=2 {
        // SAFETY: isatty on a standard descriptor.
        if unsafe { libc::isatty(fd) } == 1 {
            mask |= 1 << fd;
        }
    }
    TTYS.store(mask, Ordering::SeqCst);
}

/// Detaches from the terminal ([`detach_from_terminal`]) if it hung up; whether it did.
pub fn detach_if_hung_up() -> bool {
    let hung = tty_hung_up();
    if hung {
        detach_from_terminal();
    }
    hung
}

/// Whether the terminal on stdin has hung up (its other end closed).
fn tty_hung_up() -> bool {
    let mut fds = libc::pollfd {
        fd: 0,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd, a zero timeout; poll does not read the descriptor.
    let n = unsafe { libc::poll(&mut fds, 1, 0) };
    n > 0 && fds.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0
}
