//! packline: the planner and terminal operator console for robotic parcel-packing lines.
//!
//! One crate, a library with a thin binary (`main.rs` calls `cli`). Data flows one way:
//!
//! ```text
//! data (CSV streams, generators) ──> line (queue, bin cycling) ──> planner ──> policy / heuristics
//!         │                               │                          │
//!         └──────────> eval (windows, tables)            packing (bin, candidates, feasibility)
//!                                         │
//!                      record (MCAP write/read) ──> console (TUI: live or replay)
//! ```
//!
//! | module | owns | must not |
//! | --- | --- | --- |
//! | [`packing`] | bin state (height map + placed boxes), orientations, candidates (EMS corners), feasibility (bounds, collision, stability, geometry on nalgebra), the Realistic envelope and offset, an independent verifier | know about policies, time, I/O |
//! | [`data`] | parcel CSV reading and validation, stream generators, the item-type table (familiarity) | know about the bin |
//! | [`parcel`] | the parcel and its dimensions | depend on anything else |
//! | [`policy`] | heuristics, the learned policy P(a\|s) and critic V(s) in two backbones (PCT-style graph attention; GOPT's transformer), features, training | search |
//! | [`planner`] | MPC-3D-BP (MCTS with SA-PUCT and the wasted-space penalty), the alternative searches (BFS, random walk, RTDP, plain MCTS), reorder and lookahead baselines, the decision's explanation, the planner table ([`planner::PlannerKind`]) | draw, log |
//! | [`eval`] | the paper's protocol: sliding windows, Overall/Shift, tables, JSON | — |
//! | [`line`] | one packing line over time: queue, planner calls under a budget, bin cycling, telemetry events; `LineSpec`, the one builder of a line | know about the terminal |
//! | [`record`] | MCAP schemas, the crash-safe writer, the damage-tolerant reader | — |
//! | [`serve`] | the line-controller protocol: connections, limits, the lines' state | hold a line's lock during a search |
//! | [`console`] | the ratatui app: state, actions, widgets, themes, keymap | plan itself |
//! | `main.rs` / `cli` (binary) | the clap command line, one file per command, wiring | contain logic |

pub mod console;
pub mod data;
pub mod eval;
pub mod line;
pub mod packing;
pub mod parcel;
pub mod planner;
pub mod policy;
pub mod record;
pub mod serve;
