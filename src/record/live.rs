//! The live line in Foxglove: a Foxglove WebSocket server (the official SDK, the `foxglove`
//! crate) that streams the same topics, schemas and JSON messages as the MCAP log
//! ([`super::telemetry`] makes both), so that a layout made for a recording
//! (`packline layout --lines K`) shows the live cages too. An engineer opens "Foxglove
//! WebSocket" on `ws://127.0.0.1:PORT` through `ssh -L PORT:127.0.0.1:PORT controller`.
//!
//! The server has no authentication of its own, so it binds only to a loopback address; the
//! ssh tunnel is the access control. A channel is advertised when its first message comes (a
//! line's topics with its first decision); a client that is slow loses the oldest messages of
//! its queue (the SDK's bounded backlog), never the line's time.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use foxglove::{ChannelBuilder, Context, RawChannel, Schema, WebSocketServer};

use super::SCHEMAS;
use super::telemetry::{Message, Telemetry};
use crate::line::Event;
use crate::packing::Bin;

/// Why the live view did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error(
        "--foxglove {0}: the Foxglove view has no authentication of its own; bind it to a loopback address (127.0.0.1:PORT) and reach it through `ssh -L PORT:127.0.0.1:PORT`"
    )]
    NotLoopback(SocketAddr),
    #[error("--foxglove {addr}: {why}")]
    Start { addr: SocketAddr, why: String },
}

/// A running live view.
pub struct LiveView {
    ctx: Arc<Context>,
    channels: Mutex<HashMap<(u32, super::Topic), Arc<RawChannel>>>,
    telemetry: Mutex<Telemetry>,
    port: u16,
    /// The server, stopped when the view is dropped.
    server: Mutex<Option<foxglove::WebSocketServerHandle>>,
}

impl LiveView {
    /// Starts the server on `addr` (port 0 picks one: [`LiveView::port`]). Callable from any
    /// thread, a tokio runtime's included (the SDK's server runs on a runtime of its own).
    pub fn start(addr: SocketAddr, name: &str, cell_cm: f64) -> Result<Arc<Self>, LiveError> {
        if !addr.ip().is_loopback() {
            return Err(LiveError::NotLoopback(addr));
        }
        let ctx = Context::new();
        let (c, name) = (ctx.clone(), name.to_string());
        let started = std::thread::spawn(move || {
            WebSocketServer::new()
                .name(name)
                .context(&c)
                .bind(addr.ip().to_string(), addr.port())
                .start_blocking()
        })
        .join()
        .map_err(|_| LiveError::Start {
            addr,
            why: "the server's thread panicked".into(),
        })?
        .map_err(|e| LiveError::Start {
            addr,
            why: e.to_string(),
        })?;
        Ok(Arc::new(LiveView {
            ctx,
            channels: Mutex::new(HashMap::new()),
            telemetry: Mutex::new(Telemetry::new(cell_cm)),
            port: started.port(),
            server: Mutex::new(Some(started)),
        }))
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Streams one event's messages (the log's, for the same event).
    pub fn publish(&self, event: &Event, bin: &Bin, bin_index: u32, t_ns: u64) {
        let messages = self
            .telemetry
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .event(event, bin, bin_index, t_ns);
        for m in &messages {
            self.send(m, t_ns);
        }
    }

    fn send(&self, m: &Message, t_ns: u64) {
        let mut channels = self.channels.lock().unwrap_or_else(|e| e.into_inner());
        let channel = match channels.get(&(m.line, m.topic)) {
            Some(c) => c.clone(),
            None => {
                let Some((name, text)) = SCHEMAS.iter().find(|(n, _)| *n == m.topic.schema())
                else {
                    return;
                };
                let mut b = ChannelBuilder::new(m.topic.path(m.line))
                    .message_encoding("json")
                    .schema(Schema::new(*name, "jsonschema", text.as_bytes()))
                    .context(&self.ctx);
                if m.line > 0 {
                    b = b.add_metadata("line", &m.line.to_string());
                }
                // A topic is built once per view; a failure (a duplicate topic) drops the
                // message, never the line.
                let Ok(c) = b.build_raw() else { return };
                channels.insert((m.line, m.topic), c.clone());
                c
            }
        };
        drop(channels);
        channel.log_with_meta(
            &m.data,
            foxglove::PartialMetadata {
                log_time: Some(t_ns),
            },
        );
    }
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView")
            .field("port", &self.port)
            .finish()
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        if let Some(s) = self.server.lock().ok().and_then(|mut s| s.take()) {
            let _ = s.stop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parcel::{Dims, Parcel};
    use crate::planner::Budget;
    use std::time::Duration;
    use tungstenite::Message as Ws;
    use tungstenite::client::IntoClientRequest;

    /// Reads frames until `want` says stop, keeping a transcript line per frame.
    fn read_until(
        ws: &mut tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>,
        transcript: &mut Vec<String>,
        mut want: impl FnMut(&Ws) -> bool,
    ) {
        loop {
            let m = ws.read().expect("a frame before the 10 s timeout");
            transcript.push(match &m {
                Ws::Text(t) if t.len() > 300 => {
                    let cut: String = t.chars().take(300).collect();
                    format!("< text {cut}… ({} bytes)", t.len())
                }
                Ws::Text(t) => format!("< text {t}"),
                Ws::Binary(b) => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let body = String::from_utf8_lossy(&b[13..]);
                    let cut: String = body.chars().take(160).collect();
                    format!(
                        "< binary op {} subscription {sub}, {} bytes: {cut}…",
                        b[0],
                        b.len()
                    )
                }
                other => format!("< {other:?}"),
            });
            if want(&m) {
                return;
            }
        }
    }

