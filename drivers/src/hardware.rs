//! The traits every platform implements.

use mbot_runtime::msg::LidarScan;

/// A hardware failure, saying which device.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("{device}: {reason}")]
    Device {
        device: &'static str,
        reason: String,
    },
    /// A BeagleBone Blue device; the source names its file and what went wrong.
    #[error("{device}: {source}")]
    Bbb {
        device: &'static str,
        #[source]
        source: crate::bbb::BbbError,
    },
}

/// Two motors driven by PWM duty in [-1, 1].
pub trait MotorPwm {
    fn set_duty(&mut self, left: f32, right: f32) -> Result<(), DriverError>;
}

/// Cumulative quadrature counts of both wheels.
pub trait Encoders {
    fn read_ticks(&mut self) -> Result<(i64, i64), DriverError>;
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImuReading {
    pub gyro_radps: [f32; 3],
    pub accel_mps2: [f32; 3],
    pub yaw_rad: f32,
}

pub trait Imu {
    fn read_imu(&mut self) -> Result<ImuReading, DriverError>;
}

pub trait Lidar {
    /// Fills `out` with a completed revolution, if one finished since the last call.
    fn read_scan(&mut self, out: &mut LidarScan) -> Result<bool, DriverError>;
}

/// One platform: all four devices, plus what a simulator adds.
pub trait Hardware: MotorPwm + Encoders + Imu + Lidar + 'static {
    /// Makes the hardware for a robot config, the driver's settings (the schedule's
    /// `[params.driver_read]` table, e.g. the simulator's world) and a seed.
    fn open(
        robot: &mbot_runtime::RobotConfig,
        settings: &toml::Table,
        seed: u64,
    ) -> Result<Self, DriverError>
    where
        Self: Sized;

    /// Brings a simulated world to time `now_ns`; real hardware has nothing to do.
    fn advance_to(&mut self, _now_ns: u64) -> Result<(), DriverError> {
        Ok(())
    }

    /// The true pose, where the platform knows it (a simulator does).
    fn ground_truth(&self) -> Option<[f64; 3]> {
        None
    }

    /// How many times the robot has touched the world so far (a simulator knows; real
    /// hardware without bumpers says 0).
    fn collisions(&self) -> u64 {
        0
    }

    /// Lets the motors move again after the safety hook was released.
    fn resume(&mut self) {}

    /// Puts the robot somewhere else (a kidnapping, for localization tests); only a
    /// simulator can.
    fn teleport(&mut self, _pose: [f64; 3]) -> Result<(), DriverError> {
        Err(DriverError::Device {
            device: "platform",
            reason: "only a simulated robot can be moved by a command".into(),
        })
    }

    /// A handle that zeroes the motors from any thread (the motor-safety hook).
    fn emergency_stopper(&self) -> Box<dyn Fn() + Send + Sync>;
}
