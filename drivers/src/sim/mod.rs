//! The built-in simulator: a differential-drive MBot in a 2D world, with a spinning LIDAR.
//!
//! # Design
//!
//! [`SimRobot`] implements [`Hardware`]: the driver's `advance_to(now)` steps the physics at a
//! fixed rate (1 kHz by default) up to `now`, so a lockstep run and a real-time run see the
//! same motion, and the sensors read what the last step left. Nothing allocates after
//! [`Hardware::open`]; a 360-beam scan at 8 Hz plus 1 kHz physics costs a few tens of
//! microseconds of CPU per simulated 20 ms.
//!
//! - **Settings** ([`SimConfig`]) come from the schedule's `[params.driver_read]` table; every
//!   field has a default and unknown keys are refused, naming the key.
//! - **World** ([`World`]): a static occupancy bitmap from a built-in name (`arena`,
//!   `obstacles`, `maze`, `empty`), a ROS map_server YAML + PGM pair
//!   or a course `.map` grid, both read by `mbot-maps`. Ray casts walk the grid cell by cell
//!   (Amanatides-Woo, [`World::cast_ray`]).
//! - **Motors and body** ([`physics`]): the true motors are a calibration of their own (by
//!   default Table I's third robot, not the robot config's first: see [`SimMotors`]), a
//!   deadband then speed linear in duty, driving the treads through wheel and body inertia;
//!   a wheel asked for more acceleration than its traction gives slips, and the encoders
//!   count the tread, not the ground. Encoders count whole ticks of the robot config's
//!   `meters_per_tick`.
//! - **Collisions**: the robot is a disc (`robot_radius_m`); a step that would overlap an
//!   occupied cell moves only up to contact, and the body stops there (it may still turn in
//!   place). Each new contact counts ([`SimRobot::collisions`]).
//! - **IMU**: the z gyro is the true yaw rate plus a bias plus seeded white noise, sampled every
//!   step; the IMU's yaw integrates it (so the bias drifts). Bumps ([`BumpConfig`]) kick the
//!   true heading without the encoders seeing it.
//! - **LIDAR** ([`LidarConfig`]): each beam is cast at its own time from the pose of that
//!   instant, so a turning robot's scan is skewed; `read_scan` delivers a finished revolution
//!   once, with `stamp_ns` the time of its first beam and each beam's `time_offset_ns`.
//! - **Determinism**: every random stream (gyro, LIDAR, bumps) is a `StdRng` seeded from the
//!   seed given to `open`; the same seed and commands give the same run bit for bit.
//!
//! The emergency stopper makes the motors see zero duty (they brake) until `resume`.

pub mod builtin;
pub mod config;
pub mod generated;
mod imu;
mod lidar;
pub mod physics;
mod raycast;
pub mod world;

pub use config::{BumpConfig, GyroConfig, LidarConfig, PhysicsConfig, SimConfig, SimMotors};
pub use physics::steady_speed;
pub use world::{World, WorldError};

