//! The events pane and list.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line as TextLine, Span};
use ratatui::widgets::{Block, Borders, Paragraph};

use super::super::app::App;
use super::*;

/// The events list in `area`, newest at the bottom, `back` events scrolled up from the latest;
/// `search`: only those the events search matches.
pub(super) fn events(f: &mut Frame, app: &App, area: Rect, back: usize, title: &str, search: bool) {
    let block = Block::default()
        .borders(Borders::ALL)
        .title(title.to_string());
    let inner = block.inner(area);
    f.render_widget(block, area);
    let n = inner.height as usize;
    let shown: Vec<&crate::console::app::ConsoleEvent> = if search {
        app.events_shown()
    } else {
        app.events.iter().collect()
    };
    let end = shown.len().saturating_sub(back);
    let start = end.saturating_sub(n);
    let lines: Vec<TextLine> = shown[start..end]
        .iter()
        .map(|e| {
            let at = &crate::record::utc(e.at_ns)[11..19];
            let style = if e.alert {
                app.fg(app.theme.alert)
            } else {
                Style::default()
            };
            TextLine::from(vec![
                Span::styled(
                    format!("{at} "),
                    Style::default().add_modifier(Modifier::DIM),
                ),
                Span::styled(printable(&e.what), style),
            ])
        })
        .collect();
    if lines.is_empty() && search && !app.events_search.is_empty() {
        f.render_widget(
            Paragraph::new(format!(
                "no event holds \"{}\"",
                printable(&app.events_search)
            )),
            inner,
        );
    } else if lines.is_empty() {
        f.render_widget(Paragraph::new("nothing yet"), inner);
    } else {
        f.render_widget(Paragraph::new(lines), inner);
    }
}
