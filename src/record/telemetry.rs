//! What a line's telemetry says, as messages: the topics, schemas and JSON bodies that the MCAP
//! log ([`super::Recorder`]) writes and the live Foxglove view ([`super::live`]) streams, made
//! in one place so that a recording and a live view of the same events are the same messages.
//!
//! A decision gives its `/lineK/decision`, the height map (`foxglove.Grid`) and the scene
//! (`foxglove.SceneUpdate`); a line's first decision and each bin close give its `/tf`
//! transform; a closed bin, a mode change and a shift alarm give their own topics; mode
//! changes, alarms, rejections and the stream's end give a `/log` line.

use std::collections::{HashMap, HashSet};

use serde_json::json;

use super::Topic;
use crate::line::Event;
use crate::packing::Bin;

/// Standard base64 (RFC 4648, with padding), for `bytes` fields in JSON messages.
pub fn base64(data: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(data)
}

/// One message: its line (0 for `/tf` and `/log`), its topic, and its JSON body.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    pub line: u32,
    pub topic: Topic,
    pub data: Vec<u8>,
}

impl Message {
    fn json(line: u32, topic: Topic, v: &impl serde::Serialize) -> Self {
        Message {
            line,
            topic,
            // A `serde_json::Value` or a derived `Serialize` of plain fields: it cannot fail.
            data: serde_json::to_vec(v).unwrap_or_default(),
        }
    }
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

fn stamp(t_ns: u64) -> serde_json::Value {
    json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000})
}

/// A `foxglove.Log` message body (level 2 = INFO, 3 = WARNING, 4 = ERROR).
pub fn log(t_ns: u64, level: u8, message: &str) -> Message {
    let v = json!({"timestamp": stamp(t_ns), "level": level, "message": message, "name": "packline", "file": "", "line": 0});
    Message::json(0, Topic::Log, &v)
}

/// The composer: what it must remember between events (each line's parcels in its open bin,
/// for the scene's metadata; the lines whose transform was sent).
pub struct Telemetry {
    parcels: HashMap<u32, HashMap<u32, (String, String)>>,
    placed: HashSet<u32>,
    /// Grid cell edge in metres, for Foxglove.
    cell_m: f64,
}

impl Telemetry {
    pub fn new(cell_cm: f64) -> Self {
        Telemetry {
            parcels: HashMap::new(),
            placed: HashSet::new(),
            cell_m: cell_cm / 100.0,
        }
    }

    /// The messages of one event; `bin` is the line's current bin after the event and
    /// `bin_index` its index.
    pub fn event(&mut self, event: &Event, bin: &Bin, bin_index: u32, t_ns: u64) -> Vec<Message> {
        let mut out = Vec::new();
        match event {
            Event::Decision(d) => {
                if self.placed.insert(d.line) {
                    out.push(self.transform(d.line, bin, t_ns));
                }
                if d.placement.is_some() {
                    self.parcels.entry(d.line).or_default().insert(
                        d.parcel.seq,
                        (d.parcel.id.clone(), d.parcel.item_type.clone()),
                    );
                }
                out.push(Message::json(d.line, Topic::Decision, d));
                out.push(Message::json(
                    d.line,
                    Topic::Heightmap,
                    &self.heightmap(bin, d.line, t_ns),
                ));
                out.push(Message::json(
                    d.line,
                    Topic::Scene,
                    &self.scene(bin, d.line, bin_index, t_ns),
                ));
            }
            Event::BinClosed(b) => {
                out.push(Message::json(b.line, Topic::Bin, b));
                self.parcels.remove(&b.line);
                out.push(self.transform(b.line, bin, t_ns));
            }
            Event::ModeChanged(m) => {
                out.push(Message::json(m.line, Topic::Mode, m));
                out.push(log(
                    t_ns,
                    2,
                    &format!(
                        "line {} switched from {} to {} by {}",
                        m.line, m.from, m.to, m.by
                    ),
                ));
            }
            Event::ShiftAlarm(a) => {
                out.push(Message::json(a.line, Topic::Alarm, a));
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
                out.push(log(t_ns, if a.on { 3 } else { 2 }, &m));
            }
            Event::Rejected {
                line,
                parcel,
                reason,
                ..
            } => out.push(log(
                t_ns,
                3,
                &format!(
                    "line {line}: parcel {} ({}) rejected: {reason}",
                    parcel.id, parcel.dims
                ),
            )),
            Event::Finished { line } => {
                out.push(log(t_ns, 2, &format!("line {line}: stream ended")))
            }
        }
        out
    }

    /// A `foxglove.FrameTransform` on `/tf` from `world` to `lineK`: line K's cage stands
    /// `K - 1` cage lengths and gaps along x, so one 3D panel shows every line side by side.
    /// Written when a line first appears and again at each of its bin closes (so a player that
    /// seeks into the middle of the log soon has it).
    fn transform(&self, line: u32, bin: &Bin, t_ns: u64) -> Message {
        let pitch = (bin.spec().l as f64 * 1.25).ceil() * self.cell_m;
        let v = json!({
            "timestamp": stamp(t_ns),
            "parent_frame_id": "world",
            "child_frame_id": format!("line{line}"),
            "translation": {"x": line.saturating_sub(1) as f64 * pitch, "y": 0.0, "z": 0.0},
            "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        });
        Message::json(0, Topic::Transform, &v)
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
}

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
