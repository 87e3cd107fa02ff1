//! The console attached to running `packline serve`s (one, or a site's): the services' lines,
//! shown as simulated ones are, with mode switches sent to their service (which logs them with
//! the console's address). It speaks through `serve::client`, on a small tokio runtime of its
//! own: one task per service holds its connection, waiting at once on the service's views and
//! on the operator's switches. A lost connection is told to the console ([`Update::Lost`]: that
//! service's lines are shown stale) and retried each second.

use std::collections::BTreeMap;
use std::io;
use std::sync::mpsc::{Sender, channel};
use std::time::Duration;

use serde_json::Value;
use tokio::sync::{mpsc, watch};

use super::message::LineTx;
use super::{Links, Update};
use crate::line::{LineView, Mode};
use crate::serve::site::Controller;
use crate::serve::{Client, Message, refusal, request};

/// Connects (saying `hello` with `token` if given), asks to watch, and returns the client with
/// the service's lines (id, name).
async fn attach(addr: &str, token: Option<&str>) -> io::Result<(Client, Vec<(u32, String)>)> {
    let mut c = Client::connect(addr, token).await?;
    let v = c.call(&request::watch()).await?;
    if v["type"] == "error" {
        return Err(refusal("watch", &v));
    }
    let lines = v["lines"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|l| Some((l["id"].as_u64()? as u32, l["name"].as_str()?.to_string())))
                .collect()
        })
        .unwrap_or_default();
    Ok((c, lines))
}

/// What the connection's task is given.
struct Session {
    /// The service's index among the console's ([`super::App::controllers`]).
    controller: usize,
    /// The service's lines the console shows (views of others are dropped); none yet for a
    /// service that was down at the start, until it answers ([`Update::Joined`]).
    lines: u32,
    /// Where the lines' mode switches come in, for the lines of a late service.
    switch_tx: mpsc::UnboundedSender<(u32, Mode)>,
    /// Whether it is a site's service (its lines named `NAME/ID`), and its name.
    name: Option<String>,
    addr: String,
    token: Option<String>,
    views: Sender<Update>,
    switches: mpsc::UnboundedReceiver<(u32, Mode)>,
    stop: watch::Receiver<bool>,
}

impl Session {
    /// Waits for a service that was down at the start, then runs as [`Self::run`].
    async fn join(mut self) {
        loop {
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                _ = self.stop.changed() => return,
            }
            if let Ok((client, lines)) = attach(&self.addr, self.token.as_deref()).await
                && !lines.is_empty()
            {
                self.lines = lines.len() as u32;
                let joined = Update::Joined {
                    controller: self.controller,
                    names: lines
                        .iter()
                        .map(|(id, n)| line_name(self.name.as_deref(), *id, n))
                        .collect(),
                    commands: lines
                        .iter()
                        .map(|(id, _)| LineTx::Service {
                            id: *id,
                            switches: self.switch_tx.clone(),
                        })
                        .collect(),
                };
                if self.views.send(joined).is_err()
                    || self.views.send(Update::Back(self.controller)).is_err()
                {
                    return;
                }
                return self.run(client).await;
            }
        }
    }

    /// Runs until the console quits.
    async fn run(mut self, mut client: Client) {
        let mut last: BTreeMap<u32, LineView> = BTreeMap::new();
        loop {
            if !self.pump(&mut client, &mut last).await {
                return;
            }
            let lost = format!("connection to {} lost; reconnecting", self.addr);
            if self
                .views
                .send(Update::Lost(self.controller, lost))
                .is_err()
            {
                return;
            }
            // Retry each second until the service is back or the console quits.
            loop {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                    _ = self.stop.changed() => return,
                }
                if let Ok((c, _)) = attach(&self.addr, self.token.as_deref()).await {
                    client = c;
                    if self.views.send(Update::Back(self.controller)).is_err() {
                        return;
                    }
                    break;
                }
            }
        }
    }

    /// Forwards views and switches until the connection ends (`true`) or the console quits.
    async fn pump(&mut self, client: &mut Client, last: &mut BTreeMap<u32, LineView>) -> bool {
        loop {
            tokio::select! {
                m = client.read() => match m {
                    Ok(Message::View(v)) => {
                        if v.id == 0 || v.id > self.lines {
                            continue;
                        }
                        last.insert(v.id, (*v).clone());
                        if self.views.send(Update::ViewOf(self.controller, v)).is_err() {
                            return false;
                        }
                    }
                    Ok(Message::Reply(v)) => {
                        if v["type"] == "error" && !self.refused(&v, last) {
                            return false;
                        }
                    }
                    Err(_) => return true,
                },
                s = self.switches.recv() => match s {
                    Some((line, mode)) => {
                        if client.send(&request::mode(line, mode, "console operator")).await.is_err() {
                            return true;
                        }
                    }
                    None => return false,
                },
                _ = self.stop.changed() => return false,
            }
        }
    }

    /// A refused mode switch: say so on its line.
    fn refused(&self, v: &Value, last: &BTreeMap<u32, LineView>) -> bool {
        let Some(mut view) = v["line"]
            .as_u64()
            .and_then(|l| last.get(&(l as u32)).cloned())
        else {
            return true;
        };
        view.note = Some(format!(
            "service refused: {}",
            v["message"].as_str().unwrap_or("")
        ));
        self.views
            .send(Update::ViewOf(self.controller, Box::new(view)))
            .is_ok()
    }
}

