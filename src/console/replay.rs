//! The console on a log: the same views, rebuilt from the logged decisions, stepped and sought by
//! decision and by bin, both ways.

use std::io;
use std::time::Duration;

use crossterm::event::{Event as TermEvent, KeyEventKind};

use super::app::{App, Command};
use super::keys::{Action, Screen};
use super::{TerminalGuard, ui};
use crate::line::LineView;
#[cfg(test)]
use crate::line::Mode;
use crate::line::{BinSummary, DecisionRecord};
use crate::packing::{Bin, BinSpec};
use crate::parcel::Parcel;
use crate::record::{Gap, LogContents, Topic};

/// One logged line: its decisions and closed bins, with their log times.
pub struct LoggedLine {
    pub id: u32,
    pub decisions: Vec<(u64, DecisionRecord)>,
    pub bins: Vec<(u64, BinSummary)>,
    /// Its shift alarms, raised and cleared, in order.
    pub alarms: Vec<crate::line::ShiftAlarm>,
}

/// A log ready to replay.
pub struct ReplayLog {
    pub spec: BinSpec,
    pub lines: Vec<LoggedLine>,
    /// The log's lost stretches: the messages missing from its numbering, between the log
    /// times of the messages read around them ([`crate::record::gaps`]).
    pub losses: Vec<Gap>,
    /// Its lines packed the same parcels (the console's `--same-stream`, in the log's
    /// configuration): the A/B is paired.
    pub same_stream: bool,
}

impl ReplayLog {
    pub fn from_contents(c: &LogContents) -> Self {
        let same_stream = c
            .config()
            .is_some_and(|v| v["same_stream"].as_bool() == Some(true));
        let spec = c
            .config()
            .and_then(|v| {
                let b = v["bin"].as_array()?.clone();
                Some(BinSpec {
                    l: b.first()?.as_u64()? as u16,
                    w: b.get(1)?.as_u64()? as u16,
                    h: b.get(2)?.as_u64()? as u16,
                })
            })
            .filter(|b| {
                // A bin the log's configuration names must be one we could pack (not a
                // damaged or made-up 65535 × 65535 one).
                !b.as_array().contains(&0)
                    && crate::packing::PackConfig::for_bin(*b).validate().is_ok()
            })
            .unwrap_or(BinSpec::JD_CAGE);
        let mut ids: Vec<u32> = c.messages.iter().filter_map(|m| m.line()).collect();
        ids.sort_unstable();
        ids.dedup();
        let lines = ids
            .into_iter()
            .map(|id| {
                let mine = c.messages.iter().filter(|m| m.line() == Some(id));
                let mut decisions = Vec::new();
                let mut bins = Vec::new();
                let mut alarms = Vec::new();
                for m in mine {
                    match m.kind() {
                        Some(Topic::Decision) => {
                            if let Ok(d) = serde_json::from_slice::<DecisionRecord>(&m.data) {
                                decisions.push((m.log_time, d));
                            }
                        }
                        Some(Topic::Bin) => {
                            if let Ok(b) = serde_json::from_slice::<BinSummary>(&m.data) {
                                bins.push((m.log_time, b));
                            }
                        }
                        Some(Topic::Alarm) => {
                            if let Ok(a) = serde_json::from_slice(&m.data) {
                                alarms.push(a);
                            }
                        }
                        _ => {}
                    }
                }
                LoggedLine {
                    id,
                    decisions,
                    bins,
                    alarms,
                }
            })
            .filter(|l| !l.decisions.is_empty())
            .collect();
        ReplayLog {
            spec,
            lines,
            same_stream,
            losses: crate::record::gaps(c),
        }
    }

