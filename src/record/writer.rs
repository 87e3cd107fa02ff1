//! The crash-safe MCAP writer: a chunk is finished (and the file flushed) at every bin close and
//! at least every `flush_every`, so after a crash everything up to the last flush can be read.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::telemetry::{self, Message, Telemetry};
use super::{RecordError, SCHEMAS, Topic};
use crate::line::Event;
use crate::packing::Bin;

/// Where `topic`'s schema is in [`SCHEMAS`] (found by its name).
fn schema_index(topic: Topic) -> usize {
    SCHEMAS
        .iter()
        .position(|(n, _)| *n == topic.schema())
        .expect("every topic's schema is in SCHEMAS (the test in topic.rs)")
}

/// The name of the metadata record a finished log ends with: `messages`, the count of messages
/// the writer numbered (0 to count − 1).
pub const END_RECORD: &str = "packline-end";

/// Writes the telemetry of one or more lines to an MCAP file.
pub struct Recorder {
    w: Option<mcap::Writer<BufWriter<File>>>,
    /// The log's file again, for `fsync` ([`Recorder::sync`]).
    file: File,
    path: PathBuf,
    schema_ids: [u16; SCHEMAS.len()],
    channels: HashMap<(u32, Topic), u16>,
    /// The messages each event gives (shared with the live view).
    telemetry: Telemetry,
    log_channel: u16,
    seq: u32,
    last_flush: Instant,
    flush_every: Duration,
    /// Messages written since the last flush.
    dirty: bool,
}

impl Recorder {
    /// Creates the file and writes the metadata record (`packline`: version and `config`).
    pub fn create(
        path: &Path,
        config: &serde_json::Value,
        cell_cm: f64,
    ) -> Result<Self, RecordError> {
        let file_name = path.display().to_string();
        let err = |source: mcap::McapError| RecordError::Mcap {
            file: file_name.clone(),
            source,
        };
        let f = File::create(path).map_err(|source| RecordError::Io {
            file: file_name.clone(),
            source,
        })?;
        let file = f.try_clone().map_err(|source| RecordError::Io {
            file: file_name.clone(),
            source,
        })?;
        let mut w = mcap::WriteOptions::new()
            .profile("")
            .library(format!("packline {}", env!("CARGO_PKG_VERSION")))
            .chunk_size(Some(1 << 20))
            .create(BufWriter::new(f))
            .map_err(err)?;
        let mut schema_ids = [0u16; SCHEMAS.len()];
        for (i, (name, text)) in SCHEMAS.iter().enumerate() {
            schema_ids[i] = w
                .add_schema(name, "jsonschema", text.as_bytes())
                .map_err(err)?;
        }
        let log_channel = w
            .add_channel(
                schema_ids[schema_index(Topic::Log)],
                &Topic::Log.path(0),
                "json",
                &BTreeMap::new(),
            )
            .map_err(err)?;
        let mut meta = BTreeMap::new();
        meta.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        meta.insert("config".to_string(), config.to_string());
        w.write_metadata(&mcap::records::Metadata {
            name: "packline".into(),
            metadata: meta,
        })
        .map_err(err)?;
        w.flush().map_err(err)?;
        Ok(Recorder {
            w: Some(w),
            file,
            path: path.to_path_buf(),
            schema_ids,
            channels: HashMap::new(),
            telemetry: Telemetry::new(cell_cm),
            log_channel,
            seq: 0,
            last_flush: Instant::now(),
            flush_every: Duration::from_secs(2),
            dirty: false,
        })
    }

    fn err(&self, e: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            file: self.path.display().to_string(),
            source: e,
        }
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RecordError> {
        let file = self.path.display().to_string();
        self.w.as_mut().ok_or(RecordError::Finished { file })
    }

    /// Declares every line topic of lines 1..=`lines` now and flushes, so the first chunk
    /// holds every channel record: a chunk damaged later then loses only its own messages,
    /// never the channel that every later message of a topic refers to (`serve`, whose logs
    /// are resumed from).
    pub fn declare_lines(&mut self, lines: u32) -> Result<(), RecordError> {
        for line in 1..=lines {
            for topic in [
                Topic::Scan,
                Topic::Decision,
                Topic::Heightmap,
                Topic::Scene,
                Topic::Bin,
                Topic::Mode,
            ] {
                self.channel(line, topic)?;
            }
        }
        self.flush()
    }

    fn channel(&mut self, line: u32, topic: Topic) -> Result<u16, RecordError> {
        if let Some(&c) = self.channels.get(&(line, topic)) {
            return Ok(c);
        }
        let schema = self.schema_ids[schema_index(topic)];
        let mut meta = BTreeMap::new();
        if topic != Topic::Transform {
            meta.insert("line".to_string(), line.to_string());
        }
        let id = match self
            .writer()?
            .add_channel(schema, &topic.path(line), "json", &meta)
        {
            Ok(id) => id,
            Err(e) => return Err(self.err(e)),
        };
        self.channels.insert((line, topic), id);
        Ok(id)
    }

