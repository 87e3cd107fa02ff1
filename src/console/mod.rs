//! The operator console: a terminal UI (ratatui + crossterm) over live simulated lines.
//!
//! Each line plans on its own worker thread and sends the UI a [`LineView`] after every step;
//! the UI thread only draws and answers keys, so a key is handled while four lines plan. The UI
//! redraws only when something changed, at most `fps` times a second.

mod app;
pub mod config;
mod fit;
mod heightmap;
mod input;
pub mod keys;
mod message;
mod remote;
pub mod replay;
pub mod theme;
mod ui;
mod worker;

pub use crate::line::LineView;
pub use app::{App, Command as UiCommand, Confirm, Link};
pub use heightmap::HeightMapWidget;
pub use input::{Gone, Input, detach_if_hung_up};
pub use message::{LineTx, Update, WorkerCommand};
pub use remote::{Watched, connect_site};
pub use worker::{SharedRecorder, Worker, spawn_line};

use std::io;
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossterm::event::{Event as TermEvent, KeyEventKind};
use crossterm::execute;
use crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;

use crate::data::Preset;
use crate::line::{GeneratorSource, Line, LineSpec, Mode};
use crate::packing::PackConfig;
use crate::planner::{
    Budget, PlanEndOptions, PlannerError, PlannerKind, SearchOptions, build_kind,
};

/// Mouse capture on or off: clicks (1000) and drags (1002) in SGR coordinates (1006), never
/// any-motion tracking (1003), so that the terminal's own selection works with Shift held
/// (and, with `M`, without).
fn mouse(on: bool) -> io::Result<()> {
    use std::io::Write;
    let mut out = io::stdout();
    if on {
        out.write_all(b"\x1b[?1000h\x1b[?1002h\x1b[?1006h")?;
    } else {
        out.write_all(b"\x1b[?1006l\x1b[?1002l\x1b[?1000l")?;
    }
    out.flush()
}

/// Restores the terminal when dropped, also while unwinding from a panic.
struct TerminalGuard;

impl TerminalGuard {
    fn enter() -> io::Result<Self> {
        use std::io::IsTerminal;
        if !io::stdout().is_terminal() || !io::stdin().is_terminal() {
            return Err(io::Error::other(
                "the console needs a terminal (stdin and stdout are not both one); for a line without one, use `packline run` or `packline serve`",
            ));
        }
        // A terminal that cannot address the cursor gets a plain message, not escapes.
        let term = std::env::var("TERM").unwrap_or_default();
        if term.is_empty() || term == "dumb" {
            return Err(io::Error::other(format!(
                "the console draws a full screen, and this terminal (TERM={}) cannot; run it in a terminal such as xterm, or use `packline inspect` (logs), `packline run` or `packline serve` for plain text",
                if term.is_empty() { "unset" } else { &term }
            )));
        }
        enable_raw_mode()?;
        execute!(io::stdout(), EnterAlternateScreen, crossterm::cursor::Hide)?;
        mouse(true)?;
        Ok(TerminalGuard)
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        let _ = disable_raw_mode();
        let _ = mouse(false);
        let _ = execute!(io::stdout(), LeaveAlternateScreen, crossterm::cursor::Show);
    }
}

/// The console's terminal. Frames are written through one large buffer that ratatui flushes at
/// the end of each draw, so a frame leaves in one write: over ssh it is one burst, not many small
/// packets, and a terminal (or a tmux capture) never shows half of one frame over the last.
type Screen = Terminal<CrosstermBackend<io::BufWriter<io::Stdout>>>;

fn screen() -> io::Result<Screen> {
    Terminal::new(CrosstermBackend::new(io::BufWriter::with_capacity(
        1 << 18,
        io::stdout(),
    )))
}

/// Options of the demo console.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    pub lines: usize,
    pub fps: u32,
    pub seed: u64,
    pub pack: PackConfig,
    pub budget: Budget,
    /// Parcels per second per line at speed ×1.
    pub rate: f64,
    pub theme: theme::Theme,
    pub color: theme::ColorMode,
    /// The themes `t` cycles through (the shipped ones, then the user's).
    pub themes: Vec<theme::Theme>,
    /// Every line gets the same parcels (for a paired A/B comparison; the demo's default).
    pub same_stream: bool,
    /// Set (by a signal handler) when the console must quit as if `q` were pressed.
    pub stop: Option<&'static std::sync::atomic::AtomicBool>,
    /// The search the MPC lines run (its own policy is the PROD lines').
    pub planner: PlannerKind,
    /// How the MPC lines' search values a plan's end ([`SearchOptions::end`]).
    pub end: PlanEndOptions,
    /// The live Foxglove view the lines stream to (`console --foxglove`).
    pub live: Option<Arc<crate::record::live::LiveView>>,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            lines: 4,
            fps: 10,
            seed: 1,
            pack: PackConfig::default(),
            budget: Budget {
                trials: Some(SearchOptions::default().default_trials),
                time: Some(Duration::from_millis(200)),
                cap: None,
            },
            rate: 2.0,
            theme: theme::Theme::by_name("dark").expect("the dark theme ships"),
            themes: config::all_themes(&[]),
            color: theme::ColorMode::auto(),
            same_stream: true,
            stop: None,
            planner: PlannerKind::Mpc,
            end: PlanEndOptions::default(),
            live: None,
        }
    }
}

