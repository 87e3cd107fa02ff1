//! `policy-reorder` (BPP-k, Zhao et al. 2021): every order of the visible parcels, each placed
//! by the policy on the bin as the parcels before it leave it.

use super::*;

impl LookaheadPlanner {
    /// BPP-k: try every order of the visible parcels, placing each with the policy on the bin as
    /// it would be with the parcels that arrived before it (an earlier parcel may not use space
    /// that only a later one's placement creates, nor collide with it); the best order's
    /// placement of the first parcel is executed.
    pub(super) fn reorder(&self, bin: &Bin, queue: &[Parcel], deadline: Option<Instant>) -> Found {
        let k = queue.len();
        let mut perms: Vec<Vec<usize>> = Vec::new();
        permutations(&mut (0..k).collect(), 0, &mut perms);
        let mut found: Vec<(f64, Vec<Action>)> = Vec::new();
        let mut tried = 0;
        for perm in perms {
            if tried > 0 && out_of_time(deadline) {
                break;
            }
            tried += 1;
            // Virtual boxes placed so far, by arrival index.
            let mut placed: Vec<(usize, PlacedBox, Placement)> = Vec::new();
            let mut g = 0.0;
            let mut ok = true;
            for &i in &perm {
                // The bin as it would be with the real boxes and the virtual ones that arrived
                // before parcel i.
                let ordered: Vec<(usize, Placement)> = placed
                    .iter()
                    .filter(|x| x.0 < i)
                    .map(|x| (x.0, x.2))
                    .collect();
                let Some(earlier) = self.replay(bin, queue, ordered) else {
                    ok = false;
                    break;
                };
                let later: Vec<PlacedBox> =
                    placed.iter().filter(|x| x.0 > i).map(|x| x.1).collect();
                let cands = earlier.candidates(&queue[i], &self.cfg);
                let free: Vec<Placement> = cands
                    .placements
                    .into_iter()
                    .filter(|p| later.iter().all(|b| !overlaps(p, b)))
                    .collect();
                if free.is_empty() {
                    ok = false;
                    break;
                }
                let probs = self.model.policy(&earlier, &free, &queue[i..]);
                let best = argmax(&probs);
                let p = free[best];
                g += self.shaped(&earlier, &p);
                placed.push((i, PlacedBox::at(queue[i].seq, &p), p));
            }
            let Some(first) = placed.iter().find(|x| x.0 == 0).map(|x| x.2) else {
                continue;
            };
            if ok {
                match self.replay(bin, queue, placed.iter().map(|x| (x.0, x.2)).collect()) {
                    Some(full) => g += self.model.value(&full) as f64,
                    // The order cannot happen on the real conveyor.
                    None => continue,
                }
            }
            let mut actions = vec![Action {
                parcel: queue[0].seq,
                placement: first,
            }];
            actions.extend(placed.iter().filter(|x| x.0 != 0).map(|x| Action {
                parcel: queue[x.0].seq,
                placement: x.2,
            }));
            found.push((g, actions));
        }
        found.sort_by(|a, b| b.0.total_cmp(&a.0));
        Found {
            paths: found,
            trials: tried,
        }
    }
}

impl LookaheadPlanner {
    /// The bin after placing `moves` in arrival order, if every placement is still exactly valid
    /// there (an order whose placements change when replayed in arrival order is not admissible).
    fn replay(
        &self,
        bin: &Bin,
        queue: &[Parcel],
        mut moves: Vec<(usize, Placement)>,
    ) -> Option<Bin> {
        moves.sort_by_key(|m| m.0);
        let mut b = bin.clone();
        for (j, p) in moves {
            let again = b
                .check(&queue[j], p.x, p.y, p.orientation, &self.cfg)
                .ok()?;
            if (again.x, again.y, again.z) != (p.x, p.y, p.z) {
                return None;
            }
            b.place(&queue[j], &again);
        }
        Some(b)
    }
}

fn overlaps(p: &Placement, b: &PlacedBox) -> bool {
    p.x < b.x + b.dx
        && b.x < p.x + p.dx
        && p.y < b.y + b.dy
        && b.y < p.y + p.dy
        && p.z < b.z + b.dz
        && b.z < p.z + p.dz
}

fn permutations(items: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
    if k == items.len() {
        out.push(items.clone());
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        permutations(items, k + 1, out);
        items.swap(k, i);
    }
}
