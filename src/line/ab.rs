//! The A/B comparison of PROD and MPC an operator acts on: what the console's A/B panel and the
//! site overview show, computed here so that drawing code only formats it.
//!
//! **Paired (lines on the same stream).** Bin k of two lines holds different parcels once one
//! mode packs more per bin, so bins are not paired by index. The modes are compared on the same
//! parcels instead: a bin that took `n` parcels spends `1/n` of a cage on each of them, so the
//! cages a line used for any stretch of the stream are the sum of its parcels' shares, exact at
//! its own bin boundaries and pro rata inside a bin. The stretches are **blocks**: runs of
//! [`BLOCK_BINS`] consecutive closed bins of a reference line (the line with the most closed
//! bins, whatever its mode; its bins give each block's parcels and their volume exactly). For a
//! block, a line counts for a mode when every bin it used for the block's parcels is closed and
//! pure in that mode. Then, over the blocks where both modes count:
//!
//! - **cages per 1,000 parcels** of each mode: `1000 · Σ cages / Σ parcels`;
//! - **utilization over the same parcels**: `Σ volume / Σ cages` (volume in cages), each mode;
//! - **Δ = MPC − PROD** of those two, with a 95% interval from the blocks as batch means:
//!   `Δ ± t(b − 1) · sd(Δ_block) / √b`, where `Δ_block` is the block's own difference and `b`
//!   the number of blocks. A block spans several bins of every line, so that neighbouring
//!   blocks share at most the one bin that straddles their border. Below [`MIN_BLOCKS`] blocks
//!   no interval is shown. Intervals are clipped to [−1, 1] (Δ) and [0, 1] (utilization).
//!
//! Where a line holds several lines of one mode, each block averages their cages.
//!
//! A bin that saw a switch (decisions in both modes) counts for neither mode: it is `mixed`,
//! and a block that needs it is left out for that line.
//!
//! **Unpaired (each line its own parcels).** Each mode's pure closed bins: their mean
//! utilization, with Student's t interval from [`MIN_BINS`] bins on. The rows are not
//! comparable, and the panel says so.

use super::stats::t_975;
use super::{ClosedBin, Mode};

/// Consecutive closed bins of the reference line per block.
pub const BLOCK_BINS: usize = 3;
/// Blocks below which the paired A/B shows no interval and no verdict but `too few bins`.
pub const MIN_BLOCKS: usize = 5;
/// Bins below which a mode's unpaired mean shows no interval.
pub const MIN_BINS: usize = 5;

/// What the paired A/B says of MPC against PROD.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// The interval is above 0.
    Ahead,
    /// The interval is below 0.
    Behind,
    /// The interval holds 0.
    NotYet,
    /// Fewer than [`MIN_BLOCKS`] blocks: `bins` of the reference line's bins compared so far.
    TooFew { bins: usize },
}

/// One mode over the compared parcels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeRow {
    /// Cages per 1,000 parcels.
    pub cages_per_1000: f64,
    /// Volume of the compared parcels over the cages used for them.
    pub utilization: f64,
    /// Its 95% interval over the blocks, from [`MIN_BLOCKS`] blocks on.
    pub interval: Option<(f64, f64)>,
}

/// The paired A/B of lines on one stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Paired {
    pub prod: ModeRow,
    pub mpc: ModeRow,
    /// Blocks where both modes count.
    pub blocks: usize,
    /// The reference line's bins in those blocks.
    pub bins: usize,
    /// Parcels compared.
    pub parcels: u64,
    /// MPC − PROD utilization over the same parcels.
    pub delta: f64,
    pub interval: Option<(f64, f64)>,
    pub verdict: Verdict,
}

impl Paired {
    /// The verdict's words alone, for a narrow panel: [`Paired::verdict_text`] without the
    /// figures of `not yet`.
    pub fn verdict_head(&self) -> String {
        match self.verdict {
            Verdict::NotYet => "not yet: the interval holds 0".to_string(),
            _ => self.verdict_text(),
        }
    }

    /// The verdict in words, e.g. `MPC ahead: +4.1 pp [+1.2, +7.0], 74 bins`.
    pub fn verdict_text(&self) -> String {
        let pp = |x: f64| format!("{:+.1}", x * 100.0);
        let with = |word: &str| match self.interval {
            Some((lo, hi)) => format!(
                "MPC {word}: {} pp [{}, {}], {} bins",
                pp(self.delta),
                pp(lo),
                pp(hi),
                self.bins
            ),
            None => format!("MPC {word}"),
        };
        match self.verdict {
            Verdict::Ahead => with("ahead"),
            Verdict::Behind => with("behind"),
            Verdict::NotYet => format!(
                "{} ({} pp [{}, {}], {} bins)",
                self.verdict_head(),
                pp(self.delta),
                pp(self.interval.map_or(0.0, |i| i.0)),
                pp(self.interval.map_or(0.0, |i| i.1)),
                self.bins
            ),
            Verdict::TooFew { bins } => format!(
                "too few bins: {bins} of {} compared",
                MIN_BLOCKS * BLOCK_BINS
            ),
        }
    }
}

