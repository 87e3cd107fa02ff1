//! Refusals logged within a limit: the first few of a kind per line and interval, then a count.

use std::time::{Duration, Instant};

use super::*;

/// Refusals logged per line, kind and [`REFUSAL_INTERVAL`]; past it, they are counted and the
/// count is logged once the interval is over. A controller stuck in a retry loop then writes a
/// few lines a second to the log, not a megabyte.
pub const REFUSALS_LOGGED: u32 = 5;

/// See [`REFUSALS_LOGGED`].
pub const REFUSAL_INTERVAL: Duration = Duration::from_secs(1);

/// The refusals of one interval, per (line, error code): line 0 for requests not on a served
/// line, so a client cannot grow the table with line numbers.
#[derive(Default)]
pub(super) struct Bursts(pub(super) std::collections::HashMap<(u32, &'static str), Burst>);

pub(super) struct Burst {
    pub(super) since: Instant,
    pub(super) logged: u32,
    pub(super) held: u64,
}

impl Bursts {
    /// Whether this refusal is logged; and the count of the previous interval's, if it held any.
    pub(super) fn note(
        &mut self,
        line: u32,
        code: &'static str,
        now: Instant,
    ) -> (bool, Option<String>) {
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

    pub(super) fn summary(line: u32, code: &str, b: &Burst) -> Option<String> {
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
    pub(super) fn over(&mut self, now: Instant, all: bool) -> Vec<String> {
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

impl Service {
    /// Logs a refusal, or counts it where [`REFUSALS_LOGGED`] of its kind were logged this
    /// interval ([`Bursts`]).
    pub(super) fn refused(&self, line: u32, code: &'static str, message: &str) {
        let (log, summary) = lock(&self.refusals).note(line, code, Instant::now());
        if let Some(s) = summary {
            self.log(3, &s);
        }
        if log {
            self.log(3, message);
        }
    }

    /// Logs the counts of the refusal intervals that are over (all of them with `all`).
    pub(super) fn log_refusals(&self, all: bool) {
        let over = lock(&self.refusals).over(Instant::now(), all);
        for s in over {
            self.log(3, &s);
        }
    }
}
