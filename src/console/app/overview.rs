//! The site overview: every line of every service a console watches, one row each (the
//! console's first screen with more than one `--connect`).
//!
//! A row is the headless `site status` row ([`crate::serve::site::LineRow`], the same columns
//! from the same bounded views) with the data's age and the A/B of the line's service: MPC
//! against PROD over the service's lines, by the line A/B's rules ([`crate::line::ab`]:
//! blocks of bins, the interval, `mixed` bins left out) where its lines pack the same parcels,
//! else the difference of the modes' mean utilization, marked unpaired. Rows sort by any column
//! (`s` the next, `S` the other way), `/` filters them by line name, and `:` takes commands in
//! k9s style: `:line NAME` opens a line, `:mode NAME prod|mpc` switches it, Tab completes a line
//! name. Enter opens the selected row's line; Esc there comes back.

use crossterm::event::{KeyCode, KeyEvent};

use super::{App, Command, Link};
use crate::console::keys::Action;
use crate::line::{Mode, ab};
use crate::serve::site::LineRow;

/// The overview's columns, in order (what `s` cycles through).
pub const COLUMNS: [&str; 9] = [
    "line", "mode", "bins", "util", "Δ pp", "alpha", "shift", "plans", "link",
];

/// What the operator is typing at the bottom of the overview.
#[derive(Clone, Debug, PartialEq)]
pub enum Prompt {
    Filter(String),
    Command(String),
}

/// The overview's state: sort, filter, the prompt, the selected row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overview {
    /// The column rows sort by ([`COLUMNS`]), and whether from the largest.
    pub sort: usize,
    pub reverse: bool,
    /// Only lines whose name holds this (case-insensitive).
    pub filter: String,
    pub prompt: Option<Prompt>,
    /// The selected row among those shown.
    pub row: usize,
    /// What the last command said, and when: shown for [`SAID_FOR`], then the keys again.
    pub said: Option<(String, std::time::Instant)>,
}

/// One row: the line (index into the app's lines), the shared row, and the overview's own
/// columns.
#[derive(Clone, Debug, PartialEq)]
pub struct SiteRow {
    pub line: usize,
    pub name: String,
    pub row: LineRow,
    /// MPC − PROD utilization on the line's service, and whether paired.
    pub delta: Option<(f64, bool)>,
    /// Seconds since the line's last view.
    pub age: Option<f64>,
    pub stale: bool,
}

/// The A/B of service `c`'s lines: (MPC − PROD, paired).
fn service_delta(app: &App, c: usize) -> Option<(f64, bool)> {
    let hist = service_lines(app, c);
    if app.paired {
        return ab::paired(&hist).and_then(|p| p.interval.map(|_| (p.delta, true)));
    }
    let prod = ab::mode_summary(&hist, Mode::Prod);
    let mpc = ab::mode_summary(&hist, Mode::Mpc);
    (prod.bins > 0 && mpc.bins > 0).then_some((mpc.utilization - prod.utilization, false))
}

/// The site's A/B, in words, longest first: with lines on the same parcels (`paired`), each
/// service's own paired verdict (the line A/B's, anytime-valid at 95% for each service) and
/// how many services are ahead, behind and not yet; else MPC − PROD stratified by service (each
/// service's difference of its modes' pure bins, weighted by those bins), with no verdict.
/// By the line A/B's rules, `mixed` bins count for neither mode.
pub fn site_ab_wordings(app: &App) -> Vec<String> {
    if app.paired {
        return site_paired(app);
    }
    site_ab(app)
}

fn service_lines(app: &App, c: usize) -> Vec<&[crate::line::ClosedBin]> {
    (0..app.names.len())
        .filter(|&i| app.controller_of.get(i) == Some(&c))
        .map(|i| app.history[i].as_slice())
        .collect()
}

