//! `mbot hw check`: on the robot, whether every device the robot config names is there.

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use mbot_runtime::RobotConfig;
use serde_json::json;
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum HwCommand {
    /// Look for each device of the config's `[bbb]` section: found, or what is missing and
    /// where it was looked for. Changes nothing (no export, no line taken, no port opened).
    Check(CheckArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    #[arg(long, default_value = "configs/robots/mbot-bbb.toml")]
    pub robot: PathBuf,
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: &HwCommand) -> anyhow::Result<()> {
    let HwCommand::Check(args) = cmd;
    let robot = RobotConfig::load(&args.robot)?;
    let Some(bbb) = robot.bbb.as_ref() else {
        bail!(
            "{}: no [bbb] section: this robot config names no BeagleBone devices",
            args.robot.display()
        );
    };
    let checks = mbot_drivers::bbb::check(bbb);
    let missing = checks.iter().filter(|c| c.result.is_err()).count();
    if args.json {
        let list: Vec<_> = checks
            .iter()
            .map(|c| match &c.result {
                Ok(found) => json!({"device": c.device, "ok": true, "found": found}),
                Err(missing) => json!({"device": c.device, "ok": false, "missing": missing}),
            })
            .collect();
        println!(
            "{}",
            json!({"robot": robot.name, "devices": list, "missing": missing})
        );
    } else {
        for c in &checks {
            match &c.result {
                Ok(found) => println!("ok       {:<22} {found}", c.device),
                Err(missing) => println!("MISSING  {:<22} {missing}", c.device),
            }
        }
    }
    if missing > 0 {
        return Err(anyhow::anyhow!(
            "{missing} of {} devices missing",
            checks.len()
        ))
        .context(format!("robot config {}", args.robot.display()));
    }
    Ok(())
}
