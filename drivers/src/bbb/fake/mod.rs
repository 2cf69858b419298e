//! Test doubles for the board's devices, public so the crate's integration tests (and
//! anyone trying the drivers without a board) can use them: a temporary file tree for
//! sysfs, a clock that only moves when told, GPIO lines that record their levels, an I2C
//! chip as a register map ([`i2c`]), a serial port that plays an RPLidar ([`lidar`]), and
//! the board's tree and GPIO chips as each kernel generation shows them ([`kernel`]).

pub mod i2c;
pub mod kernel;
pub mod lidar;

pub use i2c::{FakeI2c, FakeI2cBuses, FAKE_I2C_PATH};
pub use kernel::{BoardTree, FakeChips, Kernel};
pub use lidar::{FakeLidarPort, FAKE_PORT_PATH};

use super::config::{BbbMotorsConfig, GpioLineConfig};
use super::error::BbbError;
use super::gpio::{LineOpener, OutputLine};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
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
pub fn pwm_board() -> (TempTree, BbbMotorsConfig) {
    let tree = TempTree::new("pwm");
    let chip = tree.pwm_chip("ehrpwm1/pwm", 4, 2);
    tree.pwm_channel(&chip, "pwm-4:0");
    tree.pwm_channel(&chip, "pwm-4:1");
    let mut config = BbbMotorsConfig::default();
    config.left.pwmchip = Some(tree.path("ehrpwm1/pwm"));
    config.right.pwmchip = Some(tree.path("ehrpwm1/pwm"));
    (tree, config)
}

impl Drop for TempTree {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

/// The tests' clock: the stepped clock the self-test also runs the simulator on.
pub use super::time::SteppedClock as FakeClock;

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
