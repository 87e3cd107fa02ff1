//! One packing line over time: parcels arrive from a source, the lookahead queue holds the next
//! N, the active planner decides under its budget, a bin that cannot take the current parcel is
//! closed and a new one started. Every step emits telemetry events for the console and the
//! recorder. A line switches mode (production policy or MPC) by swapping the planner it asks.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::data::ItemTypes;
use crate::packing::{Bin, PackConfig, Placement};
use crate::parcel::{Dims, Parcel};
use crate::planner::{Budget, Decision, Planner};

pub mod ab;
pub mod headless;
mod mode;
mod records;
mod search;
mod seen;
mod shift;
mod source;
mod spec;
pub mod stats;
pub mod timing;
mod view;

pub use mode::*;
pub use records::*;
pub use search::*;
use seen::SeenIds;
pub use shift::*;
pub use source::*;
pub use spec::{LineSpec, SpecModels};
pub use view::{BinTotals, ClosedBin, LineView, RECENT_BINS, Tally, merge_closed};

/// Parcels per second a real line's arm places: 900 an hour (`run`'s conveyor clock).
pub const LINE_RATE: f64 = 0.25;

#[derive(Clone, Debug)]
pub struct LineConfig {
    pub id: u32,
    pub name: String,
    pub pack: PackConfig,
    /// Queue length N, the current parcel included.
    pub lookahead: usize,
    /// `--trials` / `--budget-ms`: the budget of a line that steps itself (`run`, the console's
    /// demo); a line driven by a controller times its decisions by [`Line::budget_for`].
    pub budget: Budget,
    /// How a controller-driven line's decision time is chosen ([`timing`]).
    pub timing: timing::TimePolicy,
    /// The familiarity window w and rule the view's α uses: the search's own
    /// (`SearchOptions::window`, `SearchOptions::alpha`; `--alpha-window`, `--alpha`).
    pub alpha_window: usize,
    pub alpha: crate::planner::AlphaMode,
}

/// One packing line.
pub struct Line {
    pub cfg: LineConfig,
    source: Box<dyn ParcelSource>,
    queue: VecDeque<Parcel>,
    bin: Bin,
    bin_index: u32,
    prod: Box<dyn Planner>,
    /// The MPC planner, shareable with a search that runs outside the line's lock
    /// ([`Line::search`]): `packline serve` searches on a snapshot while the line answers.
    mpc: SharedPlanner,
    mpc_name: String,
    mode: Mode,
    step: u64,
    bin_ms: Vec<f64>,
    bin_modes: [usize; 2],
    types: Arc<ItemTypes>,
    finished: bool,
    last_placed: Option<Placement>,
    /// The last plan made for an externally driven line: (parcel seq, decision, ms).
    planned: Option<(u32, Decision, f64)>,
    /// Ids scanned lately (queued or placed), to refuse a duplicate scan.
    seen: SeenIds,
    /// Scans accepted so far (the next scanned parcel's `seq`).
    scans: u32,
    /// When the last scans came (the line's scan interval, [`timing`]).
    clock: timing::ScanClock,
    /// The ids of the parcels in the open bin.
    bin_ids: std::collections::HashSet<String>,
    shift: ShiftWatch,
    /// Events a decision made beside its own (a shift alarm), for the next [`Line::step`] or
    /// [`Line::take_events`].
    pending: Vec<Event>,
}

/// Why a scan from a line controller was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScanError {
    #[error("parcel `{0}` was already scanned on this line")]
    Duplicate(String),
    #[error("parcel `{id}` ({dims}) does not fit a {bin} bin in any allowed orientation")]
    Oversized { id: String, dims: Dims, bin: String },
}

