//! What a client can make the service hold ([`Limits`]), and the seats connections take.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use super::super::protocol::ProtoError;
use super::*;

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
    /// and its role bounds what the connection may do ([`crate::serve::roles`]).
    pub tokens: Option<crate::serve::roles::Tokens>,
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

/// The time a plan keeps back from its deadline for the fallback, the reply and the scheduler
/// (on a loaded machine a thread can wait several ms for a core): 2 ms plus 30% of the deadline.
pub fn reserve_ms(deadline_ms: f64) -> f64 {
    2.0 + 0.3 * deadline_ms
}

/// Below this much search time a plan goes straight to the production policy's move.
pub(super) const MIN_SEARCH: Duration = Duration::from_millis(1);

/// A connection's seat in one of the service's counters, given back when it is dropped.
pub(super) struct Seat {
    pub(super) svc: Arc<Service>,
    pub(super) authed: bool,
}

impl Drop for Seat {
    fn drop(&mut self) {
        self.svc.counter(self.authed).fetch_sub(1, Ordering::SeqCst);
    }
}

impl Service {
    /// The counter of the seats of connections that said `hello` (or need not), or of those
    /// that have not yet.
    pub(super) fn counter(&self, authed: bool) -> &AtomicUsize {
        if authed { &self.open } else { &self.unauthed }
    }

    /// A seat among the authenticated connections or the others, or the refusal when all of
    /// them are taken.
    pub(super) fn seat(self: &Arc<Self>, authed: bool) -> Result<Seat, ProtoError> {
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
}
