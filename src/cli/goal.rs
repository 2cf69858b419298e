//! `mbot goal X Y [THETA]`: send a running daemon's planner a goal, and report its answer
//! (the path it planned, or that it found none).

use super::command::{readers_in_daemon, TargetArgs};
use super::{find_daemon, monitor_role};
use crate::cli::values;
use anyhow::bail;
use clap::Args;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::msg::Pose2D;
use mbot_runtime::topics;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct GoalArgs {
    /// Where to go: x in the map frame, metres.
    #[arg(value_name = "X", allow_hyphen_values = true, value_parser = values::coordinate)]
    pub x_m: f64,
    /// Where to go: y in the map frame, metres.
    #[arg(value_name = "Y", allow_hyphen_values = true, value_parser = values::coordinate)]
    pub y_m: f64,
    /// Heading at the goal, radians: the robot turns to it once there (without it, any
    /// heading will do).
    #[arg(value_name = "THETA", allow_hyphen_values = true, value_parser = values::coordinate)]
    pub theta_rad: Option<f64>,
    #[command(flatten)]
    pub target: TargetArgs,
}

/// A goal this close to the robot needs no path: it is there.
const THERE_M: f64 = 0.1;

pub fn run(args: &GoalArgs) -> anyhow::Result<()> {
    let theta_rad = args.theta_rad.unwrap_or(f64::NAN);
    let timeout = args.target.timeout()?;
    let goal_at = |stamp_ns| Pose2D {
        stamp_ns,
        x_m: args.x_m,
        y_m: args.y_m,
        theta_rad,
        utime_ref_ns: stamp_ns,
    };
    // The check every way in makes.
    mbot_runtime::msg::inbound::check_goal(&goal_at(0))?;
    let sent = send(args, &goal_at, timeout)?;
    let goal = format!("goal ({:.2}, {:.2})", args.x_m, args.y_m);
    let answer = wait_for_path(&sent, &goal, timeout)?;
    let robot = &sent.robot;
    if let Some(&[x, y, _]) = answer.waypoints().last() {
        println!(
            "{goal} sent to robot '{robot}': a path of {} waypoint(s), ending at ({x:.2}, {y:.2})",
            answer.pose_count
        );
        return Ok(());
    }
    match sent.ports.2.latest()? {
        Some(p) if (p.x_m - args.x_m).hypot(p.y_m - args.y_m) <= THERE_M => {
            println!("{goal} sent to robot '{robot}': it is there already");
            Ok(())
        }
        Some(p) => bail!(
            "robot '{robot}' found no path to the {goal} from ({:.2}, {:.2})",
            p.x_m,
            p.y_m
        ),
        None => bail!("robot '{robot}' found no path to the {goal}"),
    }
}

/// A goal on its way, with what hears the answer.
struct Sent {
    robot: String,
    sent_ns: u64,
    ports: AnswerPorts,
    _bus: Bus,
    // Kept until the answer: a subscriber that has not yet connected to a publisher that
    // is gone never gets its sample. (Fields drop in this order.)
    _goals: Option<mbot_runtime::Publisher<Pose2D>>,
    _attached: Option<super::attach::Attached>,
}

fn no_planner(robot: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "robot '{robot}' runs no planner: nothing in its daemon reads 'goal' (a schedule \
         with an astar_planner executor does, such as schedules/navigate.toml)"
    )
}

/// Sends the goal to the robot, on this machine or through its bridge.
fn send(
    args: &GoalArgs,
    goal_at: &dyn Fn(u64) -> Pose2D,
    timeout: std::time::Duration,
) -> anyhow::Result<Sent> {
    if args.target.zenoh.is_remote() {
        let attached = super::attach::attach(
            args.target.robot_name.as_deref(),
            "--robot-name",
            &args.target.zenoh,
        )?;
        let robot = attached.robot.clone();
        let bus = Bus::new(attached.transport, &robot, &monitor_role("goal"))?;
        // Subscribed before sending: the planner answers every goal with a path (empty when
        // it found none).
        let ports = answer_ports(&bus)?;
        let raw_goal = goal_at(0);
        let raw = mbot_record::layout::as_bytes(&raw_goal);
        let accepted = attached.send_remote(topics::GOAL.name, raw, timeout)?;
        if accepted.readers == 0 {
            return Err(no_planner(&robot));
        }
        // The robot stamped the goal on its own clock, which the planner's path carries.
        return Ok(Sent {
            robot,
            sent_ns: accepted.stamp_ns,
            ports,
            _goals: None,
            _attached: Some(attached),
            _bus: bus,
        });
    }
    let daemon = find_daemon(args.target.robot_name.as_deref(), "--robot-name")?;
    let robot = daemon.robot.clone();
    let bus = Bus::new(Transport::Ipc, &robot, &monitor_role("goal"))?;
    if readers_in_daemon(&bus, topics::GOAL, &daemon)? == 0 {
        return Err(no_planner(&robot));
    }
    let ports = answer_ports(&bus)?;
    let goals = bus.publisher(topics::GOAL)?;
    let sent_ns = monotonic_ns();
    goals.publish(&goal_at(sent_ns))?;
    Ok(Sent {
        robot,
        sent_ns,
        ports,
        _goals: Some(goals),
        _attached: None,
        _bus: bus,
    })
}

/// The planner's first path newer than the goal.
fn wait_for_path(
    sent: &Sent,
    goal: &str,
    timeout: std::time::Duration,
) -> anyhow::Result<mbot_runtime::msg::Path> {
    let (paths, woken, _) = &sent.ports;
    let deadline = Instant::now() + timeout;
    loop {
        // The latest path kept for late joiners is an older one: only a newer one answers.
        if let Some(p) = paths.latest()?.filter(|p| p.stamp_ns >= sent.sent_ns) {
            return Ok(*p);
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            bail!(
                "robot '{}' got the {goal} but its planner did not answer within {:.1} s \
                 (it plans once it has a map and a pose)",
                sent.robot,
                timeout.as_secs_f64()
            );
        }
        woken.wait(left.min(std::time::Duration::from_millis(50)))?;
    }
}

type AnswerPorts = (
    mbot_runtime::Subscriber<mbot_runtime::msg::Path>,
    mbot_runtime::bus::Listener,
    mbot_runtime::Subscriber<Pose2D>,
);

/// The planner's answer (a path) and where the robot is.
fn answer_ports(bus: &Bus) -> anyhow::Result<AnswerPorts> {
    Ok((
        bus.subscriber(topics::PATH)?,
        bus.listener(topics::PATH)?,
        bus.subscriber(topics::POSE)?,
    ))
}
