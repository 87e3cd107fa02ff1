//! The cage from above: one `▀` half-block per two grid rows, the upper pixel in the foreground
//! colour and the lower in the background, max-pooled when the area is smaller than the cage.
//! Heights are quantised into colour bands; without colour the bands are shade glyphs.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::widgets::Widget;

use crate::packing::{BinSpec, Placement};

/// Shade glyphs for the bands when there is no colour, one per band: the floor blank, then
/// denser as the stack rises.
pub const SHADES: [char; 6] = [' ', '·', '░', '▒', '▓', '█'];

pub struct HeightMapWidget<'a> {
    pub bin: BinSpec,
    pub heights: &'a [u16],
    pub last: Option<Placement>,
    /// The candidate the operator picked (j/k, the mouse): its footprint is drawn reversed.
    pub selected: Option<Placement>,
    /// First actions of the candidate trajectories.
    pub marks: Vec<Placement>,
    /// Band colours, low to high; empty for no colour (shade glyphs).
    pub bands: Vec<Color>,
    pub mark: Color,
}

impl HeightMapWidget<'_> {
    /// Band of a height.
    pub fn band(&self, h: u16) -> usize {
        if h == 0 {
            return 0;
        }
        let n = SHADES.len() - 1;
        (1 + (h as usize * n).saturating_sub(1) / self.bin.h.max(1) as usize).min(n)
    }

    /// Max-pooled height of the cells that map to screen column `cx`, pixel row `py`.
    fn pooled(&self, area: Rect, cx: u16, py: u16) -> u16 {
        let (l, w) = (self.bin.l as usize, self.bin.w as usize);
        let cols = area.width as usize;
        let rows = area.height as usize * 2;
        let x0 = cx as usize * l / cols;
        let x1 = ((cx as usize + 1) * l).div_ceil(cols).min(l).max(x0 + 1);
        let y0 = py as usize * w / rows;
        let y1 = ((py as usize + 1) * w).div_ceil(rows).min(w).max(y0 + 1);
        let mut m = 0;
        for y in y0..y1 {
            for x in x0..x1 {
                m = m.max(self.heights[y * l + x]);
            }
        }
        m
    }

    fn covers(&self, p: &Placement, area: Rect, cx: u16, py: u16) -> bool {
        let (l, w) = (self.bin.l as usize, self.bin.w as usize);
        let x = cx as usize * l / area.width as usize;
        let y = py as usize * w / (area.height as usize * 2);
        x >= p.x as usize
            && x < (p.x + p.dx) as usize
            && y >= p.y as usize
            && y < (p.y + p.dy) as usize
    }
}

impl Widget for HeightMapWidget<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        if area.width == 0 || area.height == 0 || self.heights.is_empty() {
            return;
        }
        // Keep the cage's aspect: one column per cell, two cells per row, shrunk to fit.
        let want_w = self.bin.l.min(area.width);
        let want_h = self.bin.w.div_ceil(2).min(area.height);
        let area = Rect {
            x: area.x,
            y: area.y,
            width: want_w.max(1),
            height: want_h.max(1),
        };
        for cy in 0..area.height {
            for cx in 0..area.width {
                let top = self.pooled(area, cx, cy * 2);
                let bottom = self.pooled(area, cx, cy * 2 + 1);
                let cell = &mut buf[(area.x + cx, area.y + cy)];
                let is_last = self.last.is_some_and(|p| {
                    self.covers(&p, area, cx, cy * 2) || self.covers(&p, area, cx, cy * 2 + 1)
                });
                let marked = self.marks.iter().any(|p| {
                    let (x, y) = (
                        p.x as usize * area.width as usize / self.bin.l as usize,
                        p.y as usize * area.height as usize * 2 / self.bin.w as usize,
                    );
                    x == cx as usize && y / 2 == cy as usize
                });
                let picked = self.selected.is_some_and(|p| {
                    self.covers(&p, area, cx, cy * 2) || self.covers(&p, area, cx, cy * 2 + 1)
                });
                if picked {
                    cell.modifier.insert(Modifier::REVERSED);
                }
                if !self.bands.is_empty() {
                    let pick = |b: usize| self.bands[b.min(self.bands.len() - 1)];
                    cell.set_char('▀');
                    cell.set_style(
                        Style::default()
                            .fg(pick(self.band(top)))
                            .bg(pick(self.band(bottom))),
                    );
                    if marked {
                        cell.set_char('◆');
                        cell.set_fg(self.mark);
                    } else if is_last && edge(&self.last.expect("is_last"), &self, area, cx, cy) {
                        cell.set_char('▪');
                        cell.set_fg(self.mark);
                    }
                } else {
                    let b = self.band(top.max(bottom));
                    let ch = if marked {
                        '◆'
                    } else if is_last && edge(&self.last.expect("is_last"), &self, area, cx, cy) {
                        '#'
                    } else {
                        SHADES[b]
                    };
                    cell.set_char(ch);
                }
            }
        }
    }
}

/// Whether screen cell (cx, cy) lies on the outline of placement `p`.
fn edge(p: &Placement, w: &HeightMapWidget<'_>, area: Rect, cx: u16, cy: u16) -> bool {
    let inside = |x: i32, y: i32| {
        x >= 0
            && y >= 0
            && x < area.width as i32
            && y < area.height as i32
            && (w.covers(p, area, x as u16, y as u16 * 2)
                || w.covers(p, area, x as u16, y as u16 * 2 + 1))
    };
    let (x, y) = (cx as i32, cy as i32);
    inside(x, y) && !(inside(x - 1, y) && inside(x + 1, y) && inside(x, y - 1) && inside(x, y + 1))
}
