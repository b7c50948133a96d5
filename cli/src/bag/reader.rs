//! Streams the messages of an MCAP file without trusting its lengths: every length is
//! checked against the file (and records against [`RECORD_LIMIT`]) before anything is
//! allocated or read, and a file that ends early (a recorder that was killed) yields every
//! complete message and then reports how many bytes at its end could not be read.
//!
//! Each top-level record is read once, straight from the file into its own buffer, and a
//! message's data is a slice of its (uncompressed) chunk: one copy from the page cache per
//! byte, none per message. The `mcap` crate parses the Schema and Channel records.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use bytes::Bytes;
use mcap::records::Record;

use super::QOS_METADATA_KEY;

/// No record (or decompressed chunk) larger than this is accepted: 1 GiB.
pub const RECORD_LIMIT: usize = 1 << 30;
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Why a bag could not be read (past the messages already returned).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic.
    #[error("{} is not an MCAP file (it does not start with the MCAP magic bytes)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The file is damaged inside (not merely cut short).
    #[error("{} is corrupt after {messages} messages: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Messages read before the damage.
        messages: u64,
        /// What the parser said.
        reason: String,
    },
}

/// A channel of the bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Channel id in the file.
    pub id: u16,
    /// Topic name.
    pub topic: String,
    /// Schema name: the ROS type, `pkg/msg/Name`.
    pub type_name: String,
    /// Schema encoding, `ros2msg` for rosbag2.
    pub schema_encoding: String,
    /// Message encoding, `cdr` for rosbag2.
    pub message_encoding: String,
    /// `offered_qos_profiles` metadata, if any.
    pub qos_yaml: Option<String>,
}

/// One message of the bag.
#[derive(Debug, Clone)]
pub struct BagMessage {
    /// Its channel.
    pub channel: Arc<ChannelInfo>,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// When it was recorded (ns since the epoch).
    pub log_time: u64,
    /// When it was published (ns since the epoch).
    pub publish_time: u64,
    /// CDR bytes with the encapsulation header (a slice of the chunk it came in).
    pub data: Bytes,
}

/// How the file ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndStatus {
    /// Footer and closing magic read.
    Complete,
    /// The file ends early; `unreadable_bytes` at its end are an incomplete record.
    Truncated {
        /// Bytes after the last complete top-level record.
        unreadable_bytes: u64,
        /// File length.
        file_len: u64,
    },
}

/// A streaming reader over one MCAP file.
pub struct BagReader {
    path: PathBuf,
    file: File,
    file_len: u64,
    /// Whether the file ends with the closing magic (else a record that runs past the end
    /// is the file being cut short, not damage).
    closed: bool,
    /// Where the next top-level record starts.
    offset: u64,
    /// The records of the chunk being read, where the next one starts in them, and where
    /// the chunk record starts in the file.
    chunk: Option<(Bytes, usize, u64)>,
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, Arc<ChannelInfo>>,
    end: Option<EndStatus>,
    messages: u64,
    failed: bool,
}

const OP_FOOTER_RECORD: u8 = 0x02;
const OP_CHUNK: u8 = 0x06;
/// Message record header: channel id u16, sequence u32, log time u64, publish time u64.
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

