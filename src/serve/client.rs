//! The client side of the protocol, on tokio: a connection that sends requests and reads
//! their replies ([`Client`]), the requests themselves ([`request`]), the messages a service
//! sends ([`Message`]), and `feed`, a line-controller stand-in that plays a parcel stream into
//! a service. `packline feed` and `packline console --connect` both speak through this module.

use std::io;
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};

use super::protocol::{Envelope, Request, type_name};
use crate::line::{LineView, Mode};
use crate::packing::Placement;
use crate::parcel::Parcel;

/// The requests a client sends, one constructor per type (`docs/reference/protocol.md`), all of them the
/// service's own [`Request`] type.
pub mod request {
    use super::*;

    pub fn hello(token: &str) -> Envelope {
        Envelope::to(
            1,
            Request::Hello {
                token: token.to_string(),
            },
        )
    }
    pub fn watch() -> Envelope {
        Envelope::to(1, Request::Watch)
    }
    pub fn status(line: u32) -> Envelope {
        Envelope::to(line, Request::Status)
    }
    /// A scanned parcel, with its grasp point and weight when the scanner gave them.
    pub fn scan(line: u32, p: &Parcel) -> Envelope {
        Envelope::to(
            line,
            Request::Scan {
                id: p.id.clone(),
                dims: p.dims,
                grasp: p.grasp,
                weight_kg: p.weight_kg,
            },
        )
    }
    pub fn plan(line: u32, deadline_ms: Option<f64>) -> Envelope {
        Envelope::to(line, Request::Plan { deadline_ms })
    }
    /// The arm placed parcel `id` where `placement` (a plan's `placement`) says.
    pub fn placed(line: u32, id: &str, placement: &Placement) -> Envelope {
        Envelope::to(
            line,
            Request::Placed {
                id: id.to_string(),
                x: placement.x,
                y: placement.y,
                z: Some(placement.z),
                orientation: placement.orientation,
            },
        )
    }
    pub fn bin_closed(line: u32, reason: &str) -> Envelope {
        Envelope::to(
            line,
            Request::BinClosed {
                reason: reason.to_string(),
            },
        )
    }
    pub fn mode(line: u32, mode: Mode, by: &str) -> Envelope {
        Envelope::to(
            line,
            Request::Mode {
                mode,
                by: by.to_string(),
            },
        )
    }
}

/// A message from the service.
#[derive(Clone, Debug)]
pub enum Message {
    /// A watched line changed.
    View(Box<LineView>),
    /// The reply to a request: `ack`, `placement` or `error`.
    Reply(Value),
}

/// The longest line a client takes from a service, in bytes: far over the largest view a
/// service sends (a line's queue, height map and candidates, and its last closed bins), so a
/// line past it is not a packline service's. The connection is dropped with an error that
/// names the limit, as the service drops a request line past [`super::MAX_LINE`]; without a
/// bound one endless line grew a console to 1.9 GB.
pub const MAX_REPLY_LINE: usize = 16 * 1024 * 1024;

/// One connection to a `packline serve`.
pub struct Client {
    /// The read half and what has been read of the next line. [`Client::read`] is
    /// cancellation safe (`read_buf` is, and a partial line stays in `pending`), so a console
    /// can wait on the service and on its operator's keys at once (`tokio::select!`) without
    /// losing half a message.
    reader: OwnedReadHalf,
    pending: Vec<u8>,
    /// How far `pending` is known to hold no newline.
    scanned: usize,
    /// The longest line taken ([`MAX_REPLY_LINE`]; tests set less).
    max_line: usize,
    writer: OwnedWriteHalf,
    addr: String,
    /// The role the service gave this connection's token at `hello` (`viewer`, `operator`,
    /// `controller`, `all`); `None` without a token.
    pub role: Option<String>,
}

fn proto(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.into())
}

/// An `error` reply as an error that names its code and field.
pub fn refusal(what: &str, v: &Value) -> io::Error {
    proto(format!(
        "{what} refused: {} ({}{})",
        v["message"].as_str().unwrap_or(""),
        v["code"].as_str().unwrap_or(""),
        v["field"]
            .as_str()
            .map(|f| format!(", field `{f}`"))
            .unwrap_or_default()
    ))
}

