//! `mbot install-service`: a systemd unit that starts the daemon at boot on the robot.
//!
//! The daemon needs two privileges and one exemption: CAP_SYS_NICE for the control
//! executor's SCHED_FIFO priority (with an RTPRIO limit that allows it), CAP_IPC_LOCK and an
//! unlimited MEMLOCK limit to lock its memory, and `RemoveIPC=no`, because systemd
//! otherwise removes a user's shared memory when its last session ends, iceoryx2's with it,
//! under the feet of the running daemon and its monitors. SIGINT stops it cleanly (motors
//! zeroed, topics released); systemd restarts it when it fails.

use anyhow::{bail, Context};
use clap::Args;
use mbot_drivers::DriverKind;
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(Debug, Args)]
pub struct InstallServiceArgs {
    /// The schedule the daemon runs (made absolute).
    #[arg(long, default_value = "schedules/board.toml")]
    pub schedule: PathBuf,
    /// The robot config (made absolute).
    #[arg(long, default_value = "configs/robots/mbot-bbb.toml")]
    pub robot: PathBuf,
    /// Hardware behind the driver actors.
    #[arg(long, default_value = "bbb")]
    pub driver: DriverKind,
    /// The mbot binary the unit starts (default: this one).
    #[arg(long)]
    pub binary: Option<PathBuf>,
    /// The user the daemon runs as (default: the one running this, or the one behind sudo).
    #[arg(long)]
    pub user: Option<String>,
    /// Where the unit file goes.
    #[arg(long, default_value = "/etc/systemd/system")]
    pub unit_dir: PathBuf,
    /// The unit's name (several robots' daemons on one machine need several).
    #[arg(long, default_value = "mbot")]
    pub name: String,
    /// Print the unit and write nothing.
    #[arg(long)]
    pub print: bool,
    /// Write the unit but do not enable or start it.
    #[arg(long)]
    pub no_start: bool,
}

/// What a unit says; every path absolute.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitSpec {
    pub binary: PathBuf,
    pub workdir: PathBuf,
    pub schedule: PathBuf,
    pub robot: PathBuf,
    pub driver: String,
    pub user: String,
}

/// The unit file's text.
pub fn unit_text(spec: &UnitSpec) -> String {
    format!(
        "# Written by `mbot install-service`.
[Unit]
Description=mbot runtime daemon ({schedule})
After=network.target
StartLimitIntervalSec=60
StartLimitBurst=5

[Service]
Type=simple
User={user}
WorkingDirectory={workdir}
ExecStart={binary} daemon --schedule {schedule} --robot {robot} --driver {driver}
Restart=on-failure
RestartSec=2
# The control executor runs at SCHED_FIFO priority and the daemon locks its memory.
AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK
LimitRTPRIO=99
LimitMEMLOCK=infinity
# iceoryx2's shared memory must outlive the user's sessions.
RemoveIPC=no
# SIGINT stops the executors cleanly: motors zeroed, topics released.
KillSignal=SIGINT
TimeoutStopSec=5

[Install]
WantedBy=multi-user.target
",
        user = spec.user,
        workdir = spec.workdir.display(),
        binary = spec.binary.display(),
        schedule = spec.schedule.display(),
        robot = spec.robot.display(),
        driver = spec.driver,
    )
}

fn absolute(path: &Path, what: &str) -> anyhow::Result<PathBuf> {
    std::fs::canonicalize(path).with_context(|| format!("{what} {}", path.display()))
}

fn current_user() -> String {
    std::env::var("SUDO_USER")
        .ok()
        .filter(|u| !u.is_empty() && u != "root")
        .or_else(|| std::env::var("USER").ok().filter(|u| !u.is_empty()))
        .unwrap_or_else(|| "root".into())
}

fn systemctl(args: &[&str]) -> anyhow::Result<()> {
    let status = Command::new("systemctl")
        .args(args)
        .status()
        .with_context(|| format!("systemctl {}: is systemd installed?", args.join(" ")))?;
    if !status.success() {
        bail!("systemctl {} failed ({status})", args.join(" "));
    }
    Ok(())
}

pub fn run(args: &InstallServiceArgs) -> anyhow::Result<()> {
    if args.name.is_empty()
        || !args
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_".contains(c))
    {
        bail!("--name '{}': letters, digits, '-' and '_' only", args.name);
    }
    let binary = match &args.binary {
        Some(b) => absolute(b, "--binary")?,
        None => std::env::current_exe().context("finding this binary")?,
    };
    let spec = UnitSpec {
        workdir: std::env::current_dir().context("the working directory")?,
        schedule: absolute(&args.schedule, "--schedule")?,
        robot: absolute(&args.robot, "--robot")?,
        driver: args.driver.name().to_string(),
        user: args.user.clone().unwrap_or_else(current_user),
        binary,
    };
    let text = unit_text(&spec);
    if args.print {
        print!("{text}");
        return Ok(());
    }
    let unit = format!("{}.service", args.name);
    let path = args.unit_dir.join(&unit);
    mbot_maps::files::write_atomically(&path, text.as_bytes())
        .with_context(|| format!("writing {} (as root?)", path.display()))?;
    println!("wrote {}", path.display());
    if args.no_start {
        println!("start it with: systemctl daemon-reload && systemctl enable --now {unit}");
        return Ok(());
    }
    systemctl(&["daemon-reload"])?;
    systemctl(&["enable", "--now", &unit])?;
    println!("{unit} enabled and started; `journalctl -u {unit} -f` follows its log");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_unit_grants_realtime_and_memory_locking_and_keeps_shared_memory() {
        let spec = UnitSpec {
            binary: "/opt/mbot/mbot".into(),
            workdir: "/opt/mbot".into(),
            schedule: "/opt/mbot/schedules/board.toml".into(),
            robot: "/opt/mbot/configs/robots/mbot-bbb.toml".into(),
            driver: "bbb".into(),
            user: "debian".into(),
        };
        let text = unit_text(&spec);
        for line in [
            "User=debian",
            "WorkingDirectory=/opt/mbot",
            "ExecStart=/opt/mbot/mbot daemon --schedule /opt/mbot/schedules/board.toml \
             --robot /opt/mbot/configs/robots/mbot-bbb.toml --driver bbb",
            "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK",
            "LimitRTPRIO=99",
            "LimitMEMLOCK=infinity",
            "RemoveIPC=no",
            "KillSignal=SIGINT",
            "Restart=on-failure",
            "WantedBy=multi-user.target",
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "no line '{line}' in\n{text}"
            );
        }
    }
}
