//! Writes MCAP files in rosbag2's conventions, chunk by chunk.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use feeding_msgs::schema::ros2msg_schema;

use super::QOS_METADATA_KEY;

/// Why a bag could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file could not be created.
    #[error("cannot create {}: {source}", path.display())]
    Create {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Writing failed (disk full, I/O error); what was written before is readable.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The path.
        path: PathBuf,
        /// The MCAP/IO error.
        source: mcap::McapError,
    },
}

/// Compression of the chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// None (fastest; rosbag2's default).
    None,
    /// zstd.
    Zstd,
    /// lz4.
    Lz4,
}

/// A bag being recorded.
pub struct BagWriter {
    path: PathBuf,
    writer: mcap::Writer<File>,
    schemas: BTreeMap<String, u16>,
    sequence: BTreeMap<u16, u32>,
    last_flush: Instant,
    flush_every: Duration,
    messages: u64,
}

/// What [`BagWriter::add_topic`] learned about the type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SchemaStatus {
    /// The full definition text was stored.
    Known,
    /// The type is not one this project knows: the channel is recorded with an empty
    /// schema (messages are kept byte for byte, but tools cannot decode them).
    Unknown,
}

impl BagWriter {
    /// Creates `path` (overwriting nothing: an existing file is an error).
    pub fn create(
        path: &Path,
        compression: Compression,
        chunk_size: u64,
    ) -> Result<Self, WriteError> {
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|source| WriteError::Create {
                path: path.to_owned(),
                source,
            })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library("feeding bag (mcap-rs)")
            .compression(match compression {
                Compression::None => None,
                Compression::Zstd => Some(mcap::Compression::Zstd),
                Compression::Lz4 => Some(mcap::Compression::Lz4),
            })
            .chunk_size(Some(chunk_size))
            .create(file)
            .map_err(|source| WriteError::Write {
                path: path.to_owned(),
                source,
            })?;
        Ok(Self {
            path: path.to_owned(),
            writer,
            schemas: BTreeMap::new(),
            sequence: BTreeMap::new(),
            last_flush: Instant::now(),
            flush_every: Duration::from_secs(1),
            messages: 0,
        })
    }

    fn err(&self, source: mcap::McapError) -> WriteError {
        WriteError::Write {
            path: self.path.clone(),
            source,
        }
    }

    /// Adds a channel for `topic` of ROS type `ros_type` (`pkg/msg/Name`) with the
    /// publisher's QoS as rosbag2 YAML.
    pub fn add_topic(
        &mut self,
        topic: &str,
        ros_type: &str,
        qos_yaml: &str,
    ) -> Result<(u16, SchemaStatus), WriteError> {
        let (schema_id, status) = match self.schemas.get(ros_type) {
            Some(id) => (*id, SchemaStatus::Known),
            None => {
                let (text, status) = match ros2msg_schema(ros_type) {
                    Ok(t) => (t, SchemaStatus::Known),
                    Err(_) => (String::new(), SchemaStatus::Unknown),
                };
                let id = self
                    .writer
                    .add_schema(ros_type, "ros2msg", text.as_bytes())
                    .map_err(|e| self.err(e))?;
                self.schemas.insert(ros_type.to_owned(), id);
                (id, status)
            }
        };
        let mut metadata = BTreeMap::new();
        metadata.insert(QOS_METADATA_KEY.to_owned(), qos_yaml.to_owned());
        let id = self
            .writer
            .add_channel(schema_id, topic, "cdr", &metadata)
            .map_err(|e| self.err(e))?;
        Ok((id, status))
    }

    /// Writes one message (CDR with its encapsulation header).
    pub fn write(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        let seq = self.sequence.entry(channel).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))?;
        self.messages += 1;
        if self.last_flush.elapsed() >= self.flush_every {
            self.flush()?;
        }
        Ok(())
    }

    /// Ends the current chunk and writes it out.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.last_flush = Instant::now();
        self.writer.flush().map_err(|e| self.err(e))
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and footer.
    pub fn finish(mut self) -> Result<u64, WriteError> {
        self.writer.finish().map_err(|e| WriteError::Write {
            path: self.path.clone(),
            source: e,
        })?;
        Ok(self.messages)
    }
}