impl Client {
    /// Connects to `addr`; with a `token`, says `hello` with it first.
    pub async fn connect(addr: &str, token: Option<&str>) -> io::Result<Client> {
        let s = TcpStream::connect(addr).await?;
        s.set_nodelay(true)?;
        let (r, w) = s.into_split();
        let mut c = Client {
            reader: r,
            pending: Vec::new(),
            scanned: 0,
            max_line: MAX_REPLY_LINE,
            writer: w,
            addr: addr.to_string(),
            role: None,
        };
        if let Some(t) = token {
            let v = c.expect(&request::hello(t)).await?;
            c.role = v["role"].as_str().map(str::to_string);
        }
        Ok(c)
    }

    /// Sends one raw line (a request, or anything to test the service with).
    pub async fn send_raw(&mut self, line: &str) -> io::Result<()> {
        let mut l = line.as_bytes().to_vec();
        l.push(b'\n');
        self.writer.write_all(&l).await
    }

    /// Sends `request` without waiting for its reply.
    pub async fn send(&mut self, request: &Envelope) -> io::Result<()> {
        let line = serde_json::to_string(request).map_err(io::Error::other)?;
        self.send_raw(&line).await
    }

    /// Sets the longest line this client takes (default [`MAX_REPLY_LINE`]).
    pub fn with_max_line(mut self, bytes: usize) -> Client {
        self.max_line = bytes.max(1);
        self
    }

    /// The next line from the service, without its newline; `None` at the end of the stream
    /// (a last line without a newline is a line). Past `max_line` bytes without a newline it
    /// is an error, and what was read is dropped. Cancellation safe.
    async fn next_line(&mut self) -> io::Result<Option<String>> {
        loop {
            if let Some(i) = self.pending[self.scanned..]
                .iter()
                .position(|&b| b == b'\n')
            {
                let end = self.scanned + i;
                let mut line: Vec<u8> = self.pending.drain(..=end).collect();
                line.pop();
                if line.last() == Some(&b'\r') {
                    line.pop();
                }
                self.scanned = 0;
                return self.utf8(line).map(Some);
            }
            self.scanned = self.pending.len();
            if self.pending.len() > self.max_line {
                let n = self.pending.len();
                self.pending = Vec::new();
                self.scanned = 0;
                return Err(proto(format!(
                    "{} sent a line of over {n} bytes with no end, past the limit of {} bytes (is it a packline service?); the connection is dropped",
                    self.addr, self.max_line
                )));
            }
            self.pending.reserve(64 * 1024);
            if self.reader.read_buf(&mut self.pending).await? == 0 {
                if self.pending.is_empty() {
                    return Ok(None);
                }
                let line = std::mem::take(&mut self.pending);
                self.scanned = 0;
                return self.utf8(line).map(Some);
            }
        }
    }

    fn utf8(&self, line: Vec<u8>) -> io::Result<String> {
        String::from_utf8(line)
            .map_err(|_| proto(format!("{} sent a line that is not UTF-8", self.addr)))
    }

    /// Reads the next message from the service.
    /// Cancellation safe: a read dropped in a `select!` loses nothing.
    pub async fn read(&mut self) -> io::Result<Message> {
        let Some(line) = self.next_line().await? else {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!("{} closed the connection", self.addr),
            ));
        };
        let v: Value = serde_json::from_str(&line).map_err(|e| {
            proto(format!(
                "{} sent something that is not JSON (is it a packline service?): {e}",
                self.addr
            ))
        })?;
        if v["type"] == "view" {
            let view = serde_json::from_value(v["view"].clone())
                .map_err(|e| proto(format!("{} sent a view that does not read: {e}", self.addr)))?;
            return Ok(Message::View(Box::new(view)));
        }
        Ok(Message::Reply(v))
    }

    /// Sends `request` and returns its reply (skipping `view` messages).
    pub async fn call(&mut self, request: &Envelope) -> io::Result<Value> {
        self.send(request).await?;
        loop {
            if let Message::Reply(v) = self.read().await? {
                return Ok(v);
            }
        }
    }

    /// Sends `request`; an `error` reply becomes an error naming its code and field.
    pub async fn expect(&mut self, request: &Envelope) -> io::Result<Value> {
        let v = self.call(request).await?;
        if v["type"] == "error" {
            return Err(refusal(type_name(&request.request), &v));
        }
        Ok(v)
    }
}

