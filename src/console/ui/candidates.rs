//! The candidates panel: the planner's best trajectories for the last decision.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::widgets::{Block, Borders, Cell, Row, Table};

use super::super::app::App;
use super::super::fit;
use super::*;
use crate::line::LineView;

pub(super) fn candidates(f: &mut Frame, app: &App, view: Option<&LineView>, area: Rect) {
    // Rows start below the border and the header.
    app.hits.candidates.set(Rect {
        x: area.x + 1,
        y: area.y + 2,
        width: area.width.saturating_sub(2),
        height: area.height.saturating_sub(3),
    });
    // A search's trajectories, or the policy's own ranking (a PROD line searches nothing: its
    // candidates are the policy's top moves with their probabilities).
    let searched = view
        .and_then(|v| v.decision.as_ref())
        .is_some_and(|d| d.explanation.trajectories.iter().any(|t| t.visits > 0));
    let titles = match view.and_then(|v| v.decision.as_ref().map(|d| (v, d))) {
        Some((v, d)) => {
            let e = &d.explanation;
            let what = if searched {
                "trajectories"
            } else {
                "policy's top moves"
            };
            // The actions name parcels by their place in the stream; the title gives the id too
            // where it is not the same.
            let of = v
                .decided
                .as_ref()
                .map(|p| {
                    let id = printable(&p.id);
                    if id == p.seq.to_string() || id == format!("P{}", p.seq) {
                        format!(" for {id}")
                    } else {
                        format!(" for {} (id {id})", p.seq)
                    }
                })
                .unwrap_or_default();
            let flags = format!(
                "{}{}",
                if e.reused { ", reused tree" } else { "" },
                if e.fell_back { ", FELL BACK" } else { "" }
            );
            let fell = if e.fell_back { ", FELL BACK" } else { "" };
            // The time it had and how much of it the search used, and the plan ends it valued
            // (where the log says: older logs do not).
            let extra = if searched {
                let ends = if e.plan_ends > 0 {
                    format!(", {} ends", e.plan_ends)
                } else {
                    String::new()
                };
                let of = e
                    .budget_ms
                    .filter(|&b| b > 0.0)
                    .map(|b| format!(" of {b:.0} ({:.0}%)", 100.0 * v.ms / b))
                    .unwrap_or_default();
                format!("{of}{ends}")
            } else {
                String::new()
            };
            let cost = if searched {
                format!("{} trials, {:.1} ms", e.trials, v.ms)
            } else {
                format!("{:.1} ms", v.ms)
            };
            let mut titles = Vec::new();
            if !extra.is_empty() {
                titles.push(format!(" {what}{of} (placed): {cost}{extra}{flags} "));
                titles.push(format!(" {what}{of}: {cost}{extra}{fell} "));
            }
            titles.extend([
                format!(" {what}{of} (placed): {cost}{flags} "),
                format!(" {what}{of}: {cost}{fell} "),
                format!(" {what}{of} "),
                format!(" {cost}{extra}{fell} "),
                format!(" {cost}{fell} "),
                " candidates ".to_string(),
            ]);
            titles
        }
        None => vec![" candidates ".to_string()],
    };
    let title = fit::title(&titles, area.width.saturating_sub(2));
    let block = Block::default().borders(Borders::ALL).title(title);
    let Some(d) = view.and_then(|v| v.decision.as_ref()) else {
        f.render_widget(block, area);
        return;
    };
    let ts = &d.explanation.trajectories;
    let col = |header, keep, cell: &dyn Fn(usize) -> String| {
        fit::Column::new(header, (0..ts.len()).map(cell).collect(), keep)
    };
    let cols = vec![
        col("#", 9, &|i| {
            let mark = if d.explanation.chosen == Some(i) {
                "▶"
            } else {
                " "
            };
            format!("{mark}{}", i + 1)
        }),
        // At least one whole action: `parcel@(x,y)o<orientation>` (the help explains it).
        fit::Column::flexible("actions (parcel@(x,y)o)", 8, 14),
    ];
    let cols = if searched {
        let mut c = cols;
        c.push(col("visits", 6, &|i| ts[i].visits.to_string()));
        c.push(col("Q", 5, &|i| format!("{:.3}", ts[i].q)));
        c.push(col("prior", 4, &|i| format!("{:.3}", ts[i].prior)));
        c
    } else {
        let mut c = cols;
        c.push(col("probability", 6, &|i| format!("{:.3}", ts[i].prior)));
        c
    };
    let (cols, widths, flex) = fit::columns(cols, area.width.saturating_sub(2));
    let rows: Vec<Row> = ts
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let cells = cols.iter().map(|c| {
                if c.flex.is_some() {
                    let actions: Vec<String> = t
                        .actions
                        .iter()
                        .map(|a| {
                            format!(
                                "{}@({},{})o{}",
                                a.parcel, a.placement.x, a.placement.y, a.placement.orientation
                            )
                        })
                        .collect();
                    Cell::from(fit::whole_items(&actions, " → ", flex))
                } else {
                    Cell::from(c.cells[i].clone())
                }
            });
            let row = Row::new(cells);
            if app.candidate == Some(i) {
                row.style(Style::default().add_modifier(Modifier::REVERSED))
            } else {
                row
            }
        })
        .collect();
    let header = cols.iter().map(|c| {
        if c.flex.is_some() && flex < c.header.chars().count() as u16 {
            "actions"
        } else {
            c.header
        }
    });
    let t = Table::new(rows, widths)
        .header(Row::new(header).style(Style::default().add_modifier(Modifier::BOLD)))
        .block(block);
    f.render_widget(t, area);
}
