//! What passes between the console's screen and its lines: [`Update`]s come up from the lines
//! (simulated, a service's, a site's), [`WorkerCommand`]s go down to them. Below both the
//! [`super::app`] that reads the one and the [`super::worker`] that reads the other.

use crate::line::{LineView, Mode};

/// What reaches the console from its lines.
#[derive(Clone, Debug)]
pub enum Update {
    /// A line's view, after a change.
    View(Box<LineView>),
    /// A view from service `c` (a site console's), with the service's own line id.
    ViewOf(usize, Box<LineView>),
    /// A service that was down at the start answers: its lines, named, and where each line's
    /// commands go. They take the place of its one `NAME/*` row.
    Joined {
        controller: usize,
        names: Vec<String>,
        commands: Vec<LineTx>,
    },
    /// The connection to a service (the index of [`App::controllers`]; 0 with one) is lost,
    /// with why, and being retried.
    Lost(usize, String),
    /// It is back.
    Back(usize),
}

/// Commands from the UI to a line.
#[derive(Clone, Debug, PartialEq)]
pub enum WorkerCommand {
    SetMode(Mode),
    Pause(bool),
    /// Speed factor over the base rate.
    Speed(f64),
    Quit,
}

/// Where one line's commands go: a simulated line's worker thread, or the task that speaks to
/// the line's service (sent straight onto its tokio channel, which any thread may send on: no
/// thread per line). A service's line takes only mode switches; its pace is the controller's,
/// so pause and speed do nothing there.
#[derive(Clone, Debug)]
pub enum LineTx {
    Worker(std::sync::mpsc::Sender<WorkerCommand>),
    Service {
        /// The line's id on its service.
        id: u32,
        switches: tokio::sync::mpsc::UnboundedSender<(u32, Mode)>,
    },
    /// A row with no line behind it yet (a service down at the start).
    Nowhere,
}

impl LineTx {
    /// Sends `c`; `false` when the line is gone.
    pub fn send(&self, c: WorkerCommand) -> bool {
        match self {
            LineTx::Worker(tx) => tx.send(c).is_ok(),
            LineTx::Service { id, switches } => match c {
                WorkerCommand::SetMode(m) => switches.send((*id, m)).is_ok(),
                WorkerCommand::Pause(_) | WorkerCommand::Speed(_) | WorkerCommand::Quit => true,
            },
            LineTx::Nowhere => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A service's line takes its mode switches straight onto the connection's channel, and
    /// nothing else; a row with no line behind it takes nothing.
    #[test]
    fn a_service_line_takes_only_mode_switches() {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        let line = LineTx::Service {
            id: 3,
            switches: tx,
        };
        assert!(line.send(WorkerCommand::Pause(true)));
        assert!(line.send(WorkerCommand::SetMode(Mode::Mpc)));
        assert_eq!(rx.try_recv().unwrap(), (3, Mode::Mpc));
        assert!(rx.try_recv().is_err());
        assert!(!LineTx::Nowhere.send(WorkerCommand::Quit));
        let (wtx, wrx) = std::sync::mpsc::channel();
        assert!(LineTx::Worker(wtx).send(WorkerCommand::Speed(2.0)));
        assert_eq!(wrx.recv().unwrap(), WorkerCommand::Speed(2.0));
    }
}
