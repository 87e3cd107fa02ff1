//! A reader of MCAP files that survives any damage: it never panics, never allocates more than
//! the input justifies, and treats a damaged record as a damaged byte range, not as the end of
//! the file.
//!
//! It walks the file record by record (opcode, length, body), checking every length against
//! the bytes that remain and against the record it sits in before reading or allocating. A
//! chunk is decompressed (zstd, lz4 or none) through a reader capped at its declared
//! uncompressed size (itself capped at [`MAX_CHUNK`] and at 256× the compressed bytes), and
//! kept only if its size and CRC check out and every record inside parses. When a record does
//! not parse (a flipped byte in a length, an opcode, a compressed stream), the reader records
//! the damaged range and searches forward for the next chunk that verifies (or the data-end
//! record) and goes on from there, so every intact chunk after the damage is still read.
//! Messages outside chunks are kept when they parse and their data is valid JSON (our
//! encoding), having no CRC of their own.
//!
//! Written by hand rather than through the `mcap` crate's reader: that reader stops at the first
//! damaged chunk, and a flipped byte in a chunk's header made it allocate the declared size
//! (`capacity overflow`, or an abort on a 4 EiB allocation).

use std::collections::BTreeMap;
use std::io::Read;
use std::ops::Range;

pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";
/// The largest uncompressed chunk accepted (our writer's chunks are a few hundred KiB).
pub const MAX_CHUNK: u64 = 256 << 20;
/// The largest compression ratio accepted for a chunk.
const MAX_RATIO: u64 = 256;

pub(super) const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
pub(super) const OP_CHUNK: u8 = 0x06;
const OP_MESSAGE_INDEX: u8 = 0x07;
const OP_STATISTICS: u8 = 0x0B;
const OP_METADATA: u8 = 0x0C;
const OP_SUMMARY_OFFSET: u8 = 0x0E;
const OP_DATA_END: u8 = 0x0F;

/// A schema record.
#[derive(Clone, Debug, PartialEq)]
pub struct Schema {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel record.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
}

/// A message record, with where it was found.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub data: Vec<u8>,
    /// Byte offset of the record (of its chunk, for a message in a chunk).
    pub offset: u64,
}

/// A byte range the reader skipped, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Damage {
    pub range: Range<u64>,
    pub reason: String,
}

/// Everything intact in a file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scan {
    pub schemas: BTreeMap<u16, Schema>,
    pub channels: BTreeMap<u16, Channel>,
    pub messages: Vec<Message>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Skipped ranges, in file order.
    pub damaged: Vec<Damage>,
    /// The file ends with a footer and the closing magic.
    pub footer: bool,
    /// The message count of the summary's statistics record, where there is one (a finished
    /// file's; it survives damage in the data section, which the end record after the last
    /// chunk may not).
    pub statistics_messages: Option<u64>,
    /// Where the data stopped early (the file was cut off): the offset and why.
    pub truncated: Option<(u64, String)>,
}

/// A bounds-checked reader over one record's body.
struct Body<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Body<'a> {
    fn new(b: &'a [u8]) -> Self {
        Body { b, at: 0 }
    }
    fn take(&mut self, n: u64) -> Option<&'a [u8]> {
        let n = usize::try_from(n).ok()?;
        let end = self.at.checked_add(n)?;
        let s = self.b.get(self.at..end)?;
        self.at = end;
        Some(s)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn string(&mut self) -> Option<String> {
        let n = self.u32()?;
        String::from_utf8(self.take(n as u64)?.to_vec()).ok()
    }
    fn bytes32(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()?;
        self.take(n as u64)
    }
    fn map(&mut self) -> Option<BTreeMap<String, String>> {
        let n = self.u32()?;
        let mut inner = Body::new(self.take(n as u64)?);
        let mut out = BTreeMap::new();
        while inner.at < inner.b.len() {
            let k = inner.string()?;
            let v = inner.string()?;
            out.insert(k, v);
        }
        Some(out)
    }
    fn rest(&mut self) -> &'a [u8] {
        let s = &self.b[self.at..];
        self.at = self.b.len();
        s
    }
    fn done(&self) -> bool {
        self.at == self.b.len()
    }
}

