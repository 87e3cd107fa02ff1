//! Who teaches behaviour cloning and DAgger: MACS (the default), a trained network, or what the
//! caller builds (`planner::teacher` makes MPC-3D-BP one).

use super::super::argmax;
use super::super::backbone::Network;
use super::super::heuristics::macs_scores;
use super::TrainConfig;
use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;

/// A teacher's answer for one state at a time, within one episode.
pub trait Label {
    /// A distribution over `cands`, the candidates of `queue[0]` in `bin`; `None` when it has
    /// none to give (the state is then not cloned).
    fn label(&mut self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Option<Vec<f32>>;
}

/// A teacher for behaviour cloning and DAgger: MACS (the default), a trained network, or
/// whatever the caller builds (`policy` knows no planner; `planner::teacher` makes MPC-3D-BP
/// one). Each episode gets its own labeller, so a teacher with state (a search tree) starts each
/// bin afresh.
pub trait Teach: Send + Sync + std::fmt::Debug {
    /// Queued parcels it sees after the current one.
    fn lookahead(&self) -> usize;
    fn labeller(&self) -> Box<dyn Label + '_>;
    /// What it is, for the training log.
    fn describe(&self) -> String;
}

pub(super) struct NetLabel<'a>(&'a Network);

impl Label for NetLabel<'_> {
    fn label(&mut self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Option<Vec<f32>> {
        Some(self.0.policy(bin, cands, queue))
    }
}

/// The label of a teacher that names one move: `i` of `n` candidates.
pub fn one_hot(n: usize, i: usize) -> Vec<f32> {
    (0..n).map(|j| f32::from(j == i)).collect()
}

/// MACS's choice among the policy's own candidates, as a one-hot label: the default teacher.
#[derive(Debug)]
pub(super) struct Macs;

impl Label for Macs {
    fn label(&mut self, bin: &Bin, cands: &[Placement], _queue: &[Parcel]) -> Option<Vec<f32>> {
        let scores: Vec<f64> = macs_scores(bin, cands).iter().map(|s| s.score).collect();
        Some(one_hot(cands.len(), argmax(&scores)))
    }
}

impl Teach for Macs {
    fn lookahead(&self) -> usize {
        0
    }

    fn labeller(&self) -> Box<dyn Label + '_> {
        Box::new(Macs)
    }

    fn describe(&self) -> String {
        "MACS".into()
    }
}

impl Teach for Network {
    fn lookahead(&self) -> usize {
        self.extra_items()
    }

    fn labeller(&self) -> Box<dyn Label + '_> {
        Box::new(NetLabel(self))
    }

    fn describe(&self) -> String {
        format!("the {} model's policy", self.kind())
    }
}

/// Who plays `Actor::Teacher` and labels the cloned samples: `cfg.teacher`, else MACS.
pub(super) fn teacher_of(cfg: &TrainConfig) -> &dyn Teach {
    cfg.teacher.as_deref().unwrap_or(&Macs)
}
