//! Progress of a long command on stderr (indicatif), shown only when stderr is a terminal, so
//! logs and pipes get the plain output alone.

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// A bar over `total` runs that the library counts in an [`AtomicUsize`]: done, total, rate and
/// ETA, redrawn from a thread of its own; it finishes when dropped.
pub(crate) struct Runs {
    done: Arc<AtomicUsize>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Runs {
    /// `None` when stderr is not a terminal (nothing is drawn and nothing counted).
    pub(crate) fn start(total: usize, what: &str) -> Option<Runs> {
        if !std::io::stderr().is_terminal() {
            return None;
        }
        let done = Arc::new(AtomicUsize::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} {msg} · {per_sec} · ETA {eta}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        bar.set_message(what.to_string());
        let (d, s) = (done.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                bar.set_position(d.load(Ordering::Relaxed) as u64);
                std::thread::sleep(Duration::from_millis(200));
            }
            bar.set_position(d.load(Ordering::Relaxed) as u64);
            bar.finish();
        });
        Some(Runs {
            done,
            stop,
            thread: Some(thread),
        })
    }

    /// The counter the library advances.
    pub(crate) fn counter(&self) -> Arc<AtomicUsize> {
        self.done.clone()
    }
}

impl Drop for Runs {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