/// Why no record could be framed at an offset (kept cheap: the resync search meets one at
/// nearly every byte it tries; [`Fault::describe`] words it once, for the report).
#[derive(Clone, Copy, Debug)]
enum Fault {
    /// Fewer than 9 bytes left.
    Header { left: usize },
    /// The length runs past the end.
    Length { op: u8, len: u64, left: u64 },
}

impl Fault {
    fn describe(self) -> String {
        match self {
            Fault::Header { left } => format!("cut off in a record header ({left} bytes left)"),
            Fault::Length { op, len, left } => {
                format!("a record (opcode {op:#04x}) says it has {len} bytes, and {left} are left")
            }
        }
    }
}

/// The record framed at `pos` of `b`: (opcode, body, end offset).
fn frame(b: &[u8], pos: usize) -> Result<(u8, &[u8], usize), Fault> {
    let left = b.len().saturating_sub(pos);
    if left < 9 {
        return Err(Fault::Header { left });
    }
    let op = b[pos];
    let mut len = [0u8; 8];
    len.copy_from_slice(&b[pos + 1..pos + 9]);
    let len = u64::from_le_bytes(len);
    let start = pos + 9;
    let left = (b.len() - start) as u64;
    if len > left {
        return Err(Fault::Length { op, len, left });
    }
    let end = start + len as usize;
    Ok((op, &b[start..end], end))
}

/// [`frame`], with the fault worded.
fn record_at(b: &[u8], pos: usize) -> Result<(u8, &[u8], usize), String> {
    frame(b, pos).map_err(Fault::describe)
}

/// What a chunk holds, decoded and checked.
fn open_chunk(body: &[u8]) -> Result<Vec<u8>, String> {
    let mut c = Body::new(body);
    let bad = |what: &str| format!("chunk: {what}");
    let _start = c.u64().ok_or_else(|| bad("no start time"))?;
    let _end = c.u64().ok_or_else(|| bad("no end time"))?;
    let size = c.u64().ok_or_else(|| bad("no uncompressed size"))?;
    let crc = c.u32().ok_or_else(|| bad("no CRC"))?;
    let compression = c.string().ok_or_else(|| bad("bad compression name"))?;
    let n = c.u64().ok_or_else(|| bad("no records length"))?;
    let records = c
        .take(n)
        .ok_or_else(|| bad(&format!("its records say {n} bytes, past the record's end")))?;
    if !c.done() {
        return Err(bad("bytes after its records"));
    }
    let cap = MAX_CHUNK.min((records.len() as u64).saturating_mul(MAX_RATIO) + 4096);
    if size > cap {
        return Err(bad(&format!(
            "declares {size} bytes uncompressed from {} compressed (at most {cap} accepted)",
            records.len()
        )));
    }
    let mut out = Vec::new();
    let read = match compression.as_str() {
        "" => {
            out.extend_from_slice(records);
            Ok(out.len())
        }
        "zstd" => zstd::stream::read::Decoder::new(records)
            .and_then(|d| d.take(size + 1).read_to_end(&mut out)),
        "lz4" => lz4::Decoder::new(records).and_then(|d| d.take(size + 1).read_to_end(&mut out)),
        other => return Err(bad(&format!("unknown compression `{other}`"))),
    };
    read.map_err(|e| bad(&format!("does not decompress: {e}")))?;
    if out.len() as u64 != size {
        return Err(bad(&format!(
            "decompresses to {} bytes, and says {size}",
            out.len()
        )));
    }
    if crc != 0 && crc32fast::hash(&out) != crc {
        return Err(bad("its CRC does not match its data"));
    }
    Ok(out)
}

