//! The requests: what each one does to its line, and its reply.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use super::super::protocol::{Envelope, ProtoError, Request, error_reply, parse, reply, type_name};
use super::super::roles::Role;
use super::*;
use crate::line::timing::TimeFrom;
use crate::line::{Event, Mode, PlacedError, ScanError};
use crate::parcel::Parcel;
use crate::planner::Decision;

impl Service {
    /// Answers one request line that arrived at `received` (a plan's deadline counts from it).
    pub(super) async fn request(
        self: &Arc<Self>,
        raw: &[u8],
        received: Instant,
        conn: &mut Conn,
    ) -> (Value, After) {
        let env = match parse(raw) {
            Ok(e) => e,
            Err(e) => {
                let after = if conn.authed() {
                    After::GoOn
                } else {
                    After::Close
                };
                return (error_reply(&e, None, &None), after);
            }
        };
        let (line, req) = (env.line, env.req.clone());
        if let Request::Hello { token } = &env.request {
            let grant = match &self.limits.tokens {
                None => Some((Role::All, String::new())),
                Some(t) => t.find(token).map(|g| (g.role, g.name.clone())),
            };
            let Some((role, name)) = grant else {
                self.refused(
                    0,
                    "unauthorized",
                    &format!("{}: hello with a wrong token", conn.peer),
                );
                let e = error(
                    "unauthorized",
                    Some("token"),
                    "the token is not this service's",
                );
                return (error_reply(&e, None, &req), After::Close);
            };
            conn.role = role;
            conn.name = name;
            if !conn.authed() {
                match self.seat(true) {
                    // The unauthenticated seat is given back as the new one replaces it.
                    Ok(s) => conn.seat = s,
                    Err(e) => return (error_reply(&e, None, &req), After::Close),
                }
            }
            let f = json!({"of": "hello", "lines": self.slots.len(), "role": role.label(), "name": conn.name});
            return (reply("ack", None, &req, f), After::GoOn);
        }
        if !conn.authed() {
            let e = error(
                "unauthorized",
                None,
                "this service needs `hello` with its token before any other request",
            );
            return (error_reply(&e, None, &req), After::Close);
        }
        if !conn.role.permits(&env.request) {
            let of = type_name(&env.request);
            let e = error(
                "forbidden",
                None,
                format!(
                    "this token ({}, role {}) may not `{of}`: that needs the {} role",
                    conn.name,
                    conn.role.label(),
                    Role::needed(&env.request).label()
                ),
            );
            self.refused(
                0,
                "forbidden",
                &format!(
                    "{} ({} {}): `{of}` refused",
                    conn.peer,
                    conn.role.label(),
                    conn.name
                ),
            );
            return (error_reply(&e, Some(line), &req), After::GoOn);
        }
        if let Request::Watch = env.request {
            if conn.watching {
                let e = error(
                    "already_watching",
                    None,
                    "this connection already watches every line",
                );
                return (error_reply(&e, None, &req), After::GoOn);
            }
            let lines: Vec<Value> = self
                .slots
                .iter()
                .map(|s| {
                    let st = lock(&s.state);
                    json!({"id": st.line.cfg.id, "name": st.line.cfg.name})
                })
                .collect();
            let f = json!({"of": "watch", "lines": lines});
            return (reply("ack", None, &req, f), After::Watch);
        }
        // Who made it, for the log: the peer, and with a tokens file the role and the token's
        // name (never the token).
        let from = if self.limits.tokens.is_some() {
            format!(
                "{} (role {}, token {})",
                conn.peer,
                conn.role.label(),
                conn.name
            )
        } else {
            conn.peer.to_string()
        };
        match self.answer(env, received, &from).await {
            Ok(v) => (v, After::GoOn),
            Err(e) => {
                let key = if (1..=self.slots.len()).contains(&(line as usize)) {
                    line
                } else {
                    0
                };
                self.refused(key, e.code, &format!("line {line}: request refused: {e}"));
                (error_reply(&e, Some(line), &req), After::GoOn)
            }
        }
    }

    /// Adds `conn` as a watcher of every line and sends it their views now.
    pub(super) fn watch(&self, conn: &mut Conn) {
        conn.watching = true;
        for s in &self.slots {
            lock(&s.state).watchers.push(conn.views.clone());
            Self::publish(s);
        }
        self.post_views();
    }

