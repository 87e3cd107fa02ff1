//! The console's one key table: what each key does in each screen (live demo lines, lines
//! attached to a service, a replayed log). [`super::app::App::key`] handles keys from it, and the
//! help panel and the status-bar hints are written from it, so the three cannot disagree.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

/// What the console is showing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Screen {
    /// Simulated lines (the demo): the console paces them.
    #[default]
    Live,
    /// A service's lines (`console --connect`): they run at the controller's pace.
    Attached,
    /// A log (`packline replay`).
    Replay,
    /// The site overview (`console --connect A --connect B …`): one row per line.
    Site,
}

/// What a key asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    NextLine,
    PrevLine,
    /// Line k (0-based) from the digits 1–9.
    PickLine(usize),
    SwitchMode,
    Pause,
    Faster,
    Slower,
    Theme,
    Help,
    Quit,
    /// Replay: the next decision.
    Forward,
    /// Replay: the previous decision.
    Back,
    /// Replay: the first decision of the next bin.
    NextBin,
    /// Replay: the first decision of the previous bin (or of this one).
    PrevBin,
    First,
    Last,
    /// The next candidate trajectory (highlighted on the height map).
    NextCandidate,
    /// The previous candidate trajectory.
    PrevCandidate,
    /// Five candidates down / up.
    PageDown,
    PageUp,
    /// Redraw the whole screen (Ctrl-L).
    Redraw,
    /// Mouse capture on / off (off gives the terminal's text selection back).
    Mouse,
    /// The events list (mode switches, reconnects, fallbacks, late plans, alarms).
    Events,
    /// The overview: open the selected row's line.
    Open,
    /// The overview: sort by the next column / the other way.
    Sort,
    SortBack,
    /// The overview: filter rows by name (`/`).
    Filter,
    /// The overview: a `:` command (`:line NAME`, `:mode NAME prod|mpc`).
    CommandLine,
    /// Answer yes to the open question.
    Yes,
    /// Answer no, or close the help.
    No,
}

/// One row of the table.
pub struct Binding {
    /// The keys as the help panel shows them.
    pub keys: &'static str,
    /// What the status bar says (bindings without one are in the help only).
    pub hint: Option<&'static str>,
    pub what: &'static str,
    /// The key codes (a digit binding stands for 1–9), whatever modifiers are held.
    pub codes: &'static [KeyCode],
    /// Chords with Ctrl held (`'c'`: Ctrl-C), matched before `codes`.
    pub ctrl: &'static [char],
    pub action: Action,
    pub screens: &'static [Screen],
    /// Listed in the help panel; `false` for the second key of a pair (",", listed with ".").
    pub in_help: bool,
}

const ALL: &[Screen] = &[Screen::Live, Screen::Attached, Screen::Replay, Screen::Site];
const SITE: &[Screen] = &[Screen::Site];
const LIVE: &[Screen] = &[Screen::Live];
const LINES: &[Screen] = &[Screen::Live, Screen::Attached];
const REPLAY: &[Screen] = &[Screen::Replay];
const DIGITS: &[KeyCode] = &[
    KeyCode::Char('1'),
    KeyCode::Char('2'),
    KeyCode::Char('3'),
    KeyCode::Char('4'),
    KeyCode::Char('5'),
    KeyCode::Char('6'),
    KeyCode::Char('7'),
    KeyCode::Char('8'),
    KeyCode::Char('9'),
];