fn site_paired(app: &App) -> Vec<String> {
    let pp = |x: f64| format!("{:+.1}", x * 100.0);
    let (mut ahead, mut behind, mut open, mut few, mut detail) = (0, 0, 0, 0, Vec::new());
    for c in 0..app.links.len() {
        let Some(p) = ab::paired(&service_lines(app, c)) else {
            few += 1;
            continue;
        };
        let name = app.controllers.get(c).cloned().unwrap_or_default();
        let (lo, hi) = p.interval.unwrap_or((0.0, 0.0));
        let figures = format!("{} pp [{}, {}]", pp(p.delta), pp(lo), pp(hi));
        detail.push(match p.verdict {
            ab::Verdict::Ahead { since } => {
                ahead += 1;
                format!("{name} MPC ahead {figures} since bin {since}")
            }
            ab::Verdict::Behind { since } => {
                behind += 1;
                format!("{name} MPC behind {figures} since bin {since}")
            }
            ab::Verdict::NotYet => {
                open += 1;
                format!("{name} not yet {figures}, {} bins", p.bins)
            }
            ab::Verdict::TooFew { bins } => {
                few += 1;
                format!(
                    "{name} too few bins ({bins} of {})",
                    ab::MIN_BLOCKS * ab::BLOCK_BINS
                )
            }
        });
    }
    let head = format!(
        "site A/B, same parcels, anytime 95% a service: MPC ahead on {ahead}, behind on {behind}, not yet on {open}, too few bins on {few}"
    );
    vec![
        format!("{head} · {}", detail.join(" · ")),
        head,
        format!("A/B: ahead {ahead} · behind {behind} · not yet {open} · few {few}"),
    ]
}

/// The site's A/B of lines that pack their own parcels, longest wording first: MPC − PROD
/// stratified by service, no verdict (see [`site_ab_wordings`]).
pub fn site_ab(app: &App) -> Vec<String> {
    let (mut sum, mut weight, mut services, mut mixed, mut cut) = (0.0, 0.0, 0, 0, 0);
    for c in 0..app.links.len() {
        let hist = service_lines(app, c);
        let (m, c) = ab::left_out(&hist);
        (mixed, cut) = (mixed + m, cut + c);
        let (prod, mpc) = (
            ab::mode_summary(&hist, Mode::Prod),
            ab::mode_summary(&hist, Mode::Mpc),
        );
        if prod.bins > 0 && mpc.bins > 0 {
            let w = (prod.bins + mpc.bins) as f64;
            sum += w * (mpc.utilization - prod.utilization);
            weight += w;
            services += 1;
        }
    }
    let mixed = if mixed + cut > 0 {
        format!(" · {} bins left out", ab::left_out_words((mixed, cut)))
    } else {
        String::new()
    };
    if services == 0 {
        return vec![
            format!("site A/B: no service has closed bins in both modes yet{mixed}"),
            "site A/B: no service has both modes yet".to_string(),
        ];
    }
    let d = 100.0 * sum / weight;
    let s = if services == 1 { "" } else { "s" };
    vec![
        format!(
            "site A/B: MPC − PROD {d:+.1} pp, stratified over {services} service{s} with both modes · Δ pp*: unpaired, each line packs its own parcels: not comparable, no verdict{mixed}"
        ),
        format!(
            "site A/B: MPC − PROD {d:+.1} pp over {services} service{s} · *: unpaired, no verdict"
        ),
        format!("A/B {d:+.1} pp, * unpaired"),
    ]
}

/// How long a command's answer stays in the footer before the keys come back.
pub const SAID_FOR: std::time::Duration = std::time::Duration::from_secs(10);

fn said(text: String) -> (String, std::time::Instant) {
    (text, std::time::Instant::now())
}

/// The last command's answer while it is fresh, with `? help · q quit` after it.
pub fn shown_said(o: &Overview) -> Option<String> {
    let (text, at) = o.said.as_ref()?;
    (at.elapsed() < SAID_FOR)
        .then(|| format!("{text} · {}", crate::console::keys::ESSENTIAL.join(" · ")))
}

