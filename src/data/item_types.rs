//! The item-type table: parcel sizes discretised into a finite vocabulary, with the probability of
//! each type counted on a training stream (Laplace-smoothed). The planner's familiarity score and
//! the evaluation's Shift split both read it.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::parcel::{Dims, Parcel};

/// A discrete item type: the parcel's edges, longest first, each divided by the bucket width.
pub type TypeKey = [u16; 3];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ItemTypes {
    /// Bucket width in grid cells.
    pub bucket: u16,
    /// Number of types in the vocabulary (for smoothing): every sorted triple of buckets up to
    /// the largest edge seen, plus one.
    pub vocabulary: u64,
    /// Parcels counted.
    pub total: u64,
    counts: BTreeMap<String, u64>,
}

fn key_string(k: TypeKey) -> String {
    format!("{}-{}-{}", k[0], k[1], k[2])
}

impl ItemTypes {
    /// A default bucket width for a bin: a sixteenth of its shortest edge (5 cm for the JD cage,
    /// 1 for a 10³ bin).
    pub fn default_bucket(bin_min_edge: u16) -> u16 {
        (bin_min_edge / 16).max(1)
    }

    /// Counts the item types of `parcels`.
    pub fn from_parcels(parcels: &[Parcel], bucket: u16) -> Self {
        let bucket = bucket.max(1);
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        let mut max_edge = 1u16;
        for p in parcels {
            max_edge = max_edge.max(p.dims.sorted_desc()[0]);
            *counts
                .entry(key_string(Self::key(p.dims, bucket)))
                .or_default() += 1;
        }
        // Sorted triples a >= b >= c over m buckets: C(m + 2, 3).
        let m = (max_edge / bucket) as u64 + 1;
        let vocabulary = (m * (m + 1) * (m + 2) / 6 + 1).max(counts.len() as u64 + 1);
        ItemTypes {
            bucket,
            vocabulary,
            total: parcels.len() as u64,
            counts,
        }
    }

    pub fn key(dims: Dims, bucket: u16) -> TypeKey {
        let e = dims.sorted_desc();
        [e[0] / bucket, e[1] / bucket, e[2] / bucket]
    }

    pub fn type_of(&self, dims: Dims) -> TypeKey {
        Self::key(dims, self.bucket)
    }

    /// A short label for a type, e.g. `6-4-2`.
    pub fn label(&self, dims: Dims) -> String {
        key_string(self.type_of(dims))
    }

    pub fn count(&self, dims: Dims) -> u64 {
        self.counts
            .get(&key_string(self.type_of(dims)))
            .copied()
            .unwrap_or(0)
    }

    /// Each type seen in training, as one size of it (its buckets' middles, longest edge first,
    /// at least one cell), with its count: the table to draw training-like parcels from.
    pub fn representatives(&self) -> Vec<(Dims, u64)> {
        let b = self.bucket;
        let edge = |k: &str| -> u16 { k.parse::<u16>().map_or(1, |k| (k * b + b / 2).max(1)) };
        self.counts
            .iter()
            .filter_map(|(key, &c)| {
                let e: Vec<u16> = key.split('-').map(edge).collect();
                (e.len() == 3).then(|| (Dims::new(e[0], e[1], e[2]), c))
            })
            .collect()
    }

    /// Number of distinct types seen in training.
    pub fn distinct(&self) -> usize {
        self.counts.len()
    }

    /// P(type), Laplace-smoothed: (count + 1) / (total + vocabulary).
    pub fn prob(&self, dims: Dims) -> f64 {
        (self.count(dims) + 1) as f64 / (self.total + self.vocabulary) as f64
    }

    pub fn log_prob(&self, dims: Dims) -> f64 {
        self.prob(dims).ln()
    }

    /// The probability of the type of a parcel drawn from the training data itself,
    /// E[P(type)] = Σ P(t)²: what "as familiar as usual" means for the calibrated familiarity.
    pub fn typical_prob(&self) -> f64 {
        let denom = (self.total + self.vocabulary) as f64;
        let seen: f64 = self
            .counts
            .values()
            .map(|&c| ((c + 1) as f64 / denom).powi(2))
            .sum();
        let unseen =
            self.vocabulary.saturating_sub(self.counts.len() as u64) as f64 / (denom * denom);
        seen + unseen
    }

    /// Mean log-probability of the parcels of a window (the Shift split ranks windows by it).
    pub fn mean_log_prob(&self, window: &[Parcel]) -> f64 {
        if window.is_empty() {
            return 0.0;
        }
        window.iter().map(|p| self.log_prob(p.dims)).sum::<f64>() / window.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probabilities_are_smoothed_and_ordered() {
        let mut ps: Vec<Parcel> = (0..90)
            .map(|i| Parcel::new(i, Dims::new(10, 8, 4)))
            .collect();
        ps.extend((90..100).map(|i| Parcel::new(i, Dims::new(30, 20, 20))));
        let t = ItemTypes::from_parcels(&ps, 5);
        let common = t.prob(Dims::new(8, 10, 4));
        let rare = t.prob(Dims::new(30, 20, 20));
        let unseen = t.prob(Dims::new(3, 3, 3));
        assert!(common > rare && rare > unseen && unseen > 0.0);
        assert_eq!(
            t.type_of(Dims::new(8, 10, 4)),
            t.type_of(Dims::new(10, 8, 4))
        );
        let window_common: Vec<Parcel> = ps[..10].to_vec();
        let window_rare: Vec<Parcel> = ps[90..].to_vec();
        assert!(t.mean_log_prob(&window_common) > t.mean_log_prob(&window_rare));
    }
}
