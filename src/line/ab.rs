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
//! - **utilization over the same parcels**, each mode: the mean over blocks of the block's
//!   volume over its cages (each block weighs the same, so that Δ is the mean of the blocks'
//!   own differences);
//! - **Δ = MPC − PROD** of those, with an **anytime-valid** 95% interval: a confidence
//!   sequence over the blocks, so that reading it after every bin, all shift long, keeps the
//!   chance that it ever excludes a true difference at 5%. A fixed-n t interval read that way
//!   says "ahead" under no difference far more often (see `packline ab-sim`, which measures
//!   both). The boundary is the asymptotic confidence sequence of Waudby-Smith, Arbour, Sinha,
//!   Kennedy and Ramdas ("Time-uniform central limit theory and asymptotic confidence
//!   sequences", 2024, Theorem 2.2), with the blocks' running mean and standard deviation:
//!   `mean ± sd · √(2(bρ² + 1) / (b²ρ²) · ln(√(bρ² + 1) / α))`, `ρ` tuned to be tightest at
//!   [`TUNED_BLOCKS`] blocks. The interval shown is the running intersection of the
//!   sequence's intervals (itself anytime-valid), so it only narrows, and a verdict once
//!   reached stays, with the bin count at which it was reached: it can be acted on when it
//!   shows. Where a new interval misses the kept one altogether (the difference itself
//!   changed, or the early blocks' spread was too small), the sequence restarts from the new
//!   interval, and the verdict with it. A block spans several bins of every line, so that neighbouring blocks share at most
//!   the one bin that straddles their border. Below [`MIN_BLOCKS`] blocks no interval is shown.
//!   Intervals are clipped to [−1, 1] (Δ) and [0, 1] (utilization).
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
pub const MIN_BLOCKS: usize = 10;
/// Bins below which a mode's unpaired mean shows no interval.
pub const MIN_BINS: usize = 5;
/// The error the paired verdict keeps over a whole shift of reads: 5%.
pub const ALPHA: f64 = 0.05;
/// Blocks at which the confidence sequence is tightest (100 blocks, 300 bins: about an hour and
/// a half of a line at 3 bins a minute).
pub const TUNED_BLOCKS: f64 = 100.0;

/// What the paired A/B says of MPC against PROD.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// The interval is above 0: reached at `since` bins, and kept.
    Ahead { since: usize },
    /// The interval is below 0: reached at `since` bins, and kept.
    Behind { since: usize },
    /// The interval holds 0.
    NotYet,
    /// Fewer than [`MIN_BLOCKS`] blocks: `bins` of the reference line's bins compared so far.
    TooFew { bins: usize },
}

impl Verdict {
    /// Ahead or behind: a verdict to act on.
    pub fn decided(&self) -> bool {
        matches!(self, Verdict::Ahead { .. } | Verdict::Behind { .. })
    }
}

/// One mode over the compared parcels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeRow {
    /// Cages per 1,000 parcels.
    pub cages_per_1000: f64,
    /// Mean over the blocks of the block's volume over the cages used for it.
    pub utilization: f64,
    /// Its anytime-valid 95% interval over the blocks, from [`MIN_BLOCKS`] blocks on.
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
    /// MPC − PROD utilization over the same parcels (the mean of the blocks' differences).
    pub delta: f64,
    /// The anytime-valid 95% interval of `delta`.
    pub interval: Option<(f64, f64)>,
    pub verdict: Verdict,
}

impl Paired {
    /// The verdict's words alone, for a narrow panel: [`Paired::verdict_text`] without the
    /// figures.
    pub fn verdict_head(&self) -> String {
        match self.verdict {
            Verdict::NotYet => "not yet: the interval holds 0".to_string(),
            Verdict::Ahead { since } => format!("MPC ahead since bin {since}: act on it"),
            Verdict::Behind { since } => format!("MPC behind since bin {since}: act on it"),
            Verdict::TooFew { .. } => self.verdict_text(),
        }
    }

