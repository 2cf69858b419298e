//! `mbot odometry --log FILE`: odometry and gyrodometry recomputed from a log's encoders and
//! IMU, compared with the log's own odometry and with motion-capture ground truth.

use super::outputs::{self, error_picture_path, save_error_plot, ErrorTrack};
use anyhow::{bail, Context};
use clap::Args;
use mbot_actors::evaluation::{
    compare, errors_over_time, estimate_clock_offset, ErrorStats, Trajectory,
};
use mbot_actors::odometry::{Heading, HeadingFusion, Odometry};
use mbot_drivers::lcm_log::{resolve_log_path, LogSource, Message};
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct OdometryArgs {
    /// An LCM log with MBOT_ENCODERS, MBOT_IMU and TRUE_POSE (a leading $MBOT_DATA/ is expanded).
    #[arg(long)]
    pub log: PathBuf,
    /// Robot constants; the defaults are the 2017 staff robots': gear 34, 48 counts, 0.08 m
    /// wheels, and a 0.21 m wheelbase, the value with which the logs' own ODOMETRY is
    /// reproduced exactly (not the 0.15 m written down for that era).
    #[arg(long, default_value_t = 34.0)]
    pub gear_ratio: f64,
    #[arg(long, default_value_t = 48.0)]
    pub encoder_counts_per_rev: f64,
    #[arg(long, default_value_t = 0.08)]
    pub wheel_diameter_m: f64,
    #[arg(long, default_value_t = 0.21)]
    pub wheelbase_m: f64,
    /// Use this TRUE_POSE clock offset instead of estimating it.
    #[arg(long)]
    pub clock_offset_s: Option<f64>,
    /// Gyrodometry's threshold on the turn-rate difference (Algorithm 1).
    #[arg(long, default_value_t = 0.105)]
    pub gyro_threshold_radps: f64,
    /// One JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Where to write the picture of the paths (their error over time goes beside it, in
    /// NAME-error.png).
    #[arg(long, default_value = "odometry.png")]
    pub plot: PathBuf,
}

/// Everything the log gives, on the clocks it was stamped with (seconds).
#[derive(Default)]
struct LogTracks {
    encoders: Vec<(f64, i32, i32)>,
    imu_yaw: Vec<(f64, f64)>,
    odometry: Trajectory,
    truth: Trajectory,
    /// (logger time, robot time) of each MBOT_TIMESYNC.
    timesync: Vec<(f64, f64)>,
}

fn read_tracks(source: &LogSource) -> LogTracks {
    let mut t = LogTracks::default();
    for m in source.iter() {
        let own_s = m.message.utime() as f64 * 1e-6;
        match (m.channel, m.message) {
            ("MBOT_ENCODERS", Message::Encoder(e)) => {
                t.encoders
                    .push((own_s, i32::from(e.left_delta), i32::from(e.right_delta)))
            }
            ("MBOT_IMU", Message::Imu(imu)) => t.imu_yaw.push((own_s, f64::from(imu.tb_angles[2]))),
            ("ODOMETRY", Message::Pose(p)) => t
                .odometry
                .push(own_s, [p.x.into(), p.y.into(), p.theta.into()]),
            ("TRUE_POSE", Message::Pose(p)) => t
                .truth
                .push(own_s, [p.x.into(), p.y.into(), p.theta.into()]),
            ("MBOT_TIMESYNC", Message::Timestamp(robot_us)) => t
                .timesync
                .push((m.utime_us as f64 * 1e-6, robot_us as f64 * 1e-6)),
            _ => {}
        }
    }
    t
}

/// Replays the encoders (and the gyro, unless `heading` is wheels) through our odometry.
/// Returns the trajectory and how many steps took the gyro's heading over the wheels'.
fn recompute(tracks: &LogTracks, args: &OdometryArgs, heading: Heading) -> (Trajectory, u64) {
    let meters_per_tick = core::f64::consts::PI * args.wheel_diameter_m
        / (args.gear_ratio * args.encoder_counts_per_rev);
    let mut odometry = Odometry::new(meters_per_tick, args.wheelbase_m);
    let mut fusion = HeadingFusion::new(heading, args.gyro_threshold_radps);
    let mut out = Trajectory::default();
    let mut imu = tracks.imu_yaw.iter().peekable();
    let mut yaw = None;
    for &(t, left, right) in &tracks.encoders {
        while let Some(&&(ti, y)) = imu.peek() {
            if ti > t {
                break;
            }
            yaw = Some(y);
            imu.next();
        }
        let (_, dtheta_odo) = odometry.arc(left, right);
        let dtheta = fusion.dtheta(t, dtheta_odo, yaw, left == 0 && right == 0);
        odometry.update_with_heading(left, right, Some(dtheta));
        out.push(t, [odometry.x_m, odometry.y_m, odometry.theta_rad]);
    }
    (out, fusion.gyrodometry.gyro_steps)
}