/// Why a placement a line controller reported was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlacedError {
    #[error("parcel `{0}` is not in the line's queue")]
    UnknownParcel(String),
    #[error(
        "parcel `{id}` at z = {z} would collide with what is below it: it lands at z = {lands}"
    )]
    Collision { id: String, z: u16, lands: u16 },
    #[error("parcel `{id}` at z = {z} would float: dropped top-down it rests at z = {lands}")]
    Floating { id: String, z: u16, lands: u16 },
    #[error("parcel `{id}`: {why}")]
    Infeasible {
        id: String,
        why: crate::packing::Infeasible,
    },
}

impl Line {
    pub fn new(
        cfg: LineConfig,
        source: Box<dyn ParcelSource>,
        prod: Box<dyn Planner>,
        mpc: Box<dyn Planner>,
        mode: Mode,
        types: Arc<ItemTypes>,
    ) -> Self {
        let bin = Bin::new(cfg.pack.bin);
        let mpc_name = mpc.name().to_string();
        Line {
            cfg,
            source,
            queue: VecDeque::new(),
            bin,
            bin_index: 0,
            prod,
            mpc: Arc::new(std::sync::Mutex::new(PlannerSlot {
                planner: mpc,
                bin_index: 0,
            })),
            mpc_name,
            mode,
            step: 0,
            bin_ms: Vec::new(),
            bin_modes: [0, 0],
            types,
            finished: false,
            last_placed: None,
            planned: None,
            seen: Default::default(),
            scans: 0,
            clock: Default::default(),
            bin_ids: Default::default(),
            shift: ShiftWatch::default(),
            pending: Vec::new(),
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn bin(&self) -> &Bin {
        &self.bin
    }
    pub fn bin_index(&self) -> u32 {
        self.bin_index
    }
    pub fn queue(&self) -> impl Iterator<Item = &Parcel> {
        self.queue.iter()
    }
    pub fn is_finished(&self) -> bool {
        self.finished
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    pub fn last_placed(&self) -> Option<Placement> {
        self.last_placed
    }
    pub fn planner_name(&self) -> &str {
        match self.mode {
            Mode::Prod => self.prod.name(),
            Mode::Mpc => &self.mpc_name,
        }
    }
    pub fn item_types(&self) -> &ItemTypes {
        &self.types
    }

    /// The lookahead as the console shows it.
    pub fn lookahead_entries(&self) -> Vec<QueueEntry> {
        self.lookahead().map(|p| self.entry(p)).collect()
    }

    fn entry(&self, p: &Parcel) -> QueueEntry {
        QueueEntry {
            id: p.id.clone(),
            seq: p.seq,
            dims: p.dims,
            grasp: p.grasp,
            item_type: self.types.label(p.dims),
            p_type: self.types.prob(p.dims),
            type_size: Some(self.types.type_of(p.dims).map(|k| k * self.types.bucket)),
        }
    }

    /// Switches the planner the next decision uses.
    pub fn set_mode(&mut self, mode: Mode, by: &str) -> Option<Event> {
        if mode == self.mode {
            return None;
        }
        let from = self.mode;
        self.mode = mode;
        Some(Event::ModeChanged(ModeChange {
            line: self.cfg.id,
            step: self.step,
            from,
            to: mode,
            by: by.to_string(),
        }))
    }

    /// Fills the queue from the source. A parcel too large for the bin in any orientation is
    /// rejected as it arrives, as a scanner would, so no plan looks ahead to it.
    fn refill(&mut self, events: &mut Vec<Event>) {
        while self.queue.len() < self.cfg.lookahead.max(1) {
            let Some(parcel) = self.source.next_parcel() else {
                break;
            };
            if self
                .cfg
                .pack
                .bin
                .admits(parcel.dims, self.cfg.pack.orientations)
            {
                self.queue.push_back(parcel);
            } else {
                events.push(Event::Rejected {
                    line: self.cfg.id,
                    step: self.step,
                    reason: format!(
                        "{} does not fit a {} bin in any allowed orientation",
                        parcel.dims, self.cfg.pack.bin
                    ),
                    parcel: self.entry(&parcel),
                });
            }
        }
    }

    /// Closes the current bin (`reason` goes into its summary) and starts an empty one.
    pub fn close_bin(&mut self, reason: &str) -> Event {
        let mut ms = std::mem::take(&mut self.bin_ms);
        ms.sort_by(f64::total_cmp);
        let summary = BinSummary {
            line: self.cfg.id,
            bin: self.bin_index,
            mode: self.mode,
            planner: self.planner_name().to_string(),
            items: self.bin.boxes().len(),
            utilization: self.bin.utilization(),
            prod_decisions: self.bin_modes[0],
            mpc_decisions: self.bin_modes[1],
            ms_median: stats::quantile(&ms, 0.5),
            ms_p99: stats::quantile(&ms, 0.99),
            reason: reason.to_string(),
        };
        self.bin = Bin::new(self.cfg.pack.bin);
        self.bin_ids.clear();
        self.bin_index += 1;
        self.bin_modes = [0, 0];
        self.last_placed = None;
        self.prod.new_bin();
        // The MPC planner hears of the new bin before its next decision (`PlannerSlot`): a
        // search running outside the line's lock may hold it now.
        self.planned = None;
        Event::BinClosed(summary)
    }

    /// The parcels a plan sees: the first N of the queue.
    pub fn lookahead(&self) -> impl Iterator<Item = &Parcel> {
        self.queue.iter().take(self.cfg.lookahead.max(1))
    }

    /// Asks the planner of `mode` about the lookahead; returns its decision and its ms.
    fn decide_in(&mut self, mode: Mode, budget: &Budget) -> (Decision, f64) {
        let queue: Vec<Parcel> = self.lookahead().cloned().collect();
        let t0 = std::time::Instant::now();
        let d = match mode {
            Mode::Prod => self.prod.decide(&self.bin, &queue, budget),
            Mode::Mpc => lock_planner(&self.mpc).decide(self.bin_index, &self.bin, &queue, budget),
        };
        (d, t0.elapsed().as_secs_f64() * 1e3)
    }

    /// A search of the front parcel that runs without the line: a snapshot of the bin and the
    /// lookahead, and the MPC planner. `None` when the queue is empty or the line is on PROD
    /// (the policy answers in a millisecond; it is asked under the line's lock).
    pub fn search(&self) -> Option<Search> {
        if self.mode != Mode::Mpc {
            return None;
        }
        let seq = self.queue.front()?.seq;
        Some(Search {
            seq,
            bin_index: self.bin_index,
            items: self.bin.boxes().len(),
            bin: self.bin.clone(),
            queue: self.lookahead().cloned().collect(),
            planner: self.mpc.clone(),
        })
    }

    /// Keeps the result of `search` as the plan for its parcel if the line has not moved on
    /// (same front parcel, same bin, nothing placed since); whether it was kept.
    pub fn adopt(&mut self, search: &Search, d: &Decision, ms: f64) -> bool {
        let current = self.mode == Mode::Mpc
            && self.queue.front().map(|p| p.seq) == Some(search.seq)
            && self.bin_index == search.bin_index
            && self.bin.boxes().len() == search.items;
        if current {
            self.remember_plan(search.seq, d.clone(), ms);
        }
        current
    }

    fn decide(&mut self, budget: &Budget) -> (Decision, f64) {
        self.decide_in(self.mode, budget)
    }

    /// The production policy's move for the front parcel, kept as the plan and marked as a
    /// fallback (for a plan whose search has no time left); `None` when the queue is empty.
    pub fn plan_fallback(&mut self) -> Option<(Decision, f64)> {
        let seq = self.queue.front()?.seq;
        let (mut d, ms) = self.decide_in(Mode::Prod, &Budget::default());
        d.explanation.fell_back = true;
        Some(self.remember_plan(seq, d, ms))
    }

    /// A parcel the line controller's scanner reported joins the end of the queue (for lines
    /// driven from outside, e.g. by `packline serve`).
    pub fn scan(&mut self, mut p: Parcel) -> Result<QueueEntry, ScanError> {
        // Recent ids, and whatever is still queued or in the open bin however long ago it was
        // scanned: a parcel is never queued or placed twice.
        if self.seen.contains(&p.id)
            || self.queue.iter().any(|q| q.id == p.id)
            || self.bin_ids.contains(&p.id)
        {
            return Err(ScanError::Duplicate(p.id));
        }
        if !self.cfg.pack.bin.admits(p.dims, self.cfg.pack.orientations) {
            return Err(ScanError::Oversized {
                id: p.id,
                dims: p.dims,
                bin: self.cfg.pack.bin.to_string(),
            });
        }
        p.seq = self.scans;
        self.scans += 1;
        self.clock.scanned(std::time::Instant::now());
        self.seen.insert(&p.id);
        let e = self.entry(&p);
        self.queue.push_back(p);
        Ok(e)
    }

    /// The budget of this line's next decision and where its time came from ([`timing`]):
    /// `deadline_left` is the time to the plan's deadline less the reserve, `share` a
    /// service's cut to share its cores.
    pub fn budget_for(
        &self,
        deadline_left: Option<std::time::Duration>,
        share: Option<std::time::Duration>,
    ) -> (Budget, timing::TimeFrom) {
        timing::choose(
            &self.cfg.budget,
            deadline_left,
            self.clock.interval_ms(),
            &self.cfg.timing,
            share,
        )
    }

    /// The line's scan interval, in ms: the median of the gaps between its last scans.
    pub fn scan_interval_ms(&self) -> Option<f64> {
        self.clock.interval_ms()
    }

    /// Takes queued parcel `id` off the queue without placing it (a resume that lost its
    /// placement: it is in a cage, not on the conveyor). Its id stays seen, so a re-scan is
    /// refused.
    pub fn forget(&mut self, id: &str) {
        self.queue.retain(|p| p.id != id);
    }

    /// Plans the front parcel under `budget` without placing it; `None` when the queue is
    /// empty. A plan with no placement means the bin cannot take the parcel: close it.
    pub fn plan(&mut self, budget: &Budget) -> Option<(Decision, f64)> {
        let seq = self.queue.front()?.seq;
        let (d, ms) = self.decide(budget);
        Some(self.remember_plan(seq, d, ms))
    }

    /// Keeps `d` as the plan for parcel `seq`, to log it with what the arm then does.
    fn remember_plan(&mut self, seq: u32, d: Decision, ms: f64) -> (Decision, f64) {
        self.planned = Some((seq, d.clone(), ms));
        (d, ms)
    }

    /// The id of the last parcel scanned (a reconnecting controller goes on after it).
    pub fn last_scan(&self) -> Option<&str> {
        self.seen.last()
    }

    /// The id of the parcel at the front of the queue.
    pub fn front_id(&self) -> Option<&str> {
        self.queue.front().map(|p| p.id.as_str())
    }

    /// The events the last decision made beside its own (a shift alarm); [`Line::step`] returns
    /// them itself, a line driven by [`Line::placed`] has them here.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.pending)
    }

    /// What the arm did with queued parcel `id`: it went to `(x, y)` in `orientation` (and, if
    /// the controller says so, at height `z`). The placement is checked as any other; a valid
    /// one is placed and logged with the plan made for it, if any.
    pub fn placed(
        &mut self,
        id: &str,
        x: u16,
        y: u16,
        z: Option<u16>,
        orientation: u8,
    ) -> Result<Event, PlacedError> {
        let Some(i) = self.queue.iter().position(|p| p.id == id) else {
            return Err(PlacedError::UnknownParcel(id.to_string()));
        };
        let parcel = &self.queue[i];
        // A parcel said to rest lower than what is under its footprint goes through it.
        let sizes = self.cfg.pack.orientations.of(parcel.dims);
        let spec = self.bin.spec();
        if let (Some(z), Some(d)) = (z, sizes.as_slice().get(orientation as usize))
            && x as u32 + d.l as u32 <= spec.l as u32
            && y as u32 + d.w as u32 <= spec.w as u32
        {
            let lands = self.bin.max_height(x, y, d.l, d.w);
            if z < lands {
                return Err(PlacedError::Collision {
                    id: id.to_string(),
                    z,
                    lands,
                });
            }
            if z > lands {
                return Err(PlacedError::Floating {
                    id: id.to_string(),
                    z,
                    lands,
                });
            }
        }
        let p = self
            .bin
            .check(parcel, x, y, orientation, &self.cfg.pack)
            .map_err(|why| PlacedError::Infeasible {
                id: id.to_string(),
                why,
            })?;
        let (d, ms) = match self.planned.take() {
            Some((seq, d, ms)) if seq == parcel.seq => (d, ms),
            _ => (Decision::none(std::time::Duration::ZERO), 0.0),
        };
        let parcel = self.queue.remove(i).expect("the index is in the queue");
        let e = self.commit(parcel, p, d, ms);
        self.step += 1;
        Ok(e)
    }

    /// Places `parcel` at `p` (already checked) and returns the decision's telemetry.
    fn commit(&mut self, parcel: Parcel, p: Placement, d: Decision, ms: f64) -> Event {
        let entry = self.entry(&parcel);
        // The decided parcel's familiarity, by the search's own window and rule.
        let w = self.cfg.alpha_window.max(1);
        let mut window = vec![parcel.clone()];
        window.extend(self.queue.iter().take(w - 1).cloned());
        let alpha = crate::planner::mcts::familiarity(&self.types, &window, w, self.cfg.alpha)
            .first()
            .copied()
            .unwrap_or(1.0);
        if let Some(a) = self.shift.observe(self.cfg.id, self.step, alpha) {
            self.pending.push(Event::ShiftAlarm(a));
        }
        self.bin.place(&parcel, &p);
        self.bin_ids.insert(parcel.id.clone());
        self.last_placed = Some(p);
        self.bin_ms.push(ms);
        self.bin_modes[if self.mode == Mode::Prod { 0 } else { 1 }] += 1;
        let mut queue = vec![entry.clone()];
        queue.extend(
            self.queue
                .iter()
                .take(self.cfg.lookahead.saturating_sub(1))
                .map(|q| self.entry(q)),
        );
        Event::Decision(Box::new(DecisionRecord {
            line: self.cfg.id,
            bin: self.bin_index,
            step: self.step,
            mode: self.mode,
            planner: self.planner_name().to_string(),
            parcel: entry,
            placement: Some(p),
            queue,
            decision: d,
            ms,
            utilization: self.bin.utilization(),
        }))
    }

    /// Handles the next parcel; returns what happened.
    pub fn step(&mut self) -> Vec<Event> {
        let mut events = Vec::new();
        if self.finished {
            return events;
        }
        self.refill(&mut events);
        if self.queue.is_empty() {
            if !self.bin.boxes().is_empty() {
                events.push(self.close_bin("end of stream"));
            }
            self.finished = true;
            events.push(Event::Finished { line: self.cfg.id });
            return events;
        }
        let budget = self.cfg.budget;
        let (mut d, mut ms) = self.decide(&budget);
        if d.placement.is_none() && !self.bin.boxes().is_empty() {
            events.push(self.close_bin("full"));
            (d, ms) = self.decide(&budget);
        }
        let parcel = self.queue.pop_front().expect("queue is not empty");
        match d.placement {
            Some(p) => events.push(self.commit(parcel, p, d, ms)),
            None => events.push(Event::Rejected {
                line: self.cfg.id,
                step: self.step,
                parcel: self.entry(&parcel),
                reason: "does not fit an empty bin".into(),
            }),
        }
        events.append(&mut self.pending);
        self.step += 1;
        // The queue stands full again at once: the console shows the N parcels the next
        // decision sees.
        self.refill(&mut events);
        events
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::data::{GenOptions, Preset, generate};
    use crate::packing::BinSpec;
    use crate::planner::{Greedy, Planner};
    use crate::policy::{Heuristic, HeuristicKind};

    fn greedy(kind: HeuristicKind, cfg: PackConfig) -> Box<dyn Planner> {
        Box::new(Greedy::new(Heuristic::new(kind, 0, vec![]), cfg))
    }

    /// A line on a 10³ bin, first-fit in PROD (its mode) and DBL in MPC (also the resume's
    /// tests).
    pub(crate) fn line(parcels: Vec<Parcel>) -> Line {
        let pack = PackConfig::for_bin(BinSpec {
            l: 10,
            w: 10,
            h: 10,
        });
        let types = Arc::new(ItemTypes::from_parcels(&parcels, 1));
        Line::new(
            LineConfig {
                id: 1,
                name: "line 1".into(),
                pack,
                lookahead: 4,
                budget: Budget::default(),
                timing: Default::default(),
                alpha_window: crate::planner::SearchOptions::default().window,
                alpha: crate::planner::SearchOptions::default().alpha,
            },
            Box::new(VecSource::new(parcels)),
            greedy(HeuristicKind::FirstFit, pack),
            greedy(HeuristicKind::Dbl, pack),
            Mode::Prod,
            types,
        )
    }

    #[test]
    fn bins_close_when_full_and_the_parcel_goes_into_the_next() {
        let parcels = generate(
            Preset::PctDiscrete,
            &GenOptions {
                n: 200,
                seed: 1,
                ..Default::default()
            },
        )
        .unwrap();
        let mut l = line(parcels);
        let mut decisions = 0;
        let mut closed = Vec::new();
        while !l.is_finished() {
            for e in l.step() {
                match e {
                    Event::Decision(_) => decisions += 1,
                    Event::BinClosed(b) => closed.push(b),
                    Event::Rejected { .. } => panic!("every pct parcel fits an empty bin"),
                    _ => {}
                }
            }
        }
        assert_eq!(decisions, 200, "every parcel is placed somewhere");
        assert!(closed.len() >= 4);
        assert_eq!(closed.iter().map(|b| b.items).sum::<usize>(), 200);
        assert_eq!(closed.last().unwrap().reason, "end of stream");
        assert!(
            closed[..closed.len() - 1]
                .iter()
                .all(|b| b.reason == "full" && b.utilization > 0.3)
        );
    }

    /// The alarm rises when the mean of the last 20 decisions' α falls below 0.3 and clears
    /// only once it is back at 0.4: a mean that hovers between the two does not toggle it.
    #[test]
    fn the_shift_alarm_rises_on_a_low_mean_and_clears_with_hysteresis() {
        let mut w = ShiftWatch::default();
        let mut seen = Vec::new();
        let alphas = std::iter::repeat_n(0.6, 30)
            .chain(std::iter::repeat_n(0.05, 30))
            .chain(std::iter::repeat_n(0.35, 40))
            .chain(std::iter::repeat_n(0.9, 30));
        for (step, a) in alphas.enumerate() {
            if let Some(e) = w.observe(1, step as u64, a) {
                seen.push((e.step, e.on, e.threshold));
            }
        }
        // Raised once the mean of 20 is under 0.3: with j low ones, 0.6·(20 − j) + 0.05·j < 6
        // at j = 11 (step 40); the stretch of 0.35 (between the thresholds) keeps it;
        // the 0.9s lift the mean to 0.4 once (0.35·(20 − k) + 0.9·k) / 20 ≥ 0.4, k ≥ 2 (step 101).
        assert_eq!(seen, vec![(40, true, 0.3), (101, false, 0.4)], "{seen:?}");
    }

    /// A switch while a bin is open makes that bin `mixed`: the tally counts it for neither
    /// mode, and the A/B leaves it out; the bins before and after count for their modes.
    #[test]
    fn a_switch_mid_bin_makes_that_bin_mixed() {
        let parcels = generate(
            Preset::PctDiscrete,
            &GenOptions {
                n: 300,
                seed: 3,
                ..Default::default()
            },
        )
        .unwrap();
        let mut l = line(parcels);
        let mut tally = Tally::default();
        let step = |l: &mut Line, tally: &mut Tally| {
            for e in l.step() {
                tally.observe(&e, None);
            }
        };
        // Bin 0 closes in PROD; then three decisions into bin 1, switch to MPC.
        while tally.closed.is_empty() {
            step(&mut l, &mut tally);
        }
        for _ in 0..3 {
            step(&mut l, &mut tally);
        }
        assert_eq!(l.bin_index(), 1);
        let e = l.set_mode(Mode::Mpc, "test").unwrap();
        tally.observe(&e, None);
        while !l.is_finished() {
            step(&mut l, &mut tally);
        }
        let closed: Vec<ClosedBin> = tally.closed.iter().copied().collect();
        assert!(closed.len() >= 4, "{closed:?}");
        assert_eq!(closed[0].counts_for(), Some(Mode::Prod));
        assert!(closed[1].mixed, "{:?}", closed[1]);
        assert_eq!(closed[1].counts_for(), None);
        // The last bin, closed by the end of the stream, is cut short: it counts for neither.
        let (last, middle) = closed[2..].split_last().unwrap();
        assert!(middle.iter().all(|c| c.counts_for() == Some(Mode::Mpc)));
        assert!(!last.full && !last.mixed && last.counts_for().is_none());
        assert_eq!(tally.totals.cut, 1);
        assert_eq!(tally.totals.mixed, 1);
        assert_eq!(tally.totals.prod, 1);
        // Each bin starts where the last one ended.
        assert!(closed.windows(2).all(|w| w[1].first == w[0].end()));
        let lines = [&closed[..]];
        assert_eq!(ab::mode_summary(&lines, Mode::Prod).bins, 1);
        assert_eq!(ab::left_out(&lines), (1, 1));
    }

    #[test]
    fn a_mode_switch_takes_effect_at_the_next_decision_and_is_reported() {
        let parcels = generate(
            Preset::PctDiscrete,
            &GenOptions {
                n: 20,
                seed: 2,
                ..Default::default()
            },
        )
        .unwrap();
        let mut l = line(parcels);
        l.step();
        let e = l.set_mode(Mode::Mpc, "operator");
        assert!(matches!(
            e,
            Some(Event::ModeChanged(ModeChange {
                from: Mode::Prod,
                to: Mode::Mpc,
                ..
            }))
        ));
        assert!(l.set_mode(Mode::Mpc, "operator").is_none());
        let ev = l.step();
        let Event::Decision(d) = &ev[0] else {
            panic!("a decision")
        };
        assert_eq!((d.mode, d.planner.as_str()), (Mode::Mpc, "dbl"));
        assert_eq!(d.queue.len(), 4);
        assert_eq!(d.queue[0].seq, d.parcel.seq);
    }

    #[test]
    fn a_parcel_too_big_for_any_bin_is_rejected_not_lost_silently() {
        let mut ps = vec![
            Parcel::new(0, Dims::new(2, 2, 2)),
            Parcel::new(1, Dims::new(11, 2, 2)),
            Parcel::new(2, Dims::new(2, 2, 2)),
        ];
        ps[1].id = "big".into();
        let mut l = line(ps);
        let mut rejected = Vec::new();
        while !l.is_finished() {
            for e in l.step() {
                if let Event::Rejected { parcel, .. } = e {
                    rejected.push(parcel.id);
                }
            }
        }
        assert_eq!(rejected, vec!["big".to_string()]);
    }
}