    /// The verdict's wordings, longest first, for a panel to take the first that fits.
    pub fn wordings(&self) -> Vec<String> {
        let mut w = vec![self.verdict_text()];
        if let Verdict::Ahead { since } | Verdict::Behind { since } = self.verdict {
            let (lo, hi) = self.interval.unwrap_or((0.0, 0.0));
            let pp = |x: f64| format!("{:+.1}", x * 100.0);
            let side = if matches!(self.verdict, Verdict::Ahead { .. }) {
                "ahead"
            } else {
                "behind"
            };
            w.push(format!(
                "MPC {side}: {} pp [{}, {}] since bin {since}: act on it",
                pp(self.delta),
                pp(lo),
                pp(hi)
            ));
        }
        w.push(self.verdict_head());
        w
    }

    /// The verdict in words, e.g. `MPC ahead: +4.1 pp [+1.2, +7.0], 74 bins; since bin 45,
    /// anytime-valid: act on it`.
    pub fn verdict_text(&self) -> String {
        let pp = |x: f64| format!("{:+.1}", x * 100.0);
        let (lo, hi) = self.interval.unwrap_or((0.0, 0.0));
        let figures = format!(
            "{} pp [{}, {}], {} bins",
            pp(self.delta),
            pp(lo),
            pp(hi),
            self.bins
        );
        match self.verdict {
            Verdict::Ahead { since } => {
                format!("MPC ahead: {figures}; since bin {since}, anytime-valid: act on it")
            }
            Verdict::Behind { since } => {
                format!("MPC behind: {figures}; since bin {since}, anytime-valid: act on it")
            }
            Verdict::NotYet => format!("{} ({figures}; anytime-valid)", self.verdict_head()),
            Verdict::TooFew { bins } => format!(
                "too few bins: {bins} of {} compared",
                MIN_BLOCKS * BLOCK_BINS
            ),
        }
    }
}

/// Half-width of the anytime-valid 95% interval of a mean of `n` blocks with standard
/// deviation `sd` (the boundary in the module's doc).
pub fn cs_half_width(n: usize, sd: f64) -> f64 {
    let n = n as f64;
    let l = -2.0 * ALPHA.ln();
    let rho2 = (l + (l + 1.0).ln()) / TUNED_BLOCKS;
    let v = n * rho2 + 1.0;
    // The boundary assumes the spread known; with the blocks' own, it is widened as Student's
    // t widens the normal interval (a factor t(n − 1) / z: 1.15 at 10 blocks, 1.01 at 100).
    let estimated = t_975((n as usize).saturating_sub(1).max(1)) / 1.959_964;
    estimated * sd * (2.0 * v / (n * n * rho2) * (v.sqrt() / ALPHA).ln()).sqrt()
}

/// Half-width of the fixed-n 95% t interval of the same mean: what the panel showed before
/// the confidence sequence, kept for `packline ab-sim`'s comparison.
pub fn fixed_half_width(n: usize, sd: f64) -> f64 {
    t_975(n.saturating_sub(1).max(1)) * sd / (n as f64).sqrt()
}

/// Running mean and standard deviation (Welford).
#[derive(Clone, Copy, Debug, Default)]
struct Running {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Running {
    fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    fn sd(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            (self.m2 / (self.n - 1) as f64).sqrt()
        }
    }
}

/// A sequential read of block differences: fed one block at a time, it says after each what
/// the panel would show.
#[derive(Clone, Copy, Debug)]
pub struct Sequence {
    run: Running,
    half_width: fn(usize, f64) -> f64,
    /// Running intersection of the intervals (`None` before [`MIN_BLOCKS`]).
    kept: Option<(f64, f64)>,
    decided: Option<(bool, usize)>,
    running_intersection: bool,
    /// Times the kept interval was emptied by a new one and restarted.
    pub restarts: usize,
}

impl Sequence {
    /// The panel's rule: the confidence sequence, intersected as it runs.
    pub fn anytime() -> Self {
        Sequence {
            run: Running::default(),
            half_width: cs_half_width,
            kept: None,
            decided: None,
            running_intersection: true,
            restarts: 0,
        }
    }

    /// The earlier rule, for comparison: a fixed-n t interval recomputed at every read.
    pub fn fixed_n() -> Self {
        Sequence {
            half_width: fixed_half_width,
            running_intersection: false,
            ..Self::anytime()
        }
    }

