//! The shift alarm: the mean familiarity of a line's last decisions, against two thresholds.

use std::collections::VecDeque;

use super::*;

/// Mean familiarity α below which the shift alarm is raised (the console also colours parcels
/// below it with the theme's `warn`). On i.i.d. parcels of the line's own mix the mean of 20
/// hovers about 0.5 (the jd-like pool); a batch of unseen sizes takes it near 0.1.
pub const SHIFT_ALARM_ALPHA: f64 = 0.3;
/// Mean familiarity at or above which a raised alarm clears (apart from the raising threshold,
/// so that a mean that hovers near one does not toggle the alarm).
pub const SHIFT_CLEAR_ALPHA: f64 = 0.4;
/// The decisions whose mean familiarity the shift alarm watches.
pub const SHIFT_ALARM_PARCELS: usize = 20;

/// Decisions an alarm's state holds before it may change again (raised, it stays at least this
/// long; cleared, it is not raised again sooner): an operator sees an alarm long enough to read
/// it, and a mean that crosses both thresholds within a few parcels does not flash.
pub const SHIFT_ALARM_DWELL: u64 = 60;

/// The familiarity of the last decisions, for the shift alarm.
#[derive(Clone, Debug, Default)]
pub(super) struct ShiftWatch {
    on: bool,
    last: VecDeque<f64>,
    /// The step of the last change, if there was one.
    changed_at: Option<u64>,
}

impl ShiftWatch {
    /// Counts a decision of familiarity `alpha`; the alarm's change, if this one makes it.
    pub(super) fn observe(&mut self, line: u32, step: u64, alpha: f64) -> Option<ShiftAlarm> {
        if self.last.len() == SHIFT_ALARM_PARCELS {
            self.last.pop_front();
        }
        self.last.push_back(alpha);
        if self.last.len() < SHIFT_ALARM_PARCELS {
            return None;
        }
        let mean = self.last.iter().sum::<f64>() / self.last.len() as f64;
        let low = if self.on {
            mean < SHIFT_CLEAR_ALPHA
        } else {
            mean < SHIFT_ALARM_ALPHA
        };
        let dwelt = self
            .changed_at
            .is_none_or(|at| step.saturating_sub(at) >= SHIFT_ALARM_DWELL);
        if low == self.on || !dwelt {
            return None;
        }
        self.on = low;
        self.changed_at = Some(step);
        Some(ShiftAlarm {
            line,
            step,
            on: low,
            alpha: mean,
            parcels: self.last.len(),
            threshold: if low {
                SHIFT_ALARM_ALPHA
            } else {
                SHIFT_CLEAR_ALPHA
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_alarm_holds_for_its_dwell_before_it_clears() {
        let mut w = ShiftWatch::default();
        let mut changes = Vec::new();
        // 20 unusual parcels raise it; usual ones at once would clear it after a few.
        for step in 0..200u64 {
            let alpha = if (20..45).contains(&step) { 0.0 } else { 1.0 };
            if let Some(a) = w.observe(1, step, alpha) {
                changes.push((step, a.on));
            }
        }
        assert_eq!(changes.len(), 2, "{changes:?}");
        let ((up, true), (down, false)) = (changes[0], changes[1]) else {
            panic!("{changes:?}")
        };
        assert!(down - up >= SHIFT_ALARM_DWELL, "{changes:?}");
    }
}
