//! The live line feed: `packline serve` runs lines for a real line controller over TCP
//! (newline-delimited JSON, see `docs/reference/protocol.md`), and the client side that `packline feed`
//! and `packline console --connect` use.

pub mod client;
pub mod protocol;
pub mod resume;
pub mod roles;
pub mod scheduler;
mod service;
pub mod site;

pub use client::{Client, FeedOptions, FeedReport, Message, feed_line, refusal, request};
pub use protocol::{MAX_LINE, ProtoError, Request, parse};
pub use service::{Limits, Service, bind, default_max_connections, reserve_ms};
