//! Register access to an I2C chip: a small trait, and the Linux implementation over
//! `/dev/i2c-N`.
//!
//! The device file is bound to the chip's address once (`ioctl(I2C_SLAVE)`); then a
//! register write is one 2-byte `write` (register, value) and a read is a 1-byte `write`
//! of the first register followed by one `read` of the whole burst: the MPU-9250 keeps
//! its register pointer between the two and auto-increments through the burst, so the 14
//! bytes of a sample come from one instant. Each `write`/`read` call is one I2C message,
//! so short transfers are errors, never retried halfway.

use super::error::BbbError;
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

/// `<linux/i2c-dev.h>`: use this 7-bit address for the following reads and writes.
const I2C_SLAVE: u64 = 0x0703;

/// A chip on a Linux I2C bus.
#[derive(Debug)]
pub struct LinuxI2c {
    file: File,
    path: PathBuf,
    address: u8,
}

impl LinuxI2c {
    pub fn open(bus: &Path, address: u8) -> Result<Self, BbbError> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(bus)
            .map_err(|e| BbbError::io(bus, "cannot open the I2C bus", e))?;
        // SAFETY: I2C_SLAVE takes the address as its integer argument.
        let rc = unsafe {
            libc::ioctl(
                file.as_raw_fd(),
                I2C_SLAVE as _,
                libc::c_ulong::from(address),
            )
        };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            let action = format!("cannot address device {address:#04x} (ioctl I2C_SLAVE)");
            return Err(BbbError::io(bus, action, e));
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

    #[test]
    fn a_missing_bus_and_a_file_that_is_no_bus_are_named() {
        let e = LinuxI2c::open(Path::new("/nonexistent/mbot/i2c-2"), 0x68).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/mbot/i2c-2: cannot open the I2C bus: "),
            "{e}"
        );
        let e = LinuxI2c::open(Path::new("/dev/null"), 0x68).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/dev/null: cannot address device 0x68 (ioctl I2C_SLAVE)"),
            "{e}"
        );
    }
}
