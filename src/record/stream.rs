//! Which parcels a run re-plays: a parcel CSV as given, or the parcels one line of a packline log
//! saw (`run --stream LOG.mcap --line K`). The choice, its refusals and the log's half live here;
//! the CLI only maps its flags onto [`StreamChoice::of`].

use std::path::Path;

use super::{RecordError, Stop, parcels_of_line, read_log};
use crate::parcel::Parcel;

/// Where a run's parcels come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamChoice {
    /// A parcel CSV (read by `data`).
    Csv,
    /// The parcels line `K` of an MCAP log decided, in its order.
    LoggedLine(u32),
}

#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    #[error("--line {line} re-runs a line of an MCAP log; {file} is not one")]
    LineOfCsv { file: String, line: u32 },
    #[error("{file}: an MCAP stream needs --line K (which logged line to re-run)")]
    NoLine { file: String },
    #[error("{file}: line {line} has no decisions in this log (lines: {lines:?})")]
    NoSuchLine {
        file: String,
        line: u32,
        lines: Vec<u32>,
    },
    #[error(transparent)]
    Read(#[from] RecordError),
}

/// Whether `path` names an MCAP log (by its extension, as every packline log is named).
pub fn is_log(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

impl StreamChoice {
    /// The stream `path` with `--line` `line`: a log needs a line, a CSV takes none.
    pub fn of(path: &Path, line: Option<u32>) -> Result<Self, StreamError> {
        let file = path.display().to_string();
        match (is_log(path), line) {
            (true, Some(k)) => Ok(StreamChoice::LoggedLine(k)),
            (true, None) => Err(StreamError::NoLine { file }),
            (false, Some(line)) => Err(StreamError::LineOfCsv { file, line }),
            (false, None) => Ok(StreamChoice::Csv),
        }
    }
}

/// The parcels line `line` of the log at `path` decided, and where the log stopped if it was
/// cut off (what was read is re-run).
pub fn logged_line(path: &Path, line: u32) -> Result<(Vec<Parcel>, Option<Stop>), StreamError> {
    let contents = read_log(path)?;
    let parcels = parcels_of_line(&contents, line);
    if parcels.is_empty() {
        let lines: std::collections::BTreeSet<u32> =
            contents.messages.iter().filter_map(|m| m.line()).collect();
        return Err(StreamError::NoSuchLine {
            file: path.display().to_string(),
            line,
            lines: lines.into_iter().collect(),
        });
    }
    Ok((parcels, contents.stopped))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_needs_a_line_and_a_csv_takes_none() {
        let (log, csv) = (Path::new("a.MCAP"), Path::new("s.csv"));
        assert_eq!(
            StreamChoice::of(log, Some(2)).unwrap(),
            StreamChoice::LoggedLine(2)
        );
        assert_eq!(StreamChoice::of(csv, None).unwrap(), StreamChoice::Csv);
        let e = StreamChoice::of(log, None).unwrap_err().to_string();
        assert!(e.contains("a.MCAP") && e.contains("--line K"), "{e}");
        let e = StreamChoice::of(csv, Some(1)).unwrap_err().to_string();
        assert!(e.contains("s.csv") && e.contains("--line 1"), "{e}");
    }
}
