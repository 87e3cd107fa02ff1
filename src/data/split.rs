//! A time-ordered log cut into train, dev and sealed parts, by time and never shuffled.
//!
//! The cut points are chosen on the rows' parcel counts (a row may stand for several identical
//! parcels) and, where the log has timestamps, moved to the nearest change of day, so that no
//! day is split between two parts: a site's days differ (the SKUs of one day's orders come
//! together), and a model chosen on a day it also trained on would be judged on what it saw.
//! A cut stays where the counts put it when no day boundary keeps each part at least half its
//! share (a log of one or two days), and [`Cut::at_day`] says which it was.

use serde::Serialize;

/// One row of the log, as the split sees it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Row {
    /// Parcels the row stands for (0 for a row the reader dropped).
    pub parcels: usize,
    /// The row's day, where the log has a timestamp column (`2022/06/09` of
    /// `"2022/06/09, 00:21:39"`).
    pub day: Option<String>,
}

/// Where one part ends: the index (into the rows) of the first row of the next part.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Cut {
    pub row: usize,
    /// Whether the cut falls at a change of day (else where the parcel counts put it).
    pub at_day: bool,
}

/// The parts' shares of the parcels: train, dev, sealed (each > 0, summing to 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Shares {
    pub train: f64,
    pub dev: f64,
    pub sealed: f64,
}

impl Default for Shares {
    fn default() -> Self {
        Shares {
            train: 0.70,
            dev: 0.15,
            sealed: 0.15,
        }
    }
}

impl std::str::FromStr for Shares {
    type Err = String;
    /// `70/15/15` (percentages of the parcels).
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split('/').collect();
        let nums: Vec<f64> = parts
            .iter()
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("{s:?}: give three percentages, e.g. 70/15/15"))?;
        let [t, d, x] = nums[..] else {
            return Err(format!("{s:?}: give three percentages, e.g. 70/15/15"));
        };
        if [t, d, x].iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(format!("{s:?}: each part needs a share above 0"));
        }
        let sum = t + d + x;
        if (sum - 100.0).abs() > 1e-6 {
            return Err(format!("{s:?}: the shares add up to {sum}, not 100"));
        }
        Ok(Shares {
            train: t / 100.0,
            dev: d / 100.0,
            sealed: x / 100.0,
        })
    }
}

/// The two cuts, train | dev and dev | sealed, or why the log cannot be split.
pub fn cuts(rows: &[Row], shares: Shares) -> Result<[Cut; 2], String> {
    let total: usize = rows.iter().map(|r| r.parcels).sum();
    // Parcels before row i, for every i (prefix sums).
    let mut before = Vec::with_capacity(rows.len() + 1);
    let mut acc = 0usize;
    before.push(0);
    for r in rows {
        acc += r.parcels;
        before.push(acc);
    }
    if rows.len() < 3 || total < 3 {
        return Err(format!(
            "{} rows, {total} parcels: too few to cut into train, dev and sealed",
            rows.len()
        ));
    }
    // The first row at which the prefix reaches `share` of the parcels.
    let row_at = |share: f64| -> usize {
        let target = (share * total as f64).round() as usize;
        before
            .partition_point(|&b| b < target)
            .clamp(1, rows.len() - 1)
    };
    let boundaries: Vec<usize> = (1..rows.len())
        .filter(|&i| match (&rows[i - 1].day, &rows[i].day) {
            (Some(a), Some(b)) => a != b,
            _ => false,
        })
        .collect();
    let place = |share: f64, lo: usize, hi: usize, low_need: usize, high_need: usize| -> Cut {
        let exact = row_at(share);
        // The day boundary nearest the exact cut (in parcels) that leaves both neighbouring
        // parts at least half their share.
        let best = boundaries
            .iter()
            .copied()
            .filter(|&b| b > lo && b < hi)
            .filter(|&b| before[b] - before[lo] >= low_need && before[hi] - before[b] >= high_need)
            .min_by_key(|&b| before[b].abs_diff(before[exact]));
        match best {
            Some(b) => Cut {
                row: b,
                at_day: true,
            },
            None => Cut {
                row: exact,
                at_day: false,
            },
        }
    };
    let half = |s: f64| ((s * total as f64) / 2.0).ceil() as usize;
    let first = place(
        shares.train,
        0,
        rows.len(),
        half(shares.train),
        half(shares.dev + shares.sealed),
    );
    let second = place(
        shares.train + shares.dev,
        first.row,
        rows.len(),
        half(shares.dev),
        half(shares.sealed),
    );
    let second = if second.row <= first.row {
        Cut {
            row: (first.row + 1).min(rows.len() - 1),
            at_day: false,
        }
    } else {
        second
    };
    for (name, lo, hi) in [
        ("train", 0, first.row),
        ("dev", first.row, second.row),
        ("sealed", second.row, rows.len()),
    ] {
        if before[hi] == before[lo] {
            return Err(format!("the {name} part would hold no parcels"));
        }
    }
    Ok([first, second])
}

