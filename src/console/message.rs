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
        commands: Vec<std::sync::mpsc::Sender<WorkerCommand>>,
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
