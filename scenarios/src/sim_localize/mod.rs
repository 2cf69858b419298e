//! Global localization from unknown start poses, trial after trial, in lockstep on the
//! simulator; each trial's truth is hidden from the localizer.

mod summary;
mod trial;

pub use summary::{summarize, trial_line, Summary, Trial};

use crate::error::{invalid, Context, Result};
use crate::localization_track::LocalizationTrack;
use crate::scoring::random_free_pose;
use mbot_actors::localization::Rng;
use mbot_drivers::sim::World;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use trial::{run_trial, TrialSetup};

/// The built-in worlds, with the map file each is the picture of.
pub const LOCALIZE_WORLDS: [(&str, &str); 4] = [
    ("arena", "configs/worlds/arena.yaml"),
    ("obstacles", "configs/worlds/obstacles.yaml"),
    ("maze", "configs/worlds/maze.yaml"),
    ("warehouse", "configs/worlds/warehouse.yaml"),
];

/// The header of the `trace` CSV: one row per localizer status or estimate.
const TRACE_HEADER: &str = "trial,t_s,state,particles,spread_m,spread_rad,mean_log_likelihood,relocalizations,x_m,y_m,theta_rad,wall_crossing_fraction,mean_x_m,mean_y_m,mean_theta_rad\n";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Particles over the free space, adaptive count, injection, tempering.
    FreeSpace,
    /// The seed team's: a uniform grid over the map's rectangle, four headings.
    Seed,
}

/// The method as the localizer's settings name it.
pub fn method_name(method: Method) -> &'static str {
    match method {
        Method::FreeSpace => "free_space",
        Method::Seed => "seed",
    }
}

#[derive(Debug, Clone)]
pub struct Params {
    pub world: Option<String>,
    /// A map_server YAML (+ PGM) of a connected indoor space: the world and the given map.
    pub world_file: Option<PathBuf>,
    pub trials: usize,
    pub seed: u64,
    pub method: Method,
    /// Also run the seed team's method on the same trials and report it beside.
    pub compare_seed: bool,
    /// The seed method's grid points per side (4 n^2 particles); None: its default.
    pub seed_grid_side: Option<usize>,
    /// Once converged, move the robot to a random pose; it must notice and converge again.
    pub kidnap: bool,
    pub schedule: PathBuf,
    pub robot: PathBuf,
    /// Write the localizer's state at every scan of every trial, beside the truth, as CSV.
    pub trace: Option<PathBuf>,
    /// The trial to draw (0 is the first).
    pub picture_trial: usize,
    /// That trial's pictures: PREFIX.png and PREFIX-error.png.
    pub picture_out: PathBuf,
}

impl Params {
    /// The methods run: the one asked for, and the seed's beside it when compared.
    pub fn methods(&self) -> Vec<Method> {
        let mut methods = vec![self.method];
        if self.compare_seed && self.method != Method::Seed {
            methods.push(Method::Seed);
        }
        methods
    }
}

/// What `mbot sim localize --json` prints (keys in the order printed).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub ambiguous_trials: usize,
    pub collisions: u64,
    pub kidnap_recovery_rate: Option<f64>,
    pub median_converge_s: Option<f64>,
    pub median_error_m: Option<f64>,
    pub p95_converge_s: Option<f64>,
    pub picture_trial: usize,
    pub pictures: Vec<String>,
    pub seed_method_success_rate: Option<f64>,
    pub seed_method_wrong_convergences: Option<u32>,
    pub success_rate: f64,
    pub trials: usize,
    pub wall_time_s: f64,
    pub world: String,
    pub wrong_convergences: u32,
}

/// A trial done, for progress: its method, number, start and outcome.
pub struct TrialDone<'a> {
    pub method: Method,
    pub index: usize,
    pub start: [f64; 3],
    pub trial: &'a Trial,
}

/// The world's `driver_read` parameter and the map the localizer is given.
fn world_and_map(params: &Params) -> Result<(String, String)> {
    match (&params.world, &params.world_file) {
        (Some(w), None) => {
            let Some((_, map)) = LOCALIZE_WORLDS.iter().find(|(n, _)| n == w) else {
                invalid!(
                    "no built-in world '{w}' (built in: {}); a map file goes with --world-file",
                    LOCALIZE_WORLDS.map(|(n, _)| n).join(", ")
                );
            };
            Ok((w.clone(), map.to_string()))
        }
        (None, Some(f)) => Ok((f.display().to_string(), f.display().to_string())),
        _ => invalid!("give --world NAME or --world-file YAML (--list prints the built-in worlds)"),
    }
}