    /// The note of a view whose bin may lack placements: a lost stretch of the log after the
    /// line's previous bin and before this decision.
    fn loss_note(&self, line: &LoggedLine, k: usize) -> Option<String> {
        let (t, rec) = &line.decisions[k];
        let since = line.decisions[..k]
            .iter()
            .rev()
            .find(|(_, d)| d.bin != rec.bin)
            .map_or(0, |(bt, _)| *bt);
        let lost: Vec<&Gap> = self
            .losses
            .iter()
            .filter(|g| g.after_ns.unwrap_or(0) < *t && g.before_ns.is_none_or(|b| b > since))
            .collect();
        let first = lost.first()?;
        let n: usize = lost.iter().map(|g| g.missing.len()).sum();
        let end = lost.last().and_then(|g| g.before_ns).unwrap_or(*t);
        let from = first
            .after_ns
            .map_or("the log's start".to_string(), crate::record::utc);
        Some(format!(
            "the log lost {n} messages between {from} and {}: this bin may lack placements",
            crate::record::utc(end.min(*t))
        ))
    }

    /// The view of line `li` just after its decision `k`.
    pub fn view(&self, li: usize, k: usize) -> Option<LineView> {
        let line = self.lines.get(li)?;
        let (t, rec) = line.decisions.get(k)?;
        let mut bin = Bin::new(self.spec);
        for (_, d) in line.decisions[..=k]
            .iter()
            .filter(|(_, d)| d.bin == rec.bin)
        {
            if let Some(p) = d.placement {
                let parcel = Parcel::new(d.parcel.seq, d.parcel.dims);
                // The logged placement was valid when it was made; rebuild the same bin, but
                // only from placements that fit it (a log may come from anywhere).
                let fits = p.dx > 0
                    && p.dy > 0
                    && p.dz > 0
                    && p.x as u32 + p.dx as u32 <= self.spec.l as u32
                    && p.y as u32 + p.dy as u32 <= self.spec.w as u32
                    && p.z as u32 + p.dz as u32 <= self.spec.h as u32;
                if fits {
                    bin.place(&parcel, &p);
                }
            }
        }
        let mut tally = crate::line::Tally::default();
        line.bins
            .iter()
            .filter(|(bt, _)| bt <= t)
            .for_each(|(_, b)| tally.close(b));
        Some(LineView {
            id: line.id,
            name: format!("line {}", line.id),
            mode: rec.mode,
            planner: rec.planner.clone(),
            bin: self.spec,
            bin_index: rec.bin,
            heights: bin.heights().to_vec(),
            last: rec.placement,
            queue: rec.queue.clone(),
            alpha: rec.decision.explanation.alpha.clone(),
            decision: Some(rec.decision.clone()),
            decided: Some(rec.parcel.clone()),
            utilization: rec.utilization,
            closed: tally.closed.into_iter().collect(),
            totals: tally.totals,
            ms: rec.ms,
            behind: false,
            steps: rec.step,
            finished: false,
            behind_feed: 0,
            switched_by: None,
            shift_alarm: line
                .alarms
                .iter()
                .rfind(|a| a.step <= rec.step)
                .and_then(|a| a.on.then_some(a.step)),
            note: self.loss_note(line, k),
        })
    }

    /// The status bar's position: decision k of the line, its bin, when it was logged (UTC)
    /// and whether the replay plays.
    pub fn position(&self, li: usize, k: usize, app: &App) -> String {
        let line = self.lines.get(li);
        let total = line.map_or(0, |l| l.decisions.len());
        let d = line.and_then(|l| l.decisions.get(k));
        let state = if app.paused {
            "stopped".to_string()
        } else {
            format!("PLAYING ×{} log time", app.speed)
        };
        format!(
            "replay: decision {}/{} · bin {} · {} · {state}",
            if total == 0 { 0 } else { k + 1 },
            total,
            d.map_or(0, |d| d.1.bin),
            d.map_or_else(|| "–".to_string(), |d| crate::record::utc(d.0)),
        )
    }

