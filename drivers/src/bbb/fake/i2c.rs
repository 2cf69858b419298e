//! An I2C chip as a register map, answering as an MPU-9250 (or the 9255 and 6500 dies
//! boards also carry).

use super::lock;
use crate::bbb::error::BbbError;
use crate::bbb::i2c::{address_refused, bus_number, I2cDevice, I2cOpener};
use crate::bbb::layout::{i2c_driver, SysRoot};
use crate::bbb::mpu9250::{reg, WHO_AM_I_MPU9250};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, Mutex};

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
        Self::answering(WHO_AM_I_MPU9250)
    }

    /// An MPU-9255 at rest, as many BeagleBone Blues carry: WHO_AM_I 0x73.
    pub fn mpu9255() -> Self {
        Self::answering(0x73)
    }

    /// A chip at rest whose WHO_AM_I reads `who_am_i`.
    pub fn answering(who_am_i: u8) -> Self {
        let mut regs = [0u8; 128];
        regs[usize::from(reg::WHO_AM_I)] = who_am_i;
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

/// The board's I2C buses as i2c-dev serves them under a fake tree: addressing a chip that
/// a kernel driver holds (`/sys/bus/i2c/devices/<bus>-<addr>/driver`) fails with EBUSY
/// unless forced, as `i2cdev_ioctl`'s `I2C_SLAVE` does; otherwise `chip` answers.
#[derive(Debug, Clone)]
pub struct FakeI2cBuses {
    pub root: SysRoot,
    pub chip: FakeI2c,
}

impl I2cOpener for FakeI2cBuses {
    fn open(
        &mut self,
        bus: &Path,
        address: u8,
        force: bool,
    ) -> Result<Box<dyn I2cDevice>, BbbError> {
        let n = bus_number(bus);
        let Some(n) = n else {
            let e = std::io::Error::from_raw_os_error(libc::ENOENT);
            return Err(BbbError::io(
                &self.root.path(bus),
                "cannot open the I2C bus",
                e,
            ));
        };
        if !force && i2c_driver(&self.root, n, address).is_some() {
            let e = std::io::Error::from_raw_os_error(libc::EBUSY);
            return Err(address_refused(&self.root, bus, address, force, e));
        }
        Ok(Box::new(self.chip.clone()))
    }
}