/// Mean, and the 95% batch-means interval around `centre` clipped to `[lo, hi]`, of per-block
/// values `v`; no interval below [`MIN_BLOCKS`].
fn around(centre: f64, v: &[f64], clip: (f64, f64)) -> Option<(f64, f64)> {
    if v.len() < MIN_BLOCKS {
        return None;
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    let h = t_975(v.len() - 1) * (var / n).sqrt();
    Some(((centre - h).max(clip.0), (centre + h).min(clip.1)))
}

/// Cages line `bins` used for the parcels `[s, e)`, and the mode they count for: `None` where
/// one of those bins is not closed, missing or `mixed`, or they were packed in both modes.
fn cages(bins: &[ClosedBin], s: u64, e: u64) -> Option<(Mode, f64)> {
    // The first bin that ends past s.
    let i = bins.partition_point(|b| b.end() <= s);
    let (mut at, mut cages, mut mode) = (s, 0.0, None);
    for b in &bins[i..] {
        if at >= e {
            break;
        }
        if b.first > at || b.items == 0 {
            return None;
        }
        let m = b.counts_for()?;
        if mode.is_some_and(|x| x != m) {
            return None;
        }
        mode = Some(m);
        let upto = b.end().min(e);
        cages += (upto - at) as f64 / b.items as f64;
        at = upto;
    }
    (at >= e).then_some((mode?, cages))
}

/// The paired A/B of `lines` (each line's closed bins in order, all on the same stream);
/// `None` until some line has closed a bin.
pub fn paired(lines: &[&[ClosedBin]]) -> Option<Paired> {
    let reference = lines
        .iter()
        .enumerate()
        .max_by_key(|(i, b)| (b.len(), std::cmp::Reverse(*i)))
        .map(|(_, b)| *b)
        .filter(|b| !b.is_empty())?;
    let (mut du, mut up, mut um) = (Vec::new(), Vec::new(), Vec::new());
    let (mut vol, mut cp, mut cm, mut parcels) = (0.0, 0.0, 0.0, 0u64);
    for block in reference.chunks_exact(BLOCK_BINS) {
        let contiguous = block.windows(2).all(|w| w[1].first == w[0].end());
        if !contiguous {
            continue;
        }
        let (s, e) = (block[0].first, block[BLOCK_BINS - 1].end());
        let v: f64 = block.iter().map(|b| b.utilization).sum();
        let (mut p, mut m) = (Vec::new(), Vec::new());
        for l in lines {
            match cages(l, s, e) {
                Some((Mode::Prod, c)) => p.push(c),
                Some((Mode::Mpc, c)) => m.push(c),
                None => {}
            }
        }
        if p.is_empty() || m.is_empty() {
            continue;
        }
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let (p, m) = (mean(&p), mean(&m));
        up.push(v / p);
        um.push(v / m);
        du.push(v / m - v / p);
        vol += v;
        cp += p;
        cm += m;
        parcels += e - s;
    }
    let blocks = du.len();
    let bins = blocks * BLOCK_BINS;
    if blocks == 0 {
        let empty = ModeRow {
            cages_per_1000: 0.0,
            utilization: 0.0,
            interval: None,
        };
        return Some(Paired {
            prod: empty,
            mpc: empty,
            blocks,
            bins,
            parcels,
            delta: 0.0,
            interval: None,
            verdict: Verdict::TooFew { bins },
        });
    }
    let row = |c: f64, per_block: &[f64]| ModeRow {
        cages_per_1000: 1000.0 * c / parcels as f64,
        utilization: vol / c,
        interval: around(vol / c, per_block, (0.0, 1.0)),
    };
    let (prod, mpc) = (row(cp, &up), row(cm, &um));
    let delta = mpc.utilization - prod.utilization;
    let interval = around(delta, &du, (-1.0, 1.0));
    let verdict = match interval {
        None => Verdict::TooFew { bins },
        Some((lo, _)) if lo > 0.0 => Verdict::Ahead,
        Some((_, hi)) if hi < 0.0 => Verdict::Behind,
        Some(_) => Verdict::NotYet,
    };
    Some(Paired {
        prod,
        mpc,
        blocks,
        bins,
        parcels,
        delta,
        interval,
        verdict,
    })
}

/// The pure closed bins of one mode over all lines (unpaired).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeSummary {
    pub bins: usize,
    /// Mean utilization.
    pub utilization: f64,
    /// Its 95% interval (Student's t, clipped to [0, 1]), from [`MIN_BINS`] bins on.
    pub interval: Option<(f64, f64)>,
    /// Mean items per bin.
    pub items: f64,
    /// Mean of the bins' median decision ms.
    pub ms: f64,
}

