//! `random-walk`: random paths through the lookahead tree, the best kept.

use super::*;

impl LookaheadPlanner {
    pub(super) fn random_walks(
        &mut self,
        bin: &Bin,
        queue: &[Parcel],
        trials: u32,
        deadline: Option<Instant>,
    ) -> Found {
        let mut found: Vec<(f64, Vec<Action>)> = Vec::new();
        let mut done = 0;
        while done < trials {
            if done.is_multiple_of(4) && out_of_time(deadline) {
                break;
            }
            done += 1;
            let mut b = bin.clone();
            let mut g = 0.0;
            let mut path = Vec::new();
            let mut ended = false;
            for parcel in queue {
                let cands = b.candidates(parcel, &self.cfg);
                if cands.is_empty() {
                    ended = true;
                    break;
                }
                let p = cands.placements[self.rng.gen_range(0..cands.len())];
                g += self.step(&mut b, parcel, &p);
                path.push(Action {
                    parcel: parcel.seq,
                    placement: p,
                });
            }
            if path.is_empty() {
                break;
            }
            if !ended {
                g += self.model.value(&b) as f64;
            }
            found.push((g, path));
        }
        found.sort_by(|a, b| b.0.total_cmp(&a.0));
        found.dedup_by(|a, b| a.1[0].placement == b.1[0].placement);
        Found {
            paths: found,
            trials: done,
        }
    }
}