    /// Adds block `b`'s difference `x`, ending at reference bin `bins`.
    pub fn push(&mut self, x: f64, bins: usize) {
        self.run.push(x);
        if self.run.n < MIN_BLOCKS {
            return;
        }
        let h = (self.half_width)(self.run.n, self.run.sd());
        let now = ((self.run.mean - h).max(-1.0), (self.run.mean + h).min(1.0));
        let (lo, hi) = match self.kept {
            Some((lo, hi)) if self.running_intersection && lo.max(now.0) <= hi.min(now.1) => {
                (lo.max(now.0), hi.min(now.1))
            }
            Some(_) if self.running_intersection => {
                // The intervals contradict each other: the difference itself changed. The
                // sequence restarts from the interval of now, and so does the verdict.
                self.decided = None;
                self.restarts += 1;
                now
            }
            _ => now,
        };
        self.kept = Some((lo, hi));
        let excludes = lo > 0.0 || hi < 0.0;
        if !self.running_intersection {
            // The fixed-n rule re-reads its interval every time; the kept one holds a
            // verdict once reached.
            self.decided = None;
        }
        if excludes && self.decided.is_none() {
            self.decided = Some((lo > 0.0, bins));
        }
    }

    pub fn mean(&self) -> f64 {
        self.run.mean
    }

    pub fn interval(&self) -> Option<(f64, f64)> {
        self.kept
    }

    /// The verdict now, `bins` being the bins compared so far.
    pub fn verdict(&self, bins: usize) -> Verdict {
        match (self.kept, self.decided) {
            (None, _) => Verdict::TooFew { bins },
            (_, Some((true, since))) => Verdict::Ahead { since },
            (_, Some((false, since))) => Verdict::Behind { since },
            _ => Verdict::NotYet,
        }
    }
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

/// One block where both modes count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockPair {
    /// Parcels in the block.
    pub parcels: u64,
    /// The block's volume, in cages.
    pub volume: f64,
    /// Cages each mode used for the block's parcels (the mean over its lines).
    pub prod_cages: f64,
    pub mpc_cages: f64,
    /// The reference line's bins up to the block's end, counting only compared blocks.
    pub bins: usize,
}

impl BlockPair {
    pub fn prod(&self) -> f64 {
        self.volume / self.prod_cages
    }

    pub fn mpc(&self) -> f64 {
        self.volume / self.mpc_cages
    }

    /// MPC − PROD utilization on the block's parcels.
    pub fn delta(&self) -> f64 {
        self.mpc() - self.prod()
    }
}

/// The blocks of `lines` (each line's closed bins in order, all on the same stream) where both
/// modes count, in stream order; `None` until some line has closed a bin.
pub fn blocks(lines: &[&[ClosedBin]]) -> Option<Vec<BlockPair>> {
    let reference = lines
        .iter()
        .enumerate()
        .max_by_key(|(i, b)| (b.len(), std::cmp::Reverse(*i)))
        .map(|(_, b)| *b)
        .filter(|b| !b.is_empty())?;
    let mut out = Vec::new();
    for block in reference.chunks_exact(BLOCK_BINS) {
        let contiguous = block.windows(2).all(|w| w[1].first == w[0].end());
        if !contiguous {
            continue;
        }
        let (s, e) = (block[0].first, block[BLOCK_BINS - 1].end());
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
        out.push(BlockPair {
            parcels: e - s,
            volume: block.iter().map(|b| b.utilization).sum(),
            prod_cages: mean(&p),
            mpc_cages: mean(&m),
            bins: (out.len() + 1) * BLOCK_BINS,
        });
    }
    Some(out)
}

