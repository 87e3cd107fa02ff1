//! A site's lines at a glance, headless: `packline site status` (one row per line of every
//! controller, then exit) and `packline site watch` (a row each time a line's row changes).
//!
//! Each controller is one `packline serve`, reached on its own connection (`hello` with the
//! token if given, then `watch`); a controller that cannot be reached is one row `down`, the
//! rest are still shown. The rows come from the services' views, which are bounded (the last
//! 64 closed bins and totals), so a site of many long-running lines costs what its lines do
//! now, not their history.

use std::time::{Duration, Instant};

use serde::Serialize;

use super::{Client, Message, refusal, request};
use crate::line::{LineView, Mode, ab};

/// A controller of the site: its name (`dock-3`) and address.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Controller {
    pub name: String,
    pub addr: String,
}

impl std::str::FromStr for Controller {
    type Err = String;
    /// `NAME=ADDR`, or `ADDR` (named by itself).
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, addr) = match s.split_once('=') {
            Some((n, a)) if !n.is_empty() && !a.is_empty() => (n, a),
            Some(_) => return Err(format!("`{s}`: expected NAME=ADDR or ADDR")),
            None => (s, s),
        };
        if let Some(bad) = name.chars().find(|c| *c == '/' || c.is_whitespace()) {
            return Err(format!(
                "`{name}`: a service's name may not hold `{bad}` (its lines are shown as NAME/K)"
            ));
        }
        let Some((host, port)) = addr.rsplit_once(':') else {
            return Err(format!("`{addr}`: expected HOST:PORT"));
        };
        if host.is_empty() || !matches!(port.parse::<u16>(), Ok(p) if p > 0) {
            return Err(format!(
                "`{addr}`: expected HOST:PORT with a port from 1 to 65535"
            ));
        }
        Ok(Controller {
            name: name.to_string(),
            addr: addr.to_string(),
        })
    }
}

/// One line of the site, as the overview shows it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LineRow {
    pub controller: String,
    /// `controller/line`.
    pub line: String,
    /// `up`, or `down: why` (then the fields below are absent).
    pub state: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<Mode>,
    /// Closed bins in the line's current mode (bins of the other mode and mixed ones are not
    /// counted: the row's utilization is this mode's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bins: Option<u32>,
    /// Mean utilization of the line's recent closed bins that count for its mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub utilization: Option<f64>,
    /// Mean familiarity α of the line's queue.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub familiarity: Option<f64>,
    /// The shift alarm is on, since this decision.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shift_alarm: Option<u64>,
    /// Its last decision ran past the line's budget.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub late: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
}

impl LineRow {
    pub fn of(controller: &str, v: &LineView) -> Self {
        let s = ab::mode_summary(&[&v.closed], v.mode);
        let alpha =
            (!v.alpha.is_empty()).then(|| v.alpha.iter().sum::<f64>() / v.alpha.len() as f64);
        LineRow {
            controller: controller.to_string(),
            line: format!("{controller}/{}", v.id),
            state: "up".into(),
            mode: Some(v.mode),
            // The bins and the utilization of one mode, the line's current one (after a switch
            // the other mode's bins are the A/B's, not this row's).
            bins: Some(match v.mode {
                Mode::Prod => v.totals.prod,
                Mode::Mpc => v.totals.mpc,
            }),
            utilization: (s.bins > 0).then_some(s.utilization),
            familiarity: alpha,
            shift_alarm: v.shift_alarm,
            late: Some(v.behind),
            steps: Some(v.steps),
        }
    }

    pub fn down(controller: &str, why: &str) -> Self {
        LineRow {
            controller: controller.to_string(),
            line: format!("{controller}/*"),
            state: format!("down: {why}"),
            ..LineRow::default()
        }
    }

    /// Whether the row says something new against `before`: its state, mode, bins (and so its
    /// utilization), alarm or lateness. The step count and the queue's familiarity move with
    /// every decision, so `site watch` does not print a row for them alone.
    pub fn news_since(&self, before: &LineRow) -> bool {
        (
            &self.state,
            self.mode,
            self.bins,
            self.shift_alarm,
            self.late,
        ) != (
            &before.state,
            before.mode,
            before.bins,
            before.shift_alarm,
            before.late,
        )
    }

    /// The row as text, in the columns of [`header`].
    pub fn text(&self) -> String {
        let f = |x: Option<f64>| x.map_or("–".to_string(), |x| format!("{x:.3}"));
        format!(
            "{:<24} {:<5} {:>6} {:>7} {:>6} {:<14} {:<5} {}",
            self.line,
            self.mode.map_or("–", |m| m.label()),
            self.bins.map_or("–".to_string(), |b| b.to_string()),
            f(self.utilization),
            f(self.familiarity),
            self.shift_alarm
                .map_or("–".to_string(), |s| format!("SHIFT since {s}")),
            match self.late {
                Some(true) => "late",
                Some(false) => "ok",
                None => "–",
            },
            self.state
        )
    }
}

/// The column names of [`LineRow::text`].
pub fn header() -> String {
    format!(
        "{:<24} {:<5} {:>6} {:>7} {:>6} {:<14} {:<5} {}",
        "line", "mode", "bins", "util", "alpha", "shift alarm", "plans", "state"
    )
}

/// Connects to `c` and says `hello` and `watch`: the client and the lines it serves.
async fn attach(c: &Controller, token: Option<&str>) -> std::io::Result<(Client, Vec<u32>)> {
    let mut client = Client::connect(&c.addr, token).await?;
    let v = client.call(&request::watch()).await?;
    if v["type"] == "error" {
        return Err(refusal("watch", &v));
    }
    let ids = v["lines"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|l| l["id"].as_u64())
                .map(|i| i as u32)
                .collect()
        })
        .unwrap_or_default();
    Ok((client, ids))
}

