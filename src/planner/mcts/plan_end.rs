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
use serde::Deserialize;

use crate::parcel::{Dims, Parcel};

/// How the value at a plan's end accounts for the parcels past the queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlanEnd {
    /// `Σ r′ + V(s_N)`: the paper's formula, the critic alone.
    Paper,
    /// K copies of the queue's last parcel, then V: the next parcel is another of the run the
    /// queue ends in, whatever the stream.
    Forecast,
    /// The forecast where this stream's parcels have come in runs lately, the paper's value
    /// where not: `F` when the share `p` of the recent consecutive pairs (history and queue)
    /// that repeat a size (`Recent::run_share`) is at least `RUN_GATE` (0.125), else `V(s_N)`.
    /// `p` is about 0.03 on the PCT benchmark's i.i.d. parcels, 0.3 on the case-pick log and
    /// 0.6 on the jd-like stream.
    Run,
    /// The forecast weighted by that share: `p·F + (1 − p)·V(s_N)`.
    Blend,
    /// The mean over S continuations of K parcels drawn from the short-term mix: each parcel is
    /// one of the recent parcels (history and queue) with probability ½, else a size drawn from
    /// the training table (its type's representative, `ItemTypes::representatives`).
    Mix,
}

/// How a search values its plans' ends: the [`PlanEnd`] and the shape of its continuations.
/// Its fields are what `eval`, `run`, `serve` and the console set with `--plan-end`,
/// `--forecast`, `--mix-samples` and `--end-moves`, and what a recording's configuration logs
/// (under the same names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct PlanEndOptions {
    /// `run` by default: the best on the jd-like dev sets, measured against the others in
    /// `docs/lab/2026-12-24-results.md` ("The plan's end"). It is not the best everywhere:
    /// `mix` is ahead on PCT dev and `forecast` on the case-pick days, which is why
    /// `packline fit` chooses the plan end per site, on its dev part. `paper` is the paper's
    /// `Σ r′ + V(s_N)`.
    pub plan_end: PlanEnd,
    /// Parcels in each continuation past the queue (`--forecast K`; 0 is the paper's value
    /// whatever `plan_end` says): 4, chosen with the prior's own critic; the compiled-in model
    /// set, whose search critics value the ends, carries 8 (at 35 trials). A departure from the
    /// paper, measured in `docs/lab/2026-12-24-results.md` ("The plan's end", "Stop 47").
    pub forecast: usize,
    /// Continuations [`PlanEnd::Mix`] averages over.
    pub mix_samples: usize,
    /// The placements of a continuation's parcel the plan end tries: the policy's `end_moves`
    /// most likely, of which the one with the most r′ + V after it is taken. 1 (the default)
    /// is the policy's most likely placement alone, as greedy play would place it.
    pub end_moves: usize,
}

impl Default for PlanEndOptions {
    fn default() -> Self {
        PlanEndOptions {
            plan_end: PlanEnd::Run,
            forecast: 4,
            mix_samples: 4,
            end_moves: 1,
        }
    }
}

/// Some of [`PlanEndOptions`]' fields, each under its own name, the others left to a base
/// ([`Self::over`]): the flags a command gives, or a model set's `plan_end` object
/// (`{"plan_end": "mix", "mix_samples": 32}`, [`Self::from_json`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanEndFields {
    pub plan_end: Option<PlanEnd>,
    pub forecast: Option<usize>,
    pub mix_samples: Option<usize>,
    pub end_moves: Option<usize>,
}

impl PlanEndFields {
    /// `base` with each field given here in its place.
    pub fn over(&self, base: PlanEndOptions) -> PlanEndOptions {
        PlanEndOptions {
            plan_end: self.plan_end.unwrap_or(base.plan_end),
            forecast: self.forecast.unwrap_or(base.forecast),
            mix_samples: self.mix_samples.unwrap_or(base.mix_samples),
            end_moves: self.end_moves.unwrap_or(base.end_moves),
        }
    }

    /// The fields of `json`, an object with any of `plan_end`, `forecast`, `mix_samples`,
    /// `end_moves`. `Err` says which field is wrong and why: an unknown one, a value of the
    /// wrong kind, or a count outside the range its flag takes.
    pub fn from_json(json: &serde_json::Value) -> Result<Self, String> {
        let some = Self::deserialize(json).map_err(|e| e.to_string())?;
        let in_range =
            |field: &str, v: Option<usize>, range: std::ops::RangeInclusive<usize>| match v {
                Some(v) if !range.contains(&v) => Err(format!(
                    "field `{field}`: {v} is out of range, {} to {}",
                    range.start(),
                    range.end()
                )),
                _ => Ok(()),
            };
        in_range("forecast", some.forecast, PlanEndOptions::FORECAST)?;
        in_range("mix_samples", some.mix_samples, PlanEndOptions::MIX_SAMPLES)?;
        in_range("end_moves", some.end_moves, PlanEndOptions::END_MOVES)?;
        Ok(some)
    }
}