    pub(super) async fn answer(
        self: &Arc<Self>,
        env: Envelope,
        received: Instant,
        peer: &str,
    ) -> Result<Value, ProtoError> {
        let Envelope { line, req, request } = env;
        let of = type_name(&request);
        let ack = |fields: Value| {
            let mut f = fields;
            f["of"] = json!(of);
            reply("ack", Some(line), &req, f)
        };
        if let Request::Plan { deadline_ms } = request {
            return self.plan(line, &req, deadline_ms, received).await;
        }
        let slot = self.slot(line)?;
        let mut guard = lock(&slot.state);
        let st = &mut *guard;
        let out = match request {
            Request::Scan {
                id,
                dims,
                grasp,
                weight_kg,
            } => {
                let queued = st.line.queue().count();
                if queued >= self.limits.max_queue {
                    return Err(error(
                        "queue_full",
                        Some("id"),
                        format!(
                            "line {line} already has {queued} parcels queued (the limit): place some first"
                        ),
                    ));
                }
                let mut p = Parcel::new(0, dims);
                p.id = id;
                p.grasp = grasp;
                p.weight_kg = weight_kg;
                let entry = st.line.scan(p).map_err(|e| match &e {
                    ScanError::Duplicate(_) => error("duplicate_scan", Some("id"), e.to_string()),
                    ScanError::Oversized { .. } => {
                        error("oversized_parcel", Some("dims"), e.to_string())
                    }
                })?;
                self.record_scan(st, &entry, weight_kg);
                ack(json!({"parcel": entry, "queued": st.line.queue().count()}))
            }
            Request::Placed {
                id,
                x,
                y,
                z,
                orientation,
            } => {
                let e = st
                    .line
                    .placed(&id, x, y, z, orientation)
                    .map_err(|e| match &e {
                        PlacedError::UnknownParcel(_) => {
                            error("unknown_parcel", Some("id"), e.to_string())
                        }
                        PlacedError::Collision { .. } => {
                            error("collision", Some("z"), e.to_string())
                        }
                        PlacedError::Floating { .. } => error("floating", Some("z"), e.to_string()),
                        PlacedError::Infeasible { why, .. } => {
                            let field = match why {
                                crate::packing::Infeasible::BadOrientation(_) => "orientation",
                                _ => "x",
                            };
                            error("infeasible", Some(field), e.to_string())
                        }
                    })?;
                let placement = match &e {
                    Event::Decision(d) => d.placement,
                    _ => None,
                };
                self.record(st, &e);
                for a in st.line.take_events() {
                    self.record(st, &a);
                }
                if self.limits.sync {
                    self.sync_log(line)?;
                }
                ack(json!({
                    "placement": placement,
                    "bin": st.line.bin_index(),
                    "items": st.line.bin().boxes().len(),
                    "utilization": st.line.bin().utilization(),
                }))
            }
            Request::BinClosed { reason } => {
                if st.line.bin().boxes().is_empty() {
                    return Err(error(
                        "empty_bin",
                        None,
                        format!(
                            "line {line}'s bin {} is empty: nothing to close",
                            st.line.bin_index()
                        ),
                    ));
                }
                let e = st.line.close_bin(&reason);
                self.record(st, &e);
                let Event::BinClosed(summary) = e else {
                    unreachable!("close_bin reports the closed bin")
                };
                self.log(
                    2,
                    &format!(
                        "line {line}: bin {} closed by {peer} ({reason})",
                        summary.bin
                    ),
                );
                ack(json!({"bin": summary}))
            }
            Request::Mode { mode, by } => {
                let changed = st.line.set_mode(mode, &format!("{by} from {peer}"));
                if let Some(e) = &changed {
                    self.record(st, e);
                }
                ack(
                    json!({"mode": st.line.mode(), "planner": st.line.planner_name(), "changed": changed.is_some()}),
                )
            }
            // Nothing changed: no view to post.
            Request::Status => return Ok(ack(Self::state(st))),
            Request::Plan { .. } | Request::Watch | Request::Hello { .. } => {
                unreachable!("answered above")
            }
        };
        Self::publish(slot);
        Ok(out)
    }

    pub(super) fn state(st: &LineState) -> Value {
        let l = &st.line;
        json!({
            "name": l.cfg.name,
            "mode": l.mode(),
            "planner": l.planner_name(),
            "lookahead": l.cfg.lookahead,
            "queue": l.queue().map(|p| p.id.clone()).collect::<Vec<_>>(),
            "last_scan": l.last_scan(),
            "bin": l.bin_index(),
            "items": l.bin().boxes().len(),
            "utilization": l.bin().utilization(),
            "steps": l.steps(),
            "bins_closed": st.tally.totals.bins(),
            "watchers": st.watchers.len(),
            "views_dropped": st.watchers.iter().map(|w| w.dropped.load(Ordering::Relaxed)).sum::<u64>(),
        })
    }

    pub(super) fn empty_queue(line: u32) -> ProtoError {
        error(
            "empty_queue",
            None,
            format!("line {line} has no parcel to plan: scan one first"),
        )
    }

