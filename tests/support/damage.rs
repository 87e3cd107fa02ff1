//! Seeded damage to a log's bytes, shared by `tests/log_fuzz.rs` and `examples/fuzz_logs.rs`.

use rand::Rng;

/// What was done to a copy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// One byte set to a random value.
    Flip,
    /// The file cut at a random length.
    Truncate,
    /// Eight bytes (a record's length field, or anything that might be one) set to a huge or a
    /// plausible wrong length.
    Length,
}

/// A damaged copy of `good`.
pub fn damage(good: &[u8], kind: Kind, rng: &mut impl Rng) -> Vec<u8> {
    match kind {
        Kind::Flip => {
            let mut b = good.to_vec();
            let at = rng.gen_range(0..b.len());
            b[at] = rng.r#gen();
            b
        }
        Kind::Truncate => good[..rng.gen_range(0..good.len())].to_vec(),
        Kind::Length => {
            let mut b = good.to_vec();
            let at = rng.gen_range(0..b.len().saturating_sub(9));
            let len: u64 = if rng.gen_bool(0.5) {
                rng.r#gen()
            } else {
                rng.gen_range(0..1 << 20)
            };
            b[at + 1..at + 9].copy_from_slice(&len.to_le_bytes());
            b
        }
    }
}