    /// How long the replay waits after decision `k` of line `li` before the next, at `speed`:
    /// the log's own time between them (×1 plays at the line's pace), at most [`MAX_PAUSE`]
    /// (a line that stood for an hour replays its pause in seconds) and at least
    /// [`MIN_STEP`] (a log written faster than a screen shows still steps visibly).
    pub fn pause(&self, li: usize, k: usize, speed: f64) -> Duration {
        let d = self.lines.get(li).map(|l| &l.decisions);
        let gap_ns = d
            .and_then(|d| Some(d.get(k + 1)?.0.saturating_sub(d.get(k)?.0)))
            .unwrap_or(0);
        Duration::from_secs_f64(gap_ns as f64 / 1e9 / speed.max(1e-3)).clamp(MIN_STEP, MAX_PAUSE)
    }

    /// Where replay step `step` (a replay key's action) goes from decision `k` of line `li`.
    pub fn step(&self, li: usize, k: usize, step: Action) -> usize {
        let total = self.lines.get(li).map_or(0, |l| l.decisions.len());
        if total == 0 {
            return k;
        }
        match step {
            Action::Forward => (k + 1).min(total - 1),
            Action::Back => k.saturating_sub(1),
            Action::NextBin => self.bin_step(li, k, true),
            Action::PrevBin => self.bin_step(li, k, false),
            Action::First => 0,
            Action::Last => total - 1,
            _ => k,
        }
    }

    /// The first decision of the next (or previous) bin after decision `k`.
    pub fn bin_step(&self, li: usize, k: usize, forward: bool) -> usize {
        let Some(line) = self.lines.get(li) else {
            return k;
        };
        let d = &line.decisions;
        let b = d[k].1.bin;
        if forward {
            d.iter().position(|(_, x)| x.bin > b).unwrap_or(d.len() - 1)
        } else {
            let prev = d.iter().rposition(|(_, x)| x.bin < b);
            match prev {
                Some(i) => {
                    let pb = d[i].1.bin;
                    d.iter().position(|(_, x)| x.bin == pb).unwrap_or(0)
                }
                None => 0,
            }
        }
    }
}

/// The longest the replay waits between two decisions, whatever the log's clock says.
pub const MAX_PAUSE: Duration = Duration::from_secs(5);
/// The shortest: a screen redrawn faster shows nothing more.
pub const MIN_STEP: Duration = Duration::from_millis(20);