/// Every key of the console, in the order the status bar and the help list them.
pub const KEYS: &[Binding] = &[
    Binding {
        keys: "Enter",
        hint: Some("Enter open"),
        what: "open the selected line (Esc comes back)",
        codes: &[KeyCode::Enter],
        ctrl: &[],
        action: Action::Open,
        screens: SITE,
        in_help: true,
    },
    Binding {
        keys: "s S",
        hint: Some("s sort"),
        what: "sort by the next column / the other way",
        codes: &[KeyCode::Char('s')],
        ctrl: &[],
        action: Action::Sort,
        screens: SITE,
        in_help: true,
    },
    Binding {
        keys: "S",
        hint: None,
        what: "sort the other way",
        codes: &[KeyCode::Char('S')],
        ctrl: &[],
        action: Action::SortBack,
        screens: SITE,
        in_help: false,
    },
    Binding {
        keys: "/",
        hint: Some("/ filter"),
        what: "filter the lines by name (Enter keeps it, Esc clears it)",
        codes: &[KeyCode::Char('/')],
        ctrl: &[],
        action: Action::Filter,
        screens: SITE,
        in_help: true,
    },
    Binding {
        keys: ":",
        hint: Some(": command"),
        what: ":line NAME opens a line, :mode NAME prod|mpc switches it (Tab completes NAME)",
        codes: &[KeyCode::Char(':')],
        ctrl: &[],
        action: Action::CommandLine,
        screens: SITE,
        in_help: true,
    },
    Binding {
        keys: ". ,",
        hint: Some(". , decision"),
        what: "next / previous decision",
        codes: &[KeyCode::Char('.')],
        ctrl: &[],
        action: Action::Forward,
        screens: REPLAY,
        in_help: true,
    },
    Binding {
        keys: ",",
        hint: None,
        what: "previous decision",
        codes: &[KeyCode::Char(',')],
        ctrl: &[],
        action: Action::Back,
        screens: REPLAY,
        in_help: false,
    },
    Binding {
        keys: "> <",
        hint: Some("> < bin"),
        what: "next / previous bin",
        codes: &[KeyCode::Char('>')],
        ctrl: &[],
        action: Action::NextBin,
        screens: REPLAY,
        in_help: true,
    },
    Binding {
        keys: "<",
        hint: None,
        what: "previous bin",
        codes: &[KeyCode::Char('<')],
        ctrl: &[],
        action: Action::PrevBin,
        screens: REPLAY,
        in_help: false,
    },
    Binding {
        keys: "Home End",
        hint: Some("Home End"),
        what: "first / last decision",
        codes: &[KeyCode::Home],
        ctrl: &[],
        action: Action::First,
        screens: REPLAY,
        in_help: true,
    },
    Binding {
        keys: "End",
        hint: None,
        what: "last decision",
        codes: &[KeyCode::End],
        ctrl: &[],
        action: Action::Last,
        screens: REPLAY,
        in_help: false,
    },
    Binding {
        keys: "Tab → l",
        hint: Some("Tab/1-9 line"),
        what: "next line",
        codes: &[KeyCode::Tab, KeyCode::Right, KeyCode::Char('l')],
        ctrl: &[],
        action: Action::NextLine,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "S-Tab ← h",
        hint: None,
        what: "previous line",
        codes: &[KeyCode::BackTab, KeyCode::Left, KeyCode::Char('h')],
        ctrl: &[],
        action: Action::PrevLine,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "1-9",
        hint: None,
        what: "pick a line",
        codes: DIGITS,
        ctrl: &[],
        action: Action::PickLine(0),
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "j ↓",
        hint: None,
        what: "next candidate (highlighted on the height map); the next row of the site overview; scrolls the help and the events",
        codes: &[KeyCode::Char('j'), KeyCode::Down],
        ctrl: &[],
        action: Action::NextCandidate,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "k ↑",
        hint: None,
        what: "previous candidate, row, or scroll up",
        codes: &[KeyCode::Char('k'), KeyCode::Up],
        ctrl: &[],
        action: Action::PrevCandidate,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "PgDn PgUp",
        hint: None,
        what: "five candidates down / up",
        codes: &[KeyCode::PageDown],
        ctrl: &[],
        action: Action::PageDown,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "PgUp",
        hint: None,
        what: "five candidates up",
        codes: &[KeyCode::PageUp],
        ctrl: &[],
        action: Action::PageUp,
        screens: ALL,
        in_help: false,
    },
    Binding {
        keys: "m",
        hint: Some("m mode"),
        what: "switch the line between PROD and MPC (asks first)",
        codes: &[KeyCode::Char('m')],
        ctrl: &[],
        action: Action::SwitchMode,
        screens: LINES,
        in_help: true,
    },
    Binding {
        keys: "space",
        hint: Some("space play"),
        what: "play / stop (×1 plays on the log's own clock, pauses over 5 s cut to 5 s)",
        codes: &[KeyCode::Char(' ')],
        ctrl: &[],
        action: Action::Pause,
        screens: REPLAY,
        in_help: true,
    },
    Binding {
        keys: "+ -",
        hint: Some("+/- speed"),
        what: "play faster / slower",
        codes: &[KeyCode::Char('+'), KeyCode::Char('=')],
        ctrl: &[],
        action: Action::Faster,
        screens: REPLAY,
        in_help: true,
    },
    Binding {
        keys: "-",
        hint: None,
        what: "play slower",
        codes: &[KeyCode::Char('-')],
        ctrl: &[],
        action: Action::Slower,
        screens: REPLAY,
        in_help: false,
    },
    Binding {
        keys: "space",
        hint: Some("space pause"),
        what: "pause / resume",
        codes: &[KeyCode::Char(' ')],
        ctrl: &[],
        action: Action::Pause,
        screens: LIVE,
        in_help: true,
    },
    Binding {
        keys: "+ -",
        hint: Some("+/- speed"),
        what: "faster / slower",
        codes: &[KeyCode::Char('+'), KeyCode::Char('=')],
        ctrl: &[],
        action: Action::Faster,
        screens: LIVE,
        in_help: true,
    },
    Binding {
        keys: "-",
        hint: None,
        what: "slower",
        codes: &[KeyCode::Char('-')],
        ctrl: &[],
        action: Action::Slower,
        screens: LIVE,
        in_help: false,
    },
    Binding {
        keys: "t",
        hint: Some("t theme"),
        what: "next theme (dark, light, high-contrast, mono)",
        codes: &[KeyCode::Char('t')],
        ctrl: &[],
        action: Action::Theme,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "?",
        hint: Some("? help"),
        what: "this help",
        codes: &[KeyCode::Char('?')],
        ctrl: &[],
        action: Action::Help,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "y Enter",
        hint: None,
        what: "answer yes to a question",
        codes: &[KeyCode::Char('y'), KeyCode::Enter],
        ctrl: &[],
        action: Action::Yes,
        screens: &[Screen::Live, Screen::Attached, Screen::Site],
        in_help: true,
    },
    Binding {
        keys: "n Esc",
        hint: None,
        what: "answer no; close the help or the events",
        codes: &[KeyCode::Char('n'), KeyCode::Esc],
        ctrl: &[],
        action: Action::No,
        screens: LINES,
        in_help: true,
    },
    Binding {
        keys: "Esc",
        hint: None,
        what: "close the help or the events; clear the overview's filter",
        codes: &[KeyCode::Esc, KeyCode::Char('n')],
        ctrl: &[],
        action: Action::No,
        screens: &[Screen::Replay, Screen::Site],
        in_help: true,
    },
    Binding {
        keys: "e",
        hint: Some("e events"),
        what: "events: switches, reconnects, fallbacks, late plans, alarms (j/k scroll, / search)",
        codes: &[KeyCode::Char('e')],
        ctrl: &[],
        action: Action::Events,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "M",
        hint: None,
        what: "mouse on / off (off: the terminal selects text again)",
        codes: &[KeyCode::Char('M')],
        ctrl: &[],
        action: Action::Mouse,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "Ctrl-L",
        hint: None,
        what: "redraw the screen",
        codes: &[],
        ctrl: &['l'],
        action: Action::Redraw,
        screens: ALL,
        in_help: true,
    },
    Binding {
        keys: "q Ctrl-C",
        hint: Some("q quit"),
        what: "quit",
        codes: &[KeyCode::Char('q')],
        ctrl: &['c'],
        action: Action::Quit,
        screens: ALL,
        in_help: true,
    },
];

