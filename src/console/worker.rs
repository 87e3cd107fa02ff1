//! One line on its own thread: steps it at the operator's speed and sends the UI what it needs.

use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::Duration;

use crate::line::{Event, Line, Mode, QueueEntry};
use crate::packing::{BinSpec, Placement};
use crate::planner::Decision;

/// Commands from the UI to a line.
#[derive(Clone, Debug, PartialEq)]
pub enum WorkerCommand {
    SetMode(Mode),
    Pause(bool),
    /// Speed factor over the base rate.
    Speed(f64),
    Quit,
}

/// What the UI shows of a line, sent after every step.
#[derive(Clone, Debug)]
pub struct LineView {
    pub id: u32,
    pub name: String,
    pub mode: Mode,
    pub planner: String,
    pub bin: BinSpec,
    pub bin_index: u32,
    pub heights: Vec<u16>,
    pub last: Option<Placement>,
    pub queue: Vec<QueueEntry>,
    pub alpha: Vec<f64>,
    pub decision: Option<Decision>,
    pub utilization: f64,
    /// Closed bins: (mode, utilization, items, median ms).
    pub closed: Vec<(Mode, f64, usize, f64)>,
    pub ms: f64,
    /// The last decision ran past the line's time budget.
    pub behind: bool,
    pub steps: u64,
    pub finished: bool,
}

impl LineView {
    /// The view of `line` as it stands, with what the worker tracked about it.
    pub fn of(
        line: &Line,
        closed: Vec<(Mode, f64, usize, f64)>,
        decision: Option<Decision>,
        ms: f64,
        behind: bool,
    ) -> Self {
        // Familiarity of the queue as it stands now, whatever the mode.
        let queue: Vec<crate::parcel::Parcel> = line.queue().cloned().collect();
        let alpha = crate::planner::mcts::familiarity(
            line.item_types(),
            &queue,
            3,
            crate::planner::AlphaMode::Calibrated,
        );
        LineView {
            id: line.cfg.id,
            name: line.cfg.name.clone(),
            mode: line.mode(),
            planner: line.planner_name().to_string(),
            bin: line.bin().spec(),
            bin_index: line.bin_index(),
            heights: line.bin().heights().to_vec(),
            last: line.last_placed(),
            queue: line.queue_entries(),
            alpha,
            decision,
            utilization: line.bin().utilization(),
            closed,
            ms,
            behind,
            steps: line.steps(),
            finished: line.is_finished(),
        }
    }
}

/// Starts `line` on a thread; returns its name and the sender for commands.
pub fn spawn_line(
    mut line: Line,
    ui: Sender<LineView>,
    rate: f64,
) -> (String, Sender<WorkerCommand>) {
    let (tx, rx): (Sender<WorkerCommand>, Receiver<WorkerCommand>) = channel();
    let name = line.cfg.name.clone();
    std::thread::spawn(move || {
        let mut paused = false;
        let mut speed = 1.0f64;
        let mut closed = Vec::new();
        let mut last_decision: Option<Decision> = None;
        let mut last_ms = 0.0;
        let mut behind = false;
        let budget = line.cfg.budget.time;
        loop {
            while let Ok(c) = rx.try_recv() {
                match c {
                    WorkerCommand::SetMode(m) => {
                        line.set_mode(m, "operator");
                    }
                    WorkerCommand::Pause(p) => paused = p,
                    WorkerCommand::Speed(s) => speed = s,
                    WorkerCommand::Quit => return,
                }
            }
            if paused || line.is_finished() {
                // Block until the next command: no busy loop while paused.
                match rx.recv() {
                    Ok(WorkerCommand::Quit) | Err(_) => return,
                    Ok(WorkerCommand::Pause(p)) => paused = p,
                    Ok(WorkerCommand::Speed(s)) => speed = s,
                    Ok(WorkerCommand::SetMode(m)) => {
                        line.set_mode(m, "operator");
                    }
                }
                continue;
            }
            let t0 = std::time::Instant::now();
            for e in line.step() {
                match e {
                    Event::Decision(d) => {
                        last_ms = d.ms;
                        behind = budget.is_some_and(|b| d.ms > b.as_secs_f64() * 1e3 * 1.05);
                        last_decision = Some(d.decision);
                    }
                    Event::BinClosed(b) => {
                        closed.push((b.mode, b.utilization, b.items, b.ms_median))
                    }
                    _ => {}
                }
            }
            let view = LineView::of(
                &line,
                closed.clone(),
                last_decision.clone(),
                last_ms,
                behind,
            );
            if ui.send(view).is_err() {
                return;
            }
            let period = Duration::from_secs_f64(1.0 / (rate * speed).max(0.01));
            let rest = period.saturating_sub(t0.elapsed());
            // Sleep in small steps so that commands are answered promptly.
            let until = std::time::Instant::now() + rest;
            while std::time::Instant::now() < until {
                if let Ok(c) = rx.recv_timeout(
                    until
                        .saturating_duration_since(std::time::Instant::now())
                        .min(Duration::from_millis(20)),
                ) {
                    match c {
                        WorkerCommand::Quit => return,
                        WorkerCommand::Pause(p) => {
                            paused = p;
                            break;
                        }
                        WorkerCommand::Speed(s) => speed = s,
                        WorkerCommand::SetMode(m) => {
                            line.set_mode(m, "operator");
                        }
                    }
                }
            }
        }
    });
    (name, tx)
}