impl PlanEndOptions {
    /// Parcels a continuation may hold (`forecast`): 0 (the paper's value) to 16.
    pub const FORECAST: std::ops::RangeInclusive<usize> = 0..=16;
    /// Continuations `mix` may average over (`mix_samples`).
    pub const MIX_SAMPLES: std::ops::RangeInclusive<usize> = 1..=64;
    /// Placements of a continuation's parcel the plan end may try (`end_moves`).
    pub const END_MOVES: std::ops::RangeInclusive<usize> = 1..=8;

    /// These options with the fields `json` names in their place (a model set's `plan_end`,
    /// [`PlanEndFields::from_json`]).
    pub fn with_fields(self, json: &serde_json::Value) -> Result<Self, String> {
        Ok(PlanEndFields::from_json(json)?.over(self))
    }
}

/// One continuation: the parcels past the queue, and its weight in the plan-end value.
#[derive(Clone, Debug, PartialEq)]
pub struct Continuation {
    pub weight: f64,
    pub parcels: Vec<Parcel>,
}

/// The parcels a planner has decided lately, oldest first, across bins: the stream's recent
/// past, which the queue alone is too short to show. Each is kept as its position and size,
/// all the plan end reads of it.
#[derive(Clone, Debug, Default)]
pub struct Recent {
    parcels: VecDeque<(u32, Dims)>,
}

/// The share of repeats from which [`PlanEnd::Run`] forecasts: one pair in eight, four times
/// what chance gives on the PCT benchmark's 35 shapes, so that on i.i.d. parcels the history of
/// [`RECENT`] parcels passes it about one decision in forty.
pub const RUN_GATE: f64 = 0.125;

/// Parcels kept in [`Recent`]: eight queues of four, enough to tell a run from chance.
pub const RECENT: usize = 32;

impl Recent {
    /// Notes the parcel a decision is about (once: a re-plan for the same parcel adds nothing).
    pub fn arrived(&mut self, p: &Parcel) {
        if self.parcels.back().is_some_and(|&(seq, _)| seq == p.seq) {
            return;
        }
        self.parcels.push_back((p.seq, p.dims));
        if self.parcels.len() > RECENT {
            self.parcels.pop_front();
        }
    }

    /// The sizes of the recent parcels before `queue`, then of `queue` (a queue's parcel
    /// already in the history, as its head is after a re-plan, is not counted twice).
    fn with<'a>(&'a self, queue: &'a [Parcel]) -> impl Iterator<Item = Dims> + 'a {
        let head = queue.first().map(|p| p.seq);
        self.parcels
            .iter()
            .filter(move |&&(seq, _)| Some(seq) != head)
            .map(|&(_, d)| d)
            .chain(queue.iter().map(|p| p.dims))
    }

