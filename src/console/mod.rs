//! The operator console: a terminal UI (ratatui + crossterm) over live simulated lines.
//!
//! Each line plans on its own worker thread and sends the UI a [`LineView`] after every step;
//! the UI thread only draws and answers keys, so a key is handled while four lines plan. The UI
//! redraws only when something changed, at most `fps` times a second.

mod app;
mod heightmap;
pub mod replay;
pub mod theme;
mod ui;
mod worker;

pub use app::{App, Command as UiCommand, Confirm};
pub use heightmap::HeightMapWidget;
pub use worker::{LineView, WorkerCommand, spawn_line};

use std::io;
use std::sync::Arc;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crossterm::event::{self, Event as TermEvent, KeyEventKind};
use crossterm::execute;
use crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;

use crate::data::Preset;
use crate::line::{GeneratorSource, Line, LineConfig, Mode};
use crate::packing::PackConfig;
use crate::planner::{Budget, PlannerContext, SearchOptions, build};
use crate::policy::Model;

/// Restores the terminal when dropped, also while unwinding from a panic.
struct TerminalGuard;

impl TerminalGuard {
    fn enter() -> io::Result<Self> {
        enable_raw_mode()?;
        execute!(io::stdout(), EnterAlternateScreen, crossterm::cursor::Hide)?;
        Ok(TerminalGuard)
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        let _ = disable_raw_mode();
        let _ = execute!(io::stdout(), LeaveAlternateScreen, crossterm::cursor::Show);
    }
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
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            lines: 4,
            fps: 10,
            seed: 1,
            pack: PackConfig::default(),
            budget: Budget {
                trials: Some(100),
                time: Some(Duration::from_millis(200)),
            },
            rate: 2.0,
            theme: theme::Theme::by_name("dark").expect("the dark theme ships"),
            color: theme::ColorMode::auto(),
        }
    }
}

/// Builds the demo lines: fed by the `jd-like` generator, the first half on the production
/// policy, the rest on MPC.
pub fn demo_lines(model: Arc<Model>, opts: &DemoOptions) -> Vec<Line> {
    let ctx = PlannerContext {
        cfg: opts.pack,
        seed: opts.seed,
        known_items: Vec::new(),
        model: Ok(model.clone()),
        lookahead_model: None,
        search: SearchOptions::default(),
    };
    let types = Arc::new(model.item_types.clone());
    (0..opts.lines)
        .map(|i| {
            let id = i as u32 + 1;
            let mode = if i < opts.lines / 2 {
                Mode::Prod
            } else {
                Mode::Mpc
            };
            let prod = build("policy", &ctx).expect("the policy planner builds with a model");
            let mpc = build("mpc", &ctx).expect("the MPC planner builds with a model");
            Line::new(
                LineConfig {
                    id,
                    name: format!("line {id}"),
                    pack: opts.pack,
                    lookahead: 4,
                    budget: opts.budget,
                },
                Box::new(GeneratorSource::new(
                    Preset::JdLike,
                    opts.seed.wrapping_add(id as u64 * 7919),
                )),
                prod,
                mpc,
                mode,
                types.clone(),
            )
        })
        .collect()
}

/// Runs the console on `lines` until the operator quits.
pub fn run(lines: Vec<Line>, opts: &DemoOptions) -> io::Result<()> {
    let (tx, rx) = mpsc::channel::<LineView>();
    let mut workers = Vec::new();
    for line in lines {
        workers.push(spawn_line(line, tx.clone(), opts.rate));
    }
    drop(tx);
    let mut app = App::new(workers.iter().map(|w| w.0.clone()).collect());
    app.set_theme(opts.theme.clone(), opts.color);
    let _guard = TerminalGuard::enter()?;
    let mut terminal = Terminal::new(CrosstermBackend::new(io::stdout()))?;
    let frame = Duration::from_secs_f64(1.0 / opts.fps.max(1) as f64);
    let mut dirty = true;
    let mut last_draw = Instant::now() - frame;
    loop {
        while let Ok(v) = rx.try_recv() {
            app.update(v);
            dirty = true;
        }
        if dirty && last_draw.elapsed() >= frame {
            terminal.draw(|f| ui::draw(f, &app))?;
            last_draw = Instant::now();
            dirty = false;
        }
        let wait = if dirty {
            frame.saturating_sub(last_draw.elapsed())
        } else {
            frame
        };
        if event::poll(wait)? {
            match event::read()? {
                TermEvent::Key(k) if k.kind == KeyEventKind::Press => {
                    for cmd in app.key(k) {
                        match cmd {
                            UiCommand::Quit => {
                                for (_, w) in &workers {
                                    let _ = w.send(WorkerCommand::Quit);
                                }
                                return Ok(());
                            }
                            UiCommand::ToLine(i, c) => {
                                if let Some((_, w)) = workers.get(i) {
                                    let _ = w.send(c);
                                }
                            }
                            UiCommand::ToAll(c) => {
                                for (_, w) in &workers {
                                    let _ = w.send(c.clone());
                                }
                            }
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
