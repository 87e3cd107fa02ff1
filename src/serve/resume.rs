//! `packline serve --resume LOG`: a service restarted after a crash rebuilds every line from
//! the log the last one left, so the cage that physically holds parcels is not planned into as
//! if it were empty.
//!
//! The log holds every scan (`/line/K/scan`), every placement (`/line/K/decision`), every
//! closed bin (`/line/K/bin`) and every mode switch (`/line/K/mode`). They are replayed in log
//! order through the line's own `scan`, `placed`, `close_bin` and `set_mode`, so each
//! placement is checked again as when it was made: a log from another cage size is refused,
//! not trusted. A log that was itself a resume names its predecessor (`resumed_from` in its
//! `packline` metadata), and the chain is read oldest first, with cycle detection and at most
//! [`MAX_CHAIN`] logs. A log cut short by the crash is read up to its last complete chunk (the
//! service flushes at least every 2 s; what it had not flushed was never on disk).
//!
//! **All or nothing.** A log damaged in the middle (a flipped byte in a chunk) has lost
//! messages that the chunks after it do not: scans, placements, bin closes. Rebuilt without
//! them, the line would take the space of parcels that are physically in the cage for free
//! space. The writer numbers every message of a log in order, so a run of missing numbers is a
//! [`Gap`]; from any gap the resume refuses ([`ResumeError::Lost`]), naming the byte ranges,
//! the time span, the messages lost and the parcels whose scans or placements are unreadable
//! ([`Loss`]). `--accept-loss` resumes anyway: a placement whose parcel's scan was lost is
//! scanned from the placement's own record; a parcel whose placement was lost is taken off the
//! queue (it is in a cage), and a line whose open bin may hold parcels the log does not is
//! closed, so the next plan goes into a new cage, not onto a parcel it cannot see.

use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::path::{Path, PathBuf};

use crate::line::{
    BinSummary, DecisionRecord, Event, Line, ModeChange, PlacedError, QueueEntry, ScanError,
};
use crate::parcel::Parcel;
use crate::record::{Gap, LogContents, LogMessage, Numbering, RecordError, Topic, gaps, read_log};

/// Why a line could not be rebuilt from a log.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    #[error("reading the log to resume from")]
    Read(#[from] RecordError),
    #[error("{file}: names {predecessor} as its predecessor (resumed_from), which is missing")]
    MissingPredecessor { file: String, predecessor: String },
    #[error("{file}: message {index} ({topic})")]
    Replay {
        file: String,
        index: usize,
        topic: String,
        #[source]
        cause: ReplayCause,
    },
    #[error(
        "{file}: holds line {line}, but this service serves lines 1 to {served}: give --lines {line} or more"
    )]
    UnknownLine {
        file: String,
        line: u32,
        served: usize,
    },
    #[error(
        "{file}: holds placements but no scans (written before packline logged scans, or not by `serve`): nothing to rebuild the queue from"
    )]
    NoScans { file: String },
    #[error(
        "{0}\nrefusing to resume: the rebuilt cage would not be the real one. Give --accept-loss to resume anyway (parcels whose placement was lost leave the queue, and each line that may hold them starts a new cage)"
    )]
    Lost(Loss),
    #[error(
        "{file}: the resume chain comes back to itself (resumed_from names a log already read)"
    )]
    Cycle { file: String },
    #[error("{file}: the resume chain is longer than {MAX_CHAIN} logs")]
    TooLong { file: String },
}

/// The most logs a resume chain may hold.
pub const MAX_CHAIN: usize = 1000;

/// What the logs of a resume lost, and which parcels that touches.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loss {
    pub gaps: Vec<Gap>,
    /// The byte ranges the reader skipped as damaged, per file.
    pub damaged: Vec<(String, std::ops::Range<u64>, String)>,
    /// Per line (1-based): what is unreadable of its parcels.
    pub lines: BTreeMap<u32, LineLoss>,
    /// Logs cut inside a chunk by the crash: the flush in progress, whose messages never were
    /// on disk whole. Named, not refused: it is the unflushed window the service's flush
    /// interval allows (with `--sync`, only what was not yet acknowledged).
    pub torn: Vec<(String, crate::record::Torn)>,
}

