//! The events pane and list.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line as TextLine, Span};
use ratatui::widgets::{Block, Borders, Paragraph};

use super::super::app::App;
use super::*;

/// The events list in `area`, newest at the bottom, `back` events scrolled up from the latest.
pub(super) fn events(f: &mut Frame, app: &App, area: Rect, back: usize, title: &str) {
    let block = Block::default()
        .borders(Borders::ALL)
        .title(title.to_string());
    let inner = block.inner(area);
    f.render_widget(block, area);
    let n = inner.height as usize;
    let end = app.events.len().saturating_sub(back);
    let start = end.saturating_sub(n);
    let lines: Vec<TextLine> = app
        .events
        .range(start..end)
        .map(|e| {
            let at = &crate::console::replay::utc(e.at_ns)[11..19];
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
    if lines.is_empty() {
        f.render_widget(Paragraph::new("nothing yet"), inner);
    } else {
        f.render_widget(Paragraph::new(lines), inner);
    }
}
