//! From nodes with arrival times to revolutions in the stack's [`LidarScan`] layout.
//!
//! # Revolutions
//!
//! A revolution is the nodes from one start flag to the next; nodes before the first
//! start flag (a revolution already under way at open) are skipped. It is delivered when
//! the next start flag arrives, since only then is its end known. A revolution finished
//! before the previous one was read replaces it, as the simulator's does. Beams beyond
//! [`MAX_SCAN_BEAMS`] are dropped and counted.
//!
//! # Angles
//!
//! The A1 measures clockwise seen from above; the stack counts counter-clockwise from the
//! robot's forward axis. A beam at `theta` degrees clockwise from the LIDAR's zero is at
//! `mount_yaw - theta`, wrapped to [0, 2pi) as the simulator's angles are. Beams stay in
//! arrival order (so their angles decrease), each with its own time.
//!
//! # Times
//!
//! The driver reads the port once per tick, so a chunk of bytes arrives with one read
//! time. A node's arrival is estimated back from that: the bytes after it in the chunk
//! took 10 bit times each on the line (the link runs nearly full while scanning), never
//! earlier than the previous node's. The revolution's stamp is its start node's time; each
//! beam's offset is the revolution's span (start to next start) times the share of the
//! sweep it had reached, the sweep being the sum of forward angle steps: the head turns
//! at a steady rate, so the angle says when a beam was taken better than the coarse
//! arrival times, and nodes lost to a resync leave no gap in the timing. Ranges are in m
//! (0 where the A1 got no return), intensities the quality over 63.

use super::protocol::{Node, NodeParser};
use mbot_runtime::msg::{LidarScan, MAX_SCAN_BEAMS};

#[derive(Debug)]
struct Beams {
    range_m: Vec<f32>,
    angle_rad: Vec<f32>,
    intensity: Vec<f32>,
    offset_ns: Vec<u32>,
    /// The A1's clockwise angle, for the sweep.
    cw_deg: Vec<f32>,
    n: usize,
    start_ns: u64,
}

impl Beams {
    fn new() -> Self {
        Self {
            range_m: vec![0.0; MAX_SCAN_BEAMS],
            angle_rad: vec![0.0; MAX_SCAN_BEAMS],
            intensity: vec![0.0; MAX_SCAN_BEAMS],
            offset_ns: vec![0; MAX_SCAN_BEAMS],
            cw_deg: vec![0.0; MAX_SCAN_BEAMS],
            n: 0,
            start_ns: 0,
        }
    }
}

/// The forward step from one clockwise angle to the next; a step back (jitter) is 0.
fn sweep_step_deg(from: f32, to: f32) -> f64 {
    let d = (f64::from(to) - f64::from(from)).rem_euclid(360.0);
    if d > 180.0 {
        0.0
    } else {
        d
    }
}

/// A clockwise LIDAR angle in degrees as the stack's: counter-clockwise from the robot's
/// forward axis, in [0, 2pi).
pub fn robot_angle_rad(cw_deg: f64, mount_yaw_rad: f64) -> f32 {
    let a = (mount_yaw_rad - cw_deg.to_radians()).rem_euclid(core::f64::consts::TAU) as f32;
    // Rounding to f32 may land on 2pi itself.
    if a >= core::f32::consts::TAU {
        0.0
    } else {
        a
    }
}

/// Collects nodes into revolutions.
#[derive(Debug)]
pub struct RevolutionAssembler {
    mount_yaw_rad: f64,
    filling: Beams,
    ready: Beams,
    /// Scratch: each beam's sweep from the first, in degrees.
    sweep_deg: Vec<f64>,
    fresh: bool,
    started: bool,
    revolutions: u64,
    overflow_beams: u64,
    skipped_nodes: u64,
}

impl RevolutionAssembler {
    pub fn new(mount_yaw_deg: f64) -> Self {
        Self {
            mount_yaw_rad: mount_yaw_deg.to_radians(),
            filling: Beams::new(),
            ready: Beams::new(),
            sweep_deg: vec![0.0; MAX_SCAN_BEAMS],
            fresh: false,
            started: false,
            revolutions: 0,
            overflow_beams: 0,
            skipped_nodes: 0,
        }
    }

