//! Where a monitor or a command attaches: this machine's shared memory, or (with
//! `--zenoh ENDPOINT`) a robot's bridge over the network. Remotely, the robot's samples are
//! mirrored onto an in-process bus under the same topics, so what runs on top is the same
//! code either way.

use anyhow::bail;
use clap::Args;
use mbot_runtime::bus::Transport;
use std::path::PathBuf;
use std::time::Duration;

/// How to reach a robot from another machine.
#[derive(Debug, Clone, Default, Args)]
pub struct ZenohArgs {
    /// Reach the robot through its bridge (`mbot bridge`) at this Zenoh endpoint, such as
    /// tcp/192.168.1.20:7447; repeat it to see a fleet.
    #[arg(long = "zenoh", value_name = "ENDPOINT", global = true)]
    pub endpoints: Vec<String>,
    /// A robot config whose `[bridge]` section holds the TLS files and the user/password
    /// to reach the bridge with.
    #[arg(long, value_name = "FILE", global = true)]
    pub zenoh_config: Option<PathBuf>,
}

impl ZenohArgs {
    pub fn is_remote(&self) -> bool {
        !self.endpoints.is_empty()
    }

    /// The `[bridge]` settings to connect with.
    #[cfg(feature = "zenoh")]
    pub fn bridge_config(&self) -> anyhow::Result<mbot_bridge::BridgeConfig> {
        for endpoint in &self.endpoints {
            if let Err(e) = mbot_bridge::check_endpoint(endpoint) {
                bail!("--zenoh {e}");
            }
        }
        Ok(match &self.zenoh_config {
            Some(path) => mbot_runtime::RobotConfig::load(path)?.section()?,
            None => mbot_bridge::BridgeConfig::default(),
        })
    }
}

/// How long a remote monitor waits for the robots' bridges to answer.
#[cfg(feature = "zenoh")]
pub const REMOTE_TIMEOUT: Duration = Duration::from_secs(3);

/// A command a robot's bridge let in.
#[derive(Debug, Clone, Copy)]
pub struct Accepted {
    /// Readers of its topic in the robot's daemon.
    pub readers: usize,
    /// The stamp the robot gave it, on the robot's clock.
    pub stamp_ns: u64,
}

/// A robot attached to: its name and the bus its topics are on.
pub struct Attached {
    pub robot: String,
    /// [`Transport::Ipc`] on the robot's machine, [`Transport::Local`] through a mirror.
    pub transport: Transport,
    #[cfg(feature = "zenoh")]
    link: Option<RemoteLink>,
}

#[cfg(feature = "zenoh")]
struct RemoteLink {
    // Dropped first: it stops before the session it reads from closes.
    mirror: mbot_bridge::Mirror,
    remote: mbot_bridge::Remote,
}

impl Attached {
    /// The robot's daemon's pid, while one runs (on this machine, or as its bridge says).
    pub fn daemon_pid(&self) -> anyhow::Result<Option<i32>> {
        #[cfg(feature = "zenoh")]
        if let Some(link) = &self.link {
            return Ok(link.mirror.daemon_pid());
        }
        let daemons = mbot_runtime::discovery::running_daemons()?;
        Ok(daemons
            .iter()
            .find(|(r, _)| *r == self.robot)
            .map(|&(_, pid)| pid))
    }

    /// Why samples from the network were refused, if any were (another build's types).
    pub fn refusal(&self) -> Option<String> {
        #[cfg(feature = "zenoh")]
        if let Some(link) = &self.link {
            return link.mirror.refusal();
        }
        None
    }

    /// Sends one sample of a command topic through the robot's bridge. Only for a remote
    /// robot; refused (with the bridge's reason) unless its operator let the command in.
    pub fn send_remote(
        &self,
        topic: &str,
        raw: &[u8],
        timeout: Duration,
    ) -> anyhow::Result<Accepted> {
        #[cfg(feature = "zenoh")]
        if let Some(link) = &self.link {
            let answer = link.remote.send(&self.robot, topic, raw, timeout)?;
            return Ok(Accepted {
                readers: answer["readers"].as_u64().unwrap_or(0) as usize,
                stamp_ns: answer["stamp_ns"].as_u64().unwrap_or(0),
            });
        }
        let _ = (topic, raw, timeout);
        bail!("robot '{}' is on this machine", self.robot)
    }
}

