//! What a line does, as the log, the service and the console record it: the queue's
//! entries, decisions, closed bins, mode switches, shift alarms, and the events made of them.

use serde::{Deserialize, Serialize};

use super::*;
use crate::packing::Placement;
use crate::parcel::Dims;
use crate::planner::Decision;

/// A queued parcel as the console and the log show it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct QueueEntry {
    /// The parcel's id, as the scanner gave it.
    pub id: String,
    /// Its position in the stream.
    pub seq: u32,
    /// Its size in grid cells.
    pub dims: Dims,
    /// The grasp point the scanner gave, if any (in the parcel's own frame, grid cells).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<[f32; 2]>,
    /// Its item type (size class).
    pub item_type: String,
    /// The probability of its item type under the training data.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub p_type: f64,
    /// The item type as a size: its size class's smallest edges (grid cells, longest first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub type_size: Option<[u16; 3]>,
}

/// One decision of a line, with everything that explains it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct DecisionRecord {
    pub line: u32,
    /// Index of the bin on this line.
    pub bin: u32,
    pub step: u64,
    pub mode: Mode,
    /// The planner's name.
    pub planner: String,
    /// The parcel placed.
    pub parcel: QueueEntry,
    /// Left out of the JSON when the bin could not take the parcel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<Placement>,
    /// The lookahead queue, the current parcel first.
    pub queue: Vec<QueueEntry>,
    /// The planner's answer.
    pub decision: Decision,
    /// Wall time of the decision in ms, as the line measured it.
    #[schemars(range(min = 0.0))]
    pub ms: f64,
    /// Utilization of the current bin after the placement.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub utilization: f64,
}

/// A closed bin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct BinSummary {
    pub line: u32,
    pub bin: u32,
    pub mode: Mode,
    pub planner: String,
    pub items: usize,
    #[schemars(range(min = 0.0, max = 1.0))]
    pub utilization: f64,
    /// Decisions in this bin taken under each mode.
    pub prod_decisions: usize,
    pub mpc_decisions: usize,
    pub ms_median: f64,
    pub ms_p99: f64,
    /// Why it was closed: `full` (the next parcel did not fit) or `end of stream`.
    pub reason: String,
}

/// A mode switch and who asked for it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ModeChange {
    pub line: u32,
    /// The first decision taken in the new mode.
    pub step: u64,
    pub from: Mode,
    pub to: Mode,
    /// Who switched: an operator, a controller, the command line.
    pub by: String,
}

/// The line's shift alarm raised or cleared: the mean familiarity α of the last
/// [`SHIFT_ALARM_PARCELS`] parcels it decided fell below [`SHIFT_ALARM_ALPHA`] (the parcels are
/// unusual for the line: the moment the paper says MPC matters most), or rose back to
/// [`SHIFT_CLEAR_ALPHA`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ShiftAlarm {
    pub line: u32,
    /// The decision that raised (or cleared) it.
    pub step: u64,
    /// Raised (`true`) or cleared.
    pub on: bool,
    /// Mean α over the last `parcels` decisions.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub alpha: f64,
    /// Decisions in that run.
    #[schemars(range(min = 1))]
    pub parcels: usize,
    /// The threshold it crossed: [`SHIFT_ALARM_ALPHA`] raising, [`SHIFT_CLEAR_ALPHA`] clearing.
    pub threshold: f64,
}

/// A parcel the line controller's scanner reported: it joined the line's queue (recorded so a
/// restarted service can rebuild the queue, `serve --resume`).
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ScanRecord<'a> {
    pub line: u32,
    /// The parcel as queued.
    pub parcel: &'a QueueEntry,
    /// Its weight, if the scanner gave one.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0.0))]
    pub weight_kg: Option<f32>,
}

/// Telemetry of one step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Event {
    Decision(Box<DecisionRecord>),
    BinClosed(BinSummary),
    ModeChanged(ModeChange),
    ShiftAlarm(ShiftAlarm),
    /// A parcel that fits no empty bin either; it is set aside.
    Rejected {
        line: u32,
        step: u64,
        parcel: QueueEntry,
        reason: String,
    },
    /// The stream has ended.
    Finished {
        line: u32,
    },
}