    /// Adds a node that arrived at `t_ns`.
    pub fn push(&mut self, node: Node, t_ns: u64) {
        let cw_deg = node.angle_deg();
        if node.start {
            if self.started && self.filling.n > 0 {
                self.finish(t_ns, cw_deg as f32);
            }
            self.started = true;
            self.filling.n = 0;
            self.filling.start_ns = t_ns;
        }
        if !self.started {
            self.skipped_nodes += 1;
            return;
        }
        let b = &mut self.filling;
        if b.n == MAX_SCAN_BEAMS {
            self.overflow_beams += 1;
            return;
        }
        let i = b.n;
        let range_m = (node.distance_mm() / 1000.0) as f32;
        b.range_m[i] = range_m;
        b.angle_rad[i] = robot_angle_rad(cw_deg, self.mount_yaw_rad);
        b.intensity[i] = if range_m > 0.0 {
            f32::from(node.quality) / 63.0
        } else {
            0.0
        };
        b.cw_deg[i] = cw_deg as f32;
        b.n += 1;
    }

    /// Times the filling revolution's beams, the next one starting at `next_ns` at
    /// `next_cw_deg`, and makes it the ready one.
    fn finish(&mut self, next_ns: u64, next_cw_deg: f32) {
        let b = &mut self.filling;
        let n = b.n;
        let sweep = &mut self.sweep_deg;
        sweep[0] = 0.0;
        for i in 1..n {
            sweep[i] = sweep[i - 1] + sweep_step_deg(b.cw_deg[i - 1], b.cw_deg[i]);
        }
        let total = sweep[n - 1] + sweep_step_deg(b.cw_deg[n - 1], next_cw_deg);
        let span_ns = next_ns.saturating_sub(b.start_ns) as f64;
        for (i, (offset, swept)) in b.offset_ns[..n].iter_mut().zip(&sweep[..n]).enumerate() {
            let share = if total > 0.0 {
                swept / total
            } else {
                i as f64 / n as f64
            };
            *offset = (span_ns * share).min(f64::from(u32::MAX)) as u32;
        }
        std::mem::swap(&mut self.filling, &mut self.ready);
        self.fresh = true;
        self.revolutions += 1;
    }

    /// Copies the last finished revolution into `out`, once.
    pub fn take(&mut self, out: &mut LidarScan) -> bool {
        if !self.fresh {
            return false;
        }
        self.fresh = false;
        let b = &self.ready;
        let n = b.n;
        out.stamp_ns = b.start_ns;
        out.beam_count = n as u32;
        out._reserved = 0;
        out.range_m[..n].copy_from_slice(&b.range_m[..n]);
        out.intensity[..n].copy_from_slice(&b.intensity[..n]);
        out.angle_rad[..n].copy_from_slice(&b.angle_rad[..n]);
        out.time_offset_ns[..n].copy_from_slice(&b.offset_ns[..n]);
        out.range_m[n..].fill(0.0);
        out.intensity[n..].fill(0.0);
        out.angle_rad[n..].fill(0.0);
        out.time_offset_ns[n..].fill(0);
        true
    }

    /// Revolutions finished so far.
    pub fn revolutions(&self) -> u64 {
        self.revolutions
    }

    /// Beams dropped because a revolution had [`MAX_SCAN_BEAMS`] already.
    pub fn overflow_beams(&self) -> u64 {
        self.overflow_beams
    }

    /// Nodes before the first start flag.
    pub fn skipped_nodes(&self) -> u64 {
        self.skipped_nodes
    }
}

/// Bytes as they are read, to revolutions: the parser, the arrival times, the assembler.
#[derive(Debug)]
pub struct ScanStream {
    pub parser: NodeParser,
    pub revolutions: RevolutionAssembler,
    byte_ns: u64,
    last_node_ns: u64,
}

impl ScanStream {
    /// For a link at `baud` (10 bits a byte: 8N1).
    pub fn new(baud: u32, mount_yaw_deg: f64) -> Self {
        Self {
            parser: NodeParser::new(),
            revolutions: RevolutionAssembler::new(mount_yaw_deg),
            byte_ns: 10_000_000_000 / u64::from(baud.max(1)),
            last_node_ns: 0,
        }
    }

    /// Takes a chunk read at `read_ns`.
    pub fn feed(&mut self, chunk: &[u8], read_ns: u64) {
        let last = chunk.len().saturating_sub(1);
        for (j, &byte) in chunk.iter().enumerate() {
            if let Some(node) = self.parser.push(byte) {
                let behind_ns = (last - j) as u64 * self.byte_ns;
                let t = read_ns.saturating_sub(behind_ns).max(self.last_node_ns);
                self.last_node_ns = t;
                self.revolutions.push(node, t);
            }
        }
    }

