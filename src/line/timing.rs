//! How long a line's decision may search: anytime search.
//!
//! A search's packing grows with its time, and a line gives far more time than a fixed trial
//! count uses (an arm takes seconds a pick). So a line driven by a controller searches until
//! its deadline less the reserve, and the time comes from, in order:
//! 1. the controller's `plan` (`deadline_ms`), less the reserve;
//! 2. else the line's measured scan interval times `--scan-share` ([`TimePolicy::scan_share`]),
//!    at most [`TimePolicy::ceiling_ms`];
//! 3. else `--budget-ms`;
//! 4. else the model set's trial count (nothing to time it by).
//!
//! `--trials N` keeps a fixed count, for reproducible runs: then a deadline only caps it (as
//! [`Budget::capped`] says). Under a time, the set's trial count is the floor: a search whose
//! time ends before a quarter of them answers with the policy's move (`planner::mcts`).
//! Whatever the source, a service may cut the time further to share its cores among lines
//! (`serve::scheduler`'s slice).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::planner::Budget;

/// What chooses a line's decision time (`serve --scan-share`, `--max-decision-ms`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimePolicy {
    /// The share of the measured scan interval a decision may take when its `plan` names no
    /// deadline (0: the scan interval is not used).
    pub scan_share: f64,
    /// The most a decision timed by the scan interval takes, in ms.
    pub ceiling_ms: f64,
}

impl Default for TimePolicy {
    fn default() -> Self {
        TimePolicy {
            scan_share: 0.5,
            ceiling_ms: 10_000.0,
        }
    }
}

/// Where a decision's time came from (the placement's `time_from`, the log's, the console's).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeFrom {
    /// `--trials`: a fixed count (a deadline caps it).
    Trials,
    /// The plan's `deadline_ms`, less the reserve.
    Deadline,
    /// The line's measured scan interval times the share.
    ScanInterval,
    /// `--budget-ms`.
    Budget,
    /// Nothing timed it: the model set's trial count.
    SetTrials,
}

impl TimeFrom {
    pub fn as_str(self) -> &'static str {
        match self {
            TimeFrom::Trials => "trials",
            TimeFrom::Deadline => "deadline",
            TimeFrom::ScanInterval => "scan_interval",
            TimeFrom::Budget => "budget",
            TimeFrom::SetTrials => "set_trials",
        }
    }
}

/// The gaps between a line's last scans, for its scan interval.
#[derive(Clone, Debug, Default)]
pub struct ScanClock {
    last: Option<Instant>,
    gaps_ms: VecDeque<f64>,
}

/// Gaps the scan interval is the median of.
const GAPS: usize = 16;
/// Gaps shorter than this are a burst (a controller filling the queue at start-up or after a
/// stop), not the line's pace, and are not counted.
const MIN_GAP_MS: f64 = 10.0;

impl ScanClock {
    /// A scan arrived at `at`.
    pub fn scanned(&mut self, at: Instant) {
        if let Some(last) = self.last {
            let gap = at.saturating_duration_since(last).as_secs_f64() * 1e3;
            if gap >= MIN_GAP_MS {
                if self.gaps_ms.len() == GAPS {
                    self.gaps_ms.pop_front();
                }
                self.gaps_ms.push_back(gap);
            }
        }
        self.last = Some(at);
    }

    /// The median of the last gaps between scans, in ms, once there are 3 of them (gaps under
    /// 10 ms, a burst of scans, say nothing of the line's pace and are left out).
    pub fn interval_ms(&self) -> Option<f64> {
        if self.gaps_ms.len() < 3 {
            return None;
        }
        let mut g: Vec<f64> = self.gaps_ms.iter().copied().collect();
        g.sort_by(f64::total_cmp);
        Some(super::stats::quantile(&g, 0.5))
    }
}

