//! Reading packline logs: every message that can be read, where reading stopped and why, a
//! replay cursor that seeks by time and steps both ways, and `--recover` (what `inspect` prints
//! is [`super::summary`]'s).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use super::scan::{Damage, MAGIC, OP_HEADER, Scan};
use super::{RecordError, Topic};
use crate::parcel::{Dims, Parcel};

/// One message of a log.
#[derive(Clone, Debug, PartialEq)]
pub struct LogMessage {
    pub topic: String,
    pub schema: String,
    pub log_time: u64,
    /// The writer numbers every message of a log in order (0, 1, 2, ...), whatever its
    /// channel: a run of numbers no intact chunk holds is messages lost in the middle.
    pub sequence: u32,
    pub data: Vec<u8>,
}

/// The line a `/line/K/...` topic belongs to.
pub(super) fn line_of(topic: &str) -> Option<u32> {
    topic
        .strip_prefix("/line/")?
        .split('/')
        .next()?
        .parse()
        .ok()
}

impl LogMessage {
    /// The line a `/line/K/...` topic belongs to.
    pub fn line(&self) -> Option<u32> {
        line_of(&self.topic)
    }
    /// Which of packline's topics it is on ([`Topic`]); `None` for another's.
    pub fn kind(&self) -> Option<Topic> {
        Topic::of(&self.topic)
    }
    pub fn json(&self) -> Option<serde_json::Value> {
        serde_json::from_slice(&self.data).ok()
    }
}

/// Where and why reading stopped before the end of a well-formed file.
#[derive(Clone, Debug, PartialEq)]
pub struct Stop {
    /// Byte offset of the first record that could not be read.
    pub offset: u64,
    pub reason: String,
}

/// Everything that could be read from a log.
#[derive(Clone, Debug, Default)]
pub struct LogContents {
    pub file: String,
    pub size: u64,
    /// Messages in file order.
    pub messages: Vec<LogMessage>,
    /// Schema name and JSON schema text, by schema name.
    pub schemas: BTreeMap<String, Vec<u8>>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Whether the file ends with a footer (it was finished, not cut off) and nothing in it is
    /// damaged.
    pub complete: bool,
    /// Where a file cut off (by a crash) stops.
    pub stopped: Option<Stop>,
    /// Byte ranges skipped as damaged, each with why.
    pub damaged: Vec<Damage>,
    /// The messages a finished log says it holds: its end record ([`super::writer::END_RECORD`]),
    /// else its summary's statistics (which a damaged last chunk leaves readable where the
    /// reader's search for the next good record steps over the end record). `None` for a log
    /// cut off by a crash.
    pub declared: Option<u32>,
    /// A log cut off inside a chunk: the flush in progress at the crash. Its messages were not
    /// on disk whole, and are named where the log is read for a resume.
    pub torn: Option<Torn>,
}

/// The chunk a crash cut: its bytes in the file, and the log times its header gives, when the
/// cut left the header.
#[derive(Clone, Debug, PartialEq)]
pub struct Torn {
    pub range: std::ops::Range<u64>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
}

impl LogContents {
    /// The run's configuration the recorder wrote (`packline` metadata, `config`): the bin and
    /// packing settings, and the command's own (planner, trials, forecast, ...). None where the
    /// log has none or it is not JSON.
    pub fn config(&self) -> Option<serde_json::Value> {
        self.metadata
            .iter()
            .find(|(n, _)| n == "packline")
            .and_then(|(_, m)| m.get("config"))
            .and_then(|s| serde_json::from_str(s).ok())
    }
}

/// Reads what can be read of a log. Errors only when the file cannot be opened or is not MCAP
/// at all; a truncated file gives its readable part and [`LogContents::stopped`], a damaged one
/// every intact chunk and [`LogContents::damaged`] (see [`super::scan`]).
pub fn read_log(path: &Path) -> Result<LogContents, RecordError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        file: file.clone(),
        source,
    })?;
    read_bytes(&bytes, file)
}

