//! # The BeagleBone Blue
//!
//! The MBot's real hardware, each device behind the crate's traits, and [`BbbRobot`], the
//! [`Hardware`] the driver actors use with `--driver bbb`. Every device and setting comes
//! from the robot config's `[bbb]` section ([`BbbConfig`], this crate's own; defaults from
//! the board's pinout), found on whichever kernel the board runs ([`layout`]).
//!
//! - [`config`]: the `[bbb]` section, read from the robot config with file:line errors.
//! - [`layout`]: the root every path is looked up under, the kernel's sysfs layout (4.19
//!   or 5.10+), and devices found by name (PWM chips, eQEP counters, the IMU's driver).
//! - [`pwm`]: a PWM channel through the sysfs interface (exported, configured, enabled).
//! - [`motors`]: the two motors (a PWM channel and two direction lines each), the
//!   H-bridges' standby line, and the thread-safe [`MotorStopper`].
//! - [`gpio`]: output lines through the GPIO character device (uAPI v1 or v2, whichever
//!   the kernel answers), behind [`OutputLine`].
//! - [`eqep`]: the wheel encoders through sysfs counter files, unwrapped into i64 ticks.
//! - [`i2c`] and [`mpu9250`]: the IMU at register level over `/dev/i2c-N`, behind
//!   [`I2cDevice`].
//! - [`rplidar`]: the RPLidar A1's serial protocol, parsed here, over termios.
//! - [`mod@check`]: what is present and what is missing, for `mbot hw check`.
//! - [`fake`]: test doubles (a temporary sysfs tree, a fake clock, recording lines, a
//!   register-map I2C chip, a scripted LIDAR port, and each kernel's board tree and GPIO).
//!
//! # Opening
//!
//! [`BbbRobot::with_devices`] takes the devices that are not files (the I2C chip, the
//! serial port, the GPIO line opener, the clock) and the root of the sysfs tree, so tests
//! inject fakes and run the real sysfs code over a fake board's tree; [`Hardware::open`]
//! opens the real ones under `/`. The order
//! matters: the motors first (stopped, so nothing moves while the rest starts), then the
//! encoders, then the IMU, whose gyro bias needs the robot still, and the LIDAR last,
//! because its spinning motor shakes the robot. A failure drops what was opened, which
//! stops it.
//!
//! The schedule's driver settings (`[params.driver_read]`) mean nothing to real hardware
//! (they are the simulator's world and noise); keys given there are logged and ignored,
//! so the shipped schedules run on the robot as they are.

pub mod check;
pub mod config;
pub mod eqep;
pub mod error;
pub mod fake;
pub mod gpio;
pub mod i2c;
pub mod layout;
pub mod motors;
pub mod mpu9250;
pub mod pwm;
pub mod rplidar;
mod sysfs;
pub mod time;

pub use check::{check, CheckReport, DeviceCheck};
pub use config::BbbConfig;
pub use eqep::{EncoderCounter, EqepEncoders, Unwrapper};
pub use error::BbbError;
pub use gpio::{CdevLines, LineOpener, OutputLine};
pub use i2c::{I2cDevice, LinuxI2c};
pub use layout::{Layout, SysRoot};
pub use motors::{MotorDriver, MotorStopper};
pub use mpu9250::Mpu9250;
pub use pwm::PwmChannel;
pub use rplidar::{LidarStats, RpLidar, SerialPort, TtyPort};
pub use time::{Clock, MonotonicClock, SteppedClock};

use crate::hardware::{DriverError, Encoders, Hardware, Imu, ImuReading, Lidar, MotorPwm};
use mbot_runtime::config::Validate;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::RobotConfig;
use std::sync::Arc;

/// The devices [`BbbRobot::with_devices`] does not open from paths itself.
pub struct BbbDevices {
    pub imu: Box<dyn I2cDevice>,
    /// None when the config disables the LIDAR.
    pub lidar: Option<Box<dyn SerialPort>>,
    pub clock: Arc<dyn Clock>,
}

impl BbbDevices {
    /// The real I2C bus and serial port the config names under `root`, on CLOCK_MONOTONIC.
    pub fn open(config: &BbbConfig, root: &SysRoot) -> Result<Self, DriverError> {
        let i = &config.imu;
        let imu = LinuxI2c::open(root, &i.bus, i.address, i.force).map_err(bbb("imu"))?;
        let lidar = if config.lidar.enabled {
            let port = TtyPort::open(&root.path(&config.lidar.port), config.lidar.baud)
                .map_err(bbb("lidar"))?;
            Some(Box::new(port) as Box<dyn SerialPort>)
        } else {
            None
        };
        Ok(Self {
            imu: Box::new(imu),
            lidar,
            clock: Arc::new(MonotonicClock),
        })
    }
}