/// The budget a decision runs under, and where its time came from: `configured` is the line's
/// `--trials` / `--budget-ms`, `deadline_left` the time to the plan's deadline less the
/// reserve, `scan_ms` the line's scan interval, and `share` a service's cut of the time to
/// share its cores (none: all of it).
pub fn choose(
    configured: &Budget,
    deadline_left: Option<Duration>,
    scan_ms: Option<f64>,
    policy: &TimePolicy,
    share: Option<Duration>,
) -> (Budget, TimeFrom) {
    let cut = |d: Duration| share.map_or(d, |s| d.min(s));
    if configured.trials.is_some() {
        // A fixed count is for reproducible runs: only the deadline caps it, not the share.
        let b = match deadline_left {
            Some(c) => configured.capped(c),
            None => *configured,
        };
        return (b, TimeFrom::Trials);
    }
    let by_scan = scan_ms
        .filter(|_| policy.scan_share > 0.0)
        .map(|i| Duration::from_secs_f64((i * policy.scan_share).min(policy.ceiling_ms) / 1e3));
    let (time, from) = match (deadline_left, by_scan, configured.time) {
        (Some(d), _, _) => (Some(d), TimeFrom::Deadline),
        (None, Some(s), _) => (Some(s), TimeFrom::ScanInterval),
        (None, None, Some(t)) => (Some(t), TimeFrom::Budget),
        (None, None, None) => (None, TimeFrom::SetTrials),
    };
    let b = match time {
        Some(t) => Budget {
            trials: None,
            time: Some(cut(t)),
            cap: None,
        },
        // The set's trials, cut by the share if the service needs the core back sooner.
        None => match share {
            Some(s) => Budget::default().capped(s),
            None => Budget::default(),
        },
    };
    (b, from)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn the_deadline_comes_first_then_the_scan_interval_then_the_budget() {
        let p = TimePolicy::default();
        let timed = Budget {
            time: Some(ms(40)),
            ..Budget::default()
        };
        let (b, from) = choose(&timed, Some(ms(70)), Some(400.0), &p, None);
        assert_eq!(
            (b.time, b.trials, from),
            (Some(ms(70)), None, TimeFrom::Deadline)
        );
        let (b, from) = choose(&timed, None, Some(400.0), &p, None);
        assert_eq!((b.time, from), (Some(ms(200)), TimeFrom::ScanInterval));
        let (b, from) = choose(&timed, None, None, &p, None);
        assert_eq!((b.time, from), (Some(ms(40)), TimeFrom::Budget));
        let (b, from) = choose(&Budget::default(), None, None, &p, None);
        assert_eq!((b, from), (Budget::default(), TimeFrom::SetTrials));
        // A share of 0 leaves the scan interval out; the ceiling bounds it.
        let off = TimePolicy {
            scan_share: 0.0,
            ..p
        };
        assert_eq!(
            choose(&timed, None, Some(400.0), &off, None).1,
            TimeFrom::Budget
        );
        let low = TimePolicy {
            ceiling_ms: 50.0,
            ..p
        };
        assert_eq!(
            choose(&timed, None, Some(400.0), &low, None).0.time,
            Some(ms(50))
        );
    }

    #[test]
    fn trials_stay_a_count_that_only_the_deadline_caps() {
        let p = TimePolicy::default();
        let fixed = Budget {
            trials: Some(300),
            ..Budget::default()
        };
        let (b, from) = choose(&fixed, Some(ms(70)), Some(400.0), &p, Some(ms(30)));
        assert_eq!(from, TimeFrom::Trials);
        assert_eq!((b.trials, b.time, b.cap), (Some(300), None, Some(ms(70))));
        // Without a deadline nothing cuts it: the same count as `run --trials 300`.
        assert_eq!(choose(&fixed, None, None, &p, Some(ms(30))).0, fixed);
        assert_eq!(choose(&fixed, None, None, &p, None).0, fixed);
    }

    #[test]
    fn a_services_share_cuts_any_time() {
        let p = TimePolicy::default();
        let (b, _) = choose(&Budget::default(), Some(ms(200)), None, &p, Some(ms(25)));
        assert_eq!(b.time, Some(ms(25)));
        let (b, from) = choose(&Budget::default(), None, None, &p, Some(ms(25)));
        assert_eq!((b.cap, from), (Some(ms(25)), TimeFrom::SetTrials));
    }

    #[test]
    fn the_scan_interval_is_the_median_gap_once_three_are_seen() {
        let mut c = ScanClock::default();
        let t0 = Instant::now();
        c.scanned(t0);
        c.scanned(t0 + ms(400));
        c.scanned(t0 + ms(800));
        assert_eq!(c.interval_ms(), None);
        c.scanned(t0 + ms(1300));
        assert_eq!(c.interval_ms(), Some(400.0));
        // One long pause does not move the median.
        c.scanned(t0 + ms(9300));
        assert_eq!(c.interval_ms(), Some(400.0));
        // A burst of scans at once is not a pace, nor does it move one.
        let mut burst = ScanClock::default();
        for k in 0..10 {
            burst.scanned(t0 + Duration::from_micros(k * 50));
        }
        assert_eq!(burst.interval_ms(), None);
        for k in 0..8 {
            c.scanned(t0 + ms(9300) + Duration::from_micros(k * 50));
        }
        assert_eq!(c.interval_ms(), Some(400.0));
    }
}