    /// The share of consecutive pairs of the recent parcels and the queue where the second is
    /// the first's size (in any orientation): `same / (pairs + 1)`, so that a queue alone of
    /// four different parcels gives 0 and a short history counts for less than a long one.
    pub fn run_share(&self, queue: &[Parcel]) -> f64 {
        let sizes: Vec<[u16; 3]> = self.with(queue).map(|d| d.sorted_desc()).collect();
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
        PlanEnd::Run if recent.run_share(queue) >= RUN_GATE => vec![copies()],
        PlanEnd::Run => Vec::new(),
        PlanEnd::Blend => {
            let p = recent.run_share(queue);
            let mut out = Vec::new();
            if p > 0.0 {
                out.push(Continuation {
                    weight: p,
                    ..copies()
                });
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
            let pool: Vec<Dims> = recent.with(queue).collect();
            let total: u64 = table.iter().map(|&(_, c)| c).sum();
            let mut rng = ChaCha8Rng::seed_from_u64(0x6d69_7800 ^ u64::from(queue[0].seq));
            let samples = samples.max(1);
            (0..samples)
                .map(|_| Continuation {
                    weight: 1.0 / samples as f64,
                    parcels: (0..k)
                        .map(|i| {
                            let dims = if total == 0 || rng.gen_bool(0.5) {
                                pool[rng.gen_range(0..pool.len())]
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

#[cfg(test)]
mod tests {
    use super::*;

    fn parcel(seq: u32, l: u16, w: u16, h: u16) -> Parcel {
        Parcel {
            seq,
            id: seq.to_string(),
            dims: Dims::new(l, w, h),
            grasp: None,
            weight_kg: None,
            batch: None,
            origin: Default::default(),
        }
    }

    #[test]
    fn a_sets_fields_replace_only_their_own_and_are_checked_as_the_flags_are() {
        let base = PlanEndOptions::default();
        let json = serde_json::json!({"plan_end": "mix", "mix_samples": 32});
        let set = base.with_fields(&json).unwrap();
        assert_eq!(
            set,
            PlanEndOptions {
                plan_end: PlanEnd::Mix,
                mix_samples: 32,
                ..base
            }
        );
        assert_eq!(base.with_fields(&serde_json::json!({})), Ok(base));
        for (bad, says) in [
            (serde_json::json!({"forecast": 17}), "field `forecast`: 17"),
            (
                serde_json::json!({"mix_samples": 65}),
                "field `mix_samples`",
            ),
            (serde_json::json!({"end_moves": 0}), "field `end_moves`"),
            (serde_json::json!({"plan_end": "Mix"}), "unknown variant"),
            (serde_json::json!({"forecast": -1}), "invalid value"),
            (serde_json::json!({"moves": 2}), "unknown field `moves`"),
            (serde_json::json!([1]), "invalid type"),
        ] {
            let err = base.with_fields(&bad).unwrap_err();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }

    #[test]
    fn the_run_share_counts_repeats_of_the_history_and_the_queue_once() {
        let mut r = Recent::default();
        assert_eq!(r.run_share(&[]), 0.0);
        // Four different parcels: no evidence of runs.
        let q: Vec<Parcel> = (0..4).map(|i| parcel(i, 1 + i as u16, 2, 3)).collect();
        assert_eq!(r.run_share(&q), 0.0);
        for p in [parcel(0, 2, 3, 4), parcel(1, 4, 3, 2), parcel(1, 4, 3, 2)] {
            r.arrived(&p);
        }
        // History 2·3·4, 4·3·2 (one size, turned; the re-plan of seq 1 is not counted again),
        // then the queue 4·3·2 (seq 1, the history's last: counted once), 5·5·5, 5·5·5:
        // sizes A A B B, 3 pairs, 2 repeats: 2 / (3 + 1).
        let q = [parcel(1, 4, 3, 2), parcel(2, 5, 5, 5), parcel(3, 5, 5, 5)];
        assert_eq!(r.run_share(&q), 2.0 / 4.0);
        for i in 0..100 {
            r.arrived(&parcel(10 + i, 1, 1, 1));
        }
        assert_eq!(r.parcels.len(), RECENT, "the history is bounded");
    }

    #[test]
    fn continuations_are_as_each_plan_end_says() {
        let mut r = Recent::default();
        r.arrived(&parcel(0, 2, 2, 2));
        let q = [parcel(1, 2, 2, 2), parcel(2, 3, 3, 3)];
        let none = |end, k| continuations(end, k, 4, &r, &q, &[]).is_empty();
        assert!(none(PlanEnd::Paper, 4) && none(PlanEnd::Run, 0) && none(PlanEnd::Mix, 0));
        let f = continuations(PlanEnd::Forecast, 3, 4, &r, &q, &[]);
        assert_eq!(f.len(), 1);
        assert_eq!((f[0].weight, f[0].parcels.len()), (1.0, 3));
        assert!(f[0].parcels.iter().all(|p| p == &q[1]));
        // sizes 2 2 3: 2 pairs, 1 repeat: p = 1/3 for the copies, 2/3 for V alone; past the
        // gate, so run forecasts.
        assert_eq!(continuations(PlanEnd::Run, 3, 4, &r, &q, &[]), f);
        let q4 = [parcel(1, 2, 2, 3), parcel(2, 3, 3, 3)];
        assert!(continuations(PlanEnd::Run, 3, 4, &Recent::default(), &q4, &[]).is_empty());
        let run = continuations(PlanEnd::Blend, 3, 4, &r, &q, &[]);
        assert_eq!(run.len(), 2);
        assert_eq!((run[0].weight, run[0].parcels.len()), (1.0 / 3.0, 3));
        assert_eq!((run[1].weight, run[1].parcels.len()), (1.0 - 1.0 / 3.0, 0));
        // Mix with no table draws every parcel from the history and the queue; the same
        // decision draws the same continuations.
        let mix = continuations(PlanEnd::Mix, 5, 4, &r, &q, &[]);
        assert_eq!(mix.len(), 4);
        assert!(mix.iter().all(|c| c.weight == 0.25 && c.parcels.len() == 5));
        let seen = [Dims::new(2, 2, 2), Dims::new(3, 3, 3)];
        assert!(
            mix.iter()
                .flat_map(|c| &c.parcels)
                .all(|p| seen.contains(&p.dims))
        );
        assert_eq!(mix, continuations(PlanEnd::Mix, 5, 4, &r, &q, &[]));
        // With a table of one size, the draws that are not the history's are that size.
        let table = [(Dims::new(7, 1, 1), 10)];
        let mix = continuations(PlanEnd::Mix, 40, 1, &r, &q, &table);
        let drawn = mix[0]
            .parcels
            .iter()
            .filter(|p| p.dims == table[0].0)
            .count();
        assert!(
            (5..=35).contains(&drawn),
            "about half of 40 from the table: {drawn}"
        );
    }
}
