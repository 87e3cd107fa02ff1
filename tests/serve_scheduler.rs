//! `serve`'s scheduler: many lines, one core, and a deliberately slow planner. Every plan is
//! answered within its deadline, and the core is shared (earliest deadline first, each search
//! cut to its slice) rather than taken whole by the first line to ask.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use packline::data::ItemTypes;
use packline::line::{Line, LineConfig, Mode, VecSource};
use packline::packing::{Bin, BinSpec, PackConfig};
use packline::parcel::{Dims, Parcel};
use packline::planner::{Budget, Decision, Explanation, Greedy, Planner};
use packline::policy::{Heuristic, HeuristicKind};
use packline::serve::client::request;
use packline::serve::{Client, Limits, Service};

/// A search that takes 5 ms a trial and runs until its time ends (or 1,000 trials without one,
/// five seconds: far past any deadline here), then answers first-fit's move.
struct Slow {
    inner: Greedy,
}

const TRIAL: Duration = Duration::from_millis(5);

impl Planner for Slow {
    fn name(&self) -> &str {
        "slow"
    }

    fn decide(&mut self, bin: &Bin, queue: &[Parcel], budget: &Budget) -> Decision {
        let start = Instant::now();
        let deadline = budget.deadline(start);
        let trials = budget.trials_or(1000);
        let mut done = 0;
        while done < trials && deadline.is_none_or(|d| Instant::now() + TRIAL < d) {
            std::thread::sleep(TRIAL);
            done += 1;
        }
        let mut d = self.inner.decide(bin, queue, budget);
        d.explanation = Explanation {
            trials: done,
            plan_ends: done,
            budget_ms: deadline.map(|d| (d - start).as_secs_f64() * 1e3),
            ..d.explanation
        };
        d.elapsed = start.elapsed();
        d
    }
}

fn first_fit(pack: PackConfig) -> Greedy {
    Greedy::new(Heuristic::new(HeuristicKind::FirstFit, 0, vec![]), pack)
}

fn line(id: u32, pack: PackConfig) -> Line {
    Line::new(
        LineConfig {
            id,
            name: format!("line {id}"),
            pack,
            lookahead: 2,
            budget: Budget::default(),
            timing: Default::default(),
            alpha_window: 4,
            alpha: packline::planner::AlphaMode::Calibrated,
        },
        Box::new(VecSource::new(Vec::new())),
        Box::new(first_fit(pack)),
        Box::new(Slow {
            inner: first_fit(pack),
        }),
        Mode::Mpc,
        Arc::new(ItemTypes::from_parcels(&[], 1)),
    )
}

#[test]
fn eight_lines_on_one_core_with_a_slow_search_meet_every_deadline() {
    const LINES: u32 = 8;
    const ROUNDS: usize = 3;
    const DEADLINE_MS: f64 = 400.0;
    let pack = PackConfig::for_bin(BinSpec {
        l: 20,
        w: 20,
        h: 20,
    });
    let lines = (1..=LINES).map(|id| line(id, pack)).collect();
    let service = Arc::new(Service::new(lines, None, Limits::default()).with_cores(1));
    let (listener, addr) = packline::serve::bind("127.0.0.1:0").unwrap();
    let stop: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
    let server = std::thread::spawn(move || service.run(listener, stop));
    let addr = addr.to_string();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let replies: Vec<serde_json::Value> = rt.block_on(async {
        let mut tasks = Vec::new();
        for id in 1..=LINES {
            let addr = addr.clone();
            tasks.push(tokio::spawn(async move {
                let mut c = Client::connect(&addr, None).await.unwrap();
                let mut out = Vec::new();
                for k in 0..ROUNDS as u32 {
                    for j in 0..2 {
                        let mut p = Parcel::new(0, Dims::new(4, 4, 4));
                        p.id = format!("l{id}-{k}-{j}");
                        c.expect(&request::scan(id, &p)).await.unwrap();
                    }
                    // Every line asks at once.
                    let v = c
                        .expect(&request::plan(id, Some(DEADLINE_MS)))
                        .await
                        .unwrap();
                    let placement: packline::packing::Placement =
                        serde_json::from_value(v["placement"].clone()).unwrap();
                    let parcel = v["parcel"].as_str().unwrap().to_string();
                    c.expect(&request::placed(id, &parcel, &placement))
                        .await
                        .unwrap();
                    out.push(v);
                }
                out
            }));
        }
        let mut all = Vec::new();
        for t in tasks {
            all.extend(t.await.unwrap());
        }
        all
    });
    stop.store(true, Ordering::SeqCst);
    server.join().unwrap().unwrap();
    assert_eq!(replies.len(), LINES as usize * ROUNDS);
    // The service's own clock: no plan answered past its deadline (a search that took its
    // whole time, one after another, would make the eighth wait seven deadlines).
    let late: Vec<&serde_json::Value> = replies.iter().filter(|v| v["late"] == true).collect();
    assert!(late.is_empty(), "late plans: {late:?}");
    // The core was shared: most plans were searched, not handed the policy's move, and each
    // search was cut to a slice of its time.
    let searched: Vec<&serde_json::Value> = replies
        .iter()
        .filter(|v| v["fallback"] == false && v["trials"].as_u64().unwrap() > 0)
        .collect();
    assert!(
        searched.len() * 2 > replies.len(),
        "only {} of {} plans searched: {replies:?}",
        searched.len(),
        replies.len()
    );
    for v in &searched {
        assert_eq!(v["time_from"], "deadline", "{v}");
        assert!(v["budget_ms"].as_f64().unwrap() < DEADLINE_MS, "{v}");
    }
}
