//! The line-controller protocol: newline-delimited JSON, one object per line. Every request
//! gets exactly one reply (`ack`, `placement` or `error`); a connection that sent `watch` also
//! gets `view` messages as its lines change. `docs/reference/protocol.md` documents it, with a JSON schema
//! per message under `schemas/protocol/`.

use serde::Serialize;
use serde_json::{Map, Value, json};

use crate::line::Mode;
use crate::parcel::Dims;

/// The longest request line accepted, in bytes.
pub const MAX_LINE: usize = 64 * 1024;

/// The longest parcel id accepted, in bytes (a barcode or an RFID tag fits many times over).
pub const MAX_ID: usize = 128;

/// The longest `deadline_ms` a `plan` may ask for: 10 minutes.
pub const MAX_DEADLINE_MS: f64 = 600_000.0;

/// A request from a line controller (or a console). Both ends use this one type: a client
/// serializes it (`serde`, tagged by `type`), the service reads it with [`parse`], which checks
/// every field's range and names the field at fault. The test `every_request_round_trips` holds
/// the two to each other.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Request {
    /// A parcel joins the line's queue.
    Scan {
        id: String,
        #[serde(serialize_with = "dims_as_array")]
        dims: Dims,
        #[serde(skip_serializing_if = "Option::is_none")]
        grasp: Option<[f32; 2]>,
        #[serde(skip_serializing_if = "Option::is_none")]
        weight_kg: Option<f32>,
    },
    /// Plan the placement of the front parcel, answering within `deadline_ms` if given.
    Plan {
        #[serde(skip_serializing_if = "Option::is_none")]
        deadline_ms: Option<f64>,
    },
    /// What the arm did with parcel `id`.
    Placed {
        id: String,
        x: u16,
        y: u16,
        #[serde(skip_serializing_if = "Option::is_none")]
        z: Option<u16>,
        orientation: u8,
    },
    /// The cage was taken away; start an empty one.
    BinClosed { reason: String },
    /// Switch the line's planner.
    Mode { mode: Mode, by: String },
    /// The line's state (queue, bin, mode), for a controller that (re)connects.
    Status,
    /// Send this connection a `view` of each line now and after every change.
    Watch,
    /// The first request on a service that listens beyond loopback: the shared token.
    Hello { token: String },
}

/// `dims` on the wire: `[l, w, h]`.
fn dims_as_array<S: serde::Serializer>(d: &Dims, s: S) -> Result<S::Ok, S::Error> {
    [d.l, d.w, d.h].serialize(s)
}

/// A request with what every request carries.
#[derive(Clone, Debug, PartialEq)]
pub struct Envelope {
    pub line: u32,
    /// Echoed in the reply, so a client can match replies to requests.
    pub req: Option<Value>,
    pub request: Request,
}

impl Envelope {
    /// `request` to line `line`, with no `req`.
    pub fn to(line: u32, request: Request) -> Envelope {
        Envelope {
            line,
            req: None,
            request,
        }
    }
}

/// On the wire: the request's fields beside `type`, `line` and (if any) `req`.
impl Serialize for Envelope {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut v = serde_json::to_value(&self.request).map_err(serde::ser::Error::custom)?;
        if let Value::Object(o) = &mut v {
            o.insert("line".into(), json!(self.line));
            if let Some(r) = &self.req {
                o.insert("req".into(), r.clone());
            }
        }
        v.serialize(s)
    }
}

/// Why a request was refused: a code a program can act on, the field at fault and a message.
#[derive(Clone, Debug, PartialEq)]
pub struct ProtoError {
    pub code: &'static str,
    pub field: Option<String>,
    pub message: String,
}

impl ProtoError {
    pub fn new(code: &'static str, field: Option<&str>, message: impl Into<String>) -> Self {
        ProtoError {
            code,
            field: field.map(str::to_string),
            message: message.into(),
        }
    }
}