    /// The last finished revolution, once.
    pub fn take(&mut self, out: &mut LidarScan) -> bool {
        self.revolutions.take(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::{FRAC_PI_2, PI};

    fn node(start: bool, deg: f64, mm: f64) -> Node {
        Node {
            quality: 63,
            start,
            angle_q6: (deg * 64.0).round() as u16,
            distance_q2: (mm * 4.0).round() as u16,
        }
    }

    #[test]
    fn clockwise_angles_become_counter_clockwise_from_forward() {
        assert_eq!(robot_angle_rad(0.0, 0.0), 0.0);
        assert!((robot_angle_rad(90.0, 0.0) - 3.0 * FRAC_PI_2).abs() < 1e-6);
        assert!((robot_angle_rad(270.0, 0.0) - FRAC_PI_2).abs() < 1e-6);
        assert!((robot_angle_rad(180.0, 0.0) - PI).abs() < 1e-6);
        // A LIDAR whose zero points left: its 90 deg clockwise is straight ahead.
        assert!(robot_angle_rad(90.0, 90f64.to_radians()).abs() < 1e-6);
        assert_eq!(robot_angle_rad(1e-9, 0.0), 0.0);
    }

    #[test]
    fn one_revolution_per_start_flag_with_times_spread_by_angle() {
        let mut a = RevolutionAssembler::new(0.0);
        let mut out = LidarScan::boxed_empty();
        // A partial revolution first: skipped.
        a.push(node(false, 300.0, 500.0), 0);
        a.push(node(true, 0.0, 1000.0), 1_000);
        a.push(node(false, 90.0, 0.0), 2_000);
        a.push(node(false, 180.0, 2000.0), 3_000);
        // 225 deg was lost to a resync; the time still follows the angle.
        a.push(node(false, 270.0, 3000.0), 3_500);
        assert!(!a.take(&mut out));
        a.push(node(true, 0.0, 1000.0), 201_000);
        assert!(a.take(&mut out));
        assert!(!a.take(&mut out), "delivered twice");
        assert_eq!(a.skipped_nodes(), 1);
        assert_eq!(out.stamp_ns, 1_000);
        assert_eq!(out.beam_count, 4);
        assert_eq!(&out.range_m[..5], &[1.0, 0.0, 2.0, 3.0, 0.0]);
        assert_eq!(&out.intensity[..5], &[1.0, 0.0, 1.0, 1.0, 0.0]);
        assert_eq!(&out.time_offset_ns[..4], &[0, 50_000, 100_000, 150_000]);
        let want = [0.0, 3.0 * FRAC_PI_2, PI, FRAC_PI_2];
        for (got, want) in out.angle_rad[..4].iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{:?}", &out.angle_rad[..4]);
        }
    }

    #[test]
    fn a_revolution_longer_than_the_message_is_cut_and_counted() {
        let mut a = RevolutionAssembler::new(0.0);
        let mut out = LidarScan::boxed_empty();
        a.push(node(true, 0.0, 100.0), 0);
        for i in 1..MAX_SCAN_BEAMS + 10 {
            a.push(
                node(
                    false,
                    359.0 * i as f64 / (MAX_SCAN_BEAMS + 10) as f64,
                    100.0,
                ),
                i as u64,
            );
        }
        a.push(node(true, 0.0, 100.0), 1_000_000);
        assert!(a.take(&mut out));
        assert_eq!(out.beam_count as usize, MAX_SCAN_BEAMS);
        assert_eq!(a.overflow_beams(), 10);
        let offsets = &out.time_offset_ns[..MAX_SCAN_BEAMS];
        assert!(offsets.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn node_times_count_back_from_the_read_by_the_bytes_after_them() {
        let mut s = ScanStream::new(115_200, 0.0);
        let mut chunk = Vec::new();
        chunk.extend_from_slice(&node(true, 0.0, 100.0).to_bytes());
        chunk.extend_from_slice(&node(false, 180.0, 100.0).to_bytes());
        s.feed(&chunk, 10_000_000);
        let mut chunk = node(true, 0.0, 100.0).to_bytes().to_vec();
        chunk.extend_from_slice(&[0xFF; 3]); // a partial node after it
        s.feed(&chunk, 20_000_000);
        let mut out = LidarScan::boxed_empty();
        assert!(s.take(&mut out));
        // 86805 ns a byte: the first node's last byte had 5 more behind it.
        assert_eq!(out.stamp_ns, 10_000_000 - 5 * 86_805);
        let span = 20_000_000 - 3 * 86_805 - out.stamp_ns;
        assert_eq!(out.time_offset_ns[1], (span / 2) as u32);
    }
}
