//! `rtdp`: real-time dynamic programming over the lookahead tree, ε-greedy.

use super::*;

/// Exploration rate of `rtdp`.
const RTDP_EPSILON: f64 = 0.1;

impl LookaheadPlanner {
    pub(super) fn rtdp(
        &mut self,
        bin: &Bin,
        queue: &[Parcel],
        trials: u32,
        deadline: Option<Instant>,
    ) -> Found {
        // Tree of states: each node keeps its bin, its children's placements, the shaped reward
        // of each, and a value estimate h per child (initialised from the parent's V).
        struct N {
            bin: Bin,
            depth: usize,
            kids: Vec<(Placement, f64, Option<usize>, f64)>, // placement, r', child, h(child)
            terminal: bool,
        }
        let mut tree: Vec<N> = vec![N {
            bin: bin.clone(),
            depth: 0,
            kids: Vec::new(),
            terminal: false,
        }];
        let expand = |tree: &mut Vec<N>, i: usize, this: &Self| {
            let depth = tree[i].depth;
            if depth == queue.len() {
                tree[i].terminal = true;
                return;
            }
            let cands = tree[i].bin.candidates(&queue[depth], &this.cfg);
            if cands.is_empty() {
                tree[i].terminal = true;
                return;
            }
            let v = this.model.value(&tree[i].bin) as f64;
            let kids = cands
                .placements
                .iter()
                .map(|p| (*p, this.shaped(&tree[i].bin, p), None, v))
                .collect();
            tree[i].kids = kids;
        };
        expand(&mut tree, 0, self);
        if tree[0].terminal {
            return Found {
                paths: Vec::new(),
                trials: 0,
            };
        }
        let mut done = 0;
        while done < trials {
            if done.is_multiple_of(4) && out_of_time(deadline) {
                break;
            }
            done += 1;
            let mut i = 0;
            let mut path: Vec<(usize, usize)> = Vec::new();
            while !tree[i].terminal {
                let kids = &tree[i].kids;
                let k = if self.rng.gen_bool(RTDP_EPSILON) {
                    self.rng.gen_range(0..kids.len())
                } else {
                    let mut best = 0;
                    for (j, c) in kids.iter().enumerate() {
                        if c.1 + c.3 > kids[best].1 + kids[best].3 {
                            best = j;
                        }
                    }
                    best
                };
                path.push((i, k));
                let child = match tree[i].kids[k].2 {
                    Some(c) => c,
                    None => {
                        let mut b = tree[i].bin.clone();
                        b.place(&queue[tree[i].depth], &tree[i].kids[k].0);
                        let depth = tree[i].depth + 1;
                        tree.push(N {
                            bin: b,
                            depth,
                            kids: Vec::new(),
                            terminal: false,
                        });
                        let c = tree.len() - 1;
                        tree[i].kids[k].2 = Some(c);
                        expand(&mut tree, c, self);
                        if tree[c].terminal {
                            // At the end of the queue the critic values the state; a full bin is 0.
                            tree[i].kids[k].3 = if depth == queue.len() {
                                self.model.value(&tree[c].bin) as f64
                            } else {
                                0.0
                            };
                        }
                        c
                    }
                };
                i = child;
            }
            // Bellman backups along the path, deepest first.
            for &(n, k) in path.iter().rev() {
                if let Some(c) = tree[n].kids[k].2
                    && !tree[c].terminal
                {
                    let h = tree[c]
                        .kids
                        .iter()
                        .map(|x| x.1 + x.3)
                        .fold(f64::NEG_INFINITY, f64::max);
                    tree[n].kids[k].3 = h;
                }
            }
        }
        let mut paths: Vec<(f64, Vec<Action>)> = tree[0]
            .kids
            .iter()
            .map(|(p, r, c, h)| {
                let mut actions = vec![Action {
                    parcel: queue[0].seq,
                    placement: *p,
                }];
                let mut cur = *c;
                while let Some(ci) = cur {
                    let n = &tree[ci];
                    if n.terminal || n.kids.is_empty() {
                        break;
                    }
                    let best = n
                        .kids
                        .iter()
                        .enumerate()
                        .max_by(|a, b| {
                            (a.1.1 + a.1.3)
                                .total_cmp(&(b.1.1 + b.1.3))
                                .then(b.0.cmp(&a.0))
                        })
                        .map(|x| x.0)
                        .unwrap_or(0);
                    actions.push(Action {
                        parcel: queue[n.depth].seq,
                        placement: n.kids[best].0,
                    });
                    cur = n.kids[best].2;
                }
                (r + h, actions)
            })
            .collect();
        paths.sort_by(|a, b| b.0.total_cmp(&a.0));
        Found {
            paths,
            trials: done,
        }
    }
}
