//! The `[bbb]` section of a robot config: where the BeagleBone Blue's devices are and how
//! they are set up. The runtime keeps the section as written ([`RobotConfig::bbb`]); this
//! crate owns its type and reads it with file:line errors ([`BbbConfig::from_robot`]).
//!
//! Every default is a fact of `HARDWARE.md` (the board's pins, buses and addresses); no
//! device path is written anywhere else in the stack. The per-wheel tables (a motor, an
//! encoder) and the GPIO lines have no partial defaults: left and right differ, so a table
//! that is given must give every key (but the optional path overrides), and one that is
//! left out keeps the board's default.
//!
//! Where a device sits in sysfs depends on the kernel (4.19-ti and 5.10-ti nest the same
//! PWM and eQEP devices differently, and number them in probe order), so the defaults name
//! devices, not paths: a motor's `pwm_device` and an encoder's `eqep` are found at open
//! ([`super::layout`]). `pwmchip` and `path` override the search for a board that differs.

use mbot_runtime::config::{ConfigError, Invalid, RobotSection, Validate};
use mbot_runtime::RobotConfig;
use serde::Deserialize;
use std::path::PathBuf;

/// The BeagleBone Blue's devices.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BbbConfig {
    pub motors: BbbMotorsConfig,
    pub encoders: BbbEncodersConfig,
    pub imu: BbbImuConfig,
    pub lidar: BbbLidarConfig,
}

/// One output line of a GPIO character device.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpioLineConfig {
    /// The chip's character device, e.g. `/dev/gpiochip0` for the SoC's gpio0 bank.
    pub chip: PathBuf,
    /// The line's offset on the chip (gpio0.20 is line 20 of gpiochip0).
    pub line: u32,
}

impl GpioLineConfig {
    fn new(chip: &str, line: u32) -> Self {
        Self {
            chip: PathBuf::from(chip),
            line,
        }
    }
}

/// Both DRV8848 H-bridges' shared settings and one motor per wheel.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BbbMotorsConfig {
    /// PWM period in nanoseconds (40000: 25 kHz, above hearing).
    pub pwm_period_ns: u32,
    /// The H-bridges' standby line: high runs the motors, low puts the bridges to sleep.
    pub standby: GpioLineConfig,
    /// How long to wait for a PWM channel's folder to appear after exporting it.
    pub export_timeout_ms: u64,
    pub left: BbbMotorConfig,
    pub right: BbbMotorConfig,
}

impl Default for BbbMotorsConfig {
    fn default() -> Self {
        // Motors 1 and 2 of HARDWARE.md on ehrpwm1 A and B; polarity as librobotcontrol's.
        let ehrpwm1 = || EHRPWM1.to_string();
        Self {
            pwm_period_ns: 40_000,
            standby: GpioLineConfig::new("/dev/gpiochip0", 20),
            export_timeout_ms: 1000,
            left: BbbMotorConfig {
                pwm_device: ehrpwm1(),
                pwmchip: None,
                channel: 0,
                polarity: 1,
                in_a: GpioLineConfig::new("/dev/gpiochip2", 0),
                in_b: GpioLineConfig::new("/dev/gpiochip0", 31),
            },
            right: BbbMotorConfig {
                pwm_device: ehrpwm1(),
                pwmchip: None,
                channel: 1,
                polarity: -1,
                in_a: GpioLineConfig::new("/dev/gpiochip1", 16),
                in_b: GpioLineConfig::new("/dev/gpiochip0", 10),
            },
        }
    }
}

/// ehrpwm1, the PWM of motors 1 and 2 (ehrpwm2 is `48304200.pwm`).
pub const EHRPWM1: &str = "48302200.pwm";

/// One motor: a PWM channel for the speed, two lines for the direction.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BbbMotorConfig {
    /// The PWM device's name, matched against each `/sys/class/pwm/pwmchip*`'s device.
    pub pwm_device: String,
    /// Overrides the search: a `pwmchipN` folder, or a PWM device's `pwm/` folder
    /// holding exactly one.
    #[serde(default)]
    pub pwmchip: Option<PathBuf>,
    pub channel: u32,
    /// +1, or -1 for a motor mounted mirrored: multiplies the commanded duty.
    pub polarity: i32,
    /// Direction inputs: forward A=1 B=0, reverse A=0 B=1, coast both 0.
    pub in_a: GpioLineConfig,
    pub in_b: GpioLineConfig,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BbbEncodersConfig {
    pub left: BbbEncoderConfig,
    pub right: BbbEncoderConfig,
}

/// The eQEP units behind encoder inputs E1, E2 and E3 (E4 is counted by the PRU).
pub const EQEP: [&str; 3] = ["48300180.eqep", "48302180.eqep", "48304180.eqep"];

