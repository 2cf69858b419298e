//! The built-in simulator: a differential-drive robot on a flat floor.
//!
//! Physics is stepped at 1 kHz up to the time the driver asks for, so a lockstep run and a
//! real-time run see the same motion. Each motor follows the inverse of the robot's
//! calibration (a deadband, then speed linear in duty) with a first-order lag, scaled by a
//! per-wheel mismatch; encoders count whole ticks; the gyro has a bias and seeded noise.

use crate::hardware::{DriverError, Encoders, Hardware, Imu, ImuReading, Lidar, MotorPwm};
use mbot_runtime::config::WheelCalibration;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::RobotConfig;
use rand::{rngs::StdRng, SeedableRng};
use rand_distr::{Distribution, Normal};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

const STEP_NS: u64 = 1_000_000;

/// Simulated robot parameters (what the real robot would be, not what the config believes).
#[derive(Debug, Clone)]
pub struct SimParams {
    pub wheelbase_m: f64,
    pub meters_per_tick: f64,
    pub left: WheelCalibration,
    pub right: WheelCalibration,
    /// Speed factor of each wheel against its calibration (left/right mismatch).
    pub left_gain: f64,
    pub right_gain: f64,
    pub motor_tau_s: f64,
    pub gyro_bias_radps: f64,
    pub gyro_noise_radps: f64,
}

impl SimParams {
    pub fn from_robot(robot: &RobotConfig) -> Self {
        Self {
            wheelbase_m: robot.geometry.wheelbase_m,
            meters_per_tick: robot.geometry.meters_per_tick(),
            left: robot.motors.left,
            right: robot.motors.right,
            left_gain: 1.0,
            right_gain: 0.97,
            motor_tau_s: 0.05,
            gyro_bias_radps: 0.002,
            gyro_noise_radps: 0.005,
        }
    }
}

/// A simulated MBot.
pub struct SimRobot {
    params: SimParams,
    now_ns: Option<u64>,
    pose: [f64; 3],
    wheel_mps: [f64; 2],
    travel_m: [f64; 2],
    duty: [f64; 2],
    yaw_rad: f64,
    gyro_radps: f64,
    halted: Arc<AtomicBool>,
    rng: StdRng,
    noise: Normal<f64>,
}

/// Wheel speed a duty cycle settles at: the calibration inverted, zero inside the deadband.
fn steady_speed(cal: &WheelCalibration, duty: f64) -> f64 {
    if duty > cal.intercept_fwd {
        (duty - cal.intercept_fwd) / cal.slope_fwd
    } else if duty < cal.intercept_rev {
        (duty - cal.intercept_rev) / cal.slope_rev
    } else {
        0.0
    }
}

impl SimRobot {
    pub fn new(params: SimParams, seed: u64) -> Self {
        let noise = Normal::new(0.0, params.gyro_noise_radps.max(0.0)).expect("finite std dev");
        Self {
            params,
            now_ns: None,
            pose: [0.0; 3],
            wheel_mps: [0.0; 2],
            travel_m: [0.0; 2],
            duty: [0.0; 2],
            yaw_rad: 0.0,
            gyro_radps: 0.0,
            halted: Arc::new(AtomicBool::new(false)),
            rng: StdRng::seed_from_u64(seed),
            noise,
        }
    }

    pub fn pose(&self) -> [f64; 3] {
        self.pose
    }

    fn step(&mut self, dt_s: f64) {
        let p = &self.params;
        let duty = if self.halted.load(Ordering::Relaxed) {
            [0.0; 2]
        } else {
            self.duty
        };
        let target = [
            steady_speed(&p.left, duty[0]) * p.left_gain,
            steady_speed(&p.right, duty[1]) * p.right_gain,
        ];
        let alpha = dt_s / (p.motor_tau_s + dt_s);
        for ((speed, travel), target) in self
            .wheel_mps
            .iter_mut()
            .zip(&mut self.travel_m)
            .zip(target)
        {
            *speed += alpha * (target - *speed);
            *travel += *speed * dt_s;
        }
        let v = 0.5 * (self.wheel_mps[0] + self.wheel_mps[1]);
        let w = (self.wheel_mps[1] - self.wheel_mps[0]) / p.wheelbase_m;
        let mid = self.pose[2] + 0.5 * w * dt_s;
        self.pose[0] += v * dt_s * mid.cos();
        self.pose[1] += v * dt_s * mid.sin();
        self.pose[2] = wrap_angle(self.pose[2] + w * dt_s);
        self.gyro_radps = w;
        // The firmware's yaw integrates the biased gyro, so it drifts as a real one does.
        self.yaw_rad = wrap_angle(self.yaw_rad + (w + p.gyro_bias_radps) * dt_s);
    }
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let t = (a + core::f64::consts::PI).rem_euclid(2.0 * core::f64::consts::PI);
    t - core::f64::consts::PI
}