fn stats_json(s: &ErrorStats) -> serde_json::Value {
    json!({
        "samples": s.samples,
        "rmse_x_m": s.rmse_x_m,
        "rmse_y_m": s.rmse_y_m,
        "rmse_xy_m": s.rmse_xy_m,
        "rmse_theta_rad": s.rmse_theta_rad,
        "max_xy_m": s.max_xy_m,
        "final_xy_m": s.final_xy_m,
        "final_theta_rad": s.final_theta_rad,
    })
}

/// The wheelbase that makes the wheels' total heading change equal the reference's: what the
/// robot's effective track width was on that floor.
fn fitted_wheelbase(
    tracks: &LogTracks,
    reference: &Trajectory,
    meters_per_tick: f64,
) -> Option<f64> {
    let ticks: i64 = tracks
        .encoders
        .iter()
        .map(|&(_, l, r)| i64::from(r - l))
        .sum();
    let turned: f64 = reference
        .poses
        .windows(2)
        .map(|w| mbot_runtime::geometry::wrap_angle(w[1][2] - w[0][2]))
        .sum();
    (turned.abs() > 0.5).then(|| ticks as f64 * meters_per_tick / turned)
}

pub fn run(args: &OdometryArgs) -> anyhow::Result<()> {
    let path = resolve_log_path(&args.log);
    let source = LogSource::open(&path).with_context(|| format!("reading {}", path.display()))?;
    let tracks = read_tracks(&source);
    if tracks.encoders.len() < 2 {
        bail!(
            "{}: no MBOT_ENCODERS messages to recompute odometry from",
            path.display()
        );
    }
    let (odometry, _) = recompute(&tracks, args, Heading::Wheels);
    let (gyrodometry, gyro_steps) = recompute(&tracks, args, Heading::Gyrodometry);
    let (gyro_heading, _) = recompute(&tracks, args, Heading::Gyro);
    let meters_per_tick = core::f64::consts::PI * args.wheel_diameter_m
        / (args.gear_ratio * args.encoder_counts_per_rev);

    // The reference is the ground truth where the log has it, else the log's own odometry.
    let (reference_name, reference, offset, fitted, timesync) = if tracks.truth.len() > 1 {
        // TRUE_POSE is stamped by the motion-capture clock. The yaw-rate fit finds the
        // offset to the robot's clock; MBOT_TIMESYNC gives a bound (its least delay).
        let fitted = estimate_clock_offset(&odometry, &tracks.truth, 1.0, 0.005)
            .context("cannot align the ground truth's clock: too little overlap")?;
        let timesync = tracks
            .timesync
            .iter()
            .map(|&(logger, robot)| robot - logger)
            .fold(f64::NEG_INFINITY, f64::max);
        let offset = args.clock_offset_s.unwrap_or(fitted);
        (
            "TRUE_POSE",
            tracks.truth.shifted(offset),
            offset,
            Some(fitted),
            timesync.is_finite().then_some(timesync),
        )
    } else if tracks.odometry.len() > 1 {
        ("ODOMETRY", tracks.odometry.clone(), 0.0, None, None)
    } else {
        bail!(
            "{}: neither TRUE_POSE nor ODOMETRY to compare with",
            path.display()
        );
    };

    let start = reference
        .span_s()
        .map(|(a, _)| a)
        .unwrap_or(0.0)
        .max(odometry.t_s[0]);
    let start_pose = reference
        .at(start)
        .context("no reference pose at the start")?;
    let evaluate = |estimate: &Trajectory| -> anyhow::Result<(Trajectory, ErrorStats)> {
        let aligned = estimate
            .aligned_to(start, start_pose)
            .context("estimate does not cover the start")?;
        let stats = compare(&aligned, &reference).context("no overlap with the reference")?;
        Ok((aligned, stats))
    };
    let (odometry_aligned, ours) = evaluate(&odometry)?;
    let (gyrodometry_aligned, gyro) = evaluate(&gyrodometry)?;
    let (gyro_heading_aligned, gyro_fused) = evaluate(&gyro_heading)?;
    let logged_aligned = if reference_name == "TRUE_POSE" && tracks.odometry.len() > 1 {
        Some(evaluate(&tracks.odometry)?)
    } else {
        None
    };
    let logged = logged_aligned.as_ref().map(|(_, s)| *s);
    let wheelbase_fit = fitted_wheelbase(&tracks, &reference, meters_per_tick);

    let mut estimates = vec![
        ("odometry", &odometry_aligned, outputs::ODOMETRY_RGB),
        ("gyrodometry", &gyrodometry_aligned, outputs::REFERENCE_RGB),
        ("gyro heading", &gyro_heading_aligned, outputs::ESTIMATE_RGB),
    ];
    if let Some((aligned, _)) = &logged_aligned {
        estimates.push(("log odometry", aligned, outputs::COURSE_RGB));
    }
    let pictures = save_pictures(&args.plot, &reference, &estimates, start)?;

    if args.json {
        let report = json!({
            "log": path.display().to_string(),
            "reference": reference_name,
            "duration_s": source.duration_ns() as f64 * 1e-9,
            "encoder_messages": tracks.encoders.len(),
            "reference_messages": reference.len(),
            "clock_offset_s": { "used": offset, "fitted": fitted, "timesync_bound": timesync },
            "fitted_wheelbase_m": wheelbase_fit,
            "odometry": stats_json(&ours),
            "gyrodometry": stats_json(&gyro),
            "gyro_steps": gyro_steps,
            "gyro_heading": stats_json(&gyro_fused),
            "log_odometry": logged.as_ref().map(stats_json),
            "pictures": pictures,
        });
        println!("{report}");
        return Ok(());
    }
    println!(
        "{}: {} encoder readings against {} {} poses",
        path.display(),
        tracks.encoders.len(),
        reference.len(),
        reference_name
    );
    if let Some(fitted) = fitted {
        let bound = timesync.map_or("none".to_string(), |t| format!("{t:+.3} s"));
        println!("{reference_name} clock offset: {offset:+.3} s (yaw-rate fit {fitted:+.3} s, TIMESYNC bound {bound})");
    }
    if let Some(b) = wheelbase_fit {
        println!(
            "effective wheelbase from the reference's turning: {b:.4} m (used {:.4} m)",
            args.wheelbase_m
        );
    }
    println!(
        "{:<14} {:>8} {:>9} {:>9} {:>10} {:>9} {:>11}",
        "estimate", "samples", "rmse_x_m", "rmse_y_m", "rmse_th_rd", "final_m", "final_th_rd"
    );
    let row = |name: &str, s: &ErrorStats| {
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
    row("odometry", &ours);
    row("gyrodometry", &gyro);
    row("gyro heading", &gyro_fused);
    if let Some(l) = &logged {
        row("log odometry", l);
    }
    println!(
        "gyrodometry used the gyro on {gyro_steps} of {} steps",
        tracks.encoders.len()
    );
    println!(
        "pictures: {} (blue {reference_name}, orange odometry, green gyrodometry, red gyro heading, purple the log's odometry)",
        pictures.join(", ")
    );
    Ok(())
}

/// Writes the paths in the plane to `plot`, the reference in blue under the estimates, and
/// their errors against it over time (seconds from `start_s`) beside it; returns the paths.
fn save_pictures(
    plot: &Path,
    reference: &Trajectory,
    estimates: &[(&str, &Trajectory, [u8; 3])],
    start_s: f64,
) -> anyhow::Result<Vec<String>> {
    let paths: Vec<(Vec<[f64; 2]>, [u8; 3])> =
        std::iter::once((reference.xy(), outputs::TRUTH_RGB))
            .chain(estimates.iter().map(|&(_, t, rgb)| (t.xy(), rgb)))
            .collect();
    let extent = mbot_viz::Extent::around(paths.iter().flat_map(|(p, _)| p), 0.2)?;
    let mut canvas = mbot_viz::Canvas::new(extent, 800);
    for (points, rgb) in &paths {
        canvas.polyline(points, 1, (*rgb).into());
    }
    canvas.save_png(plot)?;

    let rows: Vec<Vec<[f64; 3]>> = estimates
        .iter()
        .map(|&(_, t, _)| {
            errors_over_time(t, reference, f64::INFINITY)
                .into_iter()
                .map(|r| [r[0] - start_s, r[1], r[2]])
                .collect()
        })
        .collect();
    let tracks: Vec<ErrorTrack> = estimates
        .iter()
        .zip(&rows)
        .map(|(&(name, _, rgb), rows)| ErrorTrack { name, rows, rgb })
        .collect();
    let error_png = error_picture_path(plot);
    save_error_plot(&error_png, &tracks, &[])?;
    Ok(vec![
        plot.display().to_string(),
        error_png.display().to_string(),
    ])
}