/// How `feed` plays a stream.
#[derive(Clone, Debug)]
pub struct FeedOptions {
    /// Parcels per second (default: as fast as the service answers).
    pub rate: Option<f64>,
    /// `deadline_ms` sent with each `plan`.
    pub deadline_ms: Option<f64>,
    /// Stop after this long (the stream is not finished; the bin stays open).
    pub duration: Option<Duration>,
    /// Stop after this many placements (for tests of a controller that dies mid-stream).
    pub max_placements: Option<usize>,
    /// How long to keep trying to reconnect when the service goes away (`None`: give up at
    /// once). A reconnected feed goes on after the line's last scan.
    pub reconnect: Option<Duration>,
    /// The service's token (`serve --token-file`), sent in `hello`.
    pub token: Option<String>,
    /// Set (by a signal handler) when the feed must stop as at the end of its duration, so
    /// that a feed stopped by Ctrl-C or SIGTERM still reports what it did.
    pub stop: Option<&'static std::sync::atomic::AtomicBool>,
}

impl FeedOptions {
    /// The feed's time is over: its duration has passed, or it was told to stop.
    fn over(&self, start: Instant) -> bool {
        self.duration.is_some_and(|d| start.elapsed() >= d)
            || self
                .stop
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
    }
}

/// What a feed did on one line.
#[derive(Clone, Debug, Default)]
pub struct FeedReport {
    pub line: u32,
    pub placed: usize,
    pub bins: Vec<Value>,
    /// Parcels the service refused at the scan (too large for the bin): (id, message).
    pub rejected: Vec<(String, String)>,
    /// Round-trip time of each `plan`, in ms, as the controller saw it.
    pub plan_ms: Vec<f64>,
    /// Plans that came back after their deadline (measured by the controller).
    pub missed: usize,
    pub fallbacks: usize,
    /// Each plan's trials and plan ends valued anew (0 for a fallback or PROD's move).
    pub trials: Vec<u32>,
    pub plan_ends: Vec<u32>,
    /// Each searched plan's time used: its ms over the time it was given.
    pub used: Vec<f64>,
    /// Where in the stream this feed started (a resumed feed goes on after the last scan).
    pub resumed_at: usize,
    /// The stream ran out: the last bin was closed as `end of stream`.
    pub finished: bool,
    /// Times the connection was lost and made again.
    pub reconnects: usize,
}

/// Whether `e` means the connection (or the service) went away, so a reconnect may help.
fn connection_lost(e: &io::Error) -> bool {
    use io::ErrorKind::*;
    matches!(
        e.kind(),
        BrokenPipe
            | ConnectionReset
            | ConnectionAborted
            | ConnectionRefused
            | UnexpectedEof
            | NotConnected
    )
}

/// Plays `parcels` into line `line` of the service at `addr`, resuming after the line's last
/// scan if it has already seen some of them. When the connection is lost, it reconnects for
/// up to `opts.reconnect` and goes on; the counts carry across (placements are counted by the
/// service's own step counter, so one whose acknowledgement was lost is still counted).
pub async fn feed_line(
    addr: &str,
    line: u32,
    parcels: &[Parcel],
    opts: &FeedOptions,
) -> io::Result<FeedReport> {
    let start = Instant::now();
    let mut r = FeedReport {
        line,
        ..Default::default()
    };
    let mut first_steps = None;
    loop {
        match feed_once(addr, parcels, opts, start, &mut r, &mut first_steps).await {
            Ok(()) => return Ok(r),
            Err(e) if connection_lost(&e) => {
                let Some(window) = opts.reconnect else {
                    return Err(e);
                };
                // Wait for the service to come back, within the window and the duration.
                let lost = Instant::now();
                let mut back = Duration::from_millis(100);
                loop {
                    if opts.over(start) {
                        return Ok(r);
                    }
                    if lost.elapsed() >= window {
                        return Err(io::Error::new(
                            e.kind(),
                            format!(
                                "{e}; the service did not come back within {} s",
                                window.as_secs_f64()
                            ),
                        ));
                    }
                    tokio::time::sleep(back).await;
                    back = (back * 2).min(Duration::from_secs(1));
                    if TcpStream::connect(addr).await.is_ok() {
                        break;
                    }
                }
                r.reconnects += 1;
            }
            Err(e) => return Err(e),
        }
    }
}

/// Sleeps `d`, or until the feed's duration ends if that is sooner.
async fn nap(d: Duration, opts: &FeedOptions, start: Instant) {
    let left = opts
        .duration
        .map(|t| t.saturating_sub(start.elapsed()))
        .unwrap_or(d);
    tokio::time::sleep(d.min(left)).await;
}

