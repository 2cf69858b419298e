//! Test doubles for the board's devices, public so the crate's integration tests (and
//! anyone trying the drivers without a board) can use them: a temporary file tree for
//! sysfs, a clock that only moves when told, GPIO lines that record their levels, an I2C
//! chip as a register map, and a serial port that plays an RPLidar.

use super::error::BbbError;
use super::gpio::{LineOpener, OutputLine};
use super::i2c::I2cDevice;
use super::mpu9250::{reg, WHO_AM_I_MPU9250};
use super::rplidar::protocol::{Command, Descriptor, SYNC};
use super::rplidar::SerialPort;
use super::time::Clock;
use mbot_runtime::config::GpioLineConfig;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A folder under the system's temporary directory, removed on drop.
#[derive(Debug)]
pub struct TempTree {
    root: PathBuf,
}

impl TempTree {
    /// A new empty folder, unique to this process and call.
    pub fn new(tag: &str) -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let root = std::env::temp_dir().join(format!("mbot-bbb-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).expect("cannot make a temporary folder");
        Self { root }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn path(&self, rel: &str) -> PathBuf {
        self.root.join(rel)
    }

    /// Writes a file, making its folders.
    pub fn write(&self, rel: &str, text: &str) {
        let path = self.path(rel);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).expect("cannot make a folder");
        }
        std::fs::write(&path, text).expect("cannot write a file");
    }

    pub fn mkdir(&self, rel: &str) {
        std::fs::create_dir_all(self.path(rel)).expect("cannot make a folder");
    }

    /// A file's text, trimmed.
    pub fn read(&self, rel: &str) -> String {
        let path = self.path(rel);
        std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .trim()
            .to_string()
    }

    /// A PWM chip `pwmchip{n}` under `rel` with `npwm` channels, none exported; returns
    /// the chip's relative path.
    pub fn pwm_chip(&self, rel: &str, n: u32, npwm: u32) -> String {
        let chip = format!("{rel}/pwmchip{n}");
        self.write(&format!("{chip}/npwm"), &format!("{npwm}\n"));
        self.write(&format!("{chip}/export"), "");
        self.write(&format!("{chip}/unexport"), "");
        chip
    }

    /// An exported channel folder as the kernel makes it: `name` is `pwm0` or `pwm-4:0`.
    pub fn pwm_channel(&self, chip: &str, name: &str) {
        for (file, value) in [
            ("period", "0"),
            ("duty_cycle", "0"),
            ("enable", "0"),
            ("polarity", "normal"),
        ] {
            self.write(&format!("{chip}/{name}/{file}"), &format!("{value}\n"));
        }
    }
}

/// The pwmchip folder of [`pwm_board`], relative to its tree.
pub const PWM_BOARD_CHIP: &str = "ehrpwm1/pwm/pwmchip4";

/// A file of a channel of [`pwm_board`], relative to its tree.
pub fn pwm_board_file(channel: &str, file: &str) -> String {
    format!("{PWM_BOARD_CHIP}/{channel}/{file}")
}

/// ehrpwm1 with both channels exported in the BeagleBoard layout (`pwm-4:0`, `pwm-4:1`),
/// and a motors config whose chips point at it.
pub fn pwm_board() -> (TempTree, mbot_runtime::config::BbbMotorsConfig) {
    let tree = TempTree::new("pwm");
    let chip = tree.pwm_chip("ehrpwm1/pwm", 4, 2);
    tree.pwm_channel(&chip, "pwm-4:0");
    tree.pwm_channel(&chip, "pwm-4:1");
    let mut config = mbot_runtime::config::BbbMotorsConfig::default();
    config.left.pwmchip = tree.path("ehrpwm1/pwm");
    config.right.pwmchip = tree.path("ehrpwm1/pwm");
    (tree, config)
}

impl Drop for TempTree {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

/// A clock that moves only when slept on or advanced.
#[derive(Debug, Clone, Default)]
pub struct FakeClock {
    now_ns: Arc<AtomicU64>,
}

impl FakeClock {
    pub fn new(start_ns: u64) -> Self {
        Self {
            now_ns: Arc::new(AtomicU64::new(start_ns)),
        }
    }

    pub fn advance(&self, ns: u64) {
        self.now_ns.fetch_add(ns, Ordering::SeqCst);
    }
}

impl Clock for FakeClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::SeqCst)
    }

    fn sleep_ns(&self, ns: u64) {
        self.advance(ns);
    }
}

/// An output line that records every level it was set to (its initial one first).
#[derive(Debug, Clone, Default)]
pub struct FakeLine {
    levels: Arc<Mutex<Vec<bool>>>,
}

impl FakeLine {
    /// The level now (None before the first).
    pub fn level(&self) -> Option<bool> {
        lock(&self.levels).last().copied()
    }

    /// Every level set so far, in order.
    pub fn history(&self) -> Vec<bool> {
        lock(&self.levels).clone()
    }
}

impl OutputLine for FakeLine {
    fn set(&mut self, high: bool) -> Result<(), BbbError> {
        lock(&self.levels).push(high);
        Ok(())
    }

    fn duplicate(&self) -> Result<Box<dyn OutputLine>, BbbError> {
        Ok(Box::new(self.clone()))
    }
}