/// The parcels of one line a resume cannot account for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LineLoss {
    /// Placed or queued after a gap, with no readable scan (their size is in the placement).
    pub scans: Vec<String>,
    /// Scanned, and overtaken after a gap by a parcel scanned after them: placed (or refused)
    /// in the lost messages.
    pub placements: Vec<String>,
    /// Scanned before a gap and never heard of since, on a line with no placement after it:
    /// on the conveyor or in the cage, the log cannot tell.
    pub unknown: Vec<String>,
}

impl Loss {
    /// Whether nothing that was on disk is lost (a torn last chunk aside: [`Loss::torn`]).
    pub fn is_empty(&self) -> bool {
        self.gaps.is_empty()
    }

    /// Whether the log `file` lost messages at its end (a gap no later message shows).
    pub fn ends_short(&self, file: &str) -> bool {
        self.gaps.iter().any(|g| g.file == file && g.at_end())
    }

    /// The torn chunks, one line each, for the resume's report.
    pub fn torn_report(&self) -> String {
        let secs =
            |ns: Option<u64>| ns.map_or("?".to_string(), |n| format!("{:.3}", n as f64 / 1e9));
        self.torn
            .iter()
            .map(|(file, t)| {
                format!(
                    "{file}: cut inside its last chunk, bytes {}..{} ({} bytes, log times {} s to {} s): the flush in progress at the crash; its messages were never on disk whole and are not rebuilt\n",
                    t.range.start,
                    t.range.end,
                    t.range.end - t.range.start,
                    secs(t.start_ns),
                    secs(t.end_ns)
                )
            })
            .collect()
    }
}

impl std::fmt::Display for Loss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let secs = |ns: u64| ns as f64 / 1e9;
        for g in &self.gaps {
            if g.missing.is_empty() {
                write!(
                    f,
                    "{}: the messages from sequence {} on are lost (the last chunks read are damaged, and the log, cut off, has no end record to count them by)",
                    g.file, g.missing.start
                )?;
            } else {
                write!(
                    f,
                    "{}: {} messages lost (sequence {}..{}){}",
                    g.file,
                    g.missing.len(),
                    g.missing.start,
                    g.missing.end,
                    if g.at_end() {
                        ", at the log's end (its end record counts them)"
                    } else {
                        ""
                    }
                )?;
            }
            match (g.after_ns, g.before_ns) {
                (Some(a), Some(b)) => write!(
                    f,
                    ", between log times {:.3} s and {:.3} s",
                    secs(a),
                    secs(b)
                )?,
                (None, Some(b)) => write!(f, ", before log time {:.3} s", secs(b))?,
                (Some(a), None) => write!(f, ", after log time {:.3} s", secs(a))?,
                (None, None) => {}
            }
            writeln!(f)?;
        }
        for (file, r, why) in &self.damaged {
            if r.is_empty() {
                writeln!(f, "{file}: {why}")?;
            } else {
                writeln!(
                    f,
                    "{file}: damaged bytes {}..{} ({} bytes): {why}",
                    r.start,
                    r.end,
                    r.end - r.start
                )?;
            }
        }
        let list = |v: &[String]| v.join(", ");
        for (k, l) in &self.lines {
            if !l.scans.is_empty() {
                writeln!(f, "line {k}: scans unreadable: {}", list(&l.scans))?;
            }
            if !l.placements.is_empty() {
                writeln!(
                    f,
                    "line {k}: placements unreadable: {}",
                    list(&l.placements)
                )?;
            }
            if !l.unknown.is_empty() {
                writeln!(
                    f,
                    "line {k}: not heard of after the gap (queued or placed, unknown): {}",
                    list(&l.unknown)
                )?;
            }
        }
        write!(f, "{} gap(s) in the log's messages", self.gaps.len())
    }
}

