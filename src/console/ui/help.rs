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
    let rows = keys::help(app.screen);
    let mut lines: Vec<TextLine> = rows
        .iter()
        .map(|(k, d)| TextLine::from(format!("{k:<12} {d}")))
        .collect();
    // What the marks mean, where the terminal has the room (80×24 shows the keys).
    let width = area.width.saturating_sub(4).min(110);
    let inner = width.saturating_sub(2).max(1) as usize;
    let rows_of = |t: &str| t.chars().count().div_ceil(inner).max(1);
    let glossary: Vec<String> = keys::GLOSSARY
        .iter()
        .map(|(k, d)| format!("{k:<12} {d}"))
        .collect();
    let keys_rows: usize = lines.iter().map(|l| rows_of(&l.to_string())).sum();
    let with = keys_rows + 2 + glossary.iter().map(|g| rows_of(g)).sum::<usize>();
    let (w, height) = if (area.height as usize) >= with + 2 {
        lines.push(TextLine::from(""));
        lines.push(TextLine::from(Span::styled(
            "on the screen",
            Style::default().add_modifier(Modifier::BOLD),
        )));
        lines.extend(glossary.into_iter().map(TextLine::from));
        (width, with)
    } else {
        (64, rows.len())
    };
    let r = centred(area, w, height as u16 + 2);
    f.render_widget(Clear, r);
    f.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .block(Block::default().borders(Borders::ALL).title(" keys ")),
        r,
    );
}