/// Every line's row, filtered and sorted as `o` says.
pub fn rows(app: &App, o: &Overview) -> Vec<SiteRow> {
    let deltas: Vec<Option<(f64, bool)>> = (0..app.links.len())
        .map(|c| service_delta(app, c))
        .collect();
    let needle = o.filter.to_lowercase();
    let mut out: Vec<SiteRow> = (0..app.names.len())
        .filter(|&i| !app.retired.get(i).copied().unwrap_or(false))
        .filter(|&i| app.names[i].to_lowercase().contains(&needle))
        .map(|i| {
            let c = app.controller_of.get(i).copied().unwrap_or(0);
            let controller = app.controllers.get(c).cloned().unwrap_or_default();
            let view = app.views.get(i).and_then(|v| v.as_ref());
            // The last view says what the line was doing, even with its service down.
            let mut row = match view {
                Some(v) => LineRow::of(&controller, v),
                None => LineRow::down(&controller, ""),
            };
            row.state = match (app.link_of(i), view) {
                (Link::Down { why, .. }, _) => format!("down: {why}"),
                (Link::Up, None) => "no view yet".into(),
                (Link::Up, Some(_)) => row.state,
            };
            row.line = app.names[i].clone();
            let is_mpc = row.mode == Some(Mode::Mpc);
            SiteRow {
                line: i,
                name: app.names[i].clone(),
                delta: deltas.get(c).copied().flatten().filter(|_| is_mpc),
                age: app.age(i),
                stale: app.stale(i).is_some(),
                row,
            }
        })
        .collect();
    let key = |r: &SiteRow| -> (String, f64) {
        let num = |x: Option<f64>| x.unwrap_or(f64::NEG_INFINITY);
        match o.sort {
            0 => (r.name.clone(), 0.0),
            1 => (r.row.mode.map_or("", |m| m.label()).to_string(), 0.0),
            2 => (String::new(), num(r.row.bins.map(f64::from))),
            3 => (String::new(), num(r.row.utilization)),
            4 => (String::new(), num(r.delta.map(|d| d.0))),
            5 => (String::new(), num(r.row.familiarity)),
            6 => (String::new(), num(r.row.shift_alarm.map(|s| s as f64))),
            7 => (String::new(), num(r.row.late.map(|l| l as u8 as f64))),
            _ => (r.row.state.clone(), num(r.age)),
        }
    };
    out.sort_by(|a, b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(a.name.cmp(&b.name))
    });
    if o.reverse {
        out.reverse();
    }
    out
}

/// The line names that start with `prefix`, for Tab; their longest common start.
pub fn complete(names: &[String], prefix: &str) -> Option<String> {
    let hits: Vec<&String> = names.iter().filter(|n| n.starts_with(prefix)).collect();
    let first = hits.first()?;
    let mut common = first.to_string();
    for h in &hits[1..] {
        while !h.starts_with(&common) {
            common.pop();
        }
    }
    Some(common)
}

/// What a `:` command asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum SiteCommand {
    /// Open line k's detail.
    Open(usize),
    /// Switch line k to the mode.
    Mode(usize, Mode),
    /// Quit the console (`:q`, as in vi).
    Quit,
}