/// What one message says of a line's parcels, as the loss analysis reads it.
enum Mention {
    Scan(String),
    Decision {
        /// The parcel, when the decision placed it.
        placed: Option<String>,
        /// The queue behind it.
        queue: Vec<String>,
    },
}

/// The line and the [`Mention`] of a scan or decision message (the others are not parsed).
fn mention(m: &LogMessage) -> Option<(u32, Mention)> {
    let k = m.line()?;
    let kind = m.kind()?;
    if !matches!(kind, Topic::Scan | Topic::Decision) {
        return None;
    }
    let v = m.json()?;
    let id = |e: &serde_json::Value| e["id"].as_str().map(str::to_string);
    let said = if kind == Topic::Scan {
        Mention::Scan(id(&v["parcel"])?)
    } else {
        Mention::Decision {
            placed: id(&v["parcel"]).filter(|_| !v["placement"].is_null()),
            queue: v["queue"]
                .as_array()
                .map(|q| q.iter().filter_map(id).collect())
                .unwrap_or_default(),
        }
    };
    Some((k, said))
}

/// One line's parcels as the loss analysis has read them so far.
#[derive(Default)]
struct Seen {
    /// Scanned, in scan order, and the same as a set.
    scanned: Vec<String>,
    scanned_set: HashSet<String>,
    placed: HashSet<String>,
    /// Named by a decision since the last gap.
    mentioned_after: HashSet<String>,
    /// Scanned before the last gap and not placed then.
    pending: Vec<String>,
    placed_after_gap: bool,
    /// A gap came before (or before the line's first message).
    gapped: bool,
    scans_lost: BTreeSet<String>,
    overtaken: BTreeSet<String>,
}

impl Seen {
    /// A gap: what is scanned and not placed is pending from here.
    fn gap(&mut self) {
        self.pending = self
            .scanned
            .iter()
            .filter(|id| !self.placed.contains(*id))
            .cloned()
            .collect();
        self.gapped = true;
        self.placed_after_gap = false;
        self.mentioned_after.clear();
    }

    fn read(&mut self, said: Mention) {
        let (placed, queue) = match said {
            Mention::Scan(id) => {
                if self.scanned_set.insert(id.clone()) {
                    self.scanned.push(id);
                }
                return;
            }
            Mention::Decision { placed, queue } => (placed, queue),
        };
        for id in placed.iter().chain(&queue) {
            if self.gapped && !self.scanned_set.contains(id) {
                self.scans_lost.insert(id.clone());
            }
            self.mentioned_after.insert(id.clone());
        }
        let Some(me) = placed else { return };
        self.placed.insert(me.clone());
        if self.gapped {
            self.placed_after_gap = true;
            // FIFO: a parcel scanned before this one and still pending, not named since the
            // gap, was placed (or refused) in the lost messages.
            if let Some(pos) = self.pending.iter().position(|p| *p == me) {
                for id in &self.pending[..pos] {
                    if !self.placed.contains(id) && !self.mentioned_after.contains(id) {
                        self.overtaken.insert(id.clone());
                    }
                }
            }
        }
    }

    fn loss(self) -> LineLoss {
        let unknown = if self.gapped && !self.placed_after_gap {
            self.pending
                .iter()
                .filter(|id| !self.placed.contains(*id) && !self.mentioned_after.contains(*id))
                .cloned()
                .collect()
        } else {
            Vec::new()
        };
        LineLoss {
            scans: self.scans_lost.into_iter().collect(),
            placements: self.overtaken.into_iter().collect(),
            unknown,
        }
    }
}

