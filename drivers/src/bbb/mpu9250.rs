//! The MPU-9250 IMU at register level: set up at open, gyro bias measured while the robot
//! stands still, then one 14-byte burst per reading.
//!
//! # Design
//!
//! - **Open.** `WHO_AM_I` must name a chip with the MPU-9250's gyro and accelerometer
//!   registers: 0x71 (MPU-9250), 0x73 (MPU-9255, on many BeagleBone Blues) or 0x70 (an
//!   MPU-6500 die). librobotcontrol's mpu.c also takes 0x68 and 0x69 (MPU-6050/9150:
//!   another register map, no `ACCEL_CONFIG2`), which we refuse, saying what was read:
//!   a wrong chip or address would give plausible but wrong numbers. Then a reset
//!   (`PWR_MGMT_1` = 0x80) and 100 ms for it, the PLL clock (0x01: steadier than the
//!   internal oscillator), all axes on, the sample-rate divider, the digital low-pass
//!   filter for gyro (`CONFIG`) and accelerometer (`ACCEL_CONFIG2`) alike, and the full
//!   scales. The filter then settles for 100 ms.
//! - **Bias.** `bias_samples` readings one sample period apart; their mean is the gyro
//!   bias. If any axis spread (max - min) more than `bias_max_spread_dps`, the robot moved
//!   and the start is refused: a bias taken in motion would turn into heading drift.
//! - **A reading.** `ACCEL_XOUT_H`..`GYRO_ZOUT_L` in one burst, big-endian i16s (accel,
//!   temperature, gyro), scaled by full scale / 32768 to m/s^2 and rad/s, the bias taken
//!   off. The yaw integrates the corrected z rate by the trapezoid rule over the time
//!   between readings (the driver polls once per tick; the chip's own samples are
//!   `1 + divider` ms apart and the low-pass filter keeps what lies between them), wrapped
//!   to (-pi, pi] like the simulator's. No allocation per reading.
//!
//! Axes are the chip's; on the BeagleBone Blue lying flat, z is up, as the stack expects.

use super::config::{BbbImuConfig, BBB_DLPF_HZ};
use super::error::BbbError;
use super::i2c::I2cDevice;
use super::time::Clock;
use crate::hardware::ImuReading;
use std::path::PathBuf;
use std::sync::Arc;

/// Register addresses.
pub mod reg {
    pub const SMPLRT_DIV: u8 = 0x19;
    pub const CONFIG: u8 = 0x1A;
    pub const GYRO_CONFIG: u8 = 0x1B;
    pub const ACCEL_CONFIG: u8 = 0x1C;
    pub const ACCEL_CONFIG2: u8 = 0x1D;
    pub const ACCEL_XOUT_H: u8 = 0x3B;
    pub const PWR_MGMT_1: u8 = 0x6B;
    pub const PWR_MGMT_2: u8 = 0x6C;
    pub const WHO_AM_I: u8 = 0x75;
}

/// What `WHO_AM_I` reads on an MPU-9250.
pub const WHO_AM_I_MPU9250: u8 = 0x71;

/// The chips whose gyro and accelerometer registers are the MPU-9250's, by `WHO_AM_I`
/// (librobotcontrol's mpu.c, its issue #75).
pub const KNOWN_CHIPS: [(u8, &str); 3] =
    [(0x71, "MPU-9250"), (0x73, "MPU-9255"), (0x70, "MPU-6500")];

/// The chip a `WHO_AM_I` value names, if the driver can use it.
pub fn chip_name(who_am_i: u8) -> Option<&'static str> {
    KNOWN_CHIPS
        .iter()
        .find(|(id, _)| *id == who_am_i)
        .map(|(_, name)| *name)
}

/// Why a `WHO_AM_I` value is refused.
pub fn unknown_chip(who_am_i: u8) -> String {
    let known: Vec<String> = KNOWN_CHIPS
        .iter()
        .map(|(id, name)| format!("{id:#04x} {name}"))
        .collect();
    format!(
        "WHO_AM_I (register 0x75) reads {who_am_i:#04x}, which is none of {}",
        known.join(", ")
    )
}
const H_RESET: u8 = 0x80;
const CLKSEL_PLL: u8 = 0x01;
const RESET_WAIT_NS: u64 = 100_000_000;
const SETTLE_NS: u64 = 100_000_000;
pub const STANDARD_GRAVITY: f32 = 9.806_65;