/// The records inside a verified chunk, all or none: (schemas, channels, messages).
type Inner = (Vec<(u16, Schema)>, Vec<(u16, Channel)>, Vec<Message>);

fn chunk_records(data: &[u8], offset: u64) -> Result<Inner, String> {
    let mut out: Inner = (Vec::new(), Vec::new(), Vec::new());
    let mut pos = 0;
    while pos < data.len() {
        let (op, body, end) = record_at(data, pos).map_err(|e| format!("inside a chunk: {e}"))?;
        match op {
            OP_SCHEMA => out
                .0
                .push(schema(body).ok_or("inside a chunk: a bad schema record")?),
            OP_CHANNEL => out
                .1
                .push(channel(body).ok_or("inside a chunk: a bad channel record")?),
            OP_MESSAGE => out
                .2
                .push(message(body, offset).ok_or("inside a chunk: a bad message record")?),
            _ => {}
        }
        pos = end;
    }
    Ok(out)
}

fn schema(body: &[u8]) -> Option<(u16, Schema)> {
    let mut b = Body::new(body);
    let id = b.u16()?;
    let name = b.string()?;
    let encoding = b.string()?;
    let data = b.bytes32()?.to_vec();
    b.done().then_some((
        id,
        Schema {
            name,
            encoding,
            data,
        },
    ))
}

fn channel(body: &[u8]) -> Option<(u16, Channel)> {
    let mut b = Body::new(body);
    let id = b.u16()?;
    let schema_id = b.u16()?;
    let topic = b.string()?;
    let message_encoding = b.string()?;
    let _meta = b.map()?;
    b.done().then_some((
        id,
        Channel {
            schema_id,
            topic,
            message_encoding,
        },
    ))
}

fn message(body: &[u8], offset: u64) -> Option<Message> {
    let mut b = Body::new(body);
    let channel_id = b.u16()?;
    let sequence = b.u32()?;
    let log_time = b.u64()?;
    let _publish_time = b.u64()?;
    Some(Message {
        channel_id,
        sequence,
        log_time,
        data: b.rest().to_vec(),
        offset,
    })
}

fn metadata(body: &[u8]) -> Option<(String, BTreeMap<String, String>)> {
    let mut b = Body::new(body);
    let name = b.string()?;
    let map = b.map()?;
    b.done().then_some((name, map))
}

/// Whether a chunk that verifies (or the data-end record) starts at `pos`: where reading can
/// safely go on after damage.
fn resumes_at(b: &[u8], pos: usize) -> bool {
    if !matches!(b[pos], OP_CHUNK | OP_DATA_END) {
        return false;
    }
    match frame(b, pos) {
        Ok((OP_CHUNK, body, _)) => open_chunk(body).is_ok_and(|d| chunk_records(&d, 0).is_ok()),
        Ok((OP_DATA_END, body, end)) => {
            body.len() == 4 && (end == b.len() || frame(b, end).is_ok())
        }
        _ => false,
    }
}

/// Takes a schema or channel defined outside chunks (the summary's copies among them), which
/// no CRC covers: for an id not yet defined it is the definition (a chunk read later, whose CRC
/// verified it, still overrides it); one that contradicts what a chunk already gave is damage,
/// and the chunk's stands (a flipped byte in the summary's copy of a channel's topic would
/// otherwise file every message of that channel under a topic it never had).
fn define_outside<T: PartialEq>(
    defined: &mut BTreeMap<u16, T>,
    id: u16,
    v: T,
    range: std::ops::Range<u64>,
    what: &str,
    damaged: &mut Vec<Damage>,
) {
    match defined.get(&id) {
        None => {
            defined.insert(id, v);
        }
        Some(known) if *known != v => damaged.push(Damage {
            range,
            reason: format!("a {what} record outside chunks contradicts the chunks' {what} {id}"),
        }),
        Some(_) => {}
    }
}