impl BagReader {
    /// Opens `path` and checks the magic.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let io = |source| ReadError::Io {
            path: path.to_owned(),
            source,
        };
        let mut file = File::open(path).map_err(io)?;
        let mut magic = [0u8; 8];
        let n = read_full(&mut file, &mut magic).map_err(io)?;
        if n < 8 || &magic != MAGIC {
            return Err(ReadError::NotMcap {
                path: path.to_owned(),
            });
        }
        let file_len = file.metadata().map_err(io)?.len();
        let mut tail = [0u8; 8];
        file.seek(SeekFrom::Start(file_len.saturating_sub(8)))
            .map_err(io)?;
        let closed =
            file_len >= 16 && read_full(&mut file, &mut tail).map_err(io)? == 8 && &tail == MAGIC;
        file.seek(SeekFrom::Start(8)).map_err(io)?;
        Ok(Self {
            path: path.to_owned(),
            file,
            file_len,
            closed,
            offset: 8,
            chunk: None,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            end: None,
            messages: 0,
            failed: false,
        })
    }

    /// How the file ended; `None` until the last message was returned.
    pub fn end_status(&self) -> Option<EndStatus> {
        self.end
    }

    /// The channels seen so far.
    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.channels.values()
    }

    /// The next message; `None` at the end of the file (see [`Self::end_status`]).
    pub fn next_message(&mut self) -> Option<Result<BagMessage, ReadError>> {
        if self.failed || self.end.is_some() {
            return None;
        }
        match self.next_inner() {
            Ok(Some(m)) => {
                self.messages += 1;
                Some(Ok(m))
            }
            Ok(None) => None,
            Err(e) => {
                self.failed = true;
                Some(Err(e))
            }
        }
    }

    fn next_inner(&mut self) -> Result<Option<BagMessage>, ReadError> {
        loop {
            // The records of the current chunk first.
            if let Some((records, at, chunk_at)) = self.chunk.take() {
                if at < records.len() {
                    let Some((opcode, start, end)) = frame(&records, at) else {
                        if self.closed {
                            return Err(
                                self.corrupt("a record inside a chunk runs past the chunk".into())
                            );
                        }
                        // A recorder stopped mid-write (disk full) closes its last chunk
                        // over what it wrote: the record cut there is the file's end.
                        // Counted in file bytes from the chunk record (its records may be
                        // decompressed, so longer than the file).
                        self.end = Some(EndStatus::Truncated {
                            unreadable_bytes: self.file_len.saturating_sub(chunk_at),
                            file_len: self.file_len,
                        });
                        return Ok(None);
                    };
                    self.chunk = Some((records.clone(), end, chunk_at));
                    if let Some(m) = self.record(opcode, &records, start, end)? {
                        return Ok(Some(m));
                    }
                }
                continue;
            }
            // Then the next top-level record.
            let remaining = self.file_len.saturating_sub(self.offset);
            let mut head = [0u8; 9];
            if remaining < 9 {
                return Ok(self.ended(remaining));
            }
            read_exact_at(&mut self.file, self.offset, &mut head).map_err(|e| self.io(e))?;
            let opcode = head[0];
            let len = u64::from_le_bytes([
                head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8],
            ]);
            if len > remaining - 9 {
                if self.closed {
                    return Err(self.corrupt(format!(
                        "record with opcode 0x{opcode:02x} at byte {} claims {len} bytes; {} remain",
                        self.offset,
                        remaining - 9
                    )));
                }
                return Ok(self.ended(remaining));
            }
            let body_at = self.offset + 9;
            self.offset = body_at + len;
            if opcode == OP_FOOTER_RECORD {
                // Without the closing magic after it, the file was still cut short.
                self.end = Some(if self.closed {
                    EndStatus::Complete
                } else {
                    EndStatus::Truncated {
                        unreadable_bytes: self.file_len - self.offset,
                        file_len: self.file_len,
                    }
                });
                return Ok(None);
            }
            if !matches!(opcode, OP_CHUNK | OP_SCHEMA | OP_CHANNEL | OP_MESSAGE) {
                continue; // indexes, statistics, attachments, metadata: not needed to stream
            }
            if len as usize > RECORD_LIMIT {
                return Err(self.corrupt(format!(
                    "record with opcode 0x{opcode:02x} of {len} bytes is over the {RECORD_LIMIT}-byte limit"
                )));
            }
            // The body, straight into its own buffer (zeroed pages from the system, then
            // one copy from the page cache).
            let mut body = vec![0u8; len as usize];
            read_exact_at(&mut self.file, body_at, &mut body).map_err(|e| self.io(e))?;
            let body = Bytes::from(body);
            if opcode == OP_CHUNK {
                self.chunk = Some((self.chunk_records(&body)?, 0, body_at - 9));
                continue;
            }
            if let Some(m) = self.record(opcode, &body, 0, body.len())? {
                return Ok(Some(m));
            }
        }
    }

    /// The end of the file `remaining` bytes before its end: complete after the footer
    /// (handled by the caller), else cut short.
    fn ended(&mut self, remaining: u64) -> Option<BagMessage> {
        self.end = Some(if self.closed && remaining == 8 {
            // Closing magic without a footer record before it: every record was read.
            EndStatus::Complete
        } else {
            EndStatus::Truncated {
                unreadable_bytes: remaining,
                file_len: self.file_len,
            }
        });
        None
    }

    /// The records of a chunk record's body: a slice of it when uncompressed, else the
    /// decompressed records (their size checked against the limit before decompressing).
    fn chunk_records(&self, body: &Bytes) -> Result<Bytes, ReadError> {
        // message_start_time u64, message_end_time u64, uncompressed_size u64,
        // uncompressed_crc u32, compression (u32 length + text), records length u64.
        let bad = |what: &str| self.corrupt(format!("chunk record: {what}"));
        let u64_at = |at: usize| -> Option<u64> {
            Some(u64::from_le_bytes(body.get(at..at + 8)?.try_into().ok()?))
        };
        let uncompressed = u64_at(16).ok_or_else(|| bad("shorter than its header"))?;
        let name_len = body
            .get(28..32)
            .and_then(|b| b.try_into().ok())
            .map(u32::from_le_bytes)
            .ok_or_else(|| bad("shorter than its header"))? as usize;
        let name_end = 32usize
            .checked_add(name_len)
            .filter(|e| *e <= body.len())
            .ok_or_else(|| bad("the compression name runs past the record"))?;
        let compression = std::str::from_utf8(&body[32..name_end])
            .map_err(|_| bad("the compression name is not UTF-8"))?;
        let records_len = u64_at(name_end).ok_or_else(|| bad("shorter than its header"))? as usize;
        let records_at = name_end + 8;
        let records_end = records_at
            .checked_add(records_len)
            .filter(|e| *e <= body.len())
            .ok_or_else(|| bad("its records run past the record"))?;
        let records = body.slice(records_at..records_end);
        if compression.is_empty() {
            return Ok(records);
        }
        if uncompressed as usize > RECORD_LIMIT {
            return Err(bad(&format!(
                "{uncompressed} bytes uncompressed is over the {RECORD_LIMIT}-byte limit"
            )));
        }
        // Streamed, so that memory follows what the data really holds, not what the
        // header claims (a fuzzed 80-byte chunk announced 754 MB).
        let mut out = Vec::with_capacity((uncompressed as usize).min(records.len() * 4 + 4096));
        let limit = uncompressed + 1;
        let read = match compression {
            "zstd" => zstd::stream::read::Decoder::new(&records[..])
                .and_then(|d| d.take(limit).read_to_end(&mut out)),
            "lz4" => {
                lz4::Decoder::new(&records[..]).and_then(|d| d.take(limit).read_to_end(&mut out))
            }
            other => return Err(bad(&format!("unknown compression {other:?}"))),
        };
        read.map_err(|e| bad(&format!("{compression}: {e}")))?;
        if out.len() as u64 != uncompressed {
            return Err(bad(&format!(
                "{} bytes decompressed, {uncompressed} announced",
                out.len()
            )));
        }
        Ok(Bytes::from(out))
    }

    /// One record `buf[start..end]` (its body) with `opcode`: a message, or a schema or
    /// channel taken note of (`None`), or skipped.
    fn record(
        &mut self,
        opcode: u8,
        buf: &Bytes,
        start: usize,
        end: usize,
    ) -> Result<Option<BagMessage>, ReadError> {
        let body = &buf[start..end];
        match opcode {
            OP_MESSAGE => {
                if body.len() < MESSAGE_HEADER {
                    return Err(self.corrupt("message record shorter than its header".into()));
                }
                let channel_id = u16::from_le_bytes([body[0], body[1]]);
                let u64_at = |at: usize| {
                    let mut b = [0u8; 8];
                    b.copy_from_slice(&body[at..at + 8]);
                    u64::from_le_bytes(b)
                };
                let Some(channel) = self.channels.get(&channel_id).cloned() else {
                    return Err(self.corrupt(format!(
                        "message on channel {channel_id} which was never declared"
                    )));
                };
                Ok(Some(BagMessage {
                    channel,
                    sequence: u32::from_le_bytes([body[2], body[3], body[4], body[5]]),
                    log_time: u64_at(6),
                    publish_time: u64_at(14),
                    data: buf.slice(start + MESSAGE_HEADER..end),
                }))
            }
            OP_SCHEMA | OP_CHANNEL => {
                if !strings_fit(opcode, body) {
                    return Err(self.corrupt(format!(
                        "record with opcode 0x{opcode:02x}: a string is longer than the record"
                    )));
                }
                let record = mcap::parse_record(opcode, body)
                    .map_err(|e| self.corrupt(format!("record with opcode 0x{opcode:02x}: {e}")))?;
                match record {
                    Record::Schema { header, data: _ } => {
                        self.schemas
                            .insert(header.id, (header.name.clone(), header.encoding.clone()));
                    }
                    Record::Channel(c) => {
                        let (type_name, schema_encoding) =
                            self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                        let info = ChannelInfo {
                            id: c.id,
                            topic: c.topic.clone(),
                            type_name,
                            schema_encoding,
                            message_encoding: c.message_encoding.clone(),
                            qos_yaml: c.metadata.get(QOS_METADATA_KEY).cloned(),
                        };
                        self.channels.insert(c.id, Arc::new(info));
                    }
                    _ => {}
                }
                Ok(None)
            }
            _ => Ok(None),
        }
    }

    fn io(&self, source: std::io::Error) -> ReadError {
        ReadError::Io {
            path: self.path.clone(),
            source,
        }
    }

    fn corrupt(&self, reason: String) -> ReadError {
        ReadError::Corrupt {
            path: self.path.clone(),
            messages: self.messages,
            reason,
        }
    }
}

