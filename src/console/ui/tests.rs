use super::*;
use crate::data::{GenOptions, ItemTypes, Preset, generate};
use crate::line::{BinSummary, Event, Line, LineConfig, VecSource};
use crate::line::{ClosedBin, LineView, Mode, Tally};
use crate::packing::PackConfig;
use crate::planner::{Budget, Greedy};
use crate::policy::{Heuristic, HeuristicKind};
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use std::sync::Arc;

/// Two lines packed for a while by deterministic heuristics.
fn app() -> App {
    app_with(2)
}

/// `lines` lines, odd ones on PROD, even ones on MPC, 60 steps each.
fn app_with(lines: u32) -> App {
    let pack = PackConfig::default();
    let mut views = Vec::new();
    for id in 1..=lines {
        let parcels = generate(
            Preset::JdLike,
            &GenOptions {
                n: 200,
                seed: id as u64,
                ..Default::default()
            },
        )
        .unwrap();
        let types = Arc::new(ItemTypes::from_parcels(&parcels, 5));
        let g = |k| {
            Box::new(Greedy::new(Heuristic::new(k, 0, vec![]), pack))
                as Box<dyn crate::planner::Planner>
        };
        let mode = if id % 2 == 1 { Mode::Prod } else { Mode::Mpc };
        let mut line = Line::new(
            LineConfig {
                id,
                name: format!("line {id}"),
                pack,
                lookahead: 4,
                budget: Budget::default(),
                timing: Default::default(),
                alpha_window: crate::planner::SearchOptions::default().window,
                alpha: crate::planner::SearchOptions::default().alpha,
            },
            Box::new(VecSource::new(parcels)),
            g(HeuristicKind::FirstFit),
            g(HeuristicKind::Dbl),
            mode,
            types,
        );
        let mut tally = Tally {
            ms: 0.5,
            ..Tally::default()
        };
        for _ in 0..60 {
            for e in line.step() {
                match e {
                    Event::Decision(d) => tally.last = Some(d.decision),
                    // Wall times vary run to run; the snapshots show a fixed one.
                    Event::BinClosed(b) => tally.close(&BinSummary {
                        ms_median: 0.5,
                        ..b
                    }),
                    _ => {}
                }
            }
        }
        views.push(LineView::of(&line, &tally));
    }
    let mut app = App::new(views.iter().map(|v| v.name.clone()).collect());
    app.color = false;
    for v in views {
        app.update(v);
    }
    app.updated.iter_mut().for_each(|u| *u = None);
    // Their wall-clock times differ run to run.
    app.events.clear();
    app
}

/// A click on tab 2 picks line 2; j/k (and the wheel) move the candidate selection, which
/// the candidates table shows reversed.
#[test]
fn the_mouse_picks_a_tab_and_j_k_pick_a_candidate() {
    use crossterm::event::{MouseButton, MouseEvent, MouseEventKind};
    let mut a = app();
    let mut t = Terminal::new(TestBackend::new(120, 40)).unwrap();
    t.draw(|f| draw(f, &a)).unwrap();
    let first_row: String = (0..120)
        .map(|x| t.backend().buffer()[(x, 0)].symbol().to_string())
        .collect();
    let col = first_row.find("2 line 2").expect("tab 2 is drawn");
    let col = first_row[..col].chars().count() as u16 + 3;
    let click = |column, row| MouseEvent {
        kind: MouseEventKind::Down(MouseButton::Left),
        column,
        row,
        modifiers: KeyModifiers::NONE,
    };
    assert!(a.mouse(click(col, 0)).is_empty());
    assert_eq!(a.selected, 1);
    assert!(screen(&a, 120, 40).contains("height map: line 2"));
    assert_eq!(a.candidate, None);
    // Five candidates to move between (the line's last decision may have had fewer).
    if let Some(d) = a.views[1].as_mut().and_then(|v| v.decision.as_mut()) {
        let t = d.explanation.trajectories[0].clone();
        d.explanation.trajectories = vec![t; 5];
    }
    a.key(key(KeyCode::Char('j')));
    assert_eq!(a.candidate, Some(0));
    a.key(key(KeyCode::Down));
    assert_eq!(a.candidate, Some(1));
    a.key(key(KeyCode::Char('k')));
    assert_eq!(a.candidate, Some(0));
    let wheel = MouseEvent {
        kind: MouseEventKind::ScrollDown,
        ..click(0, 0)
    };
    a.mouse(wheel);
    assert_eq!(a.candidate, Some(1));
    // The picked row is drawn reversed; a click on the first row picks it.
    t.draw(|f| draw(f, &a)).unwrap();
    let rows = a.hits.candidates.get();
    let reversed = |y: u16| {
        t.backend().buffer()[(rows.x + 1, y)]
            .modifier
            .contains(Modifier::REVERSED)
    };
    assert!(reversed(rows.y + 1) && !reversed(rows.y));
    a.mouse(click(rows.x + 2, rows.y));
    assert_eq!(a.candidate, Some(0));
    // Another line starts with no pick.
    a.key(key(KeyCode::Char('h')));
    assert_eq!((a.selected, a.candidate), (0, None));
}

