//! `mbot calibrate`: the seed's motor calibration. Sweeps the duty from -1 to 1 while the
//! robot spins in place, measures each wheel's loaded speed, fits the inverse motor map
//! (eq. 3) per wheel and direction, and writes it into the config `--out` names. On the
//! simulator the sweep runs in lockstep; on the robot (`--driver bbb`,
//! [`super::calibrate_board`]) in real time, after the motion self-test passed.

use anyhow::Context;
use clap::Args;
use mbot_actors::control::calibration::{fit_wheel, SweepPoint, WheelFit};
use mbot_actors::control::sweep::SweepPlan;
use mbot_runtime::config::WheelCalibration;
use mbot_runtime::topics;
use mbot_scenarios::harness::Scenario;
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// The robot config to calibrate.
    #[arg(long, default_value = "configs/robots/sim.toml")]
    pub robot: PathBuf,
    /// Where to write the calibrated config. Without it nothing is written: name the
    /// `--robot` file itself to update it in place.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, default_value = "schedules/calibrate.toml")]
    pub schedule: PathBuf,
    /// Where to write the picture of the fit.
    #[arg(long, default_value = "calibration.png")]
    pub plot: PathBuf,
    /// The simulator's seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The hardware to sweep: the simulator (`sim`), or the robot itself (`bbb`), which
    /// first runs the motion self-test and refuses while it fails.
    #[arg(long, default_value = "sim", value_parser = ["sim", "bbb"])]
    pub driver: String,
    /// Confirms that the robot stands on the floor with room to spin in place (`bbb`).
    #[arg(long)]
    pub yes: bool,
    /// Print the fit as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Wheel speeds below this count as standing (inside the deadband).
const MOVING_MPS: f64 = 0.01;

/// Each step's summed wheel speeds while it measured, on the sweep's own time: from the
/// first sample, which the first tick publishes.
pub struct SweepSums {
    pub plan: SweepPlan,
    sums: Vec<(f64, f64, u32)>,
    first_stamp_ns: Option<u64>,
}

impl SweepSums {
    pub fn new(plan: SweepPlan) -> Self {
        let steps = plan.duties.len();
        Self {
            plan,
            sums: vec![(0.0, 0.0, 0); steps],
            first_stamp_ns: None,
        }
    }

    /// Adds a wheel-speed sample; returns the sweep's time at it, in seconds.
    pub fn add(&mut self, stamp_ns: u64, left_mps: f64, right_mps: f64) -> f64 {
        let first = *self.first_stamp_ns.get_or_insert(stamp_ns);
        let t_s = stamp_ns.saturating_sub(first) as f64 * 1e-9;
        if let Some(step) = self.plan.at(t_s).filter(|st| st.measuring) {
            let acc = &mut self.sums[step.index];
            acc.0 += left_mps;
            acc.1 += right_mps;
            acc.2 += 1;
        }
        t_s
    }
}

pub fn sweep_plan(params: &toml::Table) -> SweepPlan {
    let get = |k: &str, d: f64| params.get(k).and_then(|v| v.as_float()).unwrap_or(d);
    SweepPlan {
        duties: mbot_actors::control::calibration::sweep_duties(get("duty_step", 0.05)),
        settle_s: get("settle_s", 1.0),
        measure_s: get("measure_s", 1.0),
    }
}

/// The sweep in lockstep on the simulator.
fn measure_sim(args: &CalibrateArgs) -> anyhow::Result<SweepSums> {
    let scenario = Scenario::load(&args.schedule, &args.robot, args.seed)?;
    let mut sweep = SweepSums::new(sweep_plan(&scenario.schedule.params_of("pwm_sweep")));
    let duration_s = sweep.plan.duration_s();
    let (bus, mut lockstep) = scenario.start()?;
    let speeds = bus.subscriber(topics::WHEEL_SPEEDS)?;
    let progress = super::progress::bar("duty sweep", duration_s.ceil() as u64, "s");
    while lockstep.clock().now_ns() as f64 * 1e-9 < duration_s {
        lockstep.step()?;
        progress.set_position(lockstep.clock().now_ns() / 1_000_000_000);
        while let Some(s) = speeds.receive()? {
            sweep.add(s.stamp_ns, f64::from(s.left_mps), f64::from(s.right_mps));
        }
    }
    lockstep.stop();
    progress.finish_and_clear();
    Ok(sweep)
}