/// What a whole pass over a bag found.
#[derive(Debug, Clone)]
pub struct BagSummary {
    /// Every channel, in file order.
    pub channels: Vec<Arc<ChannelInfo>>,
    /// Messages per channel id.
    pub counts: BTreeMap<u16, u64>,
    /// Total messages.
    pub messages: u64,
    /// First and last log time (ns), when there are messages.
    pub time_range: Option<(u64, u64)>,
    /// How the file ended.
    pub end: EndStatus,
}

/// Reads the whole file once (without keeping message data) and summarises it.
/// A corrupt file is an error; a truncated one is summarised up to where it ends.
pub fn scan(path: &Path) -> Result<BagSummary, ReadError> {
    let mut reader = BagReader::open(path)?;
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut range: Option<(u64, u64)> = None;
    let mut messages = 0;
    while let Some(m) = reader.next_message() {
        let m = m?;
        *counts.entry(m.channel.id).or_default() += 1;
        messages += 1;
        range = Some(match range {
            None => (m.log_time, m.log_time),
            Some((a, b)) => (a.min(m.log_time), b.max(m.log_time)),
        });
    }
    Ok(BagSummary {
        channels: reader.channels().cloned().collect(),
        counts,
        messages,
        time_range: range,
        end: reader.end_status().unwrap_or(EndStatus::Complete),
    })
}

