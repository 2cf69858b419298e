//! `mbot localize --log FILE --map FILE`: arguments and printing of
//! [`mbot_scenarios::localize_log`].
//! Without `--log`, `mbot localize` asks a running daemon's localizer to start over (see
//! [`super::command`]).

use crate::cli::values;
use clap::{Args, ValueEnum};
use mbot_actors::localization::GlobalMethod;
use mbot_scenarios::localize_log::{self, Params, Report};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// The seed's: a grid over the bounding rectangle, four headings, plain MCL.
    Seed,
    /// Stratified over the free space, with tempering, KLD, injection and relocalization.
    FreeSpace,
}

#[derive(Debug, Args)]
pub struct LocalizeArgs {
    /// An LCM log with LIDAR and ODOMETRY (and TRUE_POSE to score against); a leading
    /// $MBOT_DATA/ is expanded. Without it, the running daemon's localizer starts over.
    #[arg(long, requires = "map")]
    pub log: Option<PathBuf>,
    /// The map: a map_server YAML (.yaml, .yml) with its image, or a course `.map` grid.
    #[arg(long, requires = "log")]
    pub map: Option<PathBuf>,
    /// Without --log: the robot whose localizer starts over (default: the only robot with a
    /// running daemon).
    #[arg(long = "robot-name", visible_alias = "robot", conflicts_with = "log")]
    pub robot_name: Option<String>,
    /// Without --log: give up when the robot has not answered within this long.
    #[arg(long, default_value_t = 3.0, conflicts_with = "log", allow_hyphen_values = true, value_parser = values::seconds)]
    pub timeout_s: f64,
    /// Reach the robot through its bridge (without --log).
    #[command(flatten)]
    pub zenoh: super::attach::ZenohArgs,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, value_enum, default_value_t = MethodArg::FreeSpace)]
    pub method: MethodArg,
    /// Global localization settings as TOML (the keys of `GlobalConfig`); --method wins.
    #[arg(long, requires = "log")]
    pub config: Option<PathBuf>,
    /// When each beam was taken: `auto` (spread over the scan period when the recorded
    /// times span under 1% of it), `recorded`, or `spread`.
    #[arg(long, default_value = "auto")]
    pub scan_times: String,
    #[arg(long, requires = "log")]
    pub json: bool,
    /// Write the localizer's state at every scan, beside TRUE_POSE, as CSV.
    #[arg(long, requires = "log")]
    pub trace: Option<PathBuf>,
    /// Write the map with the true path and the estimate as PREFIX.png, and the error over
    /// time (where the log has TRUE_POSE) as PREFIX-error.png.
    #[arg(long, default_value = "localize")]
    pub picture_out: PathBuf,
}

pub fn run(args: &LocalizeArgs) -> anyhow::Result<()> {
    let (Some(log), Some(map)) = (&args.log, &args.map) else {
        return super::command::localize(&super::command::TargetArgs {
            robot_name: args.robot_name.clone(),
            timeout_s: args.timeout_s,
            zenoh: args.zenoh.clone(),
        });
    };
    let report = localize_log::run(&Params {
        log: log.clone(),
        map: map.clone(),
        seed: args.seed,
        method: match args.method {
            MethodArg::Seed => GlobalMethod::Seed,
            MethodArg::FreeSpace => GlobalMethod::FreeSpace,
        },
        config: args.config.clone(),
        scan_times: args.scan_times.clone(),
        trace: args.trace.clone(),
        picture_out: args.picture_out.clone(),
    })?;
    super::print_report(&report, args.json, print_text)
}

fn print_text(r: &Report) {
    println!(
        "{}: {} scans{}; map {}: {:.2} m^2 free, {} particles ({})",
        r.log,
        r.scans,
        if r.standing {
            ", the robot stands still"
        } else {
            ""
        },
        r.map,
        r.free_area_m2,
        r.initial_particles,
        r.method
    );
    match (r.scans_to_converge, r.time_s) {
        (Some(scans), Some(t)) => println!(
            "converged after {scans} scans, {t:.2} s into the log, at ({:.3}, {:.3}, {:.3})",
            r.x, r.y, r.theta
        ),
        _ => println!(
            "did not converge; last estimate ({:.3}, {:.3}, {:.3}), spread {:.3} m {:.3} rad",
            r.x, r.y, r.theta, r.last_spread.0, r.last_spread.1
        ),
    }
    match (r.error_m, r.error_theta) {
        (Some(m), Some(rad)) => println!("error against TRUE_POSE: {m:.3} m, {rad:.3} rad"),
        _ => println!("no TRUE_POSE at that time to score against"),
    }
    if let (Some(m), Some(rad)) = (r.final_error_m, r.final_error_theta) {
        println!(
            "at the last scan: {}, {} particles, error {m:.3} m, {rad:.3} rad; {} relocalizations",
            if r.final_converged {
                "converged"
            } else {
                "not converged"
            },
            r.final_particles,
            r.relocalizations
        );
    }
    println!(
        "pictures: {} (blue truth, red estimate; grey the particles' mean, green when it converged)",
        r.pictures.join(", ")
    );
    println!("{:.2} s of computing", r.wall_s);
}
