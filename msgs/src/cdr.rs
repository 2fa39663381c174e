//! CDR encoding with the 4-byte encapsulation header, as ROS 2 puts it on the wire and in bags.
//!
//! Wire conventions:
//! - Header `00 01 00 00` (plain CDR, little endian) on encode. Decode accepts `00 01`
//!   (little endian) and `00 00` (big endian); the two option bytes are ignored (writers use
//!   them for the padding count, see below). Any other representation (XCDR2, parameter
//!   lists) is an error.
//! - Alignment is relative to the first byte after the header.
//! - Trailing bytes: up to 3 bytes after the message are accepted, because DDS writers pad
//!   the serialized payload to a multiple of 4 (and record the count in the option bytes);
//!   4 or more is [`CdrError::TrailingBytes`], since then the bytes are not this message.
//! - Strings: the last counted byte is dropped as the NUL terminator without checking it is
//!   NUL (as cdr-encoding does, for interop), and a string that is not UTF-8 is an error.
//!
//! Encoding is cdr-encoding's (RustDDS's codec); decoding is [`crate::decoder`], which reads
//! the same format by the same rules, faster and with exact error offsets. Malformed input
//! never panics and never allocates by a declared length: every string and byte run is
//! checked against the remaining input before it is copied, and a sequence's size hint is
//! capped by the remaining bytes (each element takes at least one).

use crate::RosMessage;
use crate::decoder::{DeError, Reader};
use byteorder::{BigEndian, LittleEndian};

/// Encapsulation header for plain CDR, little endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Representation identifier of plain CDR, big endian.
const CDR_BE_ID: [u8; 2] = [0x00, 0x00];
/// Representation identifier of plain CDR, little endian.
const CDR_LE_ID: [u8; 2] = [0x00, 0x01];
/// Trailing bytes tolerated after a message: DDS pads payloads to a multiple of 4.
pub const MAX_TRAILING_PADDING: usize = 3;
/// CDR lengths are `u32`: a payload past this cannot be described on the wire.
const MAX_PAYLOAD: usize = u32::MAX as usize;

/// Why a message could not be encoded or decoded. Offsets count from the first byte of the
/// buffer, encapsulation header included.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Fewer than 4 bytes: not even an encapsulation header.
    #[error("buffer of {len} bytes has no 4-byte encapsulation header")]
    MissingHeader { len: usize },
    /// The representation identifier is not plain CDR (`00 00` or `00 01`).
    #[error("unsupported encapsulation {id:02x?}: only plain CDR (00 00, 00 01) is supported")]
    UnsupportedEncapsulation { id: [u8; 2] },
    /// The buffer ended inside the message (also: a length larger than what is left);
    /// `offset` is where the value that did not fit starts.
    #[error("{type_name}: buffer of {len} bytes ends inside the value at offset {offset}")]
    Truncated {
        type_name: String,
        len: usize,
        offset: usize,
    },
    /// A `bool` byte that is neither 0 nor 1.
    #[error("{type_name}: bool byte {value:#04x} at offset {offset}")]
    InvalidBool {
        type_name: String,
        value: u8,
        offset: usize,
    },
    /// A string that is not UTF-8.
    #[error(
        "{type_name}: string before offset {offset} is not UTF-8 (valid up to byte {valid_up_to})"
    )]
    InvalidUtf8 {
        type_name: String,
        valid_up_to: usize,
        offset: usize,
    },
    /// Bytes left after the message beyond the padding allowance.
    #[error(
        "{type_name}: {trailing} bytes after the message end at offset {consumed} (at most {MAX_TRAILING_PADDING} padding bytes allowed)"
    )]
    TrailingBytes {
        type_name: String,
        consumed: usize,
        trailing: usize,
    },
    /// Any other decoding failure reported by the codec (e.g. a fixed array of wrong size).
    #[error("{type_name}: invalid CDR at offset {offset}: {reason}")]
    Invalid {
        type_name: String,
        offset: usize,
        reason: String,
    },
    /// The encoded message would not fit CDR's 32-bit lengths.
    #[error("{type_name}: encoded size {len} bytes exceeds the CDR limit of 4 GiB")]
    TooLarge { type_name: String, len: usize },
}

