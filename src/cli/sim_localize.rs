//! `mbot sim localize`: global localization from unknown start poses, trial after trial, in
//! lockstep on the simulator; each trial's truth is hidden from the localizer.

use super::localize_pictures::LocalizationTrack;
use super::outputs::{RunWatch, CONVERGED_RGB, KIDNAPPED_RGB};
use super::scenario::Scenario;
use super::sim_localize_report::{summarize, trial_line, Trial};
use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use mbot_actors::localization::Rng;
use mbot_drivers::sim::World;
use mbot_runtime::msg::{LocalizationState, Pose2D};
use mbot_runtime::topics;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// The built-in worlds, with the map file each is the picture of.
pub const LOCALIZE_WORLDS: [(&str, &str); 3] = [
    ("arena", "configs/worlds/arena.yaml"),
    ("obstacles", "configs/worlds/obstacles.yaml"),
    ("maze", "configs/worlds/maze.yaml"),
];

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Particles over the free space, adaptive count, injection, tempering.
    FreeSpace,
    /// The seed team's: a uniform grid over the map's rectangle, four headings.
    Seed,
}

#[derive(Debug, Args)]
pub struct SimLocalizeArgs {
    #[arg(long, conflicts_with = "world_file")]
    pub world: Option<String>,
    /// A map_server YAML (+ PGM) of a connected indoor space: the world and the given map.
    #[arg(long)]
    pub world_file: Option<PathBuf>,
    #[arg(long)]
    pub list: bool,
    #[arg(long, default_value_t = 10)]
    pub trials: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, value_enum, default_value_t = MethodArg::FreeSpace)]
    pub method: MethodArg,
    /// Also run the seed team's method on the same trials and report it beside.
    #[arg(long)]
    pub compare_seed: bool,
    /// The seed method's grid points per side (4 n^2 particles; the seed's report handled
    /// 20000 at most, n = 70). Default: the count nearest ours.
    #[arg(long)]
    pub seed_grid_side: Option<usize>,
    /// Once converged, move the robot to a random pose; it must notice and converge again.
    #[arg(long)]
    pub kidnap: bool,
    #[arg(long, default_value = "schedules/localize.toml")]
    pub schedule: PathBuf,
    #[arg(long, default_value = "configs/robots/sim.toml")]
    pub robot: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// Print each trial's start pose and outcome as it finishes (to stderr).
    #[arg(long)]
    pub per_trial: bool,
    /// Write the localizer's state at every scan of every trial, beside the truth, as CSV.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// The trial to draw (0 is the first): the map with its true path and the estimate,
    /// and its error over time with the moment of convergence marked.
    #[arg(long, default_value_t = 0)]
    pub picture_trial: usize,
    /// Write that trial's pictures as PREFIX.png and PREFIX-error.png.
    #[arg(long, default_value = "sim-localize")]
    pub picture_out: PathBuf,
}

/// Within this of the truth counts as localized: 0.10 m and 0.10 rad, held for 10 s.
const POSITION_TOLERANCE_M: f64 = 0.10;
const HEADING_TOLERANCE_RAD: f64 = 0.10;
const HOLD_S: f64 = 10.0;
/// A trial must converge within this (and then hold).
const CONVERGE_WITHIN_S: f64 = 60.0;

/// A pose whose disc of `clearance_m` is free, drawn from `rng`.
fn random_free_pose(world: &World, rng: &mut Rng, clearance_m: f64) -> anyhow::Result<[f64; 3]> {
    let o = world.origin();
    let r = world.resolution_m();
    let (w, h) = (world.width() as f64 * r, world.height() as f64 * r);
    for _ in 0..100_000 {
        let (x, y) = (o[0] + rng.uniform() * w, o[1] + rng.uniform() * h);
        if !world.disc_overlaps(x, y, clearance_m) && inside_walls(world, x, y) {
            let theta = (rng.uniform() * 2.0 - 1.0) * std::f64::consts::PI;
            return Ok([x, y, theta]);
        }
    }
    bail!("no free pose found in the world")
}

/// Whether (x, y) is enclosed: a wall lies in each of the four directions.
fn inside_walls(world: &World, x: f64, y: f64) -> bool {
    let r = world.resolution_m();
    let reach = (world.width().max(world.height()) as f64) * r;
    [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
        .iter()
        .all(|(dx, dy)| {
            let mut d = 0.0;
            while d < reach {
                if world.is_occupied(x + dx * d, y + dy * d) {
                    return true;
                }
                d += r / 2.0;
            }
            false
        })
}

/// The method as the localizer's settings name it.
fn method_name(method: MethodArg) -> &'static str {
    match method {
        MethodArg::FreeSpace => "free_space",
        MethodArg::Seed => "seed",
    }
}

