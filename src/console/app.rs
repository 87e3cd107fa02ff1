//! Console state and what each key does.

use std::time::Instant;

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

use super::theme::{ColorMode, THEMES, Theme};
use super::worker::WorkerCommand;
use crate::line::LineView;
use crate::line::Mode;

/// A question the operator must answer before it takes effect.
#[derive(Clone, Debug, PartialEq)]
pub enum Confirm {
    Mode { line: usize, to: Mode },
}

/// What a key asks the console loop to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    Quit,
    ToLine(usize, WorkerCommand),
    ToAll(WorkerCommand),
}

/// The keymap: (keys, what they do). Help and the status bar are generated from it.
pub const KEYMAP: [(&str, &str); 9] = [
    ("Tab ←→ 1-9", "pick a line"),
    ("m", "switch the line between PROD and MPC (asks first)"),
    ("space", "pause / resume"),
    ("+ -", "faster / slower"),
    ("?", "help"),
    ("t", "next theme (dark, light, high-contrast, mono)"),
    ("y n", "answer a question"),
    ("Esc", "close help or a question"),
    ("q Ctrl-C", "quit"),
];

pub struct App {
    pub names: Vec<String>,
    pub views: Vec<Option<LineView>>,
    pub selected: usize,
    pub confirm: Option<Confirm>,
    pub help: bool,
    pub paused: bool,
    pub speed: f64,
    /// Whether colours are drawn (the theme is not mono and the terminal gets colour).
    pub color: bool,
    pub theme: Theme,
    pub color_mode: ColorMode,
    pub last_update: Option<Instant>,
    /// In replay: where the cursor stands, for the status bar.
    pub replay: Option<String>,
    /// Every line packs the same parcels: the A/B panel adds the paired difference.
    pub paired: bool,
    /// What the status bar says of the lines' source (recording, the service connected to).
    pub source: Option<String>,
    /// Pause and speed reach the lines (not so for a real line controller's lines).
    pub pace: bool,
}

impl App {
    pub fn new(names: Vec<String>) -> Self {
        let n = names.len();
        App {
            names,
            views: vec![None; n],
            selected: 0,
            confirm: None,
            help: false,
            paused: false,
            speed: 1.0,
            color: ColorMode::auto() != ColorMode::None,
            theme: Theme::by_name("dark").expect("the dark theme ships"),
            color_mode: ColorMode::auto(),
            last_update: None,
            replay: None,
            paired: false,
            source: None,
            pace: true,
        }
    }

    /// Uses `theme` at colour depth `mode`.
    pub fn set_theme(&mut self, theme: Theme, mode: ColorMode) {
        self.color = !theme.mono && mode != ColorMode::None;
        self.theme = theme;
        self.color_mode = mode;
    }

    pub fn update(&mut self, v: LineView) {
        if let Some(slot) = self.views.get_mut((v.id as usize).wrapping_sub(1)) {
            *slot = Some(v);
            self.last_update = Some(Instant::now());
        }
    }

    fn mode_of(&self, i: usize) -> Mode {
        self.views
            .get(i)
            .and_then(|v| v.as_ref())
            .map(|v| v.mode)
            .unwrap_or(Mode::Prod)
    }

    /// Handles one key; returns what the console loop must do.
    pub fn key(&mut self, k: KeyEvent) -> Vec<Command> {
        let n = self.names.len().max(1);
        if k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL) {
            return vec![Command::Quit];
        }
        if let Some(Confirm::Mode { line, to }) = self.confirm.clone() {
            return match k.code {
                KeyCode::Char('y') | KeyCode::Enter => {
                    self.confirm = None;
                    vec![Command::ToLine(line, WorkerCommand::SetMode(to))]
                }
                KeyCode::Char('n') | KeyCode::Esc => {
                    self.confirm = None;
                    vec![]
                }
                _ => vec![],
            };
        }
        if self.help {
            if matches!(
                k.code,
                KeyCode::Esc | KeyCode::Char('?') | KeyCode::Char('q')
            ) {
                self.help = false;
            }
            return vec![];
        }
        match k.code {
            KeyCode::Char('q') => vec![Command::Quit],
            KeyCode::Tab | KeyCode::Right => {
                self.selected = (self.selected + 1) % n;
                vec![]
            }
            KeyCode::BackTab | KeyCode::Left => {
                self.selected = (self.selected + n - 1) % n;
                vec![]
            }
            KeyCode::Char(c @ '1'..='9') => {
                let i = c as usize - '1' as usize;
                if i < self.names.len() {
                    self.selected = i;
                }
                vec![]
            }
            KeyCode::Char('m') => {
                self.confirm = Some(Confirm::Mode {
                    line: self.selected,
                    to: self.mode_of(self.selected).other(),
                });
                vec![]
            }
            KeyCode::Char(' ' | '+' | '=' | '-') if !self.pace => vec![],
            KeyCode::Char(' ') => {
                self.paused = !self.paused;
                vec![Command::ToAll(WorkerCommand::Pause(self.paused))]
            }
            KeyCode::Char('+') | KeyCode::Char('=') => {
                self.speed = (self.speed * 2.0).min(64.0);
                vec![Command::ToAll(WorkerCommand::Speed(self.speed))]
            }
            KeyCode::Char('-') => {
                self.speed = (self.speed / 2.0).max(1.0 / 16.0);
                vec![Command::ToAll(WorkerCommand::Speed(self.speed))]
            }
            KeyCode::Char('?') => {
                self.help = true;
                vec![]
            }
            KeyCode::Char('t') => {
                let i = THEMES
                    .iter()
                    .position(|(n, _)| *n == self.theme.name)
                    .unwrap_or(0);
                let next = THEMES[(i + 1) % THEMES.len()].0;
                if let Ok(t) = Theme::by_name(next) {
                    self.set_theme(t, self.color_mode);
                }
                vec![]
            }
            _ => vec![],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(c: KeyCode) -> KeyEvent {
        KeyEvent::new(c, KeyModifiers::NONE)
    }

    #[test]
    fn mode_switch_asks_first_and_goes_to_the_selected_line() {
        let mut a = App::new(vec!["line 1".into(), "line 2".into()]);
        a.key(key(KeyCode::Char('2')));
        assert_eq!(a.selected, 1);
        assert!(a.key(key(KeyCode::Char('m'))).is_empty());
        assert_eq!(
            a.confirm,
            Some(Confirm::Mode {
                line: 1,
                to: Mode::Mpc
            })
        );
        assert_eq!(
            a.key(key(KeyCode::Char('y'))),
            vec![Command::ToLine(1, WorkerCommand::SetMode(Mode::Mpc))]
        );
        a.key(key(KeyCode::Char('m')));
        assert!(a.key(key(KeyCode::Char('n'))).is_empty());
        assert_eq!(a.confirm, None);
        assert_eq!(
            a.key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            vec![Command::Quit]
        );
        a.key(key(KeyCode::Tab));
        assert_eq!(a.selected, 0);
        assert_eq!(
            a.key(key(KeyCode::Char(' '))),
            vec![Command::ToAll(WorkerCommand::Pause(true))]
        );
    }
}