/// Every line of `c` as it stands (one view of each, within `wait`), or one `down` row.
async fn rows_of(c: &Controller, token: Option<&str>, wait: Duration) -> Vec<LineRow> {
    let (mut client, ids) = match tokio::time::timeout(wait, attach(c, token)).await {
        Ok(Ok(x)) => x,
        Ok(Err(e)) => return vec![LineRow::down(&c.name, &e.to_string())],
        Err(_) => return vec![LineRow::down(&c.name, "no answer in time")],
    };
    let mut views: std::collections::BTreeMap<u32, LineRow> = Default::default();
    let until = Instant::now() + wait;
    while views.len() < ids.len() {
        let left = until.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, client.read()).await {
            Ok(Ok(Message::View(v))) => {
                views.insert(v.id, LineRow::of(&c.name, &v));
            }
            Ok(Ok(Message::Reply(_))) => {}
            Ok(Err(e)) => return vec![LineRow::down(&c.name, &e.to_string())],
            Err(_) => break,
        }
    }
    views.into_values().collect()
}

/// The rows of every controller, in the order given (`site status`); the controllers are asked
/// at once, each within `wait`.
pub fn status(
    controllers: &[Controller],
    token: Option<&str>,
    wait: Duration,
) -> std::io::Result<Vec<LineRow>> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    Ok(rt.block_on(async {
        let tasks: Vec<_> = controllers
            .iter()
            .cloned()
            .map(|c| {
                let token = token.map(str::to_string);
                tokio::spawn(async move { rows_of(&c, token.as_deref(), wait).await })
            })
            .collect();
        let mut out = Vec::new();
        for (t, c) in tasks.into_iter().zip(controllers) {
            match t.await {
                Ok(rows) => out.extend(rows),
                Err(_) => out.push(LineRow::down(&c.name, "the query failed")),
            }
        }
        out
    }))
}

/// `site watch`: calls `emit` with every row that changed (and each controller's lines once
/// at the start), until `stop` is set. A controller that goes down is one `down` row, and is
/// retried each second.
pub fn watch(
    controllers: &[Controller],
    token: Option<&str>,
    stop: &'static std::sync::atomic::AtomicBool,
    emit: impl Fn(&LineRow) -> std::io::Result<()> + Send + Sync + 'static,
) -> std::io::Result<()> {
    use std::sync::Arc;
    use std::sync::atomic::Ordering;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    let emit = Arc::new(emit);
    rt.block_on(async {
        let mut tasks = Vec::new();
        for c in controllers.iter().cloned() {
            let (emit, token) = (emit.clone(), token.map(str::to_string));
            tasks.push(tokio::spawn(async move {
                let mut last: std::collections::BTreeMap<u32, LineRow> = Default::default();
                let mut down = false;
                while !stop.load(Ordering::SeqCst) {
                    let Ok((mut client, _)) = attach(&c, token.as_deref()).await else {
                        if !down {
                            down = true;
                            if emit(&LineRow::down(&c.name, "unreachable; retrying")).is_err() {
                                return;
                            }
                        }
                        tokio::time::sleep(Duration::from_secs(1)).await;
                        continue;
                    };
                    last.clear();
                    loop {
                        if stop.load(Ordering::SeqCst) {
                            return;
                        }
                        let m =
                            tokio::time::timeout(Duration::from_millis(250), client.read()).await;
                        match m {
                            Err(_) => continue,
                            Ok(Ok(Message::View(v))) => {
                                let row = LineRow::of(&c.name, &v);
                                if last.get(&v.id).is_none_or(|l| row.news_since(l)) {
                                    if emit(&row).is_err() {
                                        return;
                                    }
                                    last.insert(v.id, row);
                                }
                            }
                            Ok(Ok(Message::Reply(_))) => {}
                            Ok(Err(_)) => {
                                down = true;
                                if emit(&LineRow::down(&c.name, "connection lost; reconnecting"))
                                    .is_err()
                                {
                                    return;
                                }
                                break;
                            }
                        }
                    }
                }
            }));
        }
        for t in tasks {
            let _ = t.await;
        }
    });
    Ok(())
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_row_is_news_when_its_meaning_changes_not_its_step() {
        let row = LineRow {
            controller: "a".into(),
            line: "a/1".into(),
            state: "up".into(),
            mode: Some(Mode::Mpc),
            bins: Some(3),
            utilization: Some(0.6),
            familiarity: Some(0.8),
            steps: Some(100),
            late: Some(false),
            shift_alarm: None,
        };
        let next = LineRow {
            steps: Some(101),
            familiarity: Some(0.7),
            ..row.clone()
        };
        assert!(!next.news_since(&row));
        for changed in [
            LineRow {
                bins: Some(4),
                ..next.clone()
            },
            LineRow {
                mode: Some(Mode::Prod),
                ..next.clone()
            },
            LineRow {
                shift_alarm: Some(101),
                ..next.clone()
            },
            LineRow {
                late: Some(true),
                ..next.clone()
            },
            LineRow {
                state: "down: x".into(),
                ..next.clone()
            },
        ] {
            assert!(changed.news_since(&row), "{changed:?}");
        }
    }

    use super::*;

    #[test]
    fn a_controller_is_name_equals_address_or_an_address() {
        let c: Controller = "dock-3=127.0.0.1:7878".parse().unwrap();
        assert_eq!(
            (c.name.as_str(), c.addr.as_str()),
            ("dock-3", "127.0.0.1:7878")
        );
        let c: Controller = "10.0.0.5:7878".parse().unwrap();
        assert_eq!(c.name, "10.0.0.5:7878");
        assert!("dock-3=".parse::<Controller>().is_err());
        assert!("dock-3".parse::<Controller>().is_err());
    }
}
