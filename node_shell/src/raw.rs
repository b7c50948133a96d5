//! Topics as raw CDR bytes, for recording and replay: the bytes a DDS peer sent, with
//! their 4-byte encapsulation header, exactly as rosbag2 stores them in MCAP.

use bytes::Bytes;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::{
    no_key::{DataWriter, SimpleDataReader},
    DomainParticipant, QosPolicies, RepresentationIdentifier, TopicKind,
};

use crate::qos::QosProfile;

/// One serialized message: encapsulation header (representation id + 2 option bytes)
/// followed by the CDR payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

/// Why raw bytes cannot be sent.
#[derive(Debug, thiserror::Error)]
pub enum RawError {
    /// Fewer than 4 bytes: no encapsulation header.
    #[error("message of {0} bytes has no CDR encapsulation header")]
    NoHeader(usize),
    /// An encapsulation other than little-endian CDR.
    #[error("encapsulation {0:02x?} is not little-endian CDR (the only one replayed)")]
    Encapsulation([u8; 2]),
    /// DDS refused to create or write.
    #[error("DDS: {0}")]
    Dds(String),
}

/// Decodes nothing: keeps the bytes.
#[derive(Clone, Copy)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = std::convert::Infallible;

    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, Self::Error> {
        let mut v = Vec::with_capacity(input.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input);
        Ok(RawCdr(v))
    }
}

/// The adapter that moves [`RawCdr`] in and out of RustDDS.
pub struct RawAdapter;

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// Serializing a [`RawCdr`] cannot fail at this point: [`RawWriter::write`] checks the header.
#[derive(Debug, thiserror::Error)]
#[error("raw payload")]
pub struct NeverFails;

impl SerializerAdapter<RawCdr> for RawAdapter {
    type Error = NeverFails;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawCdr) -> Result<Bytes, NeverFails> {
        Ok(Bytes::copy_from_slice(value.0.get(4..).unwrap_or(&[])))
    }
}

/// The DDS topic (no key, as every ROS 2 topic) and the QoS as RustDDS policies.
fn raw_topic(
    dp: &DomainParticipant,
    dds_topic: &str,
    dds_type: &str,
    qos: &QosProfile,
) -> Result<(rustdds::Topic, QosPolicies), RawError> {
    let q: QosPolicies = qos.into();
    let topic = dp
        .create_topic(
            dds_topic.to_owned(),
            dds_type.to_owned(),
            &q,
            TopicKind::NoKey,
        )
        .map_err(|e| RawError::Dds(format!("topic {dds_topic}: {e:?}")))?;
    Ok((topic, q))
}

/// A reader of raw samples on one DDS topic.
pub struct RawReader {
    reader: SimpleDataReader<RawCdr, RawAdapter>,
    _subscriber: rustdds::Subscriber,
}

impl RawReader {
    /// Subscribes to `dds_topic` (e.g. `rt/camera/color/image_raw`) of `dds_type`.
    pub fn new(
        dp: &DomainParticipant,
        dds_topic: &str,
        dds_type: &str,
        qos: &QosProfile,
    ) -> Result<Self, RawError> {
        let (topic, q) = raw_topic(dp, dds_topic, dds_type, qos)?;
        let subscriber = dp
            .create_subscriber(&q)
            .map_err(|e| RawError::Dds(format!("{e:?}")))?;
        let reader = subscriber
            .create_simple_datareader_no_key::<RawCdr, RawAdapter>(&topic, Some(q))
            .map_err(|e| RawError::Dds(format!("reader {dds_topic}: {e:?}")))?;
        Ok(Self {
            reader,
            _subscriber: subscriber,
        })
    }

    /// The next sample, with the source timestamp (ns) when the writer gave one.
    pub fn take(&self) -> Result<Option<(RawCdr, Option<i64>)>, RawError> {
        self.reader.drain_read_notifications();
        match self.reader.try_take_one() {
            Ok(Some(dcc)) => {
                let ts = dcc.source_timestamp().map(ticks_to_nanos);
                Ok(Some((dcc.sample, ts)))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(RawError::Dds(format!("{e:?}"))),
        }
    }

    /// For registering with a mio poll.
    pub fn source(&mut self) -> &mut SimpleDataReader<RawCdr, RawAdapter> {
        &mut self.reader
    }
}

/// A writer of raw samples on one DDS topic.
pub struct RawWriter {
    writer: DataWriter<RawCdr, RawAdapter>,
    _publisher: rustdds::Publisher,
}

impl RawWriter {
    /// Publishes on `dds_topic` of `dds_type`.
    pub fn new(
        dp: &DomainParticipant,
        dds_topic: &str,
        dds_type: &str,
        qos: &QosProfile,
    ) -> Result<Self, RawError> {
        let (topic, q) = raw_topic(dp, dds_topic, dds_type, qos)?;
        let publisher = dp
            .create_publisher(&q)
            .map_err(|e| RawError::Dds(format!("{e:?}")))?;
        let writer = publisher
            .create_datawriter_no_key::<RawCdr, RawAdapter>(&topic, Some(q))
            .map_err(|e| RawError::Dds(format!("writer {dds_topic}: {e:?}")))?;
        Ok(Self {
            writer,
            _publisher: publisher,
        })
    }

    /// Writes one sample (which must carry a little-endian CDR header).
    pub fn write(&self, sample: RawCdr) -> Result<(), RawError> {
        if sample.0.len() < 4 {
            return Err(RawError::NoHeader(sample.0.len()));
        }
        let rep = [sample.0[0], sample.0[1]];
        if rep != RepresentationIdentifier::CDR_LE.to_bytes() {
            return Err(RawError::Encapsulation(rep));
        }
        self.writer
            .write(sample, Some(rustdds::Timestamp::now()))
            .map_err(|e| RawError::Dds(format!("write: {e:?}")))
    }

    /// Waits up to `max_wait` until every matched reliable reader has acknowledged every
    /// sample written (so a process that exits next does not take its last samples with
    /// it). `false` when some are still unacknowledged.
    pub fn wait_for_acknowledgments(&self, max_wait: std::time::Duration) -> bool {
        self.writer
            .wait_for_acknowledgments(max_wait)
            .unwrap_or(false)
    }
}

/// An RTPS timestamp (seconds and 2^-32 fractions since the epoch) in nanoseconds.
fn ticks_to_nanos(t: rustdds::Timestamp) -> i64 {
    let ticks = t.to_ticks();
    let secs = (ticks >> 32) as i64;
    let frac = ticks & 0xFFFF_FFFF;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32) as i64
}
