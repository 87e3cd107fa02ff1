//! The crash-safe MCAP writer: a chunk is finished (and the file flushed) at every bin close and
//! at least every `flush_every`, so after a crash everything up to the last flush can be read.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::json;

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

/// A parcel's colour in the scene, from its place in the stream alone: the same at every
/// decision (golden-ratio hues, so neighbours differ), whatever else is in the bin.
pub(crate) fn parcel_color(seq: u32) -> (f64, f64, f64) {
    let h = (seq as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, v) = (0.55, 0.9);
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    (r + m, g + m, b + m)
}

/// Standard base64 (RFC 4648, with padding), for `bytes` fields in JSON messages.
pub fn base64(data: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(data)
}

fn stamp(t_ns: u64) -> serde_json::Value {
    json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000})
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
    /// Per line: the ids and item types of the parcels in its current bin, for the scene.
    parcels: HashMap<u32, HashMap<u32, (String, String)>>,
    log_channel: u16,
    seq: u32,
    last_flush: Instant,
    flush_every: Duration,
    /// Messages written since the last flush.
    dirty: bool,
    /// Grid cell edge in metres, for Foxglove.
    cell_m: f64,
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
            parcels: HashMap::new(),
            log_channel,
            seq: 0,
            last_flush: Instant::now(),
            flush_every: Duration::from_secs(2),
            dirty: false,
            cell_m: cell_cm / 100.0,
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

    /// A `foxglove.FrameTransform` on `/tf` from `world` to `lineK`: line K's cage stands
    /// `K - 1` cage lengths and gaps along x, so one 3D panel shows every line side by side.
    /// Written when a line first appears and again at each of its bin closes (so a player that
    /// seeks into the middle of the log soon has it).
    fn transform(&mut self, line: u32, bin: &Bin, t_ns: u64) -> Result<(), RecordError> {
        let pitch = (bin.spec().l as f64 * 1.25).ceil() * self.cell_m;
        let v = json!({
            "timestamp": stamp(t_ns),
            "parent_frame_id": "world",
            "child_frame_id": format!("line{line}"),
            "translation": {"x": line.saturating_sub(1) as f64 * pitch, "y": 0.0, "z": 0.0},
            "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        });
        self.put_json(0, Topic::Transform, t_ns, &v)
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
        let v = json!({"timestamp": stamp(t_ns), "level": level, "message": message, "name": "packline", "file": "", "line": 0});
        let c = self.log_channel;
        self.put(c, t_ns, v.to_string().as_bytes())
    }

    fn heightmap(&self, bin: &Bin, line: u32, t_ns: u64) -> serde_json::Value {
        let s = bin.spec();
        let mut bytes = Vec::with_capacity(bin.heights().len() * 4);
        for &h in bin.heights() {
            bytes.extend_from_slice(&((h as f64 * self.cell_m) as f32).to_le_bytes());
        }
        json!({
            "timestamp": stamp(t_ns),
            "frame_id": format!("line{line}"),
            "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "column_count": s.l,
            "cell_size": {"x": self.cell_m, "y": self.cell_m},
            "row_stride": s.l as u32 * 4,
            "cell_stride": 4,
            "fields": [{"name": "height", "offset": 0, "type": 7}],
            "data": base64(&bytes),
        })
    }

    /// The bin as a scene: the cage as a wireframe (entity `cage`) and one entity per parcel
    /// (`parcel/SEQ`, a cube, with the parcel's id, item type and bin as metadata). Each update
    /// first deletes everything older, so a new bin starts empty.
    fn scene(&self, bin: &Bin, line: u32, bin_index: u32, t_ns: u64) -> serde_json::Value {
        let m = self.cell_m;
        let frame = format!("line{line}");
        let no_parcels = HashMap::new();
        let known = self.parcels.get(&line).unwrap_or(&no_parcels);
        let entity = |id: String, metadata: Vec<serde_json::Value>| {
            json!({
                "timestamp": stamp(t_ns), "frame_id": frame, "id": id,
                "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": metadata,
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
                "triangles": [], "texts": [], "models": []
            })
        };
        let identity = json!({"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
        let mut entities = Vec::with_capacity(bin.boxes().len() + 1);
        let mut cage = entity(
            "cage".into(),
            vec![json!({"key": "bin", "value": bin_index.to_string()})],
        );
        cage["lines"] = json!([{
            "type": 2, "pose": identity, "thickness": 2.0, "scale_invariant": true,
            "points": cage_edges(bin, m), "color": {"r": 0.7, "g": 0.7, "b": 0.75, "a": 1.0},
            "colors": [], "indices": []
        }]);
        entities.push(cage);
        for b in bin.boxes() {
            let (r, g, bl) = parcel_color(b.parcel);
            let (id, item_type) = known
                .get(&b.parcel)
                .cloned()
                .unwrap_or_else(|| (b.parcel.to_string(), String::new()));
            let mut e = entity(
                format!("parcel/{}", b.parcel),
                vec![
                    json!({"key": "id", "value": id}),
                    json!({"key": "item_type", "value": item_type}),
                    json!({"key": "bin", "value": bin_index.to_string()}),
                ],
            );
            e["cubes"] = json!([{
                "pose": {
                    "position": {"x": (b.x as f64 + b.dx as f64 / 2.0) * m, "y": (b.y as f64 + b.dy as f64 / 2.0) * m, "z": (b.z as f64 + b.dz as f64 / 2.0) * m},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
                },
                "size": {"x": b.dx as f64 * m, "y": b.dy as f64 * m, "z": b.dz as f64 * m},
                "color": {"r": r, "g": g, "b": bl, "a": 0.9}
            }]);
            entities.push(e);
        }
        json!({
            "deletions": [{"timestamp": stamp(t_ns), "type": 1, "id": ""}],
            "entities": entities
        })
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
    /// `bin_index` its index.
    pub fn record(
        &mut self,
        event: &Event,
        bin: &Bin,
        bin_index: u32,
        t_ns: u64,
    ) -> Result<(), RecordError> {
        match event {
            Event::Decision(d) => {
                if !self.channels.contains_key(&(d.line, Topic::Decision)) {
                    self.transform(d.line, bin, t_ns)?;
                }
                if d.placement.is_some() {
                    self.parcels.entry(d.line).or_default().insert(
                        d.parcel.seq,
                        (d.parcel.id.clone(), d.parcel.item_type.clone()),
                    );
                }
                self.put_json(d.line, Topic::Decision, t_ns, d)?;
                let grid = self.heightmap(bin, d.line, t_ns);
                self.put_json(d.line, Topic::Heightmap, t_ns, &grid)?;
                let scene = self.scene(bin, d.line, bin_index, t_ns);
                self.put_json(d.line, Topic::Scene, t_ns, &scene)?;
            }
            Event::BinClosed(b) => {
                self.put_json(b.line, Topic::Bin, t_ns, b)?;
                self.parcels.remove(&b.line);
                self.transform(b.line, bin, t_ns)?;
                self.flush()?;
            }
            Event::ModeChanged(m) => {
                self.put_json(m.line, Topic::Mode, t_ns, m)?;
                self.log(
                    t_ns,
                    2,
                    &format!(
                        "line {} switched from {} to {} by {}",
                        m.line, m.from, m.to, m.by
                    ),
                )?;
                self.flush()?;
            }
            Event::ShiftAlarm(a) => {
                self.put_json(a.line, Topic::Alarm, t_ns, a)?;
                let m = if a.on {
                    format!(
                        "line {}: SHIFT ALARM at decision {}: mean familiarity {:.2} over the last {} parcels, below {}",
                        a.line, a.step, a.alpha, a.parcels, a.threshold
                    )
                } else {
                    format!(
                        "line {}: shift alarm cleared at decision {}: mean familiarity {:.2} over the last {} parcels",
                        a.line, a.step, a.alpha, a.parcels
                    )
                };
                self.log(t_ns, if a.on { 3 } else { 2 }, &m)?;
            }
            Event::Rejected {
                line,
                parcel,
                reason,
                ..
            } => {
                self.log(
                    t_ns,
                    3,
                    &format!(
                        "line {line}: parcel {} ({}) rejected: {reason}",
                        parcel.id, parcel.dims
                    ),
                )?;
            }
            Event::Finished { line } => self.log(t_ns, 2, &format!("line {line}: stream ended"))?,
        }
        if self.last_flush.elapsed() >= self.flush_every {
            self.flush()?;
        }
        Ok(())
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

/// The 12 edges of the cage, as point pairs (a LINE_LIST), in metres.
fn cage_edges(bin: &Bin, m: f64) -> Vec<serde_json::Value> {
    let s = bin.spec();
    let (l, w, h) = (s.l as f64 * m, s.w as f64 * m, s.h as f64 * m);
    let corner = |i: u8| {
        let x = if i & 1 != 0 { l } else { 0.0 };
        let y = if i & 2 != 0 { w } else { 0.0 };
        let z = if i & 4 != 0 { h } else { 0.0 };
        json!({"x": x, "y": y, "z": z})
    };
    let mut points = Vec::with_capacity(24);
    for a in 0u8..8 {
        for bit in [1u8, 2, 4] {
            if a & bit == 0 {
                points.push(corner(a));
                points.push(corner(a | bit));
            }
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
    }
}
