//! `packline serve`: lines driven by line controllers over TCP. Each line's state lives in the
//! service, not in a connection, so a controller that disconnects and reconnects carries on
//! where it was, and the log goes on being written.
//!
//! It runs on tokio, one task per connection. A line's state sits behind a mutex that is held
//! only to read a snapshot and to commit, never during a search. A search runs on tokio's
//! blocking pool on a [`Search`] snapshot, holding a core (one permit per core) and the line's
//! search gate. So while line 1 searches, a `status` or `scan` on line 1 and every request on
//! the other lines are answered at once. A second `plan` on a searching line waits for the
//! gate only as long as its deadline allows, then gets the production policy's move, marked
//! `fallback`.
//!
//! Everything a client can make the service hold is bounded (see [`Limits`]): connections,
//! idle time, request lines, ids, queues and watches. Each refusal is named by an error code.
//! The accept loop outlives a full file table: it backs off, says so, and goes on serving the
//! connections it has.

use std::io;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tokio::io::{AsyncBufRead, AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Semaphore, mpsc};

use super::protocol::{
    Envelope, MAX_LINE, ProtoError, Request, error_reply, parse, reply, type_name,
};
use super::roles::Role;
use crate::line::{Event, Line, LineView, Mode, PlacedError, ScanError, Tally};
use crate::parcel::Parcel;
use crate::planner::Decision;
use crate::record::Recorder;

/// What a client can make the service hold.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Connections open at once; the next one is answered `too_many_connections` and closed.
    pub max_connections: usize,
    /// A connection that sends nothing this long (and does not watch) is answered
    /// `idle_timeout` and closed.
    pub idle_timeout: Duration,
    /// Parcels queued on one line; the next scan is refused with `queue_full`.
    pub max_queue: usize,
    /// When set, every connection's first request must be `hello` with one of these tokens,
    /// and its role bounds what the connection may do ([`super::roles`]).
    pub tokens: Option<super::roles::Tokens>,
    /// With a token: a connection that has not said `hello` this long after it opened is
    /// answered `hello_timeout` and closed (other lines, blank ones included, do not extend it).
    pub hello_timeout: Duration,
    /// With a token: connections open at once that have not said `hello` yet. They have their
    /// own seats, apart from `max_connections`, so silent connections cannot lock a controller
    /// out; the next one is answered `too_many_unauthenticated` and closed.
    pub max_unauthenticated: usize,
    /// `fsync` the log before each `placed` ack (`serve --sync`): an acknowledged placement is
    /// on the disk. Without it a placement reaches the disk within the log's 2 s flush window
    /// (a chunk is finished at least every 2 s and at every bin close), and a crash of the
    /// machine (not of the process) may lose the last window.
    pub sync: bool,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_connections: default_max_connections(),
            idle_timeout: Duration::from_secs(300),
            max_queue: 1000,
            tokens: None,
            hello_timeout: Duration::from_secs(5),
            max_unauthenticated: 16,
            sync: false,
        }
    }
}

/// 1024 connections, or fewer where the open-file limit is lower: 32 descriptors stay free for
/// the log, the models and the connection that is refused by name.
pub fn default_max_connections() -> usize {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes the struct it is given.
    let soft = if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut r) } == 0 {
        r.rlim_cur as usize
    } else {
        1024
    };
    soft.saturating_sub(32).clamp(1, 1024)
}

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

/// The time a plan keeps back from its deadline for the fallback, the reply and the scheduler
/// (on a loaded machine a thread can wait several ms for a core): 2 ms plus 30% of the deadline.
pub fn reserve_ms(deadline_ms: f64) -> f64 {
    2.0 + 0.3 * deadline_ms
}

/// Below this much search time a plan goes straight to the production policy's move.
const MIN_SEARCH: Duration = Duration::from_millis(1);

