//! MCAP logs of packing lines: what any MCAP tool can open, what the console replays and what a
//! later run can re-run under another planner.
//!
//! Topics per line K: `/line/K/decision` (`packline.Decision`), `/line/K/heightmap`
//! (`foxglove.Grid`, heights as float32 metres), `/line/K/scene` (`foxglove.SceneUpdate`: the
//! cage as a wireframe and one entity per parcel, with its id and item type),
//! `/line/K/bin` (`packline.BinSummary`, at each close), `/line/K/mode` (`packline.ModeChange`),
//! `/line/K/alarm` (`packline.ShiftAlarm`, when the shift alarm is raised or cleared);
//! `/tf` (`foxglove.FrameTransform`, `world` to each `lineK`, the cages side by side along x) and
//! `/log` (`foxglove.Log`). All JSON-encoded with JSON-schema schemas (the files under
//! `schemas/`, made by `schemas/make.py` in the plain form Foxglove's parser accepts: no `$ref`,
//! a type on every field, items on every array). A metadata record `packline` holds the version
//! and the full configuration.

mod layout;
pub mod live;
mod numbering;
mod reader;
pub mod scan;
pub mod schemas;
mod stream;
mod summary;
pub mod telemetry;
mod topic;
mod writer;

pub use layout::foxglove_layout;
pub use numbering::{Gap, Numbering, gaps};
pub use reader::{
    LogContents, LogMessage, Replay, Stop, Torn, frames, parcels_of_line, read_bytes, read_log,
    recover,
};
pub use scan::Damage;
pub use stream::{StreamChoice, StreamError, is_log, logged_line};
pub use summary::{LineSummary, Searches, inspect, inspect_json};
pub use telemetry::base64;
pub use topic::Topic;
pub use writer::{END_RECORD, Recorder};

/// The JSON schemas of what we write, by schema name.
pub const SCHEMAS: [(&str, &str); 9] = [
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
    (
        "foxglove.FrameTransform",
        include_str!("../../schemas/foxglove.FrameTransform.json"),
    ),
    (
        "packline.Scan",
        include_str!("../../schemas/packline.Scan.json"),
    ),
    (
        "packline.ShiftAlarm",
        include_str!("../../schemas/packline.ShiftAlarm.json"),
    ),
];

/// What went wrong with a log, with the cause as its `source` (so `{e:#}` prints the chain).
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{file}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}")]
    Mcap {
        file: String,
        #[source]
        source: mcap::McapError,
    },
    #[error("{file}: a message could not be encoded")]
    Encode {
        file: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("{file}: not an MCAP file (bad magic bytes)")]
    NotMcap { file: String },
    #[error("{file}: the recording is already finished")]
    Finished { file: String },
}

/// Wall-clock time in nanoseconds since the Unix epoch, as log times are stamped.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// A log time (ns since the Unix epoch) as `YYYY-MM-DD HH:MM:SS.mmm` UTC.
pub fn utc(t_ns: u64) -> String {
    let secs = (t_ns / 1_000_000_000) as i64;
    let ms = (t_ns / 1_000_000) % 1000;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02}.{ms:03}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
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

/// An error and every cause under it, `: `-separated (as anyhow's `{:#}` prints them), for
/// places that show an error as one line of text (the console's status line).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_times_read_as_utc() {
        assert_eq!(utc(0), "1970-01-01 00:00:00.000");
        assert_eq!(utc(1_797_427_137_625_834_823), "2026-12-16 13:18:57.625");
        assert_eq!(utc(951_782_400_000_000_000), "2000-02-29 00:00:00.000");
    }
}