/// One burst as the chip gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RawSample {
    pub accel: [i16; 3],
    pub temp: i16,
    pub gyro: [i16; 3],
}

impl RawSample {
    pub fn parse(b: &[u8; 14]) -> Self {
        let be = |i: usize| i16::from_be_bytes([b[i], b[i + 1]]);
        Self {
            accel: [be(0), be(2), be(4)],
            temp: be(6),
            gyro: [be(8), be(10), be(12)],
        }
    }

    /// The bytes the chip would send for this sample.
    pub fn to_bytes(&self) -> [u8; 14] {
        let mut b = [0u8; 14];
        let words = [
            self.accel[0],
            self.accel[1],
            self.accel[2],
            self.temp,
            self.gyro[0],
            self.gyro[1],
            self.gyro[2],
        ];
        for (i, w) in words.iter().enumerate() {
            b[2 * i..2 * i + 2].copy_from_slice(&w.to_be_bytes());
        }
        b
    }
}

/// The register values a config sets, checked: (GYRO_CONFIG, ACCEL_CONFIG, DLPF setting).
fn config_bits(config: &BbbImuConfig) -> Result<(u8, u8, u8), String> {
    let gyro = match config.gyro_range_dps {
        250 => 0,
        500 => 1,
        1000 => 2,
        2000 => 3,
        other => {
            return Err(format!(
                "no gyro full scale of {other} deg/s (250, 500, 1000, 2000)"
            ))
        }
    };
    let accel = match config.accel_range_g {
        2 => 0,
        4 => 1,
        8 => 2,
        16 => 3,
        other => {
            return Err(format!(
                "no accelerometer full scale of {other} g (2, 4, 8, 16)"
            ))
        }
    };
    let dlpf = BBB_DLPF_HZ
        .iter()
        .position(|&hz| hz == config.dlpf_hz)
        .ok_or_else(|| {
            format!(
                "no low-pass bandwidth of {} Hz ({BBB_DLPF_HZ:?})",
                config.dlpf_hz
            )
        })?;
    Ok((gyro << 3, accel << 3, dlpf as u8 + 1))
}

/// The IMU, set up and with its gyro bias measured.
pub struct Mpu9250 {
    dev: Box<dyn I2cDevice>,
    clock: Arc<dyn Clock>,
    /// The bus and address, for errors that are not the bus's own.
    place: (PathBuf, u8),
    /// The chip WHO_AM_I named ("MPU-9255").
    chip: &'static str,
    gyro_radps_per_lsb: f32,
    accel_mps2_per_lsb: f32,
    bias_radps: [f32; 3],
    yaw_rad: f64,
    last_ns: u64,
    last_rate_z_radps: f32,
}