/// The action of key `k` on `screen`, if it has one there.
pub fn action(screen: Screen, k: &KeyEvent) -> Option<Action> {
    let on_screen = KEYS.iter().filter(|b| b.screens.contains(&screen));
    let chord = match k.code {
        KeyCode::Char(c) if k.modifiers.contains(KeyModifiers::CONTROL) => on_screen
            .clone()
            .find(|b| b.ctrl.contains(&c.to_ascii_lowercase())),
        _ => None,
    };
    let b = chord.or_else(|| on_screen.clone().find(|b| b.codes.contains(&k.code)))?;
    Some(match (b.action, k.code) {
        (Action::PickLine(_), KeyCode::Char(c)) => Action::PickLine(c as usize - '1' as usize),
        (a, _) => a,
    })
}

/// The bindings of `screen`, for the help panel: (keys, what they do). A pair of rows (". ,"
/// then ",") is shown once, by its first row ([`Binding::in_help`]).
pub fn help(screen: Screen) -> Vec<(&'static str, &'static str)> {
    KEYS.iter()
        .filter(|b| b.in_help && b.screens.contains(&screen))
        .map(|b| (b.keys, b.what))
        .collect()
}

/// The status bar's key hints on `screen`.
pub fn hints(screen: Screen) -> String {
    hints_but(screen, &[])
}

/// The hints on `screen` but those of `denied` (keys the console's role may not use).
pub fn hints_but(screen: Screen, denied: &[Action]) -> String {
    KEYS.iter()
        .filter(|b| b.screens.contains(&screen) && !denied.contains(&b.action))
        .filter_map(|b| b.hint)
        .collect::<Vec<_>>()
        .join(" · ")
}

