//! Streams the messages of an MCAP file without trusting its lengths: read sizes are
//! capped, records are bounded by [`RECORD_LIMIT`], and a file that ends early (a
//! recorder that was killed) yields every complete message and then reports how many
//! bytes at its end could not be read.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::QOS_METADATA_KEY;

/// No record (or decompressed chunk) larger than this is accepted: 1 GiB.
pub const RECORD_LIMIT: usize = 1 << 30;
/// Bytes read from the file at a time, whatever the reader asks for.
const READ_CAP: usize = 1 << 20;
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
    /// CDR bytes with the encapsulation header.
    pub data: Vec<u8>,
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
    reader: LinearReader,
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, Arc<ChannelInfo>>,
    sent_eof: bool,
    end: Option<EndStatus>,
    messages: u64,
    failed: bool,
    /// Bytes given to the reader so far.
    fed: u64,
    /// For a file without its closing magic: the end of its last complete record and its
    /// length. Only that prefix is read, so the incomplete record at the end is never parsed.
    truncated_at: Option<(u64, u64)>,
}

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
        let truncated_at = if closed {
            None
        } else {
            let (complete, len) = complete_prefix_len(path).map_err(io)?;
            Some((complete, len))
        };
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        let options = LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT);
        Ok(Self {
            path: path.to_owned(),
            file,
            reader: LinearReader::new_with_options(options),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            sent_eof: false,
            end: None,
            messages: 0,
            failed: false,
            fed: 0,
            truncated_at,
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
        loop {
            let event = match self.reader.next_event() {
                None => {
                    self.end = Some(EndStatus::Complete);
                    return None;
                }
                Some(Ok(e)) => e,
                Some(Err(e)) => {
                    if self.sent_eof {
                        if let Some((complete, file_len)) = self.truncated_at {
                            self.end = Some(EndStatus::Truncated {
                                unreadable_bytes: file_len - complete,
                                file_len,
                            });
                            return None;
                        }
                    }
                    self.failed = true;
                    return Some(Err(self.corrupt(e.to_string())));
                }
            };
            match event {
                LinearReadEvent::ReadRequest(n) => {
                    let mut want = n.clamp(1, READ_CAP) as u64;
                    if let Some((complete, _)) = self.truncated_at {
                        want = want.min(complete.saturating_sub(self.fed));
                    }
                    let buf = self.reader.insert(want as usize);
                    let read = if want == 0 {
                        Ok(0)
                    } else {
                        read_full(&mut self.file, buf)
                    };
                    match read {
                        Ok(read) => {
                            if read == 0 {
                                self.sent_eof = true;
                            }
                            self.fed += read as u64;
                            self.reader.notify_read(read);
                        }
                        Err(source) => {
                            self.failed = true;
                            return Some(Err(ReadError::Io {
                                path: self.path.clone(),
                                source,
                            }));
                        }
                    }
                }
                LinearReadEvent::Record { data, opcode } => {
                    // Only the records used below are parsed (the summary and index records
                    // are not needed to stream the messages), and only when their strings fit.
                    if !matches!(opcode, OP_SCHEMA | OP_CHANNEL | OP_MESSAGE) {
                        continue;
                    }
                    if !strings_fit(opcode, data) {
                        let reason = format!(
                            "record with opcode 0x{opcode:02x}: a string is longer than the record"
                        );
                        self.failed = true;
                        return Some(Err(self.corrupt(reason)));
                    }
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => {
                            let reason = format!("record with opcode 0x{opcode:02x}: {e}");
                            self.failed = true;
                            return Some(Err(self.corrupt(reason)));
                        }
                    };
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
                        Record::Message { header, data } => {
                            let Some(channel) = self.channels.get(&header.channel_id).cloned()
                            else {
                                let reason = format!(
                                    "message on channel {} which was never declared",
                                    header.channel_id
                                );
                                self.failed = true;
                                return Some(Err(self.corrupt(reason)));
                            };
                            self.messages += 1;
                            return Some(Ok(BagMessage {
                                channel,
                                sequence: header.sequence,
                                log_time: header.log_time,
                                publish_time: header.publish_time,
                                data: data.into_owned(),
                            }));
                        }
                        _ => {}
                    }
                }
            }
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
}