/// What `logs` (oldest first) lost, and the parcels of each line that touches.
pub fn losses(logs: &[LogContents]) -> Loss {
    let mut loss = Loss::default();
    for log in logs {
        if let Some(t) = &log.torn {
            loss.torn.push((log.file.clone(), t.clone()));
        }
        let g = gaps(log);
        if g.is_empty() {
            continue;
        }
        for d in &log.damaged {
            loss.damaged
                .push((log.file.clone(), d.range.clone(), d.reason.clone()));
        }
        loss.gaps.extend(g);
    }
    if loss.gaps.is_empty() {
        return loss;
    }
    // Walk every message in order, each gap a point between two of them.
    let mut lines: BTreeMap<u32, Seen> = BTreeMap::new();
    // Whether a gap came before the message at hand (a line first heard of after one has
    // lost its beginning).
    let mut passed = false;
    for log in logs {
        let mut numbering = Numbering::default();
        for m in &log.messages {
            if numbering.gap_before(m).is_some() {
                passed = true;
                lines.values_mut().for_each(Seen::gap);
            }
            let Some((k, said)) = mention(m) else {
                continue;
            };
            lines
                .entry(k)
                .or_insert_with(|| Seen {
                    gapped: passed,
                    ..Seen::default()
                })
                .read(said);
        }
        // A gap at the log's end comes after its last message.
        if loss.ends_short(&log.file) {
            passed = true;
            lines.values_mut().for_each(Seen::gap);
        }
    }
    for (k, s) in lines {
        let l = s.loss();
        if l != LineLoss::default() {
            loss.lines.insert(k, l);
        }
    }
    loss
}

/// A scanned parcel as its log record gives it.
fn parcel_of(entry: QueueEntry, weight_kg: Option<f32>) -> Parcel {
    let mut p = Parcel::new(0, entry.dims);
    p.id = entry.id;
    p.grasp = entry.grasp;
    p.weight_kg = weight_kg;
    p
}

/// Why one logged message does not replay onto the rebuilt line.
#[derive(Debug, thiserror::Error)]
pub enum ReplayCause {
    #[error("not a {kind} message")]
    NotJson {
        kind: String,
        #[source]
        source: serde_json::Error,
    },
    /// The line refuses the scan (a duplicate id, a parcel larger than the cage).
    #[error(transparent)]
    Scan(#[from] ScanError),
    /// Damage and gaps are refused before anything replays, so a log that gets here reads
    /// whole and in order.
    #[error(
        "the placement does not replay onto the rebuilt cage; the log reads whole and in order, so \
         it was written for another cage or setting (compare --bin, --setting and --gripper with \
         the log's config: `packline inspect`)"
    )]
    Placed(#[source] PlacedError),
}

/// The `resumed_from` a log's metadata names, if any.
pub fn predecessor(c: &LogContents) -> Option<PathBuf> {
    c.config()
        .and_then(|v| v["resumed_from"].as_str().map(PathBuf::from))
}

/// `path` and the logs before it, oldest first.
pub fn chain(path: &Path) -> Result<Vec<LogContents>, ResumeError> {
    let key = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let mut read: HashSet<PathBuf> = HashSet::from([key(path)]);
    // The log resumed from keeps its decisions whole (the lines' last plans are shown again);
    // the older ones only what the rebuild reads.
    let mut logs = vec![lean(read_log(path)?, true)];
    while let Some(prev) = predecessor(logs.last().expect("one log at least")) {
        let file = logs.last().expect("one log").file.clone();
        if !prev.exists() {
            return Err(ResumeError::MissingPredecessor {
                file,
                predecessor: prev.display().to_string(),
            });
        }
        if !read.insert(key(&prev)) {
            return Err(ResumeError::Cycle { file });
        }
        if logs.len() >= MAX_CHAIN {
            return Err(ResumeError::TooLong { file });
        }
        logs.push(lean(read_log(&prev)?, false));
    }
    logs.reverse();
    Ok(logs)
}