/// Encodes `msg` into `buf` (cleared first): header `00 01 00 00`, then little-endian CDR.
/// Reusing `buf` across messages avoids an allocation per message.
pub fn encode_into<M: RosMessage>(msg: &M, buf: &mut Vec<u8>) -> Result<(), CdrError> {
    buf.clear();
    buf.extend_from_slice(&CDR_LE_HEADER);
    cdr_encoding::to_writer::<_, LittleEndian, _>(&mut *buf, msg).map_err(|e| {
        CdrError::Invalid {
            type_name: M::type_name(),
            offset: buf.len(),
            reason: e.to_string(),
        }
    })?;
    // Any sequence or string over u32::MAX elements makes the payload exceed 4 GiB, so this
    // also catches cdr-encoding's silent truncation of such lengths.
    if buf.len() > MAX_PAYLOAD {
        return Err(CdrError::TooLarge {
            type_name: M::type_name(),
            len: buf.len(),
        });
    }
    Ok(())
}

/// Encodes `msg` as a CDR payload with its encapsulation header.
pub fn try_encode<M: RosMessage>(msg: &M) -> Result<Vec<u8>, CdrError> {
    let mut buf = Vec::new();
    encode_into(msg, &mut buf)?;
    Ok(buf)
}

/// Encodes `msg` as a CDR payload with its encapsulation header.
///
/// # Panics
/// Only if the message is over 4 GiB encoded, which CDR cannot represent (like `Vec`'s
/// capacity overflow, a programming error); use [`try_encode`] to get it as an error.
pub fn encode<M: RosMessage>(msg: &M) -> Vec<u8> {
    match try_encode(msg) {
        Ok(buf) => buf,
        Err(e) => panic!("swan_msgs::encode: {e}"),
    }
}

/// Decodes a CDR payload (encapsulation header included) into `M`.
pub fn decode<M: RosMessage>(bytes: &[u8]) -> Result<M, CdrError> {
    let (msg, consumed) = decode_prefix::<M>(bytes)?;
    let trailing = bytes.len() - consumed;
    if trailing > MAX_TRAILING_PADDING {
        return Err(CdrError::TrailingBytes {
            type_name: M::type_name(),
            consumed,
            trailing,
        });
    }
    Ok(msg)
}

/// Decodes a message from the start of `bytes` and returns it with the number of bytes it
/// took (header included); whatever follows is left to the caller.
pub fn decode_prefix<M: RosMessage>(bytes: &[u8]) -> Result<(M, usize), CdrError> {
    let Some((header, body)) = bytes.split_first_chunk::<4>() else {
        return Err(CdrError::MissingHeader { len: bytes.len() });
    };
    let id = [header[0], header[1]];
    let result = match id {
        CDR_LE_ID => decode_body::<M, LittleEndian>(body),
        CDR_BE_ID => decode_body::<M, BigEndian>(body),
        _ => return Err(CdrError::UnsupportedEncapsulation { id }),
    };
    result
        .map(|(msg, used)| (msg, used + 4))
        .map_err(|(err, used)| map_error::<M>(err, used, 4, bytes.len()))
}

fn decode_body<M: RosMessage, BO: byteorder::ByteOrder>(
    body: &[u8],
) -> Result<(M, usize), (DeError, usize)> {
    let mut reader = Reader::<BO>::new(body);
    match M::deserialize(&mut reader) {
        Ok(msg) => Ok((msg, reader.position())),
        Err(e) => Err((e, reader.position())),
    }
}