/// Parses `:line NAME` and `:mode NAME prod|mpc` against the console's line names.
pub fn parse(names: &[String], text: &str) -> Result<SiteCommand, String> {
    let words: Vec<&str> = text.split_whitespace().collect();
    let line = |w: Option<&&str>| -> Result<usize, String> {
        let w = w.ok_or("which line? e.g. dock-3/2")?;
        names
            .iter()
            .position(|n| n == w)
            .ok_or_else(|| format!("no line `{w}` (Tab completes a name)"))
    };
    match words.first().copied() {
        Some("q" | "quit") if words.len() == 1 => Ok(SiteCommand::Quit),
        Some("line" | "l") if words.len() == 2 => Ok(SiteCommand::Open(line(words.get(1))?)),
        Some("mode" | "m") if words.len() == 3 => {
            let mode = match words[2].to_lowercase().as_str() {
                "prod" | "policy" => Mode::Prod,
                "mpc" => Mode::Mpc,
                m => return Err(format!("mode `{m}`: prod or mpc")),
            };
            Ok(SiteCommand::Mode(line(words.get(1))?, mode))
        }
        Some("line" | "l") => Err("usage: line NAME".into()),
        Some("mode" | "m") => Err("usage: mode NAME prod|mpc".into()),
        Some(w) => Err(format!(
            "unknown command `{w}`: line NAME, mode NAME prod|mpc, q"
        )),
        None => Err("line NAME, mode NAME prod|mpc, q".into()),
    }
}

impl App {
    /// A key on the overview: the prompt takes it first, then the overview's own keys, then
    /// the console's (theme, help, events, quit).
    pub fn overview_key(&mut self, k: KeyEvent) -> Option<Vec<Command>> {
        let mut o = self.overview.take()?;
        let out = self.overview_key_in(&mut o, k);
        self.overview = Some(o);
        out
    }

    fn overview_key_in(&mut self, o: &mut Overview, k: KeyEvent) -> Option<Vec<Command>> {
        if let Some(p) = o.prompt.take() {
            let (text, filter) = match &p {
                Prompt::Filter(t) => (t.clone(), true),
                Prompt::Command(t) => (t.clone(), false),
            };
            let again = |t: String| {
                Some(if filter {
                    Prompt::Filter(t)
                } else {
                    Prompt::Command(t)
                })
            };
            match k.code {
                KeyCode::Esc => {
                    if filter {
                        o.filter.clear();
                    }
                }
                KeyCode::Enter if filter => o.filter = text,
                KeyCode::Enter => return Some(self.run_command(o, &text)),
                KeyCode::Backspace => {
                    let mut t = text;
                    t.pop();
                    if filter {
                        o.filter = t.clone();
                    }
                    o.prompt = again(t);
                }
                KeyCode::Tab if !filter => {
                    let (head, last) = match text.rsplit_once(' ') {
                        Some((h, l)) => (format!("{h} "), l.to_string()),
                        None => (String::new(), text.clone()),
                    };
                    // What the word at this place may be: a command, a line's name, a mode.
                    let place = head.split_whitespace().count();
                    let choices: Vec<String> = match place {
                        0 => ["line", "mode", "quit"].map(String::from).to_vec(),
                        2 if head.trim_start().starts_with('m') => {
                            ["prod", "mpc"].map(String::from).to_vec()
                        }
                        _ => self.names.clone(),
                    };
                    let done = complete(&choices, &last).unwrap_or(last);
                    o.prompt = again(format!("{head}{done}"));
                }
                KeyCode::Char(c) => {
                    let t = format!("{text}{c}");
                    if filter {
                        o.filter = t.clone();
                        o.row = 0;
                    }
                    o.prompt = again(t);
                }
                _ => o.prompt = Some(p),
            }
            return Some(vec![]);
        }
        if self.help || self.events_open.is_some() || self.confirm.is_some() {
            return None;
        }
        let shown = rows(self, o).len();
        match crate::console::keys::action(crate::console::keys::Screen::Site, &k)? {
            Action::Filter => o.prompt = Some(Prompt::Filter(o.filter.clone())),
            Action::CommandLine => o.prompt = Some(Prompt::Command(String::new())),
            Action::Sort => o.sort = (o.sort + 1) % COLUMNS.len(),
            Action::SortBack => o.reverse = !o.reverse,
            Action::NextCandidate => o.row = (o.row + 1).min(shown.saturating_sub(1)),
            Action::PrevCandidate => o.row = o.row.saturating_sub(1),
            Action::PageDown => o.row = (o.row + 10).min(shown.saturating_sub(1)),
            Action::PageUp => o.row = o.row.saturating_sub(10),
            Action::No if !o.filter.is_empty() => o.filter.clear(),
            Action::Open => {
                if let Some(r) = rows(self, o).get(o.row) {
                    self.open_line(r.line);
                }
            }
            _ => return None,
        }
        Some(vec![])
    }

