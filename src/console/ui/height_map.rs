//! The height-map panel: the open cage seen from above, its axes and legend.

use ratatui::Frame;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line as TextLine, Span};
use ratatui::widgets::{Block, Borders, Paragraph};

use super::super::app::App;
use super::super::fit;
use super::super::heightmap::{HeightMapWidget, SHADES};
use crate::line::LineView;

pub(super) fn heightmap(f: &mut Frame, app: &App, view: Option<&LineView>, area: Rect) {
    // The line's name as the console lists it (`dock-2/1` in a site, not the service's own
    // `line 1`).
    let name = |v: &LineView| {
        app.names
            .get(app.selected)
            .cloned()
            .unwrap_or_else(|| v.name.clone())
    };
    let titles = match view {
        Some(v) => vec![
            format!(
                " height map: {} bin {} ({}×{}×{} cm; y ↓ from the top edge) ",
                name(v),
                v.bin_index,
                v.bin.l,
                v.bin.w,
                v.bin.h
            ),
            format!(
                " height map: {} bin {} ({}×{}×{} cm, y↓) ",
                name(v),
                v.bin_index,
                v.bin.l,
                v.bin.w,
                v.bin.h
            ),
            format!(
                " height map: {} bin {} ({}×{}×{} cm) ",
                name(v),
                v.bin_index,
                v.bin.l,
                v.bin.w,
                v.bin.h
            ),
            format!(
                " {} bin {} ({}×{}×{}) ",
                name(v),
                v.bin_index,
                v.bin.l,
                v.bin.w,
                v.bin.h
            ),
            format!(" {} bin {} ", name(v), v.bin_index),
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
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Min(3),
            Constraint::Length(1),
            Constraint::Length(1),
        ])
        .split(inner);
    // The y scale left of the map: 0 at the top edge, the cage's width at the bottom, where
    // there is room for it beside a map of at least 20 columns.
    let map_rows = v.bin.w.div_ceil(2).min(rows[0].height);
    let labels = ["0".to_string(), "y↓".to_string(), v.bin.w.to_string()];
    let gutter = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as u16 + 1;
    let gutter = if map_rows >= 3 && rows[0].width >= gutter + 20 {
        gutter
    } else {
        0
    };
    let cols = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Length(gutter), Constraint::Min(1)])
        .split(rows[0]);
    let below = |r: Rect| Rect {
        x: r.x + gutter,
        width: r.width.saturating_sub(gutter),
        ..r
    };
    let parts = [cols[1], below(rows[1]), rows[2]];
    if gutter > 0 {
        let dim = Style::default().add_modifier(Modifier::DIM);
        let mut scale = vec![TextLine::from(""); map_rows as usize];
        let g = gutter as usize - 1;
        scale[0] = TextLine::styled(format!("{:>g$}", labels[0]), dim);
        scale[map_rows as usize / 2] = TextLine::styled(format!("{:>g$}", labels[1]), dim);
        scale[map_rows as usize - 1] = TextLine::styled(format!("{:>g$}", labels[2]), dim);
        f.render_widget(Paragraph::new(scale), cols[0]);
    }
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
        app.theme.band_colors(app.color_mode)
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
    f.render_widget(
        Paragraph::new(TextLine::from(legend(v, &bands, parts[2].width))),
        parts[2],
    );
}

/// The heights legend: every band with its label, never some (spaced where `width` has room,
/// packed where not); `bands` empty: shade glyphs.
fn legend(v: &LineView, bands: &[Color], width: u16) -> Vec<Span<'static>> {
    let step = v.bin.h as usize / (SHADES.len() - 1);
    // Every band with its label, never some: spaced where there is room, packed where not.
    let room = width as usize;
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
    legend
}

/// Familiarity α below which a parcel is shown in the theme's `warn` colour (the shift alarm's
/// threshold).
pub const LOW_ALPHA: f64 = crate::line::SHIFT_ALARM_ALPHA;