/// Whether a message index body is exactly its frame: a channel id (u16), then the byte length
/// (u32) of its (timestamp, offset) pairs, 16 bytes each, and nothing more.
fn message_index_frames(body: &[u8]) -> bool {
    let Some(len) = body.get(2..6) else {
        return false;
    };
    let len = u32::from_le_bytes(len.try_into().unwrap_or([0; 4])) as usize;
    len.is_multiple_of(16) && body.len() == 6 + len
}

impl Scan {
    /// Reads `b`, an MCAP file whose leading magic may be damaged (the caller checks that it
    /// is one).
    ///
    /// After damage it resumes at the next chunk that verifies, searching from the end of the
    /// last chunk read: a flipped length in a record between chunks (a message index, say) can
    /// frame the next records wrongly and fail only past the next chunk's start, and a search
    /// from the failure would drop that intact chunk.
    pub fn of(b: &[u8]) -> Scan {
        let mut s = Scan::default();
        if b.get(..MAGIC.len()) != Some(MAGIC) {
            s.damaged.push(Damage {
                range: 0..MAGIC.len().min(b.len()) as u64,
                reason: "the leading magic is damaged".into(),
            });
        }
        let mut pos = MAGIC.len();
        // Where the last record that verified (a chunk, by its CRC and sizes) ended.
        let mut sure = pos;
        while pos < b.len() {
            if b.len() - pos == MAGIC.len() && &b[pos..] == MAGIC {
                break;
            }
            let parsed = record_at(b, pos).and_then(|(op, body, end)| {
                s.take(op, body, pos as u64)?;
                Ok((op, end))
            });
            match parsed {
                Ok((op, end)) => {
                    if op == OP_FOOTER && &b[end..] == MAGIC {
                        s.footer = true;
                    }
                    if op == OP_CHUNK {
                        sure = end;
                    }
                    pos = end;
                }
                Err(reason) => {
                    // Search forward for the next place reading can resume, from the last
                    // record that verified (or just past this one, if it was that).
                    let from = if sure < pos { sure } else { pos + 1 };
                    let next = (from..b.len().saturating_sub(8)).find(|&p| resumes_at(b, p));
                    match next {
                        Some(p) => {
                            s.damaged.push(Damage {
                                range: pos.min(from) as u64..p.max(pos + 1) as u64,
                                reason,
                            });
                            // What was taken from p on is read again from there.
                            s.messages.retain(|m| m.offset < p as u64);
                            pos = p;
                            // A later failure searches on from past p, never from p again (a
                            // data-end record found before damage in the summary would be found
                            // again and again).
                            sure = p + 1;
                        }
                        None => {
                            let tail = s.last_good_tail(b, pos);
                            if tail {
                                s.truncated = Some((pos as u64, format!("cut off: {reason}")));
                            } else {
                                s.damaged.push(Damage {
                                    range: pos as u64..b.len() as u64,
                                    reason,
                                });
                            }
                            break;
                        }
                    }
                }
            }
        }
        if pos >= b.len() && !s.footer && s.truncated.is_none() {
            s.truncated = Some((
                b.len() as u64,
                "the file ends without a footer (the writer did not finish)".into(),
            ));
        }
        s
    }

    /// Whether the unreadable rest from `pos` looks like a file cut off mid-record (rather than
    /// damage in the middle): the record there runs past the end of the file.
    fn last_good_tail(&self, b: &[u8], pos: usize) -> bool {
        match b.get(pos..pos + 9) {
            None => true,
            Some(h) => {
                let len = u64::from_le_bytes(h[1..9].try_into().unwrap_or([0; 8]));
                len > (b.len() - pos - 9) as u64 && (1..=0x0F).contains(&h[0])
            }
        }
    }

