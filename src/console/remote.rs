//! The console attached to a running `packline serve`: the service's lines, shown as simulated
//! ones are, with mode switches sent to the service (which logs them with the console's
//! address). It speaks through `serve::client`, on a small tokio runtime of its own: one task
//! holds the connection, waiting at once on the service's views and on the operator's
//! switches. A lost connection is told to the console ([`Update::Lost`]: its lines are shown
//! stale) and retried each second.

use std::collections::BTreeMap;
use std::io;
use std::sync::mpsc::{Sender, channel};
use std::time::Duration;

use serde_json::Value;
use tokio::sync::{mpsc, watch};

use super::worker::WorkerCommand;
use super::{Links, Update};
use crate::line::{LineView, Mode};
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
    addr: String,
    token: Option<String>,
    views: Sender<Update>,
    switches: mpsc::UnboundedReceiver<(u32, Mode)>,
    stop: watch::Receiver<bool>,
}

impl Session {
    /// Runs until the console quits.
    async fn run(mut self, mut client: Client) {
        let mut last: BTreeMap<u32, LineView> = BTreeMap::new();
        loop {
            if !self.pump(&mut client, &mut last).await {
                return;
            }
            let lost = format!("connection to {} lost; reconnecting", self.addr);
            if self.views.send(Update::Lost(lost)).is_err() {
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
                    if self.views.send(Update::Back).is_err() {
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
                        last.insert(v.id, (*v).clone());
                        if self.views.send(Update::View(v)).is_err() {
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
        self.views.send(Update::View(Box::new(view))).is_ok()
    }
}

/// Attaches the console to the service at `addr` (with its token, if it has one).
pub fn connect(addr: &str, token: Option<String>) -> io::Result<Links> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("console-remote")
        .enable_all()
        .build()?;
    let (client, lines) = rt.block_on(attach(addr, token.as_deref()))?;
    let client_role = client.role.clone();
    if lines.is_empty() {
        return Err(io::Error::other(format!("{addr} serves no lines")));
    }
    let (tx, rx) = channel::<Update>();
    let (switch_tx, switch_rx) = mpsc::unbounded_channel();
    let (stop_tx, stop_rx) = watch::channel(false);
    let session = Session {
        addr: addr.to_string(),
        token,
        views: tx,
        switches: switch_rx,
        stop: stop_rx,
    };
    rt.spawn(session.run(client));
    // The UI sends each line's commands on its own channel; a thread per line turns them into
    // switches for the connection's task.
    let mut commands = Vec::new();
    for (id, _) in &lines {
        let (ctx, crx) = channel::<WorkerCommand>();
        let (id, switches) = (*id, switch_tx.clone());
        std::thread::spawn(move || {
            for c in crx {
                match c {
                    WorkerCommand::SetMode(m) => {
                        let _ = switches.send((id, m));
                    }
                    WorkerCommand::Quit => return,
                    // The line controller sets the pace of a real line.
                    WorkerCommand::Pause(_) | WorkerCommand::Speed(_) => {}
                }
            }
        });
        commands.push(ctx);
    }
    let names = lines.iter().map(|(_, n)| n.clone()).collect();
    let finish_cmds = commands.clone();
    let role = client_role;
    Ok(Links {
        names,
        commands,
        views: rx,
        status: Some(format!("service {addr}")),
        paired: false,
        role,
        screen: super::keys::Screen::Attached,
        finish: Box::new(move || {
            let _ = stop_tx.send(true);
            for c in &finish_cmds {
                let _ = c.send(WorkerCommand::Quit);
            }
            rt.shutdown_timeout(Duration::from_secs(1));
            Ok(())
        }),
    })
}
