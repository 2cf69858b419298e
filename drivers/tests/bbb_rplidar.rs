//! The RPLidar A1 driver against hostile input: random and corrupted byte streams
//! (proptest, fixed seed), and a pseudo-terminal with a thread playing the LIDAR.

use mbot_drivers::bbb::config::BbbLidarConfig;
use mbot_drivers::bbb::rplidar::protocol::{Command, Descriptor, Node, NodeParser};
use mbot_drivers::bbb::rplidar::{RpLidar, ScanStream, TtyPort};
use mbot_drivers::bbb::MonotonicClock;
use mbot_runtime::msg::{LidarScan, MAX_SCAN_BEAMS};
use mbot_testkit::pty::Pty;
use proptest::prelude::*;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn node_strategy() -> impl Strategy<Value = Node> {
    (0u8..64, any::<bool>(), 0u16..360 * 64, any::<u16>()).prop_map(
        |(quality, start, angle_q6, distance_q2)| Node {
            quality,
            start,
            angle_q6,
            distance_q2,
        },
    )
}

fn bytes_of(nodes: &[Node]) -> Vec<u8> {
    nodes.iter().flat_map(|n| n.to_bytes()).collect()
}

fn parse(bytes: &[u8]) -> (Vec<Node>, NodeParser) {
    let mut p = NodeParser::new();
    let nodes = bytes.iter().filter_map(|&b| p.push(b)).collect();
    (nodes, p)
}

/// Every scan the stream delivers is well formed.
fn check_scan(scan: &LidarScan) -> Result<(), TestCaseError> {
    let n = scan.beam_count as usize;
    prop_assert!((1..=MAX_SCAN_BEAMS).contains(&n));
    for i in 0..n {
        prop_assert!(scan.range_m[i].is_finite() && scan.range_m[i] >= 0.0);
        let a = scan.angle_rad[i];
        prop_assert!((0.0..core::f32::consts::TAU).contains(&a), "angle {a}");
        prop_assert!((0.0..=1.0).contains(&scan.intensity[i]));
    }
    prop_assert!(scan.time_offset_ns[..n].windows(2).all(|w| w[0] <= w[1]));
    prop_assert!(scan.range_m[n..].iter().all(|&r| r == 0.0));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, rng_seed: proptest::test_runner::RngSeed::Fixed(0x7270_6c64), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_in_random_chunks_never_panic_and_every_byte_is_accounted_for(
        bytes in proptest::collection::vec(any::<u8>(), 0..6000),
        chunk in 1usize..700,
    ) {
        let mut stream = ScanStream::new(115_200, 30.0);
        let mut out = LidarScan::boxed_empty();
        let mut t = 0;
        for piece in bytes.chunks(chunk) {
            t += 5_000_000;
            stream.feed(piece, t);
            if stream.take(&mut out) {
                check_scan(&out)?;
                prop_assert!(out.stamp_ns <= t);
            }
        }
        let p = &stream.parser;
        prop_assert_eq!(p.nodes() * 5 + p.dropped_bytes() + p.pending() as u64, bytes.len() as u64);
    }

    #[test]
    fn valid_nodes_after_garbage_are_recovered(
        garbage in proptest::collection::vec(any::<u8>(), 0..300),
        nodes in proptest::collection::vec(node_strategy(), 12..80),
    ) {
        let mut bytes = garbage;
        bytes.extend(bytes_of(&nodes));
        let (got, _) = parse(&bytes);
        // A false lock straddling the garbage's end may eat a few nodes; the rest come out.
        let tail = &nodes[8..];
        prop_assert!(got.len() >= tail.len());
        prop_assert_eq!(&got[got.len() - tail.len()..], tail);
    }

    #[test]
    fn a_corrupted_valid_stream_resynchronises_after_the_damage(
        nodes in proptest::collection::vec(node_strategy(), 40..120),
        damage in proptest::collection::vec((0usize..100, any::<u8>(), any::<bool>()), 1..6),
    ) {
        // Damage lands in the first 20 nodes: bytes overwritten, or inserted.
        let mut bytes = bytes_of(&nodes);
        for &(at, value, insert) in &damage {
            if insert {
                bytes.insert(at, value);
            } else {
                bytes[at] ^= value | 1;
            }
        }
        let (got, p) = parse(&bytes);
        let tail = &nodes[28..];
        prop_assert!(got.len() >= tail.len());
        prop_assert_eq!(&got[got.len() - tail.len()..], tail);
        prop_assert_eq!(got.len() as u64 * 5 + p.dropped_bytes() + p.pending() as u64, bytes.len() as u64);
    }

    #[test]
    fn chunk_boundaries_do_not_change_what_is_parsed(
        bytes in proptest::collection::vec(any::<u8>(), 0..2000),
        nodes in proptest::collection::vec(node_strategy(), 0..50),
        cuts in proptest::collection::vec(1usize..40, 1..20),
    ) {
        let mut all = bytes;
        all.extend(bytes_of(&nodes));
        let (whole, _) = parse(&all);
        let mut p = NodeParser::new();
        let mut pieces = Vec::new();
        let mut rest = &all[..];
        let mut i = 0;
        while !rest.is_empty() {
            let n = cuts[i % cuts.len()].min(rest.len());
            pieces.extend(rest[..n].iter().filter_map(|&b| p.push(b)));
            rest = &rest[n..];
            i += 1;
        }
        prop_assert_eq!(whole, pieces);
    }
}