impl std::fmt::Display for ProtoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.field {
            Some(field) => write!(f, "{} (field `{field}`): {}", self.code, self.message),
            None => write!(f, "{}: {}", self.code, self.message),
        }
    }
}

fn bad(field: &str, msg: impl Into<String>) -> ProtoError {
    ProtoError::new("bad_field", Some(field), msg)
}

fn missing(field: &str, what: &str) -> ProtoError {
    ProtoError::new(
        "missing_field",
        Some(field),
        format!("`{field}` is required: {what}"),
    )
}

fn text(o: &Map<String, Value>, field: &str, what: &str) -> Result<String, ProtoError> {
    match o.get(field) {
        None | Some(Value::Null) => Err(missing(field, what)),
        Some(Value::String(s)) if s.trim().is_empty() => Err(bad(field, "must not be empty")),
        Some(Value::String(s)) => Ok(s.clone()),
        Some(v) => Err(bad(field, format!("must be a string, got {v}"))),
    }
}

/// A whole number in `lo..=hi` (JSON numbers like `3.0` count).
fn whole(v: &Value, field: &str, lo: u64, hi: u64) -> Result<u64, ProtoError> {
    let n = match v {
        Value::Number(n) => n.as_u64().or_else(|| {
            n.as_f64()
                .filter(|f| f.fract() == 0.0 && *f >= 0.0)
                .map(|f| f as u64)
        }),
        _ => None,
    };
    match n {
        Some(n) if (lo..=hi).contains(&n) => Ok(n),
        _ => Err(bad(
            field,
            format!("must be a whole number from {lo} to {hi}, got {v}"),
        )),
    }
}

fn number(v: &Value, field: &str) -> Result<f64, ProtoError> {
    match v.as_f64() {
        Some(f) if f.is_finite() => Ok(f),
        _ => Err(bad(field, format!("must be a number, got {v}"))),
    }
}

/// A parcel id: text of at most [`MAX_ID`] bytes.
fn parcel_id(o: &Map<String, Value>) -> Result<String, ProtoError> {
    let id = text(o, "id", "the parcel's id")?;
    if id.len() > MAX_ID {
        return Err(bad(
            "id",
            format!("is {} bytes long; an id is at most {MAX_ID}", id.len()),
        ));
    }
    Ok(id)
}

fn optional<'a>(o: &'a Map<String, Value>, field: &str) -> Option<&'a Value> {
    o.get(field).filter(|v| !v.is_null())
}

