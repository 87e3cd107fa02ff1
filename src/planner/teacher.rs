//! MPC-3D-BP as the teacher of `packline train` (`--teacher-search`): expert iteration, where
//! the policy learns the search's move among its own candidates. The label is the move alone,
//! not AlphaZero's visit distribution: at n = 100 over ~100 candidates PUCT spreads most visits
//! over moves it explored and dropped, and cloning that spread raised the PCT policy's entropy
//! from 0.86 to 1.13 and lowered its greedy validation from 0.7584 to 0.7522 in 10 rounds. The
//! move alone did not help either (docs/lab/2026-12-24-results.md): the search's moves depend on parcels the
//! policy does not see.
//! The search runs over the `--teacher` model (its prior, critic and rollouts) with the queue
//! the episode's draw puts behind the parcel, so the policy is taught moves made with a
//! lookahead it cannot see itself.
//!
//! It lives here, not in `policy::train`, because `policy` knows no planner; it gives the
//! trainer a `Teach`.

use std::sync::Arc;

use super::{Budget, MctsPlanner, Planner, SearchOptions};
use crate::packing::{Bin, PackConfig, Placement};
use crate::parcel::Parcel;
use crate::policy::Model;
use crate::policy::train::{Label, Teach, one_hot};

/// MPC-3D-BP over a model, with a fixed number of trials per decision.
#[derive(Debug)]
pub struct SearchTeacher {
    pub model: Arc<Model>,
    pub cfg: PackConfig,
    pub opts: SearchOptions,
    /// Trials per decision (n).
    pub trials: u32,
    /// The queue the search sees, the current parcel included (N).
    pub lookahead: usize,
}

struct SearchLabel {
    planner: MctsPlanner,
    trials: u32,
}

impl Teach for SearchTeacher {
    fn lookahead(&self) -> usize {
        self.lookahead.max(1) - 1
    }

    fn labeller(&self) -> Box<dyn Label + '_> {
        let opts = SearchOptions {
            // The student's move, not the search's, is what the episode executes, so a tree
            // kept from the last decision would be for another bin.
            reuse: false,
            ..self.opts
        };
        Box::new(SearchLabel {
            planner: MctsPlanner::new("mpc", self.model.clone(), self.cfg, opts),
            trials: self.trials,
        })
    }

    fn describe(&self) -> String {
        format!(
            "MPC-3D-BP (N = {}, n = {}) over the {} model",
            self.lookahead,
            self.trials,
            self.model.net.kind()
        )
    }
}

impl Label for SearchLabel {
    fn label(&mut self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Option<Vec<f32>> {
        let budget = Budget {
            trials: Some(self.trials),
            ..Budget::default()
        };
        let d = self.planner.decide(bin, queue, &budget);
        let i = cands.iter().position(|c| Some(*c) == d.placement)?;
        Some(one_hot(cands.len(), i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::BinSpec;
    use crate::parcel::Dims;
    use crate::policy::{Network, NetworkConfig};

    const NET: NetworkConfig = NetworkConfig::Pct(crate::policy::net::NetConfig {
        d: 8,
        hidden: 8,
        max_boxes: 8,
        extra_items: 0,
    });

    /// A 6³ bin and an untrained model for it, whose item types are those of `parcels`.
    fn tiny(seed: u64, parcels: &[Parcel]) -> (PackConfig, Arc<Model>) {
        let model = Model {
            net: Network::new(NET, seed),
            bin: [6, 6, 6],
            setting: "virtual".into(),
            stability: "support-polygon".into(),
            item_types: crate::data::ItemTypes::from_parcels(parcels, 1),
            provenance: crate::policy::Provenance::default(),
        };
        let cfg = PackConfig::for_bin(BinSpec { l: 6, w: 6, h: 6 });
        (cfg, Arc::new(model))
    }

    #[test]
    fn the_search_labels_a_state_with_its_move_among_the_same_candidates() {
        let parcels: Vec<Parcel> = (0..4u32)
            .map(|i| Parcel::new(i, Dims::new(2 + (i % 2) as u16, 3, 2)))
            .collect();
        let (cfg, model) = tiny(3, &parcels);
        let teacher = SearchTeacher {
            model,
            cfg,
            opts: SearchOptions::default(),
            trials: 40,
            lookahead: 3,
        };
        assert_eq!(teacher.lookahead(), 2);
        let bin = Bin::new(cfg.bin);
        let cands = bin.candidates(&parcels[0], &cfg).placements;
        assert!(cands.len() > 1);
        let mut l = teacher.labeller();
        let p = l.label(&bin, &cands, &parcels[..3]).expect("a label");
        assert_eq!(p.len(), cands.len());
        assert_eq!(p.iter().filter(|&&x| x == 1.0).count(), 1);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        // The one is on the search's own move.
        let mut planner = MctsPlanner::new(
            "mpc",
            teacher.model.clone(),
            cfg,
            SearchOptions {
                reuse: false,
                ..SearchOptions::default()
            },
        );
        let budget = Budget {
            trials: Some(40),
            ..Budget::default()
        };
        let chosen = planner
            .decide(&bin, &parcels[..3], &budget)
            .placement
            .unwrap();
        let best = crate::policy::argmax(&p);
        assert_eq!(cands[best], chosen);
    }

    #[test]
    fn expert_iteration_gives_the_same_model_on_any_thread_count() {
        use crate::policy::train::{TrainConfig, train};
        let pool: Vec<Parcel> = (0..30u32)
            .map(|i| Parcel::new(i, Dims::new(1 + (i % 3) as u16, 1 + (i / 3 % 3) as u16, 2)))
            .collect();
        let (cfg, model) = tiny(5, &pool);
        let teacher: Arc<dyn Teach> = Arc::new(SearchTeacher {
            model: model.clone(),
            cfg,
            opts: SearchOptions::default(),
            trials: 16,
            lookahead: 3,
        });
        let run = || {
            train(
                &pool,
                &TrainConfig {
                    pack: cfg,
                    net: NET,
                    init: Some(model.net.clone()),
                    teacher: Some(teacher.clone()),
                    dagger: 2,
                    updates: 0,
                    episodes_per_update: 3,
                    epochs: 1,
                    minibatch: 32,
                    val_episodes: 2,
                    val_every: 1,
                    keep_last: true,
                    seed: 4,
                    verbose: false,
                    ..TrainConfig::default()
                },
            )
            .unwrap()
        };
        let pool_of = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        let one = pool_of(1).install(run);
        let two = pool_of(2).install(run);
        assert_eq!(one.model.net.params(), two.model.net.params());
        assert_ne!(one.model.net.params(), model.net.params());
    }
}
