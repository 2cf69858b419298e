//! The RPLidar A1 on a serial port: the protocol parsed here (the `rplidar_drv` crate
//! does not build with current Rust), revolutions delivered in the stack's scan layout.
//!
//! - [`protocol`]: requests, descriptors, health, nodes, and the resynchronising
//!   [`NodeParser`].
//! - [`scan`]: nodes with arrival times into revolutions ([`ScanStream`]).
//! - [`serial`]: the [`SerialPort`] trait and the termios [`TtyPort`].
//!
//! # Open
//!
//! DTR up (motor stopped) while talking; a stop request, 10 ms (the protocol asks for
//! 1 ms before the next request), the input flushed of an earlier run's nodes; then the
//! health request. Status 2 (error) refuses the start with the error code: the A1 has
//! shut its laser down and wants a power cycle. Status 1 (warning) is logged. Then DTR
//! down (motor spins) and the scan request. Each answer is looked for by its exact
//! descriptor within `response_timeout_ms`, bytes before it skipped, so stray bytes of a
//! LIDAR that was still scanning do not confuse the start.
//!
//! # Reading
//!
//! [`RpLidar::read_scan`] reads whatever the port holds into a buffer allocated at open,
//! feeds it with its read time to the [`ScanStream`], and hands out the last finished
//! revolution. A LIDAR that sends nothing for `stall_timeout_ms` is an error (unplugged,
//! or its motor stalled). Dropping the driver sends stop and raises DTR.

pub mod protocol;
pub mod scan;
pub mod serial;

pub use protocol::{Command, Descriptor, Health, HealthStatus, Node, NodeParser};
pub use scan::{robot_angle_rad, RevolutionAssembler, ScanStream};
pub use serial::{SerialPort, TtyPort};

use super::error::BbbError;
use super::time::Clock;
use crate::bbb::config::BbbLidarConfig;
use mbot_runtime::msg::LidarScan;
use protocol::{DESCRIPTOR_LEN, HEALTH_LEN};
use std::sync::Arc;

const STOP_WAIT_NS: u64 = 10_000_000;
/// Bytes read per call: 0.35 s of the link at 115200 baud, far more than a tick brings.
const READ_BUFFER: usize = 4096;
/// Reads per `read_scan` at most, so a flooding port cannot hold the tick.
const MAX_READS_PER_CALL: usize = 8;

/// What the stream has seen so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LidarStats {
    pub nodes: u64,
    pub dropped_bytes: u64,
    pub sync_losses: u64,
    pub revolutions: u64,
    pub overflow_beams: u64,
}

/// A scanning RPLidar A1.
pub struct RpLidar {
    port: Box<dyn SerialPort>,
    clock: Arc<dyn Clock>,
    stream: ScanStream,
    buf: Vec<u8>,
    motor_dtr: bool,
    spin_up_ns: u64,
    response_timeout_ms: u64,
    stall_timeout_ns: u64,
    last_bytes_ns: u64,
    health: Option<Health>,
    running: bool,
}