impl MotorPwm for SimRobot {
    fn set_duty(&mut self, left: f32, right: f32) -> Result<(), DriverError> {
        self.duty = [f64::from(left), f64::from(right)];
        Ok(())
    }
}

impl Encoders for SimRobot {
    fn read_ticks(&mut self) -> Result<(i64, i64), DriverError> {
        let t = self.params.meters_per_tick;
        Ok((
            (self.travel_m[0] / t).floor() as i64,
            (self.travel_m[1] / t).floor() as i64,
        ))
    }
}

impl Imu for SimRobot {
    fn read_imu(&mut self) -> Result<ImuReading, DriverError> {
        let measured =
            self.gyro_radps + self.params.gyro_bias_radps + self.noise.sample(&mut self.rng);
        Ok(ImuReading {
            gyro_radps: [0.0, 0.0, measured as f32],
            accel_mps2: [0.0, 0.0, 9.81],
            yaw_rad: self.yaw_rad as f32,
        })
    }
}

impl Lidar for SimRobot {
    fn read_scan(&mut self, _out: &mut LidarScan) -> Result<bool, DriverError> {
        // The LIDAR model arrives with the world model; this robot has none mounted yet.
        Ok(false)
    }
}

impl Hardware for SimRobot {
    fn open(robot: &RobotConfig, settings: &toml::Table, seed: u64) -> Result<Self, DriverError> {
        if let Some(key) = settings.keys().next() {
            return Err(DriverError::Device {
                device: "simulator",
                reason: format!("unknown setting '{key}'"),
            });
        }
        Ok(Self::new(SimParams::from_robot(robot), seed))
    }

    fn advance_to(&mut self, now_ns: u64) -> Result<(), DriverError> {
        let mut t = *self.now_ns.get_or_insert(now_ns);
        while t + STEP_NS <= now_ns {
            self.step(STEP_NS as f64 * 1e-9);
            t += STEP_NS;
        }
        self.now_ns = Some(t);
        Ok(())
    }

    fn ground_truth(&self) -> Option<[f64; 3]> {
        Some(self.pose)
    }

    fn resume(&mut self) {
        self.halted.store(false, Ordering::SeqCst);
    }

    fn emergency_stopper(&self) -> Box<dyn Fn() + Send + Sync> {
        let halted = self.halted.clone();
        Box::new(move || halted.store(true, Ordering::SeqCst))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> SimRobot {
        SimRobot::open(&RobotConfig::with_name("sim-test"), &toml::Table::new(), 1).unwrap()
    }

    #[test]
    fn duty_inside_the_deadband_does_not_move_the_robot() {
        let mut r = robot();
        r.set_duty(0.05, 0.05).unwrap();
        r.advance_to(0).unwrap();
        r.advance_to(2_000_000_000).unwrap();
        assert_eq!(r.read_ticks().unwrap(), (0, 0));
    }

    #[test]
    fn equal_duty_drives_forward_and_the_weaker_right_wheel_curves_right() {
        let mut r = robot();
        // 0.5 m/s by the left wheel's calibration: duty = 1.02867 * 0.5 + 0.09117.
        r.set_duty(0.6055, 0.6055).unwrap();
        r.advance_to(0).unwrap();
        r.advance_to(2_000_000_000).unwrap();
        let [x, _, theta] = r.pose();
        assert!(x > 0.8 && x < 1.0, "x = {x}");
        assert!(
            theta < 0.0,
            "a slower right wheel turns clockwise, theta = {theta}"
        );
        let (l, rt) = r.read_ticks().unwrap();
        assert!(l > rt && rt > 4000, "ticks {l} {rt}");
    }

    #[test]
    fn the_safety_stopper_halts_the_motors() {
        let mut r = robot();
        r.set_duty(0.8, 0.8).unwrap();
        r.advance_to(0).unwrap();
        (r.emergency_stopper())();
        r.advance_to(1_000_000_000).unwrap();
        assert!(r.pose()[0].abs() < 1e-9);
        r.resume();
        r.advance_to(2_000_000_000).unwrap();
        assert!(r.pose()[0] > 0.1);
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for a in [-10.0, -3.2, 0.0, 3.2, 10.0] {
            let w = wrap_angle(a);
            assert!(w > -core::f64::consts::PI - 1e-12 && w <= core::f64::consts::PI);
            assert!(((a - w) / (2.0 * core::f64::consts::PI)).fract().abs() < 1e-9);
        }
    }
}