impl Mpu9250 {
    /// Checks the chip, sets it up from `config` and measures the gyro bias (the robot
    /// must stand still meanwhile: about `bias_samples * (1 + divider)` ms).
    pub fn open(
        mut dev: Box<dyn I2cDevice>,
        config: &BbbImuConfig,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, BbbError> {
        let place = (config.bus.clone(), config.address);
        let refuse = |message: String| {
            BbbError::device(
                &config.bus,
                format!("device {:#04x}: {message}", config.address),
            )
        };
        let (gyro_bits, accel_bits, dlpf) = config_bits(config).map_err(refuse)?;
        let mut who = [0u8];
        dev.read_regs(reg::WHO_AM_I, &mut who)?;
        let chip = chip_name(who[0]).ok_or_else(|| refuse(unknown_chip(who[0])))?;
        dev.write_reg(reg::PWR_MGMT_1, H_RESET)?;
        clock.sleep_ns(RESET_WAIT_NS);
        dev.write_reg(reg::PWR_MGMT_1, CLKSEL_PLL)?;
        dev.write_reg(reg::PWR_MGMT_2, 0)?;
        dev.write_reg(reg::SMPLRT_DIV, config.sample_rate_divider)?;
        dev.write_reg(reg::CONFIG, dlpf)?;
        dev.write_reg(reg::GYRO_CONFIG, gyro_bits)?;
        dev.write_reg(reg::ACCEL_CONFIG, accel_bits)?;
        dev.write_reg(reg::ACCEL_CONFIG2, dlpf)?;
        clock.sleep_ns(SETTLE_NS);
        let gyro_radps_per_lsb = (f64::from(config.gyro_range_dps) / 32768.0).to_radians() as f32;
        let mut imu = Self {
            dev,
            clock,
            place,
            chip,
            gyro_radps_per_lsb,
            accel_mps2_per_lsb: config.accel_range_g as f32 * STANDARD_GRAVITY / 32768.0,
            bias_radps: [0.0; 3],
            yaw_rad: 0.0,
            last_ns: 0,
            last_rate_z_radps: 0.0,
        };
        imu.measure_bias(config)?;
        Ok(imu)
    }

    fn measure_bias(&mut self, config: &BbbImuConfig) -> Result<(), BbbError> {
        let period_ns = (1 + u64::from(config.sample_rate_divider)) * 1_000_000;
        let mut sum = [0i64; 3];
        let mut min = [i16::MAX; 3];
        let mut max = [i16::MIN; 3];
        for i in 0..config.bias_samples {
            if i > 0 {
                self.clock.sleep_ns(period_ns);
            }
            let s = self.read_raw()?;
            for k in 0..3 {
                sum[k] += i64::from(s.gyro[k]);
                min[k] = min[k].min(s.gyro[k]);
                max[k] = max[k].max(s.gyro[k]);
            }
        }
        let lsb_dps = f64::from(config.gyro_range_dps) / 32768.0;
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            let spread_dps = f64::from(i32::from(max[k]) - i32::from(min[k])) * lsb_dps;
            if spread_dps > config.bias_max_spread_dps {
                let (bus, address) = &self.place;
                let message = format!(
                    "device {address:#04x}: the gyro's {axis} axis spread {spread_dps:.2} deg/s over \
                     {} samples (at most {} allowed): the robot moved while the gyro bias was \
                     measured; keep it still and start again",
                    config.bias_samples, config.bias_max_spread_dps
                );
                return Err(BbbError::device(bus, message));
            }
            let mean = sum[k] as f64 / f64::from(config.bias_samples);
            self.bias_radps[k] = (mean * f64::from(self.gyro_radps_per_lsb)) as f32;
        }
        self.last_ns = self.clock.now_ns();
        self.last_rate_z_radps = 0.0;
        Ok(())
    }

    /// One burst, unscaled.
    pub fn read_raw(&mut self) -> Result<RawSample, BbbError> {
        let mut b = [0u8; 14];
        self.dev.read_regs(reg::ACCEL_XOUT_H, &mut b)?;
        Ok(RawSample::parse(&b))
    }

    /// The chip found at open, e.g. "MPU-9255".
    pub fn chip(&self) -> &'static str {
        self.chip
    }

    /// The gyro bias measured at open.
    pub fn bias_radps(&self) -> [f32; 3] {
        self.bias_radps
    }

    /// A reading in SI units, bias-corrected, with the yaw integrated up to now.
    pub fn read(&mut self) -> Result<ImuReading, BbbError> {
        let s = self.read_raw()?;
        let now_ns = self.clock.now_ns();
        let mut gyro_radps = [0.0f32; 3];
        let mut accel_mps2 = [0.0f32; 3];
        for k in 0..3 {
            gyro_radps[k] = f32::from(s.gyro[k]) * self.gyro_radps_per_lsb - self.bias_radps[k];
            accel_mps2[k] = f32::from(s.accel[k]) * self.accel_mps2_per_lsb;
        }
        let dt_s = now_ns.saturating_sub(self.last_ns) as f64 * 1e-9;
        let mean_rate = 0.5 * f64::from(self.last_rate_z_radps + gyro_radps[2]);
        self.yaw_rad = mbot_runtime::geometry::wrap_angle(self.yaw_rad + mean_rate * dt_s);
        self.last_ns = now_ns;
        self.last_rate_z_radps = gyro_radps[2];
        Ok(ImuReading {
            gyro_radps,
            accel_mps2,
            yaw_rad: self.yaw_rad as f32,
        })
    }
}

#[cfg(test)]
#[path = "mpu9250_tests.rs"]
mod tests;
