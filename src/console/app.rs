//! Console state and what each key does.

use std::time::Instant;

use crossterm::event::{KeyCode, KeyEvent};

use super::keys::{self, Action, Screen};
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
    /// A replay step (`Forward`, `Back`, `NextBin`, `PrevBin`, `First`, `Last`) on the selected
    /// line, for the replay loop to apply.
    Replay(Action),
}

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
    /// What the console shows (live demo lines, a service's lines, a log): which keys work.
    pub screen: Screen,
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
            screen: Screen::Live,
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

    /// Handles one key by the key table ([`super::keys`]) of the current screen; returns what
    /// the console loop must do.
    pub fn key(&mut self, k: KeyEvent) -> Vec<Command> {
        let n = self.names.len().max(1);
        let Some(action) = keys::action(self.screen, &k) else {
            return vec![];
        };
        if let Some(Confirm::Mode { line, to }) = self.confirm.clone() {
            return match action {
                Action::Yes => {
                    self.confirm = None;
                    vec![Command::ToLine(line, WorkerCommand::SetMode(to))]
                }
                Action::No => {
                    self.confirm = None;
                    vec![]
                }
                Action::Quit if k.code != KeyCode::Char('q') => vec![Command::Quit],
                _ => vec![],
            };
        }
        if self.help {
            match action {
                Action::No | Action::Help | Action::Quit if k.code != KeyCode::Char('c') => {
                    self.help = false;
                    return vec![];
                }
                Action::Quit => return vec![Command::Quit],
                _ => return vec![],
            }
        }
        match action {
            Action::Quit => vec![Command::Quit],
            Action::NextLine => {
                self.selected = (self.selected + 1) % n;
                vec![]
            }
            Action::PrevLine => {
                self.selected = (self.selected + n - 1) % n;
                vec![]
            }
            Action::PickLine(i) => {
                if i < self.names.len() {
                    self.selected = i;
                }
                vec![]
            }
            Action::SwitchMode => {
                self.confirm = Some(Confirm::Mode {
                    line: self.selected,
                    to: self.mode_of(self.selected).other(),
                });
                vec![]
            }
            Action::Pause => {
                self.paused = !self.paused;
                vec![Command::ToAll(WorkerCommand::Pause(self.paused))]
            }
            Action::Faster => {
                self.speed = (self.speed * 2.0).min(64.0);
                vec![Command::ToAll(WorkerCommand::Speed(self.speed))]
            }
            Action::Slower => {
                self.speed = (self.speed / 2.0).max(1.0 / 16.0);
                vec![Command::ToAll(WorkerCommand::Speed(self.speed))]
            }
            Action::Help => {
                self.help = true;
                vec![]
            }
            Action::Theme => {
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
            Action::Forward
            | Action::Back
            | Action::NextBin
            | Action::PrevBin
            | Action::First
            | Action::Last => vec![Command::Replay(action)],
            Action::Yes | Action::No => vec![],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossterm::event::KeyModifiers;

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
