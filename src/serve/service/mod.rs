//! `packline serve`: lines driven by line controllers over TCP. Each line's state lives in the
//! service, not in a connection, so a controller that disconnects and reconnects carries on
//! where it was, and the log goes on being written.
//!
//! It runs on tokio, one task per connection. A line's state sits behind a mutex that is held
//! only to read a snapshot and to commit, never during a search. A search runs on tokio's
//! blocking pool on a [`Search`] snapshot, holding a core (handed out earliest deadline first,
//! with a slice of time: [`super::scheduler`]) and the line's search gate. So while line 1 searches, a `status` or `scan` on line 1 and every request on
//! the other lines are answered at once. A second `plan` on a searching line waits for the
//! gate only as long as its deadline allows, then gets the production policy's move, marked
//! `fallback`.
//!
//! Everything a client can make the service hold is bounded (see [`Limits`]): connections,
//! idle time, request lines, ids, queues and watches. Each refusal is named by an error code.
//! The accept loop outlives a full file table: it backs off, says so, and goes on serving the
//! connections it has.
//!
//! The rooms: the lines' state and views here; [`limits`] (what a client can make it hold, and
//! the seats), `connection` (the accept loop and a connection's task), `requests` (what each
//! request does), `mailbox` (a watcher's bounded queue) and [`refusals`] (refusals logged within
//! a limit).

mod connection;
pub mod limits;
mod mailbox;
pub mod refusals;
mod requests;

use std::io;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use super::protocol::ProtoError;
use super::scheduler::Cores;
use crate::line::{Event, Line, LineView, Tally};
use crate::record::Recorder;
use connection::*;
pub use limits::*;
use mailbox::*;
pub use refusals::*;
use serde_json::json;

/// What the service keeps for one line.
struct LineState {
    line: Line,
    tally: Tally,
    watchers: Vec<Arc<Mailbox>>,
}

struct Slot {
    state: Mutex<LineState>,
    /// The line changed since its view was last posted to its watchers: read without the
    /// line's lock, so posting after a request locks only the lines it changed.
    changed: AtomicBool,
    /// Held by the search running on this line.
    gate: tokio::sync::Mutex<()>,
}

/// Lines served to line controllers.
pub struct Service {
    slots: Vec<Slot>,
    recorder: Option<Arc<Mutex<Recorder>>>,
    /// The cores the searches share, earliest deadline first: a search's wall time is its CPU
    /// time, and a deadline is not lost to time-sharing with the other lines' searches.
    cores: Arc<Cores>,
    limits: Limits,
    /// Connections in `max_connections`' seats (all of them without a token; those that said
    /// `hello` with one).
    open: AtomicUsize,
    /// Connections that have not said `hello` yet (with a token).
    unauthed: AtomicUsize,
    /// Refusals logged lately, per line and kind ([`Bursts`]).
    refusals: Mutex<Bursts>,
    /// The live Foxglove view (`serve --foxglove`): the log's messages, streamed.
    live: Option<Arc<crate::record::live::LiveView>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while a line (or the refusal counts) was held leaves it consistent (every change
    // is one call): go on.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn error(code: &'static str, field: Option<&str>, message: impl Into<String>) -> ProtoError {
    ProtoError::new(code, field, message)
}

impl Service {
    /// Serves `lines` (ids 1..K in order), recording them to `recorder` if given.
    pub fn new(lines: Vec<Line>, recorder: Option<Recorder>, limits: Limits) -> Self {
        let recorder = recorder.map(|r| Arc::new(Mutex::new(r)));
        if let Some(r) = &recorder {
            // A line that goes quiet still has its last placements on disk within 2 s.
            Recorder::keep_flushed(r, Duration::from_millis(250));
        }
        Service {
            slots: lines
                .into_iter()
                .map(|line| Slot {
                    state: Mutex::new(LineState {
                        line,
                        tally: Tally::default(),
                        watchers: Vec::new(),
                    }),
                    changed: AtomicBool::new(false),
                    gate: tokio::sync::Mutex::new(()),
                })
                .collect(),
            recorder,
            cores: Cores::new(
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1),
            ),
            limits,
            open: AtomicUsize::new(0),
            unauthed: AtomicUsize::new(0),
            refusals: Mutex::new(Bursts::default()),
            live: None,
        }
    }

