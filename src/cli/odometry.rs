//! `mbot odometry --log FILE`: arguments and printing of [`mbot_scenarios::odometry_log`].

use crate::cli::values;
use clap::Args;
use mbot_scenarios::odometry_log::{self, Params, Report, Stats};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct OdometryArgs {
    /// An LCM log with MBOT_ENCODERS, MBOT_IMU and TRUE_POSE (a leading $MBOT_DATA/ is expanded).
    #[arg(long)]
    pub log: PathBuf,
    /// Robot constants; the defaults are the 2017 staff robots': gear 34, 48 counts, 0.08 m
    /// wheels, and a 0.21 m wheelbase, the value with which the logs' own ODOMETRY is
    /// reproduced exactly (not the 0.15 m written down for that era).
    #[arg(long, default_value_t = 34.0, allow_hyphen_values = true, value_parser = values::positive)]
    pub gear_ratio: f64,
    #[arg(long, default_value_t = 48.0, allow_hyphen_values = true, value_parser = values::positive)]
    pub encoder_counts_per_rev: f64,
    #[arg(long, default_value_t = 0.08, allow_hyphen_values = true, value_parser = values::positive)]
    pub wheel_diameter_m: f64,
    #[arg(long, default_value_t = 0.21, allow_hyphen_values = true, value_parser = values::positive)]
    pub wheelbase_m: f64,
    /// Use this TRUE_POSE clock offset instead of estimating it.
    #[arg(long, allow_hyphen_values = true, value_parser = values::offset_seconds)]
    pub clock_offset_s: Option<f64>,
    /// Gyrodometry's threshold on the turn-rate difference (Algorithm 1).
    #[arg(long, default_value_t = 0.105, allow_hyphen_values = true, value_parser = values::positive)]
    pub gyro_threshold_radps: f64,
    /// One JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Where to write the picture of the paths (their error over time goes beside it, in
    /// NAME-error.png).
    #[arg(long, default_value = "odometry.png")]
    pub plot: PathBuf,
}

pub fn run(args: &OdometryArgs) -> anyhow::Result<()> {
    let report = odometry_log::run(&Params {
        log: args.log.clone(),
        gear_ratio: args.gear_ratio,
        encoder_counts_per_rev: args.encoder_counts_per_rev,
        wheel_diameter_m: args.wheel_diameter_m,
        wheelbase_m: args.wheelbase_m,
        clock_offset_s: args.clock_offset_s,
        gyro_threshold_radps: args.gyro_threshold_radps,
        plot: args.plot.clone(),
    })?;
    super::print_report(&report, args.json, |r| print_text(r, args.wheelbase_m))
}

fn print_text(r: &Report, wheelbase_m: f64) {
    let name = &r.reference;
    println!(
        "{}: {} encoder readings against {} {name} poses",
        r.log, r.encoder_messages, r.reference_messages
    );
    let offset = r.clock_offset_s;
    if let Some(fitted) = offset.fitted {
        let bound = offset
            .timesync_bound
            .map_or("none".to_string(), |t| format!("{t:+.3} s"));
        println!(
            "{name} clock offset: {:+.3} s (yaw-rate fit {fitted:+.3} s, TIMESYNC bound {bound})",
            offset.used
        );
    }
    if let Some(b) = r.fitted_wheelbase_m {
        println!(
            "effective wheelbase from the reference's turning: {b:.4} m (used {wheelbase_m:.4} m)"
        );
    }
    println!(
        "{:<14} {:>8} {:>9} {:>9} {:>10} {:>9} {:>11}",
        "estimate", "samples", "rmse_x_m", "rmse_y_m", "rmse_th_rd", "final_m", "final_th_rd"
    );
    let row = |name: &str, s: &Stats| {
        println!(
            "{:<14} {:>8} {:>9.4} {:>9.4} {:>10.4} {:>9.4} {:>11.4}",
            name,
            s.samples,
            s.rmse_x_m,
            s.rmse_y_m,
            s.rmse_theta_rad,
            s.final_xy_m,
            s.final_theta_rad
        )
    };
    row("odometry", &r.odometry);
    row("gyrodometry", &r.gyrodometry);
    row("gyro heading", &r.gyro_heading);
    if let Some(l) = &r.log_odometry {
        row("log odometry", l);
    }
    println!(
        "gyrodometry used the gyro on {} of {} steps",
        r.gyro_steps, r.encoder_messages
    );
    println!(
        "pictures: {} (blue {name}, orange odometry, green gyrodometry, red gyro heading, purple the log's odometry)",
        r.pictures.join(", ")
    );
}