// ---------------------------------------------------------------------------------------
// A pseudo-terminal LIDAR.

const NODES_PER_REV: usize = 360;

/// Revolution `k` (1-based): 360 nodes one degree apart, all at `k` m.
fn revolution(k: usize) -> Vec<Node> {
    (0..NODES_PER_REV)
        .map(|i| Node {
            quality: 50,
            start: i == 0,
            angle_q6: (i * 64) as u16,
            distance_q2: (k * 4000) as u16,
        })
        .collect()
}

/// Reads requests from the master until `want`, within `timeout`; returns every
/// request seen.
fn await_request(
    master: &mut std::fs::File,
    want: Command,
    seen: &mut Vec<u8>,
    timeout: Duration,
) -> bool {
    let deadline = Instant::now() + timeout;
    let mut pending = Vec::new();
    while Instant::now() < deadline {
        let mut p = libc::pollfd {
            fd: master.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        if unsafe { libc::poll(&mut p, 1, 20) } <= 0 {
            continue;
        }
        let mut buf = [0u8; 64];
        let Ok(n) = master.read(&mut buf) else {
            return false;
        };
        pending.extend_from_slice(&buf[..n]);
        while pending.len() >= 2 {
            let request = [pending[0], pending[1]];
            pending.drain(..2);
            seen.push(request[1]);
            if request == want.request() {
                return true;
            }
        }
    }
    false
}

/// The LIDAR's side: answers health and scan, then streams revolutions with faults.
fn play_lidar(mut master: std::fs::File) -> (Vec<u8>, bool) {
    let mut seen = Vec::new();
    let t = Duration::from_secs(10);
    if !await_request(&mut master, Command::GetHealth, &mut seen, t) {
        return (seen, false);
    }
    let mut answer = Descriptor::HEALTH.to_bytes().to_vec();
    answer.extend_from_slice(&[0, 0, 0]);
    master.write_all(&answer).unwrap();
    if !await_request(&mut master, Command::Scan, &mut seen, t) {
        return (seen, false);
    }
    master.write_all(&Descriptor::SCAN.to_bytes()).unwrap();

    let mut stream = Vec::new();
    // The end of a revolution already under way when the scan began.
    stream.extend(revolution(9)[300..].iter().flat_map(Node::to_bytes));
    for k in 1..=5 {
        for (i, node) in revolution(k).iter().enumerate() {
            let mut b = node.to_bytes();
            if k == 2 && i == 100 {
                b[1] &= !1; // check bit C cleared: a corrupt node
            }
            if k == 3 && i == 200 {
                stream.extend_from_slice(&[0x00, 0x00, 0x00]); // lost sync
            }
            stream.extend_from_slice(&b);
        }
    }
    // Starts revolution 6, which finishes the fifth.
    stream.extend_from_slice(&revolution(6)[0].to_bytes());
    // Chunks of 97 bytes cut nodes anywhere; in revolution 4 one chunk stops two bytes
    // into its node 50 and the rest comes 30 ms later (a short read).
    let short_at = 60 * 5 + 3 * NODES_PER_REV * 5 + 3 + 50 * 5 + 2;
    assert_eq!(
        &stream[short_at - 2..short_at],
        &revolution(4)[50].to_bytes()[..2]
    );
    let mut sent = 0;
    while sent < stream.len() {
        let mut end = (sent + 97).min(stream.len());
        if sent < short_at && end > short_at {
            end = short_at;
        }
        master.write_all(&stream[sent..end]).unwrap();
        sent = end;
        std::thread::sleep(Duration::from_millis(if sent == short_at { 30 } else { 1 }));
    }
    let stopped = await_request(&mut master, Command::Stop, &mut seen, t);
    (seen, stopped)
}

#[test]
fn a_pseudo_terminal_lidar_with_faults_delivers_whole_revolutions() {
    let pty = Pty::open(80, 24).unwrap();
    let master = std::fs::File::from(pty.master.try_clone().unwrap());
    let lidar_side = std::thread::spawn(move || play_lidar(master));
    let config = BbbLidarConfig {
        port: pty.slave_path().unwrap(),
        // A pseudo-terminal has no modem lines.
        motor_dtr: false,
        ..BbbLidarConfig::default()
    };
    let port = TtyPort::open(&config.port, config.baud).unwrap();
    let mut lidar = RpLidar::open(Box::new(port), &config, Arc::new(MonotonicClock)).unwrap();
    let mut out = LidarScan::boxed_empty();
    let mut scans: Vec<(usize, u32, f32, f32, u32)> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while lidar.stats().revolutions < 5 || scans.last().is_some_and(|s| s.0 != 5) {
        assert!(
            Instant::now() < deadline,
            "stats {:?}, scans {scans:?}",
            lidar.stats()
        );
        if lidar.read_scan(&mut out).unwrap() {
            let n = out.beam_count as usize;
            let k = out.range_m[0].round() as usize;
            assert!(
                out.range_m[..n].iter().all(|&r| r == k as f32),
                "revolution {k}"
            );
            let offsets = &out.time_offset_ns[..n];
            assert!(offsets.windows(2).all(|w| w[0] <= w[1]), "revolution {k}");
            scans.push((
                k,
                out.beam_count,
                out.angle_rad[0],
                out.angle_rad[90],
                offsets[n - 1],
            ));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let stats = lidar.stats();
    drop(lidar);
    let (requests, stopped) = lidar_side.join().unwrap();
    assert!(stopped, "no stop request at the end: {requests:02x?}");
    assert_eq!(requests, [0x25, 0x52, 0x20, 0x25]);

    assert_eq!(stats.revolutions, 5, "{stats:?}");
    assert!(stats.dropped_bytes >= 4, "{stats:?}");
    assert!(stats.sync_losses >= 2, "{stats:?}");
    for &(k, beams, a0, a90, last_offset) in &scans {
        assert!((1..=5).contains(&k), "{scans:?}");
        match k {
            2 => assert!((354..NODES_PER_REV as u32).contains(&beams), "{scans:?}"),
            _ => assert_eq!(beams, NODES_PER_REV as u32, "revolution {k}: {scans:?}"),
        }
        assert_eq!(a0, 0.0);
        // One degree clockwise a node: node 90 is 270 degrees counter-clockwise.
        assert!((a90 - 1.5 * core::f32::consts::PI).abs() < 1e-5, "{a90}");
        assert!(last_offset > 0 && last_offset < 2_000_000_000, "{scans:?}");
    }
    assert_eq!(scans.last().map(|s| s.0), Some(5));
}

/// Slamtec's SDK (net_serial.cpp): on the A1's USB adapter DTR set stops the motor. With
/// HUPCL, closing the port drops DTR and the motor spins up again after our stop, so the
/// port is opened with HUPCL cleared, and stays so after it is closed.
#[test]
fn the_serial_port_keeps_dtr_after_close_hupcl_cleared() {
    let pty = Pty::open(80, 24).unwrap();
    let cflag = || {
        // SAFETY: all-zero is a valid termios for tcgetattr to overwrite.
        let mut t: libc::termios = unsafe { std::mem::zeroed() };
        // SAFETY: the slave is an open terminal; `t` a termios to fill.
        assert_eq!(unsafe { libc::tcgetattr(pty.slave.as_raw_fd(), &mut t) }, 0);
        t.c_cflag
    };
    // A USB serial port starts with the kernel's tty_std_termios (drivers/tty/tty_io.c:
    // `B38400 | CS8 | CREAD | HUPCL`); a pty does not, so it is given HUPCL as a ttyUSB has.
    // SAFETY: all-zero is a valid termios for tcgetattr to overwrite; the slave is open.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        assert_eq!(libc::tcgetattr(pty.slave.as_raw_fd(), &mut t), 0);
        t.c_cflag |= libc::HUPCL;
        assert_eq!(libc::tcsetattr(pty.slave.as_raw_fd(), libc::TCSANOW, &t), 0);
    }
    assert_ne!(cflag() & libc::HUPCL, 0, "HUPCL set as a ttyUSB starts");
    let port = TtyPort::open(&pty.slave_path().unwrap(), 115_200).unwrap();
    assert_eq!(cflag() & libc::HUPCL, 0, "HUPCL still set while open");
    drop(port);
    assert_eq!(cflag() & libc::HUPCL, 0, "HUPCL set again at close");
}