/// `log` without the payloads a resume never reads (height maps, scenes, transforms: nine
/// tenths of a log, decompressed). Their headers stay, for the log's numbering ([`gaps`]), so
/// a chain of many sessions costs what its scans and decisions do, not its whole history.
/// Without `explanations` a decision also drops its plan's trajectories (most of its bytes):
/// only the last decision of a line is ever shown again, and it is in the newest log.
fn lean(mut log: LogContents, explanations: bool) -> LogContents {
    for m in &mut log.messages {
        match m.kind() {
            Some(Topic::Decision) if !explanations => {
                if let Ok(mut v) = serde_json::from_slice::<serde_json::Value>(&m.data)
                    && let Some(t) = v.pointer_mut("/decision/explanation/trajectories")
                {
                    *t = serde_json::Value::Array(Vec::new());
                    if let Ok(bytes) = serde_json::to_vec(&v) {
                        m.data = bytes;
                    }
                }
            }
            Some(Topic::Scan | Topic::Decision | Topic::Bin | Topic::Mode | Topic::Alarm) => {}
            _ => m.data = Vec::new(),
        }
        m.data.shrink_to_fit();
    }
    log.messages.shrink_to_fit();
    log
}

/// What one line was rebuilt to.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rebuilt {
    pub scans: usize,
    pub placements: usize,
    pub bins_closed: usize,
    /// Placements read but not replayed, into a cage that rests on lost records
    /// (`--accept-loss`): those parcels left the queue with their cage.
    pub blind: usize,
}

