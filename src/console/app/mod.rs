//! Console state and what each key does.

use std::time::{Duration, Instant};

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers, MouseButton, MouseEvent, MouseEventKind};
use ratatui::layout::Rect;

pub mod overview;

use super::keys::{self, Action, Screen};
use super::message::{Update, WorkerCommand};
use super::theme::{ColorMode, Theme};
use crate::line::{ClosedBin, LineView, Mode, merge_closed};

/// A simulated line that has sent nothing for this long, while it runs, is shown as stale.
pub const STALE_AFTER: Duration = Duration::from_secs(5);

/// Closed bins the console keeps per line for the A/B (the latest; a line closes one about
/// every 30 parcels, so this is days of a line at its rate).
pub const HISTORY_BINS: usize = 100_000;

/// The connection to a service's lines (simulated lines are always `Up`).
#[derive(Clone, Debug, PartialEq)]
pub enum Link {
    Up,
    /// Down since `since_ns` (wall clock, ns since the Unix epoch), with why.
    Down {
        since_ns: u64,
        why: String,
    },
}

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
    /// Clear the terminal and draw the whole frame again.
    Redraw,
    /// Turn mouse capture on or off.
    Mouse(bool),
}

/// Events the console keeps for its events list (the latest).
pub const EVENTS_KEPT: usize = 1000;

/// Something that happened on a line or to the connection, for the events list.
#[derive(Clone, Debug, PartialEq)]
pub struct ConsoleEvent {
    /// Wall clock, ns since the Unix epoch.
    pub at_ns: u64,
    /// The line (0-based) it is about, if one.
    pub line: Option<usize>,
    pub what: String,
    /// Something to act on (an alert), rather than news.
    pub alert: bool,
}

/// How long a key's answer ([`App::flash`]) stays in the footer.
pub const FLASH_FOR: Duration = Duration::from_secs(10);

pub struct App {
    pub names: Vec<String>,
    pub views: Vec<Option<LineView>>,
    pub selected: usize,
    pub confirm: Option<Confirm>,
    pub help: bool,
    /// Rows the help panel is scrolled down by (j/k, PgDn/PgUp while it is open).
    pub help_scroll: u16,
    pub paused: bool,
    pub speed: f64,
    /// Whether colours are drawn (the theme is not mono and the terminal gets colour).
    pub color: bool,
    pub theme: Theme,
    /// The themes `t` cycles through.
    pub themes: Vec<Theme>,
    pub color_mode: ColorMode,
    /// When each line's last view came: on this machine's clock, and the wall clock (ns).
    pub updated: Vec<Option<(Instant, u64)>>,
    /// Each line's closed bins seen so far (at most [`HISTORY_BINS`]), for the A/B.
    pub history: Vec<Vec<ClosedBin>>,
    /// The connection to each service (one for the demo, a replay or one `--connect`).
    pub links: Vec<Link>,
    /// The services' names (a site console's controllers; one unnamed otherwise).
    pub controllers: Vec<String>,
    /// The service each line is on (index into [`Self::links`]).
    pub controller_of: Vec<usize>,
    /// The console's index of each service's first line (its line K is at `offsets[c] + K − 1`).
    pub offsets: Vec<u32>,
    /// Lines that stand for a service down at the start (`NAME/*`) and have been replaced by its
    /// lines: not shown.
    pub retired: Vec<bool>,
    /// The site overview, when the console watches more than one service.
    pub overview: Option<overview::Overview>,
    /// What happened, oldest first (at most [`EVENTS_KEPT`]).
    pub events: std::collections::VecDeque<ConsoleEvent>,
    /// The events list is open, scrolled this many events back from the latest (of those the
    /// search matches).
    pub events_open: Option<usize>,
    /// The events list shows only the events that hold this text (any case); `/` in the list
    /// types it, Enter keeps it, Esc clears it.
    pub events_search: String,
    /// `/` was pressed in the events list: keys go to `events_search`.
    pub events_typing: bool,
    /// The role the service gave the console's token (`None`: demo lines, or no token).
    pub role: Option<String>,
    /// Mouse capture is on (`M` turns it off, giving the terminal its text selection back).
    pub mouse_on: bool,
    /// A key's answer for the footer (a refusal, the mouse's new state), and when: shown for
    /// [`FLASH_FOR`].
    pub flash: Option<(String, Instant)>,
    /// In replay: where the cursor stands, for the status bar.
    pub replay: Option<String>,
    /// Every line packs the same parcels: the A/B panel adds the paired difference.
    pub paired: bool,
    /// What the status bar says of the lines' source (recording, the service connected to).
    pub source: Option<String>,
    /// What the console shows (live demo lines, a service's lines, a log): which keys work.
    pub screen: Screen,
    /// The candidate trajectory picked with j/k or the mouse (row of the candidates table).
    pub candidate: Option<usize>,
    /// Where the last frame drew what the mouse can click.
    pub hits: Hits,
}

