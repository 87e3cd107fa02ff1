//! MCAP logs of packing lines: what any MCAP tool can open, what the console replays and what a
//! later run can re-run under another planner.
//!
//! Topics per line K: `/line/K/decision` (`packline.Decision`), `/line/K/heightmap`
//! (`foxglove.Grid`), `/line/K/scene` (`foxglove.SceneUpdate`, the bin's parcels as cubes),
//! `/line/K/bin` (`packline.BinSummary`, at each close), `/line/K/mode` (`packline.ModeChange`);
//! and `/log` (`foxglove.Log`). All JSON-encoded with JSON-schema schemas (the files under
//! `schemas/`). A metadata record `packline` holds the version and the full configuration.

mod reader;
pub mod scan;
mod writer;

pub use reader::{
    LogContents, LogMessage, Replay, Stop, inspect, parcels_of_line, read_bytes, read_log, recover,
};
pub use scan::Damage;
pub use writer::{Recorder, base64};

/// The JSON schemas of what we write, by schema name.
pub const SCHEMAS: [(&str, &str); 6] = [
    (
        "packline.Decision",
        include_str!("../../schemas/packline.Decision.json"),
    ),
    (
        "packline.BinSummary",
        include_str!("../../schemas/packline.BinSummary.json"),
    ),
    (
        "packline.ModeChange",
        include_str!("../../schemas/packline.ModeChange.json"),
    ),
    (
        "foxglove.Grid",
        include_str!("../../schemas/foxglove.Grid.json"),
    ),
    (
        "foxglove.SceneUpdate",
        include_str!("../../schemas/foxglove.SceneUpdate.json"),
    ),
    (
        "foxglove.Log",
        include_str!("../../schemas/foxglove.Log.json"),
    ),
];

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{file}: {message}")]
    Io { file: String, message: String },
    #[error("{file}: {message}")]
    Mcap { file: String, message: String },
}

/// Wall-clock time in nanoseconds since the Unix epoch, as log times are stamped.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The `config` a log's metadata holds: the packing configuration, with what the run adds
/// (`run` must be a JSON object: planner, budget, source, …).
pub fn log_config(pack: &crate::packing::PackConfig, run: serde_json::Value) -> serde_json::Value {
    let mut c = serde_json::json!({
        "bin": pack.bin.as_array(),
        "setting": pack.setting.to_string(),
        "stability": pack.stability.to_string(),
        "orientations": pack.orientations,
        "gripper": pack.gripper,
        "candidate_cap": pack.candidate_cap,
    });
    if let (Some(c), serde_json::Value::Object(r)) = (c.as_object_mut(), run) {
        c.extend(r);
    }
    c
}
