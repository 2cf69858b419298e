//! The stack's samples on the network: a 32-byte header, then the wire type's `#[repr(C)]`
//! bytes exactly as they lie in shared memory.
//!
//! The header carries a wire version (of this framing) and a schema fingerprint (of the
//! topic's type: its name, size, byte order and every field's offset and size, from the
//! recorder's raw layout). A receiver refuses any frame whose version or fingerprint is not
//! its own, so two builds that disagree on a type never misread each other: a robot and a
//! laptop must run builds whose wire types agree, and are told plainly when they do not.
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | magic `MBOT` |
//! | 4..6 | wire version, u16 little-endian |
//! | 6..8 | reserved, 0 |
//! | 8..16 | schema fingerprint, u64 |
//! | 16..24 | the sample's stamp, ns |
//! | 24..28 | sequence number per topic and sender, u32 (gaps are samples lost on the way) |
//! | 28..32 | payload length, u32 |
//! | 32.. | payload |

use crate::error::FrameError;
use mbot_record::codec::{self, TopicCodec};
use std::sync::OnceLock;

pub const MAGIC: [u8; 4] = *b"MBOT";
/// Version of the framing above; bump it when the header changes.
pub const WIRE_VERSION: u16 = 1;
pub const HEADER_BYTES: usize = 32;

/// A frame's header, decoded and checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    pub stamp_ns: u64,
    pub seq: u32,
}

/// FNV-1a, 64 bit: stable across builds and platforms, which `std`'s hasher is not.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The schema fingerprint of each topic, in the order of [`codec::ALL`].
fn fingerprints() -> &'static [u64] {
    static TABLE: OnceLock<Vec<u64>> = OnceLock::new();
    TABLE.get_or_init(|| {
        codec::ALL
            .iter()
            .map(|c| fnv1a((c.raw_schema)().to_string().as_bytes()))
            .collect()
    })
}

/// The schema fingerprint of `topic` (an index into [`codec::ALL`]).
pub fn fingerprint(topic: usize) -> u64 {
    fingerprints()[topic]
}

/// The index of a topic in [`codec::ALL`], by name.
pub fn topic_index(name: &str) -> Option<usize> {
    codec::ALL.iter().position(|c| c.name == name)
}

