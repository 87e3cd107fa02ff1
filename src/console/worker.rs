//! One simulated line on its own thread: steps it at the operator's speed, records it if asked,
//! and sends the UI a [`LineView`] after every step.

use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::line::{Event, Line, LineView, Mode, Tally};
use crate::record::Recorder;

/// Commands from the UI to a line.
#[derive(Clone, Debug, PartialEq)]
pub enum WorkerCommand {
    SetMode(Mode),
    Pause(bool),
    /// Speed factor over the base rate.
    Speed(f64),
    Quit,
}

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
    ui: Sender<LineView>,
    recorder: Option<SharedRecorder>,
    tally: Tally,
    paused: bool,
    speed: f64,
}

impl Runner {
    /// Records `events`; a recording that fails stops recording this line and says so on screen.
    fn record(&mut self, events: &[Event]) {
        let Some(r) = &self.recorder else { return };
        let t = crate::record::now_ns();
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
            WorkerCommand::Pause(p) => self.paused = p,
            WorkerCommand::Speed(s) => self.speed = s,
            WorkerCommand::Quit => return false,
        }
        true
    }

    fn send(&self) -> bool {
        self.ui.send(LineView::of(&self.line, &self.tally)).is_ok()
    }

    fn run(mut self, rx: Receiver<WorkerCommand>, rate: f64) {
        let budget = self.line.cfg.budget.time;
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
            let t0 = Instant::now();
            let events = self.line.step();
            self.record(&events);
            for e in &events {
                self.tally.observe(e, budget);
            }
            if !self.send() {
                return;
            }
            let period = Duration::from_secs_f64(1.0 / (rate * self.speed).max(0.01));
            let until = t0 + period;
            // Wait out the period, answering commands as they come.
            loop {
                let left = until.saturating_duration_since(Instant::now());
                if left.is_zero() || self.paused {
                    break;
                }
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
    ui: Sender<LineView>,
    rate: f64,
    recorder: Option<SharedRecorder>,
) -> Worker {
    let (tx, rx) = channel();
    let name = line.cfg.name.clone();
    let runner = Runner {
        line,
        ui,
        recorder,
        tally: Tally::default(),
        paused: false,
        speed: 1.0,
    };
    let handle = std::thread::spawn(move || runner.run(rx, rate));
    Worker { name, tx, handle }
}