/// Maps a body error to [`CdrError`]; `base` is the header's size, added to body offsets.
fn map_error<M: RosMessage>(err: DeError, position: usize, base: usize, len: usize) -> CdrError {
    let type_name = M::type_name();
    match err {
        DeError::Eof { offset } => CdrError::Truncated {
            type_name,
            len,
            offset: base + offset,
        },
        DeError::BadBool { value, offset } => CdrError::InvalidBool {
            type_name,
            value,
            offset: base + offset,
        },
        DeError::BadUtf8 {
            valid_up_to,
            offset,
        } => CdrError::InvalidUtf8 {
            type_name,
            valid_up_to,
            offset: base + offset,
        },
        DeError::Unsupported { offset, .. } => CdrError::Invalid {
            type_name,
            offset: base + offset,
            reason: err.to_string(),
        },
        DeError::Custom(reason) => CdrError::Invalid {
            type_name,
            offset: base + position,
            reason,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin_interfaces::Time;
    use crate::sensor_msgs::LaserScan;
    use crate::std_msgs::Header;
    use crate::swan_msgs::PlannerWeights;
    use crate::visualization_msgs::MarkerArray;

    fn scan() -> LaserScan {
        LaserScan {
            header: Header::new(Time::new(12, 345), "laser_front"),
            angle_min: -1.5,
            angle_max: 1.5,
            angle_increment: 0.01,
            time_increment: 1e-5,
            scan_time: 0.1,
            range_min: 0.05,
            range_max: 30.0,
            ranges: vec![1.0, 2.0, f32::INFINITY],
            intensities: vec![],
        }
    }

    #[test]
    fn header_bytes_are_the_documented_ones() {
        // Independently worked out: header, sec 1, nanosec 2, frame_id "ab" (len 3 + NUL).
        let msg = Header::new(Time::new(1, 2), "ab");
        assert_eq!(
            encode(&msg),
            [
                0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0
            ]
        );
    }

    #[test]
    fn big_endian_payload_decodes() {
        let be = [
            0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, b'a', b'b', 0,
        ];
        assert_eq!(
            decode::<Header>(&be).expect("valid big-endian CDR"),
            Header::new(Time::new(1, 2), "ab")
        );
    }

    #[test]
    fn every_truncation_is_an_error_never_a_panic() {
        let bytes = encode(&scan());
        for len in 0..bytes.len() {
            let err = decode::<LaserScan>(&bytes[..len]).expect_err("truncated must fail");
            match (len, err) {
                (0..4, CdrError::MissingHeader { len: l }) => assert_eq!(l, len),
                (4.., CdrError::Truncated { len: l, offset, .. }) => {
                    assert_eq!(l, len);
                    assert!(offset <= len);
                }
                (_, other) => panic!("prefix {len}: unexpected {other:?}"),
            }
        }
    }

    #[test]
    fn wrong_encapsulation_is_rejected() {
        let mut bytes = encode(&scan());
        bytes[1] = 0x07; // XCDR2 little endian
        assert_eq!(
            decode::<LaserScan>(&bytes),
            Err(CdrError::UnsupportedEncapsulation { id: [0, 7] })
        );
    }

    #[test]
    fn option_bytes_are_ignored() {
        let mut bytes = encode(&scan());
        bytes[3] = 0x01;
        assert_eq!(decode::<LaserScan>(&bytes), Ok(scan()));
    }

    #[test]
    fn a_sequence_length_beyond_the_buffer_fails_without_allocating_it() {
        // MarkerArray's first field is the marker count: claim 4 billion markers.
        let bytes = [0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0];
        assert!(matches!(
            decode::<MarkerArray>(&bytes),
            Err(CdrError::Truncated { .. })
        ));
        // A string claiming 4 GiB: checked against the remaining input before any copy.
        let bytes = [
            0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff, b'x',
        ];
        assert!(matches!(
            decode::<Header>(&bytes),
            Err(CdrError::Truncated { offset: 16, .. })
        ));
    }

    #[test]
    fn bad_utf8_is_an_error() {
        let mut bytes = encode(&Header::new(Time::new(1, 2), "ab"));
        bytes[16] = 0xff;
        assert!(matches!(
            decode::<Header>(&bytes),
            Err(CdrError::InvalidUtf8 { valid_up_to: 0, .. })
        ));
    }

    #[test]
    fn bad_bool_is_an_error_at_its_offset() {
        let msg = crate::swan_msgs::PlannerStatus::default();
        let mut bytes = encode(&msg);
        // header: 8 (stamp) + 4 (len) + 1 (NUL) -> success byte at payload offset 13.
        assert_eq!(bytes[4 + 13], 0);
        bytes[4 + 13] = 2;
        assert_eq!(
            decode::<crate::swan_msgs::PlannerStatus>(&bytes),
            Err(CdrError::InvalidBool {
                type_name: "swan_msgs/msg/PlannerStatus".into(),
                value: 2,
                offset: 4 + 13
            })
        );
    }

    #[test]
    fn padding_after_the_message_is_accepted_more_is_not() {
        let mut bytes = encode(&PlannerWeights::default());
        let len = bytes.len();
        bytes.extend_from_slice(&[0, 0, 0]);
        assert_eq!(
            decode::<PlannerWeights>(&bytes),
            Ok(PlannerWeights::default())
        );
        bytes.push(0);
        assert_eq!(
            decode::<PlannerWeights>(&bytes),
            Err(CdrError::TrailingBytes {
                type_name: "swan_msgs/msg/PlannerWeights".into(),
                consumed: len,
                trailing: 4
            })
        );
        let (_, used) = decode_prefix::<PlannerWeights>(&bytes).expect("prefix decodes");
        assert_eq!(used, len);
    }

    #[test]
    fn encode_into_reuses_the_buffer() {
        let mut buf = vec![9; 3];
        encode_into(&scan(), &mut buf).expect("fits");
        assert_eq!(buf, encode(&scan()));
    }
}