/// A trial's start, and where the robot is kidnapped to (if it is).
type Plan = ([f64; 3], Option<[f64; 3]>);

/// Every trial's start, and where it is kidnapped to: drawn before any runs, so that each
/// method meets the same trials.
fn plan(params: &Params, world: &World) -> Result<Vec<Plan>> {
    let mut rng = Rng::new(params.seed);
    let mut plans = Vec::new();
    for _ in 0..params.trials {
        let start = random_free_pose(world, &mut rng, 0.2)?;
        let kidnap = if params.kidnap {
            Some(random_free_pose(world, &mut rng, 0.2)?)
        } else {
            None
        };
        plans.push((start, kidnap));
    }
    Ok(plans)
}

/// Runs the trials without telling anyone how far they are.
pub fn run(params: &Params) -> Result<Report> {
    run_observed(params, &mut |_| {})
}

/// Runs the trials, calling `on_trial` after each.
pub fn run_observed(params: &Params, on_trial: &mut dyn FnMut(&TrialDone)) -> Result<Report> {
    let (world_param, map) = world_and_map(params)?;
    if params.trials == 0 {
        invalid!("--trials must be at least 1");
    }
    if params.picture_trial >= params.trials {
        invalid!(
            "--picture-trial {}: there are {} trials, numbered from 0",
            params.picture_trial,
            params.trials
        );
    }
    // Read before the trials, so a bad map stops the run at once.
    let grid = crate::localize_log::load_map(Path::new(&map))?;
    let world = World::load(&world_param).with_context(|| format!("world '{world_param}'"))?;
    let plans = plan(params, &world)?;
    let wall = Instant::now();
    let mut results = Vec::new();
    let mut track = LocalizationTrack::default();
    let mut trace = params.trace.as_ref().map(|_| String::from(TRACE_HEADER));
    for (m, method) in params.methods().into_iter().enumerate() {
        let mut trials = Vec::new();
        for (i, &(start, kidnap)) in plans.iter().enumerate() {
            let seed = params.seed.wrapping_mul(1_000_003).wrapping_add(i as u64);
            let setup = TrialSetup {
                world_param: &world_param,
                map: &map,
                method,
                seed,
                index: i,
            };
            // The pictures show the method asked for, not the comparison's.
            let drawn = (m == 0 && i == params.picture_trial).then_some(&mut track);
            let trial = run_trial(params, &setup, start, kidnap, &mut trace, drawn)
                .with_context(|| format!("trial {i}"))?;
            on_trial(&TrialDone {
                method,
                index: i,
                start,
                trial: &trial,
            });
            trials.push(trial);
        }
        results.push(summarize(&trials, params.kidnap));
    }
    if let (Some(path), Some(csv)) = (&params.trace, &trace) {
        mbot_maps::files::write_atomically(path, csv.as_bytes())
            .with_context(|| format!("trace {}", path.display()))?;
    }
    let pictures = track.save(&grid, &params.picture_out)?;
    let name = params.world.clone().unwrap_or(world_param);
    Ok(report(
        params,
        &results,
        &pictures,
        name,
        wall.elapsed().as_secs_f64(),
    ))
}

fn report(
    params: &Params,
    results: &[Summary],
    pictures: &[PathBuf],
    world: String,
    wall_time_s: f64,
) -> Report {
    let ours = &results[0];
    let seed = results.get(1);
    Report {
        ambiguous_trials: ours.ambiguous_trials,
        collisions: ours.collisions,
        kidnap_recovery_rate: ours.recovery_rate,
        median_converge_s: ours.median_converge_s,
        median_error_m: ours.median_error_m,
        p95_converge_s: ours.p95_converge_s,
        picture_trial: params.picture_trial,
        pictures: pictures.iter().map(|p| p.display().to_string()).collect(),
        seed_method_success_rate: seed.map(|s| s.success_rate),
        seed_method_wrong_convergences: seed.map(|s| s.wrong_convergences),
        success_rate: ours.success_rate,
        trials: params.trials,
        wall_time_s,
        world,
        wrong_convergences: ours.wrong_convergences,
    }
}