/// One service a site console watches (lines are shown `NAME/LINE`), with its token.
pub type Watched = (Controller, Option<String>);

/// Attaches the console to every service of `site` (one for `console --connect ADDR`), one
/// connection each, each reconnecting on its own. With more than one, lines are named
/// `controller/ID` and the console opens on the site overview. A service that cannot be
/// reached at the start is shown as one line, `NAME/*`, down; the console keeps trying it each
/// second, and when it answers its lines join the console's. At least one service must answer.
pub fn connect_site(site: &[Watched]) -> io::Result<Links> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("console-remote")
        .enable_all()
        .build()?;
    let named = site.len() > 1;
    let (tx, rx) = channel::<Update>();
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut names = Vec::new();
    let mut controller_of = Vec::new();
    let mut offsets = Vec::new();
    let mut commands = Vec::new();
    let mut role = None;
    let mut down = Vec::new();
    let mut errors = Vec::new();
    for (c, (ctl, token)) in site.iter().enumerate() {
        let attached = rt.block_on(attach(&ctl.addr, token.as_deref()));
        let (client, lines) = match attached {
            Ok((client, lines)) if !lines.is_empty() => (Some(client), lines),
            Ok(_) => {
                errors.push(format!("{} serves no lines", ctl.addr));
                (None, Vec::new())
            }
            Err(e) => {
                errors.push(format!("{}: {e}", ctl.addr));
                (None, Vec::new())
            }
        };
        let name = named.then(|| ctl.name.clone());
        let (switch_tx, switch_rx) = mpsc::unbounded_channel();
        let session = Session {
            controller: c,
            lines: lines.len() as u32,
            switch_tx: switch_tx.clone(),
            name: name.clone(),
            addr: ctl.addr.clone(),
            token: token.clone(),
            views: tx.clone(),
            switches: switch_rx,
            stop: stop_rx.clone(),
        };
        offsets.push(names.len() as u32);
        let Some(client) = client else {
            // One row, down, until the service answers: then its lines join.
            names.push(match &name {
                Some(n) => format!("{n}/*"),
                None => "*".to_string(),
            });
            controller_of.push(c);
            commands.push(LineTx::Nowhere);
            down.push((c, errors.last().cloned().unwrap_or_default()));
            rt.spawn(session.join());
            continue;
        };
        if role.is_none() {
            role = client.role.clone();
        }
        rt.spawn(session.run(client));
        for (id, n) in &lines {
            commands.push(LineTx::Service {
                id: *id,
                switches: switch_tx.clone(),
            });
            names.push(line_name(name.as_deref(), *id, n));
            controller_of.push(c);
        }
    }
    // One service that does not answer is an error (there is nothing to show); a site whose
    // services are all down opens on their `NAME/*` rows, each retried until it answers.
    if down.len() == site.len() && !named {
        return Err(io::Error::other(errors.join("; ")));
    }
    for (c, why) in down {
        let _ = tx.send(Update::Lost(
            c,
            format!("{}: down at the start ({why})", site[c].0.name),
        ));
    }
    let status = if named {
        format!("site of {} services", site.len())
    } else {
        format!("service {}", site[0].0.addr)
    };
    Ok(Links {
        names,
        commands,
        views: rx,
        status: Some(status),
        paired: false,
        role,
        screen: super::keys::Screen::Attached,
        controllers: site.iter().map(|c| c.0.name.clone()).collect(),
        controller_of,
        offsets,
        finish: Box::new(move || {
            let _ = stop_tx.send(true);
            rt.shutdown_timeout(Duration::from_secs(1));
            Ok(())
        }),
    })
}

/// A line's name in the console: `NAME/ID` for a site's service, else the service's own name.
fn line_name(service: Option<&str>, id: u32, own: &str) -> String {
    match service {
        Some(s) => format!("{s}/{id}"),
        None => own.to_string(),
    }
}