fn pose_error(estimate: [f64; 3], truth: [f64; 3]) -> (f64, f64) {
    (
        (estimate[0] - truth[0]).hypot(estimate[1] - truth[1]),
        mbot_runtime::geometry::wrap_angle(estimate[2] - truth[2]).abs(),
    )
}

/// What a trial runs in and with.
struct TrialSetup<'a> {
    world_param: &'a str,
    map: &'a str,
    method: MethodArg,
    seed: u64,
    index: usize,
}

/// Runs one trial from `start`; with `kidnap_to`, moves the robot there once localized.
/// With `track`, gathers what the trial's pictures show.
fn run_trial(
    args: &SimLocalizeArgs,
    setup: &TrialSetup,
    start: [f64; 3],
    kidnap_to: Option<[f64; 3]>,
    trace: &mut Option<String>,
    mut track: Option<&mut LocalizationTrack>,
) -> anyhow::Result<Trial> {
    let TrialSetup {
        world_param,
        map,
        method,
        seed,
        index: trial_index,
    } = *setup;
    let mut scenario = Scenario::load(&args.schedule, &args.robot, seed)?;
    scenario.set_param("driver_read", "world", world_param)?;
    let start_value = toml::Value::Array(start.iter().map(|&v| v.into()).collect());
    scenario.set_param("driver_read", "start_pose", start_value)?;
    scenario.set_param("global_localizer", "map", map)?;
    let mut settings = vec![format!("localizer.method=\"{}\"", method_name(method))];
    if let (MethodArg::Seed, Some(n)) = (method, args.seed_grid_side) {
        settings.push(format!("localizer.seed_grid_side={n}"));
    }
    scenario.apply_settings("global_localizer", &settings)?;
    let (bus, mut lockstep) = scenario.start()?;
    let truth_sub = bus.subscriber(topics::TRUE_POSE)?;
    let poses = bus.subscriber(topics::POSE)?;
    let status = bus.subscriber(topics::LOCALIZATION)?;
    let teleport = bus.publisher(topics::SIM_TELEPORT)?;
    let mut watch = RunWatch::new(&bus)?;

    let mut truth = start;
    // The truth over the run: an estimate is scored against the truth at its own stamp.
    let mut truths = mbot_actors::evaluation::Trajectory::default();
    let mut trial = Trial::default();
    // Start of the current run of estimates within tolerance, if any.
    let mut within_since: Option<f64> = None;
    let mut phase_start_s = 0.0;
    let mut kidnapped = false;
    let mut was_converged = false;
    let mut in_wrong = false;
    let total_s = CONVERGE_WITHIN_S + HOLD_S + if kidnap_to.is_some() { 80.0 } else { 0.0 };
    loop {
        let t_ns = lockstep.step()?;
        let t = t_ns as f64 * 1e-9;
        watch.poll()?;
        while let Some(p) = truth_sub.receive()? {
            truth = [p.x_m, p.y_m, p.theta_rad];
            truths.push(p.stamp_ns as f64 * 1e-9, truth);
        }
        while let Some(s) = status.receive()? {
            was_converged = s.state() == Some(LocalizationState::Converged);
            trial.ended_ambiguous = s.state() == Some(LocalizationState::Ambiguous);
            if let Some(track) = track.as_deref_mut() {
                let t_s = s.stamp_ns as f64 * 1e-9;
                let at = truths.at(t_s).unwrap_or(truth);
                let mean = s.mean_pose.map(f64::from);
                let (e_m, e_rad) = pose_error(mean, at);
                track.search_errors.push([t_s, e_m, e_rad]);
            }
            if let Some(out) = trace.as_mut() {
                let at = truths.at(s.stamp_ns as f64 * 1e-9).unwrap_or(truth);
                out.push_str(&format!(
                    "{trial_index},{:.3},{},{},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}\n",
                    s.stamp_ns as f64 * 1e-9,
                    s.state().map_or("?", LocalizationState::as_str),
                    s.particles,
                    s.spread_m,
                    s.spread_rad,
                    s.mean_log_likelihood,
                    s.relocalizations,
                    at[0],
                    at[1],
                    at[2],
                    s.wall_crossing_fraction,
                    s.mean_pose[0],
                    s.mean_pose[1],
                    s.mean_pose[2]
                ));
            }
        }
        while let Some(p) = poses.receive()? {
            let at = truths.at(p.stamp_ns as f64 * 1e-9).unwrap_or(truth);
            let (e_m, e_rad) = pose_error([p.x_m, p.y_m, p.theta_rad], at);
            if let Some(out) = trace.as_mut() {
                out.push_str(&format!(
                    "{trial_index},{:.3},estimate,,,,,,{:.4},{:.4},{:.4},,,,\n",
                    p.stamp_ns as f64 * 1e-9,
                    p.x_m,
                    p.y_m,
                    p.theta_rad
                ));
            }
            trial.final_error_m = e_m;
            if let Some(track) = track.as_deref_mut() {
                let t_s = p.stamp_ns as f64 * 1e-9;
                track.estimate.push(t_s, [p.x_m, p.y_m, p.theta_rad]);
                track.estimate_errors.push([t_s, e_m, e_rad]);
            }
            let ok = e_m <= POSITION_TOLERANCE_M && e_rad <= HEADING_TOLERANCE_RAD;
            // A converged estimate far off: counted once per run of such estimates.
            // (After a kidnapping the old track is wrong by construction: not counted.)
            let wrong = was_converged && !kidnapped && e_m > 3.0 * POSITION_TOLERANCE_M;
            if wrong && !in_wrong {
                trial.wrong_convergences += 1;
            }
            in_wrong = wrong;
            within_since = match (ok, within_since) {
                (true, None) => Some(t),
                (true, since) => since,
                (false, _) => None,
            };
        }
        let held = within_since.is_some_and(|since| t - since >= HOLD_S);
        if held && !kidnapped {
            let since = within_since.unwrap_or(t);
            if since - phase_start_s <= CONVERGE_WITHIN_S {
                trial.converged_s = Some(since - phase_start_s);
                if let Some(track) = track.as_deref_mut() {
                    track.marks.push((since, CONVERGED_RGB));
                }
            }
            let Some(to) = kidnap_to else { break };
            if let Some(track) = track.as_deref_mut() {
                track.marks.push((t, KIDNAPPED_RGB));
            }
            teleport.publish(&Pose2D {
                stamp_ns: t_ns,
                x_m: to[0],
                y_m: to[1],
                theta_rad: to[2],
                utime_ref_ns: t_ns,
            })?;
            kidnapped = true;
            within_since = None;
            phase_start_s = t;
            continue;
        }
        if held && kidnapped {
            let since = within_since.unwrap_or(t);
            if since - phase_start_s <= CONVERGE_WITHIN_S {
                trial.recovered_s = Some(since - phase_start_s);
                if let Some(track) = track.as_deref_mut() {
                    track.marks.push((since, CONVERGED_RGB));
                }
            }
            break;
        }
        if t - phase_start_s > CONVERGE_WITHIN_S + HOLD_S || t > total_s {
            break;
        }
    }
    lockstep.stop();
    trial.collisions = watch.collisions;
    if let Some(track) = track {
        track.truth = truths;
    }
    Ok(trial)
}

