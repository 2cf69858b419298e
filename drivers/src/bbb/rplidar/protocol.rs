//! The RPLidar A1 serial protocol, as far as the driver speaks it: requests, response
//! descriptors, the health answer, and the 5-byte measurement nodes of a standard scan.
//!
//! # Frames
//!
//! - A request is `A5 cmd` (the commands used here carry no payload): `25` stop, `40`
//!   reset, `20` scan, `52` get health.
//! - An answer starts with a 7-byte descriptor `A5 5A` + a little-endian u32 (low 30 bits:
//!   the answer's length; top 2 bits: its mode, 0 single, 1 multiple) + a data type byte.
//!   Health is `A5 5A 03 00 00 00 06` then status (0 good, 1 warning, 2 error) and a
//!   little-endian u16 error code; scan is `A5 5A 05 00 00 40 81` then nodes until stopped.
//! - A node: byte 0 = quality << 2 | !S << 1 | S, where S flags the first node of a new
//!   revolution and `!S` must be its complement; byte 1 bit 0 = check bit C, always 1;
//!   `angle_q6` = (byte 1 >> 1 | byte 2 << 7), in 1/64 degree, clockwise; `distance_q2` =
//!   (byte 3 | byte 4 << 8), in 1/4 mm, 0 for no return.
//!
//! # Resynchronising
//!
//! [`NodeParser`] takes bytes one at a time, so chunk boundaries never matter. A node is
//! accepted when both check bits hold and its angle is below 360 degrees (a 15-bit field
//! that is 8% impossible, a cheap extra test against garbage). A window that fails drops
//! its first byte and is tested again from the next: the same as testing every byte offset
//! in turn, found as early as the failing byte arrives. Random bytes pass the check bits
//! one time in four, so after garbage a few false nodes can come out before the parser
//! locks back on; each dropped byte is counted, and so is each loss of sync.

/// First byte of every request and answer.
pub const SYNC: u8 = 0xA5;
/// Second byte of an answer descriptor.
pub const SYNC2: u8 = 0x5A;
pub const DESCRIPTOR_LEN: usize = 7;
pub const NODE_LEN: usize = 5;
pub const HEALTH_LEN: usize = 3;
/// 360 degrees in `angle_q6` units.
pub const FULL_TURN_Q6: u16 = 360 * 64;

/// The requests the driver sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Stop = 0x25,
    Reset = 0x40,
    Scan = 0x20,
    GetHealth = 0x52,
}

impl Command {
    pub fn request(self) -> [u8; 2] {
        [SYNC, self as u8]
    }
}

/// Why bytes are not the answer they should be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    #[error("descriptor {0:02x?} does not start with A5 5A")]
    DescriptorSync([u8; DESCRIPTOR_LEN]),
    #[error("health status {0} is none of 0 (good), 1 (warning), 2 (error)")]
    HealthStatus(u8),
}

/// An answer's descriptor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Descriptor {
    /// Bytes per answer (per node for a scan).
    pub len: u32,
    /// 0: one answer; 1: answers until stopped.
    pub mode: u8,
    pub data_type: u8,
}

impl Descriptor {
    /// The health answer's.
    pub const HEALTH: Descriptor = Descriptor {
        len: 3,
        mode: 0,
        data_type: 0x06,
    };
    /// The standard scan's.
    pub const SCAN: Descriptor = Descriptor {
        len: 5,
        mode: 1,
        data_type: 0x81,
    };

    pub fn parse(b: &[u8; DESCRIPTOR_LEN]) -> Result<Self, ProtocolError> {
        if b[0] != SYNC || b[1] != SYNC2 {
            return Err(ProtocolError::DescriptorSync(*b));
        }
        let word = u32::from_le_bytes([b[2], b[3], b[4], b[5]]);
        Ok(Self {
            len: word & 0x3FFF_FFFF,
            mode: (word >> 30) as u8,
            data_type: b[6],
        })
    }