    /// The searches share `n` cores instead of the machine's (`serve --cores`).
    pub fn with_cores(mut self, n: usize) -> Self {
        self.cores = Cores::new(n);
        self
    }

    /// Streams every event the log records to a live Foxglove view too.
    pub fn with_live(mut self, view: Arc<crate::record::live::LiveView>) -> Self {
        self.live = Some(view);
        self
    }

    fn slot(&self, line: u32) -> Result<&Slot, ProtoError> {
        self.slots
            .get((line as usize).wrapping_sub(1))
            .ok_or_else(|| {
                error(
                    "unknown_line",
                    Some("line"),
                    format!(
                        "line {line} is not served here (lines 1 to {})",
                        self.slots.len()
                    ),
                )
            })
    }

    /// Counts `events` in the line's statistics (what `status` and the views report).
    fn observe(st: &mut LineState, events: &[Event]) {
        let budget = st.line.cfg.budget.time;
        for e in events {
            st.tally.observe(e, budget);
        }
    }

    /// Writes to the log, if there is one; a failure is shown on the line and said on stderr,
    /// and the line goes on.
    fn write_log(
        &self,
        st: &mut LineState,
        write: impl FnOnce(&mut Recorder, &LineState, u64) -> Result<(), crate::record::RecordError>,
    ) {
        let Some(r) = &self.recorder else { return };
        let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
        if let Err(err) = write(&mut r, st, crate::record::now_ns()) {
            let err = crate::record::error_chain(&err);
            st.tally.note = Some(format!("recording failed: {err}"));
            eprintln!("line {}: recording failed: {err}", st.line.cfg.id);
        }
    }

    /// `fsync`s the log (`--sync`); a failure refuses the ack: the placement is in the line,
    /// but the controller is told it may not be on the disk.
    fn sync_log(&self, line: u32) -> Result<(), ProtoError> {
        let Some(r) = &self.recorder else {
            return Ok(());
        };
        let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
        r.sync().map_err(|e| {
            error(
                "log_not_durable",
                None,
                format!(
                    "line {line}: the placement is made, but the log could not be synced to disk: {}",
                    crate::record::error_chain(&e)
                ),
            )
        })
    }

    /// Counts `e` and logs it.
    fn record(&self, st: &mut LineState, e: &Event) {
        Self::observe(st, std::slice::from_ref(e));
        if let Some(v) = &self.live {
            v.publish(
                e,
                st.line.bin(),
                st.line.bin_index(),
                crate::record::now_ns(),
            );
        }
        self.write_log(st, |r, st, t| {
            r.record(e, st.line.bin(), st.line.bin_index(), t)
        });
    }

    /// Logs an accepted scan: with the placements, it is what `serve --resume` rebuilds from.
    fn record_scan(
        &self,
        st: &mut LineState,
        entry: &crate::line::QueueEntry,
        weight: Option<f32>,
    ) {
        self.write_log(st, |r, st, t| r.scan(st.line.cfg.id, entry, weight, t));
    }

    /// Counts what the lines did before a restart (`serve --resume`) in their statistics,
    /// without logging it again.
    pub fn with_history(self, history: Vec<Vec<Event>>) -> Self {
        for (slot, events) in self.slots.iter().zip(history) {
            Self::observe(&mut lock(&slot.state), &events);
        }
        self
    }

    /// A line of the log's `/log` topic (level 2 = INFO, 3 = WARNING).
    fn log(&self, level: u8, message: &str) {
        if let Some(r) = &self.recorder {
            let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
            let _ = r.log(crate::record::now_ns(), level, message);
        }
    }