impl RpLidar {
    /// Checks the LIDAR's health, starts its motor and a scan.
    pub fn open(
        port: Box<dyn SerialPort>,
        config: &BbbLidarConfig,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, BbbError> {
        let now = clock.now_ns();
        let mut lidar = Self {
            port,
            clock,
            stream: ScanStream::new(config.baud, config.mount_yaw_deg),
            buf: vec![0; READ_BUFFER],
            motor_dtr: config.motor_dtr,
            spin_up_ns: config.spin_up_ms.saturating_mul(1_000_000),
            response_timeout_ms: config.response_timeout_ms,
            stall_timeout_ns: config.stall_timeout_ms.saturating_mul(1_000_000),
            last_bytes_ns: now,
            health: None,
            // From here on a failure stops the LIDAR (in Drop).
            running: true,
        };
        lidar.start()?;
        Ok(lidar)
    }

    fn start(&mut self) -> Result<(), BbbError> {
        if self.motor_dtr {
            self.port.set_dtr(true)?;
        }
        self.port.write_all(&Command::Stop.request())?;
        self.clock.sleep_ns(STOP_WAIT_NS);
        self.port.discard_input()?;
        self.port.write_all(&Command::GetHealth.request())?;
        self.await_descriptor(Descriptor::HEALTH, "health")?;
        let mut b = [0u8; HEALTH_LEN];
        for byte in &mut b {
            *byte = self.next_byte("health")?;
        }
        let health = Health::parse(&b).map_err(|e| self.refuse(e.to_string()))?;
        self.health = Some(health);
        match health.status {
            HealthStatus::Good => {}
            HealthStatus::Warning => tracing::warn!(
                "{}: the LIDAR reports a health warning (code {:#06x})",
                self.port.path().display(),
                health.error_code
            ),
            HealthStatus::Error => {
                return Err(self.refuse(format!(
                    "the LIDAR reports a health error (code {:#06x}): it has stopped its laser; \
                     power it off and on again",
                    health.error_code
                )))
            }
        }
        if self.motor_dtr {
            self.port.set_dtr(false)?;
            // Slamtec's SDK waits this long after starting the A1's motor (DTR cleared)
            // before it asks for a scan; scans asked for sooner come while it spins up.
            self.clock.sleep_ns(self.spin_up_ns);
        }
        self.port.write_all(&Command::Scan.request())?;
        self.await_descriptor(Descriptor::SCAN, "scan")?;
        self.last_bytes_ns = self.clock.now_ns();
        Ok(())
    }

    fn refuse(&self, message: String) -> BbbError {
        BbbError::device(self.port.path(), message)
    }

    /// Reads until the exact descriptor `want`, skipping other bytes.
    fn await_descriptor(&mut self, want: Descriptor, what: &str) -> Result<(), BbbError> {
        let want = want.to_bytes();
        let mut window = [0u8; DESCRIPTOR_LEN];
        let mut have = 0;
        let mut skipped = 0u64;
        let deadline = self.clock.now_ns() + self.response_timeout_ms * 1_000_000;
        loop {
            let Some(byte) = self.byte_before(deadline)? else {
                return Err(self.refuse(format!(
                    "no answer to the {what} request ({want:02x?}) within {} ms ({skipped} other \
                     bytes came): is the LIDAR connected, powered, and at the configured baud?",
                    self.response_timeout_ms
                )));
            };
            window[have] = byte;
            have += 1;
            // Keep the longest prefix of `want` that the window ends with.
            while have > 0 && window[..have] != want[..have] {
                window.copy_within(1..have, 0);
                have -= 1;
                skipped += 1;
            }
            if have == DESCRIPTOR_LEN {
                if skipped > 0 {
                    tracing::debug!("skipped {skipped} bytes before the {what} descriptor");
                }
                return Ok(());
            }
        }
    }

    fn next_byte(&mut self, what: &str) -> Result<u8, BbbError> {
        let deadline = self.clock.now_ns() + self.response_timeout_ms * 1_000_000;
        self.byte_before(deadline)?.ok_or_else(|| {
            self.refuse(format!(
                "the {what} answer stopped short (nothing for {} ms)",
                self.response_timeout_ms
            ))
        })
    }

    fn byte_before(&mut self, deadline_ns: u64) -> Result<Option<u8>, BbbError> {
        let mut one = [0u8];
        loop {
            if self.port.read(&mut one)? == 1 {
                return Ok(Some(one[0]));
            }
            let now = self.clock.now_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            let left_ns = deadline_ns - now;
            if !self.port.wait_readable(left_ns.div_ceil(1_000_000))? {
                self.clock.sleep_ns(left_ns.min(1_000_000));
            }
        }
    }

    /// Reads what has arrived; fills `out` with a revolution finished since the last call.
    pub fn read_scan(&mut self, out: &mut LidarScan) -> Result<bool, BbbError> {
        for _ in 0..MAX_READS_PER_CALL {
            let n = self.port.read(&mut self.buf)?;
            if n == 0 {
                break;
            }
            let now = self.clock.now_ns();
            self.stream.feed(&self.buf[..n], now);
            self.last_bytes_ns = now;
            if n < self.buf.len() {
                break;
            }
        }
        let silent_ns = self.clock.now_ns().saturating_sub(self.last_bytes_ns);
        if silent_ns > self.stall_timeout_ns {
            return Err(self.refuse(format!(
                "the LIDAR sent nothing for {} ms (unplugged, or its motor stalled?)",
                silent_ns / 1_000_000
            )));
        }
        Ok(self.stream.take(out))
    }

    /// The health the LIDAR reported at open.
    pub fn health(&self) -> Option<Health> {
        self.health
    }

    pub fn stats(&self) -> LidarStats {
        let (p, r) = (&self.stream.parser, &self.stream.revolutions);
        LidarStats {
            nodes: p.nodes(),
            dropped_bytes: p.dropped_bytes(),
            sync_losses: p.sync_losses(),
            revolutions: r.revolutions(),
            overflow_beams: r.overflow_beams(),
        }
    }

    /// Stops the scan and the motor (also done on drop).
    pub fn shutdown(&mut self) -> Result<(), BbbError> {
        if !self.running {
            return Ok(());
        }
        self.running = false;
        let stop = self.port.write_all(&Command::Stop.request());
        let motor = if self.motor_dtr {
            self.port.set_dtr(true)
        } else {
            Ok(())
        };
        stop.and(motor)
    }
}

impl Drop for RpLidar {
    fn drop(&mut self) {
        if let Err(e) = self.shutdown() {
            tracing::error!("stopping the LIDAR: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fake::{FakeClock, FakeLidarPort};
    use super::*;

    fn revolution(nodes: usize) -> Vec<u8> {
        let mut bytes = Vec::new();
        for i in 0..nodes {
            let node = Node {
                quality: 40,
                start: i == 0,
                angle_q6: (i * 360 * 64 / nodes) as u16,
                distance_q2: 4000,
            };
            bytes.extend_from_slice(&node.to_bytes());
        }
        bytes
    }

    fn config() -> BbbLidarConfig {
        BbbLidarConfig::default()
    }

    #[test]
    fn open_checks_health_then_spins_and_scans_and_drop_stops() {
        let mut stream = revolution(100);
        stream.extend(revolution(100));
        stream.extend(revolution(1));
        let port = FakeLidarPort::new(stream);
        let clock = FakeClock::new(1_000);
        let mut lidar =
            RpLidar::open(Box::new(port.clone()), &config(), Arc::new(clock.clone())).unwrap();
        assert_eq!(port.written(), [0xA5, 0x25, 0xA5, 0x52, 0xA5, 0x20]);
        assert_eq!(port.dtr(), [true, false], "motor held, then spun");
        // The stop's 10 ms, then the SDK's 500 ms of spin-up before the scan request.
        assert!(
            clock.now_ns() >= 1_000 + 10_000_000 + 500_000_000,
            "{}",
            clock.now_ns()
        );
        assert_eq!(lidar.health().map(|h| h.status), Some(HealthStatus::Good));
        let mut out = LidarScan::boxed_empty();
        let mut scans = 0;
        for _ in 0..40 {
            clock.advance(5_000_000);
            if lidar.read_scan(&mut out).unwrap() {
                scans += 1;
                assert_eq!(out.beam_count, 100);
                assert!((out.range_m[7] - 1.0).abs() < 1e-6);
            }
        }
        assert_eq!(scans, 2);
        assert_eq!(lidar.stats().revolutions, 2);
        assert_eq!(lidar.stats().dropped_bytes, 0);
        drop(lidar);
        assert_eq!(&port.written()[6..], [0xA5, 0x25]);
        assert_eq!(port.dtr(), [true, false, true]);
    }

    #[test]
    fn a_health_error_refuses_the_start_with_its_code_and_stops() {
        let port = FakeLidarPort::new(Vec::new());
        port.set_health(2, 0x8001);
        let Err(e) = RpLidar::open(
            Box::new(port.clone()),
            &config(),
            Arc::new(FakeClock::new(0)),
        ) else {
            panic!("started a LIDAR in error");
        };
        assert_eq!(
            e.to_string(),
            "/fake/ttyUSB0: the LIDAR reports a health error (code 0x8001): it has stopped its \
             laser; power it off and on again"
        );
        assert_eq!(
            port.written(),
            [0xA5, 0x25, 0xA5, 0x52, 0xA5, 0x25],
            "no scan, then stop"
        );
        assert_eq!(port.dtr(), [true, true], "the motor never spun");
    }

    #[test]
    fn a_silent_port_times_out_saying_where() {
        let port = FakeLidarPort::new(Vec::new());
        port.go_silent();
        let clock = FakeClock::new(0);
        let Err(e) = RpLidar::open(Box::new(port), &config(), Arc::new(clock.clone())) else {
            panic!("opened a LIDAR that does not answer");
        };
        let text = e.to_string();
        assert!(
            text.starts_with("/fake/ttyUSB0: no answer to the health request ([a5, 5a, 03, 00, 00, 00, 06]) within 1000 ms (0 other bytes came)"),
            "{text}"
        );
        assert!(clock.now_ns() >= 1_000_000_000);
    }

    #[test]
    fn stray_bytes_before_a_descriptor_are_skipped() {
        let port = FakeLidarPort::new(revolution(3));
        let mut lidar = {
            // Bytes that arrive after the flush, before the health answer.
            struct Noisy(FakeLidarPort);
            impl SerialPort for Noisy {
                fn read(&mut self, buf: &mut [u8]) -> Result<usize, BbbError> {
                    self.0.read(buf)
                }
                fn write_all(&mut self, bytes: &[u8]) -> Result<(), BbbError> {
                    if bytes == Command::GetHealth.request() {
                        self.0.send(&[0xA5, 0x5A, 0xA5, 0x00, 0x5A]);
                    }
                    self.0.write_all(bytes)
                }
                fn wait_readable(&mut self, t: u64) -> Result<bool, BbbError> {
                    self.0.wait_readable(t)
                }
                fn discard_input(&mut self) -> Result<(), BbbError> {
                    self.0.discard_input()
                }
                fn set_dtr(&mut self, high: bool) -> Result<(), BbbError> {
                    self.0.set_dtr(high)
                }
                fn path(&self) -> &std::path::Path {
                    self.0.path()
                }
            }
            RpLidar::open(
                Box::new(Noisy(port.clone())),
                &config(),
                Arc::new(FakeClock::new(0)),
            )
            .unwrap()
        };
        assert_eq!(lidar.health().map(|h| h.error_code), Some(0));
        let mut out = LidarScan::boxed_empty();
        assert!(!lidar.read_scan(&mut out).unwrap());
        assert_eq!(lidar.stats().nodes, 3);
    }

    #[test]
    fn a_lidar_that_stops_sending_is_an_error() {
        let port = FakeLidarPort::new(revolution(10));
        let clock = FakeClock::new(0);
        let mut lidar = RpLidar::open(Box::new(port), &config(), Arc::new(clock.clone())).unwrap();
        let mut out = LidarScan::boxed_empty();
        assert!(!lidar.read_scan(&mut out).unwrap());
        clock.advance(1_500_000_000);
        assert!(!lidar.read_scan(&mut out).unwrap());
        clock.advance(1_000_000_000);
        let e = lidar.read_scan(&mut out).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/fake/ttyUSB0: the LIDAR sent nothing for 2500 ms (unplugged, or its motor stalled?)"
        );
    }
}
