//! `mbot drive V W`: teleoperation of a running daemon. The command is sent at a steady
//! rate for the duration, then a zero; the robot obeys each one only while it is fresh (its
//! deadman, `motion.teleop_timeout_s`) and clamps it to its speed and turn limits. A drive
//! cut short (Ctrl-C) sends the zero too; a sender that dies stops the robot by the deadman.

use super::command::readers_in_daemon;
use super::{find_daemon, monitor_role};
use crate::cli::values;
use anyhow::bail;
use clap::Args;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::{monotonic_ns, sleep_until_ns};
use mbot_runtime::duration::{period_ns_from_hz, positive_ns_from_s};
use mbot_runtime::msg::TeleopTwist;
use mbot_runtime::{shutdown, topics};

#[derive(Debug, Args)]
pub struct DriveArgs {
    /// Forward speed, m/s.
    #[arg(value_name = "V", allow_hyphen_values = true, value_parser = values::finite)]
    pub v_mps: f64,
    /// Turn rate, rad/s (positive turns left).
    #[arg(value_name = "W", allow_hyphen_values = true, value_parser = values::finite)]
    pub w_radps: f64,
    /// Drive this long, then stop.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true, value_parser = values::seconds)]
    pub duration_s: f64,
    /// Commands per second; several within the robot's deadman.
    #[arg(long, default_value_t = 20.0, allow_hyphen_values = true, value_parser = values::rate_hz)]
    pub rate_hz: f64,
    /// The robot's name (default: the only robot with a running daemon).
    #[arg(long = "robot-name", visible_alias = "robot")]
    pub robot_name: Option<String>,
    #[command(flatten)]
    pub zenoh: super::attach::ZenohArgs,
}

/// After the final zero, the sender stays this many periods, so the robot reads the zero
/// before the publisher goes away.
const LINGER_PERIODS: u64 = 2;

pub fn run(args: &DriveArgs) -> anyhow::Result<()> {
    // Faster than the deadman needs is only load on the robot.
    if !(1.0..=1000.0).contains(&args.rate_hz) {
        bail!("--rate-hz must be between 1 and 1000, got {}", args.rate_hz);
    }
    let sender = Sender::open(args)?;
    let robot = sender.robot().to_string();
    shutdown::install_signal_handlers();
    let session = std::process::id();
    let send = |v_mps: f64, w_radps: f64| {
        let twist = TeleopTwist {
            stamp_ns: monotonic_ns(),
            v_mps: v_mps as f32,
            w_radps: w_radps as f32,
            session,
            _reserved: 0,
        };
        // The check every way in makes.
        mbot_runtime::msg::inbound::check_teleop(&twist)?;
        sender.send(&twist)
    };
    // Both checked as they were parsed.
    let period_ns = period_ns_from_hz("--rate-hz", args.rate_hz)?;
    let start_ns = monotonic_ns();
    let end_ns = start_ns + positive_ns_from_s("--duration-s", args.duration_s)?;
    let mut sent = 0u64;
    let mut next_ns = start_ns;
    while next_ns < end_ns && !shutdown::requested() {
        send(args.v_mps, args.w_radps)?;
        sent += 1;
        next_ns = start_ns + sent * period_ns;
        sleep_until_ns(next_ns.min(end_ns));
    }
    let driven_s = (monotonic_ns().min(end_ns) - start_ns) as f64 * 1e-9;
    send(0.0, 0.0)?;
    sleep_until_ns(monotonic_ns() + LINGER_PERIODS * period_ns);
    println!(
        "drove robot '{robot}' at v {:.2} m/s, w {:.2} rad/s for {driven_s:.1} s \
         ({sent} commands at {:.0} Hz, clamped to its limits), then stopped it{}",
        args.v_mps,
        args.w_radps,
        args.rate_hz,
        if shutdown::requested() {
            " (interrupted)"
        } else {
            ""
        }
    );
    Ok(())
}

/// Where the teleoperation goes: the robot's topic on this machine, or its bridge.
// One per process, never moved: boxing a variant would buy nothing.
#[allow(clippy::large_enum_variant)]
enum Sender {
    Local {
        robot: String,
        // The publisher's node.
        _bus: Bus,
        publisher: mbot_runtime::Publisher<TeleopTwist>,
    },
    Remote(super::attach::Attached),
}

impl Sender {
    fn open(args: &DriveArgs) -> anyhow::Result<Self> {
        let no_reader = |robot: &str| {
            anyhow::anyhow!(
                "robot '{robot}' takes no teleoperation: nothing in its daemon reads 'teleop' \
                 (motion_control does, in schedules/control.toml, navigate.toml, explore.toml)"
            )
        };
        if args.zenoh.is_remote() {
            let attached =
                super::attach::attach(args.robot_name.as_deref(), "--robot-name", &args.zenoh)?;
            let stand = TeleopTwist {
                stamp_ns: 0,
                v_mps: 0.0,
                w_radps: 0.0,
                session: std::process::id(),
                _reserved: 0,
            };
            // A standing command first: refused unless the robot lets `drive` in.
            let raw = mbot_record::layout::as_bytes(&stand);
            if attached
                .send_remote(topics::TELEOP.name, raw, SEND_TIMEOUT)?
                .readers
                == 0
            {
                return Err(no_reader(&attached.robot));
            }
            return Ok(Self::Remote(attached));
        }
        let daemon = find_daemon(args.robot_name.as_deref(), "--robot-name")?;
        let bus = Bus::new(Transport::Ipc, &daemon.robot, &monitor_role("drive"))?;
        if readers_in_daemon(&bus, topics::TELEOP, &daemon)? == 0 {
            return Err(no_reader(&daemon.robot));
        }
        Ok(Self::Local {
            robot: daemon.robot,
            publisher: bus.publisher(topics::TELEOP)?,
            _bus: bus,
        })
    }

    fn robot(&self) -> &str {
        match self {
            Self::Local { robot, .. } => robot,
            Self::Remote(a) => &a.robot,
        }
    }

    fn send(&self, command: &TeleopTwist) -> anyhow::Result<()> {
        match self {
            Self::Local { publisher, .. } => Ok(publisher.publish(command)?),
            Self::Remote(a) => {
                let raw = mbot_record::layout::as_bytes(command);
                a.send_remote(topics::TELEOP.name, raw, SEND_TIMEOUT)?;
                Ok(())
            }
        }
    }
}

/// How long one teleoperation command may take to reach a remote robot's bridge.
const SEND_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);
