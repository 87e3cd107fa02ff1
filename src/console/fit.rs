//! Layouts that degrade by dropping, never by cutting: a table drops its least important
//! columns until the rest fit whole, a title falls back to a shorter wording, a list of
//! actions shows as many whole actions as fit and says how many it left out. A value on the
//! screen is either all there or not there (`25×2` for 25×20×14, or `0.0` for 0.0412, would be
//! read as a value).

use ratatui::layout::Constraint;

/// One column of a table: its header, its cells, and how much it matters.
pub struct Column {
    pub header: &'static str,
    pub cells: Vec<String>,
    /// Columns are dropped lowest first when the table is too narrow.
    pub keep: u8,
    /// The one column that takes what is left, at least `min` wide (its cells are drawn to the
    /// width it gets by [`whole_items`], so they need no room of their own).
    pub flex: Option<u16>,
}

impl Column {
    pub fn new(header: &'static str, cells: Vec<String>, keep: u8) -> Self {
        Column {
            header,
            cells,
            keep,
            flex: None,
        }
    }

    /// The column that takes the rest of the width, never under `min`.
    pub fn flexible(header: &'static str, keep: u8, min: u16) -> Self {
        Column {
            header,
            cells: Vec::new(),
            keep,
            flex: Some(min),
        }
    }

    fn width(&self) -> u16 {
        if let Some(min) = self.flex {
            return min;
        }
        std::iter::once(self.header)
            .chain(self.cells.iter().map(String::as_str))
            .map(|s| s.chars().count())
            .max()
            .unwrap_or(0) as u16
    }
}

/// The columns that fit `width` (a table's inner width, with one space between columns), in
/// their order, with their constraints. The flexible column, if kept, is given all that is
/// left; its width is returned too.
pub fn columns(mut cols: Vec<Column>, width: u16) -> (Vec<Column>, Vec<Constraint>, u16) {
    let total = |cols: &[Column]| -> u16 {
        cols.iter().map(Column::width).sum::<u16>() + cols.len().saturating_sub(1) as u16
    };
    while total(&cols) > width && !cols.is_empty() {
        let drop = cols
            .iter()
            .enumerate()
            .min_by_key(|(i, c)| (c.keep, std::cmp::Reverse(*i)))
            .map(|(i, _)| i)
            .expect("a column");
        cols.remove(drop);
    }
    // Room to spare: a second space after each fixed column, for the eye; the flexible
    // column takes the rest.
    let mut spare = width.saturating_sub(total(&cols));
    let fixed = cols.iter().filter(|c| c.flex.is_none()).count() as u16;
    let pad = u16::from(spare >= 2 * fixed);
    spare -= pad * fixed;
    let mut flex_width = 0;
    let constraints = cols
        .iter()
        .map(|c| match c.flex {
            Some(min) => {
                flex_width = min + spare;
                Constraint::Min(min + spare)
            }
            None => Constraint::Length(c.width() + pad),
        })
        .collect();
    (cols, constraints, flex_width)
}

/// The first of `options` that fits `width` whole, or "" if none does.
pub fn title(options: &[String], width: u16) -> String {
    options
        .iter()
        .find(|t| t.chars().count() as u16 <= width)
        .cloned()
        .unwrap_or_default()
}

/// As many of `items` as fit `width` whole, joined by `sep`, with `+K` for the K left out.
pub fn whole_items(items: &[String], sep: &str, width: u16) -> String {
    let width = width as usize;
    let mut out = String::new();
    for (i, item) in items.iter().enumerate() {
        let joined = if out.is_empty() {
            item.clone()
        } else {
            format!("{out}{sep}{item}")
        };
        let left = items.len() - i - 1;
        let tail = if left > 0 {
            format!(" +{left}")
        } else {
            String::new()
        };
        if joined.chars().count() + tail.chars().count() <= width {
            out = joined;
        } else {
            let more = format!("+{}", items.len() - i);
            return if out.is_empty() {
                more
            } else {
                format!("{out} {more}")
            };
        }
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_least_important_columns_go_first_and_the_rest_fit_whole() {
        let cols = vec![
            Column::new("#", vec!["0".into()], 9),
            Column::new("volume", vec!["5712".into()], 1),
            Column::new("l×w×h", vec!["21×17×16".into()], 8),
        ];
        let (kept, c, _) = columns(cols, 12);
        let names: Vec<_> = kept.iter().map(|c| c.header).collect();
        assert_eq!(names, ["#", "l×w×h"]);
        assert_eq!(c, [Constraint::Length(1), Constraint::Length(8)]);
    }

    #[test]
    fn whole_actions_or_a_count_never_half_of_one() {
        let a: Vec<String> = ["11@(39,64)o0", "12@(0,0)o1", "13@(5,5)o0"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            whole_items(&a, " → ", 80),
            "11@(39,64)o0 → 12@(0,0)o1 → 13@(5,5)o0"
        );
        assert_eq!(whole_items(&a, " → ", 20), "11@(39,64)o0 +2");
        assert_eq!(whole_items(&a, " → ", 5), "+3");
        assert_eq!(title(&["a long one".into(), "short".into()], 6), "short");
    }
}