impl Default for BbbEncodersConfig {
    /// E1 (eQEP0) left and E2 (eQEP1) right, as the course firmware wires them. Its
    /// `ENCODER_DIR_LEFT -1` and `ENCODER_DIR_RIGHT 1` (common/mb_defs.h) are the signs:
    /// going forward, the left encoder counts down.
    fn default() -> Self {
        let eqep = |unit: usize, sign: i32| BbbEncoderConfig {
            eqep: EQEP[unit].to_string(),
            path: None,
            sign,
            modulus: 1 << 32,
        };
        Self {
            left: eqep(0, -1),
            right: eqep(1, 1),
        }
    }
}

/// One quadrature counter read through sysfs.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BbbEncoderConfig {
    /// The eQEP unit's device name (`48300180.eqep` is E1): its `position` file on 4.x
    /// kernels, the counter whose device it is on 5.x and later.
    pub eqep: String,
    /// Overrides the search: the count file, `.../eqep/position` (kernel 4.x) or
    /// `.../count0/count` (5.x+).
    #[serde(default)]
    pub path: Option<PathBuf>,
    /// +1, or -1 for a mirrored wheel.
    pub sign: i32,
    /// The counter wraps to 0 at this many counts (2^32 for a 32-bit counter; the
    /// counter's `ceiling` plus one).
    pub modulus: u64,
}

/// The MPU-9250 on the board's I2C bus.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BbbImuConfig {
    pub bus: PathBuf,
    pub address: u8,
    /// Gyro full scale: 250, 500, 1000 or 2000 degrees per second.
    pub gyro_range_dps: u32,
    /// Accelerometer full scale: 2, 4, 8 or 16 g.
    pub accel_range_g: u32,
    /// Digital low-pass bandwidth of gyro and accelerometer: 184, 92, 41, 20, 10 or 5 Hz.
    pub dlpf_hz: u32,
    /// The chip samples at 1 kHz / (1 + divider).
    pub sample_rate_divider: u8,
    /// Samples averaged for the gyro bias at start, while the robot stands still.
    pub bias_samples: u32,
    /// Largest spread (max - min) of any gyro axis over those samples: more means the
    /// robot moved, and the start is refused.
    pub bias_max_spread_dps: f64,
    /// Takes the address even while a kernel driver holds it (`I2C_SLAVE_FORCE`). 5.x
    /// device trees declare the IMU, so `inv_mpu6050` may bind to it; unbinding that
    /// driver is the cleaner fix.
    pub force: bool,
}

impl Default for BbbImuConfig {
    fn default() -> Self {
        Self {
            bus: PathBuf::from("/dev/i2c-2"),
            address: 0x68,
            // The MBot turns at a few rad/s at most: 500 deg/s keeps resolution.
            gyro_range_dps: 500,
            accel_range_g: 4,
            // Read once per 50 Hz tick: 20 Hz keeps the tick below Nyquist's folding.
            dlpf_hz: 20,
            sample_rate_divider: 4,
            bias_samples: 200,
            bias_max_spread_dps: 2.0,
            force: false,
        }
    }
}

/// The RPLidar A1 on a USB serial adapter.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BbbLidarConfig {
    /// Without it, the driver delivers no scans.
    pub enabled: bool,
    pub port: PathBuf,
    pub baud: u32,
    /// The A1's adapter switches the motor with DTR (clear spins); off for ports without
    /// modem lines (a pseudo-terminal).
    pub motor_dtr: bool,
    /// How long the motor spins up before the scan is asked for (Slamtec's SDK: 500 ms).
    pub spin_up_ms: u64,
    /// Where the LIDAR's zero points, counter-clockwise from the robot's forward axis.
    pub mount_yaw_deg: f64,
    /// How long to wait for the answer to a request at open.
    pub response_timeout_ms: u64,
    /// A running LIDAR that sends nothing for this long is an error.
    pub stall_timeout_ms: u64,
}

impl Default for BbbLidarConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            port: PathBuf::from("/dev/ttyUSB0"),
            baud: 115_200,
            motor_dtr: true,
            spin_up_ms: 500,
            mount_yaw_deg: 0.0,
            response_timeout_ms: 1000,
            stall_timeout_ms: 2000,
        }
    }
}

/// Serial speeds the driver can set with the standard termios constants.
pub const BBB_LIDAR_BAUDS: [u32; 5] = [57_600, 115_200, 230_400, 460_800, 921_600];
/// Bandwidths the MPU-9250's DLPF setting 1..6 gives the gyro.
pub const BBB_DLPF_HZ: [u32; 6] = [184, 92, 41, 20, 10, 5];

