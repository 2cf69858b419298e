//! Register access to an I2C chip: a small trait, and the Linux implementation over
//! `/dev/i2c-N`.
//!
//! The device file is bound to the chip's address once (`ioctl(I2C_SLAVE)`); then a
//! register write is one 2-byte `write` (register, value) and a read is a 1-byte `write`
//! of the first register followed by one `read` of the whole burst: the MPU-9250 keeps
//! its register pointer between the two and auto-increments through the burst, so the 14
//! bytes of a sample come from one instant. Each `write`/`read` call is one I2C message,
//! so short transfers are errors, never retried halfway.
//!
//! On 5.x device trees the IMU is declared (`invensense,mpu9250@68` on i2c2), so the
//! kernel's inv_mpu6050 driver may hold the address, and `I2C_SLAVE` fails with EBUSY. The
//! error then names the driver (`/sys/bus/i2c/devices/2-0068/driver`) and both fixes:
//! unbinding it, or `bbb.imu.force` (`I2C_SLAVE_FORCE`, sharing the chip with it).

use super::error::BbbError;
use super::layout::{i2c_driver, SysRoot};
use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// A chip's registers.
pub trait I2cDevice: Send {
    fn write_reg(&mut self, reg: u8, val: u8) -> Result<(), BbbError>;
    /// Reads `buf.len()` consecutive registers starting at `reg`.
    fn read_regs(&mut self, reg: u8, buf: &mut [u8]) -> Result<(), BbbError>;
}

/// Opens a chip on a bus: the real `/dev/i2c-N`, or a fake.
pub trait I2cOpener {
    fn open(
        &mut self,
        bus: &Path,
        address: u8,
        force: bool,
    ) -> Result<Box<dyn I2cDevice>, BbbError>;
}

/// The real buses under a root.
#[derive(Debug, Clone)]
pub struct LinuxI2cBuses {
    pub root: SysRoot,
}

impl I2cOpener for LinuxI2cBuses {
    fn open(
        &mut self,
        bus: &Path,
        address: u8,
        force: bool,
    ) -> Result<Box<dyn I2cDevice>, BbbError> {
        Ok(Box::new(LinuxI2c::open(&self.root, bus, address, force)?))
    }
}

/// `<linux/i2c-dev.h>`: use this 7-bit address for the following reads and writes.
const I2C_SLAVE: u64 = 0x0703;
/// The same, even while a kernel driver holds the address.
const I2C_SLAVE_FORCE: u64 = 0x0706;

/// The bus number of `/dev/i2c-N`.
pub(crate) fn bus_number(bus: &Path) -> Option<u32> {
    bus.file_name()?
        .to_str()?
        .strip_prefix("i2c-")?
        .parse()
        .ok()
}

/// Why `I2C_SLAVE` said EBUSY, and what to do: the kernel driver bound to the address.
pub fn busy_reason(root: &SysRoot, bus: &Path, address: u8) -> String {
    let device = bus_number(bus).map(|n| (n, format!("{n}-{address:04x}")));
    let Some((n, device)) = device else {
        return "another driver holds the address; set bbb.imu.force = true to share it".into();
    };
    match i2c_driver(root, n, address) {
        Some(driver) => format!(
            "the kernel's {driver} driver holds {device} (/sys/bus/i2c/devices/{device}/driver): \
             unbind it (echo {device} > /sys/bus/i2c/drivers/{driver}/unbind, or blacklist \
             inv_mpu6050), or set bbb.imu.force = true in the robot config to share the chip"
        ),
        None => format!(
            "a kernel driver holds {device}: unbind it (/sys/bus/i2c/devices/{device}/driver), \
             or set bbb.imu.force = true in the robot config to share the chip"
        ),
    }
}

/// The error of an `I2C_SLAVE(_FORCE)` that failed on `bus` (as configured, below `root`):
/// on EBUSY, which driver holds the address and both fixes.
pub fn address_refused(
    root: &SysRoot,
    bus: &Path,
    address: u8,
    force: bool,
    e: std::io::Error,
) -> BbbError {
    let name = if force {
        "I2C_SLAVE_FORCE"
    } else {
        "I2C_SLAVE"
    };
    let mut action = format!("cannot address device {address:#04x} (ioctl {name})");
    if e.raw_os_error() == Some(libc::EBUSY) {
        action = format!("{action}: {}", busy_reason(root, bus, address));
    }
    BbbError::io(&root.path(bus), action, e)
}

/// A chip on a Linux I2C bus.
#[derive(Debug)]
pub struct LinuxI2c {
    file: File,
    path: PathBuf,
    address: u8,
}

