//! CDR as ROS 2 puts it on the wire and in bags: a 4-byte encapsulation header (plain CDR,
//! little- or big-endian) then the body. One place for every crate that encodes or decodes
//! whole messages outside DDS (bags, replay, analysis).

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// The header ROS 2 writes: plain CDR, little-endian.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why bytes do not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Fewer than 4 bytes.
    #[error("{0} bytes: no encapsulation header")]
    NoHeader(usize),
    /// Not plain CDR (XCDR, parameter lists, ...).
    #[error("encapsulation {0:02x?} is not plain CDR")]
    Encapsulation([u8; 2]),
    /// The body does not decode as the type.
    #[error("does not decode as {type_name}: {why}")]
    Body {
        /// The Rust type.
        type_name: &'static str,
        /// Why.
        why: String,
    },
}

/// Decodes a whole message (header + body) as `T`.
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, CdrError> {
    let (header, body) = data
        .split_first_chunk::<4>()
        .ok_or(CdrError::NoHeader(data.len()))?;
    let decoded = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body),
        other => return Err(CdrError::Encapsulation(other)),
    };
    decoded.map(|(m, _)| m).map_err(|e| CdrError::Body {
        type_name: std::any::type_name::<T>(),
        why: e.to_string(),
    })
}

/// Encodes `msg` as ROS 2 does (little-endian plain CDR with its header).
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg).map_err(|e| CdrError::Body {
        type_name: std::any::type_name::<T>(),
        why: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use crate::builtin_interfaces::Time;

    #[test]
    fn round_trips_and_rejects_what_is_not_plain_cdr() {
        let t = Time {
            sec: -3,
            nanosec: 7,
        };
        let bytes = encode(&t).unwrap();
        assert_eq!(&bytes[..4], &CDR_LE_HEADER);
        assert_eq!(decode::<Time>(&bytes).unwrap(), t);
        let mut be = vec![0, 0, 0, 0];
        be.extend((-3i32).to_be_bytes());
        be.extend(7u32.to_be_bytes());
        assert_eq!(decode::<Time>(&be).unwrap(), t);
        assert_eq!(decode::<Time>(&[0, 1]), Err(CdrError::NoHeader(2)));
        assert!(matches!(
            decode::<Time>(&[0, 7, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8]),
            Err(CdrError::Encapsulation([0, 7]))
        ));
        assert!(matches!(
            decode::<Time>(&bytes[..6]),
            Err(CdrError::Body { .. })
        ));
    }
}
