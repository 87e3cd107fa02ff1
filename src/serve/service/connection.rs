//! The accept loop and one task per connection: reading request lines within the limits,
//! `hello`, and writing replies and views.

use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tokio::io::{AsyncBufRead, AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;

use super::super::protocol::{MAX_LINE, error_reply};
use super::super::roles::Role;
use super::*;

/// How one request line was read.
pub(super) enum Read {
    Line,
    TooLong(usize),
    Eof,
}

/// Reads up to the next newline into `buf`, keeping at most `max` bytes; a longer line is read
/// to its end and reported with its length.
pub(super) async fn read_line(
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

/// What a connection knows about itself.
pub(super) struct Conn {
    pub(super) peer: SocketAddr,
    /// What its token may do, and the token's name (all, and no name, without a tokens file).
    pub(super) role: Role,
    pub(super) name: String,
    /// Its seat: among the unauthenticated until `hello`, then among `max_connections`.
    pub(super) seat: Seat,
    pub(super) watching: bool,
    pub(super) views: Arc<Mailbox>,
}

impl Conn {
    /// Whether it may make requests: it said `hello` with the token, or none is needed.
    pub(super) fn authed(&self) -> bool {
        self.seat.authed
    }
}

/// What to do after a reply.
pub(super) enum After {
    GoOn,
    Close,
    /// Register the connection as a watcher once its ack is on its way.
    Watch,
}

impl Service {
    /// Serves one connection until the peer goes away, idles too long or is refused.
    pub(super) async fn connection(
        self: Arc<Self>,
        stream: TcpStream,
        peer: SocketAddr,
        seat: Seat,
    ) {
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

    pub(super) async fn serve(self: Arc<Self>, listener: TcpListener, stop: &AtomicBool) {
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

    /// Starts a task for a new connection, or refuses it by name when its kind of seat is all
    /// taken: with a token, a new connection sits among the unauthenticated until `hello`.
    /// The seat is taken here, in the accept loop, so connections take seats in the order they
    /// were accepted.
    pub(super) fn admit(self: &Arc<Self>, stream: TcpStream, peer: SocketAddr) {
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
}