/// The hints every footer keeps, however narrow: `? help · q quit`.
pub const ESSENTIAL: [&str; 2] = ["? help", "q quit"];

/// The footer's hints on `screen` but those of `denied`, with `extra` hints first (e.g. `Esc
/// overview`, kept as essential), in the longest form that fits `room` columns: every hint in
/// words; else the keys alone (`Tab/1-9 m space +/- t e`) before `? help · q quit` in words;
/// else fewer keys, the last of the table's order first to go. `? help · q quit` (and `extra`)
/// always stay, even where they do not fit.
pub fn hints_fitting(screen: Screen, denied: &[Action], extra: &[&str], room: usize) -> String {
    let all: Vec<&str> = KEYS
        .iter()
        .filter(|b| b.screens.contains(&screen) && !denied.contains(&b.action))
        .filter_map(|b| b.hint)
        .collect();
    let (essential, rest): (Vec<&str>, Vec<&str>) = all.iter().partition(|h| ESSENTIAL.contains(h));
    let tail: Vec<&str> = extra.iter().copied().chain(essential).collect();
    fit_hints(rest, &tail, room)
}

/// `rest` then `tail` in the longest form that fits `room`, as [`hints_fitting`] words it:
/// `tail` always stays in words; `rest` goes to its keys alone, then loses its last hints.
pub fn fit_hints(mut rest: Vec<&str>, tail: &[&str], room: usize) -> String {
    let join = |rest: &[&str], words: bool| -> String {
        let head = if words {
            rest.join(" · ")
        } else {
            rest.iter()
                .map(|h| h.rsplit_once(' ').map_or(*h, |(k, _)| k))
                .collect::<Vec<_>>()
                .join(" ")
        };
        std::iter::once(head)
            .filter(|h| !h.is_empty())
            .chain(std::iter::once(tail.join(" · ")))
            .collect::<Vec<_>>()
            .join(" · ")
    };
    let fits = |t: &String| t.chars().count() <= room;
    let words = join(&rest, true);
    if fits(&words) {
        return words;
    }
    loop {
        let short = join(&rest, false);
        if fits(&short) || rest.is_empty() {
            return short;
        }
        rest.pop();
    }
}

/// The same hints by their keys alone (`Tab/1-9 m space +/- t ? q`), for a narrow status bar:
/// every key of the screen stays, only the words go.
pub fn short_hints(screen: Screen) -> String {
    KEYS.iter()
        .filter(|b| b.screens.contains(&screen))
        .filter_map(|b| b.hint)
        .map(|h| h.rsplit_once(' ').map_or(h, |(k, _)| k))
        .collect::<Vec<_>>()
        .join(" ")
}

