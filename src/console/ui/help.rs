//! The help panel, written from the key table.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line as TextLine, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Wrap};

use super::super::app::App;
use super::super::keys::{self};
use super::*;

pub(super) fn help(f: &mut Frame, app: &App, area: Rect) {
    // The footer's row stays in sight below the panel: it says how to scroll and close.
    let area = Rect {
        height: area.height.saturating_sub(1),
        ..area
    };
    let rows = keys::help(app.screen);
    let mut lines: Vec<TextLine> = rows
        .iter()
        .map(|(k, d)| TextLine::from(format!("{k:<12} {d}")))
        .collect();
    // The keys, then what the marks mean; where the terminal is short, the panel scrolls
    // (j/k, PgDn/PgUp) and its title says so.
    lines.push(TextLine::from(""));
    lines.push(TextLine::from(Span::styled(
        "on the screen",
        Style::default().add_modifier(Modifier::BOLD),
    )));
    lines.extend(
        keys::GLOSSARY
            .iter()
            .map(|(k, d)| TextLine::from(format!("{k:<12} {d}"))),
    );
    let width = area.width.saturating_sub(4).clamp(20, 110);
    let inner = width.saturating_sub(2).max(1) as usize;
    let total: usize = lines
        .iter()
        .map(|l| l.to_string().chars().count().div_ceil(inner).max(1))
        .sum();
    let room = area.height.saturating_sub(2).max(1) as usize;
    let shown = total.min(room);
    let scroll = (app.help_scroll as usize).min(total - shown);
    let title = if total > shown {
        format!(
            " keys {}–{} of {total} (j/k PgDn/PgUp scroll · Esc close) ",
            scroll + 1,
            scroll + shown
        )
    } else {
        " keys ".to_string()
    };
    let r = centred(area, width, shown as u16 + 2);
    f.render_widget(Clear, r);
    f.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .scroll((scroll as u16, 0))
            .block(Block::default().borders(Borders::ALL).title(title)),
        r,
    );
}
