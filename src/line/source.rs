//! Where a line's parcels come from: a finite stream or the generator.

use std::collections::VecDeque;

use crate::data::{GenOptions, Preset, generate};
use crate::parcel::Parcel;

/// Where a line's parcels come from.
pub trait ParcelSource: Send {
    /// The next parcel, or `None` when the stream has ended.
    fn next_parcel(&mut self) -> Option<Parcel>;
}

/// A finite stream (a CSV file, the parcels of a logged line).
pub struct VecSource {
    parcels: std::vec::IntoIter<Parcel>,
}

impl VecSource {
    pub fn new(parcels: Vec<Parcel>) -> Self {
        VecSource {
            parcels: parcels.into_iter(),
        }
    }
}

impl ParcelSource for VecSource {
    fn next_parcel(&mut self) -> Option<Parcel> {
        self.parcels.next()
    }
}

/// An endless generated stream, made a chunk at a time from derived seeds.
pub struct GeneratorSource {
    preset: Preset,
    seed: u64,
    chunk: u64,
    buffer: VecDeque<Parcel>,
    next_seq: u32,
}

impl GeneratorSource {
    pub fn new(preset: Preset, seed: u64) -> Self {
        GeneratorSource {
            preset,
            seed,
            chunk: 0,
            buffer: VecDeque::new(),
            next_seq: 0,
        }
    }
}

impl ParcelSource for GeneratorSource {
    fn next_parcel(&mut self) -> Option<Parcel> {
        if self.buffer.is_empty() {
            let opts = GenOptions {
                n: 2000,
                seed: self.seed.wrapping_mul(0x9e37_79b9).wrapping_add(self.chunk),
                ..Default::default()
            };
            self.chunk += 1;
            self.buffer.extend(generate(self.preset, &opts).ok()?);
        }
        let mut p = self.buffer.pop_front()?;
        p.seq = self.next_seq;
        p.id = format!("P{}", self.next_seq);
        self.next_seq += 1;
        Some(p)
    }
}
