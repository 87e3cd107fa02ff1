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
use crate::record::{LogContents, RecordError, read_log};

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

/// What the logs of a resume lost, and which parcels that touches.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loss {
    pub gaps: Vec<Gap>,
    /// The byte ranges the reader skipped as damaged, per file.
    pub damaged: Vec<(String, std::ops::Range<u64>, String)>,
    /// Per line (1-based): what is unreadable of its parcels.
    pub lines: BTreeMap<u32, LineLoss>,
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
    pub fn is_empty(&self) -> bool {
        self.gaps.is_empty()
    }
}

impl std::fmt::Display for Loss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let secs = |ns: u64| ns as f64 / 1e9;
        for g in &self.gaps {
            write!(
                f,
                "{}: {} messages lost (sequence {}..{})",
                g.file,
                g.missing.len(),
                g.missing.start,
                g.missing.end
            )?;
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

/// The gaps in a log's message numbers. The first message of a log is number 0.
pub fn gaps(log: &LogContents) -> Vec<Gap> {
    let mut out = Vec::new();
    let mut expect = 0u32;
    let mut after = None;
    for m in &log.messages {
        if m.sequence > expect {
            out.push(Gap {
                file: log.file.clone(),
                missing: expect..m.sequence,
                after_ns: after,
                before_ns: Some(m.log_time),
            });
        }
        expect = expect.max(m.sequence.wrapping_add(1));
        after = Some(m.log_time);
    }
    out
}

/// A scan, a placement or a queue listing of one message, as the loss analysis reads it.
fn ids_of(m: &crate::record::LogMessage) -> Option<(u32, &'static str, Vec<String>)> {
    let k = m.line()?;
    let v = m.json()?;
    let id = |e: &serde_json::Value| e["id"].as_str().map(str::to_string);
    match m.kind() {
        "scan" => Some((k, "scan", id(&v["parcel"]).into_iter().collect())),
        "decision" => {
            let mut ids: Vec<String> = id(&v["parcel"]).into_iter().collect();
            if v["placement"].is_null() {
                ids.clear();
            }
            let queue: Vec<String> = v["queue"]
                .as_array()
                .map(|q| q.iter().filter_map(id).collect())
                .unwrap_or_default();
            // The placed parcel first, then what was queued behind it.
            ids.extend(queue);
            Some((k, "decision", ids))
        }
        _ => None,
    }
}

/// What `logs` (oldest first) lost, and the parcels of each line that touches.
pub fn losses(logs: &[LogContents]) -> Loss {
    let mut loss = Loss::default();
    for log in logs {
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
    // Walk every message in order, with each gap as a point between two of them.
    struct Seen {
        scanned: Vec<String>,
        scanned_set: HashSet<String>,
        placed: HashSet<String>,
        mentioned_after: HashSet<String>,
        /// Scanned before the last gap and not placed then.
        pending: Vec<String>,
        placed_after_gap: bool,
        gapped: bool,
    }
    let mut lines: BTreeMap<u32, Seen> = BTreeMap::new();
    let mut scans_lost: BTreeMap<u32, BTreeSet<String>> = BTreeMap::new();
    let mut overtaken: BTreeMap<u32, BTreeSet<String>> = BTreeMap::new();
    // Whether a gap came before the message at hand (a line first heard of after one has
    // lost its beginning).
    let mut passed = false;
    for log in logs {
        let log_gaps = gaps(log);
        let mut next_gap = log_gaps.iter().peekable();
        for m in &log.messages {
            while next_gap.next_if(|g| g.missing.end <= m.sequence).is_some() {
                passed = true;
                for s in lines.values_mut() {
                    s.pending = s
                        .scanned
                        .iter()
                        .filter(|id| !s.placed.contains(*id))
                        .cloned()
                        .collect();
                    s.gapped = true;
                    s.placed_after_gap = false;
                    s.mentioned_after.clear();
                }
            }
            let Some((k, kind, ids)) = ids_of(m) else {
                continue;
            };
            let s = lines.entry(k).or_insert_with(|| Seen {
                scanned: Vec::new(),
                scanned_set: HashSet::new(),
                placed: HashSet::new(),
                mentioned_after: HashSet::new(),
                pending: Vec::new(),
                placed_after_gap: false,
                gapped: passed,
            });
            if kind == "scan" {
                for id in ids {
                    if s.scanned_set.insert(id.clone()) {
                        s.scanned.push(id);
                    }
                }
                continue;
            }
            let placed = m.json().is_some_and(|v| !v["placement"].is_null());
            for (i, id) in ids.iter().enumerate() {
                if !s.scanned_set.contains(id) && s.gapped {
                    scans_lost.entry(k).or_default().insert(id.clone());
                }
                s.mentioned_after.insert(id.clone());
                if i == 0 && placed {
                    s.placed.insert(id.clone());
                }
            }
            if placed && s.gapped {
                s.placed_after_gap = true;
                // FIFO: a parcel scanned before this one and still pending, not in this
                // decision's queue, was placed (or refused) in the lost messages.
                let me = &ids[0];
                if let Some(pos) = s.pending.iter().position(|p| p == me) {
                    for id in &s.pending[..pos] {
                        if !s.placed.contains(id) && !s.mentioned_after.contains(id) {
                            overtaken.entry(k).or_default().insert(id.clone());
                        }
                    }
                }
            }
        }
    }
    for (k, s) in &lines {
        let mut l = LineLoss {
            scans: scans_lost
                .remove(k)
                .unwrap_or_default()
                .into_iter()
                .collect(),
            placements: overtaken
                .remove(k)
                .unwrap_or_default()
                .into_iter()
                .collect(),
            unknown: Vec::new(),
        };
        if s.gapped && !s.placed_after_gap {
            l.unknown = s
                .pending
                .iter()
                .filter(|id| !s.placed.contains(*id) && !s.mentioned_after.contains(*id))
                .cloned()
                .collect();
        }
        if l != LineLoss::default() {
            loss.lines.insert(*k, l);
        }
    }
    loss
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
    #[error("the placement does not replay (was the log written for another cage or setting?)")]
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
    let mut logs = vec![read_log(path)?];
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
        logs.push(read_log(&prev)?);
    }
    logs.reverse();
    Ok(logs)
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
    // Lines whose open bin may hold parcels the log lost (a gap since its last close).
    let mut tainted: Vec<bool> = vec![false; lines.len()];
    // Lines placing into a cage whose lost contents a placement rests on.
    let mut blind: Vec<bool> = vec![false; lines.len()];
    for log in logs {
        let has_scans = log.messages.iter().any(|m| m.kind() == "scan");
        let mut expect = 0u32;
        for (index, m) in log.messages.iter().enumerate() {
            if m.sequence > expect {
                tainted.iter_mut().for_each(|t| *t = true);
            }
            expect = expect.max(m.sequence.wrapping_add(1));
            let Some(k) = m.line() else { continue };
            let kind = m.kind();
            if !matches!(kind, "scan" | "decision" | "bin" | "mode") {
                continue;
            }
            if kind == "decision" && !has_scans {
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
                    kind: kind.to_string(),
                    source,
                })
            };
            let i = (k - 1) as usize;
            match kind {
                "scan" => {
                    #[derive(serde::Deserialize)]
                    struct Scanned {
                        parcel: QueueEntry,
                        weight_kg: Option<f32>,
                    }
                    let s: Scanned = serde_json::from_slice(&m.data).map_err(parse_err)?;
                    let mut p = Parcel::new(0, s.parcel.dims);
                    p.id = s.parcel.id;
                    p.grasp = s.parcel.grasp;
                    p.weight_kg = s.weight_kg;
                    line.scan(p).map_err(|e| fail(e.into()))?;
                    counts[i].scans += 1;
                }
                "decision" => {
                    let d: DecisionRecord = serde_json::from_slice(&m.data).map_err(parse_err)?;
                    let Some(p) = d.placement else { continue };
                    let queued = line.queue().any(|q| q.id == d.parcel.id);
                    if !queued && accept_loss && tainted[i] {
                        // Its scan was lost: the placement's record has its size.
                        let mut q = Parcel::new(0, d.parcel.dims);
                        q.id = d.parcel.id.clone();
                        q.grasp = d.parcel.grasp;
                        line.scan(q).map_err(|e| fail(e.into()))?;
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
                        Err(_) if accept_loss && tainted[i] => {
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
                "bin" => {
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
    }
    if !loss.is_empty() {
        for (i, line) in lines.iter_mut().enumerate() {
            let Some(l) = loss.lines.get(&(i as u32 + 1)) else {
                continue;
            };
            for id in l.placements.iter().chain(&l.unknown) {
                line.forget(id);
            }
        }
        for (i, line) in lines.iter_mut().enumerate() {
            // A gap since the open bin's last close: it may hold parcels the log lost.
            let named = loss.lines.contains_key(&(i as u32 + 1));
            if (tainted[i] || blind[i]) && (named || counts[i].scans > 0) {
                events[i].push(line.close_bin(LOST_CAGE));
                counts[i].bins_closed += 1;
            }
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
    use crate::line::{LineConfig, Mode, VecSource};
    use crate::packing::{BinSpec, PackConfig};
    use crate::parcel::Dims;
    use crate::planner::{Budget, Greedy, Planner};
    use crate::policy::{Heuristic, HeuristicKind};
    use crate::record::{Recorder, read_bytes};
    use std::sync::Arc;

    fn line() -> Line {
        let pack = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let greedy = || -> Box<dyn Planner> {
            Box::new(Greedy::new(
                Heuristic::new(HeuristicKind::FirstFit, 0, vec![]),
                pack,
            ))
        };
        Line::new(
            LineConfig {
                id: 1,
                name: "line 1".into(),
                pack,
                lookahead: 4,
                budget: Budget::default(),
                alpha_window: 3,
                alpha: crate::planner::AlphaMode::Calibrated,
            },
            Box::new(VecSource::new(Vec::new())),
            greedy(),
            greedy(),
            Mode::Prod,
            Arc::new(crate::data::ItemTypes::from_parcels(&[], 1)),
        )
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
