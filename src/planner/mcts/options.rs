//! The search's settings: the departures from the paper each is named for, and the
//! familiarity α of the Shift-Aware prior.

use super::plan_end::PlanEndOptions;
use crate::data::ItemTypes;
use crate::packing::Setting;
use crate::parcel::Parcel;

/// How the familiarity α of a window is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AlphaMode {
    /// The paper: the product of the item-type probabilities of the window.
    Paper,
    /// The geometric mean over the window of min(1, P(type) / E[P(type)]): 1 for parcels as
    /// common as a typical training parcel, falling towards 0 for rare ones.
    Calibrated,
    /// α = 1 everywhere: the raw policy prior (plain PUCT; `mpc-no-sapuct` and `mcts`).
    #[value(skip)]
    Off,
}

/// How Q is scaled before it meets the exploration term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum QNorm {
    /// Min–max over every node value seen in this search's tree (MuZero).
    Tree,
    /// Min–max over the node's visited children.
    Siblings,
    /// No scaling: the paper's formula.
    Raw,
}

/// The Q an unvisited child is selected with (first-play urgency).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Fpu {
    /// Its parent's mean value.
    Parent,
    /// The worst value seen (0 after normalisation): unvisited children get only the prior.
    Min,
    /// The best value seen (1 after normalisation): every child is tried before any twice.
    Max,
}

/// How a new leaf short of the queue's end is valued.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LeafValue {
    /// The paper's Q′ of a whole N-step plan: the rest of the queue is placed by the policy's
    /// most likely placement (the production policy's plan), the shaped rewards of those steps
    /// are added, and the critic values the state at the end of the queue.
    Rollout,
    /// The critic's V at the leaf itself (AlphaZero): the plan stops where the tree does.
    Critic,
    /// The mean of the two (AlphaGo's mixed leaf evaluation).
    Mix,
}

impl LeafValue {
    /// Whether trials complete their plans (the values depend on the whole queue).
    pub(super) fn rolls_out(self) -> bool {
        self != LeafValue::Critic
    }

    /// Whether the critic's V at the leaf itself enters the value (when it does not, the
    /// leaf's critic pass is skipped and the rollout's states can be kept as nodes, their
    /// values being exactly the rolled-out ones).
    pub(super) fn values_the_leaf(self) -> bool {
        self != LeafValue::Rollout
    }
}

/// How the move is chosen once the trials are spent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Choose {
    /// The most visited root child, then the higher mean (AlphaZero's robust child).
    Visits,
    /// The first move of the best plan any trial found (the paper's MPC: "execute only the
    /// first action of the optimal trajectory"), then the more visited.
    BestPlan,
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchOptions {
    /// Exploration constant c.
    pub c_puct: f64,
    /// Weight λ of the wasted-space penalty in the MPC searches (0 turns it off).
    pub lambda: f64,
    /// λ of the alternative searches (`random-walk`, `rtdp`, `bfs`, `policy-reorder`): 0, the
    /// plain volume reward as in the paper, unless set.
    pub alt_lambda: f64,
    pub alpha: AlphaMode,
    pub q_norm: QNorm,
    pub fpu: Fpu,
    /// How a leaf short of the queue's end is valued.
    pub leaf: LeafValue,
    /// How the move is chosen.
    pub choose: Choose,
    /// Familiarity window w.
    pub window: usize,
    /// Trials when the budget names neither trials nor time: 50, where the default plan end
    /// keeps its gains on the case-pick log inside the line's 10 ms (the paper's figure is
    /// 100; `docs/lab/2026-12-24-results.md`, "The plan's end"). A model set may carry its own: the
    /// compiled-in one (`models/default-set.json`) runs 35, with continuations of 8 parcels
    /// (docs/lab/2026-12-24-results.md, "Stop 47").
    pub default_trials: u32,
    /// Trials per round (leaves built and valued together).
    pub batch: usize,
    /// Trajectories an explanation lists.
    pub top_k: usize,
    /// Reuse the chosen child's subtree at the next decision.
    pub reuse: bool,
    /// Keep a reused subtree's visit statistics and count its root's visits towards the next
    /// decision's trials (AlphaZero's reuse), instead of keeping only what is expensive to
    /// rebuild (the default, which decides as a fresh search does). A kept node's statistics
    /// were gathered under the old horizon, one parcel short of the new queue's end; the new
    /// search still runs at least a quarter of its trials. Off by default: measured against it
    /// in `docs/lab/2026-12-24-results.md` ("Stop 42, continued").
    pub keep_visits: bool,
    /// How a plan's end is valued past the queue ([`PlanEndOptions`]).
    pub end: PlanEndOptions,
    /// κ of the critics' ensemble, `mean − κ·sd` ([`super::critics`]; 0 without critics or
    /// with one).
    pub pessimism: f64,
    /// States `bfs` may visit in one decision; it refuses to start when the worst case
    /// (candidate cap ^ lookahead) is above this.
    pub bfs_max_states: u64,
}

impl SearchOptions {
    /// The defaults for a setting: λ = 0.5 in Virtual (the paper's), 0.25 in Realistic, where
    /// the gripper's clearances leave space under parcels that the penalty cannot tell from waste
    /// (chosen on the Realistic jd-dev set: `docs/sweeps/jd-real-lambda.md`).
    pub fn for_setting(setting: Setting) -> Self {
        SearchOptions {
            lambda: match setting {
                Setting::Virtual => 0.5,
                Setting::Realistic => 0.25,
            },
            ..Self::default()
        }
    }
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            c_puct: 1.0,
            lambda: 0.5,
            alt_lambda: 0.0,
            alpha: AlphaMode::Calibrated,
            q_norm: QNorm::Tree,
            fpu: Fpu::Parent,
            leaf: LeafValue::Rollout,
            choose: Choose::Visits,
            window: 3,
            default_trials: 50,
            batch: 8,
            top_k: 5,
            reuse: true,
            keep_visits: false,
            end: PlanEndOptions::default(),
            pessimism: 0.0,
            bfs_max_states: 2_000_000,
        }
    }
}

/// Familiarity α of the window of `w` parcels starting at each position of the queue (cut short
/// at the end of the queue: only known parcels count).
pub fn familiarity(types: &ItemTypes, queue: &[Parcel], w: usize, mode: AlphaMode) -> Vec<f64> {
    let typical = types.typical_prob();
    (0..queue.len())
        .map(|k| {
            let win = &queue[k..(k + w.max(1)).min(queue.len())];
            match mode {
                AlphaMode::Off => 1.0,
                AlphaMode::Paper => win.iter().map(|p| types.prob(p.dims)).product(),
                AlphaMode::Calibrated => {
                    let s: f64 = win
                        .iter()
                        .map(|p| (types.prob(p.dims) / typical).min(1.0).ln())
                        .sum();
                    (s / win.len() as f64).exp()
                }
            }
        })
        .collect()
}