/// Parses one request line.
pub fn parse(line: &[u8]) -> Result<Envelope, ProtoError> {
    let v: Value = serde_json::from_slice(line).map_err(|e| {
        ProtoError::new(
            "bad_json",
            None,
            format!("not JSON: {e} (one JSON object per line)"),
        )
    })?;
    let Value::Object(o) = v else {
        return Err(ProtoError::new(
            "bad_json",
            None,
            format!("a request is a JSON object, got {v}"),
        ));
    };
    let req = o.get("req").cloned();
    let kind = text(
        &o,
        "type",
        "scan, plan, placed, bin_closed, mode, status, watch or hello",
    )?;
    let line = match optional(&o, "line") {
        Some(v) => whole(v, "line", 1, u32::MAX as u64)? as u32,
        None => 1,
    };
    let request = match kind.as_str() {
        "scan" => {
            let id = parcel_id(&o)?;
            let dims = match o.get("dims") {
                None | Some(Value::Null) => return Err(missing("dims", "[l, w, h] in grid cells")),
                Some(Value::Array(a)) if a.len() == 3 => {
                    let mut d = [0u16; 3];
                    for (i, x) in a.iter().enumerate() {
                        d[i] = whole(x, &format!("dims[{i}]"), 1, u16::MAX as u64)? as u16;
                    }
                    Dims::new(d[0], d[1], d[2])
                }
                Some(v) => {
                    return Err(bad(
                        "dims",
                        format!("must be [l, w, h], three whole numbers of grid cells, got {v}"),
                    ));
                }
            };
            let grasp = match optional(&o, "grasp") {
                None => None,
                Some(Value::Array(a)) if a.len() == 2 => {
                    let gx = number(&a[0], "grasp[0]")?;
                    let gy = number(&a[1], "grasp[1]")?;
                    if gx < 0.0 || gx > dims.l as f64 {
                        return Err(bad(
                            "grasp[0]",
                            format!("{gx} is off the parcel (0 to {})", dims.l),
                        ));
                    }
                    if gy < 0.0 || gy > dims.w as f64 {
                        return Err(bad(
                            "grasp[1]",
                            format!("{gy} is off the parcel (0 to {})", dims.w),
                        ));
                    }
                    Some([gx as f32, gy as f32])
                }
                Some(v) => return Err(bad("grasp", format!("must be [x, y], got {v}"))),
            };
            let weight_kg = match optional(&o, "weight_kg") {
                None => None,
                Some(v) => {
                    let w = number(v, "weight_kg")?;
                    if w <= 0.0 {
                        return Err(bad("weight_kg", format!("must be positive, got {w}")));
                    }
                    if w > crate::parcel::MAX_WEIGHT_KG {
                        return Err(bad(
                            "weight_kg",
                            format!(
                                "{w} kg is past the {} kg a parcel may weigh",
                                crate::parcel::MAX_WEIGHT_KG
                            ),
                        ));
                    }
                    Some(w as f32)
                }
            };
            Request::Scan {
                id,
                dims,
                grasp,
                weight_kg,
            }
        }
        "plan" => {
            let deadline_ms = match optional(&o, "deadline_ms") {
                None => None,
                Some(v) => {
                    let d = number(v, "deadline_ms")?;
                    if !(d > 0.0 && d <= MAX_DEADLINE_MS) {
                        return Err(bad(
                            "deadline_ms",
                            format!(
                                "must be above 0 and at most {MAX_DEADLINE_MS} (10 minutes), got {d}"
                            ),
                        ));
                    }
                    Some(d)
                }
            };
            Request::Plan { deadline_ms }
        }
        "placed" => {
            let id = parcel_id(&o)?;
            let coord = |f: &str| match o.get(f) {
                None | Some(Value::Null) => Err(missing(f, "grid cells from the cage's corner")),
                Some(v) => Ok(whole(v, f, 0, u16::MAX as u64)? as u16),
            };
            let (x, y) = (coord("x")?, coord("y")?);
            let z = match optional(&o, "z") {
                None => None,
                Some(v) => Some(whole(v, "z", 0, u16::MAX as u64)? as u16),
            };
            let orientation = match o.get("orientation") {
                None | Some(Value::Null) => {
                    return Err(missing(
                        "orientation",
                        "the index the plan gave (0 = as scanned)",
                    ));
                }
                Some(v) => whole(v, "orientation", 0, 5)? as u8,
            };
            Request::Placed {
                id,
                x,
                y,
                z,
                orientation,
            }
        }
        "bin_closed" => Request::BinClosed {
            reason: match optional(&o, "reason") {
                None => "full".to_string(),
                Some(_) => text(&o, "reason", "why the cage was closed")?,
            },
        },
        "mode" => {
            let m = text(&o, "mode", "PROD or MPC")?;
            let mode = match m.to_ascii_uppercase().as_str() {
                "PROD" => Mode::Prod,
                "MPC" => Mode::Mpc,
                _ => return Err(bad("mode", format!("must be PROD or MPC, got `{m}`"))),
            };
            let by = match optional(&o, "by") {
                None => "line controller".to_string(),
                Some(_) => text(&o, "by", "who switched")?,
            };
            Request::Mode { mode, by }
        }
        "status" => Request::Status,
        "watch" => Request::Watch,
        "hello" => Request::Hello {
            token: match o.get("token") {
                Some(Value::String(t)) => t.clone(),
                None | Some(Value::Null) => return Err(missing("token", "the service's token")),
                Some(v) => return Err(bad("token", format!("must be a string, got {v}"))),
            },
        },
        other => {
            return Err(ProtoError::new(
                "unknown_type",
                Some("type"),
                format!(
                    "`{other}` is not a request: scan, plan, placed, bin_closed, mode, status, watch or hello"
                ),
            ));
        }
    };
    Ok(Envelope { line, req, request })
}