/// What the screen's marks and words mean, for the help panel.
pub const GLOSSARY: &[(&str, &str)] = &[
    (
        "α",
        "familiarity: how usual the parcels from here are for this line (1 = as usual; under 0.3 in the warn colour)",
    ),
    (
        "SHIFT",
        "shift alarm: the mean α of the last 20 decisions is under 0.3 (cleared at 0.4; each state holds at least 60 decisions)",
    ),
    (
        "P@(x,y)oK",
        "parcel P (its place in the stream) at x, y cm from the cage's corner at the map's top left (x →, y ↓), orientation K",
    ),
    (
        "▶ / reversed",
        "the move the planner chose / the candidate you selected",
    ),
    (
        "▪ or #, ◆",
        "the placed move's outline; the candidates' first moves",
    ),
    (
        "STALE",
        "not live: the service is unreachable, or the line has sent nothing for 5 s",
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn key(c: KeyCode) -> KeyEvent {
        KeyEvent::new(c, KeyModifiers::NONE)
    }

    #[test]
    fn every_screen_gets_its_own_keys() {
        assert_eq!(
            hints(Screen::Live),
            "Tab/1-9 line · m mode · space pause · +/- speed · t theme · ? help · e events · q quit"
        );
        assert_eq!(short_hints(Screen::Live), "Tab/1-9 m space +/- t ? e q");
        assert_eq!(
            hints(Screen::Attached),
            "Tab/1-9 line · m mode · t theme · ? help · e events · q quit"
        );
        assert_eq!(
            hints(Screen::Replay),
            ". , decision · > < bin · Home End · Tab/1-9 line · space play · +/- speed · t theme · ? help · e events · q quit"
        );
        assert_eq!(action(Screen::Replay, &key(KeyCode::Char('m'))), None);
        assert_eq!(action(Screen::Attached, &key(KeyCode::Char(' '))), None);
        assert_eq!(action(Screen::Live, &key(KeyCode::Char('.'))), None);
        assert_eq!(
            action(Screen::Replay, &key(KeyCode::Char('<'))),
            Some(Action::PrevBin)
        );
        assert_eq!(
            action(Screen::Live, &key(KeyCode::Char('3'))),
            Some(Action::PickLine(2))
        );
        let ctrl_c = KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL);
        assert_eq!(action(Screen::Replay, &ctrl_c), Some(Action::Quit));
        // Ctrl-L redraws (it is not `l`, the next line).
        let ctrl_l = KeyEvent::new(KeyCode::Char('l'), KeyModifiers::CONTROL);
        assert_eq!(action(Screen::Live, &ctrl_l), Some(Action::Redraw));
        // Replay asks nothing: its help has no "answer no".
        assert!(
            help(Screen::Replay)
                .iter()
                .all(|(_, w)| !w.contains("answer"))
        );
    }

    #[test]
    fn every_footer_keeps_help_and_quit_dropping_the_lower_hints_first() {
        for screen in [Screen::Live, Screen::Attached, Screen::Replay, Screen::Site] {
            for room in [0, 10, 20, 30, 40, 60, 80, 120, 200] {
                let h = hints_fitting(screen, &[], &[], room);
                assert!(h.ends_with("? help · q quit"), "{screen:?} {room}: {h}");
                assert!(h.chars().count() <= room.max(15), "{screen:?} {room}: {h}");
            }
        }
        assert_eq!(
            hints_fitting(Screen::Live, &[], &[], 200),
            "Tab/1-9 line · m mode · space pause · +/- speed · t theme · e events · ? help · q quit"
        );
        assert_eq!(
            hints_fitting(Screen::Live, &[], &[], 60),
            "Tab/1-9 m space +/- t e · ? help · q quit"
        );
        assert_eq!(
            hints_fitting(Screen::Live, &[], &[], 30),
            "Tab/1-9 m · ? help · q quit"
        );
        // A viewer's footer offers no `m`; the site's line view keeps its way back.
        let viewer = hints_fitting(
            Screen::Attached,
            &[Action::SwitchMode],
            &["Esc overview"],
            80,
        );
        assert!(
            !viewer.contains("m mode") && viewer.ends_with("Esc overview · ? help · q quit"),
            "{viewer}"
        );
        assert_eq!(
            hints_fitting(Screen::Attached, &[], &["Esc overview"], 0),
            "Esc overview · ? help · q quit"
        );
    }

    #[test]
    fn a_ctrl_chord_comes_from_the_table_the_help_names_it_in() {
        for b in KEYS {
            for c in b.ctrl {
                let shown = format!("Ctrl-{}", c.to_ascii_uppercase());
                assert!(
                    b.keys.contains(&shown),
                    "{}: {shown} not in the help",
                    b.keys
                );
                for &screen in b.screens {
                    let k = KeyEvent::new(KeyCode::Char(*c), KeyModifiers::CONTROL);
                    assert_eq!(action(screen, &k), Some(b.action), "{shown} on {screen:?}");
                }
            }
            if b.keys.contains("Ctrl-") {
                assert!(!b.ctrl.is_empty(), "{}: a chord the table lacks", b.keys);
            }
        }
        // Ctrl held with an unbound letter is that letter's key, as before chords were listed.
        let ctrl_q = KeyEvent::new(KeyCode::Char('q'), KeyModifiers::CONTROL);
        assert_eq!(action(Screen::Live, &ctrl_q), Some(Action::Quit));
        let ctrl_m = KeyEvent::new(KeyCode::Char('m'), KeyModifiers::CONTROL);
        assert_eq!(action(Screen::Live, &ctrl_m), Some(Action::SwitchMode));
    }

    #[test]
    fn help_lists_each_screens_keys_once() {
        let replay: Vec<&str> = help(Screen::Replay).iter().map(|r| r.0).collect();
        assert!(
            replay.contains(&". ,") && !replay.contains(&","),
            "{replay:?}"
        );
        assert!(
            replay.contains(&"Home End") && !replay.contains(&"m"),
            "{replay:?}"
        );
        let live: Vec<&str> = help(Screen::Live).iter().map(|r| r.0).collect();
        assert!(live.contains(&"+ -") && !live.contains(&"-"), "{live:?}");
        assert!(live.contains(&"m") && !live.contains(&". ,"), "{live:?}");
    }
}