    #[test]
    fn a_client_sees_the_channels_and_a_scene_update_per_decision() {
        let view = LiveView::start("127.0.0.1:0".parse().unwrap(), "packline test", 1.0).unwrap();
        assert!(matches!(
            LiveView::start("0.0.0.0:0".parse().unwrap(), "x", 1.0),
            Err(LiveError::NotLoopback(_))
        ));
        let mut req = format!("ws://127.0.0.1:{}", view.port())
            .into_client_request()
            .unwrap();
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (mut ws, _) = tungstenite::connect(req).unwrap();
        if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
            s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        }
        let mut transcript = vec![format!("> connect ws://127.0.0.1:PORT (foxglove.sdk.v1)")];
        read_until(
            &mut ws,
            &mut transcript,
            |m| matches!(m, Ws::Text(t) if t.contains("serverInfo")),
        );
        // A line's first decision brings its channels.
        let mut l = crate::line::tests::line(Vec::new());
        for i in 0..12 {
            let mut p = Parcel::new(0, Dims::new(2 + (i % 3) as u16, 2, 2));
            p.id = format!("p{i}");
            l.scan(p).unwrap();
        }
        let decide = |l: &mut crate::line::Line| {
            let (d, _) = l.plan(&Budget::default()).unwrap();
            let p = d.placement.unwrap();
            let id = l.front_id().unwrap().to_string();
            let e = l.placed(&id, p.x, p.y, Some(p.z), p.orientation).unwrap();
            view.publish(&e, l.bin(), l.bin_index(), crate::record::now_ns());
        };
        decide(&mut l);
        let mut advertised: HashMap<String, (u64, String)> = HashMap::new();
        read_until(&mut ws, &mut transcript, |m| {
            if let Ws::Text(t) = m {
                let v: serde_json::Value = serde_json::from_str(t).unwrap();
                if v["op"] == "advertise" {
                    for c in v["channels"].as_array().unwrap() {
                        advertised.insert(
                            c["topic"].as_str().unwrap().to_string(),
                            (
                                c["id"].as_u64().unwrap(),
                                c["schemaName"].as_str().unwrap().to_string(),
                            ),
                        );
                    }
                }
            }
            advertised.len() >= 4
        });
        // The recording's topics and schemas.
        for (topic, schema) in [
            ("/tf", "foxglove.FrameTransform"),
            ("/line/1/decision", "packline.Decision"),
            ("/line/1/heightmap", "foxglove.Grid"),
            ("/line/1/scene", "foxglove.SceneUpdate"),
        ] {
            assert_eq!(
                advertised.get(topic).map(|a| a.1.as_str()),
                Some(schema),
                "{advertised:?}"
            );
        }
        let scene = advertised["/line/1/scene"].0;
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": scene}]});
        transcript.push(format!("> text {sub}"));
        ws.send(Ws::Text(sub.to_string().into())).unwrap();
        // Subscribing takes effect in the server's own time: decide until a scene comes.
        let mut scenes = 0;
        for _ in 0..3 {
            std::thread::sleep(Duration::from_millis(200));
            decide(&mut l);
        }
        read_until(&mut ws, &mut transcript, |m| {
            if let Ws::Binary(b) = m {
                assert_eq!(b[0], 1, "a message data frame");
                assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
                let v: serde_json::Value = serde_json::from_slice(&b[13..]).unwrap();
                assert!(
                    v["entities"].as_array().unwrap().len() >= 2,
                    "the cage and parcels"
                );
                scenes += 1;
            }
            scenes == 3
        });
        // One scene update a decision, from now on.
        for _ in 0..4 {
            decide(&mut l);
        }
        let mut more = 0;
        read_until(&mut ws, &mut transcript, |m| {
            more += matches!(m, Ws::Binary(_)) as usize;
            more == 4
        });
        if let Ok(path) = std::env::var("PACKLINE_WRITE_SESSION") {
            std::fs::write(path, transcript.join("\n") + "\n").unwrap();
        }
    }
}