    pub(super) async fn plan(
        self: &Arc<Self>,
        line: u32,
        req: &Option<Value>,
        deadline_ms: Option<f64>,
        received: Instant,
    ) -> Result<Value, ProtoError> {
        let slot = self.slot(line)?;
        // A plan answered under the line's lock: the production policy answers in a
        // millisecond or two, as the line's own planner (PROD) or as a search's fallback.
        let answer_now = |st: &mut LineState, fallback: bool| {
            let id = st.line.front_id().map(str::to_string);
            let planned = if fallback {
                st.line.plan_fallback()
            } else {
                let base = st.line.cfg.budget;
                st.line.plan(&base)
            };
            match (id, planned) {
                (Some(id), Some(p)) => {
                    Ok(self.placement(st, line, req, id, p, (deadline_ms, None), received))
                }
                _ => Err(Self::empty_queue(line)),
            }
        };
        let fallback = |slot: &Slot| answer_now(&mut lock(&slot.state), true);
        {
            let mut st = lock(&slot.state);
            if st.line.front_id().is_none() || st.line.mode() == Mode::Prod {
                return answer_now(&mut st, false);
            }
        }
        // The search must end by the deadline less the reserve, counted from when the request
        // arrived; waiting for the line's gate and for a core comes out of that time.
        let search_end = deadline_ms
            .map(|dl| received + Duration::from_secs_f64((dl - reserve_ms(dl)).max(0.0) / 1e3));
        let wait = async {
            let gate = slot.gate.lock().await;
            let grant = self.cores.acquire(search_end).await;
            Some((gate, grant))
        };
        let held = match search_end.and_then(|t| t.checked_sub(MIN_SEARCH)) {
            None if search_end.is_some() => None,
            None => wait.await,
            Some(t) => tokio::time::timeout_at(t.into(), wait).await.ok().flatten(),
        };
        let left = search_end.map(|t| t.saturating_duration_since(Instant::now()));
        let Some((_gate, grant)) = held else {
            return fallback(slot);
        };
        if left.is_some_and(|c| c < MIN_SEARCH) {
            return fallback(slot);
        }
        let (search, budget, from) = {
            let mut st = lock(&slot.state);
            match st.line.search() {
                Some(s) => {
                    // The line's time (deadline, scan interval, --budget-ms or the set's
                    // trials), cut to the scheduler's slice: `line::timing`.
                    let (b, from) = st.line.budget_for(left, grant.slice);
                    (s, b, from)
                }
                // The line was switched to PROD, or its queue emptied, while we waited.
                None => return answer_now(&mut st, false),
            }
        };
        let _core = grant.core;
        let ran = tokio::task::spawn_blocking(move || {
            let r = search.run(&budget);
            (search, r)
        })
        .await;
        let Ok((search, (d, ms))) = ran else {
            return Err(error(
                "internal",
                None,
                format!("line {line}: the search failed; the line goes on"),
            ));
        };
        let mut st = lock(&slot.state);
        if !st.line.adopt(&search, &d, ms) {
            return Err(error(
                "line_changed",
                None,
                format!(
                    "line {line} changed while parcel `{}` was planned (placed, bin closed or switched to PROD): plan again",
                    search.parcel_id()
                ),
            ));
        }
        let id = search.parcel_id().to_string();
        Ok(self.placement(
            &mut st,
            line,
            req,
            id,
            (d, ms),
            (deadline_ms, Some(from)),
            received,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn placement(
        &self,
        st: &mut LineState,
        line: u32,
        req: &Option<Value>,
        id: String,
        (d, ms): (Decision, f64),
        (deadline_ms, from): (Option<f64>, Option<TimeFrom>),
        received: Instant,
    ) -> Value {
        let latency = received.elapsed().as_secs_f64() * 1e3;
        let late = deadline_ms.is_some_and(|dl| latency > dl);
        let e = &d.explanation;
        let v = reply(
            "placement",
            Some(line),
            req,
            json!({
                "parcel": id,
                "placement": d.placement,
                "bin_full": d.placement.is_none(),
                "mode": st.line.mode(),
                "planner": st.line.planner_name(),
                "fallback": e.fell_back,
                "trials": e.trials,
                "plan_ends": e.plan_ends,
                "time_from": from.map(TimeFrom::as_str),
                "budget_ms": e.budget_ms,
                "reused": e.reused,
                "ms": ms,
                "latency_ms": latency,
                "deadline_ms": deadline_ms,
                "late": late,
                "explanation": e,
            }),
        );
        if let Ok(slot) = self.slot(line) {
            Self::publish(slot);
        }
        v
    }
}