/// The summary of a bag: from the summary section a finished recording ends with (found
/// through the footer, read in one piece, every offset and length checked against the
/// file, its CRC checked), or, when there is none or it does not hold together, from [`scan`]. What `bag
/// info` and `bag play` need, without reading a 1 GB bag through.
pub fn summarize(path: &Path) -> Result<BagSummary, ReadError> {
    match summary_section(path) {
        Some(s) => Ok(s),
        None => scan(path),
    }
}

/// Largest summary section read: 64 MiB (thousands of channels).
const SUMMARY_LIMIT: u64 = 64 << 20;
const OP_FOOTER: u8 = 0x02;
const OP_STATISTICS: u8 = 0x0b;

fn summary_section(path: &Path) -> Option<BagSummary> {
    let mut file = File::open(path).ok()?;
    let file_len = file.metadata().ok()?.len();
    // Footer record (opcode, length 20, summary start, summary offset start, CRC), magic.
    const TAIL: u64 = 1 + 8 + 20 + 8;
    if file_len < 8 + TAIL {
        return None;
    }
    let mut tail = [0u8; TAIL as usize];
    file.seek(SeekFrom::Start(file_len - TAIL)).ok()?;
    file.read_exact(&mut tail).ok()?;
    let u64_at = |b: &[u8], at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
    };
    if &tail[29..] != MAGIC || tail[0] != OP_FOOTER || u64_at(&tail, 1)? != 20 {
        return None;
    }
    let footer_at = file_len - TAIL;
    let start = u64_at(&tail, 9)?;
    let offsets_at = u64_at(&tail, 17)?;
    let end = if offsets_at == 0 {
        footer_at
    } else {
        offsets_at
    };
    if start < 8 || start > end || end > footer_at || end - start > SUMMARY_LIMIT {
        return None;
    }
    let mut section = vec![0u8; usize::try_from(end - start).ok()?];
    file.seek(SeekFrom::Start(start)).ok()?;
    file.read_exact(&mut section).ok()?;
    // The footer's CRC covers the summary, the summary offsets and the footer up to it.
    let crc = u32::from_le_bytes(tail[25..29].try_into().ok()?);
    if crc != 0 {
        let mut between = vec![0u8; usize::try_from(footer_at - end).ok()?];
        file.seek(SeekFrom::Start(end)).ok()?;
        file.read_exact(&mut between).ok()?;
        let mut h = crc32fast::Hasher::new();
        h.update(&section);
        h.update(&between);
        h.update(&tail[..25]);
        if h.finalize() != crc {
            return None;
        }
    }
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: Vec<Arc<ChannelInfo>> = Vec::new();
    let mut stats = None;
    let mut at = 0usize;
    while at < section.len() {
        let opcode = *section.get(at)?;
        let len = usize::try_from(u64_at(&section, at + 1)?).ok()?;
        let body = section.get(at + 9..(at + 9).checked_add(len)?)?;
        at += 9 + len;
        if !matches!(opcode, OP_SCHEMA | OP_CHANNEL | OP_STATISTICS) {
            continue;
        }
        if !strings_fit(opcode, body) {
            return None;
        }
        match mcap::parse_record(opcode, body).ok()? {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let (type_name, schema_encoding) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channels.push(Arc::new(ChannelInfo {
                    id: c.id,
                    topic: c.topic,
                    type_name,
                    schema_encoding,
                    message_encoding: c.message_encoding,
                    qos_yaml: c.metadata.get(QOS_METADATA_KEY).cloned(),
                }));
            }
            Record::Statistics(st) => stats = Some(st),
            _ => {}
        }
    }
    let st = stats?;
    // The counts must add up and name only declared channels, or the section is not used.
    let declared: std::collections::BTreeSet<u16> = channels.iter().map(|c| c.id).collect();
    let total: u64 = st.channel_message_counts.values().sum();
    if total != st.message_count
        || !st
            .channel_message_counts
            .keys()
            .all(|id| declared.contains(id))
        || st.message_start_time > st.message_end_time
    {
        return None;
    }
    Some(BagSummary {
        channels,
        counts: st.channel_message_counts,
        messages: st.message_count,
        time_range: (st.message_count > 0).then_some((st.message_start_time, st.message_end_time)),
        end: EndStatus::Complete,
    })
}

