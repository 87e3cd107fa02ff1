//! `packline serve --resume LOG`: a service restarted after a crash rebuilds every line from
//! the log the last one left, so the cage that physically holds parcels is not planned into as
//! if it were empty.
//!
//! The log holds every scan (`/line/K/scan`), every placement (`/line/K/decision`), every
//! closed bin (`/line/K/bin`) and every mode switch (`/line/K/mode`). They are replayed in log
//! order through the line's own `scan`, `placed`, `close_bin` and `set_mode`, so each
//! placement is checked again as when it was made: a log from another cage size is refused,
//! not trusted. A log that was itself a resume names its predecessor (`resumed_from` in its
//! `packline` metadata), and the chain is read oldest first. A log cut short by the crash is
//! read up to its last complete chunk (the service flushes at least every 2 s).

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
    let mut logs = vec![read_log(path)?];
    while let Some(prev) = predecessor(logs.last().expect("one log at least")) {
        if logs.len() > 1000 {
            break;
        }
        if !prev.exists() {
            return Err(ResumeError::MissingPredecessor {
                file: logs.last().expect("one log").file.clone(),
                predecessor: prev.display().to_string(),
            });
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
}

/// Replays `logs` (oldest first) into `lines` (line K at index K-1). Returns what each line
/// did, as events for the service's statistics (they are not logged again), and a count.
pub fn rebuild(
    lines: &mut [Line],
    logs: &[LogContents],
) -> Result<(Vec<Vec<Event>>, Vec<Rebuilt>), ResumeError> {
    let mut events: Vec<Vec<Event>> = lines.iter().map(|_| Vec::new()).collect();
    let mut counts = vec![Rebuilt::default(); lines.len()];
    for log in logs {
        let has_scans = log.messages.iter().any(|m| m.kind() == "scan");
        for (index, m) in log.messages.iter().enumerate() {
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
                    let e = line
                        .placed(&d.parcel.id, p.x, p.y, Some(p.z), p.orientation)
                        .map_err(|e| fail(ReplayCause::Placed(e)))?;
                    events[i].push(e);
                    counts[i].placements += 1;
                }
                "bin" => {
                    let b: BinSummary = serde_json::from_slice(&m.data).map_err(parse_err)?;
                    events[i].push(line.close_bin(&b.reason));
                    counts[i].bins_closed += 1;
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
    Ok((events, counts))
}
