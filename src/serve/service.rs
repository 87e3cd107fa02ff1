//! `packline serve`: lines driven by a line controller over TCP. Each line's state lives in the
//! service, not in a connection, so a controller that disconnects and reconnects carries on
//! where it was, and the log goes on being written.

use std::io::{self, BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use super::protocol::{
    Envelope, MAX_LINE, ProtoError, Request, error_reply, parse, reply, type_name,
};
use crate::line::{Event, Line, LineView, Mode, PlacedError, ScanError, Tally};
use crate::parcel::Parcel;
use crate::record::Recorder;

/// What the service keeps for one line.
struct Slot {
    line: Line,
    tally: Tally,
    watchers: Vec<SyncSender<Arc<String>>>,
}

/// The time a plan keeps back from its deadline for the fallback, the reply and the scheduler
/// (on a loaded machine a thread can wait several ms for a core): 2 ms plus 30% of the deadline.
pub fn reserve_ms(deadline_ms: f64) -> f64 {
    2.0 + 0.3 * deadline_ms
}

/// Below this much search time a plan goes straight to the production policy's move.
const MIN_SEARCH_MS: f64 = 1.0;

/// Views queued for a watcher that reads slowly; older ones are dropped, not buffered.
const WATCH_QUEUE: usize = 64;

/// Lines served to line controllers.
pub struct Service {
    slots: Vec<Mutex<Slot>>,
    recorder: Option<Arc<Mutex<Recorder>>>,
    searches: Permits,
}

/// How many searches may run at once: one per core, so that a search's wall time is its CPU
/// time and a deadline is not lost to time-sharing with the other lines' searches.
struct Permits {
    free: Mutex<usize>,
    freed: std::sync::Condvar,
}

struct Permit<'a>(&'a Permits);

impl Permits {
    fn new(n: usize) -> Self {
        Permits {
            free: Mutex::new(n.max(1)),
            freed: std::sync::Condvar::new(),
        }
    }

    /// A permit, waiting for one until `until` (for ever with `None`).
    fn acquire(&self, until: Option<Instant>) -> Option<Permit<'_>> {
        let mut free = self.free.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if *free > 0 {
                *free -= 1;
                return Some(Permit(self));
            }
            free = match until {
                None => self.freed.wait(free).unwrap_or_else(|e| e.into_inner()),
                Some(t) => {
                    let left = t.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return None;
                    }
                    self.freed
                        .wait_timeout(free, left)
                        .unwrap_or_else(|e| e.into_inner())
                        .0
                }
            };
        }
    }
}

