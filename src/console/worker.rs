//! One simulated line on its own thread: steps it at the operator's speed, records it if asked,
//! and sends the UI a [`LineView`] after every step.
//!
//! The line's feed is a conveyor clock: parcels arrive at `rate × speed` per second while the
//! line runs. The line decides the next parcel as soon as it has arrived; a line whose decisions
//! take longer than the feed's period falls behind it, and its view says by how many parcels
//! ([`LineView::behind_feed`], past [`FEED_SLACK`]).

use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::message::{Update, WorkerCommand};
use crate::line::{Event, Line, LineView, Tally};
use crate::record::Recorder;

/// Parcels a line may lag its feed by before its view says it is behind (a lookahead's worth:
/// the conveyor holds them).
pub const FEED_SLACK: u64 = 4;

/// A recorder shared by the lines of one console.
pub type SharedRecorder = Arc<Mutex<Recorder>>;

/// A running line: its name, where its commands go, and its thread.
pub struct Worker {
    pub name: String,
    pub tx: Sender<WorkerCommand>,
    pub handle: JoinHandle<()>,
}

/// The state of one worker thread.
struct Runner {
    line: Line,
    ui: Sender<Update>,
    recorder: Option<SharedRecorder>,
    /// The live Foxglove view (`console --foxglove`), sent the same events.
    live: Option<Arc<crate::record::live::LiveView>>,
    tally: Tally,
    paused: bool,
    speed: f64,
    /// Parcels the feed has brought since the start (the conveyor clock), and when it last
    /// moved.
    fed: f64,
    clock: Instant,
    /// Parcels a second at speed ×1.
    rate: f64,
}

impl Runner {
    /// Records `events`; a recording that fails stops recording this line and says so on screen.
    fn record(&mut self, events: &[Event]) {
        let t = crate::record::now_ns();
        if let Some(v) = &self.live {
            for e in events {
                v.publish(e, self.line.bin(), self.line.bin_index(), t);
            }
        }
        let Some(r) = &self.recorder else { return };
        let res = match r.lock() {
            Ok(mut r) => events
                .iter()
                .try_for_each(|e| r.record(e, self.line.bin(), self.line.bin_index(), t)),
            Err(_) => return,
        };
        if let Err(e) = res {
            self.tally.note = Some(format!(
                "recording stopped: {}",
                crate::record::error_chain(&e)
            ));
            self.recorder = None;
        }
    }

    /// Applies one command; `false` when the worker must stop.
    fn command(&mut self, c: WorkerCommand) -> bool {
        match c {
            WorkerCommand::SetMode(m) => {
                if let Some(e) = self.line.set_mode(m, "operator") {
                    self.record(std::slice::from_ref(&e));
                    self.send();
                }
            }
            // The clock runs at the old pace up to the change.
            WorkerCommand::Pause(p) => {
                self.feed();
                self.paused = p;
            }
            WorkerCommand::Speed(s) => {
                self.feed();
                self.speed = s;
            }
            WorkerCommand::Quit => return false,
        }
        true
    }

    fn send(&self) -> bool {
        self.ui
            .send(Update::View(Box::new(LineView::of(
                &self.line,
                &self.tally,
            ))))
            .is_ok()
    }

    /// The feed's parcels a second now.
    fn pace(&self) -> f64 {
        self.rate * self.speed
    }

    /// Moves the conveyor clock to now, at the current pace (none while paused).
    fn feed(&mut self) {
        let now = Instant::now();
        if !self.paused {
            self.fed += now.duration_since(self.clock).as_secs_f64() * self.pace();
        }
        self.clock = now;
    }

    fn run(mut self, rx: Receiver<WorkerCommand>) {
        let budget = self.line.cfg.budget.time;
        self.clock = Instant::now();
        loop {
            while let Ok(c) = rx.try_recv() {
                if !self.command(c) {
                    return;
                }
            }
            if self.paused || self.line.is_finished() {
                // Block until the next command: no busy loop while paused.
                match rx.recv() {
                    Ok(c) => {
                        if self.command(c) {
                            continue;
                        }
                        return;
                    }
                    Err(_) => return,
                }
            }
            let events = self.line.step();
            self.record(&events);
            for e in &events {
                self.tally.observe(e, budget);
            }
            self.feed();
            let lag = (self.fed.floor() as u64).saturating_sub(self.line.steps());
            self.tally.behind_feed = if lag > FEED_SLACK { lag } else { 0 };
            if !self.send() {
                return;
            }
            // Wait for the next parcel to arrive, answering commands as they come.
            loop {
                self.feed();
                let due = (self.line.steps() + 1) as f64 - self.fed;
                if due <= 0.0 || self.paused {
                    break;
                }
                let left = Duration::from_secs_f64(due / self.pace().max(0.01));
                match rx.recv_timeout(left) {
                    Ok(c) => {
                        if !self.command(c) {
                            return;
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => break,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            }
        }
    }
}

/// Starts `line` on a thread, recording it to `recorder` if given.
pub fn spawn_line(
    line: Line,
    ui: Sender<Update>,
    rate: f64,
    recorder: Option<SharedRecorder>,
    live: Option<Arc<crate::record::live::LiveView>>,
) -> Worker {
    let (tx, rx) = channel();
    let name = line.cfg.name.clone();
    let runner = Runner {
        line,
        ui,
        recorder,
        live,
        tally: Tally::default(),
        paused: false,
        speed: 1.0,
        // The first parcel is on the conveyor when the line starts.
        fed: 1.0,
        clock: Instant::now(),
        rate,
    };
    let handle = std::thread::spawn(move || runner.run(rx));
    Worker { name, tx, handle }
}
