//! What a plan's end is worth: the stream past the queue.
//!
//! The paper values an N-step plan as `Σ r′ + V(s_N)`: the critic, trained on parcels drawn
//! i.i.d. from the training mix, values the bin at the queue's end as if the parcels after the
//! queue came from that mix. Real streams come in runs and batches, so the parcels that decide a
//! bin are often more of what the queue already holds. A [`PlanEnd`] other than `paper` values the
//! plan's end as a weighted mean over a few *continuations*, short parcel sequences the stream
//! may bring next: each continuation's parcels are placed where the policy likes them best, their
//! r′ summed, then V after them (a parcel with no placement ends it there, the bin done).
//!
//! The continuations are drawn once per decision, so that every plan of the search is valued
//! against the same ones (common random numbers: the plans' differences are not sampling noise).
//! Only what the line has seen goes into them: the parcels decided before (the planner's
//! [`Recent`] history, across bins) and the queue.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::parcel::{Dims, Parcel};

/// How the value at a plan's end accounts for the parcels past the queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PlanEnd {
    /// `Σ r′ + V(s_N)`: the paper's formula, the critic alone.
    Paper,
    /// K copies of the queue's last parcel, then V: the next parcel is another of the run the
    /// queue ends in, whatever the stream.
    Forecast,
    /// The forecast, weighted by how often this stream's parcels have followed one of their own
    /// size lately: `p·F + (1 − p)·V(s_N)`, with `p` the share of the recent consecutive pairs
    /// (history and queue) that repeat a size ([`Recent::run_share`]). 0 on a stream of
    /// i.i.d. parcels of many sizes, near 1 on a stream of long runs.
    Run,
    /// The mean over S continuations of K parcels drawn from the short-term mix: each parcel is
    /// one of the recent parcels (history and queue) with probability ½, else a size drawn from
    /// the training table (its type's representative, [`crate::data::ItemTypes::representatives`]).
    Mix,
}

/// One continuation: the parcels past the queue, and its weight in the plan-end value.
#[derive(Clone, Debug, PartialEq)]
pub struct Continuation {
    pub weight: f64,
    pub parcels: Vec<Parcel>,
}

/// The parcels a planner has decided lately, oldest first, across bins: the stream's recent
/// past, which the queue alone is too short to show.
#[derive(Clone, Debug, Default)]
pub struct Recent {
    parcels: VecDeque<Parcel>,
}

/// Parcels kept in [`Recent`]: eight queues of four, enough to tell a run from chance.
pub const RECENT: usize = 32;

impl Recent {
    /// Notes the parcel a decision is about (once: a re-plan for the same parcel adds nothing).
    pub fn arrived(&mut self, p: &Parcel) {
        if self.parcels.back().is_some_and(|q| q.seq == p.seq) {
            return;
        }
        self.parcels.push_back(p.clone());
        if self.parcels.len() > RECENT {
            self.parcels.pop_front();
        }
    }

    /// The recent parcels before `queue`, then `queue` (a queue's parcels already in the history,
    /// as its head is, are not counted twice).
    fn with<'a>(&'a self, queue: &'a [Parcel]) -> impl Iterator<Item = &'a Parcel> + 'a {
        let head = queue.first().map(|p| p.seq);
        self.parcels
            .iter()
            .filter(move |p| Some(p.seq) != head)
            .chain(queue)
    }

    /// The share of consecutive pairs of the recent parcels and the queue where the second is
    /// the first's size (in any orientation): `same / (pairs + 1)`, so that a queue alone of
    /// four different parcels gives 0 and a short history counts for less than a long one.
    pub fn run_share(&self, queue: &[Parcel]) -> f64 {
        let sizes: Vec<[u16; 3]> = self.with(queue).map(|p| p.dims.sorted_desc()).collect();
        let pairs = sizes.len().saturating_sub(1);
        let same = sizes.windows(2).filter(|w| w[0] == w[1]).count();
        same as f64 / (pairs + 1) as f64
    }
}

/// The continuations a decision values its plans' ends with: none for `paper` or `k = 0` (the
/// critic alone), else as [`PlanEnd`] says. `table` is the training table's sizes and counts,
/// for `mix`; its draws are seeded by the decision's parcel, so a decision is the same every run.
pub fn continuations(
    end: PlanEnd,
    k: usize,
    samples: usize,
    recent: &Recent,
    queue: &[Parcel],
    table: &[(Dims, u64)],
) -> Vec<Continuation> {
    let Some(last) = queue.last() else {
        return Vec::new();
    };
    let copies = || Continuation {
        weight: 1.0,
        parcels: vec![last.clone(); k],
    };
    match end {
        _ if k == 0 => Vec::new(),
        PlanEnd::Paper => Vec::new(),
        PlanEnd::Forecast => vec![copies()],
        PlanEnd::Run => {
            let p = recent.run_share(queue);
            let mut out = Vec::new();
            if p > 0.0 {
                out.push(Continuation { weight: p, ..copies() });
            }
            if p < 1.0 {
                out.push(Continuation {
                    weight: 1.0 - p,
                    parcels: Vec::new(),
                });
            }
            out
        }
        PlanEnd::Mix => {
            let pool: Vec<&Parcel> = recent.with(queue).collect();
            let total: u64 = table.iter().map(|&(_, c)| c).sum();
            let mut rng = ChaCha8Rng::seed_from_u64(0x6d69_7800 ^ u64::from(queue[0].seq));
            let samples = samples.max(1);
            (0..samples)
                .map(|_| Continuation {
                    weight: 1.0 / samples as f64,
                    parcels: (0..k)
                        .map(|i| {
                            let dims = if total == 0 || rng.gen_bool(0.5) {
                                pool[rng.gen_range(0..pool.len())].dims
                            } else {
                                let mut r = rng.gen_range(0..total);
                                table
                                    .iter()
                                    .find(|&&(_, c)| {
                                        let hit = r < c;
                                        r = r.saturating_sub(c);
                                        hit
                                    })
                                    .map_or(last.dims, |&(d, _)| d)
                            };
                            // A drawn parcel weighs what the queue's last does; it has no
                            // grasp point of its own (the gripper's default applies).
                            Parcel {
                                seq: last.seq.wrapping_add(1 + i as u32),
                                dims,
                                grasp: None,
                                ..last.clone()
                            }
                        })
                        .collect(),
                })
                .collect()
        }
    }
}