/// Builds the demo lines from `spec` (its planner the search the MPC lines run): fed by the
/// `jd-like` generator (each its own stream, or all the same one with `same_stream`), the first
/// half on the production policy, the rest on the search (`mpc` by default; its own policy,
/// e.g. `gopt` for `mpc-gopt`, is PROD). Fails when a planner cannot be built (e.g. `mpc-gopt`
/// without a GOPT model).
pub fn demo_lines(spec: &LineSpec, opts: &DemoOptions) -> Result<Vec<Line>, PlannerError> {
    // A search planner's PROD partner must build here (`line::planners` would fall back to a
    // heuristic): the demo's PROD lines are that policy's.
    build_kind(opts.planner.partner(), &spec.context())?;
    (0..opts.lines)
        .map(|i| {
            let id = i as u32 + 1;
            let mode = if i < opts.lines / 2 {
                Mode::Prod
            } else {
                Mode::Mpc
            };
            let seed = if opts.same_stream {
                opts.seed
            } else {
                opts.seed.wrapping_add(id as u64 * 7919)
            };
            spec.line_in(
                id,
                Box::new(GeneratorSource::new(Preset::JdLike, seed)),
                Some(mode),
            )
        })
        .collect()
}

/// The lines a console shows, wherever they run: simulated on this machine's threads, or in a
/// `packline serve` it is connected to.
pub struct Links {
    pub names: Vec<String>,
    /// Where each line's commands go (index = line index).
    pub commands: Vec<LineTx>,
    /// The lines' views, and news of the connection to them.
    pub views: Receiver<Update>,
    /// Shown in the status bar: what is being recorded, or where the lines are.
    pub status: Option<String>,
    /// Every line packs the same parcels: the A/B panel shows the paired difference.
    pub paired: bool,
    /// The role the service gave the console's token (`viewer` may not switch modes).
    pub role: Option<String>,
    /// Simulated lines ([`keys::Screen::Live`]: pause and speed reach them) or a service's
    /// ([`keys::Screen::Attached`]: a real line controller sets their pace).
    pub screen: keys::Screen,
    /// The services' names (a site console's; one, unnamed, otherwise) and the service of
    /// each line (index into them).
    pub controllers: Vec<String>,
    pub controller_of: Vec<usize>,
    /// The index of each service's first line.
    pub offsets: Vec<u32>,
    /// Stops the lines and finishes what they leave (the recording).
    pub finish: Box<dyn FnOnce() -> io::Result<()>>,
}

/// Where and how a console records its lines.
pub struct RecordTo {
    pub path: std::path::PathBuf,
    /// The configuration written to the log's `packline` metadata.
    pub config: serde_json::Value,
    /// Grid cell edge in cm (for the height-map topic).
    pub cell_cm: f64,
}

/// Starts `lines` on their threads, recording all of them to `record` if given.
pub fn start(lines: Vec<Line>, opts: &DemoOptions, record: Option<RecordTo>) -> io::Result<Links> {
    let recorder = match record {
        Some(RecordTo {
            path,
            config,
            cell_cm,
        }) => {
            let r = crate::record::Recorder::create(&path, &config, cell_cm)
                .map_err(io::Error::other)?;
            let r = Arc::new(Mutex::new(r));
            // A line that goes quiet (paused, or waiting on a slow search) still reaches disk.
            crate::record::Recorder::keep_flushed(&r, Duration::from_millis(500));
            Some((path.display().to_string(), r))
        }
        None => None,
    };
    let (tx, rx) = mpsc::channel::<Update>();
    let workers: Vec<Worker> = lines
        .into_iter()
        .map(|l| {
            spawn_line(
                l,
                tx.clone(),
                opts.rate,
                recorder.as_ref().map(|r| r.1.clone()),
                opts.live.clone(),
            )
        })
        .collect();
    let names: Vec<String> = workers.iter().map(|w| w.name.clone()).collect();
    let n = names.len();
    let commands = workers
        .iter()
        .map(|w| LineTx::Worker(w.tx.clone()))
        .collect();
    let status = recorder.as_ref().map(|(p, _)| format!("REC {p}"));
    let finish = Box::new(move || {
        for w in &workers {
            let _ = w.tx.send(WorkerCommand::Quit);
        }
        for w in workers {
            let _ = w.handle.join();
        }
        if let Some((_, r)) = recorder {
            let mut r = r
                .lock()
                .map_err(|_| io::Error::other("a line panicked while recording"))?;
            r.finish().map_err(io::Error::other)?;
        }
        Ok(())
    });
    Ok(Links {
        names,
        commands,
        views: rx,
        status,
        paired: opts.same_stream,
        role: None,
        screen: keys::Screen::Live,
        controllers: vec![String::new()],
        controller_of: vec![0; n],
        offsets: vec![0],
        finish,
    })
}