/// [`read_log`] on a log's bytes; `file` names it in messages.
pub fn read_bytes(bytes: &[u8], file: String) -> Result<LogContents, RecordError> {
    // A damaged leading magic is damage, not another kind of file, where the header record
    // follows it or the file ends with the closing magic.
    let magic = bytes.get(..MAGIC.len()) == Some(MAGIC);
    let header = bytes.get(MAGIC.len()) == Some(&OP_HEADER);
    if bytes.len() < MAGIC.len() || !(magic || header || bytes.ends_with(MAGIC)) {
        return Err(RecordError::NotMcap { file });
    }
    let scan = Scan::of(bytes);
    let mut out = LogContents {
        file,
        size: bytes.len() as u64,
        complete: scan.footer && scan.damaged.is_empty() && scan.truncated.is_none(),
        stopped: scan
            .truncated
            .map(|(offset, reason)| Stop { offset, reason }),
        damaged: scan.damaged,
        metadata: scan.metadata,
        ..Default::default()
    };
    out.declared = out
        .metadata
        .iter()
        .rev()
        .find(|(n, _)| n == super::writer::END_RECORD)
        .and_then(|(_, m)| m.get("messages")?.parse().ok())
        .or(scan.statistics_messages.and_then(|n| u32::try_from(n).ok()));
    if let Some(stop) = &out.stopped
        && bytes.get(stop.offset as usize) == Some(&super::scan::OP_CHUNK)
    {
        // A chunk record: opcode, length, then its first and last message's log times.
        let at = stop.offset as usize;
        let u64_at = |k: usize| {
            bytes
                .get(at + k..at + k + 8)
                .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
        };
        out.torn = Some(Torn {
            range: stop.offset..bytes.len() as u64,
            start_ns: u64_at(9),
            end_ns: u64_at(17),
        });
    }
    for sc in scan.schemas.values() {
        out.schemas.insert(sc.name.clone(), sc.data.clone());
    }
    let mut orphans = 0usize;
    for m in scan.messages {
        // A message whose channel record was lost cannot be told apart: it is not kept.
        let Some(ch) = scan.channels.get(&m.channel_id) else {
            orphans += 1;
            continue;
        };
        let schema = scan
            .schemas
            .get(&ch.schema_id)
            .map(|s| s.name.clone())
            .unwrap_or_default();
        out.messages.push(LogMessage {
            topic: ch.topic.clone(),
            schema,
            log_time: m.log_time,
            sequence: m.sequence,
            data: m.data,
        });
    }
    if orphans > 0 {
        out.damaged.push(Damage {
            range: 0..0,
            reason: format!("{orphans} messages of channels whose records were lost"),
        });
        out.complete = false;
    }
    Ok(out)
}

/// Where each frame's origin stands in its parent, by the last `/tf` transform of the log.
pub fn frames(c: &LogContents) -> BTreeMap<String, [f64; 3]> {
    let mut out = BTreeMap::new();
    for m in c.messages.iter().filter(|m| m.topic == "/tf") {
        let Ok(v) = serde_json::from_slice::<serde_json::Value>(&m.data) else {
            continue;
        };
        let (Some(child), Some(t)) = (v["child_frame_id"].as_str(), v.get("translation")) else {
            continue;
        };
        let at = |k: &str| t[k].as_f64().unwrap_or(f64::NAN);
        out.insert(child.to_string(), [at("x"), at("y"), at("z")]);
    }
    out
}