impl Drop for Permit<'_> {
    fn drop(&mut self) {
        *self.0.free.lock().unwrap_or_else(|e| e.into_inner()) += 1;
        self.0.freed.notify_one();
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
fn read_line(r: &mut impl BufRead, buf: &mut Vec<u8>, max: usize) -> io::Result<Read> {
    buf.clear();
    let mut total = 0usize;
    loop {
        let avail = match r.fill_buf() {
            Ok(a) => a,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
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

fn lock(m: &Mutex<Slot>) -> MutexGuard<'_, Slot> {
    // A panic while a slot was held leaves a consistent line (every change is one call): go on.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Service {
    /// Serves `lines` (ids 1..K in order), recording them to `recorder` if given.
    pub fn new(lines: Vec<Line>, recorder: Option<Recorder>) -> Self {
        Service {
            slots: lines
                .into_iter()
                .map(|line| {
                    Mutex::new(Slot {
                        line,
                        tally: Tally::default(),
                        watchers: Vec::new(),
                    })
                })
                .collect(),
            recorder: recorder.map(|r| Arc::new(Mutex::new(r))),
            searches: Permits::new(
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1),
            ),
        }
    }

    fn slot(&self, line: u32) -> Result<&Mutex<Slot>, ProtoError> {
        self.slots
            .get((line as usize).wrapping_sub(1))
            .ok_or_else(|| {
                ProtoError::new(
                    "unknown_line",
                    Some("line"),
                    format!(
                        "line {line} is not served here (lines 1 to {})",
                        self.slots.len()
                    ),
                )
            })
    }

    fn record(&self, slot: &mut Slot, events: &[Event]) {
        let budget = slot.line.cfg.budget.time;
        for e in events {
            slot.tally.observe(e, budget);
        }
        if let Some(r) = &self.recorder {
            let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
            let t = crate::record::now_ns();
            for e in events {
                if let Err(err) = r.record(e, slot.line.bin(), slot.line.bin_index(), t) {
                    let err = crate::record::error_chain(&err);
                    slot.tally.note = Some(format!("recording failed: {err}"));
                    eprintln!("line {}: recording failed: {err}", slot.line.cfg.id);
                }
            }
        }
    }

    /// Logs a refused request to the log's `/log` topic, so the log tells what the line was sent.
    fn log_refusal(&self, line: u32, e: &ProtoError) {
        if let Some(r) = &self.recorder {
            let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
            let _ = r.log(
                crate::record::now_ns(),
                3,
                &format!("line {line}: request refused: {e}"),
            );
        }
    }

    fn publish(slot: &mut Slot) {
        if slot.watchers.is_empty() {
            return;
        }
        let view = LineView::of(&slot.line, &slot.tally);
        let msg = Arc::new(json!({"type": "view", "line": view.id, "view": view}).to_string());
        slot.watchers.retain(|w| match w.try_send(msg.clone()) {
            Ok(()) | Err(TrySendError::Full(_)) => true,
            Err(TrySendError::Disconnected(_)) => false,
        });
    }

    /// Answers one request line.
    pub fn handle(&self, raw: &[u8]) -> Value {
        self.handle_at(raw, Instant::now())
    }

    /// Answers one request line that arrived at `received` (a plan's deadline counts from it).
    fn handle_at(&self, raw: &[u8], received: Instant) -> Value {
        let env = match parse(raw) {
            Ok(e) => e,
            Err(e) => return error_reply(&e, None, &None),
        };
        let (line, req) = (env.line, env.req.clone());
        match self.answer(env, received) {
            Ok(v) => v,
            Err(e) => {
                self.log_refusal(line, &e);
                error_reply(&e, Some(line), &req)
            }
        }
    }

    fn answer(&self, env: Envelope, received: Instant) -> Result<Value, ProtoError> {
        let Envelope { line, req, request } = env;
        let of = type_name(&request);
        let ack = |fields: Value| {
            let mut f = fields;
            f["of"] = json!(of);
            reply("ack", Some(line), &req, f)
        };
        let mut slot = lock(self.slot(line)?);
        let slot = &mut *slot;
        let out = match request {
            Request::Scan {
                id,
                dims,
                grasp,
                weight_kg,
            } => {
                let mut p = Parcel::new(0, dims);
                p.id = id;
                p.grasp = grasp;
                p.weight_kg = weight_kg;
                let entry = slot.line.scan(p).map_err(|e| match &e {
                    ScanError::Duplicate(_) => {
                        ProtoError::new("duplicate_scan", Some("id"), e.to_string())
                    }
                    ScanError::Oversized { .. } => {
                        ProtoError::new("oversized_parcel", Some("dims"), e.to_string())
                    }
                })?;
                ack(json!({"parcel": entry, "queued": slot.line.queue().count()}))
            }
            Request::Plan { deadline_ms } => {
                return self.plan(slot, line, &req, deadline_ms, received);
            }
            Request::Placed {
                id,
                x,
                y,
                z,
                orientation,
            } => {
                let e = slot
                    .line
                    .placed(&id, x, y, z, orientation)
                    .map_err(|e| match &e {
                        PlacedError::UnknownParcel(_) => {
                            ProtoError::new("unknown_parcel", Some("id"), e.to_string())
                        }
                        PlacedError::Collision { .. } => {
                            ProtoError::new("collision", Some("z"), e.to_string())
                        }
                        PlacedError::Floating { .. } => {
                            ProtoError::new("floating", Some("z"), e.to_string())
                        }
                        PlacedError::Infeasible { why, .. } => {
                            let field = match why {
                                crate::packing::Infeasible::BadOrientation(_) => "orientation",
                                _ => "x",
                            };
                            ProtoError::new("infeasible", Some(field), e.to_string())
                        }
                    })?;
                let placement = match &e {
                    Event::Decision(d) => d.placement,
                    _ => None,
                };
                self.record(slot, std::slice::from_ref(&e));
                ack(json!({
                    "placement": placement,
                    "bin": slot.line.bin_index(),
                    "items": slot.line.bin().boxes().len(),
                    "utilization": slot.line.bin().utilization(),
                }))
            }
            Request::BinClosed { reason } => {
                if slot.line.bin().boxes().is_empty() {
                    return Err(ProtoError::new(
                        "empty_bin",
                        None,
                        format!(
                            "line {line}'s bin {} is empty: nothing to close",
                            slot.line.bin_index()
                        ),
                    ));
                }
                let e = slot.line.close_bin(&reason);
                self.record(slot, std::slice::from_ref(&e));
                let Event::BinClosed(summary) = e else {
                    unreachable!("close_bin reports the closed bin")
                };
                ack(json!({"bin": summary}))
            }
            Request::Mode { mode, by } => {
                let changed = slot.line.set_mode(mode, &by);
                if let Some(e) = &changed {
                    self.record(slot, std::slice::from_ref(e));
                }
                ack(
                    json!({"mode": slot.line.mode(), "planner": slot.line.planner_name(), "changed": changed.is_some()}),
                )
            }
            Request::Status => ack(self.state(slot)),
            Request::Watch => {
                return Err(ProtoError::new(
                    "internal",
                    None,
                    "watch is answered by the connection",
                ));
            }
        };
        Self::publish(slot);
        Ok(out)
    }

    fn state(&self, slot: &Slot) -> Value {
        let l = &slot.line;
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
            "bins_closed": slot.tally.closed.len(),
        })
    }

    fn plan(
        &self,
        slot: &mut Slot,
        line: u32,
        req: &Option<Value>,
        deadline_ms: Option<f64>,
        received: Instant,
    ) -> Result<Value, ProtoError> {
        let t0 = received;
        let Some(id) = slot.line.front_id().map(str::to_string) else {
            return Err(ProtoError::new(
                "empty_queue",
                None,
                format!("line {line} has no parcel to plan: scan one first"),
            ));
        };
        let base = slot.line.cfg.budget;
        let planned = match (slot.line.mode(), deadline_ms) {
            (Mode::Prod, _) => slot.line.plan(&base),
            (Mode::Mpc, None) => {
                let _permit = self.searches.acquire(None);
                slot.line.plan(&base)
            }
            (Mode::Mpc, Some(dl)) => {
                // The search must end by the deadline less the reserve, counted from when the
                // request arrived; waiting for a core comes out of that time.
                let search_end = t0 + Duration::from_secs_f64((dl - reserve_ms(dl)).max(0.0) / 1e3);
                let min = Duration::from_secs_f64(MIN_SEARCH_MS / 1e3);
                let permit = search_end
                    .checked_sub(min)
                    .and_then(|t| self.searches.acquire(Some(t)));
                let cap = search_end.saturating_duration_since(Instant::now());
                if permit.is_none() || cap < min {
                    slot.line.plan_fallback()
                } else {
                    // The deadline caps the line's budget; it does not replace it: a line on
                    // trials keeps its trials, and a search the cap cuts short answers with
                    // the policy's move (see `Budget::cap`).
                    let planned = slot.line.plan(&base.capped(cap));
                    drop(permit);
                    planned
                }
            }
        };
        let (d, ms) = planned.expect("the queue has a parcel");
        let latency = t0.elapsed().as_secs_f64() * 1e3;
        let late = deadline_ms.is_some_and(|dl| latency > dl);
        let e = &d.explanation;
        Ok(reply(
            "placement",
            Some(line),
            req,
            json!({
                "parcel": id,
                "placement": d.placement,
                "bin_full": d.placement.is_none(),
                "mode": slot.line.mode(),
                "planner": slot.line.planner_name(),
                "fallback": e.fell_back,
                "trials": e.trials,
                "reused": e.reused,
                "ms": ms,
                "latency_ms": latency,
                "deadline_ms": deadline_ms,
                "late": late,
                "explanation": e,
            }),
        ))
    }

    /// Adds a watcher: it gets the view of every line now and after each change.
    fn watch(&self) -> (Receiver<Arc<String>>, Value) {
        let (tx, rx) = sync_channel(WATCH_QUEUE);
        let mut lines = Vec::new();
        for m in &self.slots {
            let mut slot = lock(m);
            lines.push(json!({"id": slot.line.cfg.id, "name": slot.line.cfg.name}));
            slot.watchers.push(tx.clone());
            Self::publish(&mut slot);
        }
        (rx, json!({"lines": lines}))
    }

    /// Serves one connection until the peer goes away.
    pub fn connection(self: &Arc<Self>, stream: TcpStream) {
        let _ = stream.set_nodelay(true);
        let Ok(w) = stream.try_clone() else { return };
        let writer = Arc::new(Mutex::new(w));
        let send = |v: &Value| -> bool {
            let mut line = v.to_string();
            line.push('\n');
            let mut w = writer.lock().unwrap_or_else(|e| e.into_inner());
            w.write_all(line.as_bytes()).is_ok()
        };
        let mut reader = BufReader::new(stream);
        let mut buf = Vec::with_capacity(1024);
        loop {
            let read = read_line(&mut reader, &mut buf, MAX_LINE);
            let received = Instant::now();
            let reply = match read {
                Err(_) | Ok(Read::Eof) => return,
                Ok(Read::TooLong(n)) => error_reply(
                    &ProtoError::new(
                        "line_too_long",
                        None,
                        format!("a request line of {n} bytes is over the limit of {MAX_LINE}"),
                    ),
                    None,
                    &None,
                ),
                Ok(Read::Line) => {
                    if buf.iter().all(u8::is_ascii_whitespace) {
                        continue;
                    }
                    match parse(&buf) {
                        Ok(Envelope {
                            request: Request::Watch,
                            req,
                            ..
                        }) => {
                            let (rx, fields) = self.watch();
                            let mut f = fields;
                            f["of"] = json!("watch");
                            if !send(&reply("ack", None, &req, f)) {
                                return;
                            }
                            let w = writer.clone();
                            std::thread::spawn(move || {
                                for msg in rx {
                                    let mut w = w.lock().unwrap_or_else(|e| e.into_inner());
                                    if w.write_all(msg.as_bytes())
                                        .and_then(|_| w.write_all(b"\n"))
                                        .is_err()
                                    {
                                        return;
                                    }
                                }
                            });
                            continue;
                        }
                        _ => self.handle_at(&buf, received),
                    }
                }
            };
            if !send(&reply) {
                return;
            }
        }
    }

    /// Accepts connections on `listener` until `stop` is set, then finishes the log.
    pub fn run(self: Arc<Self>, listener: TcpListener, stop: &AtomicBool) -> io::Result<()> {
        listener.set_nonblocking(true)?;
        while !stop.load(Ordering::SeqCst) {
            match listener.accept() {
                Ok((s, _)) => {
                    s.set_nonblocking(false)?;
                    let me = self.clone();
                    std::thread::spawn(move || me.connection(s));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        self.finish()
    }

    /// Finishes the log: the file is complete and indexed.
    pub fn finish(&self) -> io::Result<()> {
        if let Some(r) = &self.recorder {
            let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
            r.finish().map_err(io::Error::other)?;
        }
        Ok(())
    }
}

/// Binds `addr` (port 0 picks a free one) and says where it listens.
pub fn bind(addr: &str) -> io::Result<(TcpListener, SocketAddr)> {
    let l = TcpListener::bind(addr)?;
    let a = l.local_addr()?;
    Ok((l, a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_lines_are_measured_and_skipped_not_buffered() {
        let data = format!("{}\n{{\"type\":\"status\"}}\n", "x".repeat(100));
        let mut r = io::Cursor::new(data.into_bytes());
        let mut buf = Vec::new();
        assert!(matches!(
            read_line(&mut r, &mut buf, 10),
            Ok(Read::TooLong(100))
        ));
        assert!(buf.len() <= 11);
        assert!(matches!(read_line(&mut r, &mut buf, 64), Ok(Read::Line)));
        assert_eq!(buf, b"{\"type\":\"status\"}\n");
        assert!(matches!(read_line(&mut r, &mut buf, 64), Ok(Read::Eof)));
    }
}