/// Writes one frame of `topic` into `out` (cleared first).
pub fn encode(topic: usize, stamp_ns: u64, seq: u32, payload: &[u8], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(HEADER_BYTES + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&WIRE_VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&fingerprint(topic).to_le_bytes());
    out.extend_from_slice(&stamp_ns.to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    let len = u32::try_from(payload.len()).expect("a wire type is smaller than 4 GiB");
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(payload);
}

fn le_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn le_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// Checks a frame of `topic` and returns its header and payload (the raw sample).
pub fn decode(topic: usize, frame: &[u8]) -> Result<(FrameHeader, &[u8]), FrameError> {
    let c: &TopicCodec = &codec::ALL[topic];
    if frame.len() < HEADER_BYTES {
        return Err(FrameError::Short {
            len: frame.len(),
            header: HEADER_BYTES,
        });
    }
    if frame[..4] != MAGIC {
        return Err(FrameError::Magic {
            found: frame[..4].try_into().expect("4 bytes"),
        });
    }
    let version = le_u16(frame, 4);
    if version != WIRE_VERSION {
        return Err(FrameError::Version {
            found: version,
            ours: WIRE_VERSION,
        });
    }
    let schema = le_u64(frame, 8);
    if schema != fingerprint(topic) {
        return Err(FrameError::Schema {
            found: schema,
            ours: fingerprint(topic),
            type_name: c.type_name,
        });
    }
    let declared = le_u32(frame, 28) as usize;
    let payload = &frame[HEADER_BYTES..];
    if declared != payload.len() || payload.len() != c.payload_bytes {
        return Err(FrameError::Length {
            found: payload.len(),
            declared,
            ours: c.payload_bytes,
            type_name: c.type_name,
        });
    }
    let header = FrameHeader {
        stamp_ns: le_u64(frame, 16),
        seq: le_u32(frame, 24),
    };
    Ok((header, payload))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mbot_record::layout::as_bytes;
    use mbot_runtime::msg::Pose2D;
    use proptest::prelude::*;

    fn pose_frame() -> (usize, Vec<u8>) {
        let topic = topic_index("pose").unwrap();
        let pose = Pose2D {
            stamp_ns: 42,
            x_m: 1.5,
            y_m: -2.0,
            theta_rad: 0.25,
            utime_ref_ns: 40,
        };
        let mut out = Vec::new();
        encode(topic, 42, 7, as_bytes(&pose), &mut out);
        (topic, out)
    }

    #[test]
    fn a_frame_decodes_to_the_bytes_it_was_made_of() {
        let (topic, frame) = pose_frame();
        assert_eq!(frame.len(), HEADER_BYTES + 40);
        let (header, payload) = decode(topic, &frame).unwrap();
        assert_eq!(
            header,
            FrameHeader {
                stamp_ns: 42,
                seq: 7
            }
        );
        assert_eq!(payload, &frame[HEADER_BYTES..]);
    }

    #[test]
    fn a_newer_wire_version_is_refused_not_misread() {
        let (topic, mut frame) = pose_frame();
        frame[4..6].copy_from_slice(&2u16.to_le_bytes());
        let err = decode(topic, &frame).unwrap_err();
        assert_eq!(err, FrameError::Version { found: 2, ours: 1 });
        assert!(err.to_string().contains("wire version 2"), "{err}");
    }

    #[test]
    fn a_frame_of_another_type_is_refused_by_its_schema() {
        let (_, frame) = pose_frame();
        // Same size as a pose? No: whatever the size, the fingerprint names the type.
        let twist = topic_index("cmd_vel").unwrap();
        let err = decode(twist, &frame).unwrap_err();
        assert!(
            matches!(
                err,
                FrameError::Schema {
                    type_name: "mbot::Twist",
                    ..
                }
            ),
            "{err}"
        );
        // Poses on another pose topic are the same type: accepted.
        decode(topic_index("odometry").unwrap(), &frame).unwrap();
    }

    #[test]
    fn fingerprints_differ_per_type_and_stay_the_same_per_type() {
        let pose = fingerprint(topic_index("pose").unwrap());
        assert_eq!(pose, fingerprint(topic_index("true_pose").unwrap()));
        assert_ne!(pose, fingerprint(topic_index("scan").unwrap()));
        assert_ne!(pose, fingerprint(topic_index("path").unwrap()));
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    /// The values of the x86_64 build. The board's build (`scripts/board-test`, ARMv7) must
    /// find the same, or a laptop and a robot would refuse each other's samples; a change
    /// of a wire type changes its value here, on purpose or not.
    #[test]
    fn the_wire_schemas_are_the_same_on_every_platform_and_change_only_on_purpose() {
        let expected = [
            ("encoders", 0x3ea3_bc31_de8d_3a3b_u64),
            ("scan", 0x2d38_77cf_8562_6fbe),
            ("pose", 0x6518_8568_781c_581a),
            ("map", 0xae51_a7f8_efad_fdf1),
            ("executor_stats", 0xd116_54c8_bce3_4325),
            ("teleop", 0x5f7d_1d3a_950e_7780),
            ("command", 0xd80e_d553_90bf_c15a),
            ("command_ack", 0xdc0b_208c_6760_6a7e),
        ];
        for (topic, value) in expected {
            let found = fingerprint(topic_index(topic).unwrap());
            assert_eq!(found, value, "schema of '{topic}': {found:#018x}");
        }
    }

    #[test]
    fn truncated_and_foreign_bytes_are_refused_with_where() {
        let (topic, frame) = pose_frame();
        let err = decode(topic, &frame[..10]).unwrap_err();
        assert_eq!(
            err,
            FrameError::Short {
                len: 10,
                header: 32
            }
        );
        let err = decode(topic, &frame[..frame.len() - 1]).unwrap_err();
        assert!(matches!(
            err,
            FrameError::Length {
                found: 39,
                declared: 40,
                ours: 40,
                ..
            }
        ));
        let mut foreign = frame.clone();
        foreign[0] = b'X';
        assert!(matches!(
            decode(topic, &foreign),
            Err(FrameError::Magic { .. })
        ));
    }

    proptest! {
        #[test]
        fn any_bytes_decode_or_are_refused_without_panicking(
            bytes in proptest::collection::vec(any::<u8>(), 0..200),
            topic in 0..codec::ALL.len(),
        ) {
            let _ = decode(topic, &bytes);
        }

        #[test]
        fn a_valid_header_with_damaged_payload_length_is_refused(cut in 0usize..40) {
            let (topic, frame) = pose_frame();
            let damaged = &frame[..HEADER_BYTES + cut];
            prop_assert!(decode(topic, damaged).is_err());
        }
    }
}
