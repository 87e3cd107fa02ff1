//! The ids a line has scanned lately, to refuse a duplicate scan: a bounded set, the oldest
//! forgotten first.
//!
//! An id is kept as a 128-bit digest (two SipHash-1-3 passes with fixed keys), not as a
//! string: a set and an order of plain numbers are a few large allocations, where a string an id
//! was one small allocation each, and a resume allocates those among the whole chain of logs it
//! decodes. Each id left standing when the chain is freed kept a page from going back to the
//! system: the soak's RSS (`docs/experiments/soak.py`) grew 0.7 MB a resume, while the ids themselves were
//! 0.1 MB of it. Two different ids share a digest with probability about n²/2¹²⁹ for n ids (n =
//! [`SEEN_IDS`]: 10⁻²⁹), so a duplicate is never refused in error in practice. About 40 bytes an
//! id; at [`SEEN_IDS`] a line holds under 1 MB.

use std::collections::{HashSet, VecDeque};
use std::hash::{DefaultHasher, Hash, Hasher};

/// How many scanned ids a line remembers to refuse duplicates: a day of a line's parcels at
/// [`super::LINE_RATE`] (0.25 a second), 21,600.
pub const SEEN_IDS: usize = 21_600;

/// The ids scanned lately, at most `cap`, the oldest forgotten first; and the newest, whole.
#[derive(Debug)]
pub struct SeenIds {
    set: HashSet<u128>,
    order: VecDeque<u128>,
    last: Option<String>,
    cap: usize,
}

impl Default for SeenIds {
    fn default() -> Self {
        SeenIds::with_cap(SEEN_IDS)
    }
}

/// The id's digest: SipHash-1-3 with the standard library's fixed keys, of (0, id) and (1, id).
fn digest(id: &str) -> u128 {
    let half = |salt: u8| {
        let mut h = DefaultHasher::new();
        salt.hash(&mut h);
        id.hash(&mut h);
        h.finish() as u128
    };
    (half(0) << 64) | half(1)
}

impl SeenIds {
    pub fn with_cap(cap: usize) -> Self {
        SeenIds {
            set: HashSet::new(),
            order: VecDeque::new(),
            last: None,
            cap: cap.max(1),
        }
    }

    pub fn contains(&self, id: &str) -> bool {
        self.set.contains(&digest(id))
    }

    /// Remembers `id` (the newest), forgetting the oldest past the cap.
    pub fn insert(&mut self, id: &str) {
        self.last = Some(id.to_string());
        let d = digest(id);
        if !self.set.insert(d) {
            return;
        }
        self.order.push_back(d);
        if self.order.len() > self.cap
            && let Some(old) = self.order.pop_front()
        {
            self.set.remove(&old);
        }
    }

    /// The newest id.
    pub fn last(&self) -> Option<&str> {
        self.last.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_oldest_id_goes_first() {
        let mut s = SeenIds::with_cap(3);
        for id in ["a", "b", "c", "b", "d"] {
            s.insert(id);
        }
        // "b" again is no new arrival; "d" pushes "a" out.
        assert_eq!(s.order.len(), 3);
        assert!(!s.contains("a"));
        assert!(s.contains("b") && s.contains("c") && s.contains("d"));
        assert!(!s.contains("e") && !s.contains(""));
        assert_eq!(s.last(), Some("d"));
        s.insert("e");
        assert!(!s.contains("b") && s.contains("c") && s.contains("e"));
        // The digest is a function of the id alone (the same in every process).
        assert_eq!(digest("parcel-17"), digest("parcel-17"));
        assert_ne!(digest("parcel-17"), digest("parcel-71"));
    }
}
