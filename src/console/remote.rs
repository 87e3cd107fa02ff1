//! The console attached to a running `packline serve`: the service's lines, shown as simulated
//! ones are, with mode switches sent to the service (which logs them). A lost connection is
//! shown on every line and retried each second.

use std::collections::BTreeMap;
use std::io::{self, BufRead, BufReader, Write};
use std::net::{Shutdown, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};

use super::Links;
use super::worker::WorkerCommand;
use crate::line::LineView;

type Shared = Arc<Mutex<Option<TcpStream>>>;

/// An attached connection: the stream to write to, its reader, and the lines (id, name).
type Attached = (TcpStream, BufReader<TcpStream>, Vec<(u32, String)>);

/// Connects, asks to watch, and returns the service's lines (id, name) with the reader.
fn attach(addr: &str) -> io::Result<Attached> {
    let s = TcpStream::connect(addr)?;
    s.set_nodelay(true)?;
    let mut w = s.try_clone()?;
    w.write_all(b"{\"type\":\"watch\"}\n")?;
    let mut r = BufReader::new(s.try_clone()?);
    let mut line = String::new();
    loop {
        line.clear();
        if r.read_line(&mut line)? == 0 {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!("{addr} closed the connection before answering `watch`"),
            ));
        }
        let v: Value = serde_json::from_str(&line).map_err(|e| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{addr} is not a packline service: {e}"),
            )
        })?;
        if v["type"] == "ack" && v["of"] == "watch" {
            let lines = v["lines"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|l| {
                            Some((l["id"].as_u64()? as u32, l["name"].as_str()?.to_string()))
                        })
                        .collect()
                })
                .unwrap_or_default();
            return Ok((s, r, lines));
        }
        if v["type"] == "error" {
            return Err(io::Error::other(format!(
                "{addr} refused `watch`: {}",
                v["message"]
            )));
        }
    }
}

/// Reads views until the connection ends; returns when it does.
fn pump(
    r: &mut BufReader<TcpStream>,
    tx: &Sender<LineView>,
    last: &mut BTreeMap<u32, LineView>,
) -> bool {
    let mut line = String::new();
    loop {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) | Err(_) => return true,
            Ok(_) => {}
        }
        let Ok(v) = serde_json::from_str::<Value>(&line) else {
            continue;
        };
        match v["type"].as_str() {
            Some("view") => {
                if let Ok(view) = serde_json::from_value::<LineView>(v["view"].clone()) {
                    last.insert(view.id, view.clone());
                    if tx.send(view).is_err() {
                        return false;
                    }
                }
            }
            Some("error") => {
                // A refused mode switch: say so on the line.
                if let Some(mut view) = v["line"]
                    .as_u64()
                    .and_then(|l| last.get(&(l as u32)).cloned())
                {
                    view.note = Some(format!(
                        "service refused: {}",
                        v["message"].as_str().unwrap_or("")
                    ));
                    if tx.send(view).is_err() {
                        return false;
                    }
                }
            }
            _ => {}
        }
    }
}

/// Attaches the console to the service at `addr`.
pub fn connect(addr: &str) -> io::Result<Links> {
    let (stream, mut reader, lines) = attach(addr)?;
    if lines.is_empty() {
        return Err(io::Error::other(format!("{addr} serves no lines")));
    }
    let writer: Shared = Arc::new(Mutex::new(Some(stream.try_clone()?)));
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = channel::<LineView>();
    {
        let (addr, writer, stop) = (addr.to_string(), writer.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut last = BTreeMap::new();
            loop {
                if !pump(&mut reader, &tx, &mut last) || stop.load(Ordering::SeqCst) {
                    return;
                }
                for v in last.values() {
                    let mut v = v.clone();
                    v.note = Some(format!("connection to {addr} lost; reconnecting"));
                    if tx.send(v).is_err() {
                        return;
                    }
                }
                // Retry each second until the service is back or the console quits.
                loop {
                    std::thread::sleep(Duration::from_secs(1));
                    if stop.load(Ordering::SeqCst) {
                        return;
                    }
                    if let Ok((s, r, _)) = attach(&addr) {
                        *writer.lock().unwrap_or_else(|e| e.into_inner()) = s.try_clone().ok();
                        reader = r;
                        break;
                    }
                }
            }
        });
    }
    let mut commands = Vec::new();
    for (id, _) in &lines {
        let (ctx, crx) = channel::<WorkerCommand>();
        let (id, writer) = (*id, writer.clone());
        std::thread::spawn(move || {
            for c in crx {
                match c {
                    WorkerCommand::SetMode(m) => {
                        let msg = json!({"type": "mode", "line": id, "mode": m, "by": "console operator"});
                        if let Some(w) = writer.lock().unwrap_or_else(|e| e.into_inner()).as_mut() {
                            let _ = w.write_all(format!("{msg}\n").as_bytes());
                        }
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
    Ok(Links {
        names,
        commands,
        views: rx,
        status: Some(format!("service {addr}")),
        paired: false,
        screen: super::keys::Screen::Attached,
        finish: Box::new(move || {
            stop.store(true, Ordering::SeqCst);
            for c in &finish_cmds {
                let _ = c.send(WorkerCommand::Quit);
            }
            if let Some(w) = writer.lock().unwrap_or_else(|e| e.into_inner()).take() {
                let _ = w.shutdown(Shutdown::Both);
            }
            Ok(())
        }),
    })
}