/// The paired A/B of `blocks` as [`blocks`] gives them.
pub fn paired_of(blocks: &[BlockPair]) -> Paired {
    let bins = blocks.len() * BLOCK_BINS;
    let parcels: u64 = blocks.iter().map(|b| b.parcels).sum();
    let (mut d, mut p, mut m) = (
        Sequence::anytime(),
        Sequence::anytime(),
        Sequence::anytime(),
    );
    for b in blocks {
        d.push(b.delta(), b.bins);
        p.push(b.prod(), b.bins);
        m.push(b.mpc(), b.bins);
    }
    let clip = |i: Option<(f64, f64)>| i.map(|(lo, hi)| (lo.max(0.0), hi.min(1.0)));
    let row = |cages: f64, s: &Sequence| ModeRow {
        cages_per_1000: if parcels == 0 {
            0.0
        } else {
            1000.0 * cages / parcels as f64
        },
        utilization: s.mean(),
        interval: clip(s.interval()),
    };
    Paired {
        prod: row(blocks.iter().map(|b| b.prod_cages).sum(), &p),
        mpc: row(blocks.iter().map(|b| b.mpc_cages).sum(), &m),
        blocks: blocks.len(),
        bins,
        parcels,
        delta: d.mean(),
        interval: d.interval(),
        verdict: d.verdict(bins),
    }
}

/// The paired A/B of `lines` (each line's closed bins in order, all on the same stream);
/// `None` until some line has closed a bin.
pub fn paired(lines: &[&[ClosedBin]]) -> Option<Paired> {
    blocks(lines).map(|b| paired_of(&b))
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
    /// The median over the bins of their median decision ms.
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
        ms: {
            let mut ms: Vec<f64> = bins.iter().map(|b| b.ms_median).collect();
            ms.sort_by(f64::total_cmp);
            super::stats::quantile(&ms, 0.5)
        },
    }
}

/// `2 mixed · 1 cut short` for what [`left_out`] counts; empty when it counts none.
pub fn left_out_words((mixed, cut): (usize, usize)) -> String {
    let mut w = Vec::new();
    if mixed > 0 {
        w.push(format!("{mixed} mixed"));
    }
    if cut > 0 {
        w.push(format!("{cut} cut short"));
    }
    w.join(" · ")
}

