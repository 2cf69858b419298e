//! The traits every platform implements.

use mbot_runtime::msg::LidarScan;

/// A hardware failure: which device, and why. The reason is the platform driver's own
/// message, naming the file or bus where there is one; no platform type leaks through, so
/// the runtime and the actors handle every platform's failures alike.
#[derive(Debug, thiserror::Error)]
#[error("{device}: {reason}")]
pub struct DriverError {
    pub device: &'static str,
    pub reason: String,
}

impl DriverError {
    pub fn new(device: &'static str, reason: impl std::fmt::Display) -> Self {
        Self {
            device,
            reason: reason.to_string(),
        }
    }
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

/// One platform: the four devices and the motor stopper.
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

    /// Lets the motors move again after the safety hook was released.
    fn resume(&mut self) {}

    /// A handle that zeroes the motors from any thread (the motor-safety hook).
    fn emergency_stopper(&self) -> Box<dyn Fn() + Send + Sync>;

    /// The simulator's controls, on a platform that is one; real hardware has none.
    fn simulator(&mut self) -> Option<&mut dyn SimControl> {
        None
    }
}

/// What only a simulated robot has: its own time, the truth, and a hand from outside.
pub trait SimControl {
    /// Brings the simulated world to time `now_ns`.
    fn advance_to(&mut self, now_ns: u64) -> Result<(), DriverError>;

    /// The true pose.
    fn ground_truth(&self) -> [f64; 3];

    /// How many times the robot has touched the world so far.
    fn collisions(&self) -> u64;

    /// Puts the robot somewhere else (a kidnapping, for localization tests).
    fn teleport(&mut self, pose: [f64; 3]) -> Result<(), DriverError>;
}
