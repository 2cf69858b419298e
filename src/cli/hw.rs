//! `mbot hw check`: on the robot, whether every device the robot config names is there,
//! and (`--motion`) whether each motor and encoder agree on which way is forward.

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use mbot_drivers::bbb::gpio::CdevChips;
use mbot_drivers::bbb::i2c::LinuxI2cBuses;
use mbot_drivers::bbb::{BbbConfig, CheckReport, SysRoot};
use mbot_runtime::RobotConfig;
use serde_json::json;
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum HwCommand {
    /// Look for each device of the config's `[bbb]` section: found, or what is missing and
    /// where it was looked for. Changes nothing (no export, no line taken, no port opened).
    ///
    /// Example: `mbot hw check --robot configs/robots/mbot-bbb.toml`
    Check(CheckArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The robot config whose `[bbb]` section names the devices.
    #[arg(long, default_value = "configs/robots/mbot-bbb.toml")]
    pub robot: PathBuf,
    /// Look up every /sys and /dev path under this folder (a copy of a board's tree).
    #[arg(long, value_name = "DIR")]
    pub root: Option<PathBuf>,
    /// Print one JSON object: the layout, the kernel, and each device's path and result.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub motion: super::hw_motion::MotionArgs,
}

/// The `[bbb]` section of a robot config, or an error naming the file.
pub fn bbb_config(path: &std::path::Path) -> anyhow::Result<(RobotConfig, BbbConfig)> {
    let robot = super::load_robot(path)?;
    let Some(bbb) = BbbConfig::from_robot(&robot)? else {
        bail!(
            "{}: no [bbb] section: this robot config names no BeagleBone devices",
            path.display()
        );
    };
    Ok((robot, bbb))
}

/// Checks the board under `root` as the driver would find it.
pub fn check_board(bbb: &BbbConfig, root: &SysRoot) -> CheckReport {
    let mut chips = CdevChips::new(root.clone());
    let mut buses = LinuxI2cBuses { root: root.clone() };
    mbot_drivers::bbb::check(bbb, root, &mut chips, &mut buses)
}

pub fn run(cmd: &HwCommand) -> anyhow::Result<()> {
    let HwCommand::Check(args) = cmd;
    if args.motion.motion {
        return super::hw_motion::run(&args.motion, &args.robot, args.root.is_some());
    }
    let (robot, bbb) = bbb_config(&args.robot)?;
    let root = args.root.clone().map_or_else(SysRoot::real, SysRoot::at);
    let report = check_board(&bbb, &root);
    let missing = report.missing();
    if args.json {
        let list: Vec<_> = report
            .devices
            .iter()
            .map(|c| match &c.result {
                Ok(found) => {
                    json!({"device": c.device, "path": c.path, "ok": true, "found": found})
                }
                Err(missing) => {
                    json!({"device": c.device, "path": c.path, "ok": false, "missing": missing})
                }
            })
            .collect();
        let out = json!({
            "robot": robot.name,
            "layout": report.layout.name(),
            "kernel": report.kernel,
            "devices": list,
            "missing": missing,
        });
        println!("{out}");
    } else {
        let kernel = report.kernel.as_deref().unwrap_or("unknown");
        println!("kernel {kernel}: {} layout", report.layout.name());
        for c in &report.devices {
            match &c.result {
                Ok(found) => println!("ok       {:<22} {found}", c.device),
                Err(missing) => println!("MISSING  {:<22} {missing}", c.device),
            }
        }
    }
    if missing > 0 {
        return Err(anyhow::anyhow!(
            "{missing} of {} devices missing",
            report.devices.len()
        ))
        .context(format!("robot config {}", args.robot.display()));
    }
    Ok(())
}
