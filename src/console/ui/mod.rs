//! Layout and panels of the console: the frame here, one file per panel (as gitui and trippy
//! keep theirs).

mod ab_panel;
mod candidates;
mod events;
mod height_map;
mod help;
mod lookahead;
#[cfg(test)]
mod replay_tests;
pub(crate) mod site;
mod status;
mod tabs;
#[cfg(test)]
pub(crate) mod tests;

use ratatui::Frame;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Span;
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Wrap};

use super::app::{App, Confirm};
pub use super::fit::printable;
use super::keys::Screen;
use ab_panel::*;
use candidates::*;
use events::*;
use height_map::*;
use help::*;
use lookahead::*;
use status::*;
use tabs::*;

pub const MIN_W: u16 = 80;
/// Terminal rows from which the events pane is on the main screen.
pub const EVENTS_PANE_FROM: u16 = 48;
pub const MIN_H: u16 = 24;

pub(super) fn bar(v: f64, width: usize) -> String {
    let n = ((v.clamp(0.0, 1.0) * width as f64).round() as usize).min(width);
    format!("{}{}", "█".repeat(n), "·".repeat(width - n))
}

pub fn draw(f: &mut Frame, app: &App) {
    let area = f.area();
    if area.width < MIN_W || area.height < MIN_H {
        let msg = format!(
            "packline needs a terminal of at least {MIN_W}×{MIN_H}; this one is {}×{}. Enlarge it, or press q to quit.",
            area.width, area.height
        );
        f.render_widget(Paragraph::new(msg).wrap(Wrap { trim: true }), area);
        return;
    }
    // A tall terminal also gets the events pane (a short one has them behind `e`).
    let events_rows = if area.height >= EVENTS_PANE_FROM {
        (area.height / 6).clamp(6, 12)
    } else {
        0
    };
    if app.screen == Screen::Site {
        let [table, ev] =
            Layout::vertical([Constraint::Min(6), Constraint::Length(events_rows)]).areas(area);
        site::draw(f, app, table);
        if events_rows > 0 {
            events(f, app, ev, 0, " events ", false);
        }
        overlays(f, app, area);
        return;
    }
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Length(1),
            Constraint::Min(10),
            Constraint::Length(7),
            Constraint::Length(events_rows),
            Constraint::Length(1),
        ])
        .split(area);
    tabs(f, app, rows[0]);
    let view = app.views.get(app.selected).and_then(|v| v.as_ref());
    let mid = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(48), Constraint::Percentage(52)])
        .split(rows[1]);
    heightmap(f, app, view, mid[0]);
    let right = Layout::default()
        .direction(Direction::Vertical)
        .constraints([Constraint::Length(7), Constraint::Min(4)])
        .split(mid[1]);
    lookahead(f, app, view, right[0]);
    candidates(f, app, view, right[1]);
    ab(f, app, rows[2]);
    if let Some(ns) = app.stale(app.selected) {
        // Stale panels are dimmed and say since when, on their top border.
        let mark = format!(" {} ", stale_since(ns));
        for r in [mid[0], right[0], right[1], rows[2]] {
            f.buffer_mut()
                .set_style(r, Style::default().add_modifier(Modifier::DIM));
            let w = (mark.chars().count() as u16).min(r.width.saturating_sub(2));
            let at = Rect::new(r.x + r.width.saturating_sub(w + 1), r.y, w, 1);
            f.render_widget(
                Paragraph::new(Span::styled(
                    mark.clone(),
                    app.fg(app.theme.alert)
                        .add_modifier(Modifier::BOLD)
                        .remove_modifier(Modifier::DIM),
                )),
                at,
            );
        }
    }
    if events_rows > 0 {
        events(f, app, rows[3], 0, " events ", false);
    }
    status(f, app, rows[4]);
    overlays(f, app, area);
}

/// The events list, the help and the question, over whatever screen is drawn.
pub(super) fn overlays(f: &mut Frame, app: &App, area: Rect) {
    if let Some(back) = app.events_open {
        let r = centred(
            area,
            area.width.saturating_sub(6),
            area.height.saturating_sub(4),
        );
        f.render_widget(Clear, r);
        let search = printable(&app.events_search);
        let titles = if app.events_typing {
            vec![
                format!(" events: search /{search}▏ (Enter keeps · Esc clears) "),
                format!(" events /{search}▏ "),
            ]
        } else if !search.is_empty() {
            let n = app.events_shown().len();
            vec![
                format!(
                    " events holding \"{search}\": {n} of {} (/ search · Esc clears · e close) ",
                    app.events.len()
                ),
                format!(" events \"{search}\": {n} (Esc clears) "),
            ]
        } else {
            vec![
                " events (j/k PgUp/PgDn scroll · / search · e or Esc close) ".to_string(),
                " events (j/k scroll · / search · Esc close) ".to_string(),
                " events (Esc close) ".to_string(),
            ]
        };
        let title = super::fit::title(&titles, r.width.saturating_sub(2));
        events(f, app, r, back, &title, true);
    }
    if app.help {
        help(f, app, area);
    }
    if let Some(Confirm::Mode { line, to }) = &app.confirm {
        let name = app.names.get(*line).cloned().unwrap_or_default();
        let r = centred(area, 50, 5);
        f.render_widget(Clear, r);
        let p = Paragraph::new(format!(
            "Switch {name} to {to}?\nIts next decision uses the new planner.\n[y] yes   [n] no"
        ))
        .block(Block::default().borders(Borders::ALL).title(" confirm "));
        f.render_widget(p, r);
    }
}

/// `STALE since 12:34:56 UTC`: the wall-clock time of day of `ns` since the Unix epoch.
pub(super) fn stale_since(ns: u64) -> String {
    let day = crate::record::utc(ns);
    format!("STALE since {} UTC", &day[11..19])
}

pub(super) fn centred(area: Rect, w: u16, h: u16) -> Rect {
    let w = w.min(area.width);
    let h = h.min(area.height);
    Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    }
}