/// Replays `log` in the console until the operator quits.
pub fn run(
    log: ReplayLog,
    theme: super::theme::Theme,
    color: super::theme::ColorMode,
    themes: Vec<super::theme::Theme>,
    stop: Option<&'static std::sync::atomic::AtomicBool>,
) -> io::Result<()> {
    let names: Vec<String> = log.lines.iter().map(|l| format!("line {}", l.id)).collect();
    let mut app = App::new(names);
    app.set_theme(theme, color);
    app.themes = themes;
    app.screen = Screen::Replay;
    app.paired = log.same_stream;
    let mut pos: Vec<usize> = vec![0; log.lines.len()];
    for (i, _) in log.lines.iter().enumerate() {
        if let Some(v) = log.view(i, 0) {
            app.update(v);
        }
    }
    // A replay starts stopped; space plays it on the log's own clock times the speed.
    app.paused = true;
    let _guard = TerminalGuard::enter()?;
    let mut terminal = super::screen()?;
    let mut input = super::Input::start(stop);
    let mut last_step = std::time::Instant::now();
    loop {
        let li = app.selected;
        let total = log.lines.get(li).map(|l| l.decisions.len()).unwrap_or(0);
        app.replay = Some(log.position(li, pos.get(li).copied().unwrap_or(0), &app));
        if let Err(e) = terminal.draw(|f| ui::draw(f, &app)) {
            return if super::detach_if_hung_up() {
                Ok(())
            } else {
                Err(e)
            };
        }
        let period = log.pause(li, pos.get(li).copied().unwrap_or(0), app.speed);
        let wait = if app.paused {
            Duration::from_millis(500)
        } else {
            period.saturating_sub(last_step.elapsed())
        };
        let Ok(event) = input.next(wait) else {
            return Ok(());
        };
        let Some(event) = event else {
            if !app.paused && total > 0 {
                last_step = std::time::Instant::now();
                if pos[li] + 1 >= total {
                    app.paused = true;
                } else {
                    pos[li] += 1;
                    if let Some(v) = log.view(li, pos[li]) {
                        app.update(v);
                    }
                }
            }
            continue;
        };
        let cmds = match event {
            TermEvent::Key(k) if k.kind == KeyEventKind::Press => app.key(k),
            TermEvent::Mouse(m) => app.mouse(m),
            _ => continue,
        };
        let li = app.selected;
        let before = pos.get(li).copied();
        for cmd in cmds {
            match cmd {
                Command::Quit => return Ok(()),
                Command::Replay(step) if total > 0 => pos[li] = log.step(li, pos[li], step),
                Command::Redraw => terminal.clear()?,
                Command::Mouse(on) => super::mouse(on)?,
                _ => {}
            }
        }
        if pos.get(li).copied() != before
            && let Some(v) = log.view(li, pos[li])
        {
            app.update(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_log_replays_forwards_and_back() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("sample-logs/jd-policy-then-mpc.mcap");
        let log = ReplayLog::from_contents(&crate::record::read_log(&path).unwrap());
        assert_eq!(log.lines.len(), 1);
        let n = log.lines[0].decisions.len();
        assert_eq!(n, 300);
        let v = log.view(0, 10).unwrap();
        assert_eq!(v.steps, 10);
        assert!((Bin::new(log.spec).utilization() - 0.0).abs() < 1e-12);
        assert!(v.heights.iter().any(|&h| h > 0));
        // ×1 plays on the log's clock (a decision every 4 s there), ×8 eight times as fast;
        // the last decision has no next one and waits the least.
        let d = &log.lines[0].decisions;
        let gap = Duration::from_nanos(d[11].0 - d[10].0);
        assert_eq!(gap, Duration::from_secs(4));
        assert_eq!(log.pause(0, 10, 1.0), gap);
        assert_eq!(log.pause(0, 10, 8.0), gap / 8);
        assert_eq!(log.pause(0, 10, 1.0 / 16.0), MAX_PAUSE);
        assert_eq!(log.pause(0, n - 1, 1.0), MIN_STEP);
        // The mode switch is visible at step 150.
        assert_eq!(log.view(0, 149).unwrap().mode, Mode::Prod);
        assert_eq!(log.view(0, 150).unwrap().mode, Mode::Mpc);
        // Seek by bin both ways.
        let next = log.bin_step(0, 0, true);
        assert!(log.lines[0].decisions[next].1.bin == 1);
        assert_eq!(log.bin_step(0, next, false), 0);
        // The rebuilt bin matches the logged utilization.
        for k in [0, 57, 150, 299] {
            let v = log.view(0, k).unwrap();
            let filled: f64 = v.utilization;
            let rebuilt = {
                let line = &log.lines[0];
                let b = line.decisions[k].1.bin;
                line.decisions[..=k]
                    .iter()
                    .filter(|(_, d)| d.bin == b)
                    .map(|(_, d)| d.parcel.dims.volume())
                    .sum::<u64>() as f64
                    / log.spec.volume() as f64
            };
            assert!((filled - rebuilt).abs() < 1e-9, "decision {k}");
        }
    }

    /// A damaged chunk's decisions are gone: the views of the bins they belonged to say so, the
    /// bins before the loss do not.
    #[test]
    fn a_damaged_log_marks_the_bins_after_its_loss() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sample-logs/jd-mpc.mcap");
        let mut b = std::fs::read(&path).unwrap();
        let whole =
            ReplayLog::from_contents(&crate::record::read_bytes(&b, "whole".into()).unwrap());
        assert!(whole.losses.is_empty());
        assert!(
            (0..whole.lines[0].decisions.len()).all(|k| whole.view(0, k).unwrap().note.is_none())
        );
        let at = crate::record::scan::tests::middle_of_a_middle_chunk(&b);
        b[at] ^= 0x36;
        let c = crate::record::read_bytes(&b, "damaged".into()).unwrap();
        assert!(!c.damaged.is_empty());
        let log = ReplayLog::from_contents(&c);
        assert_eq!(log.losses.len(), 1, "{:?}", log.losses);
        let lost = &log.losses[0];
        assert!(!lost.missing.is_empty());
        let d = &log.lines[0].decisions;
        let after = d
            .iter()
            .position(|(t, _)| *t > lost.after_ns.unwrap())
            .unwrap();
        let note = log
            .view(0, after)
            .unwrap()
            .note
            .expect("the bin after the loss is marked");
        assert!(
            note.contains(&format!("lost {} messages", lost.missing.len())),
            "{note}"
        );
        assert!(
            log.view(0, 0).unwrap().note.is_none(),
            "a bin before the loss is not"
        );
    }

    /// The replay's keys go through `App::key` and the key table, as the replay loop sends them.
    #[test]
    fn replay_keys_go_through_app_key() {
        use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("sample-logs/jd-policy-then-mpc.mcap");
        let log = ReplayLog::from_contents(&crate::record::read_log(&path).unwrap());
        let mut app = App::new(vec!["line 1".into()]);
        app.screen = Screen::Replay;
        let mut pos = 0;
        let mut press = |app: &mut App, code: KeyCode| {
            for cmd in app.key(KeyEvent::new(code, KeyModifiers::NONE)) {
                match cmd {
                    Command::Replay(step) => pos = log.step(0, pos, step),
                    other => panic!("a replay key sent {other:?}"),
                }
            }
            pos
        };
        assert_eq!(press(&mut app, KeyCode::Char('.')), 1);
        assert_eq!(press(&mut app, KeyCode::Char('.')), 2);
        assert_eq!(press(&mut app, KeyCode::Char(',')), 1);
        let next_bin = log.bin_step(0, 1, true);
        assert_eq!(press(&mut app, KeyCode::Char('>')), next_bin);
        assert_eq!(press(&mut app, KeyCode::Char('<')), 0);
        assert_eq!(press(&mut app, KeyCode::End), 299);
        assert_eq!(press(&mut app, KeyCode::Home), 0);
        // Keys of the live screen do nothing in a replay: no mode switch.
        assert_eq!(press(&mut app, KeyCode::Char('m')), 0);
        assert!(app.confirm.is_none());
        // Space plays (the loop steps while not paused) and + speeds it up.
        app.paused = true;
        assert!(
            app.key(KeyEvent::new(KeyCode::Char(' '), KeyModifiers::NONE))
                .iter()
                .all(|c| matches!(c, Command::ToAll(_)))
        );
        assert!(!app.paused);
        app.key(KeyEvent::new(KeyCode::Char('+'), KeyModifiers::NONE));
        assert_eq!(app.speed, 2.0);
        assert!(log.position(0, 0, &app).contains("PLAYING ×2"));
        // `?` opens the replay's help and closes it; `q` quits from the help as anywhere.
        assert!(
            app.key(KeyEvent::new(KeyCode::Char('?'), KeyModifiers::NONE))
                .is_empty()
        );
        assert!(app.help);
        assert!(
            app.key(KeyEvent::new(KeyCode::Char('?'), KeyModifiers::NONE))
                .is_empty()
        );
        assert!(!app.help);
        app.key(KeyEvent::new(KeyCode::Char('?'), KeyModifiers::NONE));
        assert_eq!(
            app.key(KeyEvent::new(KeyCode::Char('q'), KeyModifiers::NONE)),
            vec![Command::Quit]
        );
    }
}
