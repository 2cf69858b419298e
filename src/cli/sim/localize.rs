//! `mbot sim localize`: arguments, progress and printing of [`mbot_scenarios::sim_localize`].

use crate::cli::values;
use clap::{Args, ValueEnum};
use mbot_scenarios::sim_localize::{
    self, method_name, trial_line, Method, Params, Report, LOCALIZE_WORLDS,
};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Particles over the free space, adaptive count, injection, tempering.
    FreeSpace,
    /// The seed team's: a uniform grid over the map's rectangle, four headings.
    Seed,
}

#[derive(Debug, Args)]
pub struct SimLocalizeArgs {
    /// The world, which is also the map the robot is given.
    #[command(flatten)]
    pub world: super::WorldArgs,
    #[arg(long, default_value_t = 10, allow_hyphen_values = true, value_parser = values::count(1, values::MAX_TRIALS))]
    pub trials: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, value_enum, default_value_t = MethodArg::FreeSpace)]
    pub method: MethodArg,
    /// Also run the seed team's method on the same trials and report it beside.
    #[arg(long)]
    pub compare_seed: bool,
    /// The seed method's grid points per side (4 n^2 particles; the seed's report handled
    /// 20000 at most, n = 70). Default: the count nearest ours. At most 500 (a million
    /// particles, the filter's limit).
    #[arg(long, allow_hyphen_values = true, value_parser = values::count(1, 500))]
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
    #[arg(long, default_value_t = 0, allow_hyphen_values = true, value_parser = values::count(0, values::MAX_TRIALS - 1))]
    pub picture_trial: usize,
    /// Write that trial's pictures as PREFIX.png and PREFIX-error.png.
    #[arg(long, default_value = "sim-localize")]
    pub picture_out: PathBuf,
}

impl SimLocalizeArgs {
    fn params(&self) -> Params {
        Params {
            world: self.world.name.clone(),
            world_file: self.world.file.clone(),
            trials: self.trials,
            seed: self.seed,
            method: match self.method {
                MethodArg::FreeSpace => Method::FreeSpace,
                MethodArg::Seed => Method::Seed,
            },
            compare_seed: self.compare_seed,
            seed_grid_side: self.seed_grid_side,
            kidnap: self.kidnap,
            schedule: self.schedule.clone(),
            robot: self.robot.clone(),
            trace: self.trace.clone(),
            picture_trial: self.picture_trial,
            picture_out: self.picture_out.clone(),
        }
    }
}

pub fn run(args: &SimLocalizeArgs) -> anyhow::Result<()> {
    if args.world.list {
        for (w, _) in LOCALIZE_WORLDS {
            println!("{w}");
        }
        return Ok(());
    }
    let params = args.params();
    let total = params.methods().len() * params.trials;
    let progress = super::super::progress::bar("trials", total as u64, "trials");
    let report = sim_localize::run_observed(&params, &mut |done| {
        progress.set_message(format!("{} trials", method_name(done.method)));
        if args.per_trial {
            let line = trial_line(done.index, done.start, done.trial, args.kidnap);
            progress.suspend(|| eprintln!("{line}"));
        }
        progress.inc(1);
    });
    progress.finish_and_clear();
    let report = report?;
    super::super::print_report(&report, args.json, |r| print_text(r, args.kidnap))
}

fn print_text(r: &Report, kidnap: bool) {
    let or_dash = |v: Option<f64>, digits: usize| v.map_or("-".into(), |v| format!("{v:.digits$}"));
    println!("{}: {} trials", r.world, r.trials);
    println!(
        "success {:.0}%, converged in median {} s (p95 {} s), median error {} m",
        r.success_rate * 100.0,
        or_dash(r.median_converge_s, 1),
        or_dash(r.p95_converge_s, 1),
        or_dash(r.median_error_m, 3)
    );
    println!(
        "wrong convergences {}, collisions {}, ended ambiguous {}",
        r.wrong_convergences, r.collisions, r.ambiguous_trials
    );
    if let Some(rate) = r.kidnap_recovery_rate {
        println!(
            "kidnapped robot recovered in {:.0}% of trials",
            rate * 100.0
        );
    }
    if let (Some(rate), Some(wrong)) =
        (r.seed_method_success_rate, r.seed_method_wrong_convergences)
    {
        println!(
            "the seed's method on the same trials: success {:.0}%, wrong convergences {wrong}",
            rate * 100.0
        );
    }
    println!(
        "trial {}'s pictures: {} (blue truth, red estimate, grey the particles' mean; green when it converged{})",
        r.picture_trial,
        r.pictures.join(", "),
        if kidnap { ", black when kidnapped" } else { "" }
    );
    println!("wall time {:.1} s", r.wall_time_s);
}