/// What a watcher has not read yet: the latest view of each line, nothing older. A view that
/// arrives before the last one of its line was written replaces it (and is counted), so a
/// watcher that reads slowly, or never, holds at most one view per line.
struct Mailbox {
    latest: Mutex<Vec<Option<Arc<str>>>>,
    ready: tokio::sync::Notify,
    /// Views replaced before they were written.
    dropped: AtomicU64,
    /// The connection has ended: the lines stop posting to it.
    closed: AtomicBool,
}

impl Mailbox {
    fn new(lines: usize) -> Self {
        Mailbox {
            latest: Mutex::new(vec![None; lines]),
            ready: tokio::sync::Notify::new(),
            dropped: AtomicU64::new(0),
            closed: AtomicBool::new(false),
        }
    }

    /// Posts `view` of line index `i`, replacing one not yet written.
    fn post(&self, i: usize, view: &Arc<str>) {
        let mut latest = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(slot) = latest.get_mut(i)
            && slot.replace(view.clone()).is_some()
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        drop(latest);
        self.ready.notify_one();
    }

    /// The views posted since the last call, in line order.
    fn take(&self) -> Vec<Arc<str>> {
        let mut latest = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        latest.iter_mut().filter_map(Option::take).collect()
    }
}

/// Lines served to line controllers.
pub struct Service {
    slots: Vec<Slot>,
    recorder: Option<Arc<Mutex<Recorder>>>,
    /// One permit per core: a search's wall time is its CPU time, and a deadline is not lost
    /// to time-sharing with the other lines' searches.
    searches: Arc<Semaphore>,
    limits: Limits,
    /// Connections in `max_connections`' seats (all of them without a token; those that said
    /// `hello` with one).
    open: AtomicUsize,
    /// Connections that have not said `hello` yet (with a token).
    unauthed: AtomicUsize,
    /// Refusals logged lately, per line and kind ([`Bursts`]).
    refusals: Mutex<Bursts>,
}

/// Refusals logged per line, kind and [`REFUSAL_INTERVAL`]; past it, they are counted and the
/// count is logged once the interval is over. A controller stuck in a retry loop then writes a
/// few lines a second to the log, not a megabyte.
pub const REFUSALS_LOGGED: u32 = 5;
/// See [`REFUSALS_LOGGED`].
pub const REFUSAL_INTERVAL: Duration = Duration::from_secs(1);