fn bbb(device: &'static str) -> impl Fn(BbbError) -> DriverError {
    move |e| DriverError::new(device, e)
}

/// The MBot on a BeagleBone Blue.
pub struct BbbRobot {
    // Dropped in this order: the motors stop before anything else lets go.
    motors: MotorDriver,
    encoders: EqepEncoders,
    imu: Mpu9250,
    lidar: Option<RpLidar>,
    layout: Layout,
}

impl BbbRobot {
    /// Opens the robot from `config` with the given devices, the sysfs tree under `root`;
    /// GPIO lines come from `lines`.
    pub fn with_devices(
        config: &BbbConfig,
        root: &SysRoot,
        devices: BbbDevices,
        lines: &mut dyn LineOpener,
    ) -> Result<Self, DriverError> {
        config
            .validate()
            .map_err(|e| DriverError::new("config", BbbError::Config(e)))?;
        let clock = devices.clock;
        let layout = Layout::detect(root);
        let motors = MotorDriver::open(&config.motors, root, lines, clock.as_ref())
            .map_err(bbb("motors"))?;
        let encoders =
            EqepEncoders::open(&config.encoders, root, layout).map_err(bbb("encoders"))?;
        let imu = Mpu9250::open(devices.imu, &config.imu, clock.clone()).map_err(bbb("imu"))?;
        let lidar = match devices.lidar {
            Some(port) if config.lidar.enabled => {
                Some(RpLidar::open(port, &config.lidar, clock).map_err(bbb("lidar"))?)
            }
            _ => None,
        };
        Ok(Self {
            motors,
            encoders,
            imu,
            lidar,
            layout,
        })
    }

    /// The kernel's sysfs layout the robot was found in.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn motors(&self) -> &MotorDriver {
        &self.motors
    }

    pub fn imu(&self) -> &Mpu9250 {
        &self.imu
    }

    /// The LIDAR's stream counters (None without a LIDAR).
    pub fn lidar_stats(&self) -> Option<LidarStats> {
        self.lidar.as_ref().map(RpLidar::stats)
    }
}

impl MotorPwm for BbbRobot {
    fn set_duty(&mut self, left: f32, right: f32) -> Result<(), DriverError> {
        self.motors.set_duty(left, right).map_err(bbb("motors"))
    }
}

impl Encoders for BbbRobot {
    fn read_ticks(&mut self) -> Result<(i64, i64), DriverError> {
        self.encoders.read_ticks()
    }
}

impl Imu for BbbRobot {
    fn read_imu(&mut self) -> Result<ImuReading, DriverError> {
        self.imu.read().map_err(bbb("imu"))
    }
}

impl Lidar for BbbRobot {
    fn read_scan(&mut self, out: &mut LidarScan) -> Result<bool, DriverError> {
        match &mut self.lidar {
            Some(lidar) => lidar.read_scan(out).map_err(bbb("lidar")),
            None => Ok(false),
        }
    }
}

impl Hardware for BbbRobot {
    fn open(robot: &RobotConfig, settings: &toml::Table, _seed: u64) -> Result<Self, DriverError> {
        let config = BbbConfig::from_robot(robot).map_err(|e| DriverError::new("config", e))?;
        let Some(config) = &config else {
            return Err(DriverError::new(
                "bbb",
                format!(
                    "robot config '{}' has no [bbb] section: the BeagleBone Blue driver takes its \
                     device paths from there (see configs/robots/mbot-bbb.toml)",
                    robot.name
                ),
            ));
        };
        if !settings.is_empty() {
            let keys: Vec<&str> = settings.keys().map(String::as_str).collect();
            tracing::warn!(
                "the bbb driver takes no settings; ignoring [params.driver_read] keys {keys:?}"
            );
        }
        let root = SysRoot::real();
        let devices = BbbDevices::open(config, &root)?;
        Self::with_devices(config, &root, devices, &mut CdevLines::real(root.clone()))
    }

    fn resume(&mut self) {
        if let Err(e) = self.motors.resume() {
            tracing::error!("motors: cannot leave standby after the safety stop: {e}");
        }
    }

    fn emergency_stopper(&self) -> Box<dyn Fn() + Send + Sync> {
        let stopper = self.motors.stopper();
        Box::new(move || {
            if let Err(e) = stopper.stop() {
                tracing::error!("motors: emergency stop: {e}");
            }
        })
    }
}