/// Writes a clean, indexed copy of what could be read.
pub fn recover(c: &LogContents, out: &Path) -> Result<usize, RecordError> {
    let file = out.display().to_string();
    let err = |source: mcap::McapError| RecordError::Mcap {
        file: file.clone(),
        source,
    };
    let f = std::fs::File::create(out).map_err(|source| RecordError::Io {
        file: file.clone(),
        source,
    })?;
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .library(format!(
            "packline {} (recovered)",
            env!("CARGO_PKG_VERSION")
        ))
        .create(std::io::BufWriter::new(f))
        .map_err(err)?;
    let mut schema_ids: HashMap<String, u16> = HashMap::new();
    for (name, text) in &c.schemas {
        schema_ids.insert(
            name.clone(),
            w.add_schema(name, "jsonschema", text).map_err(err)?,
        );
    }
    let mut channel_ids: HashMap<String, u16> = HashMap::new();
    for (name, meta) in &c.metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.clone(),
            metadata: meta.clone(),
        })
        .map_err(err)?;
    }
    for (i, m) in c.messages.iter().enumerate() {
        let id = match channel_ids.get(&m.topic) {
            Some(&id) => id,
            None => {
                let schema = schema_ids.get(&m.schema).copied().unwrap_or(0);
                let id = w
                    .add_channel(schema, &m.topic, "json", &BTreeMap::new())
                    .map_err(err)?;
                channel_ids.insert(m.topic.clone(), id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: i as u32,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        w.write_to_known_channel(&header, &m.data).map_err(err)?;
    }
    w.finish().map_err(err)?;
    Ok(c.messages.len())
}

/// The parcels line `line` saw, in order, from its decision messages.
pub fn parcels_of_line(c: &LogContents, line: u32) -> Vec<Parcel> {
    let mut out = Vec::new();
    for m in c
        .messages
        .iter()
        .filter(|m| m.line() == Some(line) && m.kind() == Some(Topic::Decision))
    {
        let Some(v) = m.json() else { continue };
        let p = &v["parcel"];
        let dims = &p["dims"];
        let edge = |k: &str| {
            dims[k]
                .as_u64()
                .filter(|&v| (1..=u16::MAX as u64).contains(&v))
                .map(|v| v as u16)
        };
        let (Some(l), Some(w), Some(h)) = (edge("l"), edge("w"), edge("h")) else {
            continue;
        };
        let mut parcel = Parcel::new(out.len() as u32, Dims::new(l, w, h));
        parcel.id = p["id"].as_str().unwrap_or_default().to_string();
        if let Some(g) = p["grasp"].as_array()
            && let (Some(x), Some(y)) = (
                g.first().and_then(|v| v.as_f64()),
                g.get(1).and_then(|v| v.as_f64()),
            )
        {
            parcel.grasp = Some([x as f32, y as f32]);
        }
        parcel.origin = crate::parcel::Origin {
            file: c.file.clone(),
            line: 0,
        };
        out.push(parcel);
    }
    out
}

/// A cursor over a log's messages for the console: seek by time, step by message both ways.
#[derive(Clone, Debug)]
pub struct Replay {
    /// Messages sorted by log time (file order among equal times).
    pub messages: Vec<LogMessage>,
    /// Index of the next message to show; `0..=len`.
    pub cursor: usize,
}

impl Replay {
    pub fn new(mut messages: Vec<LogMessage>) -> Self {
        messages.sort_by_key(|m| m.log_time);
        Replay {
            messages,
            cursor: 0,
        }
    }

    /// Moves so that the next message is the first at or after `t`.
    pub fn seek_time(&mut self, t: u64) {
        self.cursor = self.messages.partition_point(|m| m.log_time < t);
    }

    /// The next message, moving forward.
    pub fn step_forward(&mut self) -> Option<&LogMessage> {
        let m = self.messages.get(self.cursor)?;
        self.cursor += 1;
        Some(m)
    }

    /// The previous message, moving back.
    pub fn step_back(&mut self) -> Option<&LogMessage> {
        if self.cursor == 0 {
            return None;
        }
        self.cursor -= 1;
        self.messages.get(self.cursor)
    }

    /// Moves forward to just past the next message for which `pick` holds.
    pub fn forward_to(&mut self, pick: impl Fn(&LogMessage) -> bool) -> Option<&LogMessage> {
        let i = self.messages[self.cursor..].iter().position(pick)? + self.cursor;
        self.cursor = i + 1;
        self.messages.get(i)
    }

    /// Moves back to the previous message (before the cursor's last one) for which `pick` holds.
    pub fn back_to(&mut self, pick: impl Fn(&LogMessage) -> bool) -> Option<&LogMessage> {
        let upto = self.cursor.saturating_sub(1);
        let i = self.messages[..upto].iter().rposition(pick)?;
        self.cursor = i + 1;
        self.messages.get(i)
    }

    pub fn time_span(&self) -> Option<(u64, u64)> {
        Some((
            self.messages.first()?.log_time,
            self.messages.last()?.log_time,
        ))
    }
}