/// Opens [`FakeLine`]s and remembers them by role ("motor standby", "left motor in_a").
#[derive(Debug, Default)]
pub struct FakeLines {
    opened: Vec<(String, GpioLineConfig, FakeLine)>,
    /// Requests of this chip fail as a missing chip would.
    pub missing_chip: Option<PathBuf>,
}

impl FakeLines {
    /// Lines whose requests on `chip` fail as if it did not exist.
    pub fn with_missing_chip(chip: &Path) -> Self {
        Self {
            missing_chip: Some(chip.to_path_buf()),
            ..Self::default()
        }
    }

    /// The line opened for `role`.
    pub fn line(&self, role: &str) -> FakeLine {
        self.opened
            .iter()
            .find(|(r, _, _)| r == role)
            .map(|(_, _, l)| l.clone())
            .unwrap_or_else(|| panic!("no line was opened for '{role}'"))
    }

    /// Roles and lines in the order they were opened.
    pub fn opened(&self) -> Vec<(String, GpioLineConfig)> {
        self.opened
            .iter()
            .map(|(r, c, _)| (r.clone(), c.clone()))
            .collect()
    }
}

impl LineOpener for FakeLines {
    fn open(
        &mut self,
        line: &GpioLineConfig,
        role: &str,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, BbbError> {
        if self.missing_chip.as_deref() == Some(line.chip.as_path()) {
            let e = std::io::Error::from_raw_os_error(libc::ENOENT);
            let action = format!("cannot open the GPIO chip (for line {}, {role})", line.line);
            return Err(BbbError::io(&line.chip, action, e));
        }
        let mut fake = FakeLine::default();
        fake.set(initial_high)?;
        self.opened
            .push((role.to_string(), line.clone(), fake.clone()));
        Ok(Box::new(fake))
    }
}

#[derive(Debug)]
struct I2cState {
    regs: [u8; 128],
    writes: Vec<(u8, u8)>,
    samples: VecDeque<[u8; 14]>,
    burst_reads: usize,
    failing: bool,
}

/// An I2C chip as a register map: writes are recorded and stored, reads answered from the
/// map; bursts at `ACCEL_XOUT_H` take queued samples first.
#[derive(Debug, Clone)]
pub struct FakeI2c {
    state: Arc<Mutex<I2cState>>,
}

/// Where the fake's errors say they happened.
pub const FAKE_I2C_PATH: &str = "/fake/i2c";

impl FakeI2c {
    /// An MPU-9250 at rest: WHO_AM_I 0x71, all data zero.
    pub fn mpu9250() -> Self {
        let mut regs = [0u8; 128];
        regs[usize::from(reg::WHO_AM_I)] = WHO_AM_I_MPU9250;
        Self {
            state: Arc::new(Mutex::new(I2cState {
                regs,
                writes: Vec::new(),
                samples: VecDeque::new(),
                burst_reads: 0,
                failing: false,
            })),
        }
    }

    pub fn set_reg(&self, reg: u8, val: u8) {
        lock(&self.state).regs[usize::from(reg & 0x7f)] = val;
    }

    /// Queues the 14 bytes the next burst at `ACCEL_XOUT_H` reads (the last one stays).
    pub fn push_sample(&self, bytes: [u8; 14]) {
        lock(&self.state).samples.push_back(bytes);
    }

    /// Every register write, in order.
    pub fn writes(&self) -> Vec<(u8, u8)> {
        lock(&self.state).writes.clone()
    }

    /// Bursts read at `ACCEL_XOUT_H`.
    pub fn burst_reads(&self) -> usize {
        lock(&self.state).burst_reads
    }

    /// Every access fails from now on, as a chip gone from the bus does.
    pub fn fail_from_now(&self) {
        lock(&self.state).failing = true;
    }

    fn failure(what: String) -> BbbError {
        // EREMOTEIO: what the bus driver says when nothing acknowledges.
        let e = std::io::Error::from_raw_os_error(libc::EREMOTEIO);
        BbbError::io(
            Path::new(FAKE_I2C_PATH),
            format!("{what} of device 0x68"),
            e,
        )
    }
}

impl I2cDevice for FakeI2c {
    fn write_reg(&mut self, reg: u8, val: u8) -> Result<(), BbbError> {
        let mut s = lock(&self.state);
        if s.failing {
            return Err(Self::failure(format!(
                "writing {val:#04x} to register {reg:#04x}"
            )));
        }
        s.writes.push((reg, val));
        s.regs[usize::from(reg & 0x7f)] = val;
        Ok(())
    }

    fn read_regs(&mut self, reg: u8, buf: &mut [u8]) -> Result<(), BbbError> {
        let mut s = lock(&self.state);
        let start = usize::from(reg);
        if s.failing || start + buf.len() > s.regs.len() {
            return Err(Self::failure(format!(
                "reading {} bytes from register {reg:#04x}",
                buf.len()
            )));
        }
        if reg == reg::ACCEL_XOUT_H && buf.len() == 14 {
            s.burst_reads += 1;
            if let Some(sample) = s.samples.pop_front() {
                s.regs[start..start + 14].copy_from_slice(&sample);
            }
        }
        buf.copy_from_slice(&s.regs[start..start + buf.len()]);
        Ok(())
    }
}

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