/// The refusals of one interval, per (line, error code): line 0 for requests not on a served
/// line, so a client cannot grow the table with line numbers.
#[derive(Default)]
struct Bursts(std::collections::HashMap<(u32, &'static str), Burst>);

struct Burst {
    since: Instant,
    logged: u32,
    held: u64,
}

impl Bursts {
    /// Whether this refusal is logged; and the count of the previous interval's, if it held any.
    fn note(&mut self, line: u32, code: &'static str, now: Instant) -> (bool, Option<String>) {
        let b = self.0.entry((line, code)).or_insert(Burst {
            since: now,
            logged: 0,
            held: 0,
        });
        let mut summary = None;
        if now.duration_since(b.since) >= REFUSAL_INTERVAL {
            summary = Self::summary(line, code, b);
            *b = Burst {
                since: now,
                logged: 0,
                held: 0,
            };
        }
        if b.logged < REFUSALS_LOGGED {
            b.logged += 1;
            (true, summary)
        } else {
            b.held += 1;
            (false, summary)
        }
    }

    fn summary(line: u32, code: &str, b: &Burst) -> Option<String> {
        (b.held > 0).then(|| {
            let on = if line == 0 {
                "no served line".to_string()
            } else {
                format!("line {line}")
            };
            format!(
                "{on}: {} more `{code}` refusals in {:.1} s, past the {REFUSALS_LOGGED} logged one by one",
                b.held,
                REFUSAL_INTERVAL.as_secs_f64()
            )
        })
    }

    /// The counts of the intervals over by `now` (every interval with `all`), which are then
    /// forgotten.
    fn over(&mut self, now: Instant, all: bool) -> Vec<String> {
        let mut out = Vec::new();
        self.0.retain(|&(line, code), b| {
            let done = all || now.duration_since(b.since) >= REFUSAL_INTERVAL;
            if done {
                out.extend(Self::summary(line, code, b));
            }
            !done
        });
        out.sort();
        out
    }
}

/// A connection's seat in one of the service's counters, given back when it is dropped.
struct Seat {
    svc: Arc<Service>,
    authed: bool,
}

impl Drop for Seat {
    fn drop(&mut self) {
        self.svc.counter(self.authed).fetch_sub(1, Ordering::SeqCst);
    }
}

/// How one request line was read.
enum Read {
    Line,
    TooLong(usize),
    Eof,
}

/// Reads up to the next newline into `buf`, keeping at most `max` bytes; a longer line is read
/// to its end and reported with its length.
async fn read_line(
    r: &mut (impl AsyncBufRead + Unpin),
    buf: &mut Vec<u8>,
    max: usize,
) -> io::Result<Read> {
    buf.clear();
    let mut total = 0usize;
    loop {
        let avail = r.fill_buf().await?;
        if avail.is_empty() {
            return Ok(if total == 0 {
                Read::Eof
            } else if total > max {
                Read::TooLong(total)
            } else {
                Read::Line
            });
        }
        let (take, done) = match avail.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        let room = (max + 1).saturating_sub(buf.len());
        buf.extend_from_slice(&avail[..take.min(room)]);
        total += take;
        r.consume(take);
        if done {
            return Ok(if total > max + 1 {
                Read::TooLong(total - 1)
            } else {
                Read::Line
            });
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while a line (or the refusal counts) was held leaves it consistent (every change
    // is one call): go on.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn error(code: &'static str, field: Option<&str>, message: impl Into<String>) -> ProtoError {
    ProtoError::new(code, field, message)
}

/// What a connection knows about itself.
struct Conn {
    peer: SocketAddr,
    /// What its token may do, and the token's name (all, and no name, without a tokens file).
    role: Role,
    name: String,
    /// Its seat: among the unauthenticated until `hello`, then among `max_connections`.
    seat: Seat,
    watching: bool,
    views: Arc<Mailbox>,
}

impl Conn {
    /// Whether it may make requests: it said `hello` with the token, or none is needed.
    fn authed(&self) -> bool {
        self.seat.authed
    }
}

/// What to do after a reply.
enum After {
    GoOn,
    Close,
    /// Register the connection as a watcher once its ack is on its way.
    Watch,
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
            searches: Arc::new(Semaphore::new(
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1),
            )),
            limits,
            open: AtomicUsize::new(0),
            unauthed: AtomicUsize::new(0),
            refusals: Mutex::new(Bursts::default()),
        }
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

    /// Answers one request line that arrived at `received` (a plan's deadline counts from it).
    async fn request(
        self: &Arc<Self>,
        raw: &[u8],
        received: Instant,
        conn: &mut Conn,
    ) -> (Value, After) {
        let env = match parse(raw) {
            Ok(e) => e,
            Err(e) => {
                let after = if conn.authed() {
                    After::GoOn
                } else {
                    After::Close
                };
                return (error_reply(&e, None, &None), after);
            }
        };
        let (line, req) = (env.line, env.req.clone());
        if let Request::Hello { token } = &env.request {
            let grant = match &self.limits.tokens {
                None => Some((Role::All, String::new())),
                Some(t) => t.find(token).map(|g| (g.role, g.name.clone())),
            };
            let Some((role, name)) = grant else {
                self.refused(
                    0,
                    "unauthorized",
                    &format!("{}: hello with a wrong token", conn.peer),
                );
                let e = error(
                    "unauthorized",
                    Some("token"),
                    "the token is not this service's",
                );
                return (error_reply(&e, None, &req), After::Close);
            };
            conn.role = role;
            conn.name = name;
            if !conn.authed() {
                match self.seat(true) {
                    // The unauthenticated seat is given back as the new one replaces it.
                    Ok(s) => conn.seat = s,
                    Err(e) => return (error_reply(&e, None, &req), After::Close),
                }
            }
            let f = json!({"of": "hello", "lines": self.slots.len(), "role": role.label(), "name": conn.name});
            return (reply("ack", None, &req, f), After::GoOn);
        }
        if !conn.authed() {
            let e = error(
                "unauthorized",
                None,
                "this service needs `hello` with its token before any other request",
            );
            return (error_reply(&e, None, &req), After::Close);
        }
        if !conn.role.permits(&env.request) {
            let of = type_name(&env.request);
            let e = error(
                "forbidden",
                None,
                format!(
                    "this token ({}, role {}) may not `{of}`: that needs the {} role",
                    conn.name,
                    conn.role.label(),
                    Role::needed(&env.request).label()
                ),
            );
            self.refused(
                0,
                "forbidden",
                &format!(
                    "{} ({} {}): `{of}` refused",
                    conn.peer,
                    conn.role.label(),
                    conn.name
                ),
            );
            return (error_reply(&e, Some(line), &req), After::GoOn);
        }
        if let Request::Watch = env.request {
            if conn.watching {
                let e = error(
                    "already_watching",
                    None,
                    "this connection already watches every line",
                );
                return (error_reply(&e, None, &req), After::GoOn);
            }
            let lines: Vec<Value> = self
                .slots
                .iter()
                .map(|s| {
                    let st = lock(&s.state);
                    json!({"id": st.line.cfg.id, "name": st.line.cfg.name})
                })
                .collect();
            let f = json!({"of": "watch", "lines": lines});
            return (reply("ack", None, &req, f), After::Watch);
        }
        // Who made it, for the log: the peer, and with a tokens file the role and the token's
        // name (never the token).
        let from = if self.limits.tokens.is_some() {
            format!(
                "{} (role {}, token {})",
                conn.peer,
                conn.role.label(),
                conn.name
            )
        } else {
            conn.peer.to_string()
        };
        match self.answer(env, received, &from).await {
            Ok(v) => (v, After::GoOn),
            Err(e) => {
                let key = if (1..=self.slots.len()).contains(&(line as usize)) {
                    line
                } else {
                    0
                };
                self.refused(key, e.code, &format!("line {line}: request refused: {e}"));
                (error_reply(&e, Some(line), &req), After::GoOn)
            }
        }
    }

    /// Adds `conn` as a watcher of every line and sends it their views now.
    fn watch(&self, conn: &mut Conn) {
        conn.watching = true;
        for s in &self.slots {
            lock(&s.state).watchers.push(conn.views.clone());
            Self::publish(s);
        }
        self.post_views();
    }

    async fn answer(
        self: &Arc<Self>,
        env: Envelope,
        received: Instant,
        peer: &str,
    ) -> Result<Value, ProtoError> {
        let Envelope { line, req, request } = env;
        let of = type_name(&request);
        let ack = |fields: Value| {
            let mut f = fields;
            f["of"] = json!(of);
            reply("ack", Some(line), &req, f)
        };
        if let Request::Plan { deadline_ms } = request {
            return self.plan(line, &req, deadline_ms, received).await;
        }
        let slot = self.slot(line)?;
        let mut guard = lock(&slot.state);
        let st = &mut *guard;
        let out = match request {
            Request::Scan {
                id,
                dims,
                grasp,
                weight_kg,
            } => {
                let queued = st.line.queue().count();
                if queued >= self.limits.max_queue {
                    return Err(error(
                        "queue_full",
                        Some("id"),
                        format!(
                            "line {line} already has {queued} parcels queued (the limit): place some first"
                        ),
                    ));
                }
                let mut p = Parcel::new(0, dims);
                p.id = id;
                p.grasp = grasp;
                p.weight_kg = weight_kg;
                let entry = st.line.scan(p).map_err(|e| match &e {
                    ScanError::Duplicate(_) => error("duplicate_scan", Some("id"), e.to_string()),
                    ScanError::Oversized { .. } => {
                        error("oversized_parcel", Some("dims"), e.to_string())
                    }
                })?;
                self.record_scan(st, &entry, weight_kg);
                ack(json!({"parcel": entry, "queued": st.line.queue().count()}))
            }
            Request::Placed {
                id,
                x,
                y,
                z,
                orientation,
            } => {
                let e = st
                    .line
                    .placed(&id, x, y, z, orientation)
                    .map_err(|e| match &e {
                        PlacedError::UnknownParcel(_) => {
                            error("unknown_parcel", Some("id"), e.to_string())
                        }
                        PlacedError::Collision { .. } => {
                            error("collision", Some("z"), e.to_string())
                        }
                        PlacedError::Floating { .. } => error("floating", Some("z"), e.to_string()),
                        PlacedError::Infeasible { why, .. } => {
                            let field = match why {
                                crate::packing::Infeasible::BadOrientation(_) => "orientation",
                                _ => "x",
                            };
                            error("infeasible", Some(field), e.to_string())
                        }
                    })?;
                let placement = match &e {
                    Event::Decision(d) => d.placement,
                    _ => None,
                };
                self.record(st, &e);
                for a in st.line.take_events() {
                    self.record(st, &a);
                }
                if self.limits.sync {
                    self.sync_log(line)?;
                }
                ack(json!({
                    "placement": placement,
                    "bin": st.line.bin_index(),
                    "items": st.line.bin().boxes().len(),
                    "utilization": st.line.bin().utilization(),
                }))
            }
            Request::BinClosed { reason } => {
                if st.line.bin().boxes().is_empty() {
                    return Err(error(
                        "empty_bin",
                        None,
                        format!(
                            "line {line}'s bin {} is empty: nothing to close",
                            st.line.bin_index()
                        ),
                    ));
                }
                let e = st.line.close_bin(&reason);
                self.record(st, &e);
                let Event::BinClosed(summary) = e else {
                    unreachable!("close_bin reports the closed bin")
                };
                self.log(
                    2,
                    &format!(
                        "line {line}: bin {} closed by {peer} ({reason})",
                        summary.bin
                    ),
                );
                ack(json!({"bin": summary}))
            }
            Request::Mode { mode, by } => {
                let changed = st.line.set_mode(mode, &format!("{by} from {peer}"));
                if let Some(e) = &changed {
                    self.record(st, e);
                }
                ack(
                    json!({"mode": st.line.mode(), "planner": st.line.planner_name(), "changed": changed.is_some()}),
                )
            }
            // Nothing changed: no view to post.
            Request::Status => return Ok(ack(Self::state(st))),
            Request::Plan { .. } | Request::Watch | Request::Hello { .. } => {
                unreachable!("answered above")
            }
        };
        Self::publish(slot);
        Ok(out)
    }

    fn state(st: &LineState) -> Value {
        let l = &st.line;
        json!({
            "name": l.cfg.name,
            "mode": l.mode(),
            "planner": l.planner_name(),
            "lookahead": l.cfg.lookahead,
            "queue": l.queue().map(|p| p.id.clone()).collect::<Vec<_>>(),
            "last_scan": l.last_scan(),
            "bin": l.bin_index(),
            "items": l.bin().boxes().len(),
            "utilization": l.bin().utilization(),
            "steps": l.steps(),
            "bins_closed": st.tally.totals.bins(),
            "watchers": st.watchers.len(),
            "views_dropped": st.watchers.iter().map(|w| w.dropped.load(Ordering::Relaxed)).sum::<u64>(),
        })
    }

    fn empty_queue(line: u32) -> ProtoError {
        error(
            "empty_queue",
            None,
            format!("line {line} has no parcel to plan: scan one first"),
        )
    }

    async fn plan(
        self: &Arc<Self>,
        line: u32,
        req: &Option<Value>,
        deadline_ms: Option<f64>,
        received: Instant,
    ) -> Result<Value, ProtoError> {
        let slot = self.slot(line)?;
        // A plan answered under the line's lock: the production policy answers in a
        // millisecond or two, as the line's own planner (PROD) or as a search's fallback.
        let answer_now = |st: &mut LineState, fallback: bool| {
            let id = st.line.front_id().map(str::to_string);
            let planned = if fallback {
                st.line.plan_fallback()
            } else {
                let base = st.line.cfg.budget;
                st.line.plan(&base)
            };
            match (id, planned) {
                (Some(id), Some(p)) => {
                    Ok(self.placement(st, line, req, id, p, deadline_ms, received))
                }
                _ => Err(Self::empty_queue(line)),
            }
        };
        let fallback = |slot: &Slot| answer_now(&mut lock(&slot.state), true);
        {
            let mut st = lock(&slot.state);
            if st.line.front_id().is_none() || st.line.mode() == Mode::Prod {
                return answer_now(&mut st, false);
            }
        }
        // The search must end by the deadline less the reserve, counted from when the request
        // arrived; waiting for the line's gate and for a core comes out of that time.
        let search_end = deadline_ms
            .map(|dl| received + Duration::from_secs_f64((dl - reserve_ms(dl)).max(0.0) / 1e3));
        let wait = async {
            let gate = slot.gate.lock().await;
            let permit = self.searches.clone().acquire_owned().await.ok()?;
            Some((gate, permit))
        };
        let held = match search_end.and_then(|t| t.checked_sub(MIN_SEARCH)) {
            None if search_end.is_some() => None,
            None => wait.await,
            Some(t) => tokio::time::timeout_at(t.into(), wait).await.ok().flatten(),
        };
        let cap = search_end.map(|t| t.saturating_duration_since(Instant::now()));
        let Some((_gate, _permit)) = held else {
            return fallback(slot);
        };
        if cap.is_some_and(|c| c < MIN_SEARCH) {
            return fallback(slot);
        }
        let (search, base) = {
            let mut st = lock(&slot.state);
            match st.line.search() {
                Some(s) => (s, st.line.cfg.budget),
                // The line was switched to PROD, or its queue emptied, while we waited.
                None => return answer_now(&mut st, false),
            }
        };
        // The deadline caps the line's budget; it does not replace it: a line on trials keeps
        // its trials, and a search the cap cuts short answers with the policy's move (see
        // `Budget::cap`).
        let budget = match cap {
            Some(c) => base.capped(c),
            None => base,
        };
        let ran = tokio::task::spawn_blocking(move || {
            let r = search.run(&budget);
            (search, r)
        })
        .await;
        let Ok((search, (d, ms))) = ran else {
            return Err(error(
                "internal",
                None,
                format!("line {line}: the search failed; the line goes on"),
            ));
        };
        let mut st = lock(&slot.state);
        if !st.line.adopt(&search, &d, ms) {
            return Err(error(
                "line_changed",
                None,
                format!(
                    "line {line} changed while parcel `{}` was planned (placed, bin closed or switched to PROD): plan again",
                    search.parcel_id()
                ),
            ));
        }
        let id = search.parcel_id().to_string();
        Ok(self.placement(&mut st, line, req, id, (d, ms), deadline_ms, received))
    }

    #[allow(clippy::too_many_arguments)]
    fn placement(
        &self,
        st: &mut LineState,
        line: u32,
        req: &Option<Value>,
        id: String,
        (d, ms): (Decision, f64),
        deadline_ms: Option<f64>,
        received: Instant,
    ) -> Value {
        let latency = received.elapsed().as_secs_f64() * 1e3;
        let late = deadline_ms.is_some_and(|dl| latency > dl);
        let e = &d.explanation;
        let v = reply(
            "placement",
            Some(line),
            req,
            json!({
                "parcel": id,
                "placement": d.placement,
                "bin_full": d.placement.is_none(),
                "mode": st.line.mode(),
                "planner": st.line.planner_name(),
                "fallback": e.fell_back,
                "trials": e.trials,
                "reused": e.reused,
                "ms": ms,
                "latency_ms": latency,
                "deadline_ms": deadline_ms,
                "late": late,
                "explanation": e,
            }),
        );
        if let Ok(slot) = self.slot(line) {
            Self::publish(slot);
        }
        v
    }

    /// Serves one connection until the peer goes away, idles too long or is refused.
    async fn connection(self: Arc<Self>, stream: TcpStream, peer: SocketAddr, seat: Seat) {
        let _ = stream.set_nodelay(true);
        let (rd, mut wr) = stream.into_split();
        // Replies are never dropped (a connection has one request in flight); views are, when
        // the watcher reads too slowly.
        let (replies, mut reply_rx) = mpsc::channel::<String>(4);
        let views = Arc::new(Mailbox::new(self.slots.len()));
        let mailbox = views.clone();
        let writer = tokio::spawn(async move {
            loop {
                let msgs: Vec<Vec<u8>> = tokio::select! {
                    biased;
                    r = reply_rx.recv() => match r {
                        Some(m) => vec![m.into_bytes()],
                        None => return,
                    },
                    _ = mailbox.ready.notified() => {
                        mailbox.take().iter().map(|v| v.as_bytes().to_vec()).collect()
                    }
                };
                for msg in msgs {
                    if wr.write_all(&msg).await.is_err() || wr.write_all(b"\n").await.is_err() {
                        return;
                    }
                }
            }
        });
        let opened = Instant::now();
        let mut conn = Conn {
            peer,
            role: if self.limits.tokens.is_none() {
                Role::All
            } else {
                Role::Viewer
            },
            name: String::new(),
            seat,
            watching: false,
            views,
        };
        let mut reader = BufReader::new(rd);
        let mut buf = Vec::with_capacity(1024);
        // Only a request counts as activity: blank lines do not put the idle timeout off.
        let mut active = opened;
        loop {
            let read = if conn.watching {
                read_line(&mut reader, &mut buf, MAX_LINE).await
            } else {
                // An authenticated connection's time runs from its last request, the others'
                // (`hello` due) from when it opened.
                let authed = conn.authed();
                let (since, limit) = if authed {
                    (active, self.limits.idle_timeout)
                } else {
                    (opened, self.limits.hello_timeout)
                };
                match tokio::time::timeout_at(
                    (since + limit).into(),
                    read_line(&mut reader, &mut buf, MAX_LINE),
                )
                .await
                {
                    Ok(r) => r,
                    Err(_) => {
                        let s = limit.as_secs_f64();
                        let e = if authed {
                            let m = format!("nothing was sent for {s} s: the connection is closed");
                            error("idle_timeout", None, m)
                        } else {
                            let m = format!(
                                "no `hello` with the token within {s} s: the connection is closed"
                            );
                            error("hello_timeout", None, m)
                        };
                        let _ = replies.send(error_reply(&e, None, &None).to_string()).await;
                        break;
                    }
                }
            };
            let received = Instant::now();
            let (reply, after) = match read {
                Err(_) | Ok(Read::Eof) => break,
                Ok(Read::TooLong(n)) => (
                    error_reply(
                        &error(
                            "line_too_long",
                            None,
                            format!("a request line of {n} bytes is over the limit of {MAX_LINE}"),
                        ),
                        None,
                        &None,
                    ),
                    After::GoOn,
                ),
                Ok(Read::Line) => {
                    if buf.iter().all(u8::is_ascii_whitespace) {
                        continue;
                    }
                    active = received;
                    let answered = self.request(&buf, received, &mut conn).await;
                    self.post_views();
                    answered
                }
            };
            if replies.send(reply.to_string()).await.is_err() {
                break;
            }
            match after {
                After::GoOn => {}
                After::Close => break,
                After::Watch => self.watch(&mut conn),
            }
        }
        conn.views.closed.store(true, Ordering::Relaxed);
        let dropped = conn.views.dropped.load(Ordering::Relaxed);
        if conn.watching && dropped > 0 {
            self.log(
                2,
                &format!(
                    "{}: watcher gone; {dropped} views were replaced by newer ones before it read them",
                    conn.peer
                ),
            );
        }
        drop(replies);
        drop(conn);
        let _ = writer.await;
    }

    /// Accepts connections on `listener` until `stop` is set, then finishes the log. Runs its
    /// own tokio runtime.
    pub fn run(
        self: Arc<Self>,
        listener: std::net::TcpListener,
        stop: &AtomicBool,
    ) -> io::Result<()> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .thread_name("serve")
            .build()?;
        listener.set_nonblocking(true)?;
        let served = rt.block_on(async {
            let listener = TcpListener::from_std(listener)?;
            self.clone().serve(listener, stop).await;
            io::Result::Ok(())
        });
        // Searches still running end by their budget; the log is finished after them.
        rt.shutdown_timeout(Duration::from_secs(5));
        served.and(self.finish())
    }

    async fn serve(self: Arc<Self>, listener: TcpListener, stop: &AtomicBool) {
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        let mut backoff = Duration::from_millis(50);
        loop {
            tokio::select! {
                accepted = listener.accept() => match accepted {
                    Ok((stream, peer)) => {
                        backoff = Duration::from_millis(50);
                        self.admit(stream, peer);
                    }
                    Err(e) => {
                        // EMFILE and the like: the connections already open go on; new ones
                        // wait in the backlog until descriptors free up.
                        let msg = format!("accepting a connection failed: {e}; retrying in {} ms", backoff.as_millis());
                        eprintln!("packline serve: {msg}");
                        self.log(3, &msg);
                        tokio::time::sleep(backoff).await;
                        backoff = (backoff * 2).min(Duration::from_secs(1));
                    }
                },
                _ = tick.tick() => {
                    self.log_refusals(false);
                    if stop.load(Ordering::SeqCst) {
                        return;
                    }
                }
            }
        }
    }

    /// The counter of the seats of connections that said `hello` (or need not), or of those
    /// that have not yet.
    fn counter(&self, authed: bool) -> &AtomicUsize {
        if authed { &self.open } else { &self.unauthed }
    }

    /// A seat among the authenticated connections or the others, or the refusal when all of
    /// them are taken.
    fn seat(self: &Arc<Self>, authed: bool) -> Result<Seat, ProtoError> {
        let (limit, code, whom) = if authed {
            (
                self.limits.max_connections,
                "too_many_connections",
                "connections open",
            )
        } else {
            (
                self.limits.max_unauthenticated,
                "too_many_unauthenticated",
                "connections open that have not said `hello`",
            )
        };
        let taken = self.counter(authed).fetch_add(1, Ordering::SeqCst);
        let seat = Seat {
            svc: self.clone(),
            authed,
        };
        if taken >= limit {
            drop(seat);
            return Err(error(
                code,
                None,
                format!("this service has {limit} {whom} (its limit): try again later"),
            ));
        }
        Ok(seat)
    }

    /// Logs a refusal, or counts it where [`REFUSALS_LOGGED`] of its kind were logged this
    /// interval ([`Bursts`]).
    fn refused(&self, line: u32, code: &'static str, message: &str) {
        let (log, summary) = lock(&self.refusals).note(line, code, Instant::now());
        if let Some(s) = summary {
            self.log(3, &s);
        }
        if log {
            self.log(3, message);
        }
    }

    /// Logs the counts of the refusal intervals that are over (all of them with `all`).
    fn log_refusals(&self, all: bool) {
        let over = lock(&self.refusals).over(Instant::now(), all);
        for s in over {
            self.log(3, &s);
        }
    }

    /// Starts a task for a new connection, or refuses it by name when its kind of seat is all
    /// taken: with a token, a new connection sits among the unauthenticated until `hello`.
    /// The seat is taken here, in the accept loop, so connections take seats in the order they
    /// were accepted.
    fn admit(self: &Arc<Self>, stream: TcpStream, peer: SocketAddr) {
        let me = self.clone();
        let seat = self.seat(self.limits.tokens.is_none());
        tokio::spawn(async move {
            match seat {
                Ok(seat) => me.connection(stream, peer, seat).await,
                Err(e) => {
                    let mut s = stream;
                    let line = format!("{}\n", error_reply(&e, None, &None));
                    let _ =
                        tokio::time::timeout(Duration::from_secs(1), s.write_all(line.as_bytes()))
                            .await;
                }
            }
        });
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