pub fn run(args: &CalibrateArgs) -> anyhow::Result<()> {
    let sweep = match args.driver.as_str() {
        "bbb" => super::calibrate_board::measure(args)?,
        _ => measure_sim(args)?,
    };
    let (left, right) = sweep_points(&sweep);
    let fit_left = fit_wheel("left", &left, MOVING_MPS)?;
    let fit_right = fit_wheel("right", &right, MOVING_MPS)?;
    if let Some(out) = &args.out {
        write_calibration(
            &args.robot,
            out,
            &fit_left.calibration(),
            &fit_right.calibration(),
        )?;
    }
    plot(&args.plot, &left, &right, &fit_left, &fit_right)?;
    let written = args.out.as_ref().map(|o| o.display().to_string());
    if args.json {
        let wheel = |f: &WheelFit| {
            json!({
                "forward": { "slope": f.forward.slope, "intercept": f.forward.intercept, "rms_residual": f.forward.rms_residual, "points": f.forward.points },
                "reverse": { "slope": f.reverse.slope, "intercept": f.reverse.intercept, "rms_residual": f.reverse.rms_residual, "points": f.reverse.points },
            })
        };
        println!(
            "{}",
            json!({ "left": wheel(&fit_left), "right": wheel(&fit_right), "config": written, "plot": args.plot.display().to_string() })
        );
    } else {
        print_fits(args, &fit_left, &fit_right, written.as_deref());
    }
    Ok(())
}

/// Each wheel's mean speed at each duty of the sweep. The sweep drives the left wheel at
/// `duty` and the right at `-duty` (spinning in place).
fn sweep_points(sweep: &SweepSums) -> (Vec<SweepPoint>, Vec<SweepPoint>) {
    let mean = |i: usize, left: bool| {
        let (l, r, n) = sweep.sums[i];
        if n == 0 {
            0.0
        } else if left {
            l / f64::from(n)
        } else {
            r / f64::from(n)
        }
    };
    let duties = &sweep.plan.duties;
    let points = |sign: f64, left: bool| {
        (0..duties.len())
            .map(|i| SweepPoint {
                duty: sign * duties[i],
                speed_mps: mean(i, left),
            })
            .collect()
    };
    (points(1.0, true), points(-1.0, false))
}

fn print_fits(
    args: &CalibrateArgs,
    fit_left: &WheelFit,
    fit_right: &WheelFit,
    written: Option<&str>,
) {
    println!("duty = slope * speed + intercept, by least squares over the moving points");
    println!(
        "{:<6} {:<8} {:>8} {:>10} {:>13} {:>7}",
        "wheel", "dir", "slope", "intercept", "rms_residual", "points"
    );
    for (name, f) in [("left", fit_left), ("right", fit_right)] {
        for (dir, l) in [("forward", f.forward), ("reverse", f.reverse)] {
            println!(
                "{name:<6} {dir:<8} {:>8.4} {:>10.4} {:>13.5} {:>7}",
                l.slope, l.intercept, l.rms_residual, l.points
            );
        }
    }
    match written {
        Some(out) => println!("wrote the calibration to {out}"),
        None => println!(
            "wrote no config (--out names where the calibration goes; {} is unchanged)",
            args.robot.display()
        ),
    }
    println!("wrote the fit to {}", args.plot.display());
}

