//! What every lockstep scenario shares: the real schedule and robot config, settings laid
//! over the schedule's actor parameters, a start on a process-local bus, and the watching
//! of a run (collisions, the robot coming to rest, the poses it published).

use crate::error::{invalid, Context, Result};
use crate::evaluation::Trajectory;
use mbot_drivers::DriverKind;
use mbot_runtime::bus::Bus;
use mbot_runtime::duration::{ns_from_s, positive_ns_from_s};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::msg::{
    ExecutorStats, Path as PathMsg, Pose2D, RuntimeEvent, RuntimeEventKind, Twist,
};
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, ActorRegistry, Publisher, RobotConfig, Schedule, Subscriber};
use std::path::Path;
use std::time::Instant;

/// A schedule ready to run in lockstep.
pub struct Scenario {
    pub schedule: Schedule,
    pub robot: RobotConfig,
    pub registry: ActorRegistry,
    pub seed: u64,
}

impl Scenario {
    pub fn load(schedule: &Path, robot: &Path, seed: u64) -> Result<Self> {
        let registry = crate::registry(DriverKind::Sim);
        let schedule = Schedule::load(schedule, &registry)?;
        let mut robot = RobotConfig::load(robot)?;
        crate::registry::check_robot(&robot)?;
        // A scenario's topics are its own: another run (or a daemon, or another scenario of
        // this process on the same seed) cannot see or disturb them.
        static LOADED: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = LOADED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        robot.name = format!("scenario-{}-{seed}-{n}", std::process::id());
        Ok(Self {
            schedule,
            robot,
            registry,
            seed,
        })
    }

    /// Sets `[params.<actor>] key = value`, replacing what the schedule said.
    pub fn set_param(
        &mut self,
        actor: &str,
        key: &str,
        value: impl Into<toml::Value>,
    ) -> Result<()> {
        let named = self
            .schedule
            .executors
            .iter()
            .any(|e| e.actors.iter().any(|a| a == actor));
        if !named {
            invalid!("schedule '{}' has no actor '{actor}'", self.schedule.name);
        }
        self.schedule
            .params
            .entry(actor.to_string())
            .or_default()
            .insert(key.to_string(), value.into());
        Ok(())
    }

    /// Sets `[<section>] key = value` of the robot config, replacing what its file said.
    pub fn set_robot(&mut self, section: &str, key: &str, value: impl Into<toml::Value>) {
        self.robot
            .sections
            .entry(section.to_string())
            .or_default()
            .insert(key.to_string(), value.into());
    }

    /// Lays `key=value` settings (dotted keys for nested tables) over `[params.<actor>]`.
    pub fn apply_settings(&mut self, actor: &str, settings: &[String]) -> Result<()> {
        let mut params = self.schedule.params_of(actor);
        for s in settings {
            let (path, value) = parse_setting(s)?;
            insert_path(&mut params, &path, value)?;
        }
        self.schedule.params.insert(actor.to_string(), params);
        Ok(())
    }

    /// Builds and starts every executor on a process-local bus, with a simulated clock at 0.
    pub fn start(&self) -> Result<(Bus, Lockstep)> {
        Lockstep::start_local(
            &self.schedule,
            &self.robot,
            &self.registry,
            MotorSafety::new(),
            self.seed,
        )
        .context("starting the schedule")
    }
}

/// A pose as a TOML array, as `start_pose` settings take it.
pub fn pose_value(pose: &[f64]) -> toml::Value {
    toml::Value::Array(pose.iter().map(|&v| v.into()).collect())
}

/// Parses `key=value` settings as TOML values (`world="maze"`, `bumps.rate_hz=0.2`).
pub fn parse_setting(text: &str) -> Result<(Vec<String>, toml::Value)> {
    let Some((key, value)) = text.split_once('=') else {
        invalid!("setting '{text}' is not key=value");
    };
    let doc: toml::Table = toml::from_str(&format!("v = {value}"))
        .or_else(|_| toml::from_str(&format!("v = \"{value}\"")))
        .with_context(|| format!("setting '{text}': cannot read the value"))?;
    let path: Vec<String> = key.trim().split('.').map(str::to_string).collect();
    let value = doc.get("v").cloned().context("setting without a value")?;
    Ok((path, value))
}