/// Bins that count for neither mode, over all lines: `(mixed, cut short)` (a mixed bin cut
/// short counts as mixed).
pub fn left_out(lines: &[&[ClosedBin]]) -> (usize, usize) {
    let all = || lines.iter().flat_map(|l| l.iter());
    (
        all().filter(|c| c.mixed).count(),
        all().filter(|c| !c.mixed && !c.full).count(),
    )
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
                    full: true,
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
        let prod = line(Mode::Prod, &[(10, 0.6); 30]);
        // Two MPC lines. A packs 15 parcels a bin: 2 cages a block. B packs 10 a bin in even
        // blocks (3 cages) and 15 in odd ones (2 cages). Their mean: 2.5 cages (utilization
        // 1.8 / 2.5 = 0.72) and 2 cages (0.9).
        let a = line(Mode::Mpc, &[(15, 0.0); 20]);
        let sizes: Vec<(usize, f64)> = (0..10)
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
        assert_eq!(p.blocks, 10, "{p:?}");
        assert_eq!(p.bins, 30);
        assert_eq!(p.parcels, 300);
        // Cages: PROD 30, MPC 5 · 2.5 + 5 · 2 = 22.5, per 1000 parcels 100 and 75.
        assert!((p.prod.cages_per_1000 - 100.0).abs() < 1e-9, "{p:?}");
        assert!((p.mpc.cages_per_1000 - 75.0).abs() < 1e-9);
        // Utilization over the same parcels, the mean over blocks: PROD 0.6, MPC
        // (0.72 + 0.9) / 2 = 0.81.
        assert!((p.prod.utilization - 0.6).abs() < 1e-12);
        assert!((p.mpc.utilization - 0.81).abs() < 1e-12);
        assert!((p.delta - 0.21).abs() < 1e-12);
        // Per block: 0.12 five times, 0.3 five times; sample variance 10 · 0.09² / 9 = 0.009.
        // The confidence sequence at 10 blocks: ρ² = (−2 ln α + ln(1 − 2 ln α)) / 100 =
        // 0.0793615, v = 10ρ² + 1 = 1.7936155, half-width
        // t(9) / z · √0.009 · √(2v / (100ρ²) · ln(√v / α)) = 0.133483 (by hand, in Python).
        let h = 2.262_157_2 / 1.959_964
            * 0.009f64.sqrt()
            * (2.0 * 1.793_615_5 / (100.0 * 0.079_361_5) * (1.793_615_5f64.sqrt() / 0.05).ln())
                .sqrt();
        assert!((h - 0.133483).abs() < 1e-5, "{h}");
        assert!((cs_half_width(10, 0.009f64.sqrt()) - h).abs() < 1e-6);
        let (lo, hi) = p.interval.unwrap();
        assert!((lo - (0.21 - h)).abs() < 1e-6, "{lo} {}", 0.21 - h);
        assert!((hi - (0.21 + h)).abs() < 1e-6);
        // Reached at the tenth block, the first read.
        assert_eq!(p.verdict, Verdict::Ahead { since: 30 });
        assert_eq!(
            p.verdict_text(),
            "MPC ahead: +21.0 pp [+7.7, +34.3], 30 bins; since bin 30, anytime-valid: act on it"
        );
        assert_eq!(p.verdict_head(), "MPC ahead since bin 30: act on it");
        // Nine blocks are too few for an interval.
        let short = [&prod[..27], &a[..18], &b[..22]];
        let p = paired(&short).unwrap();
        assert_eq!(p.verdict, Verdict::TooFew { bins: 27 });
        assert_eq!(p.interval, None);
        assert_eq!(p.verdict_text(), "too few bins: 27 of 30 compared");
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
        assert!(!p.verdict.decided());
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
        assert_eq!(left_out(&[&prod, &mpc]), (1, 0));
        // The reference (PROD, 15 bins) still gives the grid; its block with the mixed bin
        // has no PROD line, so it is left out.
        let p = paired(&[&prod, &mpc]).unwrap();
        assert_eq!(p.blocks, 4, "{p:?}");
        assert_eq!(p.verdict, Verdict::TooFew { bins: 12 });
    }

    #[test]
    fn the_sequence_is_wider_than_a_fixed_interval_and_its_verdict_stays() {
        for n in [5, 10, 50, 100, 500, 5000] {
            assert!(cs_half_width(n, 1.0) > fixed_half_width(n, 1.0), "{n}");
        }
        // Tightest relative to 1/√n near TUNED_BLOCKS, growing like √(ln n / n) past it.
        assert!(cs_half_width(400, 1.0) < cs_half_width(100, 1.0));
        // Forty blocks a little ahead, then forty a little behind: the anytime verdict, once reached,
        // stays, and the kept interval only narrows; the fixed-n one comes and goes.
        let xs: Vec<f64> = (0..80)
            .map(|i| if i < 40 { 0.03 } else { -0.03 } + 0.05 * (i as f64 * 1.7).sin())
            .collect();
        let (mut any, mut fixed) = (Sequence::anytime(), Sequence::fixed_n());
        let (mut any_read, mut fixed_read, mut kept) = (Vec::new(), Vec::new(), Vec::new());
        for (i, &x) in xs.iter().enumerate() {
            any.push(x, 3 * (i + 1));
            fixed.push(x, 3 * (i + 1));
            any_read.push(any.verdict(3 * (i + 1)));
            fixed_read.push(fixed.verdict(3 * (i + 1)));
            kept.extend(any.interval());
        }
        let flips = |r: &[Verdict]| {
            r.windows(2)
                .filter(|w| w[0].decided() != w[1].decided())
                .count()
        };
        assert_eq!(any.restarts, 0);
        assert!(flips(&any_read) <= 1, "{any_read:?}");
        assert!(any.verdict(240).decided(), "{any_read:?}");
        assert!(flips(&fixed_read) >= 2, "{fixed_read:?}");
        assert!(
            kept.windows(2)
                .all(|w| w[1].0 >= w[0].0 && w[1].1 <= w[0].1)
        );
        // Intervals that contradict the kept one restart it.
        let mut s = Sequence::anytime();
        for i in 0..10 {
            s.push(0.1 + 0.001 * (i % 2) as f64, 3 * (i + 1));
        }
        assert!(s.verdict(30).decided());
        for i in 10..40 {
            s.push(-0.1 + 0.001 * (i % 2) as f64, 3 * (i + 1));
        }
        assert!(s.restarts >= 1);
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
