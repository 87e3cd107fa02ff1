//! A log's message numbers: the writer numbers every message 0, 1, 2, ... whatever its channel,
//! so a run of numbers no intact chunk holds is what a damaged log lost. `serve --resume`
//! refuses on a gap, and `replay` marks the bins after one.

use super::{LogContents, LogMessage};

/// A run of messages a log lost in the middle: sequence numbers no intact chunk holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Gap {
    pub file: String,
    /// The sequence numbers missing.
    pub missing: std::ops::Range<u32>,
    /// The log times of the messages read just before and just after (ns).
    pub after_ns: Option<u64>,
    pub before_ns: Option<u64>,
}

/// Follows a log's message numbers (the writer numbers every message 0, 1, 2, ... whatever
/// its channel): the one place a gap is told.
#[derive(Default)]
pub struct Numbering {
    expect: u32,
}

impl Numbering {
    /// The numbers missing before `m`, if any.
    pub fn gap_before(&mut self, m: &LogMessage) -> Option<std::ops::Range<u32>> {
        let gap = (m.sequence > self.expect).then_some(self.expect..m.sequence);
        self.expect = self.expect.max(m.sequence.wrapping_add(1));
        gap
    }
}

/// The gaps in a log's message numbers. The first message of a log is number 0. A gap at the
/// end, which no later message shows, is seen two ways: a finished log's end record says how
/// many it wrote ([`LogContents::declared`]), and a log without one whose reader skipped
/// damaged bytes may have lost its last messages there (a gap of unknown length, `missing`
/// empty, from the next number on).
pub fn gaps(log: &LogContents) -> Vec<Gap> {
    let mut numbering = Numbering::default();
    let mut after = None;
    let mut out = Vec::new();
    for m in &log.messages {
        if let Some(missing) = numbering.gap_before(m) {
            out.push(Gap {
                file: log.file.clone(),
                missing,
                after_ns: after,
                before_ns: Some(m.log_time),
            });
        }
        after = Some(m.log_time);
    }
    let next = log
        .messages
        .iter()
        .map(|m| m.sequence.wrapping_add(1))
        .max()
        .unwrap_or(0);
    let tail = match log.declared {
        Some(n) => (next < n).then_some(next..n),
        None => (!log.damaged.is_empty() && out.is_empty()).then_some(next..next),
    };
    if let Some(missing) = tail {
        out.push(Gap {
            file: log.file.clone(),
            missing,
            after_ns: after,
            before_ns: None,
        });
    }
    out
}

impl Gap {
    /// Whether the gap is at the log's end (no message read after it).
    pub fn at_end(&self) -> bool {
        self.before_ns.is_none()
    }
}