/// Runs the console on `links` until the operator quits, then finishes them.
pub fn run(links: Links, opts: &DemoOptions) -> io::Result<()> {
    let Links {
        names,
        commands,
        views: rx,
        status,
        paired,
        role,
        screen,
        controllers,
        controller_of,
        offsets,
        finish,
    } = links;
    let mut app = App::new(names);
    app.screen = screen;
    app.set_controllers(controllers, controller_of, offsets);
    app.set_theme(opts.theme.clone(), opts.color);
    app.themes = opts.themes.clone();
    app.paired = paired;
    app.role = role;
    app.source = status;
    let shown = show(&mut app, &rx, commands, opts.fps, opts.stop);
    let finished = finish();
    shown.and(finished)
}

/// How often the loop looks for news of the lines while it waits on the keyboard.
const POLL: Duration = Duration::from_millis(5);

/// The longest the screen goes without a redraw (the data age ticks on it).
const TICK: Duration = Duration::from_millis(500);

fn show(
    app: &mut App,
    rx: &Receiver<Update>,
    mut commands: Vec<LineTx>,
    fps: u32,
    stop: Option<&'static std::sync::atomic::AtomicBool>,
) -> io::Result<()> {
    let _guard = TerminalGuard::enter()?;
    let mut terminal = screen()?;
    let mut input = Input::start(stop);
    let frame = Duration::from_secs_f64(1.0 / fps.max(1) as f64);
    let mut dirty = true;
    let mut last_draw = Instant::now() - frame;
    loop {
        while let Ok(mut u) = rx.try_recv() {
            // A late service's lines: their commands go where their lines are appended.
            if let Update::Joined { commands: c, .. } = &mut u {
                commands.append(c);
            }
            app.apply(u);
            dirty = true;
        }
        // The data age and a stale mark move on while nothing arrives.
        if last_draw.elapsed() >= TICK {
            dirty = true;
        }
        if dirty && last_draw.elapsed() >= frame {
            if let Err(e) = terminal.draw(|f| ui::draw(f, app)) {
                // A terminal that hung up between two checks: stop as on a hang-up.
                return if detach_if_hung_up() { Ok(()) } else { Err(e) };
            }
            last_draw = Instant::now();
            dirty = false;
        }
        // Waiting on the keyboard, look at the lines every few ms: a change is drawn at the
        // next frame, not a whole frame after it came (a site's overview within 100 ms of a
        // change, `docs/experiments/site_scale.py`).
        let wait = if dirty {
            frame.saturating_sub(last_draw.elapsed())
        } else {
            frame
        }
        .min(POLL);
        // A signal or a terminal that went away ends the console as `q` does.
        let Ok(event) = input.next(wait) else {
            return Ok(());
        };
        if let Some(event) = event {
            match event {
                e @ (TermEvent::Key(_) | TermEvent::Mouse(_)) => {
                    let cmds = match e {
                        TermEvent::Key(k) if k.kind == KeyEventKind::Press => app.key(k),
                        TermEvent::Mouse(m) => app.mouse(m),
                        _ => vec![],
                    };
                    for cmd in cmds {
                        match cmd {
                            UiCommand::Quit => return Ok(()),
                            UiCommand::ToLine(i, c) => {
                                if let Some(w) = commands.get(i) {
                                    let _ = w.send(c);
                                }
                            }
                            UiCommand::ToAll(c) => {
                                for w in &commands {
                                    let _ = w.send(c.clone());
                                }
                            }
                            // Live and attached screens have no replay keys.
                            UiCommand::Replay(_) => {}
                            UiCommand::Redraw => terminal.clear()?,
                            UiCommand::Mouse(on) => mouse(on)?,
                        }
                    }
                    dirty = true;
                }
                TermEvent::Resize(..) => dirty = true,
                _ => {}
            }
        }
    }
}