pub fn run(args: &SimLocalizeArgs) -> anyhow::Result<()> {
    if args.list {
        for (w, _) in LOCALIZE_WORLDS {
            println!("{w}");
        }
        return Ok(());
    }
    let (world_param, map) = match (&args.world, &args.world_file) {
        (Some(w), None) => {
            let Some((_, map)) = LOCALIZE_WORLDS.iter().find(|(n, _)| n == w) else {
                bail!(
                    "no built-in world '{w}' (built in: arena, obstacles, maze); a map file goes with --world-file"
                );
            };
            (w.clone(), map.to_string())
        }
        (None, Some(f)) => (f.display().to_string(), f.display().to_string()),
        _ => bail!("give --world NAME or --world-file YAML (--list prints the built-in worlds)"),
    };
    if args.trials == 0 {
        bail!("--trials must be at least 1");
    }
    if args.picture_trial >= args.trials {
        bail!(
            "--picture-trial {}: there are {} trials, numbered from 0",
            args.picture_trial,
            args.trials
        );
    }
    // Read before the trials, so a bad map stops the run at once.
    let grid = super::localize::load_map(std::path::Path::new(&map))?;
    let world = World::load(&world_param).with_context(|| format!("world '{world_param}'"))?;
    let mut rng = Rng::new(args.seed);
    let mut plans = Vec::new();
    for _ in 0..args.trials {
        let start = random_free_pose(&world, &mut rng, 0.2)?;
        let kidnap = if args.kidnap {
            Some(random_free_pose(&world, &mut rng, 0.2)?)
        } else {
            None
        };
        plans.push((start, kidnap));
    }
    let wall = Instant::now();
    let mut methods = vec![args.method];
    if args.compare_seed && args.method != MethodArg::Seed {
        methods.push(MethodArg::Seed);
    }
    let mut results = Vec::new();
    let mut track = LocalizationTrack::default();
    let progress = super::progress::bar("trials", (methods.len() * plans.len()) as u64, "trials");
    let mut trace = args.trace.as_ref().map(|_| {
        String::from("trial,t_s,state,particles,spread_m,spread_rad,mean_log_likelihood,relocalizations,x_m,y_m,theta_rad,wall_crossing_fraction,mean_x_m,mean_y_m,mean_theta_rad\n")
    });
    for (m, &method) in methods.iter().enumerate() {
        let mut trials = Vec::new();
        progress.set_message(format!("{} trials", method_name(method)));
        for (i, &(start, kidnap)) in plans.iter().enumerate() {
            let seed = args.seed.wrapping_mul(1_000_003).wrapping_add(i as u64);
            let setup = TrialSetup {
                world_param: &world_param,
                map: &map,
                method,
                seed,
                index: i,
            };
            // The pictures show the method asked for, not the comparison's.
            let drawn = (m == 0 && i == args.picture_trial).then_some(&mut track);
            let trial = run_trial(args, &setup, start, kidnap, &mut trace, drawn)
                .with_context(|| format!("trial {i}"))?;
            if args.per_trial {
                progress
                    .suspend(|| eprintln!("{}", trial_line(i, start, &trial, kidnap.is_some())));
            }
            progress.inc(1);
            trials.push(trial);
        }
        results.push(summarize(&trials, args.kidnap));
    }
    progress.finish_and_clear();
    if let (Some(path), Some(csv)) = (&args.trace, &trace) {
        mbot_actors::mapping::files::write_atomically(path, csv.as_bytes())
            .with_context(|| format!("trace {}", path.display()))?;
    }
    let pictures: Vec<String> = track
        .save(&grid, &args.picture_out)?
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let wall_s = wall.elapsed().as_secs_f64();
    let ours = &results[0];
    let seed_rate = results.get(1).map(|s| s.success_rate);
    let name = args.world.clone().unwrap_or_else(|| world_param.clone());
    if args.json {
        println!(
            "{}",
            json!({
                "world": name,
                "trials": args.trials,
                "success_rate": ours.success_rate,
                "median_converge_s": ours.median_converge_s,
                "p95_converge_s": ours.p95_converge_s,
                "median_error_m": ours.median_error_m,
                "wrong_convergences": ours.wrong_convergences,
                "collisions": ours.collisions,
                "ambiguous_trials": ours.ambiguous_trials,
                "seed_method_success_rate": seed_rate,
                "seed_method_wrong_convergences": results.get(1).map(|s| s.wrong_convergences),
                "kidnap_recovery_rate": ours.recovery_rate,
                "wall_time_s": wall_s,
                "picture_trial": args.picture_trial,
                "pictures": pictures,
            })
        );
    } else {
        println!("{name}: {} trials", args.trials);
        println!(
            "success {:.0}%, converged in median {} s (p95 {} s), median error {} m",
            ours.success_rate * 100.0,
            ours.median_converge_s
                .map_or("-".into(), |v| format!("{v:.1}")),
            ours.p95_converge_s
                .map_or("-".into(), |v| format!("{v:.1}")),
            ours.median_error_m
                .map_or("-".into(), |v| format!("{v:.3}"))
        );
        println!(
            "wrong convergences {}, collisions {}, ended ambiguous {}",
            ours.wrong_convergences, ours.collisions, ours.ambiguous_trials
        );
        if let Some(r) = ours.recovery_rate {
            println!("kidnapped robot recovered in {:.0}% of trials", r * 100.0);
        }
        if let Some(seed) = results.get(1) {
            println!(
                "the seed's method on the same trials: success {:.0}%, wrong convergences {}",
                seed.success_rate * 100.0,
                seed.wrong_convergences
            );
        }
        println!(
            "trial {}'s pictures: {} (blue truth, red estimate, grey the particles' mean; green when it converged{})",
            args.picture_trial,
            pictures.join(", "),
            if args.kidnap { ", black when kidnapped" } else { "" }
        );
        println!("wall time {wall_s:.1} s");
    }
    Ok(())
}