/// Inserts `value` at the dotted `path` inside `table`, making tables on the way.
pub fn insert_path(table: &mut toml::Table, path: &[String], value: toml::Value) -> Result<()> {
    let Some((last, parents)) = path.split_last() else {
        invalid!("empty setting name");
    };
    let mut t = table;
    for p in parents {
        let entry = t
            .entry(p.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(inner) = entry.as_table_mut() else {
            invalid!("setting '{p}' is not a table");
        };
        t = inner;
    }
    t.insert(last.clone(), value);
    Ok(())
}

/// Stands still `settle_s` (at least one tick, so the driver publishes the start pose): the
/// odometry learns the gyro's bias then, as a robot does when it starts.
pub fn settle(lockstep: &mut Lockstep, settle_s: f64) -> Result<()> {
    lockstep.step()?;
    lockstep.run_until(ns_from_s("settle_s", settle_s)?)?;
    Ok(())
}

/// Sends the motion stack a path of `count` waypoints; its slots are filled from `points`
/// (as far as they go: a cycled route fills them all, as the path's readers never look past
/// `count`).
pub fn send_path(
    paths: &Publisher<PathMsg>,
    count: usize,
    points: impl Iterator<Item = [f64; 2]>,
) -> Result<()> {
    paths.publish_with(|path: &mut PathMsg| {
        path.stamp_ns = 0;
        path.flags = 0;
        path.pose_count = count as u32;
        for (slot, p) in path.poses.iter_mut().zip(points) {
            *slot = [p[0] as f32, p[1] as f32, 0.0];
        }
        // The scenario's reference path knows no map.
        path.clearance_m.fill(f32::INFINITY);
    })?;
    Ok(())
}

/// Counts collisions on `events` and tells when the robot has been still for a second
/// (50 control ticks) after it first moved.
pub struct RunWatch {
    events: Subscriber<RuntimeEvent>,
    commands: Subscriber<Twist>,
    pub collisions: u64,
    moved: bool,
    still_ticks: u32,
}

impl RunWatch {
    pub fn new(bus: &Bus) -> Result<Self> {
        Ok(Self {
            events: bus.subscriber(topics::EVENTS)?,
            commands: bus.subscriber(topics::CMD_VEL)?,
            collisions: 0,
            moved: false,
            still_ticks: 0,
        })
    }

    /// Reads what arrived; true once the robot has rested a second after driving.
    pub fn poll(&mut self) -> Result<bool> {
        while let Some(e) = self.events.receive()? {
            self.collisions +=
                u64::from(RuntimeEventKind::from_wire(e.kind) == Some(RuntimeEventKind::Collision));
        }
        if let Some(c) = self.commands.latest()? {
            let idle = c.v_mps == 0.0 && c.w_radps == 0.0;
            self.moved |= !idle;
            self.still_ticks = if idle && self.moved {
                self.still_ticks + 1
            } else {
                0
            };
        }
        Ok(self.still_ticks >= 50)
    }
}

/// How a run that drove a path ended.
pub struct RunEnd {
    /// Whether the robot came to rest before the time limit.
    pub finished: bool,
    pub collisions: u64,
    pub sim_s: f64,
    pub wall_s: f64,
    pub totals: Vec<ExecutorStats>,
}

/// Steps `lockstep` until the robot rests a second after driving (see [`RunWatch`]) or its
/// clock reaches `max_sim_s`, calling `each_step` after every step; then stops the run.
/// The wall time counts from `wall`.
pub fn run_until_rest(
    mut lockstep: Lockstep,
    mut watch: RunWatch,
    max_sim_s: f64,
    wall: Instant,
    mut each_step: impl FnMut() -> Result<()>,
) -> Result<RunEnd> {
    let limit_ns = positive_ns_from_s("max_sim_s", max_sim_s)?;
    let finished = loop {
        let t = lockstep.step()?;
        each_step()?;
        if watch.poll()? {
            break true;
        }
        if t >= limit_ns {
            break false;
        }
    };
    let sim_s = lockstep.clock().now_ns() as f64 * 1e-9;
    let wall_s = wall.elapsed().as_secs_f64();
    Ok(RunEnd {
        finished,
        collisions: watch.collisions,
        sim_s,
        wall_s,
        totals: lockstep.stop(),
    })
}

/// Appends every pose that arrived on `sub` to `track`, on the simulator's clock.
pub fn receive_poses(sub: &Subscriber<Pose2D>, track: &mut Trajectory) -> Result<()> {
    while let Some(p) = sub.receive()? {
        track.push(p.stamp_ns as f64 * 1e-9, [p.x_m, p.y_m, p.theta_rad]);
    }
    Ok(())
}

/// A run's poses on the simulator's clock: the truth, the estimate (SLAM's or the
/// localizer's, on `pose`), and odometry.
pub struct PoseTracks {
    truth_sub: Subscriber<Pose2D>,
    estimate_sub: Subscriber<Pose2D>,
    odometry_sub: Subscriber<Pose2D>,
    pub truth: Trajectory,
    pub estimate: Trajectory,
    pub odometry: Trajectory,
}

impl PoseTracks {
    pub fn new(bus: &Bus) -> Result<Self> {
        Ok(Self {
            truth_sub: bus.subscriber(topics::TRUE_POSE)?,
            estimate_sub: bus.subscriber(topics::POSE)?,
            odometry_sub: bus.subscriber(topics::ODOMETRY)?,
            truth: Trajectory::default(),
            estimate: Trajectory::default(),
            odometry: Trajectory::default(),
        })
    }

    /// Reads what arrived since the last call.
    pub fn receive(&mut self) -> Result<()> {
        receive_poses(&self.truth_sub, &mut self.truth)?;
        receive_poses(&self.estimate_sub, &mut self.estimate)?;
        receive_poses(&self.odometry_sub, &mut self.odometry)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_parse_as_toml_values_and_nest() {
        let (path, v) = parse_setting("bumps.rate_hz=0.5").unwrap();
        assert_eq!(path, vec!["bumps", "rate_hz"]);
        assert_eq!(v.as_float(), Some(0.5));
        let (_, v) = parse_setting("world=maze").unwrap();
        assert_eq!(v.as_str(), Some("maze"));
        let mut t = toml::Table::new();
        insert_path(&mut t, &path, v).unwrap();
        assert_eq!(t["bumps"]["rate_hz"].as_str(), Some("maze"));
        assert!(parse_setting("novalue").is_err());
    }

    #[test]
    fn a_setting_below_a_value_is_refused() {
        let mut t = toml::Table::new();
        t.insert("bumps".into(), 1.into());
        let path = ["bumps".to_string(), "rate_hz".into()];
        assert!(insert_path(&mut t, &path, 0.5.into()).is_err());
        assert!(insert_path(&mut t, &[], 0.5.into()).is_err());
    }
}