    /// Marks the line changed: its view goes to its watchers once the request is answered
    /// ([`Self::post_views`]).
    fn publish(slot: &Slot) {
        slot.changed.store(true, Ordering::SeqCst);
    }

    /// Posts the view of every changed line to its watchers: the view is taken under the line's
    /// lock (it is bounded: the last [`crate::line::RECENT_BINS`] closed bins, not the line's
    /// history), serialised outside it, once, and shared by every watcher.
    fn post_views(&self) {
        for (i, s) in self.slots.iter().enumerate() {
            if !s.changed.swap(false, Ordering::SeqCst) {
                continue;
            }
            let (view, to) = {
                let mut st = lock(&s.state);
                st.watchers.retain(|w| !w.closed.load(Ordering::Relaxed));
                if st.watchers.is_empty() {
                    continue;
                }
                (LineView::of(&st.line, &st.tally), st.watchers.clone())
            };
            let msg: Arc<str> = json!({"type": "view", "line": view.id, "view": view})
                .to_string()
                .into();
            for w in &to {
                w.post(i, &msg);
            }
        }
    }

    /// Finishes the log: the file is complete and indexed.
    pub fn finish(&self) -> io::Result<()> {
        self.log_refusals(true);
        if let Some(r) = &self.recorder {
            let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
            r.finish().map_err(io::Error::other)?;
        }
        Ok(())
    }
}

/// Binds `addr` (port 0 picks a free one) and says where it listens.
pub fn bind(addr: &str) -> io::Result<(std::net::TcpListener, SocketAddr)> {
    let l = std::net::TcpListener::bind(addr)?;
    let a = l.local_addr()?;
    Ok((l, a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    /// The first REFUSALS_LOGGED of a kind per line and interval are logged, the rest counted;
    /// the count is logged when the next refusal comes after the interval, or when it is over.
    #[test]
    fn refusals_are_logged_a_few_a_second_then_counted() {
        let mut b = Bursts::default();
        let t0 = Instant::now();
        let logged = (0..100_000)
            .filter(|_| b.note(1, "empty_queue", t0).0)
            .count();
        assert_eq!(logged, REFUSALS_LOGGED as usize);
        // Another kind, and the same kind on another line, have their own.
        assert!(b.note(1, "queue_full", t0).0 && b.note(2, "empty_queue", t0).0);
        assert!(b.over(t0, false).is_empty(), "the interval is not over");
        let (log, summary) = b.note(1, "empty_queue", t0 + REFUSAL_INTERVAL);
        assert!(log);
        assert_eq!(
            summary.as_deref(),
            Some(
                "line 1: 99995 more `empty_queue` refusals in 1.0 s, past the 5 logged one by one"
            )
        );
        for _ in 0..10 {
            b.note(0, "no_such_line", t0);
        }
        let over = b.over(t0 + REFUSAL_INTERVAL, false);
        assert_eq!(
            over,
            [
                "no served line: 5 more `no_such_line` refusals in 1.0 s, past the 5 logged one by one"
            ]
        );
        assert!(
            b.over(t0, true).is_empty(),
            "nothing held past what was logged"
        );
    }

    #[tokio::test]
    async fn long_lines_are_measured_and_skipped_not_buffered() {
        let data = format!("{}\n{{\"type\":\"status\"}}\n", "x".repeat(100));
        let mut r = std::io::Cursor::new(data.into_bytes());
        let mut buf = Vec::new();
        assert!(matches!(
            read_line(&mut r, &mut buf, 10).await,
            Ok(Read::TooLong(100))
        ));
        assert!(buf.len() <= 11);
        assert!(matches!(
            read_line(&mut r, &mut buf, 64).await,
            Ok(Read::Line)
        ));
        assert_eq!(buf, b"{\"type\":\"status\"}\n");
        assert!(matches!(
            read_line(&mut r, &mut buf, 64).await,
            Ok(Read::Eof)
        ));
    }
}