    pub fn to_bytes(self) -> [u8; DESCRIPTOR_LEN] {
        let word = (self.len & 0x3FFF_FFFF) | (u32::from(self.mode & 3) << 30);
        let w = word.to_le_bytes();
        [SYNC, SYNC2, w[0], w[1], w[2], w[3], self.data_type]
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HealthStatus {
    Good,
    Warning,
    Error,
}

/// The get-health answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Health {
    pub status: HealthStatus,
    pub error_code: u16,
}

impl Health {
    pub fn parse(b: &[u8; HEALTH_LEN]) -> Result<Self, ProtocolError> {
        let status = match b[0] {
            0 => HealthStatus::Good,
            1 => HealthStatus::Warning,
            2 => HealthStatus::Error,
            other => return Err(ProtocolError::HealthStatus(other)),
        };
        Ok(Self {
            status,
            error_code: u16::from_le_bytes([b[1], b[2]]),
        })
    }
}

/// One measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Node {
    /// 0..=63.
    pub quality: u8,
    /// The first node of a revolution.
    pub start: bool,
    /// Clockwise, in 1/64 degree.
    pub angle_q6: u16,
    /// In 1/4 mm; 0 means no return.
    pub distance_q2: u16,
}

impl Node {
    pub fn angle_deg(&self) -> f64 {
        f64::from(self.angle_q6) / 64.0
    }

    pub fn distance_mm(&self) -> f64 {
        f64::from(self.distance_q2) / 4.0
    }

    /// The node's bytes (quality above 63 and angles above 15 bits are cut).
    pub fn to_bytes(&self) -> [u8; NODE_LEN] {
        let s = u8::from(self.start);
        let a = self.angle_q6 & 0x7FFF;
        [
            (self.quality & 0x3F) << 2 | (s ^ 1) << 1 | s,
            ((a & 0x7F) as u8) << 1 | 1,
            (a >> 7) as u8,
            self.distance_q2 as u8,
            (self.distance_q2 >> 8) as u8,
        ]
    }
}

fn first_byte_ok(b: u8) -> bool {
    (b & 1) != ((b >> 1) & 1)
}

fn second_byte_ok(b: u8) -> bool {
    b & 1 == 1
}

fn angle_q6(b1: u8, b2: u8) -> u16 {
    u16::from(b1 >> 1) | u16::from(b2) << 7
}

/// Turns a byte stream into nodes, resynchronising on bytes that fail the checks.
#[derive(Debug, Clone, Default)]
pub struct NodeParser {
    window: [u8; NODE_LEN],
    len: usize,
    synced: bool,
    nodes: u64,
    dropped_bytes: u64,
    sync_losses: u64,
}

impl NodeParser {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one byte; returns a node when it completes one.
    pub fn push(&mut self, byte: u8) -> Option<Node> {
        self.window[self.len] = byte;
        self.len += 1;
        while !self.window_ok() {
            self.drop_first();
        }
        if self.len < NODE_LEN {
            return None;
        }
        let w = self.window;
        self.len = 0;
        self.synced = true;
        self.nodes += 1;
        Some(Node {
            quality: w[0] >> 2,
            start: w[0] & 1 == 1,
            angle_q6: angle_q6(w[1], w[2]),
            distance_q2: u16::from(w[3]) | u16::from(w[4]) << 8,
        })
    }

    /// Whether the bytes so far can start a node.
    fn window_ok(&self) -> bool {
        let w = &self.window;
        (self.len < 1 || first_byte_ok(w[0]))
            && (self.len < 2 || second_byte_ok(w[1]))
            && (self.len < 3 || angle_q6(w[1], w[2]) < FULL_TURN_Q6)
    }

    fn drop_first(&mut self) {
        self.window.copy_within(1..self.len, 0);
        self.len -= 1;
        self.dropped_bytes += 1;
        if self.synced {
            self.synced = false;
            self.sync_losses += 1;
        }
    }

    /// Forgets a partial node (after the stream was interrupted).
    pub fn reset(&mut self) {
        self.len = 0;
        self.synced = false;
    }

    /// Nodes accepted so far.
    pub fn nodes(&self) -> u64 {
        self.nodes
    }

    /// Bytes dropped because they could not start a node.
    pub fn dropped_bytes(&self) -> u64 {
        self.dropped_bytes
    }

    /// Times a node followed by bad bytes lost the stream's sync.
    pub fn sync_losses(&self) -> u64 {
        self.sync_losses
    }