impl LinuxI2c {
    /// Opens `bus` (a path under `root`) for the chip at `address`; `force` takes the
    /// address even from a kernel driver.
    pub fn open(root: &SysRoot, bus: &Path, address: u8, force: bool) -> Result<Self, BbbError> {
        let shown = bus;
        let bus = &root.path(shown);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(bus)
            .map_err(|e| BbbError::io(bus, "cannot open the I2C bus", e))?;
        let request = if force { I2C_SLAVE_FORCE } else { I2C_SLAVE };
        // SAFETY: I2C_SLAVE(_FORCE) takes the address as its integer argument.
        let rc =
            unsafe { libc::ioctl(file.as_raw_fd(), request as _, libc::c_ulong::from(address)) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            return Err(address_refused(root, shown, address, force, e));
        }
        Ok(Self {
            file,
            path: bus.to_path_buf(),
            address,
        })
    }

    fn short(&self, what: String, n: usize, want: usize) -> BbbError {
        let message = format!(
            "{what} of device {:#04x}: {n} of {want} bytes",
            self.address
        );
        BbbError::device(&self.path, message)
    }
}

impl I2cDevice for LinuxI2c {
    fn write_reg(&mut self, reg: u8, val: u8) -> Result<(), BbbError> {
        let what = || format!("writing {val:#04x} to register {reg:#04x}");
        match self.file.write(&[reg, val]) {
            Ok(2) => Ok(()),
            Ok(n) => Err(self.short(what(), n, 2)),
            Err(e) => {
                let action = format!("{} of device {:#04x}", what(), self.address);
                Err(BbbError::io(&self.path, action, e))
            }
        }
    }

    fn read_regs(&mut self, reg: u8, buf: &mut [u8]) -> Result<(), BbbError> {
        let what = || format!("reading {} bytes from register {reg:#04x}", buf.len());
        let address = self.address;
        let io = |e, what: String| {
            BbbError::io(&self.path, format!("{what} of device {address:#04x}"), e)
        };
        match self.file.write(&[reg]) {
            Ok(1) => {}
            Ok(n) => return Err(self.short(what(), n, 1)),
            Err(e) => return Err(io(e, what())),
        }
        let want = buf.len();
        let what = what();
        match self.file.read(buf) {
            Ok(n) if n == want => Ok(()),
            Ok(n) => Err(self.short(what, n, want)),
            Err(e) => Err(io(e, what)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::super::fake::{BoardTree, Kernel};

    /// BeagleBoard-DeviceTrees v5.10.x-ti declares `invensense,mpu9250@68` on i2c2; when
    /// inv_mpu6050 binds to it, the error names the driver and both fixes.
    #[test]
    fn a_kernel_driver_holding_the_imu_is_named_with_both_fixes() {
        let board = BoardTree::new(Kernel::K510);
        let why = busy_reason(&board.root(), Path::new("/dev/i2c-2"), 0x68);
        assert!(
            why.starts_with(
                "the kernel's inv-mpu6050-i2c driver holds 2-0068 \
                 (/sys/bus/i2c/devices/2-0068/driver): unbind it (echo 2-0068 > \
                 /sys/bus/i2c/drivers/inv-mpu6050-i2c/unbind"
            ),
            "{why}"
        );
        assert!(why.ends_with("or set bbb.imu.force = true in the robot config to share the chip"));
        // 4.19's tree has no IMU node: nothing is bound, and the reason still says what to do.
        let board = BoardTree::new(Kernel::K419);
        let why = busy_reason(&board.root(), Path::new("/dev/i2c-2"), 0x68);
        assert!(why.starts_with("a kernel driver holds 2-0068"), "{why}");
        assert!(why.contains("bbb.imu.force = true"), "{why}");
    }

    #[test]
    fn a_missing_bus_and_a_file_that_is_no_bus_are_named() {
        let root = SysRoot::real();
        let e =
            LinuxI2c::open(&root, Path::new("/nonexistent/mbot/i2c-2"), 0x68, false).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/mbot/i2c-2: cannot open the I2C bus: "),
            "{e}"
        );
        let e = LinuxI2c::open(&root, Path::new("/dev/null"), 0x68, false).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/dev/null: cannot address device 0x68 (ioctl I2C_SLAVE)"),
            "{e}"
        );
        let e = LinuxI2c::open(&root, Path::new("/dev/null"), 0x68, true).unwrap_err();
        assert!(e.to_string().contains("(ioctl I2C_SLAVE_FORCE)"), "{e}");
    }
}
