//! Layout and panels of the console.

use ratatui::Frame;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line as TextLine, Span};
use ratatui::widgets::{Block, Borders, Cell, Clear, Paragraph, Row, Sparkline, Table, Tabs, Wrap};

use super::app::{App, Confirm};
use super::fit;
use super::heightmap::{HeightMapWidget, SHADES};
use super::keys::{self, Screen};
use crate::line::ab;
use crate::line::{LineView, Mode};

pub const MIN_W: u16 = 80;
/// Terminal rows from which the events pane is on the main screen.
pub const EVENTS_PANE_FROM: u16 = 48;
pub const MIN_H: u16 = 24;

fn bar(v: f64, width: usize) -> String {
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
        super::overview::draw(f, app, table);
        if events_rows > 0 {
            events(f, app, ev, 0, " events ");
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
        events(f, app, rows[3], 0, " events ");
    }
    status(f, app, rows[4]);
    overlays(f, app, area);
}

/// The events list, the help and the question, over whatever screen is drawn.
fn overlays(f: &mut Frame, app: &App, area: Rect) {
    if let Some(back) = app.events_open {
        let r = centred(
            area,
            area.width.saturating_sub(6),
            area.height.saturating_sub(4),
        );
        f.render_widget(Clear, r);
        events(
            f,
            app,
            r,
            back,
            " events (j/k PgUp/PgDn scroll · e or Esc close) ",
        );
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

fn tabs(f: &mut Frame, app: &App, area: Rect) {
    // The longest wording at which every tab fits: a tab is never pushed off the screen.
    let label = |i: usize, name: &str, level: usize| {
        let v = app.views.get(i).and_then(|v| v.as_ref());
        let mode = v.map(|v| v.mode.label()).unwrap_or("…");
        let short = mode.chars().next().unwrap_or('…');
        let util = v
            .map(|v| format!("{:.0}%", v.utilization * 100.0))
            .unwrap_or_default();
        let warn = if app.stale(i).is_some() {
            " STALE"
        } else if v.is_some_and(|v| v.behind || v.behind_feed > 0) {
            " ⚠"
        } else {
            ""
        };
        let shift = v.is_some_and(|v| v.shift_alarm.is_some());
        let (alarm, alarm_short) = if shift { (" SHIFT", "!") } else { ("", "") };
        match level {
            0 => format!("{} {name} {mode} {util}{alarm}{warn}", i + 1),
            1 => format!("{} {mode} {util}{alarm}{warn}", i + 1),
            2 => format!("{} {short} {util}{alarm_short}", i + 1),
            _ => format!("{}{short}{alarm_short}", i + 1),
        }
    };
    let fits = |level: usize| {
        let w: usize = app
            .names
            .iter()
            .enumerate()
            .map(|(i, n)| label(i, n, level).chars().count() + 3)
            .sum();
        w.saturating_sub(1) <= area.width as usize
    };
    let level = (0..3).find(|&l| fits(l)).unwrap_or(3);
    let titles: Vec<TextLine> = app
        .names
        .iter()
        .enumerate()
        .map(|(i, name)| TextLine::from(label(i, name, level)))
        .collect();
    let style = if app.color {
        Style::default()
            .fg(Color::Yellow)
            .add_modifier(Modifier::BOLD)
    } else {
        Style::default().add_modifier(Modifier::REVERSED)
    };
    // Where each tab lands (Tabs pads a title by one column each side, divides by one), for
    // mouse clicks.
    let mut spans = Vec::with_capacity(titles.len());
    let mut x = area.x;
    for t in &titles {
        let start = x;
        x = x.saturating_add(t.width() as u16 + 2);
        spans.push((start, x.min(area.x + area.width)));
        x = x.saturating_add(1);
    }
    app.hits.tabs.set(area);
    *app.hits.tab_spans.borrow_mut() = spans;
    f.render_widget(
        Tabs::new(titles)
            .select(app.selected)
            .highlight_style(style)
            .divider("│"),
        area,
    );
}

fn heightmap(f: &mut Frame, app: &App, view: Option<&LineView>, area: Rect) {
    let titles = match view {
        Some(v) => vec![
            format!(
                " height map: {} bin {} ({}×{}×{} cm; y ↓ from the top edge) ",
                v.name, v.bin_index, v.bin.l, v.bin.w, v.bin.h
            ),
            format!(
                " height map: {} bin {} ({}×{}×{} cm, y↓) ",
                v.name, v.bin_index, v.bin.l, v.bin.w, v.bin.h
            ),
            format!(
                " height map: {} bin {} ({}×{}×{} cm) ",
                v.name, v.bin_index, v.bin.l, v.bin.w, v.bin.h
            ),
            format!(
                " {} bin {} ({}×{}×{}) ",
                v.name, v.bin_index, v.bin.l, v.bin.w, v.bin.h
            ),
            format!(" {} bin {} ", v.name, v.bin_index),
            " height map ".into(),
        ],
        None => vec![" height map ".into()],
    };
    let title = fit::title(&titles, area.width.saturating_sub(2));
    let block = Block::default().borders(Borders::ALL).title(title);
    let inner = block.inner(area);
    f.render_widget(block, area);
    let Some(v) = view else {
        f.render_widget(Paragraph::new("waiting for the first decision…"), inner);
        return;
    };
    let parts = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Min(3),
            Constraint::Length(1),
            Constraint::Length(1),
        ])
        .split(inner);
    let marks = v
        .decision
        .as_ref()
        .map(|d| {
            d.explanation
                .trajectories
                .iter()
                .filter_map(|t| t.actions.first().map(|a| a.placement))
                .collect()
        })
        .unwrap_or_default();
    let bands: Vec<Color> = if app.color {
        app.theme
            .bands
            .iter()
            .filter_map(|c| app.theme.color(*c, app.color_mode))
            .collect()
    } else {
        Vec::new()
    };
    let mark = app
        .theme
        .color(app.theme.mark, app.color_mode)
        .unwrap_or(Color::White);
    let selected = app.candidate.and_then(|c| {
        v.decision
            .as_ref()?
            .explanation
            .trajectories
            .get(c)?
            .actions
            .first()
            .map(|a| a.placement)
    });
    let w = HeightMapWidget {
        bin: v.bin,
        heights: &v.heights,
        last: v.last,
        selected,
        marks,
        bands: bands.clone(),
        mark,
    };
    f.render_widget(w, parts[0]);
    // The x axis under the map (origin 0 at the left, the cage's length at the right, in cm),
    // then the map's markers, as many as fit whole: the chosen move's outline, the candidates'
    // first moves, the selected candidate (reversed).
    let outline = if bands.is_empty() { "#" } else { "▪" };
    let markers = [
        format!(" {outline} placed"),
        " ◆ candidates".to_string(),
        " ▌reversed: selected".to_string(),
    ];
    // The axis's ends sit under the map's ends (its origin 0 at the left, the cage's length at
    // the right); the markers go between them, as many as fit.
    let map_w = v.bin.l.min(parts[0].width) as usize;
    let (left, right) = ("0 x→ ".to_string(), format!(" {} cm", v.bin.l));
    let room = map_w.saturating_sub(left.chars().count() + right.chars().count());
    let mut middle = String::new();
    for m in &markers {
        if middle.chars().count() + m.chars().count() <= room {
            middle.push_str(m);
        }
    }
    let gap = room - middle.chars().count();
    let dim = Style::default().add_modifier(Modifier::DIM);
    f.render_widget(
        Paragraph::new(TextLine::from(vec![
            Span::styled(left, dim),
            Span::raw(middle),
            Span::raw(" ".repeat(gap)),
            Span::styled(right, dim),
        ])),
        parts[1],
    );
    let step = v.bin.h as usize / (SHADES.len() - 1);
    // Every band with its label, never some: spaced where there is room, packed where not.
    let room = parts[2].width as usize;
    let swatch = |i: usize| match bands.get(i) {
        Some(c) => Span::styled("██", Style::default().fg(*c)),
        None => Span::raw(SHADES[i].to_string().repeat(2)),
    };
    let top = |i: usize| (i * step).min(v.bin.h as usize);
    let spaced: Vec<(Span, String)> = (0..SHADES.len())
        .map(|i| {
            let label = if i == 0 {
                " 0 ".to_string()
            } else {
                format!(" ≤{} ", top(i))
            };
            (swatch(i), label)
        })
        .collect();
    let packed: Vec<(Span, String)> = (0..SHADES.len())
        .map(|i| (swatch(i), top(i).to_string()))
        .collect();
    let width = |head: &str, l: &[(Span, String)]| {
        head.chars().count() + l.iter().map(|(_, t)| 2 + t.chars().count()).sum::<usize>()
    };
    let (head, bands_legend) = if width("cm ", &spaced) <= room {
        ("cm ", spaced)
    } else {
        ("≤cm ", packed)
    };
    let mut legend: Vec<Span> = vec![Span::raw(head)];
    for (sw, label) in bands_legend {
        legend.push(sw);
        legend.push(Span::raw(label));
    }
    f.render_widget(Paragraph::new(TextLine::from(legend)), parts[2]);
}