/// Replaces the four keys of `[motors.left]` and `[motors.right]` in the config's text,
/// keeping everything else (comments included), and writes it atomically.
fn write_calibration(
    from: &Path,
    to: &Path,
    left: &WheelCalibration,
    right: &WheelCalibration,
) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(from).with_context(|| format!("reading {}", from.display()))?;
    let mut text = set_table(&text, "motors.left", left);
    text = set_table(&text, "motors.right", right);
    // What we write must load back as a valid config.
    mbot_runtime::config::parse_toml::<mbot_runtime::RobotConfig>(to, &text)?;
    let tmp = to.with_extension("toml.partial");
    std::fs::write(&tmp, &text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, to).with_context(|| format!("replacing {}", to.display()))?;
    Ok(())
}

fn set_table(text: &str, table: &str, cal: &WheelCalibration) -> String {
    let values = [
        ("slope_fwd", cal.slope_fwd),
        ("intercept_fwd", cal.intercept_fwd),
        ("slope_rev", cal.slope_rev),
        ("intercept_rev", cal.intercept_rev),
    ];
    let body: String = values
        .iter()
        .map(|(k, v)| format!("{k} = {v:.5}\n"))
        .collect();
    let header = format!("[{table}]");
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    let mut found = false;
    while let Some(line) = lines.next() {
        if line.trim() == header {
            found = true;
            out.push_str(line);
            out.push('\n');
            out.push_str(&body);
            // Drop the table's old keys, keep what follows it.
            while let Some(next) = lines.peek() {
                let t = next.trim();
                if t.starts_with('[') {
                    break;
                }
                if !values
                    .iter()
                    .any(|(k, _)| t.split('=').next().is_some_and(|key| key.trim() == *k))
                {
                    out.push_str(next);
                    out.push('\n');
                }
                lines.next();
            }
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !found {
        out.push_str(&format!("\n{header}\n{body}"));
    }
    out
}

fn plot(
    path: &Path,
    left: &[SweepPoint],
    right: &[SweepPoint],
    fl: &WheelFit,
    fr: &WheelFit,
) -> anyhow::Result<()> {
    // Speed on x, duty on y, as the fitted map reads.
    let points: Vec<[f64; 2]> = left
        .iter()
        .chain(right)
        .map(|p| [p.speed_mps, p.duty])
        .collect();
    let extent = mbot_viz::Extent::around(points.iter().chain(&[[0.0, -1.0], [0.0, 1.0]]), 0.05)?;
    let mut canvas = mbot_viz::Canvas::new(extent, 800);
    canvas.line([extent.min_x, 0.0], [extent.max_x, 0.0], 1, mbot_viz::GREY);
    canvas.line([0.0, extent.min_y], [0.0, extent.max_y], 1, mbot_viz::GREY);
    for (pts, fit, colour) in [(left, fl, mbot_viz::BLUE), (right, fr, mbot_viz::RED)] {
        for p in pts {
            canvas.marker([p.speed_mps, p.duty], 5, colour);
        }
        for (line, sign) in [(fit.forward, 1.0), (fit.reverse, -1.0)] {
            let v_end = pts.iter().map(|p| p.speed_mps * sign).fold(0.0, f64::max) * sign;
            canvas.line(
                [0.0, line.intercept],
                [v_end, line.slope * v_end + line.intercept],
                1,
                colour,
            );
        }
    }
    canvas.save_png(path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_motor_tables_are_replaced_and_the_rest_kept() {
        let text = "name = \"m\"\n# keep me\n[motors.left]\nslope_fwd = 1.0\nintercept_fwd = 0.1\nslope_rev = 1.0\nintercept_rev = -0.1\n\n[wheel_pid]\nkp = 2.0\n";
        let cal = WheelCalibration {
            slope_fwd: 1.5,
            intercept_fwd: 0.05,
            slope_rev: 1.4,
            intercept_rev: -0.04,
        };
        let out = set_table(text, "motors.left", &cal);
        let out = set_table(&out, "motors.right", &cal);
        assert!(out.contains("# keep me") && out.contains("[wheel_pid]\nkp = 2.0"));
        let c: mbot_runtime::RobotConfig = toml::from_str(&out).unwrap();
        assert_eq!(c.motors.left, cal);
        assert_eq!(c.motors.right, cal);
        assert_eq!(out.matches("slope_fwd").count(), 2);
    }
}