    /// Bytes held of a node not yet complete.
    pub fn pending(&self) -> usize {
        self.len
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(start: bool, angle_q6: u16, distance_q2: u16) -> Node {
        Node {
            quality: 47,
            start,
            angle_q6,
            distance_q2,
        }
    }

    fn parse_all(p: &mut NodeParser, bytes: &[u8]) -> Vec<Node> {
        bytes.iter().filter_map(|&b| p.push(b)).collect()
    }

    #[test]
    fn a_hand_built_node_decodes_to_its_fields() {
        // quality 15, S=1: 0b0011_1101; angle 90.5 deg = 5792 q6; 1234.5 mm = 4938 q2.
        let bytes = [
            0x3D,
            ((5792 & 0x7F) << 1 | 1) as u8,
            (5792 >> 7) as u8,
            0x4A,
            0x13,
        ];
        let mut p = NodeParser::new();
        let nodes = parse_all(&mut p, &bytes);
        assert_eq!(
            nodes,
            vec![Node {
                quality: 15,
                start: true,
                angle_q6: 5792,
                distance_q2: 4938
            }]
        );
        assert_eq!(nodes[0].angle_deg(), 90.5);
        assert_eq!(nodes[0].distance_mm(), 1234.5);
        assert_eq!(nodes[0].to_bytes(), bytes);
        assert_eq!(p.dropped_bytes(), 0);
    }

    #[test]
    fn nodes_split_across_chunks_come_out_whole() {
        let a = node(true, 100, 2000).to_bytes();
        let b = node(false, 23_039, 0).to_bytes();
        let stream: Vec<u8> = a.iter().chain(b.iter()).copied().collect();
        for cut in 0..=stream.len() {
            let mut p = NodeParser::new();
            let mut nodes = parse_all(&mut p, &stream[..cut]);
            nodes.extend(parse_all(&mut p, &stream[cut..]));
            assert_eq!(
                nodes,
                vec![node(true, 100, 2000), node(false, 23_039, 0)],
                "cut {cut}"
            );
        }
    }

    #[test]
    fn a_bad_check_bit_drops_bytes_until_the_next_good_node() {
        let good = node(false, 6400, 800).to_bytes();
        let mut bad = node(false, 6400, 800).to_bytes();
        bad[1] &= !1; // C = 0
        let mut stream = good.to_vec();
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        stream.extend_from_slice(&good);
        let mut p = NodeParser::new();
        let nodes = parse_all(&mut p, &stream);
        assert_eq!(nodes.first(), Some(&node(false, 6400, 800)));
        assert_eq!(nodes.last(), Some(&node(false, 6400, 800)));
        assert!(nodes.len() >= 3, "{nodes:?}");
        assert!(p.dropped_bytes() >= 1);
        assert_eq!(p.sync_losses(), 1);
    }

    #[test]
    fn s_and_not_s_must_differ() {
        let mut p = NodeParser::new();
        let mut b = node(true, 64, 4).to_bytes();
        b[0] |= 0b10; // S = 1 and !S = 1
                      // Dropped as soon as it arrives, without waiting for the rest of the node.
        assert_eq!(p.push(b[0]), None);
        assert_eq!((p.pending(), p.dropped_bytes()), (0, 1));
        assert!(parse_all(&mut p, &b[1..]).is_empty());
        assert_eq!(p.sync_losses(), 0);
    }

    #[test]
    fn angles_of_360_degrees_or_more_are_refused() {
        let mut p = NodeParser::new();
        let b = node(false, FULL_TURN_Q6, 4).to_bytes();
        assert!(parse_all(&mut p, &b).is_empty());
        assert!(p.dropped_bytes() >= 1);
    }

    #[test]
    fn descriptors_and_health_parse() {
        let scan = [0xA5, 0x5A, 0x05, 0x00, 0x00, 0x40, 0x81];
        assert_eq!(Descriptor::parse(&scan), Ok(Descriptor::SCAN));
        assert_eq!(Descriptor::SCAN.to_bytes(), scan);
        let health = [0xA5, 0x5A, 0x03, 0x00, 0x00, 0x00, 0x06];
        assert_eq!(Descriptor::parse(&health), Ok(Descriptor::HEALTH));
        let bad = [0xA5, 0x00, 0x03, 0x00, 0x00, 0x00, 0x06];
        assert_eq!(
            Descriptor::parse(&bad),
            Err(ProtocolError::DescriptorSync(bad))
        );
        assert_eq!(
            Health::parse(&[2, 0x34, 0x12]),
            Ok(Health {
                status: HealthStatus::Error,
                error_code: 0x1234
            })
        );
        assert_eq!(
            Health::parse(&[1, 0, 0]).unwrap().status,
            HealthStatus::Warning
        );
        assert_eq!(
            Health::parse(&[3, 0, 0]),
            Err(ProtocolError::HealthStatus(3))
        );
        assert_eq!(Command::Scan.request(), [0xA5, 0x20]);
        assert_eq!(Command::Stop.request(), [0xA5, 0x25]);
        assert_eq!(Command::Reset.request(), [0xA5, 0x40]);
        assert_eq!(Command::GetHealth.request(), [0xA5, 0x52]);
    }
}
