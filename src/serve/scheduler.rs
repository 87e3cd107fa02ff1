//! The cores a service's searches share: earliest deadline first, and each search's slice.
//!
//! A search holds a [`Core`] while it runs (its wall time is then its CPU time). When a core
//! comes free it goes to the waiting search whose deadline is earliest (a plan without a
//! deadline waits behind every one with one, first come first served among themselves), not to
//! the first to ask: under load a tight plan no longer waits behind a loose one.
//!
//! Anytime searches would each take all of their time, and the next in line would miss its
//! deadline. So a search granted a core gets a slice ([`Grant::slice`]): no more than
//! - its share of the cores over the last second's plans: `cores / (plans a second) · 0.8`,
//!   so that the cores keep up with the lines (idle cores go to whoever searches: one line
//!   alone gets all its deadline);
//! - for the `i`-th search waiting (earliest deadline first), its time left divided by the
//!   rounds of searches before it ends (`⌊i / cores⌋ + 2`), so that each waiting search still
//!   has a slice before its deadline.
//!
//! Written by hand: tokio's `Semaphore` is first-come-first-served, and no well-kept crate
//! hands async permits out by deadline. No thread spins: a waiting search is a parked future.

use std::cmp::Ordering as CmpOrdering;
use std::collections::{BinaryHeap, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

/// The share of the cores the searches aim to fill (the rest absorbs arrivals' bursts).
const FILL: f64 = 0.8;
/// How far back plan arrivals count towards the rate.
const RATE_WINDOW: Duration = Duration::from_secs(1);

/// The cores, and the searches waiting for one.
pub struct Cores {
    cores: usize,
    inner: Mutex<Inner>,
}

#[derive(Default)]
struct Inner {
    free: usize,
    waiting: BinaryHeap<Waiter>,
    next: u64,
    /// When the last plans asked for a core (within [`RATE_WINDOW`]).
    arrivals: VecDeque<Instant>,
}

struct Waiter {
    deadline: Option<Instant>,
    seq: u64,
    tx: oneshot::Sender<Core>,
}

impl Waiter {
    /// Earliest deadline first, then first come: as a max-heap's order.
    fn key(&self) -> (bool, Option<Instant>, u64) {
        (self.deadline.is_none(), self.deadline, self.seq)
    }
}

impl PartialEq for Waiter {
    fn eq(&self, o: &Self) -> bool {
        self.key() == o.key()
    }
}
impl Eq for Waiter {}
impl PartialOrd for Waiter {
    fn partial_cmp(&self, o: &Self) -> Option<CmpOrdering> {
        Some(self.cmp(o))
    }
}
impl Ord for Waiter {
    fn cmp(&self, o: &Self) -> CmpOrdering {
        // BinaryHeap pops the greatest: the earliest key is the greatest.
        o.key().cmp(&self.key())
    }
}

/// A core held by a search; dropping it hands it to the next waiting search.
pub struct Core {
    /// `None` once handed on ([`Cores::release`]).
    cores: Option<Arc<Cores>>,
}

impl Drop for Core {
    fn drop(&mut self) {
        if let Some(c) = self.cores.take() {
            c.release();
        }
    }
}

/// A core, and the most time the search holding it should take ([`Cores`]' slice).
pub struct Grant {
    pub core: Core,
    pub slice: Option<Duration>,
}

fn lock(m: &Mutex<Inner>) -> std::sync::MutexGuard<'_, Inner> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Cores {
    pub fn new(cores: usize) -> Arc<Cores> {
        let cores = cores.max(1);
        Arc::new(Cores {
            cores,
            inner: Mutex::new(Inner {
                free: cores,
                ..Inner::default()
            }),
        })
    }

    pub fn count(&self) -> usize {
        self.cores
    }

    /// Searches waiting for a core now.
    pub fn waiting(&self) -> usize {
        lock(&self.inner).waiting.len()
    }

    /// Waits for a core, served earliest `deadline` first. Dropping the future gives up the
    /// place in line (a core already handed to it goes on to the next).
    pub async fn acquire(self: &Arc<Self>, deadline: Option<Instant>) -> Grant {
        let rx = {
            let mut g = lock(&self.inner);
            let now = Instant::now();
            g.arrivals.push_back(now);
            while g
                .arrivals
                .front()
                .is_some_and(|&t| now.saturating_duration_since(t) > RATE_WINDOW)
            {
                g.arrivals.pop_front();
            }
            if g.free > 0 && g.waiting.is_empty() {
                g.free -= 1;
                let slice = self.slice(&g, now);
                drop(g);
                return Grant {
                    core: Core {
                        cores: Some(self.clone()),
                    },
                    slice,
                };
            }
            let (tx, rx) = oneshot::channel();
            let seq = g.next;
            g.next += 1;
            g.waiting.push(Waiter { deadline, seq, tx });
            rx
        };
        let core = rx
            .await
            .expect("a waiter's sender is dropped only after sending it a core");
        let slice = self.slice(&lock(&self.inner), Instant::now());
        Grant { core, slice }
    }

    /// The slice of a search granted a core now, with `g`'s searches still waiting.
    fn slice(&self, g: &Inner, now: Instant) -> Option<Duration> {
        let rate = g.arrivals.len() as f64 / RATE_WINDOW.as_secs_f64();
        let by_rate = (g.arrivals.len() >= 2)
            .then(|| Duration::from_secs_f64(FILL * self.cores as f64 / rate));
        let mut waiting: Vec<Option<Instant>> = g.waiting.iter().map(|w| w.deadline).collect();
        waiting.sort_by_key(|d| (d.is_none(), *d));
        let by_waiting = waiting
            .iter()
            .enumerate()
            .filter_map(|(i, d)| {
                let left = d.as_ref()?.saturating_duration_since(now);
                Some(left / (i / self.cores + 2) as u32)
            })
            .min();
        match (by_rate, by_waiting) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// A core came free: the earliest waiting search that still waits takes it.
    fn release(self: &Arc<Self>) {
        let mut g = lock(&self.inner);
        while let Some(w) = g.waiting.pop() {
            let core = Core {
                cores: Some(self.clone()),
            };
            match w.tx.send(core) {
                Ok(()) => return,
                Err(mut core) => {
                    // That search gave up waiting: the core goes to the next, not back
                    // through its drop.
                    core.cores = None;
                }
            }
        }
        g.free += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rt() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a runtime")
    }

    #[test]
    fn a_free_core_goes_to_the_earliest_deadline_not_the_first_to_ask() {
        rt().block_on(async {
            let cores = Cores::new(1);
            let held = cores.acquire(None).await;
            let t0 = Instant::now();
            let order = Arc::new(Mutex::new(Vec::new()));
            let mut tasks = Vec::new();
            // Asked in the order late, none, early, middle.
            for (name, d) in [
                ("late", Some(t0 + Duration::from_secs(30))),
                ("none", None),
                ("early", Some(t0 + Duration::from_secs(10))),
                ("middle", Some(t0 + Duration::from_secs(20))),
            ] {
                let (c, o) = (cores.clone(), order.clone());
                tasks.push(tokio::spawn(async move {
                    let g = c.acquire(d).await;
                    o.lock().unwrap().push(name);
                    drop(g);
                }));
                tokio::task::yield_now().await;
            }
            assert_eq!(cores.waiting(), 4);
            drop(held);
            for t in tasks {
                t.await.unwrap();
            }
            assert_eq!(
                *order.lock().unwrap(),
                vec!["early", "middle", "late", "none"]
            );
            assert_eq!(lock(&cores.inner).free, 1);
        });
    }

    #[test]
    fn a_search_that_gives_up_waiting_does_not_take_a_core_with_it() {
        rt().block_on(async {
            let cores = Cores::new(1);
            let held = cores.acquire(None).await;
            let c = cores.clone();
            let gave_up = tokio::time::timeout(Duration::from_millis(5), async move {
                c.acquire(Some(Instant::now())).await
            })
            .await;
            assert!(gave_up.is_err());
            drop(held);
            // The core is free again, not lost to the search that left.
            let again = tokio::time::timeout(Duration::from_secs(5), cores.acquire(None)).await;
            assert!(again.is_ok());
        });
    }

    #[test]
    fn the_slice_leaves_every_waiting_search_a_turn_before_its_deadline() {
        let cores = Cores::new(2);
        let now = Instant::now();
        let mut g = Inner {
            free: 0,
            ..Inner::default()
        };
        // No arrivals to speak of and no one waiting: the search keeps all its time.
        assert_eq!(cores.slice(&g, now), None);
        let mut receivers = Vec::new();
        for (i, left) in [100u64, 400, 90].into_iter().enumerate() {
            let (tx, rx) = oneshot::channel();
            receivers.push(rx);
            g.waiting.push(Waiter {
                deadline: Some(now + Duration::from_millis(left)),
                seq: i as u64,
                tx,
            });
        }
        // Earliest first: 90 ms (1st, ÷2), 100 ms (2nd, ÷2), 400 ms (3rd, ÷3 with 2 cores).
        assert_eq!(cores.slice(&g, now), Some(Duration::from_millis(45)));
        // 20 plans in the last second on 2 cores: 80 ms each at most.
        let mut quiet = Inner::default();
        quiet.arrivals.extend(std::iter::repeat_n(now, 20));
        assert_eq!(cores.slice(&quiet, now), Some(Duration::from_millis(80)));
    }
}
