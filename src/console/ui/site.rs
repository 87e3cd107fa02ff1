//! The site overview's screen: the table of every line of every service, the selected row's
//! state where the table cuts it, the site's A/B and the prompt (the overview's state and keys
//! are [`crate::console::app::overview`]'s).

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line as TextLine, Span};
use ratatui::widgets::{Block, Borders, Cell, Paragraph, Row, Table, TableState};

use super::printable;
use crate::console::app::overview::{COLUMNS, Prompt, rows, shown_said, site_ab_wordings};
use crate::console::app::{App, Link};
use crate::console::fit;

/// Draws the overview in `area`.
pub(crate) fn draw(f: &mut Frame, app: &App, area: Rect) {
    let Some(o) = &app.overview else { return };
    let rows = rows(app, o);
    // The selected row's whole state where the table's last column cuts it (a service down,
    // and why), wrapped under the table.
    let why = rows
        .get(o.row)
        .filter(|r| r.row.state != "up")
        .map(|r| format!("{}: {}", r.name, r.row.state));
    let why_rows = why.as_ref().map_or(0, |w| {
        (w.chars().count() as u16)
            .div_ceil(area.width.max(1))
            .clamp(1, 3)
    });
    let [table_area, why_area, foot] = Layout::vertical([
        Constraint::Min(3),
        Constraint::Length(why_rows),
        Constraint::Length(2),
    ])
    .areas(area);
    if let Some(w) = &why {
        f.render_widget(
            Paragraph::new(printable(w))
                .style(app.fg(app.theme.alert))
                .wrap(ratatui::widgets::Wrap { trim: false }),
            why_area,
        );
    }
    let up = app.links.iter().filter(|l| **l == Link::Up).count();
    let title = format!(
        " site: {} services ({} up), {} lines{} · sorted by {}{} ",
        app.links.len(),
        up,
        app.retired.iter().filter(|r| !**r).count(),
        if o.filter.is_empty() {
            String::new()
        } else {
            format!(", {} shown (/{})", rows.len(), o.filter)
        },
        COLUMNS[o.sort],
        if o.reverse { " ↓" } else { "" }
    );
    let f3 = |x: Option<f64>| x.map_or("–".to_string(), |x| format!("{x:.3}"));
    let body: Vec<Row> = rows
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let link = match (&r.row.state[..], r.age) {
                ("up", Some(a)) if r.stale => format!("STALE {a:.0}s"),
                ("up", Some(a)) => format!("up {a:.0}s"),
                ("up", None) => "up".to_string(),
                (s, Some(a)) => format!("STALE {a:.0}s · {s}"),
                (s, None) => s.to_string(),
            };
            let delta = match r.delta {
                Some((d, paired)) => {
                    format!("{:+.1}{}", d * 100.0, if paired { "" } else { "*" })
                }
                None => "–".to_string(),
            };
            let cells = vec![
                Cell::from(r.name.clone()),
                Cell::from(r.row.mode.map_or("–", |m| m.label())),
                Cell::from(r.row.bins.map_or("–".to_string(), |b| b.to_string())),
                Cell::from(f3(r.row.utilization)),
                Cell::from(delta),
                Cell::from(f3(r.row.familiarity)),
                Cell::from(
                    r.row
                        .shift_alarm
                        .map_or("–".to_string(), |s| format!("SHIFT {s}")),
                ),
                Cell::from(match r.row.late {
                    Some(true) => "late",
                    Some(false) => "ok",
                    None => "–",
                }),
                Cell::from(link),
            ];
            let mut style = Style::default();
            if r.stale || r.row.state != "up" {
                style = app.fg(app.theme.alert);
            } else if r.row.shift_alarm.is_some() || r.row.late == Some(true) {
                style = app.fg(app.theme.warn);
            }
            if k == o.row {
                style = style.add_modifier(Modifier::REVERSED);
            }
            Row::new(cells).style(style)
        })
        .collect();
    // The sorted column says so in its header (▲ smallest first, ▼ largest first), as well as
    // underlined: an underline alone is lost in 16 colours and under NO_COLOR.
    let header = Row::new(COLUMNS.iter().enumerate().map(|(i, c)| {
        let s = Style::default().add_modifier(Modifier::BOLD);
        if i == o.sort {
            let mark = if o.reverse { "▼" } else { "▲" };
            Cell::from(format!("{c}{mark}")).style(s.add_modifier(Modifier::UNDERLINED))
        } else {
            Cell::from(*c).style(s)
        }
    }));
    let widths = [
        Constraint::Length(14),
        Constraint::Length(5),
        Constraint::Length(5),
        Constraint::Length(6),
        Constraint::Length(6),
        Constraint::Length(6),
        Constraint::Length(11),
        Constraint::Length(5),
        Constraint::Min(6),
    ];
    // The selected row stays in sight however many rows there are (the table scrolls to it).
    let mut state =
        TableState::default().with_selected(Some(o.row.min(rows.len().saturating_sub(1))));
    f.render_stateful_widget(
        Table::new(body, widths)
            .header(header)
            .block(Block::default().borders(Borders::ALL).title(title)),
        table_area,
        &mut state,
    );
    let prompt = match &o.prompt {
        Some(Prompt::Filter(t)) => format!("/{t}▏"),
        Some(Prompt::Command(t)) => format!(":{t}▏"),
        None => shown_said(o).unwrap_or_else(|| {
            // A viewer's token may not switch modes: `:mode` is not offered.
            let mut rest = vec!["Enter open", "s/S sort", "/ filter", ":line NAME"];
            if app.may_switch() {
                rest.push(":mode NAME prod|mpc");
            }
            rest.push("e events");
            let role = app.role.as_ref().map(|r| format!("role {r}"));
            let mut tail: Vec<&str> = crate::console::keys::ESSENTIAL.to_vec();
            if let Some(r) = &role {
                tail.push(r);
            }
            crate::console::keys::fit_hints(rest, &tail, foot.width as usize)
        }),
    };
    f.render_widget(
        Paragraph::new(vec![
            TextLine::from(Span::raw(fit::title(&site_ab_wordings(app), foot.width))),
            TextLine::from(Span::raw(prompt)),
        ]),
        foot,
    );
}
