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
    let keys = if app.confirm.is_some() {
        "y confirm · n cancel".to_string()
    } else if app.help {
        "Esc close help".to_string()
    } else if app.may_switch() {
        keys::hints(app.screen)
    } else {
        keys::hints_but(app.screen, &[keys::Action::SwitchMode])
    };
    // The state first (it matters most), then the key hints; where the line is too narrow for
    // all the hints, the short ones (`?` lists the rest), so no state is ever cut.
    let state = match &app.replay {
        Some(pos) => pos.clone(),
        None => {
            let pace = if app.screen != Screen::Live {
                "live".to_string()
            } else if app.paused {
                format!("PAUSED ×{}", app.speed)
            } else {
                format!("live ×{}", app.speed)
            };
            let view = app.views.get(app.selected).and_then(|v| v.as_ref());
            let mut note: Vec<String> = Vec::new();
            // Stale data say so first, with their age (which then is not repeated).
            if let Some(ns) = stale {
                note.push(format!("{}, data age {age}", stale_since(ns)));
                if let crate::console::app::Link::Down { why, .. } = app.link_of(app.selected) {
                    note.push(why.clone());
                }
            }
            note.extend(view.and_then(|v| v.note.clone()));
            // The parts in the order they are given up when the line is narrow: the theme's
            // name, the data age, then the recording's folder (its file name stays).
            if let Some(role) = &app.role {
                note.push(if app.may_switch() {
                    format!("role {role}")
                } else {
                    format!("role {role} (no mode switches)")
                });
            }
            let theme = format!("theme {}", app.theme.name);
            let age = stale.is_none().then(|| format!("data age {age}"));
            let short_src = app.source.as_ref().map(|s| short_path(s));
            let candidates = [
                vec![
                    Some(pace.clone()),
                    age.clone(),
                    Some(theme),
                    app.source.clone(),
                ],
                vec![Some(pace.clone()), age.clone(), app.source.clone()],
                vec![Some(pace.clone()), app.source.clone()],
                vec![Some(pace.clone()), short_src.clone()],
                vec![Some(pace.clone())],
            ];
            let join = |parts: &[Option<String>]| {
                let mut v: Vec<String> = note.clone();
                v.extend(parts.iter().flatten().cloned());
                v.join(" │ ")
            };
            let room = area.width as usize;
            candidates
                .iter()
                .map(|c| join(c))
                .find(|s| s.chars().count() <= room)
                .unwrap_or_else(|| join(&candidates[4]))
        }
    };
    let width = |s: &str| s.chars().count();
    // Where the words do not fit, the keys alone: every key of the screen stays.
    let keys = if width(&state) + 3 + width(&keys) <= area.width as usize
        || app.confirm.is_some()
        || app.help
    {
        keys
    } else {
        keys::short_hints(app.screen)
    };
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