/// Replays `logs` (oldest first) into `lines` (line K at index K-1). Returns what each line
/// did, as events for the service's statistics (they are not logged again), and a count.
/// A chain with a [`Gap`] is refused ([`ResumeError::Lost`]) unless `accept_loss`; then the
/// loss is returned with the lines rebuilt as the module doc says.
pub fn rebuild(
    lines: &mut [Line],
    logs: &[LogContents],
    accept_loss: bool,
) -> Result<Resumed, ResumeError> {
    let loss = losses(logs);
    if !loss.is_empty() && !accept_loss {
        return Err(ResumeError::Lost(loss));
    }
    let mut events: Vec<Vec<Event>> = lines.iter().map(|_| Vec::new()).collect();
    let mut counts = vec![Rebuilt::default(); lines.len()];
    // Lines whose open bin may hold parcels the log lost (a gap since its last close). Only
    // with `accept_loss`: without it a gap was refused above.
    let mut tainted: Vec<bool> = vec![false; lines.len()];
    // Tainted lines placing into a cage whose lost contents a placement rests on.
    let mut blind: Vec<bool> = vec![false; lines.len()];
    for log in logs {
        let has_scans = log.messages.iter().any(|m| m.kind() == Some(Topic::Scan));
        let mut numbering = Numbering::default();
        for (index, m) in log.messages.iter().enumerate() {
            if numbering.gap_before(m).is_some() {
                tainted.iter_mut().for_each(|t| *t = true);
            }
            let Some(k) = m.line() else { continue };
            let Some(kind @ (Topic::Scan | Topic::Decision | Topic::Bin | Topic::Mode)) = m.kind()
            else {
                continue;
            };
            if kind == Topic::Decision && !has_scans {
                return Err(ResumeError::NoScans {
                    file: log.file.clone(),
                });
            }
            let served = lines.len();
            let Some(line) = lines.get_mut((k as usize).wrapping_sub(1)) else {
                return Err(ResumeError::UnknownLine {
                    file: log.file.clone(),
                    line: k,
                    served,
                });
            };
            let fail = |cause: ReplayCause| ResumeError::Replay {
                file: log.file.clone(),
                index,
                topic: m.topic.clone(),
                cause,
            };
            let parse_err = |source: serde_json::Error| {
                fail(ReplayCause::NotJson {
                    kind: kind.name().to_string(),
                    source,
                })
            };
            let i = (k - 1) as usize;
            match kind {
                Topic::Scan => {
                    #[derive(serde::Deserialize)]
                    struct Scanned {
                        parcel: QueueEntry,
                        weight_kg: Option<f32>,
                    }
                    let s: Scanned = serde_json::from_slice(&m.data).map_err(parse_err)?;
                    line.scan(parcel_of(s.parcel, s.weight_kg))
                        .map_err(|e| fail(e.into()))?;
                    counts[i].scans += 1;
                }
                Topic::Decision => {
                    let d: DecisionRecord = serde_json::from_slice(&m.data).map_err(parse_err)?;
                    let Some(p) = d.placement else { continue };
                    if tainted[i] && !line.queue().any(|q| q.id == d.parcel.id) {
                        // Its scan was lost: the placement's record has its size.
                        line.scan(parcel_of(d.parcel.clone(), None))
                            .map_err(|e| fail(e.into()))?;
                        counts[i].scans += 1;
                    }
                    if blind[i] {
                        // Into a cage the log cannot rebuild: off the conveyor, not planned.
                        line.forget(&d.parcel.id);
                        counts[i].blind += 1;
                        continue;
                    }
                    match line.placed(&d.parcel.id, p.x, p.y, Some(p.z), p.orientation) {
                        Ok(e) => {
                            events[i].push(e);
                            counts[i].placements += 1;
                        }
                        Err(_) if tainted[i] => {
                            // It rests on what the log lost (or a lost bin close came before
                            // it): this cage cannot be rebuilt. Until its close is read, its
                            // placements leave the queue.
                            blind[i] = true;
                            line.forget(&d.parcel.id);
                            counts[i].blind += 1;
                        }
                        Err(e) => return Err(fail(ReplayCause::Placed(e))),
                    }
                }
                Topic::Bin => {
                    let b: BinSummary = serde_json::from_slice(&m.data).map_err(parse_err)?;
                    events[i].push(line.close_bin(&b.reason));
                    counts[i].bins_closed += 1;
                    tainted[i] = false;
                    blind[i] = false;
                }
                _ => {
                    let c: ModeChange = serde_json::from_slice(&m.data).map_err(parse_err)?;
                    if let Some(e) = line.set_mode(c.to, &c.by) {
                        events[i].push(e);
                    }
                }
            }
        }
        // A gap at the log's end: every open bin may hold what it lost.
        if loss.ends_short(&log.file) {
            tainted.iter_mut().for_each(|t| *t = true);
        }
    }
    for (i, line) in lines.iter_mut().enumerate() {
        let named = loss.lines.get(&(i as u32 + 1));
        for id in named
            .iter()
            .flat_map(|l| l.placements.iter().chain(&l.unknown))
        {
            line.forget(id);
        }
        // A gap since the open bin's last close (`blind` is only ever set with `tainted`):
        // it may hold parcels the log lost.
        if tainted[i] && (named.is_some() || counts[i].scans > 0) {
            events[i].push(line.close_bin(LOST_CAGE));
            counts[i].bins_closed += 1;
        }
    }
    Ok(Resumed {
        events,
        counts,
        loss,
    })
}

/// What [`rebuild`] did: each line's events (for the service's statistics; they are not
/// logged again), its counts, and what the logs lost (empty unless `accept_loss`).
#[derive(Debug)]
pub struct Resumed {
    pub events: Vec<Vec<Event>>,
    pub counts: Vec<Rebuilt>,
    pub loss: Loss,
}