    fn put(&mut self, channel: u16, t_ns: u64, data: &[u8]) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.seq = self.seq.wrapping_add(1);
        self.dirty = true;
        if let Err(e) = self.writer()?.write_to_known_channel(&header, data) {
            return Err(self.err(e));
        }
        Ok(())
    }

    fn put_json(
        &mut self,
        line: u32,
        topic: Topic,
        t_ns: u64,
        v: &impl serde::Serialize,
    ) -> Result<(), RecordError> {
        let c = self.channel(line, topic)?;
        let data = serde_json::to_vec(v).map_err(|source| RecordError::Encode {
            file: self.path.display().to_string(),
            source,
        })?;
        self.put(c, t_ns, &data)
    }

    /// A `foxglove.Log` message on `/log` (level 2 = INFO, 3 = WARNING, 4 = ERROR).
    pub fn log(&mut self, t_ns: u64, level: u8, message: &str) -> Result<(), RecordError> {
        self.put_message(&telemetry::log(t_ns, level, message), t_ns)
    }

    /// Records a parcel the scanner reported on `line` (so a restarted service can rebuild
    /// the line's queue from the log: `serve --resume`).
    pub fn scan(
        &mut self,
        line: u32,
        parcel: &crate::line::QueueEntry,
        weight_kg: Option<f32>,
        t_ns: u64,
    ) -> Result<(), RecordError> {
        let v = crate::line::ScanRecord {
            line,
            parcel,
            weight_kg,
        };
        self.put_json(line, Topic::Scan, t_ns, &v)
    }

    /// Records one telemetry event; `bin` is the line's current bin after the event and
    /// `bin_index` its index. A bin close and a mode change are flushed at once.
    pub fn record(
        &mut self,
        event: &Event,
        bin: &Bin,
        bin_index: u32,
        t_ns: u64,
    ) -> Result<(), RecordError> {
        for m in self.telemetry.event(event, bin, bin_index, t_ns) {
            self.put_message(&m, t_ns)?;
        }
        if matches!(event, Event::BinClosed(_) | Event::ModeChanged(_))
            || self.last_flush.elapsed() >= self.flush_every
        {
            self.flush()?;
        }
        Ok(())
    }

    fn put_message(&mut self, m: &Message, t_ns: u64) -> Result<(), RecordError> {
        let c = if m.topic == Topic::Log {
            self.log_channel
        } else {
            self.channel(m.line, m.topic)?
        };
        self.put(c, t_ns, &m.data)
    }

    /// Flushes ([`Recorder::flush`]) if messages have waited for the flush interval (2 s):
    /// called on a timer, so a line that goes quiet still has its last messages on disk.
    pub fn flush_if_due(&mut self) -> Result<(), RecordError> {
        if self.dirty && self.w.is_some() && self.last_flush.elapsed() >= self.flush_every {
            self.flush()?;
        }
        Ok(())
    }

    /// Flushes `recorder` when due ([`Recorder::flush_if_due`]) every `every` on a thread of
    /// its own, until the recorder is dropped.
    pub fn keep_flushed(recorder: &std::sync::Arc<std::sync::Mutex<Recorder>>, every: Duration) {
        let weak = std::sync::Arc::downgrade(recorder);
        std::thread::Builder::new()
            .name("log-flush".into())
            .spawn(move || {
                loop {
                    std::thread::sleep(every);
                    let Some(r) = weak.upgrade() else { return };
                    let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
                    if r.w.is_none() {
                        return;
                    }
                    if let Err(e) = r.flush_if_due() {
                        eprintln!("{}", crate::record::error_chain(&e));
                        return;
                    }
                }
            })
            .expect("spawning the log flusher");
    }

    /// Finishes the current chunk and flushes the file: everything so far survives a crash.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.last_flush = Instant::now();
        self.dirty = false;
        if let Err(e) = self.writer()?.flush() {
            return Err(self.err(e));
        }
        Ok(())
    }

    /// Flushes and `fsync`s the log: what was recorded so far is on the disk, and survives a
    /// crash of the machine, not only of the process (`serve --sync`, before each `placed` ack).
    pub fn sync(&mut self) -> Result<(), RecordError> {
        self.flush()?;
        self.file.sync_data().map_err(|source| RecordError::Io {
            file: self.path.display().to_string(),
            source,
        })
    }

    /// Writes the end record ([`END_RECORD`]: how many messages the log holds, outside every
    /// chunk, after the last one), then the summary and footer: the file is complete and
    /// indexed. The count is what lets a reader tell a damaged *last* chunk from the end: the
    /// numbers of the messages it lost are not followed by any that survive.
    pub fn finish(&mut self) -> Result<(), RecordError> {
        if let Some(mut w) = self.w.take() {
            let mut meta = BTreeMap::new();
            meta.insert("messages".to_string(), self.seq.to_string());
            let end = w.write_metadata(&mcap::records::Metadata {
                name: END_RECORD.into(),
                metadata: meta,
            });
            end.and_then(|_| w.finish()).map_err(|e| self.err(e))?;
        }
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