async fn feed_once(
    addr: &str,
    parcels: &[Parcel],
    opts: &FeedOptions,
    start: Instant,
    r: &mut FeedReport,
    first_steps: &mut Option<u64>,
) -> io::Result<()> {
    let line = r.line;
    let mut c = Client::connect(addr, opts.token.as_deref()).await?;
    let state = c.expect(&request::status(line)).await?;
    let steps = state["steps"].as_u64().unwrap_or(0);
    match first_steps {
        None => *first_steps = Some(steps),
        // Reconnected: the service counts what was placed, acknowledged or not.
        Some(s0) => r.placed = steps.saturating_sub(*s0) as usize,
    }
    let lookahead = state["lookahead"].as_u64().unwrap_or(4).max(1) as usize;
    let mut queue: Vec<String> = state["queue"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    let mut next = match state["last_scan"].as_str() {
        Some(last) => {
            parcels
                .iter()
                .position(|p| p.id == last)
                .ok_or_else(|| {
                    proto(format!(
                        "line {line} last scanned `{last}`, which is not in this stream: it is fed by another stream"
                    ))
                })?
                + 1
        }
        None => 0,
    };
    if r.reconnects == 0 && r.placed == 0 {
        r.resumed_at = next;
    }
    let period = opts.rate.map(|x| Duration::from_secs_f64(1.0 / x));
    loop {
        if opts.over(start) || opts.max_placements.is_some_and(|m| r.placed >= m) {
            return Ok(());
        }
        let t0 = Instant::now();
        while queue.len() < lookahead && next < parcels.len() {
            let p = &parcels[next];
            next += 1;
            let v = c.call(&request::scan(line, p)).await?;
            match (v["type"].as_str(), v["code"].as_str()) {
                (Some("ack"), _) => queue.push(p.id.clone()),
                (Some("error"), Some("oversized_parcel")) => r.rejected.push((
                    p.id.clone(),
                    v["message"].as_str().unwrap_or("").to_string(),
                )),
                _ => return Err(proto(format!("scan of `{}` refused: {v}", p.id))),
            }
        }
        if queue.is_empty() {
            let v = c.call(&request::bin_closed(line, "end of stream")).await?;
            match v["type"].as_str() {
                Some("ack") => r.bins.push(v["bin"].clone()),
                // Nothing in the bin: nothing to close.
                _ if v["code"] == "empty_bin" => {}
                _ => return Err(proto(format!("bin_closed refused: {v}"))),
            }
            r.finished = true;
            return Ok(());
        }
        let t_plan = Instant::now();
        let v = c.expect(&request::plan(line, opts.deadline_ms)).await?;
        let rtt = t_plan.elapsed().as_secs_f64() * 1e3;
        r.plan_ms.push(rtt);
        if opts.deadline_ms.is_some_and(|d| rtt > d) {
            r.missed += 1;
        }
        if v["fallback"] == true {
            r.fallbacks += 1;
        }
        let count = |k: &str| v[k].as_u64().unwrap_or(0).min(u32::MAX as u64) as u32;
        r.trials.push(count("trials"));
        r.plan_ends.push(count("plan_ends"));
        if let (Some(ms), Some(b)) = (v["ms"].as_f64(), v["budget_ms"].as_f64())
            && b > 0.0
        {
            r.used.push(ms / b);
        }
        if v["placement"].is_null() {
            let v = c.expect(&request::bin_closed(line, "full")).await?;
            r.bins.push(v["bin"].clone());
            continue;
        }
        let p: Placement = serde_json::from_value(v["placement"].clone()).map_err(|e| {
            proto(format!(
                "line {line}: the plan's placement is not one: {e} ({})",
                v["placement"]
            ))
        })?;
        let id = v["parcel"].as_str().unwrap_or_default().to_string();
        c.expect(&request::placed(line, &id, &p)).await?;
        queue.retain(|q| *q != id);
        r.placed += 1;
        if let Some(p) = period {
            nap(p.saturating_sub(t0.elapsed()), opts, start).await;
        }
    }
}

/// `trials p50 P p10 Q, plan ends valued p50 P p10 Q, time used p50 U` over plans.
pub fn search_counts(trials: &[u32], plan_ends: &[u32], used: &[f64]) -> String {
    let sorted = |v: &[u32]| {
        let mut s: Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
        s.sort_by(f64::total_cmp);
        s
    };
    let (t, e) = (sorted(trials), sorted(plan_ends));
    let mut u = used.to_vec();
    u.sort_by(f64::total_cmp);
    let q = crate::line::stats::quantile;
    format!(
        "trials p50 {:.0} p10 {:.0}, plan ends valued p50 {:.0} p10 {:.0}, time used p50 {}",
        q(&t, 0.5),
        q(&t, 0.1),
        q(&e, 0.5),
        q(&e, 0.1),
        if u.is_empty() {
            "- (no timed search)".to_string()
        } else {
            format!("{:.0}% of the time given", 100.0 * q(&u, 0.5))
        }
    )
}

impl FeedReport {
    /// One line of text: what was placed and closed, and how fast the plans came back.
    pub fn summary(&self) -> String {
        let full: Vec<&Value> = self.bins.iter().filter(|b| b["reason"] == "full").collect();
        let n = full.len().max(1) as f64;
        let util = full
            .iter()
            .filter_map(|b| b["utilization"].as_f64())
            .sum::<f64>()
            / n;
        let items = full.iter().filter_map(|b| b["items"].as_f64()).sum::<f64>() / n;
        let mut ms = self.plan_ms.clone();
        ms.sort_by(f64::total_cmp);
        format!(
            "line {}: {} placed{}, {}; plan round trip ms p50 {:.3} p99 {:.3} max {:.3} over {} plans, {} past the deadline, {} fallbacks, {} rejected; {}{}",
            self.line,
            self.placed,
            if self.resumed_at > 0 {
                format!(" (resumed at parcel {})", self.resumed_at)
            } else {
                String::new()
            },
            if full.is_empty() {
                "no bin closed full".to_string()
            } else {
                format!(
                    "{} bins closed full: mean utilization {util:.4}, {items:.2} items per bin",
                    full.len()
                )
            },
            crate::line::stats::quantile(&ms, 0.5),
            crate::line::stats::quantile(&ms, 0.99),
            ms.last().copied().unwrap_or(0.0),
            ms.len(),
            self.missed,
            self.fallbacks,
            self.rejected.len(),
            search_counts(&self.trials, &self.plan_ends, &self.used),
            if self.finished {
                ""
            } else {
                " (stream not finished)"
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use tokio::net::TcpListener;

    /// A stand-in service that writes `chunks` and then keeps the connection open.
    async fn service(chunks: Vec<Vec<u8>>, endless: bool) -> String {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap().to_string();
        tokio::spawn(async move {
            let (mut s, _) = l.accept().await.unwrap();
            for c in chunks {
                if s.write_all(&c).await.is_err() {
                    return;
                }
                tokio::task::yield_now().await;
            }
            let block = vec![b'x'; 64 * 1024];
            while endless && s.write_all(&block).await.is_ok() {}
            tokio::time::sleep(Duration::from_secs(5)).await;
        });
        addr
    }

    #[tokio::test]
    async fn lines_split_across_writes_and_crlf_read_whole() {
        let addr = service(
            vec![
                b"{\"type\":\"ack\",".to_vec(),
                b"\"n\":1}\r\n{\"type\":\"ack\"}\n".to_vec(),
            ],
            false,
        )
        .await;
        let mut c = Client::connect(&addr, None).await.unwrap();
        for n in [json!(1), Value::Null] {
            match c.read().await.unwrap() {
                Message::Reply(v) => assert_eq!((v["type"].as_str(), &v["n"]), (Some("ack"), &n)),
                Message::View(_) => panic!("not a view"),
            }
        }
    }

    #[tokio::test]
    async fn an_endless_line_is_refused_at_the_limit_not_held() {
        let addr = service(vec![b"{\"type\":\"ack\"}\n".to_vec()], true).await;
        let mut c = Client::connect(&addr, None)
            .await
            .unwrap()
            .with_max_line(256 * 1024);
        // The line before it still reads.
        assert!(matches!(c.read().await.unwrap(), Message::Reply(_)));
        let e = c.read().await.unwrap_err();
        let said = e.to_string();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(said.contains("past the limit of 262144 bytes"), "{said}");
        assert!(said.contains(&addr), "{said}");
        // What was read of it is let go.
        assert!(c.pending.capacity() == 0);
    }
}
