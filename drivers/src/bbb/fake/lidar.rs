//! A serial port with a scripted RPLidar behind it.

use super::lock;
use crate::bbb::error::BbbError;
use crate::bbb::rplidar::protocol::{Command, Descriptor, SYNC};
use crate::bbb::rplidar::SerialPort;
use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, Mutex};

#[derive(Debug, Default)]
struct PortState {
    /// Bytes waiting to be read.
    incoming: VecDeque<u8>,
    /// Sent after the scan request.
    scan_stream: Vec<u8>,
    health: [u8; 3],
    silent: bool,
    written: Vec<u8>,
    dtr: Vec<bool>,
    max_read: usize,
}

/// A serial port with an RPLidar behind it: answers the health and scan requests with
/// their descriptors, then serves a scripted node stream, `max_read` bytes per read.
#[derive(Debug, Clone)]
pub struct FakeLidarPort {
    state: Arc<Mutex<PortState>>,
}

/// Where the fake port's errors say they happened.
pub const FAKE_PORT_PATH: &str = "/fake/ttyUSB0";

impl FakeLidarPort {
    /// A healthy LIDAR that streams `scan` after the scan request.
    pub fn new(scan: Vec<u8>) -> Self {
        Self {
            state: Arc::new(Mutex::new(PortState {
                scan_stream: scan,
                max_read: 64,
                ..PortState::default()
            })),
        }
    }

    /// The health answer's status and error code.
    pub fn set_health(&self, status: u8, code: u16) {
        let c = code.to_le_bytes();
        lock(&self.state).health = [status, c[0], c[1]];
    }

    /// Answers nothing at all.
    pub fn go_silent(&self) {
        lock(&self.state).silent = true;
    }

    /// More bytes, as if the LIDAR sent them now.
    pub fn send(&self, bytes: &[u8]) {
        lock(&self.state).incoming.extend(bytes.iter().copied());
    }

    pub fn set_max_read(&self, n: usize) {
        lock(&self.state).max_read = n.max(1);
    }

    /// Everything the driver sent.
    pub fn written(&self) -> Vec<u8> {
        lock(&self.state).written.clone()
    }

    /// Every DTR level set, in order.
    pub fn dtr(&self) -> Vec<bool> {
        lock(&self.state).dtr.clone()
    }

    /// Bytes not read yet.
    pub fn unread(&self) -> usize {
        lock(&self.state).incoming.len()
    }
}

impl SerialPort for FakeLidarPort {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, BbbError> {
        let mut s = lock(&self.state);
        let n = buf.len().min(s.incoming.len()).min(s.max_read);
        for b in &mut buf[..n] {
            *b = s.incoming.pop_front().unwrap_or(0);
        }
        Ok(n)
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), BbbError> {
        let mut s = lock(&self.state);
        s.written.extend_from_slice(bytes);
        if s.silent || bytes.len() != 2 || bytes[0] != SYNC {
            return Ok(());
        }
        if bytes[1] == Command::GetHealth as u8 {
            let health = s.health;
            s.incoming.extend(Descriptor::HEALTH.to_bytes());
            s.incoming.extend(health);
        } else if bytes[1] == Command::Scan as u8 {
            let stream = std::mem::take(&mut s.scan_stream);
            s.incoming.extend(Descriptor::SCAN.to_bytes());
            s.incoming.extend(stream);
        }
        Ok(())
    }

    fn wait_readable(&mut self, _timeout_ms: u64) -> Result<bool, BbbError> {
        Ok(!lock(&self.state).incoming.is_empty())
    }

    fn discard_input(&mut self) -> Result<(), BbbError> {
        lock(&self.state).incoming.clear();
        Ok(())
    }

    fn set_dtr(&mut self, high: bool) -> Result<(), BbbError> {
        lock(&self.state).dtr.push(high);
        Ok(())
    }

    fn path(&self) -> &Path {
        Path::new(FAKE_PORT_PATH)
    }
}