/// The reply `kind` to a request, with its fields, the line and the echoed `req`.
pub fn reply(kind: &str, line: Option<u32>, req: &Option<Value>, fields: Value) -> Value {
    let mut o = Map::new();
    o.insert("type".into(), json!(kind));
    if let Some(l) = line {
        o.insert("line".into(), json!(l));
    }
    if let Some(r) = req {
        o.insert("req".into(), r.clone());
    }
    if let Value::Object(f) = fields {
        o.extend(f);
    }
    Value::Object(o)
}

/// The `error` reply for `e`.
pub fn error_reply(e: &ProtoError, line: Option<u32>, req: &Option<Value>) -> Value {
    reply(
        "error",
        line,
        req,
        json!({"code": e.code, "field": e.field, "message": e.message}),
    )
}

/// The name of a request type, for `ack`'s `of`.
pub fn type_name(r: &Request) -> &'static str {
    match r {
        Request::Scan { .. } => "scan",
        Request::Plan { .. } => "plan",
        Request::Placed { .. } => "placed",
        Request::BinClosed { .. } => "bin_closed",
        Request::Mode { .. } => "mode",
        Request::Status => "status",
        Request::Watch => "watch",
        Request::Hello { .. } => "hello",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(s: &str) -> ProtoError {
        parse(s.as_bytes()).unwrap_err()
    }

    #[test]
    fn requests_parse_with_defaults() {
        let e = parse(br#"{"type":"scan","id":"A1","dims":[30,20,10],"grasp":[15,10],"req":7}"#)
            .unwrap();
        assert_eq!(e.line, 1);
        assert_eq!(e.req, Some(json!(7)));
        assert_eq!(
            e.request,
            Request::Scan {
                id: "A1".into(),
                dims: Dims::new(30, 20, 10),
                grasp: Some([15.0, 10.0]),
                weight_kg: None
            }
        );
        let e = parse(br#"{"type":"placed","line":3,"id":"A1","x":0,"y":4.0,"orientation":1}"#)
            .unwrap();
        assert_eq!(e.line, 3);
        assert!(matches!(
            e.request,
            Request::Placed {
                y: 4,
                z: None,
                orientation: 1,
                ..
            }
        ));
        assert_eq!(
            parse(br#"{"type":"mode","mode":"mpc"}"#).unwrap().request,
            Request::Mode {
                mode: Mode::Mpc,
                by: "line controller".into()
            }
        );
        assert_eq!(
            parse(br#"{"type":"bin_closed"}"#).unwrap().request,
            Request::BinClosed {
                reason: "full".into()
            }
        );
    }

    #[test]
    fn every_bad_request_names_its_field() {
        assert_eq!(err("{not json").code, "bad_json");
        assert_eq!(err("[1,2]").code, "bad_json");
        let e = err(r#"{"id":"A"}"#);
        assert_eq!(
            (e.code, e.field.as_deref()),
            ("missing_field", Some("type"))
        );
        let e = err(r#"{"type":"teleport"}"#);
        assert_eq!((e.code, e.field.as_deref()), ("unknown_type", Some("type")));
        let e = err(r#"{"type":"scan","dims":[1,2,3]}"#);
        assert_eq!(e.field.as_deref(), Some("id"));
        let e = err(r#"{"type":"scan","id":"A","dims":[1,0,3]}"#);
        assert_eq!((e.code, e.field.as_deref()), ("bad_field", Some("dims[1]")));
        let e = err(r#"{"type":"scan","id":"A","dims":[1,-2,3]}"#);
        assert_eq!(e.field.as_deref(), Some("dims[1]"));
        let e = err(r#"{"type":"scan","id":"A","dims":[1,2.5,3]}"#);
        assert_eq!(e.field.as_deref(), Some("dims[1]"));
        let e = err(r#"{"type":"scan","id":"A","dims":"big"}"#);
        assert_eq!(e.field.as_deref(), Some("dims"));
        // Finite as f64, infinite as the f32 a parcel keeps: refused, named.
        let e = err(r#"{"type":"scan","id":"A","dims":[1,2,3],"weight_kg":1e39}"#);
        assert_eq!(
            (e.code, e.field.as_deref()),
            ("bad_field", Some("weight_kg"))
        );
        let e = err(r#"{"type":"scan","id":"A","dims":[4,4,4],"grasp":[9,1]}"#);
        assert_eq!(e.field.as_deref(), Some("grasp[0]"));
        let e = err(r#"{"type":"scan","id":"","dims":[4,4,4]}"#);
        assert_eq!(e.field.as_deref(), Some("id"));
        let e = err(r#"{"type":"plan","deadline_ms":-5}"#);
        assert_eq!(e.field.as_deref(), Some("deadline_ms"));
        let e = err(r#"{"type":"plan","deadline_ms":1e308}"#);
        assert_eq!(e.field.as_deref(), Some("deadline_ms"));
        assert!(e.message.contains("at most 600000"), "{}", e.message);
        let e = err(r#"{"type":"plan","line":0}"#);
        assert_eq!(e.field.as_deref(), Some("line"));
        let e = err(r#"{"type":"placed","id":"A","x":1,"orientation":0}"#);
        assert_eq!((e.code, e.field.as_deref()), ("missing_field", Some("y")));
        let e = err(r#"{"type":"placed","id":"A","x":1,"y":2,"orientation":9}"#);
        assert_eq!(e.field.as_deref(), Some("orientation"));
        let e = err(r#"{"type":"mode","mode":"fast"}"#);
        assert_eq!(e.field.as_deref(), Some("mode"));
        assert!(e.to_string().contains("PROD or MPC"), "{e}");
    }

    /// What a client serializes is what the service parses, for every request type.
    #[test]
    fn every_request_round_trips() {
        let requests = [
            Request::Scan {
                id: "A1".into(),
                dims: Dims::new(30, 20, 10),
                grasp: Some([15.0, 10.5]),
                weight_kg: Some(2.5),
            },
            Request::Scan {
                id: "B".into(),
                dims: Dims::new(1, 2, 3),
                grasp: None,
                weight_kg: None,
            },
            Request::Plan {
                deadline_ms: Some(80.0),
            },
            Request::Plan { deadline_ms: None },
            Request::Placed {
                id: "A1".into(),
                x: 3,
                y: 4,
                z: Some(5),
                orientation: 2,
            },
            Request::Placed {
                id: "A1".into(),
                x: 0,
                y: 0,
                z: None,
                orientation: 0,
            },
            Request::BinClosed {
                reason: "shipped".into(),
            },
            Request::Mode {
                mode: Mode::Mpc,
                by: "console operator".into(),
            },
            Request::Status,
            Request::Watch,
            Request::Hello {
                token: "s3cret".into(),
            },
        ];
        let types: std::collections::BTreeSet<&str> = requests.iter().map(type_name).collect();
        assert_eq!(types.len(), 8, "every type: {types:?}");
        for (i, request) in requests.into_iter().enumerate() {
            let mut e = Envelope::to(1 + i as u32, request);
            if i % 2 == 0 {
                e.req = Some(json!(i));
            }
            let wire = serde_json::to_vec(&e).unwrap();
            assert_eq!(
                parse(&wire).unwrap(),
                e,
                "{}",
                String::from_utf8_lossy(&wire)
            );
            assert_eq!(
                serde_json::from_slice::<Value>(&wire).unwrap()["type"],
                type_name(&e.request)
            );
        }
    }
}