/// Screen areas of the last frame that take mouse clicks (set while drawing).
#[derive(Debug, Default)]
pub struct Hits {
    /// The tab bar, and the x range of each tab in it.
    pub tabs: std::cell::Cell<Rect>,
    pub tab_spans: std::cell::RefCell<Vec<(u16, u16)>>,
    /// The candidates table's rows (inside its border, below its header).
    pub candidates: std::cell::Cell<Rect>,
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
            help_scroll: 0,
            flash: None,
            paused: false,
            speed: 1.0,
            color: ColorMode::auto() != ColorMode::None,
            theme: Theme::by_name("dark").expect("the dark theme ships"),
            themes: super::config::all_themes(&[]),
            color_mode: ColorMode::auto(),
            updated: vec![None; n],
            history: vec![Vec::new(); n],
            links: vec![Link::Up],
            controllers: vec![String::new()],
            controller_of: vec![0; n],
            offsets: vec![0],
            retired: vec![false; n],
            overview: None,
            events: Default::default(),
            events_open: None,
            events_search: String::new(),
            events_typing: false,
            mouse_on: true,
            role: None,
            replay: None,
            paired: false,
            source: None,
            screen: Screen::Live,
            candidate: None,
            hits: Hits::default(),
        }
    }

    /// Text in theme colour `c`; without colour, bold and reversed (it still stands out).
    pub fn fg(&self, c: super::theme::ThemeColor) -> ratatui::style::Style {
        use ratatui::style::{Modifier, Style};
        match self
            .color
            .then(|| self.theme.color(c, self.color_mode))
            .flatten()
        {
            Some(col) => Style::default().fg(col),
            None => Style::default().add_modifier(Modifier::REVERSED),
        }
    }

    /// Uses `theme` at colour depth `mode`.
    pub fn set_theme(&mut self, theme: Theme, mode: ColorMode) {
        self.color = !theme.mono && mode != ColorMode::None;
        self.theme = theme;
        self.color_mode = mode;
    }

    /// Whether the console's token may switch a line's mode (a `viewer` may not).
    /// The key's answer while it is fresh.
    pub fn flash_text(&self) -> Option<&str> {
        self.flash
            .as_ref()
            .filter(|(_, at)| at.elapsed() < FLASH_FOR)
            .map(|(t, _)| t.as_str())
    }

    pub fn may_switch(&self) -> bool {
        self.role.as_deref() != Some("viewer")
    }

    /// Adds an event to the list.
    pub fn event(&mut self, line: Option<usize>, what: String, alert: bool) {
        if self.events.len() == EVENTS_KEPT {
            self.events.pop_front();
        }
        self.events.push_back(ConsoleEvent {
            at_ns: crate::record::now_ns(),
            line,
            what,
            alert,
        });
    }

    /// The events a new view of line `i` tells, against the one it replaces.
    fn events_of(&mut self, i: usize, v: &LineView) {
        let name = self.names.get(i).cloned().unwrap_or_default();
        let old = self.views.get(i).cloned().flatten();
        let Some(old) = old else {
            self.event(Some(i), format!("{name}: first view ({})", v.mode), false);
            return;
        };
        if old.mode != v.mode {
            let by = v
                .switched_by
                .as_deref()
                .map(|b| format!(" by {b}"))
                .unwrap_or_default();
            self.event(
                Some(i),
                format!("{name}: switched {} → {}{by}", old.mode, v.mode),
                false,
            );
        }
        if old.shift_alarm.is_none()
            && let Some(step) = v.shift_alarm
        {
            self.event(
                Some(i),
                format!("{name}: SHIFT ALARM at decision {step}: unusual parcels"),
                true,
            );
        } else if old.shift_alarm.is_some() && v.shift_alarm.is_none() {
            self.event(Some(i), format!("{name}: shift alarm cleared"), false);
        }
        let fell = |x: &LineView| x.decision.as_ref().is_some_and(|d| d.explanation.fell_back);
        if v.steps != old.steps && fell(v) {
            self.event(
                Some(i),
                format!("{name}: decision {} fell back to the policy", v.steps),
                true,
            );
        }
        if v.behind && (!old.behind || v.steps != old.steps) {
            self.event(
                Some(i),
                format!("{name}: late decision: {:.1} ms over its budget", v.ms),
                true,
            );
        }
        if v.behind_feed > 0 && old.behind_feed == 0 {
            self.event(
                Some(i),
                format!("{name}: behind its feed by {} parcels", v.behind_feed),
                true,
            );
        }
        if v.note != old.note
            && let Some(n) = &v.note
        {
            self.event(Some(i), format!("{name}: {n}"), true);
        }
        if v.finished && !old.finished {
            self.event(Some(i), format!("{name}: stream ended"), false);
        }
    }

    pub fn update(&mut self, v: LineView) {
        let i = (v.id as usize).wrapping_sub(1);
        if i < self.views.len() && self.screen != Screen::Replay {
            self.events_of(i, &v);
        }
        if let Some(slot) = self.views.get_mut(i) {
            if let Some(h) = self.history.get_mut(i) {
                merge_closed(h, &v, HISTORY_BINS);
            }
            *slot = Some(v);
            if let Some(u) = self.updated.get_mut(i) {
                *u = Some((Instant::now(), crate::record::now_ns()));
            }
        }
    }

    /// Takes in what came from the lines.
    pub fn apply(&mut self, u: Update) {
        match u {
            Update::View(v) => self.update(*v),
            Update::ViewOf(c, mut v) => {
                if let Some(base) = self.offsets.get(c) {
                    v.id += base;
                    self.update(*v);
                }
            }
            Update::Joined {
                controller, names, ..
            } => self.join(controller, names),
            Update::Lost(c, why) => {
                if let Some(link) = self.links.get_mut(c)
                    && *link == Link::Up
                {
                    *link = Link::Down {
                        since_ns: crate::record::now_ns(),
                        why: why.clone(),
                    };
                    self.event(None, why, true);
                }
            }
            Update::Back(c) => {
                if let Some(link) = self.links.get_mut(c)
                    && *link != Link::Up
                {
                    *link = Link::Up;
                    let name = &self.controllers[c];
                    let what = if name.is_empty() {
                        "reconnected".to_string()
                    } else {
                        format!("{name}: reconnected")
                    };
                    self.event(None, what, false);
                }
            }
        }
    }

    /// Seconds since the last view of any line, if one has come.
    pub fn since_any(&self) -> Option<f64> {
        self.updated
            .iter()
            .flatten()
            .map(|(t, _)| t.elapsed().as_secs_f64())
            .reduce(f64::min)
    }

    /// Seconds since line `i`'s last view, if it has sent one.
    pub fn age(&self, i: usize) -> Option<f64> {
        self.updated
            .get(i)
            .copied()
            .flatten()
            .map(|(t, _)| t.elapsed().as_secs_f64())
    }

    /// Whether line `i`'s data are stale, and since when (wall clock, ns): the connection is
    /// down (since its last view, or the loss where it sent none), or a running simulated line
    /// has sent nothing for [`STALE_AFTER`]. A replay, a paused demo and a finished line are
    /// never stale.
    pub fn stale(&self, i: usize) -> Option<u64> {
        let last = self.updated.get(i).copied().flatten();
        if let Link::Down { since_ns, .. } = self.link_of(i) {
            return Some(last.map_or(*since_ns, |(_, w)| w.min(*since_ns)));
        }
        let running = self.screen == Screen::Live
            && self.replay.is_none()
            && !self.paused
            && self
                .views
                .get(i)
                .and_then(|v| v.as_ref())
                .is_some_and(|v| !v.finished);
        match last {
            Some((t, w)) if running && t.elapsed() >= STALE_AFTER => Some(w),
            _ => None,
        }
    }

    /// The connection line `i` comes over.
    pub fn link_of(&self, i: usize) -> &Link {
        let c = self.controller_of.get(i).copied().unwrap_or(0);
        self.links.get(c).unwrap_or(&Link::Up)
    }

    /// Service `c`'s lines, named, after it was down at the start: appended (the lines before
    /// keep their places and keys), its `NAME/*` row retired. The console loop has added their
    /// commands in the same order ([`Update::Joined`]).
    pub fn join(&mut self, c: usize, names: Vec<String>) {
        for i in 0..self.names.len() {
            if self.controller_of[i] == c {
                self.retired[i] = true;
            }
        }
        if let Some(o) = self.offsets.get_mut(c) {
            *o = self.names.len() as u32;
        }
        let name = self.controllers.get(c).cloned().unwrap_or_default();
        self.event(None, format!("{name}: up, {} lines", names.len()), false);
        for n in names {
            self.names.push(n);
            self.views.push(None);
            self.updated.push(None);
            self.history.push(Vec::new());
            self.controller_of.push(c);
            self.retired.push(false);
        }
    }

    /// Watches `controllers` (names), line `i` on `controller_of[i]`, service `c`'s first line
    /// at `offsets[c]`: the site console, which opens on the overview when there is more than
    /// one.
    pub fn set_controllers(
        &mut self,
        controllers: Vec<String>,
        controller_of: Vec<usize>,
        offsets: Vec<u32>,
    ) {
        self.links = vec![Link::Up; controllers.len().max(1)];
        if controllers.len() > 1 {
            self.overview = Some(overview::Overview::default());
            self.screen = Screen::Site;
        }
        self.controllers = controllers;
        self.controller_of = controller_of;
        self.offsets = offsets;
    }

    /// The closed bins of every line, for the A/B.
    pub fn histories(&self) -> Vec<&[ClosedBin]> {
        self.history.iter().map(|h| h.as_slice()).collect()
    }

    /// Trajectories shown for the selected line's last decision.
    fn candidates(&self) -> usize {
        self.views
            .get(self.selected)
            .and_then(|v| v.as_ref())
            .and_then(|v| v.decision.as_ref())
            .map_or(0, |d| d.explanation.trajectories.len())
    }

    /// Moves the candidate selection by `by` rows (the first move picks the first row).
    fn move_candidate(&mut self, by: isize) {
        let n = self.candidates();
        if n == 0 {
            self.candidate = None;
            return;
        }
        self.candidate = Some(match self.candidate {
            None => 0,
            Some(c) => (c as isize + by).clamp(0, n as isize - 1) as usize,
        });
    }

    fn select_line(&mut self, i: usize) {
        if i < self.names.len() && i != self.selected {
            self.selected = i;
            self.candidate = None;
        }
    }

    /// Handles one mouse event: a click on a tab picks its line, a click on a candidate row
    /// picks that candidate, the wheel moves the candidate selection.
    pub fn mouse(&mut self, m: MouseEvent) -> Vec<Command> {
        let inside = |r: Rect| {
            m.column >= r.x && m.column < r.x + r.width && m.row >= r.y && m.row < r.y + r.height
        };
        match m.kind {
            MouseEventKind::Down(MouseButton::Left) => {
                if inside(self.hits.tabs.get()) {
                    let spans = self.hits.tab_spans.borrow().clone();
                    if let Some(i) = spans
                        .iter()
                        .position(|&(a, b)| m.column >= a && m.column < b)
                    {
                        self.select_line(i);
                    }
                } else if inside(self.hits.candidates.get()) {
                    let row = (m.row - self.hits.candidates.get().y) as usize;
                    if row < self.candidates() {
                        self.candidate = Some(row);
                    }
                }
            }
            MouseEventKind::ScrollDown => self.move_candidate(1),
            MouseEventKind::ScrollUp => self.move_candidate(-1),
            _ => {}
        }
        vec![]
    }

    fn mode_of(&self, i: usize) -> Mode {
        self.views
            .get(i)
            .and_then(|v| v.as_ref())
            .map(|v| v.mode)
            .unwrap_or(Mode::Prod)
    }

    /// The events the list shows: those that hold [`App::events_search`] (any case), oldest
    /// first.
    pub fn events_shown(&self) -> Vec<&ConsoleEvent> {
        let needle = self.events_search.to_lowercase();
        self.events
            .iter()
            .filter(|e| needle.is_empty() || e.what.to_lowercase().contains(&needle))
            .collect()
    }

    /// A key in the open events list that the search takes: `/` starts it, and while it is
    /// typed every key edits it (Enter keeps it, Esc clears it). `false` for the others.
    fn events_key(&mut self, k: &KeyEvent) -> bool {
        if !self.events_typing {
            if k.code == KeyCode::Char('/')
                && !k
                    .modifiers
                    .intersects(KeyModifiers::CONTROL | KeyModifiers::ALT)
            {
                self.events_typing = true;
                return true;
            }
            return false;
        }
        if k.modifiers.contains(KeyModifiers::CONTROL) {
            return false;
        }
        match k.code {
            KeyCode::Enter => self.events_typing = false,
            KeyCode::Esc => {
                self.events_typing = false;
                self.events_search.clear();
            }
            KeyCode::Backspace => {
                self.events_search.pop();
            }
            KeyCode::Char(c) => self.events_search.push(c),
            _ => return false,
        }
        self.events_open = Some(0);
        true
    }

    /// Handles one key by the key table ([`super::keys`]) of the current screen; returns what
    /// the console loop must do.
    pub fn key(&mut self, k: KeyEvent) -> Vec<Command> {
        if self.screen == Screen::Site
            && let Some(done) = self.overview_key(k)
        {
            return done;
        }
        if self.events_open.is_some() && self.events_key(&k) {
            return vec![];
        }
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
        if let Some(back) = self.events_open {
            let last = self.events_shown().len().saturating_sub(1);
            match action {
                Action::Quit => return vec![Command::Quit],
                Action::No if !self.events_search.is_empty() => {
                    self.events_search.clear();
                    self.events_open = Some(0);
                }
                Action::No | Action::Events => self.events_open = None,
                Action::NextCandidate => self.events_open = Some(back.saturating_sub(1)),
                Action::PrevCandidate => self.events_open = Some((back + 1).min(last)),
                Action::PageDown => self.events_open = Some(back.saturating_sub(10)),
                Action::PageUp => self.events_open = Some((back + 10).min(last)),
                Action::Redraw => return vec![Command::Redraw],
                _ => {}
            }
            return vec![];
        }
        if self.help {
            // q quits here too, as the footer says; Esc and ? close the help.
            match action {
                Action::No | Action::Help => self.help = false,
                Action::Quit => return vec![Command::Quit],
                Action::NextCandidate => self.help_scroll = self.help_scroll.saturating_add(1),
                Action::PrevCandidate => self.help_scroll = self.help_scroll.saturating_sub(1),
                Action::PageDown => self.help_scroll = self.help_scroll.saturating_add(10),
                Action::PageUp => self.help_scroll = self.help_scroll.saturating_sub(10),
                Action::Redraw => return vec![Command::Redraw],
                _ => {}
            }
            return vec![];
        }
        match action {
            Action::Quit => vec![Command::Quit],
            Action::NextLine => {
                self.select_line((self.selected + 1) % n);
                vec![]
            }
            Action::PrevLine => {
                self.select_line((self.selected + n - 1) % n);
                vec![]
            }
            Action::PickLine(i) => {
                self.select_line(i);
                vec![]
            }
            Action::NextCandidate => {
                self.move_candidate(1);
                vec![]
            }
            Action::PrevCandidate => {
                self.move_candidate(-1);
                vec![]
            }
            Action::PageDown => {
                self.move_candidate(5);
                vec![]
            }
            Action::PageUp => {
                self.move_candidate(-5);
                vec![]
            }
            Action::SwitchMode if !self.may_switch() => {
                let role = self.role.clone().unwrap_or_default();
                let said = format!("m: this console's token (role {role}) may not switch modes");
                self.event(Some(self.selected), said.clone(), true);
                self.flash = Some((said, Instant::now()));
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
                let i = self
                    .themes
                    .iter()
                    .position(|t| t.name == self.theme.name)
                    .unwrap_or(0);
                if let Some(t) = self.themes.get((i + 1) % self.themes.len().max(1)) {
                    self.set_theme(t.clone(), self.color_mode);
                }
                vec![]
            }
            Action::Forward
            | Action::Back
            | Action::NextBin
            | Action::PrevBin
            | Action::First
            | Action::Last => vec![Command::Replay(action)],
            Action::Events => {
                self.events_open = Some(0);
                self.events_search.clear();
                vec![]
            }
            Action::Mouse => {
                self.mouse_on = !self.mouse_on;
                let said = if self.mouse_on {
                    "mouse on: clicks pick tabs and rows (M: off)"
                } else {
                    "mouse off: the terminal selects text again (M: on)"
                };
                self.flash = Some((said.to_string(), Instant::now()));
                vec![Command::Mouse(self.mouse_on)]
            }
            Action::Redraw => vec![Command::Redraw],
            // A site console's line detail: back to the overview.
            Action::No if self.overview.is_some() => {
                self.screen = Screen::Site;
                vec![]
            }
            Action::Yes
            | Action::No
            | Action::Open
            | Action::Sort
            | Action::SortBack
            | Action::Filter
            | Action::CommandLine => vec![],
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

    /// `/` in the events list searches it: each key narrows it, Esc clears the search, and a
    /// second Esc closes the list.
    #[test]
    fn the_events_list_searches_as_typed() {
        let mut a = App::new(vec!["line 1".into(), "line 2".into()]);
        a.event(Some(0), "line 1: switching to MPC".into(), false);
        a.event(Some(1), "line 2: shift alarm raised".into(), true);
        a.event(Some(0), "line 1: shift alarm cleared".into(), false);
        a.key(key(KeyCode::Char('e')));
        assert_eq!(a.events_open, Some(0));
        a.key(key(KeyCode::Char('/')));
        assert!(a.events_typing);
        for c in "ALARM".chars() {
            a.key(key(KeyCode::Char(c)));
        }
        let shown: Vec<&str> = a.events_shown().iter().map(|e| e.what.as_str()).collect();
        assert_eq!(
            shown,
            ["line 2: shift alarm raised", "line 1: shift alarm cleared"]
        );
        // `q` while typing is a letter of the search, not quit.
        assert!(a.key(key(KeyCode::Char('q'))).is_empty());
        assert!(a.events_shown().is_empty());
        a.key(key(KeyCode::Backspace));
        a.key(key(KeyCode::Enter));
        assert!(!a.events_typing);
        assert_eq!(a.events_search, "ALARM");
        let text = super::super::ui::tests::screen(&a, 100, 30);
        assert!(text.contains("events holding \"ALARM\": 2 of 3"), "{text}");
        assert!(!text.contains("switching to MPC"), "{text}");
        a.key(key(KeyCode::Esc));
        assert!(a.events_search.is_empty());
        assert_eq!(a.events_open, Some(0));
        a.key(key(KeyCode::Esc));
        assert_eq!(a.events_open, None);
    }
}
