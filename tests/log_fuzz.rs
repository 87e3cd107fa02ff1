//! Damaged logs through every reader: seeded single-byte flips, truncations and corrupted
//! lengths of each sample log, read as `inspect`, `inspect --recover`, `run --stream LOG` and
//! the replay read them. No input may panic or abort, and nothing damaged may be kept: every
//! message read from a damaged copy is a message of the original, byte for byte.
//! (`examples/fuzz_logs.rs` runs the same for as long as you like.)

use std::collections::HashMap;
use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[path = "support/damage.rs"]
mod damage;
use damage::{Kind, damage};

mod common;

use packline::console::replay::ReplayLog;
use packline::record::{inspect, parcels_of_line, read_bytes, recover};

fn sample(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("sample-logs")
            .join(name),
    )
    .unwrap()
}

/// The original's messages by (topic, log time): their data.
type Original = HashMap<(String, u64), Vec<Vec<u8>>>;

/// The sample logs every test here damages.
const SAMPLES: [&str; 3] = ["jd-mpc.mcap", "jd-policy-then-mpc.mcap", "pct-policy.mcap"];

/// The messages of a whole log, by (topic, log time).
fn original_of(whole: &packline::record::LogContents) -> Original {
    let mut original: Original = HashMap::new();
    for m in &whole.messages {
        original
            .entry((m.topic.clone(), m.log_time))
            .or_default()
            .push(m.data.clone());
    }
    original
}

/// Reads one damaged copy as `inspect` and `run --stream` do, and with `full` also as the replay
/// and `--recover` do (the slow ways, for one copy in ten); returns the messages kept.
fn read_every_way(bytes: &[u8], dir: &Path, original: &Original, full: bool) -> usize {
    let Ok(c) = read_bytes(bytes, "damaged.mcap".into()) else {
        return 0; // not MCAP any more (the magic was hit): a named error
    };
    for m in &c.messages {
        let same = original
            .get(&(m.topic.clone(), m.log_time))
            .is_some_and(|datas| datas.contains(&m.data));
        assert!(
            same,
            "a damaged message was kept: {} at {}",
            m.topic, m.log_time
        );
    }
    let (text, _) = inspect(&c);
    assert!(text.contains("damaged.mcap"));
    let _ = parcels_of_line(&c, 1);
    if !full {
        return c.messages.len();
    }
    let replay = ReplayLog::from_contents(&c);
    for (li, l) in replay.lines.iter().enumerate() {
        for k in [
            0,
            l.decisions.len() / 2,
            l.decisions.len().saturating_sub(1),
        ] {
            let _ = replay.view(li, k);
            let _ = replay.bin_step(li, k, true);
            let _ = replay.bin_step(li, k, false);
        }
    }
    let out = dir.join("recovered.mcap");
    let n = recover(&c, &out).expect("a recovered copy is written");
    let back = packline::record::read_log(&out).unwrap();
    assert!(back.complete && back.messages.len() == n);
    c.messages.len()
}

#[test]
fn thousands_of_damaged_logs_read_without_a_panic_and_keep_nothing_damaged() {
    let dir = tempfile::tempdir().unwrap();
    let mut inputs = 0;
    for name in SAMPLES {
        let good = sample(name);
        let whole = read_bytes(&good, name.into()).unwrap();
        assert!(whole.complete, "{name} is whole");
        let original = original_of(&whole);
        let mut rng = ChaCha8Rng::seed_from_u64(name.len() as u64);
        let mut kept = 0usize;
        let mut copies = 0usize;
        for (kind, n) in [
            (Kind::Flip, 700),
            (Kind::Truncate, 150),
            (Kind::Length, 150),
        ] {
            for _ in 0..n {
                let b = damage(&good, kind, &mut rng);
                kept += read_every_way(&b, dir.path(), &original, copies.is_multiple_of(10));
                copies += 1;
            }
        }
        inputs += copies;
        // On average a damaged copy keeps most of the log.
        let mean = kept as f64 / copies as f64;
        assert!(
            mean > whole.messages.len() as f64 * 0.5,
            "{name}: {mean:.0} of {} messages kept on average",
            whole.messages.len()
        );
    }
    assert_eq!(inputs, 3000);
}

/// 100 single-byte flips of the sample logs: on every copy our reader (and so `--recover`)
/// keeps at least as many intact messages as the reference Python reader gets at its best, and
/// nothing damaged. Prints the totals (`--nocapture`).
#[test]
fn damaged_copies_keep_at_least_what_the_python_reader_gets() {
    let dir = tempfile::tempdir().unwrap();
    let python = common::python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_mcap.py");
    let (mut ours_total, mut theirs_total, mut copies) = (0usize, 0usize, 0usize);
    for name in SAMPLES {
        let good = sample(name);
        let whole = read_bytes(&good, name.into()).unwrap();
        let original = original_of(&whole);
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + name.len() as u64);
        let n = if name == "pct-policy.mcap" { 34 } else { 33 };
        for i in 0..n {
            let b = damage(&good, Kind::Flip, &mut rng);
            let path = dir.path().join(format!("{i}-{name}"));
            std::fs::write(&path, &b).unwrap();
            let ours = read_every_way(&b, dir.path(), &original, true);
            let out = std::process::Command::new(&python)
                .arg(&script)
                .arg("--best")
                .arg(&path)
                .output()
                .expect("python runs");
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let theirs = v["messages"].as_u64().unwrap() as usize;
            assert!(
                ours >= theirs,
                "{}: we kept {ours} messages, the Python reader {theirs}",
                path.display()
            );
            ours_total += ours;
            theirs_total += theirs;
            copies += 1;
        }
    }
    assert_eq!(copies, 100);
    eprintln!(
        "100 damaged copies: packline kept {ours_total} intact messages, the Python reader {theirs_total}; 0 damaged kept"
    );
}
