//! The A/B panel: PROD against MPC, paired where the lines pack the same parcels.

use ratatui::Frame;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Span;
use ratatui::widgets::{Block, Borders, Cell, Paragraph, Row, Sparkline, Table};

use super::super::app::App;
use super::super::fit;
use crate::line::Mode;
use crate::line::ab;

/// `0.664 [0.612, 0.716]`, or the value alone without an interval.
pub(super) fn with_interval(x: f64, i: Option<(f64, f64)>) -> String {
    match i {
        Some((lo, hi)) => format!("{x:.3} [{lo:.3}, {hi:.3}]"),
        None => format!("{x:.3}"),
    }
}

/// The A/B rows: paired on the same parcels where every line packs the same stream, else each
/// mode's own bins, labelled as not comparable (see [`crate::line::ab`]). The last row is the
/// verdict, with the lines that fell behind their feed.
/// The verdict comes in two wordings, the long one first and one for a narrow panel.
pub(super) fn ab_rows(app: &App) -> (Vec<fit::Column>, Vec<String>, Style) {
    let lines = app.histories();
    let prod = ab::mode_summary(&lines, Mode::Prod);
    let mpc = ab::mode_summary(&lines, Mode::Mpc);
    let left_out = ab::left_out_words(ab::left_out(&lines));
    let (cols, verdict, style) = match app.paired.then(|| ab::paired(&lines)).flatten() {
        Some(p) => {
            let row = |r: &ab::ModeRow| {
                if p.blocks == 0 {
                    ["–".to_string(), "–".to_string()]
                } else {
                    [
                        format!("{:.1}", r.cages_per_1000),
                        with_interval(r.utilization, r.interval),
                    ]
                }
            };
            let (rp, rm) = (row(&p.prod), row(&p.mpc));
            let delta = match (p.blocks, p.interval) {
                (0, _) => "–".to_string(),
                (_, Some((lo, hi))) => format!(
                    "{:+.1} pp [{:+.1}, {:+.1}]",
                    p.delta * 100.0,
                    lo * 100.0,
                    hi * 100.0
                ),
                (_, None) => format!("{:+.1} pp", p.delta * 100.0),
            };
            let cages = if p.blocks == 0 {
                "–".to_string()
            } else {
                format!("{:+.1}", p.mpc.cages_per_1000 - p.prod.cages_per_1000)
            };
            let style = match p.verdict {
                ab::Verdict::Ahead { .. } => app.fg(app.theme.highlight),
                ab::Verdict::Behind { .. } => app.fg(app.theme.alert),
                _ => Style::default().add_modifier(Modifier::DIM),
            };
            let cols = vec![
                fit::Column::new("mode", vec!["PROD".into(), "MPC".into(), "Δ".into()], 9),
                fit::Column::new(
                    "bins",
                    vec![
                        prod.bins.to_string(),
                        mpc.bins.to_string(),
                        if !left_out.is_empty() {
                            format!("{} paired, {left_out}", p.bins)
                        } else {
                            format!("{} paired", p.bins)
                        },
                    ],
                    8,
                ),
                fit::Column::new(
                    "cages/1k parcels",
                    vec![rp[0].clone(), rm[0].clone(), cages],
                    6,
                ),
                fit::Column::new(
                    "utilization, same parcels, anytime 95%",
                    vec![rp[1].clone(), rm[1].clone(), delta],
                    7,
                ),
                fit::Column::new(
                    "ms median",
                    vec![
                        format!("{:.2}", prod.ms),
                        format!("{:.2}", mpc.ms),
                        String::new(),
                    ],
                    2,
                ),
            ];
            (cols, p.wordings(), style)
        }
        _ => {
            let row = |m: &ab::ModeSummary| {
                if m.bins == 0 {
                    ["–".to_string(), "–".to_string(), "–".to_string()]
                } else {
                    [
                        with_interval(m.utilization, m.interval),
                        format!("{:.1}", m.items),
                        format!("{:.2}", m.ms),
                    ]
                }
            };
            let (rp, rm) = (row(&prod), row(&mpc));
            let cols = vec![
                fit::Column::new("mode", vec!["PROD".into(), "MPC".into()], 9),
                fit::Column::new("bins", vec![prod.bins.to_string(), mpc.bins.to_string()], 8),
                fit::Column::new("utilization 95%", vec![rp[0].clone(), rm[0].clone()], 7),
                fit::Column::new("items/bin", vec![rp[1].clone(), rm[1].clone()], 5),
                fit::Column::new("ms median", vec![rp[2].clone(), rm[2].clone()], 4),
            ];
            let text = if app.paired {
                vec!["too few bins: none closed yet".to_string()]
            } else {
                let short = "not comparable: each line packs its own parcels";
                vec![
                    format!("{short} (--same-stream pairs them)"),
                    short.to_string(),
                ]
            };
            let text: Vec<String> = if !left_out.is_empty() {
                text.into_iter()
                    .map(|t| format!("{left_out} · {t}"))
                    .collect()
            } else {
                text
            };
            (cols, text, Style::default().add_modifier(Modifier::DIM))
        }
    };
    let behind: Vec<String> = app
        .views
        .iter()
        .flatten()
        .filter(|v| v.behind_feed > 0)
        .map(|v| format!("{} ({} parcels)", v.id, v.behind_feed))
        .collect();
    if behind.is_empty() {
        (cols, verdict, style)
    } else {
        let short = verdict.last().cloned().unwrap_or_default();
        let mut warn: Vec<String> = verdict
            .iter()
            .map(|w| format!("{w} · ⚠ behind the feed: line {}", behind.join(", ")))
            .collect();
        warn.push(format!("{short} ⚠"));
        (cols, warn, app.fg(app.theme.alert))
    }
}

