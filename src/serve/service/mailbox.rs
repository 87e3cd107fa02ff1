//! Each watcher's bounded mailbox: it keeps the latest view of a line and counts what it drops.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// What a watcher has not read yet: the latest view of each line, nothing older. A view that
/// arrives before the last one of its line was written replaces it (and is counted), so a
/// watcher that reads slowly, or never, holds at most one view per line.
pub(super) struct Mailbox {
    pub(super) latest: Mutex<Vec<Option<Arc<str>>>>,
    pub(super) ready: tokio::sync::Notify,
    /// Views replaced before they were written.
    pub(super) dropped: AtomicU64,
    /// The connection has ended: the lines stop posting to it.
    pub(super) closed: AtomicBool,
}

impl Mailbox {
    pub(super) fn new(lines: usize) -> Self {
        Mailbox {
            latest: Mutex::new(vec![None; lines]),
            ready: tokio::sync::Notify::new(),
            dropped: AtomicU64::new(0),
            closed: AtomicBool::new(false),
        }
    }

    /// Posts `view` of line index `i`, replacing one not yet written.
    pub(super) fn post(&self, i: usize, view: &Arc<str>) {
        let mut latest = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(slot) = latest.get_mut(i)
            && slot.replace(view.clone()).is_some()
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        drop(latest);
        self.ready.notify_one();
    }

    /// The views posted since the last call, in line order.
    pub(super) fn take(&self) -> Vec<Arc<str>> {
        let mut latest = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        latest.iter_mut().filter_map(Option::take).collect()
    }
}