/// Attaches to the robot named (or the only one there is): on this machine, or through
/// the network when `zenoh` names endpoints. `flag` names the option that names a robot.
pub fn attach(named: Option<&str>, flag: &str, zenoh: &ZenohArgs) -> anyhow::Result<Attached> {
    if !zenoh.is_remote() {
        return Ok(Attached {
            robot: super::resolve_robot_flag(named, flag)?,
            transport: Transport::Ipc,
            #[cfg(feature = "zenoh")]
            link: None,
        });
    }
    remote(named, flag, zenoh)
}

#[cfg(not(feature = "zenoh"))]
fn remote(_: Option<&str>, _: &str, _: &ZenohArgs) -> anyhow::Result<Attached> {
    bail!("--zenoh: this mbot was built without the 'zenoh' feature (cargo build --features zenoh)")
}

#[cfg(feature = "zenoh")]
fn remote(named: Option<&str>, flag: &str, zenoh: &ZenohArgs) -> anyhow::Result<Attached> {
    let config = zenoh.bridge_config()?;
    let remote = mbot_bridge::Remote::connect(&zenoh.endpoints, &config)?;
    let robot = pick_robot(&remote, named, flag, &zenoh.endpoints)?;
    let mirror = remote.mirror(&robot)?;
    Ok(Attached {
        robot,
        transport: Transport::Local,
        link: Some(RemoteLink { mirror, remote }),
    })
}

#[cfg(feature = "zenoh")]
fn pick_robot(
    remote: &mbot_bridge::Remote,
    named: Option<&str>,
    flag: &str,
    endpoints: &[String],
) -> anyhow::Result<String> {
    let seen = remote.robots(REMOTE_TIMEOUT)?;
    let names: Vec<&str> = seen.iter().map(|r| r.robot.as_str()).collect();
    let at = endpoints.join(", ");
    match (named, names.as_slice()) {
        (Some(name), _) if names.contains(&name) => Ok(name.to_string()),
        (Some(name), []) => bail!("no robot's bridge answered at {at} (looking for '{name}')"),
        (Some(name), _) => bail!(
            "no bridge of robot '{name}' at {at} (robots there: {})",
            names.join(", ")
        ),
        (None, []) => bail!("no robot's bridge answered at {at} (start one with `mbot bridge`)"),
        (None, [one]) => Ok(one.to_string()),
        (None, _) => bail!(
            "several robots at {at}: {}; choose one with {flag}",
            names.join(", ")
        ),
    }
}

/// `mbot monitor --zenoh E list`: the robots reachable through the network.
#[cfg(feature = "zenoh")]
pub fn list_remote(zenoh: &ZenohArgs) -> anyhow::Result<()> {
    let config = zenoh.bridge_config()?;
    let remote = mbot_bridge::Remote::connect(&zenoh.endpoints, &config)?;
    let seen = remote.robots(REMOTE_TIMEOUT)?;
    if seen.is_empty() {
        println!("no robot's bridge at {}", zenoh.endpoints.join(", "));
    }
    for r in &seen {
        match r.daemon_pid {
            Some(pid) => println!("daemon {} (pid {pid} on the robot), via zenoh", r.robot),
            None => println!("robot {}: bridge running, no daemon", r.robot),
        }
        let list = |key: &str| -> String {
            r.info[key].as_array().map_or_else(String::new, |a| {
                a.iter()
                    .filter_map(|v| v.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            })
        };
        let allowed = list("allow_commands");
        println!("  topics: {}", list("topics"));
        println!(
            "  commands let in: {}",
            if allowed.is_empty() {
                "none (read-only)".into()
            } else {
                allowed
            }
        );
        let dropped: u64 = r.info["dropped"]
            .as_object()
            .map_or(0, |m| m.values().filter_map(|v| v.as_u64()).sum());
        println!("  bridge pid {}, dropped {dropped}", r.info["pid"]);
    }
    Ok(())
}

#[cfg(not(feature = "zenoh"))]
pub fn list_remote(_: &ZenohArgs) -> anyhow::Result<()> {
    bail!("--zenoh: this mbot was built without the 'zenoh' feature (cargo build --features zenoh)")
}