const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;

/// Whether every length-prefixed string of a Schema or Channel record lies inside the
/// record. The mcap crate reserves a string's declared length before it reads the bytes,
/// so a 1 GB length in a 50-byte record would allocate 1 GB (found by fuzzing).
fn strings_fit(opcode: u8, body: &[u8]) -> bool {
    let u32_at = |at: usize| -> Option<usize> {
        let b = body.get(at..at.checked_add(4)?)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    // One string at `at`; false when its length runs past the end of the record.
    let string = |at: &mut usize| -> bool {
        match u32_at(*at) {
            Some(len) if len <= body.len() - (*at + 4) => {
                *at += 4 + len;
                true
            }
            _ => false,
        }
    };
    // Schema: id u16, name, encoding (then its data, which mcap checks).
    // Channel: id u16, schema_id u16, topic, message_encoding, metadata map.
    let mut at = match opcode {
        OP_SCHEMA => 2,
        OP_CHANNEL => 4,
        _ => return true,
    };
    if !(string(&mut at) && string(&mut at)) {
        return false;
    }
    if opcode == OP_CHANNEL {
        // The map: its length in bytes, then key and value strings while inside it.
        let Some(map_len) = u32_at(at) else {
            return false;
        };
        at += 4;
        let end = at.saturating_add(map_len);
        while at < end {
            if !(string(&mut at) && string(&mut at)) {
                return false;
            }
        }
    }
    true
}

/// The record framed at `at` in `buf` (opcode, u64 length, body): (opcode, body start,
/// body end), or `None` when it runs past the buffer.
fn frame(buf: &[u8], at: usize) -> Option<(u8, usize, usize)> {
    let head = buf.get(at..at.checked_add(9)?)?;
    let len = usize::try_from(u64::from_le_bytes(head[1..9].try_into().ok()?)).ok()?;
    let start = at + 9;
    let end = start.checked_add(len).filter(|e| *e <= buf.len())?;
    Some((head[0], start, end))
}

/// Fills `buf` from `file` at `offset` (the caller checked it lies inside the file; a file
/// that shrank meanwhile is an error).
fn read_exact_at(file: &mut File, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
    file.seek(SeekFrom::Start(offset))?;
    if read_full(file, buf)? < buf.len() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            "the file became shorter while it was read",
        ));
    }
    Ok(())
}