/// Familiarity α below which a parcel is shown in the theme's `warn` colour (the shift alarm's
/// threshold).
pub const LOW_ALPHA: f64 = crate::line::SHIFT_ALARM_ALPHA;

fn lookahead(f: &mut Frame, app: &App, view: Option<&LineView>, area: Rect) {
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

fn candidates(f: &mut Frame, app: &App, view: Option<&LineView>, area: Rect) {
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
            let cost = if searched {
                format!("{} trials, {:.1} ms", e.trials, v.ms)
            } else {
                format!("{:.1} ms", v.ms)
            };
            vec![
                format!(" {what}{of} (placed): {cost}{flags} "),
                format!(" {what}{of}: {cost}{fell} "),
                format!(" {what}{of} "),
                format!(" {cost}{fell} "),
                " candidates ".to_string(),
            ]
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

/// `0.664 [0.612, 0.716]`, or the value alone without an interval.
fn with_interval(x: f64, i: Option<(f64, f64)>) -> String {
    match i {
        Some((lo, hi)) => format!("{x:.3} [{lo:.3}, {hi:.3}]"),
        None => format!("{x:.3}"),
    }
}

/// The A/B rows: paired on the same parcels where every line packs the same stream, else each
/// mode's own bins, labelled as not comparable (see [`crate::line::ab`]). The last row is the
/// verdict, with the lines that fell behind their feed.
/// The verdict comes in two wordings, the long one first and one for a narrow panel.
fn ab_rows(app: &App) -> (Vec<fit::Column>, [String; 2], Style) {
    let lines = app.histories();
    let prod = ab::mode_summary(&lines, Mode::Prod);
    let mpc = ab::mode_summary(&lines, Mode::Mpc);
    let mixed = ab::mixed(&lines);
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
                ab::Verdict::Ahead => app.fg(app.theme.highlight),
                ab::Verdict::Behind => app.fg(app.theme.alert),
                _ => Style::default().add_modifier(Modifier::DIM),
            };
            let cols = vec![
                fit::Column::new("mode", vec!["PROD".into(), "MPC".into(), "Δ".into()], 9),
                fit::Column::new(
                    "bins",
                    vec![
                        prod.bins.to_string(),
                        mpc.bins.to_string(),
                        if mixed > 0 {
                            format!("{} paired, {mixed} mixed", p.bins)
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
                    "utilization, same parcels, 95%",
                    vec![rp[1].clone(), rm[1].clone(), delta],
                    7,
                ),
                fit::Column::new(
                    "ms",
                    vec![
                        format!("{:.2}", prod.ms),
                        format!("{:.2}", mpc.ms),
                        String::new(),
                    ],
                    2,
                ),
            ];
            (cols, [p.verdict_text(), p.verdict_head()], style)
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
                fit::Column::new("decision ms", vec![rp[2].clone(), rm[2].clone()], 4),
            ];
            let text = if app.paired {
                let t = "too few bins: none closed yet";
                [t.to_string(), t.to_string()]
            } else {
                let short = "not comparable: each line packs its own parcels";
                [
                    format!("{short} (--same-stream pairs them)"),
                    short.to_string(),
                ]
            };
            let text = if mixed > 0 {
                text.map(|t| format!("{mixed} mixed · {t}"))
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
        let [long, short] = verdict;
        let warn = [
            format!("{long} · ⚠ behind the feed: line {}", behind.join(", ")),
            format!("{short} ⚠"),
        ];
        (cols, warn, app.fg(app.theme.alert))
    }
}

fn ab(f: &mut Frame, app: &App, area: Rect) {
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

/// The events list in `area`, newest at the bottom, `back` events scrolled up from the latest.
fn events(f: &mut Frame, app: &App, area: Rect, back: usize, title: &str) {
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
            let at = &super::replay::utc(e.at_ns)[11..19];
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

/// `STALE since 12:34:56 UTC`: the wall-clock time of day of `ns` since the Unix epoch.
fn stale_since(ns: u64) -> String {
    let day = super::replay::utc(ns);
    format!("STALE since {} UTC", &day[11..19])
}

fn status(f: &mut Frame, app: &App, area: Rect) {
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
                if let super::app::Link::Down { why, .. } = app.link_of(app.selected) {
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
fn short_path(source: &str) -> String {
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

/// `s` with control characters written as escapes (`\u{0}`), so an id from a log or a CSV can
/// never move the cursor or ring the terminal.
pub fn printable(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

fn centred(area: Rect, w: u16, h: u16) -> Rect {
    let w = w.min(area.width);
    let h = h.min(area.height);
    Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    }
}

fn help(f: &mut Frame, app: &App, area: Rect) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{GenOptions, ItemTypes, Preset, generate};
    use crate::line::{BinSummary, Event, Line, LineConfig, VecSource};
    use crate::line::{ClosedBin, LineView, Tally};
    use crate::packing::PackConfig;
    use crate::planner::{Budget, Greedy};
    use crate::policy::{Heuristic, HeuristicKind};
    use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use std::sync::Arc;

    /// Two lines packed for a while by deterministic heuristics.
    fn app() -> App {
        app_with(2)
    }

    /// `lines` lines, odd ones on PROD, even ones on MPC, 60 steps each.
    fn app_with(lines: u32) -> App {
        let pack = PackConfig::default();
        let mut views = Vec::new();
        for id in 1..=lines {
            let parcels = generate(
                Preset::JdLike,
                &GenOptions {
                    n: 200,
                    seed: id as u64,
                    ..Default::default()
                },
            )
            .unwrap();
            let types = Arc::new(ItemTypes::from_parcels(&parcels, 5));
            let g = |k| {
                Box::new(Greedy::new(Heuristic::new(k, 0, vec![]), pack))
                    as Box<dyn crate::planner::Planner>
            };
            let mode = if id % 2 == 1 { Mode::Prod } else { Mode::Mpc };
            let mut line = Line::new(
                LineConfig {
                    id,
                    name: format!("line {id}"),
                    pack,
                    lookahead: 4,
                    budget: Budget::default(),
                    alpha_window: crate::planner::SearchOptions::default().window,
                    alpha: crate::planner::SearchOptions::default().alpha,
                },
                Box::new(VecSource::new(parcels)),
                g(HeuristicKind::FirstFit),
                g(HeuristicKind::Dbl),
                mode,
                types,
            );
            let mut tally = Tally {
                ms: 0.5,
                ..Tally::default()
            };
            for _ in 0..60 {
                for e in line.step() {
                    match e {
                        Event::Decision(d) => tally.last = Some(d.decision),
                        // Wall times vary run to run; the snapshots show a fixed one.
                        Event::BinClosed(b) => tally.close(&BinSummary {
                            ms_median: 0.5,
                            ..b
                        }),
                        _ => {}
                    }
                }
            }
            views.push(LineView::of(&line, &tally));
        }
        let mut app = App::new(views.iter().map(|v| v.name.clone()).collect());
        app.color = false;
        for v in views {
            app.update(v);
        }
        app.updated.iter_mut().for_each(|u| *u = None);
        // Their wall-clock times differ run to run.
        app.events.clear();
        app
    }

    /// A click on tab 2 picks line 2; j/k (and the wheel) move the candidate selection, which
    /// the candidates table shows reversed.
    #[test]
    fn the_mouse_picks_a_tab_and_j_k_pick_a_candidate() {
        use crossterm::event::{MouseButton, MouseEvent, MouseEventKind};
        let mut a = app();
        let mut t = Terminal::new(TestBackend::new(120, 40)).unwrap();
        t.draw(|f| draw(f, &a)).unwrap();
        let first_row: String = (0..120)
            .map(|x| t.backend().buffer()[(x, 0)].symbol().to_string())
            .collect();
        let col = first_row.find("2 line 2").expect("tab 2 is drawn");
        let col = first_row[..col].chars().count() as u16 + 3;
        let click = |column, row| MouseEvent {
            kind: MouseEventKind::Down(MouseButton::Left),
            column,
            row,
            modifiers: KeyModifiers::NONE,
        };
        assert!(a.mouse(click(col, 0)).is_empty());
        assert_eq!(a.selected, 1);
        assert!(screen(&a, 120, 40).contains("height map: line 2"));
        assert_eq!(a.candidate, None);
        // Five candidates to move between (the line's last decision may have had fewer).
        if let Some(d) = a.views[1].as_mut().and_then(|v| v.decision.as_mut()) {
            let t = d.explanation.trajectories[0].clone();
            d.explanation.trajectories = vec![t; 5];
        }
        a.key(key(KeyCode::Char('j')));
        assert_eq!(a.candidate, Some(0));
        a.key(key(KeyCode::Down));
        assert_eq!(a.candidate, Some(1));
        a.key(key(KeyCode::Char('k')));
        assert_eq!(a.candidate, Some(0));
        let wheel = MouseEvent {
            kind: MouseEventKind::ScrollDown,
            ..click(0, 0)
        };
        a.mouse(wheel);
        assert_eq!(a.candidate, Some(1));
        // The picked row is drawn reversed; a click on the first row picks it.
        t.draw(|f| draw(f, &a)).unwrap();
        let rows = a.hits.candidates.get();
        let reversed = |y: u16| {
            t.backend().buffer()[(rows.x + 1, y)]
                .modifier
                .contains(Modifier::REVERSED)
        };
        assert!(reversed(rows.y + 1) && !reversed(rows.y));
        a.mouse(click(rows.x + 2, rows.y));
        assert_eq!(a.candidate, Some(0));
        // Another line starts with no pick.
        a.key(key(KeyCode::Char('h')));
        assert_eq!((a.selected, a.candidate), (0, None));
    }

    #[test]
    fn ids_are_drawn_without_control_characters() {
        assert_eq!(printable("P\u{0}1\x1b[2J"), "P\\u{0}1\\u{1b}[2J");
        assert_eq!(printable("P17"), "P17");
    }

    /// `app` drawn on a `w × h` screen, one line per row.
    pub(super) fn screen(app: &App, w: u16, h: u16) -> String {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| draw(f, app)).unwrap();
        let buf = t.backend().buffer().clone();
        (0..h)
            .map(|y| {
                (0..w)
                    .map(|x| buf[(x, y)].symbol().to_string())
                    .collect::<String>()
                    .trim_end()
                    .to_string()
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn key(c: KeyCode) -> KeyEvent {
        KeyEvent::new(c, KeyModifiers::NONE)
    }

    /// `n` bins of `items` parcels and utilization `u`, back to back from parcel 0.
    fn bins(mode: Mode, n: usize, items: usize, u: f64) -> Vec<ClosedBin> {
        (0..n)
            .map(|i| ClosedBin {
                bin: i as u32,
                mode,
                mixed: false,
                first: (i * items) as u64,
                utilization: u,
                items,
                ms_median: 1.0,
            })
            .collect()
    }

    /// The A/B panel: the verdict in words, `too few bins` first, and the unpaired rows
    /// labelled as not comparable.
    #[test]
    fn the_ab_panel_ends_on_a_verdict() {
        let mut a = app();
        a.paired = true;
        a.history = vec![
            bins(Mode::Prod, 6, 10, 0.6),
            bins(Mode::Prod, 6, 10, 0.6),
            bins(Mode::Mpc, 4, 15, 0.9),
            bins(Mode::Mpc, 4, 15, 0.9),
        ];
        let s = screen(&a, 120, 40);
        assert!(s.contains("too few bins: 6 of 15 compared"), "{s}");
        assert!(s.contains("same parcels"), "{s}");
        a.history = vec![
            bins(Mode::Prod, 30, 10, 0.6),
            bins(Mode::Prod, 30, 10, 0.6),
            bins(Mode::Mpc, 20, 15, 0.9),
            bins(Mode::Mpc, 20, 15, 0.9),
        ];
        let s = screen(&a, 120, 40);
        assert!(
            s.contains("MPC ahead: +30.0 pp [+30.0, +30.0], 30 bins"),
            "{s}"
        );
        assert!(
            s.contains("100.0") && s.contains("66.7"),
            "cages per 1k: {s}"
        );
        a.paired = false;
        let s = screen(&a, 120, 40);
        assert!(
            s.contains("not comparable: each line packs its own parcels"),
            "{s}"
        );
        assert!(s.contains("0.600 [0.600, 0.600]"), "{s}");
    }

    #[test]
    fn main_view_80x24() {
        insta::assert_snapshot!(screen(&app(), 80, 24));
    }

    /// At every size an operator's terminal has, with 4 and 8 lines, the layout drops columns
    /// and shortens titles, never cuts a value: every tab is on screen, and each queued
    /// parcel's dims and (where shown) P(type) appear whole.
    #[test]
    fn layouts_at_every_size_keep_values_whole() {
        for lines in [4u32, 8] {
            let mut app = app_with(lines);
            app.selected = lines as usize - 1;
            for (w, h) in [(80u16, 24u16), (100, 30), (120, 40), (200, 60)] {
                let s = screen(&app, w, h);
                insta::assert_snapshot!(format!("layout_{lines}_lines_{w}x{h}"), s);
                let tabs = s.lines().next().unwrap();
                for i in 1..=lines {
                    assert!(tabs.contains(&format!("{i}")), "{w}x{h}: tab {i}:\n{s}");
                }
                let v = app.views[app.selected].as_ref().unwrap();
                let p_shown = s.contains("P(type)");
                for q in &v.queue {
                    let row = s
                        .lines()
                        .find(|l| l.contains(&format!(" {} ", q.id)))
                        .unwrap_or_else(|| panic!("{w}x{h}: no row for {}:\n{s}", q.id));
                    let dims = format!("{}×{}×{}", q.dims.l, q.dims.w, q.dims.h);
                    assert!(row.contains(&dims), "{w}x{h}: {dims} cut:\n{row}");
                    if p_shown {
                        let p = format!("{:.4}", q.p_type);
                        assert!(row.contains(&p), "{w}x{h}: P(type) {p} cut:\n{row}");
                    }
                }
            }
        }
    }

    #[test]
    fn main_view_120x40() {
        insta::assert_snapshot!(screen(&app(), 120, 40));
    }

    #[test]
    fn too_small() {
        insta::assert_snapshot!(screen(&app(), 60, 20));
    }

    #[test]
    fn line_switch_mode_confirmation_and_help() {
        let mut a = app();
        a.key(key(KeyCode::Char('2')));
        insta::assert_snapshot!("line_2_selected", screen(&a, 120, 40));
        a.key(key(KeyCode::Char('m')));
        insta::assert_snapshot!("mode_switch_confirmation", screen(&a, 120, 40));
        a.key(key(KeyCode::Char('n')));
        a.key(key(KeyCode::Char('?')));
        insta::assert_snapshot!("help", screen(&a, 80, 24));
    }
}

#[cfg(test)]
mod replay_tests {
    use super::*;
    use crate::console::replay::ReplayLog;

    /// The replay screen of sample log `name` at decision `k` (0-based), with the status-bar
    /// position `position`; wall times fixed, as they vary run to run.
    fn replay_app(name: &str, k: usize, position: &str) -> App {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("sample-logs")
            .join(name);
        let log = ReplayLog::from_contents(&crate::record::read_log(&path).unwrap());
        let mut app = App::new(vec!["line 1".into()]);
        app.color = false;
        let mut v = log.view(0, k).unwrap();
        v.ms = 0.5;
        v.closed.iter_mut().for_each(|c| c.ms_median = 0.5);
        app.update(v);
        app.updated.iter_mut().for_each(|u| *u = None);
        // Their wall-clock times differ run to run.
        app.events.clear();
        app.replay = Some(position.into());
        app.screen = Screen::Replay;
        app
    }

    #[test]
    fn replay_step() {
        // One step forward from the first decision, as `.` does.
        let app = replay_app("pct-policy.mcap", 1, "replay: decision 2/300 · bin 0");
        let text = super::tests::screen(&app, 120, 40);
        insta::assert_snapshot!(text);
    }

    /// The replay screen at every size: values whole and the position always shown.
    #[test]
    fn replay_at_every_size() {
        let position = "replay: decision 41/150 · bin 0 · 2026-12-16 09:00:00.000 UTC";
        let app = replay_app("jd-mpc.mcap", 40, position);
        for (w, h) in [(80u16, 24u16), (100, 30), (120, 40), (200, 60)] {
            let text = super::tests::screen(&app, w, h);
            assert!(text.contains("decision 41/150"), "{w}x{h}:\n{text}");
            let v = app.views[0].as_ref().unwrap();
            for q in &v.queue {
                let dims = format!("{}×{}×{}", q.dims.l, q.dims.w, q.dims.h);
                assert!(text.contains(&dims), "{w}x{h}: {dims} cut:\n{text}");
            }
            insta::assert_snapshot!(format!("replay_{w}x{h}"), text);
        }
    }

    #[test]
    fn a_long_recording_path_gives_way_to_its_file_name() {
        let mut app = App::new(vec!["line 1".into()]);
        app.color = false;
        app.source =
            Some("REC /var/lib/packline/recordings/2026-12-16/line-controller-7/demo.mcap".into());
        let text = super::tests::screen(&app, 80, 24);
        let last = text.lines().last().unwrap();
        assert!(last.contains("REC demo.mcap"), "{last}");
        assert!(last.starts_with("live ×1"), "{last}");
    }
}
