//! The status bar: the state, the source, the role and the key hints.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line as TextLine, Span};
use ratatui::widgets::Paragraph;

use super::super::app::App;
use super::super::keys::{self, Screen};
use super::*;

pub(super) fn status(f: &mut Frame, app: &App, area: Rect) {
    let age = app
        .age(app.selected)
        .or_else(|| app.since_any())
        .map(|t| format!("{t:.1}s"))
        .unwrap_or_else(|| "–".into());
    let stale = app.stale(app.selected);
    let room = area.width as usize;
    // The site's line view keeps its way back to the overview among the essential hints.
    let back: &[&str] = if app.overview.is_some() && app.screen == Screen::Attached {
        &["Esc overview"]
    } else {
        &[]
    };
    let denied: &[keys::Action] = if app.may_switch() {
        &[]
    } else {
        &[keys::Action::SwitchMode]
    };
    let fixed_keys = if app.confirm.is_some() {
        Some("y confirm · n cancel · Ctrl-C quit".to_string())
    } else if app.help {
        Some("j/k scroll · Esc close · ? help · q quit".to_string())
    } else {
        None
    };
    // The fewest keys a footer shows: `? help · q quit` (and the way back).
    let least = fixed_keys
        .clone()
        .unwrap_or_else(|| keys::hints_fitting(app.screen, denied, back, 0));
    // The state first (it matters most), in the longest wording that leaves room for the
    // least keys; then as many key hints as the rest holds.
    let states: Vec<String> = match &app.replay {
        Some(pos) => vec![pos.clone()],
        None => {
            // Stale data are not live: the pace is not shown beside STALE.
            let pace = if stale.is_some() {
                None
            } else if app.screen != Screen::Live {
                Some("live".to_string())
            } else if app.paused {
                Some(format!("PAUSED ×{} (simulated)", app.speed))
            } else {
                Some(format!("simulated ×{}", app.speed))
            };
            let view = app.views.get(app.selected).and_then(|v| v.as_ref());
            // Stale data say so first, with their age (which then is not repeated).
            let mut first: Vec<String> = app.flash_text().map(str::to_string).into_iter().collect();
            let mut why = None;
            if let Some(ns) = stale {
                first.push(format!("{}, data age {age}", stale_since(ns)));
                if let crate::console::app::Link::Down { why: w, .. } = app.link_of(app.selected) {
                    why = Some(w.clone());
                }
            }
            let note = view.and_then(|v| v.note.clone());
            let role = app.role.as_ref().map(|role| {
                if app.may_switch() {
                    format!("role {role}")
                } else {
                    format!("role {role} (no mode switches)")
                }
            });
            // The parts in the order they are given up when the line is narrow: the theme's
            // name, the data age, the recording's folder (its file name stays), the role's
            // words, the source, the reason a service is down, the role.
            let theme = Some(format!("theme {}", app.theme.name));
            let age = stale.is_none().then(|| format!("data age {age}"));
            let short_src = app.source.as_ref().map(|s| short_path(s));
            let short_role = app.role.as_ref().map(|r| format!("role {r}"));
            let none = None;
            let candidates: [[&Option<String>; 7]; 8] = [
                [&why, &note, &role, &pace, &age, &theme, &app.source],
                [&why, &note, &role, &pace, &age, &app.source, &none],
                [&why, &note, &role, &pace, &app.source, &none, &none],
                [&why, &note, &role, &pace, &short_src, &none, &none],
                [&why, &note, &short_role, &pace, &short_src, &none, &none],
                [&why, &note, &short_role, &pace, &none, &none, &none],
                [&note, &short_role, &pace, &none, &none, &none, &none],
                [&note, &pace, &none, &none, &none, &none, &none],
            ];
            candidates
                .iter()
                .map(|c| {
                    let mut v = first.clone();
                    v.extend(c.iter().filter_map(|p| (*p).clone()));
                    v.join(" │ ")
                })
                .collect()
        }
    };
    let width = |s: &str| s.chars().count();
    let state_room = room.saturating_sub(3 + width(&least));
    let state = match states.iter().find(|s| width(s) <= state_room) {
        Some(s) => s.clone(),
        None => {
            // Even the shortest wording is too long: it ends in `…`, so that the keys stay.
            let last = states.last().cloned().unwrap_or_default();
            let keep = state_room.saturating_sub(1);
            format!("{}…", last.chars().take(keep).collect::<String>())
        }
    };
    let keys = fixed_keys.unwrap_or_else(|| {
        keys::hints_fitting(
            app.screen,
            denied,
            back,
            room.saturating_sub(width(&state) + 3),
        )
    });
    let emphasis =
        app.paused && app.replay.is_none() || app.views.iter().flatten().any(|v| v.note.is_some());
    let state_style = if stale.is_some() {
        app.fg(app.theme.alert).add_modifier(Modifier::BOLD)
    } else if emphasis {
        Style::default().add_modifier(Modifier::BOLD | Modifier::REVERSED)
    } else {
        Style::default().add_modifier(Modifier::BOLD)
    };
    let line = TextLine::from(vec![
        Span::styled(state, state_style),
        Span::styled(
            format!(" │ {keys}"),
            Style::default().add_modifier(Modifier::DIM),
        ),
    ]);
    f.render_widget(Paragraph::new(line), area);
}

/// `REC /a/long/path/demo.mcap` as `REC demo.mcap`: the file name, without its folder.
pub(super) fn short_path(source: &str) -> String {
    match source.split_once(' ') {
        Some((tag, path)) => {
            let name = std::path::Path::new(path)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.to_string());
            format!("{tag} {name}")
        }
        None => source.to_string(),
    }
}
