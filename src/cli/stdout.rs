//! What a command prints on stdout, written so that a full disk or a closed pipe is a named
//! error, not a panic: `println!` panics when stdout cannot be written (`> /dev/full`), and
//! exits 101 with a backtrace.

use std::io::Write;

use anyhow::{Context, Result};

/// Writes `text` to stdout and flushes it. A reader that went away (`| head`) ends the output
/// quietly: what it wanted it got.
pub(crate) fn print(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("writing to stdout"),
    }
}

/// [`print`] with a newline.
pub(crate) fn println(text: &str) -> Result<()> {
    print(&format!("{text}\n"))
}