use crate::hardware::{
    DriverError, Encoders, Hardware, Imu, ImuReading, Lidar, MotorPwm, SimControl,
};
use imu::{Bumps, Gyro};
use lidar::LidarModel;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::duration::period_ns_from_hz;
use mbot_runtime::geometry::wrap_angle;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::RobotConfig;
use physics::Drive;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Why a simulator could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("setting '{}': {}", .0.key, .0.message)]
    Setting(#[from] Invalid),
    #[error("setting 'world': {0}")]
    World(#[from] WorldError),
}

/// Extra clearance within which the robot counts as touching a wall.
const CONTACT_MARGIN_M: f64 = 1e-3;

/// A simulated MBot.
pub struct SimRobot {
    config: SimConfig,
    world: World,
    /// The true track width (the configured one times the mismatch).
    wheelbase_m: f64,
    /// Ground travel per encoder tick of each wheel, as built.
    meters_per_tick: [f64; 2],
    step_ns: u64,
    start_ns: Option<u64>,
    now_ns: u64,
    drive: Drive,
    pose: [f64; 3],
    wheel_travel_m: [f64; 2],
    ground_travel_m: [f64; 2],
    contact: bool,
    collisions: u64,
    duty: [f64; 2],
    halted: Arc<AtomicBool>,
    gyro: Gyro,
    bumps: Bumps,
    lidar: Option<LidarModel>,
}

/// splitmix64 of the seed and a stream number: independent seeds per random stream.
fn stream_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl SimRobot {
    /// A simulator for `robot` (its geometry is the true one) with `config`, loading the
    /// world the config names.
    pub fn new(robot: &RobotConfig, config: SimConfig, seed: u64) -> Result<Self, SimError> {
        config.validate()?;
        let world = World::load(&config.world)?;
        Self::with_world(robot, config, world, seed)
    }

    /// Like [`SimRobot::new`], in a world given directly (`config.world` is not read).
    pub fn with_world(
        robot: &RobotConfig,
        config: SimConfig,
        world: World,
        seed: u64,
    ) -> Result<Self, SimError> {
        config.validate()?;
        let [x, y, theta] = config.start_pose;
        if !world.contains(x, y) {
            let (w, h) = (world.width(), world.height());
            return Err(Invalid {
                key: "start_pose".into(),
                message: format!(
                    "({x}, {y}) lies outside the world ({w} x {h} cells of {} m from ({}, {}))",
                    world.resolution_m(),
                    world.origin()[0],
                    world.origin()[1]
                ),
            }
            .into());
        }
        if world.disc_overlaps(x, y, config.robot_radius_m) {
            return Err(Invalid {
                key: "start_pose".into(),
                message: format!(
                    "a robot of radius {} m at ({x}, {y}) overlaps an occupied cell of the world",
                    config.robot_radius_m
                ),
            }
            .into());
        }
        let g = &robot.geometry;
        let m = &config.mismatch;
        let true_wheelbase_m = g.wheelbase_m * m.wheelbase_scale;
        Ok(Self {
            drive: Drive::new(
                [config.motors.left, config.motors.right],
                true_wheelbase_m,
                &config.physics,
            ),
            wheelbase_m: true_wheelbase_m,
            meters_per_tick: [
                g.meters_per_tick() * m.left_wheel_scale,
                g.meters_per_tick() * m.right_wheel_scale,
            ],
            // The config refused rates outside [1000, 100000] Hz.
            step_ns: period_ns_from_hz("physics.rate_hz", config.physics.rate_hz).unwrap_or(1_000),
            start_ns: None,
            now_ns: 0,
            pose: [x, y, wrap_angle(theta)],
            wheel_travel_m: [0.0; 2],
            ground_travel_m: [0.0; 2],
            contact: false,
            collisions: 0,
            duty: [0.0; 2],
            halted: Arc::new(AtomicBool::new(false)),
            gyro: Gyro::new(&config.gyro, stream_seed(seed, 1)),
            bumps: Bumps::new(&config.bumps, stream_seed(seed, 2)),
            lidar: config
                .lidar
                .enabled
                .then(|| LidarModel::new(&config.lidar, stream_seed(seed, 3))),
            world,
            config,
        })
    }

    /// The true pose [x, y, theta].
    pub fn pose(&self) -> [f64; 3] {
        self.pose
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Simulated time reached (the time of the first `advance_to` until then).
    pub fn now_ns(&self) -> Option<u64> {
        self.start_ns.map(|_| self.now_ns)
    }

    /// How many times the robot came into contact with the world.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Whether it touches the world now.
    pub fn in_collision(&self) -> bool {
        self.contact
    }

    /// Tread speeds [left, right] (what the encoders measure).
    pub fn wheel_speeds_mps(&self) -> [f64; 2] {
        self.drive.u
    }

    /// Body speed along the heading and yaw rate (without bumps).
    pub fn body_velocity(&self) -> (f64, f64) {
        (self.drive.v, self.drive.w)
    }

    /// Distance each tread has turned through (what the encoders count, before quantization).
    pub fn wheel_travel_m(&self) -> [f64; 2] {
        self.wheel_travel_m
    }

    /// Distance the ground under each wheel has moved (differs from the wheel travel by slip
    /// and by stalls at walls).
    pub fn ground_travel_m(&self) -> [f64; 2] {
        self.ground_travel_m
    }

    /// Which wheels slip now.
    pub fn slipping(&self) -> [bool; 2] {
        self.drive.slipping()
    }

    /// How many bumps have kicked the heading.
    pub fn bumps(&self) -> u64 {
        self.bumps.count()
    }

    /// How many LIDAR revolutions have finished.
    pub fn lidar_revolutions(&self) -> u64 {
        self.lidar.as_ref().map_or(0, LidarModel::revolutions)
    }

    fn step(&mut self) {
        let dt = self.step_ns as f64 * 1e-9;
        let t0 = self.now_ns;
        let t1 = t0 + self.step_ns;
        let duty = if self.halted.load(Ordering::Relaxed) {
            [0.0; 2]
        } else {
            self.duty
        };
        self.drive.step(duty, dt);
        let bump = self.bumps.rate_at(t1 - self.start_ns.unwrap_or(t0));
        let yaw_rate = self.drive.w + bump;

        let before = self.pose;
        let mid = before[2] + 0.5 * yaw_rate * dt;
        let ds = self.drive.v * dt;
        let (dx, dy) = (ds * mid.cos(), ds * mid.sin());
        let r = self.config.robot_radius_m;
        let (x1, y1) = (before[0] + dx, before[1] + dy);
        // One check with the contact margin settles the common case: free and not touching.
        let near = self.world.disc_overlaps(x1, y1, r + CONTACT_MARGIN_M);
        let mut moved = 1.0;
        if near && (dx != 0.0 || dy != 0.0) && self.world.disc_overlaps(x1, y1, r) {
            // Move up to contact: bisect for the largest free fraction of the step.
            let (mut free, mut hit) = (0.0, 1.0);
            for _ in 0..16 {
                let f = 0.5 * (free + hit);
                if self
                    .world
                    .disc_overlaps(before[0] + f * dx, before[1] + f * dy, r)
                {
                    hit = f;
                } else {
                    free = f;
                }
            }
            moved = free;
            self.drive.stop_translation();
        }
        self.pose = [
            before[0] + moved * dx,
            before[1] + moved * dy,
            wrap_angle(before[2] + yaw_rate * dt),
        ];
        // Blocked, or within the margin of a wall (which `near` says when not blocked).
        let touching = near;
        if touching && !self.contact {
            self.collisions += 1;
        }
        self.contact = touching;

        for i in 0..2 {
            self.wheel_travel_m[i] += self.drive.u[i] * dt;
        }
        let along = ds * moved;
        let turn = self.drive.w * dt * 0.5 * self.wheelbase_m;
        self.ground_travel_m[0] += along - turn;
        self.ground_travel_m[1] += along + turn;

        self.gyro.sample(yaw_rate, dt);
        self.now_ns = t1;
        if let Some(lidar) = &mut self.lidar {
            lidar.take_beams(&self.world, t0, before, t1, self.pose);
        }
    }
}

impl MotorPwm for SimRobot {
    fn set_duty(&mut self, left: f32, right: f32) -> Result<(), DriverError> {
        self.duty = [
            f64::from(left).clamp(-1.0, 1.0),
            f64::from(right).clamp(-1.0, 1.0),
        ];
        Ok(())
    }
}

impl Encoders for SimRobot {
    fn read_ticks(&mut self) -> Result<(i64, i64), DriverError> {
        let [l, r] = self.meters_per_tick;
        Ok((
            (self.wheel_travel_m[0] / l).floor() as i64,
            (self.wheel_travel_m[1] / r).floor() as i64,
        ))
    }
}

impl Imu for SimRobot {
    fn read_imu(&mut self) -> Result<ImuReading, DriverError> {
        let (v, w) = (self.drive.v, self.drive.w);
        Ok(ImuReading {
            gyro_radps: [0.0, 0.0, self.gyro.rate_radps as f32],
            accel_mps2: [self.drive.dv as f32, (v * w) as f32, 9.81],
            yaw_rad: self.gyro.yaw_rad as f32,
        })
    }
}

impl Lidar for SimRobot {
    /// Delivers a finished revolution once; `out.stamp_ns` is the time of its first beam.
    fn read_scan(&mut self, out: &mut LidarScan) -> Result<bool, DriverError> {
        Ok(self.lidar.as_mut().is_some_and(|l| l.read(out)))
    }
}

impl Hardware for SimRobot {
    fn open(robot: &RobotConfig, settings: &toml::Table, seed: u64) -> Result<Self, DriverError> {
        let err = |e: &dyn std::fmt::Display| DriverError::new("simulator", e);
        let config = SimConfig::from_settings(settings).map_err(|e| err(&e))?;
        Self::new(robot, config, seed).map_err(|e| err(&e))
    }

    fn resume(&mut self) {
        self.halted.store(false, Ordering::SeqCst);
    }

    fn emergency_stopper(&self) -> Box<dyn Fn() + Send + Sync> {
        let halted = self.halted.clone();
        Box::new(move || halted.store(true, Ordering::SeqCst))
    }

    fn simulator(&mut self) -> Option<&mut dyn SimControl> {
        Some(self)
    }
}

impl SimControl for SimRobot {
    fn advance_to(&mut self, now_ns: u64) -> Result<(), DriverError> {
        if self.start_ns.is_none() {
            self.start_ns = Some(now_ns);
            self.now_ns = now_ns;
            if let Some(lidar) = &mut self.lidar {
                lidar.take_beams(&self.world, now_ns, self.pose, now_ns, self.pose);
            }
        }
        while self.now_ns + self.step_ns <= now_ns {
            self.step();
        }
        Ok(())
    }

    fn ground_truth(&self) -> [f64; 3] {
        self.pose
    }

    fn collisions(&self) -> u64 {
        SimRobot::collisions(self)
    }

    fn teleport(&mut self, pose: [f64; 3]) -> Result<(), DriverError> {
        let [x, y, theta] = pose;
        if !pose.iter().all(|v| v.is_finite())
            || self.world.disc_overlaps(x, y, self.config.robot_radius_m)
        {
            return Err(DriverError::new(
                "simulator",
                format!("cannot put the robot at ({x}, {y}): not free"),
            ));
        }
        self.pose = [x, y, wrap_angle(theta)];
        self.contact = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> SimRobot {
        let settings: toml::Table = toml::from_str("world = \"empty\"").unwrap();
        SimRobot::open(&RobotConfig::with_name("sim-test"), &settings, 1).unwrap()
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
    fn unknown_settings_are_refused_by_open() {
        let settings: toml::Table = toml::from_str("[lidar]\nrate = 5.0").unwrap();
        let Err(e) = SimRobot::open(&RobotConfig::with_name("s"), &settings, 1) else {
            panic!("opened with an unknown setting");
        };
        assert!(e.to_string().contains("'lidar.rate'"), "{e}");
        let settings: toml::Table = toml::from_str("world = \"nowhere\"").unwrap();
        let Err(e) = SimRobot::open(&RobotConfig::with_name("s"), &settings, 1) else {
            panic!("opened an unknown world");
        };
        assert!(e.to_string().contains("unknown world 'nowhere'"), "{e}");
    }
}