/// The closed bins of every line that count for `mode` (`mixed` ones count for neither).
pub fn mode_summary(lines: &[&[ClosedBin]], mode: Mode) -> ModeSummary {
    let bins: Vec<&ClosedBin> = lines
        .iter()
        .flat_map(|l| l.iter())
        .filter(|c| c.counts_for() == Some(mode))
        .collect();
    let n = bins.len().max(1) as f64;
    let utils: Vec<f64> = bins.iter().map(|b| b.utilization).collect();
    let (m, h) = super::stats::mean_ci(&utils);
    ModeSummary {
        bins: bins.len(),
        utilization: m,
        interval: (bins.len() >= MIN_BINS).then(|| ((m - h).max(0.0), (m + h).min(1.0))),
        items: bins.iter().map(|b| b.items as f64).sum::<f64>() / n,
        ms: bins.iter().map(|b| b.ms_median).sum::<f64>() / n,
    }
}

/// Bins that count for neither mode, over all lines.
pub fn mixed(lines: &[&[ClosedBin]]) -> usize {
    lines
        .iter()
        .flat_map(|l| l.iter())
        .filter(|c| c.mixed)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bins of `items` parcels each and utilizations `u`, back to back from parcel 0.
    fn line(mode: Mode, bins: &[(usize, f64)]) -> Vec<ClosedBin> {
        let mut first = 0;
        bins.iter()
            .enumerate()
            .map(|(i, &(items, utilization))| {
                let b = ClosedBin {
                    bin: i as u32,
                    mode,
                    mixed: false,
                    first,
                    utilization,
                    items,
                    ms_median: 0.0,
                };
                first += items as u64;
                b
            })
            .collect()
    }

    #[test]
    fn cages_are_shares_of_bins_over_a_stretch_of_parcels() {
        let l = line(Mode::Mpc, &[(10, 0.5), (20, 0.6), (10, 0.7)]);
        // Parcels 5..35: half of bin 0, all of bin 1, half of bin 2.
        assert_eq!(cages(&l, 5, 35), Some((Mode::Mpc, 2.0)));
        assert_eq!(cages(&l, 0, 10), Some((Mode::Mpc, 1.0)));
        // Past the last closed bin: not known.
        assert_eq!(cages(&l, 30, 41), None);
        let mut m = l.clone();
        m[1].mixed = true;
        assert_eq!(cages(&m, 0, 10), Some((Mode::Mpc, 1.0)));
        assert_eq!(cages(&m, 5, 15), None, "a mixed bin counts for neither");
    }

    #[test]
    fn the_paired_statistic_matches_a_hand_computation() {
        // PROD packs 10 parcels a bin; MPC 12, then 15 and so on. Both see the same parcels.
        // Each PROD bin is 0.6 full, so a block of 3 PROD bins (30 parcels) holds 1.8 cages'
        // volume. The reference is the line with the most bins: PROD.
        let prod = line(Mode::Prod, &[(10, 0.6); 15]);
        // Two MPC lines. A packs 15 parcels a bin: 2 cages a block. B packs 10 a bin in
        // blocks 0, 2, 4 (3 cages) and 15 in blocks 1, 3 (2 cages). Their mean: 2.5 cages
        // (utilization 1.8 / 2.5 = 0.72) and 2 cages (0.9).
        let a = line(Mode::Mpc, &[(15, 0.0); 10]);
        let sizes: Vec<(usize, f64)> = (0..5)
            .flat_map(|k| {
                if k % 2 == 0 {
                    vec![(10, 0.0); 3]
                } else {
                    vec![(15, 0.0); 2]
                }
            })
            .collect();
        let b = line(Mode::Mpc, &sizes);
        let lines = [&prod[..], &a[..], &b[..]];
        let p = paired(&lines).unwrap();
        assert_eq!(p.blocks, 5, "{p:?}");
        assert_eq!(p.bins, 15);
        assert_eq!(p.parcels, 150);
        // Cages: PROD 15, MPC 3 · 2.5 + 2 · 2 = 11.5, per 1000 parcels 100 and 76.67.
        assert!((p.prod.cages_per_1000 - 100.0).abs() < 1e-9, "{p:?}");
        assert!((p.mpc.cages_per_1000 - 11.5 / 150.0 * 1000.0).abs() < 1e-9);
        // Utilization over the same parcels: 9 cages of volume over 15 and 11.5 cages.
        assert!((p.prod.utilization - 0.6).abs() < 1e-12);
        assert!((p.mpc.utilization - 9.0 / 11.5).abs() < 1e-12);
        let delta = 9.0 / 11.5 - 0.6;
        assert!((p.delta - delta).abs() < 1e-12);
        // Per block: 0.72 − 0.6 = 0.12 three times, 0.9 − 0.6 = 0.3 twice. Mean 0.192,
        // sample variance (3 · 0.072² + 2 · 0.108²) / 4 = 0.00972, t(4) = 2.776445, so the
        // half-width is 2.776445 · √0.00972 / √5 = 0.12242, around Δ = 0.18261: [+6.0, +30.5].
        let h = 2.776_445_105 * (0.00972f64).sqrt() / 5f64.sqrt();
        assert!((h - 0.12242).abs() < 1e-4);
        let (lo, hi) = p.interval.unwrap();
        assert!((lo - (delta - h)).abs() < 1e-6, "{lo} {}", delta - h);
        assert!((hi - (delta + h)).abs() < 1e-6);
        assert_eq!(p.verdict, Verdict::Ahead);
        assert_eq!(
            p.verdict_text(),
            "MPC ahead: +18.3 pp [+6.0, +30.5], 15 bins"
        );
        // Four blocks are too few for an interval.
        let short = [&prod[..12], &a[..8], &b[..9]];
        let p = paired(&short).unwrap();
        assert_eq!(p.verdict, Verdict::TooFew { bins: 12 });
        assert_eq!(p.interval, None);
        assert_eq!(p.verdict_text(), "too few bins: 12 of 15 compared");
    }

    #[test]
    fn a_level_ab_holds_zero_and_intervals_stay_in_range() {
        // MPC packs as PROD on average, a little better or worse block by block.
        let prod = line(Mode::Prod, &[(10, 0.5); 30]);
        let sizes: Vec<(usize, f64)> = (0..10)
            .flat_map(|k| {
                if k % 2 == 0 {
                    vec![(9, 0.0), (9, 0.0), (12, 0.0)]
                } else {
                    vec![(11, 0.0), (11, 0.0), (8, 0.0)]
                }
            })
            .collect();
        let mpc = line(Mode::Mpc, &sizes);
        let p = paired(&[&prod, &mpc]).unwrap();
        assert_eq!(p.verdict, Verdict::NotYet, "{p:?}");
        assert!(
            p.verdict_text()
                .starts_with("not yet: the interval holds 0")
        );
        // A single, extreme block pair: intervals never leave their range.
        let full = line(Mode::Prod, &[(1, 1.0); 15]);
        let thin = line(Mode::Mpc, &[(1, 1.0), (2, 0.0), (12, 0.0)]);
        let p = paired(&[&full, &thin]).unwrap();
        for (lo, hi) in [p.interval, p.prod.interval, p.mpc.interval]
            .into_iter()
            .flatten()
        {
            assert!(lo >= -1.0 && hi <= 1.0 && lo <= hi, "{p:?}");
        }
        if let Some((lo, hi)) = p.prod.interval {
            assert!(lo >= 0.0 && hi <= 1.0);
        }
    }

    #[test]
    fn a_mixed_bin_counts_for_neither_mode() {
        let mut prod = line(Mode::Prod, &[(10, 0.6); 15]);
        let mpc = line(Mode::Mpc, &[(15, 0.9); 10]);
        prod[4].mixed = true;
        prod[4].mode = Mode::Mpc;
        let s = mode_summary(&[&prod, &mpc], Mode::Prod);
        assert_eq!(s.bins, 14);
        assert_eq!(mode_summary(&[&prod, &mpc], Mode::Mpc).bins, 10);
        assert_eq!(mixed(&[&prod, &mpc]), 1);
        // The reference (PROD, 15 bins) still gives the grid; its block with the mixed bin
        // has no PROD line, so it is left out.
        let p = paired(&[&prod, &mpc]).unwrap();
        assert_eq!(p.blocks, 4, "{p:?}");
        assert_eq!(p.verdict, Verdict::TooFew { bins: 12 });
    }

    #[test]
    fn unpaired_intervals_need_enough_bins_and_stay_in_range() {
        let few = line(Mode::Prod, &[(10, 0.519)]);
        let s = mode_summary(&[&few], Mode::Prod);
        assert_eq!((s.bins, s.interval), (1, None), "no ± 0.000 for one bin");
        let two = line(Mode::Prod, &[(10, 0.05), (10, 0.95)]);
        assert_eq!(mode_summary(&[&two], Mode::Prod).interval, None);
        let many = line(
            Mode::Prod,
            &[(10, 0.02), (10, 0.98), (10, 0.5), (10, 0.9), (10, 0.1)],
        );
        let (lo, hi) = mode_summary(&[&many], Mode::Prod).interval.unwrap();
        assert!((0.0..=1.0).contains(&lo) && (0.0..=1.0).contains(&hi));
    }
}