/// Why a resume with `--accept-loss` closed a line's bin.
pub const LOST_CAGE: &str = "records lost: the cage may hold parcels the log does not; a new cage";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parcel::Dims;
    use crate::planner::Budget;
    use crate::record::{Recorder, read_bytes};

    fn line() -> Line {
        crate::line::tests::line(Vec::new())
    }

    /// One fresh line rebuilt from one log: the line, and what the rebuild said.
    fn rebuild_one(log: LogContents, accept_loss: bool) -> (Line, Result<Resumed, ResumeError>) {
        let mut l = line();
        let r = rebuild(std::slice::from_mut(&mut l), &[log], accept_loss);
        (l, r)
    }

    /// A service's log of 20 scans (all in the first chunk) and 15 placements, flushed (a
    /// chunk finished) after every 5: the bytes, and where each chunk ends.
    fn log_of_three_chunks(dir: &Path) -> (Vec<u8>, Vec<u64>) {
        let path = dir.join("one.mcap");
        let mut r = Recorder::create(&path, &serde_json::json!({}), 1.0).unwrap();
        let mut l = line();
        let mut t = 0u64;
        for i in 0..20 {
            let mut p = Parcel::new(0, Dims::new(2 + (i % 3) as u16, 2, 2));
            p.id = format!("p{i}");
            let e = l.scan(p).unwrap();
            t += 1_000_000;
            r.scan(1, &e, None, t).unwrap();
        }
        let mut ends = Vec::new();
        for k in 0..15 {
            let (d, _) = l.plan(&Budget::default()).unwrap();
            let p = d.placement.unwrap();
            let id = l.front_id().unwrap().to_string();
            let e = l.placed(&id, p.x, p.y, Some(p.z), p.orientation).unwrap();
            t += 1_000_000;
            r.record(&e, l.bin(), l.bin_index(), t).unwrap();
            if k % 5 == 4 {
                r.flush().unwrap();
                ends.push(std::fs::metadata(&path).unwrap().len());
            }
        }
        drop(r);
        (std::fs::read(&path).unwrap(), ends)
    }

    #[test]
    fn a_flipped_byte_in_a_middle_chunk_is_refused_naming_the_parcels_and_accepted_with_them_accounted_for()
     {
        let dir = tempfile::tempdir().unwrap();
        let (mut bytes, ends) = log_of_three_chunks(dir.path());
        let intact = read_bytes(&bytes, "one.mcap".into()).unwrap();
        assert!(gaps(&intact).is_empty());
        let mut l = line();
        let Resumed { counts, loss, .. } =
            rebuild(std::slice::from_mut(&mut l), &[intact], false).unwrap();
        assert!(loss.is_empty());
        assert_eq!((counts[0].scans, counts[0].placements), (20, 15));

        // One byte in the middle of the second chunk (placements 6 to 10).
        let mid = ((ends[0] + ends[1]) / 2) as usize;
        bytes[mid] ^= 0x40;
        let damaged = read_bytes(&bytes, "one.mcap".into()).unwrap();
        assert_eq!(gaps(&damaged).len(), 1);
        let mut l = line();
        let err = rebuild(
            std::slice::from_mut(&mut l),
            std::slice::from_ref(&damaged),
            false,
        )
        .unwrap_err();
        let text = err.to_string();
        let ResumeError::Lost(loss) = &err else {
            panic!("{text}")
        };
        assert_eq!(
            loss.lines[&1].placements,
            ["p5", "p6", "p7", "p8", "p9"],
            "{text}"
        );
        assert!(
            text.contains("messages lost") && text.contains("damaged bytes"),
            "{text}"
        );
        assert!(
            text.contains("placements unreadable: p5, p6, p7, p8, p9"),
            "{text}"
        );
        assert!(text.contains("--accept-loss"), "{text}");

        // --accept-loss: the five are off the queue (a re-scan is refused), and the cage that
        // holds them is closed, so nothing is planned onto them.
        let mut l = line();
        let Resumed {
            events,
            counts,
            loss,
        } = rebuild(std::slice::from_mut(&mut l), &[damaged], true).unwrap();
        assert!(!loss.is_empty());
        assert_eq!(counts[0].placements, 10);
        assert_eq!(counts[0].bins_closed, 1);
        assert!(
            events[0].iter().any(
                |e| matches!(e, Event::BinClosed(b) if b.reason == LOST_CAGE && b.items == 10)
            )
        );
        assert!(l.bin().boxes().is_empty());
        let queued: Vec<&str> = l.queue().map(|p| p.id.as_str()).collect();
        assert_eq!(queued, ["p15", "p16", "p17", "p18", "p19"]);
        let mut again = Parcel::new(0, Dims::new(2, 2, 2));
        again.id = "p7".into();
        assert!(
            l.scan(again).is_err(),
            "a parcel in the lost chunk is not scanned twice"
        );
    }

    /// The severe case: the last chunk of a finished log (placements p10 to p14) damaged.
    /// No message after it shows a gap; the end record's count does.
    #[test]
    fn a_flipped_byte_in_the_last_chunk_is_refused_by_the_end_records_count() {
        let dir = tempfile::tempdir().unwrap();
        let (mut bytes, ends) = log_of_three_chunks(dir.path());
        let intact = read_bytes(&bytes, "one.mcap".into()).unwrap();
        let n = intact.messages.len() as u32;
        assert_eq!(intact.declared, Some(n));
        bytes[((ends[1] + ends[2]) / 2) as usize] ^= 0x40;
        let damaged = read_bytes(&bytes, "one.mcap".into()).unwrap();
        let g = gaps(&damaged);
        assert_eq!(g.len(), 1, "{g:?}");
        assert!(g[0].at_end() && g[0].missing.end == n, "{g:?}");
        let err = rebuild_one(damaged.clone(), false).1.unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, ResumeError::Lost(_)), "{text}");
        assert!(
            text.contains("at the log's end") && text.contains("damaged bytes"),
            "{text}"
        );
        assert!(
            text.contains("p10") && text.contains("p14") && text.contains("p19"),
            "{text}"
        );
        assert!(text.contains("--accept-loss"), "{text}");

        // --accept-loss: the open bin, which holds p10 to p14 for real, is closed; what the
        // log cannot place is off the queue.
        let (l, r) = rebuild_one(damaged, true);
        let Resumed { counts, .. } = r.unwrap();
        assert_eq!(counts[0].placements, 10);
        assert!(l.bin().boxes().is_empty());
        assert_eq!(l.queue().count(), 0);
    }

    /// A log cut off by a crash inside its last chunk (the flush in progress): named with its
    /// bytes and times, and rebuilt from what was on disk whole, as the unflushed window is.
    #[test]
    fn a_torn_last_chunk_is_named_with_its_bytes_and_times() {
        let dir = tempfile::tempdir().unwrap();
        let (bytes, ends) = log_of_three_chunks(dir.path());
        let cut = ((ends[1] + ends[2]) / 2) as usize;
        let torn = read_bytes(&bytes[..cut], "one.mcap".into()).unwrap();
        let t = torn.torn.clone().expect("cut inside a chunk");
        assert_eq!(t.range, ends[1]..cut as u64);
        assert!(t.start_ns.is_some() && t.end_ns >= t.start_ns, "{t:?}");
        // Cut at a chunk's end instead: nothing torn.
        let clean = read_bytes(&bytes[..ends[1] as usize], "one.mcap".into()).unwrap();
        assert_eq!(clean.torn, None);

        let Resumed { counts, loss, .. } = rebuild_one(torn, false).1.unwrap();
        assert!(loss.is_empty());
        assert_eq!(counts[0].placements, 10);
        let said = loss.torn_report();
        assert!(
            said.contains(&format!("bytes {}..{cut}", ends[1])),
            "{said}"
        );
        assert!(said.contains("never on disk whole"), "{said}");
    }

    #[test]
    fn a_cyclic_resume_chain_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
        for (me, prev) in [(&a, &b), (&b, &a)] {
            let cfg = serde_json::json!({"resumed_from": prev.display().to_string()});
            let r = Recorder::create(me, &cfg, 1.0).unwrap();
            drop(r);
        }
        let err = chain(&a).unwrap_err();
        assert!(matches!(err, ResumeError::Cycle { .. }), "{err}");
        assert!(err.to_string().contains("comes back to itself"), "{err}");
    }
}
