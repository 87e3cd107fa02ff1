//! The tab bar: one tab per line, its mode and state.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line as TextLine;
use ratatui::widgets::Tabs;

use super::super::app::App;

pub(super) fn tabs(f: &mut Frame, app: &App, area: Rect) {
    // The longest wording at which every tab fits: a tab is never pushed off the screen.
    let label = |i: usize, name: &str, level: usize| {
        let v = app.views.get(i).and_then(|v| v.as_ref());
        let mode = v.map(|v| v.mode.label()).unwrap_or("…");
        let short = mode.chars().next().unwrap_or('…');
        let util = v
            .map(|v| format!("{:.0}%", v.utilization * 100.0))
            .unwrap_or_default();
        // A line slower than its feed says how far behind it is; one whose last decision ran
        // past its budget, that it was late.
        let (warn, warn_short) = match v {
            _ if app.stale(i).is_some() => (" STALE".to_string(), " STALE".to_string()),
            Some(v) if v.behind_feed > 0 => (
                format!(" ⚠ {} behind", v.behind_feed),
                format!(" ⚠{}", v.behind_feed),
            ),
            Some(v) if v.behind => (" ⚠ late".to_string(), " ⚠".to_string()),
            _ => (String::new(), String::new()),
        };
        let shift = v.is_some_and(|v| v.shift_alarm.is_some());
        let (alarm, alarm_short) = if shift { (" SHIFT", "!") } else { ("", "") };
        let flag = if warn.is_empty() { "" } else { "⚠" };
        // The name goes last: a site's `dock-2/1` is what tells its lines apart.
        match level {
            0 => format!("{} {name} {mode} {util}{alarm}{warn}", i + 1),
            1 => format!("{} {name} {mode} {util}{alarm}{warn_short}", i + 1),
            2 => format!("{} {name} {short} {util}{alarm_short}{flag}", i + 1),
            3 => format!("{} {name} {short}{alarm_short}{flag}", i + 1),
            4 => format!("{} {mode} {util}{alarm}{warn_short}", i + 1),
            5 => format!("{} {short} {util}{alarm_short}{flag}", i + 1),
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
    // Names that only repeat the tab's number (`line 3`) are not worth the room of a figure.
    let named = app
        .names
        .iter()
        .enumerate()
        .any(|(i, n)| *n != format!("line {}", i + 1));
    let level = (0..6)
        .filter(|&l| named || !(1..=3).contains(&l))
        .find(|&l| fits(l))
        .unwrap_or(6);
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