fn read_full(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut total = 0;
    while total < buf.len() {
        match file.read(&mut buf[total..]) {
            Ok(0) => break,
            Ok(n) => total += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(total)
}

/// Walks the top-level records (opcode, u64 length, body) and returns the end offset of
/// the last one wholly inside the file, and the file length.
pub fn complete_prefix_len(path: &Path) -> std::io::Result<(u64, u64)> {
    let mut f = File::open(path)?;
    let file_len = f.metadata()?.len();
    if file_len < 8 {
        return Ok((0, file_len));
    }
    let mut offset: u64 = 8;
    let mut head = [0u8; 9];
    loop {
        f.seek(SeekFrom::Start(offset))?;
        if read_full(&mut f, &mut head)? < 9 {
            return Ok((offset, file_len));
        }
        let len = u64::from_le_bytes([
            head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8],
        ]);
        let Some(end) = offset.checked_add(9).and_then(|o| o.checked_add(len)) else {
            return Ok((offset, file_len));
        };
        if end > file_len {
            return Ok((offset, file_len));
        }
        offset = end;
        if head[0] == 0x02 {
            // Footer: the closing magic follows.
            return Ok(((offset + 8).min(file_len), file_len));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn string(len: u32, text: &[u8]) -> Vec<u8> {
        let mut v = len.to_le_bytes().to_vec();
        v.extend_from_slice(text);
        v
    }

    fn channel(map: &[u8]) -> Vec<u8> {
        let mut body = vec![1, 0, 1, 0];
        body.extend(string(3, b"/a:"));
        body.extend(string(3, b"cdr"));
        body.extend((map.len() as u32).to_le_bytes());
        body.extend_from_slice(map);
        body
    }

    #[test]
    fn strings_must_lie_inside_their_record() {
        let mut schema = vec![1, 0];
        schema.extend(string(4, b"a/b1"));
        schema.extend(string(7, b"ros2msg"));
        schema.extend(string(0, b""));
        assert!(strings_fit(OP_SCHEMA, &schema));
        let mut long = vec![1, 0];
        long.extend(string(0x3fff_ffff, b"ab"));
        assert!(!strings_fit(OP_SCHEMA, &long));
        assert!(!strings_fit(OP_SCHEMA, &[1, 0, 4]));

        let mut map = string(1, b"k");
        map.extend(string(1, b"v"));
        assert!(strings_fit(OP_CHANNEL, &channel(&map)));
        assert!(strings_fit(OP_CHANNEL, &channel(&[])));
        let mut bad = string(1, b"k");
        bad.extend(string(u32::MAX, b"v"));
        assert!(!strings_fit(OP_CHANNEL, &channel(&bad)));
        assert!(strings_fit(OP_MESSAGE, &[]));
    }

    #[test]
    fn a_schema_name_longer_than_the_file_is_corrupt() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("long_string.mcap");
        let mut body = vec![1, 0];
        body.extend(string(0x3fff_ffff, b"ab"));
        let mut file = MAGIC.to_vec();
        file.push(OP_SCHEMA);
        file.extend((body.len() as u64).to_le_bytes());
        file.extend(body);
        std::fs::write(&path, &file).unwrap();
        let mut reader = BagReader::open(&path).unwrap();
        match reader.next_message() {
            Some(Err(ReadError::Corrupt { reason, .. })) => {
                assert!(reason.contains("longer than the record"), "{reason}")
            }
            other => panic!("expected a corrupt-file error, got {other:?}"),
        }
        assert!(reader.next_message().is_none());
    }

    /// A file of `records` (opcode, body), closed (footer and magic) or not.
    fn bag(records: &[(u8, Vec<u8>)], closed: bool) -> Vec<u8> {
        let mut file = MAGIC.to_vec();
        for (op, body) in records {
            file.push(*op);
            file.extend((body.len() as u64).to_le_bytes());
            file.extend(body);
        }
        if closed {
            file.push(OP_FOOTER_RECORD);
            file.extend(20u64.to_le_bytes());
            file.extend([0u8; 20]);
            file.extend(MAGIC);
        }
        file
    }

    fn chunk(compression: &str, uncompressed: u64, records: &[u8]) -> Vec<u8> {
        let mut body = vec![0u8; 16];
        body.extend(uncompressed.to_le_bytes());
        body.extend(0u32.to_le_bytes());
        body.extend(string(compression.len() as u32, compression.as_bytes()));
        body.extend((records.len() as u64).to_le_bytes());
        body.extend_from_slice(records);
        body
    }

    fn first(file: &[u8]) -> Option<Result<BagMessage, ReadError>> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.mcap");
        std::fs::write(&path, file).unwrap();
        BagReader::open(&path).unwrap().next_message()
    }

    #[test]
    fn a_chunk_that_claims_more_than_it_holds_is_corrupt_without_the_allocation() {
        // Found by fuzzing: a small zstd chunk announcing 754 MB made the reader reserve
        // it all. Now memory follows the data, and the mismatch is the error.
        let packed = zstd::bulk::compress(&[0u8; 64], 3).unwrap();
        let file = bag(&[(OP_CHUNK, chunk("zstd", 754_976_289, &packed))], true);
        match first(&file) {
            Some(Err(ReadError::Corrupt { reason, .. })) => assert!(
                reason.contains("64 bytes decompressed, 754976289 announced"),
                "{reason}"
            ),
            other => panic!("expected a corrupt-file error, got {other:?}"),
        }
        let over = bag(&[(OP_CHUNK, chunk("zstd", 2 << 30, &packed))], true);
        assert!(matches!(first(&over), Some(Err(ReadError::Corrupt { .. }))));
        let unknown = bag(&[(OP_CHUNK, chunk("brotli", 64, &packed))], true);
        match first(&unknown) {
            Some(Err(ReadError::Corrupt { reason, .. })) => {
                assert!(
                    reason.contains("unknown compression \"brotli\""),
                    "{reason}"
                )
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_record_longer_than_the_file_is_damage_when_closed_and_a_cut_when_not() {
        let mut file = bag(&[], true);
        // A record claiming a terabyte, before the footer.
        let at = 8;
        let mut rec = vec![OP_SCHEMA];
        rec.extend((1u64 << 40).to_le_bytes());
        file.splice(at..at, rec);
        assert!(matches!(first(&file), Some(Err(ReadError::Corrupt { .. }))));
        let cut = &file[..file.len() - 8];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.mcap");
        std::fs::write(&path, cut).unwrap();
        let mut r = BagReader::open(&path).unwrap();
        assert!(r.next_message().is_none());
        assert!(matches!(r.end_status(), Some(EndStatus::Truncated { .. })));
    }
}