    /// Takes one top-level record.
    fn take(&mut self, op: u8, body: &[u8], offset: u64) -> Result<(), String> {
        match op {
            // Records of a fixed frame are checked against it: a flipped length in one of them
            // (a message index sits after every chunk) can otherwise frame a stretch holding an
            // intact chunk as its body and step over the chunk unseen.
            OP_MESSAGE_INDEX => message_index_frames(body)
                .then_some(())
                .ok_or_else(|| "a message index whose length does not frame it".into()),
            OP_DATA_END if body.len() != 4 => Err("a data-end record of the wrong length".into()),
            OP_SUMMARY_OFFSET if body.len() != 17 => {
                Err("a summary-offset record of the wrong length".into())
            }
            OP_STATISTICS => {
                let count = body
                    .get(..8)
                    .ok_or("a statistics record too short for its count")?;
                self.statistics_messages =
                    Some(u64::from_le_bytes(count.try_into().expect("8 bytes")));
                Ok(())
            }
            OP_HEADER | OP_FOOTER | OP_DATA_END | 0x08..=0x0A | 0x0D | OP_SUMMARY_OFFSET => Ok(()),
            OP_SCHEMA => {
                let (id, sc) = schema(body).ok_or("a bad schema record")?;
                let range = offset..offset + 9 + body.len() as u64;
                define_outside(
                    &mut self.schemas,
                    id,
                    sc,
                    range,
                    "schema",
                    &mut self.damaged,
                );
                Ok(())
            }
            OP_CHANNEL => {
                let (id, ch) = channel(body).ok_or("a bad channel record")?;
                let range = offset..offset + 9 + body.len() as u64;
                define_outside(
                    &mut self.channels,
                    id,
                    ch,
                    range,
                    "channel",
                    &mut self.damaged,
                );
                Ok(())
            }
            OP_MESSAGE => {
                let m = message(body, offset).ok_or("a bad message record")?;
                if serde_json::from_slice::<serde::de::IgnoredAny>(&m.data).is_err() {
                    return Err("a message outside chunks whose data is not JSON".into());
                }
                self.messages.push(m);
                Ok(())
            }
            OP_CHUNK => {
                let data = open_chunk(body)?;
                let (schemas, channels, messages) = chunk_records(&data, offset)?;
                self.schemas.extend(schemas);
                self.channels.extend(channels);
                self.messages.extend(messages);
                Ok(())
            }
            OP_METADATA => {
                self.metadata
                    .push(metadata(body).ok_or("a bad metadata record")?);
                Ok(())
            }
            // Private records (the spec reserves 0x80 and up for them): not ours, not damage.
            0x80..=0xFF => Ok(()),
            other => Err(format!("unknown opcode {other:#04x}")),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn sample(name: &str) -> Vec<u8> {
        std::fs::read(format!("{}/sample-logs/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
    }

    #[test]
    fn a_whole_log_reads_in_full() {
        let b = sample("jd-mpc.mcap");
        let s = Scan::of(&b);
        assert!(
            s.footer && s.damaged.is_empty() && s.truncated.is_none(),
            "{s:?}"
        );
        assert!(s.messages.len() > 100);
        assert_eq!(s.schemas.len(), crate::record::SCHEMAS.len());
        assert!(s.channels.values().any(|c| c.topic == "/line/1/decision"));
    }

    /// A byte in the middle of the middle chunk of an intact log (for damage tests).
    pub(crate) fn middle_of_a_middle_chunk(b: &[u8]) -> usize {
        let chunks: Vec<_> = records(b).into_iter().filter(|r| r.1 == 0x06).collect();
        assert!(chunks.len() >= 3, "{} chunks", chunks.len());
        let (start, _, end) = chunks[chunks.len() / 2];
        (start + end) / 2
    }

    /// The top-level records of an intact file: (offset, opcode, end).
    fn records(b: &[u8]) -> Vec<(usize, u8, usize)> {
        let mut out = Vec::new();
        let mut pos = MAGIC.len();
        while pos + MAGIC.len() < b.len() {
            let (op, _, end) = frame(b, pos).expect("an intact file frames");
            out.push((pos, op, end));
            pos = end;
        }
        out
    }

    /// The record-header sweep on a sample log: the first `bytes` header bytes (the opcode,
    /// then the length's, lowest first) of every top-level record, each flipped by every mask.
    /// Every chunk the flip did not touch must be read whole (its messages all kept), and no
    /// message may be kept that the intact file lacks. The chunks are counted by framing the
    /// intact file, apart from the reader under test. Returns (flips, read as damaged).
    fn sweep(name: &str, bytes: usize, masks: &[u8]) -> (usize, usize) {
        let b = sample(name);
        let recs = records(&b);
        let whole = Scan::of(&b);
        let per_chunk = |offset: usize| {
            whole
                .messages
                .iter()
                .filter(move |m| m.offset == offset as u64)
        };
        let chunks: Vec<(usize, usize)> = recs
            .iter()
            .filter(|r| r.1 == OP_CHUNK)
            .map(|r| (r.0, r.2))
            .collect();
        assert!(chunks.len() > 5, "{} chunks", chunks.len());
        let (mut flips, mut damaged, mut dropped) = (0, 0, Vec::new());
        for &(at, _, _) in &recs {
            for byte in at..at + bytes {
                for &mask in masks {
                    let mut d = b.clone();
                    d[byte] ^= mask;
                    flips += 1;
                    let s = Scan::of(&d);
                    damaged += usize::from(!s.damaged.is_empty());
                    for m in &s.messages {
                        assert!(
                            whole.messages.contains(m),
                            "{name}: flip {byte}^{mask:#x}: a message the file lacks"
                        );
                    }
                    for &(c0, c1) in chunks.iter().filter(|c| !(c.0..c.1).contains(&byte)) {
                        let kept = per_chunk(c0).filter(|m| s.messages.contains(m)).count();
                        if kept != per_chunk(c0).count() {
                            dropped.push(format!("{byte}^{mask:#x}: chunk {c0}..{c1}"));
                        }
                    }
                }
            }
        }
        eprintln!(
            "record-header sweep of {name}: {flips} flips over {} records ({} chunks), {damaged} read as damaged, {} intact chunks dropped",
            recs.len(),
            chunks.len(),
            dropped.len()
        );
        assert!(
            dropped.is_empty(),
            "{name}: intact chunks dropped: {dropped:?}"
        );
        (flips, damaged)
    }

    /// The sweep's opcode and low length bytes, where a flip frames the next records wrongly
    /// rather than failing at once (the full sweep is the ignored test below).
    #[test]
    fn the_record_header_sweep_keeps_every_intact_chunk() {
        let (flips, damaged) = sweep("pct-policy.mcap", 3, &[0x01, 0xff]);
        assert!(
            flips > 200 && damaged > flips / 2,
            "{flips} flips, {damaged} damaged"
        );
    }

    /// Every opcode and length byte of every record of every sample log, by three masks
    /// (about 10,000 reads; a few minutes): `cargo test --release --lib full_record_header_sweep
    /// -- --ignored --nocapture` prints the figures.
    #[test]
    #[ignore]
    fn full_record_header_sweep() {
        for name in ["jd-mpc.mcap", "jd-policy-then-mpc.mcap", "pct-policy.mcap"] {
            sweep(name, 9, &[0x01, 0x80, 0xff]);
        }
    }

    #[test]
    fn a_damaged_magic_or_a_private_record_loses_nothing() {
        let b = sample("jd-mpc.mcap");
        let whole = Scan::of(&b);
        let mut d = b.clone();
        d[0] ^= 0xff;
        let s = Scan::of(&d);
        assert_eq!(
            s.messages, whole.messages,
            "every chunk after a damaged magic"
        );
        assert_eq!(s.damaged.len(), 1);
        assert_eq!(s.damaged[0].range, 0..8);
        // A private record (opcode 0x80) after the header is skipped, not damage.
        let first = records(&b)[0].2;
        let mut p = b[..first].to_vec();
        p.push(0x80);
        p.extend_from_slice(&3u64.to_le_bytes());
        p.extend_from_slice(b"abc");
        p.extend_from_slice(&b[first..]);
        let s = Scan::of(&p);
        assert!(s.damaged.is_empty(), "{:?}", s.damaged);
        assert_eq!(s.messages.len(), whole.messages.len());
    }

    #[test]
    fn damage_in_one_chunk_loses_that_chunk_only() {
        let b = sample("jd-mpc.mcap");
        let whole = Scan::of(&b);
        // A byte in the middle of a middle chunk (a flip there once made the reader allocate
        // 4 EiB).
        let mut d = b.clone();
        d[middle_of_a_middle_chunk(&b)] ^= 0x36;
        let s = Scan::of(&d);
        assert!(!s.damaged.is_empty(), "the damage is reported");
        assert!(s.messages.len() < whole.messages.len());
        assert!(
            s.messages.len() + 200 > whole.messages.len(),
            "intact chunks after it are read"
        );
        for m in &s.messages {
            assert!(whole.messages.contains(m), "no damaged message is kept");
        }
    }

    /// A message index whose damaged length frames the stretch up to a later record as its
    /// body: taken unchecked, it stepped over the chunk in that stretch unseen and nothing read
    /// as damaged (the sweep found one such flip on the stop-40 sample logs, a length's second
    /// byte ^ 0xff landing on a record boundary in the summary). Checked against its frame, it
    /// is damage, and reading resumes at the chunk.
    #[test]
    fn a_message_index_with_a_damaged_length_does_not_step_over_the_next_chunk() {
        let b = sample("pct-policy.mcap");
        let recs = records(&b);
        let last_chunk = recs.iter().rposition(|r| r.1 == OP_CHUNK).unwrap();
        let index = recs[..last_chunk]
            .iter()
            .rposition(|r| r.1 == OP_MESSAGE_INDEX)
            .unwrap();
        let data_end = recs.iter().position(|r| r.1 == OP_DATA_END).unwrap();
        let whole = Scan::of(&b);
        let in_chunk = |s: &Scan| {
            s.messages
                .iter()
                .filter(|m| m.offset == recs[last_chunk].0 as u64)
                .count()
        };
        assert!(in_chunk(&whole) > 0);
        // The index's length now ends its "body" exactly where the data-end record starts.
        let at = recs[index].0;
        let len = (recs[data_end].0 - at - 9) as u64;
        let mut d = b.clone();
        d[at + 1..at + 9].copy_from_slice(&len.to_le_bytes());
        let s = Scan::of(&d);
        assert!(!s.damaged.is_empty(), "the damaged length reads as damage");
        assert_eq!(
            in_chunk(&s),
            in_chunk(&whole),
            "the chunk after it is read whole"
        );
        assert!(!message_index_frames(&d[at + 9..recs[data_end].0]));
        assert!(message_index_frames(&b[at + 9..recs[index].2]));
    }

    /// A flipped byte in the summary's copy of a channel's topic (no CRC covers it) filed that
    /// channel's messages under the damaged topic (the fuzz test found it on the stop-40 sample
    /// logs). The chunks' channel stands, and the contradiction is damage.
    #[test]
    fn a_damaged_summary_channel_does_not_rename_the_chunks_messages() {
        let b = sample("pct-policy.mcap");
        let recs = records(&b);
        let summary_channel = recs.iter().rposition(|r| r.1 == OP_CHANNEL).unwrap();
        let (at, _, end) = recs[summary_channel];
        let topic = b[at..end].windows(6).position(|w| w == b"/line/").unwrap() + at + 2;
        let mut d = b.clone();
        d[topic] = 0x1b;
        let (whole, s) = (Scan::of(&b), Scan::of(&d));
        assert_eq!(s.channels, whole.channels);
        assert_eq!(s.messages, whole.messages);
        assert_eq!(s.damaged.len(), 1, "{:?}", s.damaged);
        assert!(s.damaged[0].reason.contains("contradicts"));
    }
}