impl RobotSection for BbbConfig {
    const NAME: &'static str = "bbb";
}

impl BbbConfig {
    /// The robot config's `[bbb]` section, checked (None when it has none: not a board).
    /// Errors name the file, line and key, as the runtime's own do.
    pub fn from_robot(robot: &RobotConfig) -> Result<Option<Self>, ConfigError> {
        robot.section_if_present()
    }
}

impl Validate for BbbConfig {
    /// Checks every value the drivers rely on. Keys are below `bbb.` (`motors.left.polarity`).
    fn validate(&self) -> Result<(), Invalid> {
        let bad = |table: &str, key: &str, message: String| {
            let table = table.strip_prefix("bbb.").unwrap_or(table);
            Invalid::new(format!("{table}.{key}"), message)
        };
        let m = &self.motors;
        if m.pwm_period_ns < 1000 {
            let message = format!("must be at least 1000 ns (1 MHz), got {}", m.pwm_period_ns);
            return Err(bad("bbb.motors", "pwm_period_ns", message));
        }
        for (table, motor) in [("bbb.motors.left", &m.left), ("bbb.motors.right", &m.right)] {
            if motor.polarity != 1 && motor.polarity != -1 {
                let message = format!("must be 1 or -1, got {}", motor.polarity);
                return Err(bad(table, "polarity", message));
            }
        }
        if m.left.pwm_device == m.right.pwm_device
            && m.left.pwmchip == m.right.pwmchip
            && m.left.channel == m.right.channel
        {
            let message = format!(
                "both motors use channel {} of {}",
                m.left.channel, m.left.pwm_device
            );
            return Err(bad("bbb.motors.right", "channel", message));
        }
        let e = &self.encoders;
        for (table, enc) in [
            ("bbb.encoders.left", &e.left),
            ("bbb.encoders.right", &e.right),
        ] {
            if enc.sign != 1 && enc.sign != -1 {
                return Err(bad(
                    table,
                    "sign",
                    format!("must be 1 or -1, got {}", enc.sign),
                ));
            }
            if !(2..=1 << 62).contains(&enc.modulus) {
                let message = format!("must be between 2 and 2^62, got {}", enc.modulus);
                return Err(bad(table, "modulus", message));
            }
        }
        let i = &self.imu;
        if i.address > 0x7f {
            let message = format!("a 7-bit I2C address is at most 0x7f, got {:#x}", i.address);
            return Err(bad("bbb.imu", "address", message));
        }
        if ![250, 500, 1000, 2000].contains(&i.gyro_range_dps) {
            let message = format!("must be 250, 500, 1000 or 2000, got {}", i.gyro_range_dps);
            return Err(bad("bbb.imu", "gyro_range_dps", message));
        }
        if ![2, 4, 8, 16].contains(&i.accel_range_g) {
            let message = format!("must be 2, 4, 8 or 16, got {}", i.accel_range_g);
            return Err(bad("bbb.imu", "accel_range_g", message));
        }
        if !BBB_DLPF_HZ.contains(&i.dlpf_hz) {
            let message = format!("must be one of {BBB_DLPF_HZ:?}, got {}", i.dlpf_hz);
            return Err(bad("bbb.imu", "dlpf_hz", message));
        }
        if i.bias_samples < 10 {
            let message = format!("at least 10 samples, got {}", i.bias_samples);
            return Err(bad("bbb.imu", "bias_samples", message));
        }
        if !(i.bias_max_spread_dps.is_finite() && i.bias_max_spread_dps > 0.0) {
            let message = format!("must be a positive number, got {}", i.bias_max_spread_dps);
            return Err(bad("bbb.imu", "bias_max_spread_dps", message));
        }
        let l = &self.lidar;
        if !BBB_LIDAR_BAUDS.contains(&l.baud) {
            let message = format!("must be one of {BBB_LIDAR_BAUDS:?}, got {}", l.baud);
            return Err(bad("bbb.lidar", "baud", message));
        }
        if !l.mount_yaw_deg.is_finite() {
            let message = format!("must be a number of degrees, got {}", l.mount_yaw_deg);
            return Err(bad("bbb.lidar", "mount_yaw_deg", message));
        }
        for (key, v) in [
            ("response_timeout_ms", l.response_timeout_ms),
            ("stall_timeout_ms", l.stall_timeout_ms),
        ] {
            if v == 0 {
                return Err(bad("bbb.lidar", key, "must be at least 1 ms".into()));
            }
        }
        if l.spin_up_ms > 10_000 {
            let message = format!("must be at most 10000 ms, got {}", l.spin_up_ms);
            return Err(bad("bbb.lidar", "spin_up_ms", message));
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "config_tests.rs"]
mod tests;
