use super::*;
use crate::console::replay::ReplayLog;

/// The replay screen of sample log `name` at decision `k` (0-based), with the status-bar
/// position `position`; wall times fixed, as they vary run to run.
fn replay_app(name: &str, k: usize, position: &str) -> App {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sample-logs")
        .join(name);
    let log = ReplayLog::from_contents(&crate::record::read_log(&path).unwrap());
    let mut app = App::new(vec!["line 1".into()]);
    app.color = false;
    let mut v = log.view(0, k).unwrap();
    v.ms = 0.5;
    v.closed.iter_mut().for_each(|c| c.ms_median = 0.5);
    app.update(v);
    app.updated.iter_mut().for_each(|u| *u = None);
    // Their wall-clock times differ run to run.
    app.events.clear();
    app.replay = Some(position.into());
    app.screen = Screen::Replay;
    app
}

#[test]
fn replay_step() {
    // One step forward from the first decision, as `.` does.
    let app = replay_app("pct-policy.mcap", 1, "replay: decision 2/300 · bin 0");
    let text = super::tests::screen(&app, 120, 40);
    insta::assert_snapshot!(text);
}

/// The replay screen at every size: values whole and the position always shown.
#[test]
fn replay_at_every_size() {
    let position = "replay: decision 41/150 · bin 0 · 2026-12-16 09:00:00.000 UTC";
    let app = replay_app("jd-mpc.mcap", 40, position);
    for (w, h) in [(80u16, 24u16), (100, 30), (120, 40), (200, 60)] {
        let text = super::tests::screen(&app, w, h);
        assert!(text.contains("decision 41/150"), "{w}x{h}:\n{text}");
        let v = app.views[0].as_ref().unwrap();
        for q in &v.queue {
            let dims = format!("{}×{}×{}", q.dims.l, q.dims.w, q.dims.h);
            assert!(text.contains(&dims), "{w}x{h}: {dims} cut:\n{text}");
        }
        insta::assert_snapshot!(format!("replay_{w}x{h}"), text);
    }
}

#[test]
fn a_long_recording_path_gives_way_to_its_file_name() {
    let mut app = App::new(vec!["line 1".into()]);
    app.color = false;
    app.source =
        Some("REC /var/lib/packline/recordings/2026-12-16/line-controller-7/demo.mcap".into());
    let text = super::tests::screen(&app, 80, 24);
    let last = text.lines().last().unwrap();
    assert!(last.contains("REC demo.mcap"), "{last}");
    assert!(last.starts_with("simulated ×1"), "{last}");
    assert!(last.ends_with("? help · q quit"), "{last}");
}

/// `inspect` and the replay's A/B count one log's bins alike: the bin packed across the switch
/// is mixed in both, the end-of-stream bin is cut short in both, and neither counts it for MPC.
#[test]
fn the_replay_and_inspect_count_the_same_bins() {
    use crate::line::{Mode, ab};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sample-logs")
        .join("jd-policy-then-mpc.mcap");
    let contents = crate::record::read_log(&path).unwrap();
    let log = ReplayLog::from_contents(&contents);
    let end = log.view(0, 299).unwrap();
    let summary = crate::record::LineSummary::of(&contents, 1);
    let lines = [&end.closed[..]];
    for mode in [Mode::Prod, Mode::Mpc] {
        assert_eq!(
            ab::mode_summary(&lines, mode).bins,
            summary.mode(mode).bins,
            "{mode:?}"
        );
    }
    assert_eq!(ab::left_out(&lines), (1, 1));
    assert_eq!(summary.mode(Mode::Prod).bins, 6);
    assert_eq!(summary.mode(Mode::Mpc).bins, 0);
    let text = crate::record::inspect(&contents).0;
    assert!(
        text.contains("line 1 mixed, counted for neither mode: bin 6"),
        "{text}"
    );
    assert!(!text.contains("line 1 MPC:"), "{text}");
}
