//! The lookahead panel: the queue, with each parcel's familiarity.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::Span;
use ratatui::widgets::{Block, Borders, Cell, Row, Table};

use super::super::app::App;
use super::super::fit;
use super::*;
use crate::line::LineView;

pub(super) fn lookahead(f: &mut Frame, app: &App, view: Option<&LineView>, area: Rect) {
    let titles = [
        " lookahead (α: how usual the parcels from here are for this line, 1 = as usual) "
            .to_string(),
        " lookahead (α: how usual for this line, 1 = as usual) ".to_string(),
        " lookahead (α 1 = usual) ".to_string(),
        " lookahead ".to_string(),
    ];
    let mut block = Block::default()
        .borders(Borders::ALL)
        .title(fit::title(&titles, area.width.saturating_sub(2)));
    let Some(v) = view else {
        f.render_widget(block, area);
        return;
    };
    if let Some(step) = v.shift_alarm {
        // The line's parcels have been unusual for a while: said on the panel's lower border.
        let alarm = [
            format!(" SHIFT ALARM since decision {step}: unusual parcels, MPC matters most "),
            format!(" SHIFT ALARM since decision {step}: unusual parcels "),
            format!(" SHIFT ALARM since decision {step} "),
            " SHIFT ALARM ".to_string(),
        ];
        block = block.title_bottom(Span::styled(
            fit::title(&alarm, area.width.saturating_sub(2)),
            app.fg(app.theme.warn).add_modifier(Modifier::BOLD),
        ));
    }
    let q = &v.queue;
    let col = |header, keep, cell: &dyn Fn(usize) -> String| {
        fit::Column::new(header, (0..q.len()).map(cell).collect(), keep)
    };
    let alpha = |k: usize| v.alpha.get(k).copied();
    // Dropped in this order when narrow: the α bar, the volume, the size class, its share.
    let cols = vec![
        col("#", 9, &|k| k.to_string()),
        col("parcel", 8, &|k| printable(&q[k].id)),
        col("l×w×h", 7, &|k| {
            let d = q[k].dims;
            format!("{}×{}×{}", d.l, d.w, d.h)
        }),
        col("volume", 2, &|k| q[k].dims.volume().to_string()),
        // The item type as a size: the class of parcels of about this size.
        col("type ≈", 3, &|k| match q[k].type_size {
            Some([a, b, c]) => format!("{a}×{b}×{c}"),
            None => q[k].item_type.clone(),
        }),
        // How often that size came in the training parcels.
        col("seen", 5, &|k| format!("{:.2}%", q[k].p_type * 100.0)),
        col("α", 6, &|k| {
            alpha(k)
                .map(|a| format!("{a:.2}"))
                .unwrap_or_else(|| "–".into())
        }),
        col("", 1, &|k| alpha(k).map(|a| bar(a, 6)).unwrap_or_default()),
    ];
    let (cols, widths, _) = fit::columns(cols, area.width.saturating_sub(2));
    let warn = app.fg(app.theme.warn);
    let rows: Vec<Row> = (0..q.len())
        .map(|k| {
            let low = alpha(k).is_some_and(|a| a < LOW_ALPHA);
            Row::new(cols.iter().map(|c| {
                let cell = Cell::from(c.cells[k].clone());
                if low && (c.header == "α" || c.header.is_empty()) {
                    cell.style(warn)
                } else {
                    cell
                }
            }))
        })
        .collect();
    let t = Table::new(rows, widths)
        .header(
            Row::new(cols.iter().map(|c| c.header))
                .style(Style::default().add_modifier(Modifier::BOLD)),
        )
        .block(block);
    f.render_widget(t, area);
}