#[test]
fn ids_are_drawn_without_control_characters() {
    assert_eq!(printable("P\u{0}1\x1b[2J"), "P\\u{0}1\\u{1b}[2J");
    assert_eq!(printable("P17"), "P17");
}

/// `app` drawn on a `w × h` screen, one line per row.
pub(crate) fn screen(app: &App, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| draw(f, app)).unwrap();
    let buf = t.backend().buffer().clone();
    (0..h)
        .map(|y| {
            (0..w)
                .map(|x| buf[(x, y)].symbol().to_string())
                .collect::<String>()
                .trim_end()
                .to_string()
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn key(c: KeyCode) -> KeyEvent {
    KeyEvent::new(c, KeyModifiers::NONE)
}

/// `n` bins of `items` parcels and utilization `u`, back to back from parcel 0.
fn bins(mode: Mode, n: usize, items: usize, u: f64) -> Vec<ClosedBin> {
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
}

/// The A/B panel: the verdict in words, `too few bins` first, and the unpaired rows
/// labelled as not comparable.
#[test]
fn the_ab_panel_ends_on_a_verdict() {
    let mut a = app();
    a.paired = true;
    a.history = vec![
        bins(Mode::Prod, 6, 10, 0.6),
        bins(Mode::Prod, 6, 10, 0.6),
        bins(Mode::Mpc, 4, 15, 0.9),
        bins(Mode::Mpc, 4, 15, 0.9),
    ];
    let s = screen(&a, 120, 40);
    assert!(s.contains("too few bins: 6 of 30 compared"), "{s}");
    assert!(s.contains("same parcels"), "{s}");
    a.history = vec![
        bins(Mode::Prod, 30, 10, 0.6),
        bins(Mode::Prod, 30, 10, 0.6),
        bins(Mode::Mpc, 20, 15, 0.9),
        bins(Mode::Mpc, 20, 15, 0.9),
    ];
    let s = screen(&a, 120, 40);
    assert!(
        s.contains("MPC ahead: +30.0 pp [+30.0, +30.0] since bin 30: act on it"),
        "{s}"
    );
    assert!(
        s.contains("100.0") && s.contains("66.7"),
        "cages per 1k: {s}"
    );
    a.paired = false;
    let s = screen(&a, 120, 40);
    assert!(
        s.contains("not comparable: each line packs its own parcels"),
        "{s}"
    );
    assert!(s.contains("0.600 [0.600, 0.600]"), "{s}");
}

#[test]
fn main_view_80x24() {
    insta::assert_snapshot!(screen(&app(), 80, 24));
}

/// At every size an operator's terminal has, with 4 and 8 lines, the layout drops columns
/// and shortens titles, never cuts a value: every tab is on screen, and each queued
/// parcel's dims and (where shown) P(type) appear whole.
#[test]
fn layouts_at_every_size_keep_values_whole() {
    for lines in [4u32, 8] {
        let mut app = app_with(lines);
        app.selected = lines as usize - 1;
        for (w, h) in [(80u16, 24u16), (100, 30), (120, 40), (200, 60)] {
            let s = screen(&app, w, h);
            insta::assert_snapshot!(format!("layout_{lines}_lines_{w}x{h}"), s);
            let tabs = s.lines().next().unwrap();
            for i in 1..=lines {
                assert!(tabs.contains(&format!("{i}")), "{w}x{h}: tab {i}:\n{s}");
            }
            let v = app.views[app.selected].as_ref().unwrap();
            let p_shown = s.contains("P(type)");
            for q in &v.queue {
                let row = s
                    .lines()
                    .find(|l| l.contains(&format!(" {} ", q.id)))
                    .unwrap_or_else(|| panic!("{w}x{h}: no row for {}:\n{s}", q.id));
                let dims = format!("{}×{}×{}", q.dims.l, q.dims.w, q.dims.h);
                assert!(row.contains(&dims), "{w}x{h}: {dims} cut:\n{row}");
                if p_shown {
                    let p = format!("{:.4}", q.p_type);
                    assert!(row.contains(&p), "{w}x{h}: P(type) {p} cut:\n{row}");
                }
            }
        }
    }
}

#[test]
fn main_view_120x40() {
    insta::assert_snapshot!(screen(&app(), 120, 40));
}

#[test]
fn too_small() {
    insta::assert_snapshot!(screen(&app(), 60, 20));
}

#[test]
fn line_switch_mode_confirmation_and_help() {
    let mut a = app();
    a.key(key(KeyCode::Char('2')));
    insta::assert_snapshot!("line_2_selected", screen(&a, 120, 40));
    a.key(key(KeyCode::Char('m')));
    insta::assert_snapshot!("mode_switch_confirmation", screen(&a, 120, 40));
    a.key(key(KeyCode::Char('n')));
    a.key(key(KeyCode::Char('?')));
    insta::assert_snapshot!("help", screen(&a, 80, 24));
}

/// Every screen an operator meets, at 80×24 and 120×40: its footer keeps `? help` and `q quit`
/// (the lower hints go first), and the capture is a snapshot (the replay's are in
/// `replay_tests.rs`).
#[test]
fn every_screen_keeps_help_and_quit_at_80x24_and_120x40() {
    use super::super::keys::Screen;
    let demo = app_with(4);
    let mut connected = app_with(4);
    connected.screen = Screen::Attached;
    connected.source = Some("service 127.0.0.1:7878".into());
    connected.role = Some("operator".into());
    let mut viewer = app_with(4);
    viewer.screen = Screen::Attached;
    viewer.source = Some("service 127.0.0.1:7878".into());
    viewer.role = Some("viewer".into());
    let site_app = || {
        let mut site = app_with(4);
        site.names = ["dock-1/1", "dock-1/2", "dock-2/1", "dock-2/2"]
            .map(String::from)
            .to_vec();
        site.set_controllers(
            vec!["dock-1".into(), "dock-2".into()],
            vec![0, 0, 1, 1],
            vec![0, 2],
        );
        site.role = Some("operator".into());
        site
    };
    let site = site_app();
    let mut site_line = site_app();
    site_line.screen = Screen::Attached;
    site_line.selected = 2;
    let mut help = app_with(4);
    help.help = true;
    let mut help_scrolled = app_with(4);
    help_scrolled.help = true;
    help_scrolled.help_scroll = 12;
    for (name, a) in [
        ("demo", &demo),
        ("connected", &connected),
        ("viewer", &viewer),
        ("site", &site),
        ("site_line", &site_line),
        ("help", &help),
        ("help_scrolled", &help_scrolled),
    ] {
        for (w, h) in [(80, 24), (120, 40)] {
            let s = screen(a, w, h);
            let last = s.lines().last().unwrap_or_default();
            assert!(
                last.contains("? help") && last.contains("q quit"),
                "{name} {w}x{h}: {last}"
            );
            insta::assert_snapshot!(format!("screen_{name}_{w}x{h}"), s);
        }
    }
    // The viewer is not offered `m`; the site's line view offers its way back.
    assert!(
        !screen(&viewer, 120, 40)
            .lines()
            .last()
            .unwrap()
            .contains("m mode")
    );
    assert!(
        screen(&site_line, 120, 40)
            .lines()
            .last()
            .unwrap()
            .contains("Esc overview")
    );
}

/// A viewer who presses `m` sees the refusal in the footer, and `M` says the mouse's new state.
#[test]
fn a_refused_key_and_the_mouse_toggle_answer_in_the_footer() {
    let mut a = app_with(2);
    a.role = Some("viewer".into());
    a.screen = super::super::keys::Screen::Attached;
    a.key(key(KeyCode::Char('m')));
    assert_eq!(a.confirm, None);
    let s = screen(&a, 120, 40);
    let last = s.lines().last().unwrap();
    assert!(last.contains("may not switch modes"), "{last}");
    assert!(last.ends_with("? help · q quit"), "{last}");
    a.key(key(KeyCode::Char('M')));
    let s = screen(&a, 120, 40);
    assert!(s.lines().last().unwrap().contains("mouse "), "{s}");
}
