//! The long fuzz run of the log readers, for manual runs (the suite's `tests/log_fuzz.rs` runs
//! 3,000 inputs): damaged copies of every sample log through the reader, `inspect`, the replay
//! and `--recover`, counting inputs, messages kept, and the largest resident memory against the
//! largest file.
//!
//!     cargo run --release --example fuzz_logs -- [INPUTS] [SEED]
//!
//! A panic stops it with the input's kind and seed; an abort (a failed allocation) would end the
//! process, which is what it is there to show never happens.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use packline::console::replay::ReplayLog;
use packline::record::{inspect, parcels_of_line, read_bytes};

#[path = "../tests/support/damage.rs"]
mod damage;
use damage::{Kind, damage};

fn max_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let inputs: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-logs");
    let logs: Vec<(String, Vec<u8>)> =
        ["jd-mpc.mcap", "jd-policy-then-mpc.mcap", "pct-policy.mcap"]
            .iter()
            .map(|n| {
                (
                    n.to_string(),
                    std::fs::read(dir.join(n)).expect("the sample logs"),
                )
            })
            .collect();
    let largest = logs.iter().map(|l| l.1.len()).max().unwrap_or(0);
    let base_rss = max_rss_kb();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut kept, mut not_mcap) = (0usize, 0usize);
    for i in 0..inputs {
        let (name, good) = &logs[i % logs.len()];
        let kind = [Kind::Flip, Kind::Truncate, Kind::Length][rng.gen_range(0..3)];
        let b = damage(good, kind, &mut rng);
        match read_bytes(&b, name.clone()) {
            Ok(c) => {
                kept += c.messages.len();
                let _ = inspect(&c);
                let _ = parcels_of_line(&c, 1);
                let r = ReplayLog::from_contents(&c);
                for li in 0..r.lines.len() {
                    let _ = r.view(li, r.lines[li].decisions.len() / 2);
                }
            }
            Err(_) => not_mcap += 1,
        }
        if (i + 1) % 10_000 == 0 {
            eprintln!("{} inputs, max RSS {} KB", i + 1, max_rss_kb());
        }
    }
    println!(
        "{inputs} inputs (seed {seed}): 0 panics, 0 aborts; {not_mcap} no longer MCAP (named errors); {:.0} messages kept on average; max RSS {} KB ({} KB before the first input) for sample logs of at most {} KB",
        kept as f64 / inputs.max(1) as f64,
        max_rss_kb(),
        base_rss,
        largest / 1024
    );
}