pub(super) fn ab(f: &mut Frame, app: &App, area: Rect) {
    let parts = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(70), Constraint::Percentage(30)])
        .split(area);
    let (cols, verdict, style) = ab_rows(app);
    let inner = parts[0].width.saturating_sub(2);
    let (cols, widths, _) = fit::columns(cols, inner);
    let n = cols.first().map_or(0, |c| c.cells.len());
    let rows: Vec<Row> = (0..n)
        .map(|r| Row::new(cols.iter().map(|c| Cell::from(c.cells[r].clone()))))
        .collect();
    let titles = if app.paired {
        vec![
            " A/B on the same parcels (Δ = MPC − PROD; blocks of 3 bins) ".to_string(),
            " A/B, same parcels (Δ = MPC − PROD) ".to_string(),
            " A/B, same parcels ".to_string(),
            " A/B ".to_string(),
        ]
    } else {
        vec![
            " A/B over all lines (closed bins, not paired) ".to_string(),
            " A/B (not paired) ".to_string(),
            " A/B ".to_string(),
        ]
    };
    let block = Block::default()
        .borders(Borders::ALL)
        .title(fit::title(&titles, inner));
    let body = block.inner(parts[0]);
    f.render_widget(block, parts[0]);
    let split = Layout::default()
        .direction(Direction::Vertical)
        .constraints([Constraint::Min(1), Constraint::Length(1)])
        .split(body);
    let t = Table::new(rows, widths).header(
        Row::new(cols.iter().map(|c| c.header))
            .style(Style::default().add_modifier(Modifier::BOLD)),
    );
    f.render_widget(t, split[0]);
    // The verdict takes the panel's whole width, in words that shorten where it is narrow.
    let verdict = fit::title(&verdict, body.width);
    f.render_widget(
        Paragraph::new(Span::styled(verdict, style.add_modifier(Modifier::BOLD))),
        split[1],
    );
    let history = app
        .history
        .get(app.selected)
        .map_or(&[][..], |h| h.as_slice());
    let room = parts[1].width.saturating_sub(2) as usize;
    let data: Vec<u64> = history[history.len().saturating_sub(room)..]
        .iter()
        .map(|c| (c.utilization * 100.0).round() as u64)
        .collect();
    let spark_titles = [
        " closed-bin utilization % ".to_string(),
        " bin utilization % ".to_string(),
        " util % ".to_string(),
    ];
    let spark = Sparkline::default()
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(fit::title(&spark_titles, room as u16)),
        )
        .data(&data)
        .max(100);
    f.render_widget(spark, parts[1]);
}