/// The day of a timestamp as logs write it: the part before the first `,`, space or `T`
/// (`2022/06/09, 00:21:39`, `2022-06-09T00:21:39Z`, `2022-06-09 00:21`). `None` when that part
/// holds no digit (not a timestamp).
pub fn day_of(stamp: &str) -> Option<String> {
    let day = stamp
        .trim()
        .split([',', ' ', 'T'])
        .next()
        .unwrap_or("")
        .trim();
    (day.chars().any(|c| c.is_ascii_digit()) && day.len() >= 6).then(|| day.to_string())
}

/// The column of a header that holds the rows' times, by name: the first whose name holds
/// `time` or `date` (`pick_start_time`, `timestamp`, `scan_time`).
pub fn time_column<'a>(header: impl IntoIterator<Item = &'a str>) -> Option<usize> {
    header.into_iter().position(|h| {
        let h = h.trim().to_ascii_lowercase();
        h.contains("time") || h.contains("date")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(days: &[(&str, usize)]) -> Vec<Row> {
        days.iter()
            .flat_map(|(d, n)| {
                (0..*n).map(|_| Row {
                    parcels: 1,
                    day: (!d.is_empty()).then(|| d.to_string()),
                })
            })
            .collect()
    }

    #[test]
    fn without_days_the_cuts_fall_on_the_parcel_counts() {
        let r = rows(&[("", 100)]);
        let [a, b] = cuts(&r, Shares::default()).unwrap();
        assert_eq!((a.row, a.at_day, b.row, b.at_day), (70, false, 85, false));
    }

    #[test]
    fn a_row_of_many_parcels_counts_as_many() {
        let mut r = rows(&[("", 10)]);
        r[0].parcels = 91; // 100 parcels, 91 in the first row
        let [a, b] = cuts(&r, Shares::default()).unwrap();
        assert_eq!((a.row, b.row), (1, 2));
    }

    #[test]
    fn cuts_move_to_the_nearest_change_of_day() {
        // Ten days of 10 parcels: 70% falls on a boundary, 85% mid-day 9 (moves to 80 or 90).
        let days: Vec<(String, usize)> = (0..10).map(|d| (format!("2022/06/{d:02}"), 10)).collect();
        let days: Vec<(&str, usize)> = days.iter().map(|(d, n)| (d.as_str(), *n)).collect();
        let [a, b] = cuts(&rows(&days), Shares::default()).unwrap();
        assert_eq!((a.row, a.at_day), (70, true));
        assert!(b.at_day && (b.row == 80 || b.row == 90), "{b:?}");
    }

    #[test]
    fn one_long_day_is_cut_where_the_counts_say() {
        let [a, b] = cuts(&rows(&[("2022/06/09", 100)]), Shares::default()).unwrap();
        assert_eq!((a.at_day, b.at_day), (false, false));
        // Two days, 90 and 10: the dev | sealed cut may not leave sealed under half its share.
        let [a, b] = cuts(
            &rows(&[("2022/06/09", 90), ("2022/06/10", 10)]),
            Shares::default(),
        )
        .unwrap();
        assert_eq!((a.row, a.at_day), (70, false));
        assert_eq!((b.row, b.at_day), (90, true));
    }

    #[test]
    fn shares_parse_and_refuse() {
        assert_eq!("70/15/15".parse::<Shares>().unwrap(), Shares::default());
        for bad in ["70/30", "70/15/16", "80/20/0", "a/b/c"] {
            assert!(bad.parse::<Shares>().is_err(), "{bad}");
        }
    }

    #[test]
    fn timestamps_give_days() {
        assert_eq!(
            day_of("2022/06/09, 00:21:39").as_deref(),
            Some("2022/06/09")
        );
        assert_eq!(
            day_of("2022-06-09T00:21:39Z").as_deref(),
            Some("2022-06-09")
        );
        assert_eq!(day_of("E2"), None);
        assert_eq!(
            time_column(["seq", "po_number", "pick_start_time", "material"]),
            Some(2)
        );
        assert_eq!(time_column(["l", "w", "h"]), None);
    }

    #[test]
    fn too_few_rows_is_an_error() {
        assert!(cuts(&rows(&[("", 2)]), Shares::default()).is_err());
    }
}