    /// Opens line `i`'s detail (today's screen); Esc there comes back.
    fn open_line(&mut self, i: usize) {
        self.selected = i;
        self.candidate = None;
        self.screen = crate::console::keys::Screen::Attached;
    }

    fn run_command(&mut self, o: &mut Overview, text: &str) -> Vec<Command> {
        match parse(&self.names, text) {
            Ok(SiteCommand::Quit) => vec![Command::Quit],
            Ok(SiteCommand::Open(i)) => {
                o.said = None;
                self.open_line(i);
                vec![]
            }
            Ok(SiteCommand::Mode(_, _)) if !self.may_switch() => {
                let role = self.role.clone().unwrap_or_default();
                o.said = Some(said(format!(
                    ":mode: this console's token (role {role}) may not switch modes"
                )));
                vec![]
            }
            Ok(SiteCommand::Mode(i, m)) => {
                // The same question `m` asks: the switch waits for `y`.
                o.said = Some(said(format!("{}: switch to {m}? y/n", self.names[i])));
                self.confirm = Some(super::Confirm::Mode { line: i, to: m });
                vec![]
            }
            Err(e) => {
                o.said = Some(said(e));
                vec![]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::console::message::WorkerCommand;
    use crossterm::event::KeyModifiers;

    fn names() -> Vec<String> {
        ["dock-1/1", "dock-1/2", "dock-2/1", "dock-2/3"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    #[test]
    fn commands_name_lines_and_modes() {
        let n = names();
        assert_eq!(parse(&n, "line dock-2/3"), Ok(SiteCommand::Open(3)));
        assert_eq!(
            parse(&n, "mode dock-2/3 mpc"),
            Ok(SiteCommand::Mode(3, Mode::Mpc))
        );
        assert_eq!(
            parse(&n, "m dock-1/1 PROD"),
            Ok(SiteCommand::Mode(0, Mode::Prod))
        );
        assert!(
            parse(&n, "mode dock-9/1 mpc")
                .unwrap_err()
                .contains("no line `dock-9/1`")
        );
        assert!(
            parse(&n, "mode dock-2/3 fast")
                .unwrap_err()
                .contains("prod or mpc")
        );
        assert!(parse(&n, "reboot").unwrap_err().contains("unknown command"));
        assert_eq!(complete(&n, "dock-2/"), Some("dock-2/".into()));
        assert_eq!(complete(&n, "dock-2/3"), Some("dock-2/3".into()));
        assert_eq!(complete(&n, "dock-1"), Some("dock-1/".into()));
        assert_eq!(complete(&n, "x"), None);
    }

    fn key(c: KeyCode) -> KeyEvent {
        KeyEvent::new(c, KeyModifiers::NONE)
    }

    fn site() -> App {
        let mut a = App::new(names());
        a.set_controllers(
            vec!["dock-1".into(), "dock-2".into()],
            vec![0, 0, 1, 1],
            vec![0, 2],
        );
        a
    }

    #[test]
    fn typing_a_mode_command_with_tab_switches_that_line() {
        let mut a = site();
        assert_eq!(a.screen, crate::console::keys::Screen::Site);
        let mut sent = Vec::new();
        for k in [
            ":", "m", "o", "d", "e", " ", "d", "o", "c", "k", "-", "2", "/", "3",
        ] {
            let c = k.chars().next().unwrap();
            sent.extend(a.key(key(KeyCode::Char(c))));
        }
        sent.extend(a.key(key(KeyCode::Char(' '))));
        for c in "mpc".chars() {
            sent.extend(a.key(key(KeyCode::Char(c))));
        }
        assert!(sent.is_empty());
        // `:mode` asks as `m` does; `y` switches.
        assert!(a.key(key(KeyCode::Enter)).is_empty());
        let said = &a.overview.as_ref().unwrap().said.as_ref().unwrap().0;
        assert!(said.starts_with("dock-2/3: switch to MPC? y/n"), "{said}");
        assert_eq!(
            a.key(key(KeyCode::Char('y'))),
            vec![Command::ToLine(3, WorkerCommand::SetMode(Mode::Mpc))]
        );
        // Tab completes the line's name.
        for c in ":line dock-1/".chars() {
            a.key(key(KeyCode::Char(c)));
        }
        a.key(key(KeyCode::Char('2')));
        a.key(key(KeyCode::Tab));
        a.key(key(KeyCode::Enter));
        assert_eq!(
            (a.selected, a.screen),
            (1, crate::console::keys::Screen::Attached)
        );
        // Esc goes back to the overview.
        a.key(key(KeyCode::Esc));
        assert_eq!(a.screen, crate::console::keys::Screen::Site);
        // A viewer's :mode is refused, and nothing is sent.
        a.role = Some("viewer".into());
        for c in ":mode dock-1/1 mpc".chars() {
            a.key(key(KeyCode::Char(c)));
        }
        assert!(a.key(key(KeyCode::Enter)).is_empty());
        assert!(
            a.overview
                .as_ref()
                .unwrap()
                .said
                .as_ref()
                .unwrap()
                .0
                .contains("role viewer")
        );
    }

    #[test]
    fn the_filter_and_the_sort_choose_and_order_the_rows() {
        let mut a = site();
        for c in "//2".chars() {
            a.key(key(KeyCode::Char(c)));
        }
        a.key(key(KeyCode::Enter));
        let o = a.overview.clone().unwrap();
        let shown: Vec<String> = rows(&a, &o).into_iter().map(|r| r.name).collect();
        assert_eq!(shown, ["dock-1/2"]);
        a.key(key(KeyCode::Esc));
        a.key(key(KeyCode::Char('S')));
        let o = a.overview.clone().unwrap();
        let shown: Vec<String> = rows(&a, &o).into_iter().map(|r| r.name).collect();
        assert_eq!(shown, ["dock-2/3", "dock-2/1", "dock-1/2", "dock-1/1"]);
        // A service that goes down: its lines say so.
        let long = "connection to 127.0.0.1:17940 lost; reconnecting (refused: is it running?)";
        a.apply(super::super::Update::Lost(1, long.into()));
        let rows = rows(&a, &o);
        assert!(
            rows.iter()
                .filter(|r| r.name.starts_with("dock-2"))
                .all(|r| r.row.state.starts_with("down"))
        );
        assert!(
            rows.iter()
                .filter(|r| r.name.starts_with("dock-1"))
                .all(|r| !r.row.state.starts_with("down"))
        );
        // The selected row (dock-2/3 first) shows why it is down in full, under the table,
        // at 80 columns as well, where its cell cuts it.
        let backend = ratatui::backend::TestBackend::new(80, 24);
        let mut t = ratatui::Terminal::new(backend).unwrap();
        t.draw(|f| crate::console::ui::site::draw(f, &a, f.area()))
            .unwrap();
        let text: String = t
            .backend()
            .buffer()
            .content
            .chunks(80)
            .map(|r| r.iter().map(|c| c.symbol()).collect::<String>())
            .collect();
        // Wrapped at a word: the rows, read one after the other, hold all of it.
        assert!(
            text.contains("dock-2/3: down: connection to 127.0.0.1:17940 lost; reconnecting")
                && text.contains("running?)"),
            "{text}"
        );
    }

    /// The overview drawn at 120×40, as text.
    fn render(a: &App) -> String {
        let backend = ratatui::backend::TestBackend::new(120, 40);
        let mut t = ratatui::Terminal::new(backend).unwrap();
        t.draw(|f| crate::console::ui::site::draw(f, a, f.area()))
            .unwrap();
        t.backend()
            .buffer()
            .content()
            .iter()
            .map(|c| c.symbol())
            .collect()
    }

    #[test]
    fn a_viewer_is_not_offered_mode_switches() {
        let mut a = site();
        assert!(render(&a).contains(":mode NAME prod|mpc"));
        a.role = Some("viewer".into());
        let text = render(&a);
        assert!(
            !text.contains(":mode") && text.contains("role viewer"),
            "{text}"
        );
    }

    #[test]
    fn the_selected_row_stays_in_sight_among_160_lines() {
        let names: Vec<String> = (0..160)
            .map(|i| format!("dock-{:02}/{}", i / 8 + 1, i % 8 + 1))
            .collect();
        let mut a = App::new(names);
        a.set_controllers(
            (1..=20).map(|c| format!("dock-{c:02}")).collect(),
            (0..160).map(|i| i / 8).collect(),
            (0..20).map(|c| c * 8).collect(),
        );
        for _ in 0..150 {
            a.key(key(KeyCode::Down));
        }
        let text = render(&a);
        assert!(text.contains("dock-19/7"), "row 150 is shown");
        assert!(!text.contains("dock-01/1 "), "the first rows scrolled away");
        assert!(text.contains("20 services (20 up), 160 lines"));
    }

    #[test]
    fn the_site_ab_is_stratified_by_service_and_leaves_mixed_bins_out() {
        use crate::line::ClosedBin;
        let bin = |mode, utilization, mixed| ClosedBin {
            bin: 0,
            mode,
            mixed,
            full: true,
            first: 0,
            utilization,
            items: 10,
            ms_median: 1.0,
        };
        let mut a = site();
        assert!(site_ab(&a)[0].contains("no service has closed bins in both modes"));
        // dock-1: PROD 0.50 ×2, MPC 0.60 ×2 (+10 pp, weight 4); dock-2: PROD 0.70, MPC 0.65
        // and a mixed bin (−5 pp, weight 2). Stratified: (4·10 − 2·5) / 6 = +5.0 pp.
        a.history[0] = vec![bin(Mode::Prod, 0.5, false), bin(Mode::Prod, 0.5, false)];
        a.history[1] = vec![bin(Mode::Mpc, 0.6, false), bin(Mode::Mpc, 0.6, false)];
        a.history[2] = vec![bin(Mode::Prod, 0.7, false)];
        a.history[3] = vec![bin(Mode::Mpc, 0.65, false), bin(Mode::Mpc, 0.1, true)];
        let t = site_ab(&a)[0].clone();
        assert!(
            t.contains("MPC − PROD +5.0 pp, stratified over 2 services"),
            "{t}"
        );
        assert!(
            t.contains("1 mixed bins left out") && t.contains("no verdict"),
            "{t}"
        );
    }

    #[test]
    fn tab_completes_commands_and_modes_and_q_quits() {
        let mut a = site();
        let typed = |a: &mut App, t: &str| {
            for c in t.chars() {
                a.key(key(KeyCode::Char(c)));
            }
        };
        typed(&mut a, ":mo");
        a.key(key(KeyCode::Tab));
        typed(&mut a, " dock-1/1 m");
        a.key(key(KeyCode::Tab));
        assert_eq!(
            a.overview.as_ref().unwrap().prompt,
            Some(Prompt::Command("mode dock-1/1 mpc".into()))
        );
        a.key(key(KeyCode::Esc));
        typed(&mut a, ":q");
        assert_eq!(a.key(key(KeyCode::Enter)), vec![Command::Quit]);
    }

    #[test]
    fn the_paired_site_ab_gives_each_services_verdict() {
        use crate::line::ClosedBin;
        // Bins of `items` parcels back to back from parcel 0.
        let line = |mode, n: usize, items: usize, u: f64| -> Vec<ClosedBin> {
            (0..n)
                .map(|i| ClosedBin {
                    bin: i as u32,
                    mode,
                    mixed: false,
                    full: true,
                    first: (i * items) as u64,
                    utilization: u,
                    items,
                    ms_median: 1.0,
                })
                .collect()
        };
        let mut a = site();
        a.paired = true;
        // dock-1: MPC packs 15 a bin where PROD packs 10, on the same parcels: ahead. dock-2:
        // 6 bins only.
        a.history[0] = line(Mode::Prod, 45, 10, 0.6);
        a.history[1] = line(Mode::Mpc, 30, 15, 0.9);
        a.history[2] = line(Mode::Prod, 6, 10, 0.6);
        a.history[3] = line(Mode::Mpc, 4, 15, 0.9);
        let w = site_ab_wordings(&a);
        assert!(
            w[0].starts_with("site A/B, same parcels, anytime 95% a service: MPC ahead on 1, behind on 0, not yet on 0, too few bins on 1"),
            "{w:?}"
        );
        assert!(
            w[0].contains("dock-1 MPC ahead +30.0 pp [+30.0, +30.0] since bin 30"),
            "{w:?}"
        );
        assert!(w[0].contains("dock-2 too few bins (6 of 30)"), "{w:?}");
        assert!(w.last().unwrap().chars().count() <= 60, "{w:?}");
    }

    #[test]
    fn a_service_down_at_the_start_joins_with_its_lines_when_it_answers() {
        use super::super::Update;
        // dock-1 has two lines; dock-2 was down at the start: one row, dock-2/*.
        let mut a = App::new(vec![
            "dock-1/1".into(),
            "dock-1/2".into(),
            "dock-2/*".into(),
        ]);
        a.set_controllers(
            vec!["dock-1".into(), "dock-2".into()],
            vec![0, 0, 1],
            vec![0, 2],
        );
        a.apply(Update::Lost(1, "dock-2: down at the start".into()));
        let o = a.overview.clone().unwrap();
        let names = |a: &App| -> Vec<String> { rows(a, &o).into_iter().map(|r| r.name).collect() };
        assert_eq!(names(&a), ["dock-1/1", "dock-1/2", "dock-2/*"]);
        a.apply(Update::Joined {
            controller: 1,
            names: vec!["dock-2/1".into(), "dock-2/2".into()],
            commands: Vec::new(),
        });
        a.apply(Update::Back(1));
        assert_eq!(names(&a), ["dock-1/1", "dock-1/2", "dock-2/1", "dock-2/2"]);
        // Its views, with the service's own ids, land on its lines.
        let v: crate::line::LineView = serde_json::from_value(serde_json::json!({
            "id": 2, "name": "line 2", "mode": "MPC", "planner": "mpc",
            "bin": {"l": 10, "w": 10, "h": 10}, "bin_index": 0, "heights": [], "last": null,
            "queue": [], "alpha": [], "decision": null, "utilization": 0.0, "closed": [],
            "ms": 0.0, "behind": false, "steps": 0, "finished": false
        }))
        .unwrap();
        a.apply(Update::ViewOf(1, Box::new(v)));
        assert_eq!(a.views[4].as_ref().map(|v| v.mode), Some(Mode::Mpc));
        assert!(a.views[3].is_none() && a.views[1].is_none());
        assert_eq!(a.link_of(4), &Link::Up);
        // `:mode` reaches the joined line by its new index.
        let mut out = Vec::new();
        for c in ":mode dock-2/2 prod".chars() {
            out.extend(a.key(key(KeyCode::Char(c))));
        }
        assert!(a.key(key(KeyCode::Enter)).is_empty());
        assert_eq!(
            a.key(key(KeyCode::Char('y'))),
            vec![Command::ToLine(4, WorkerCommand::SetMode(Mode::Prod))]
        );
    }
}
