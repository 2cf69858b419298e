//! `mbot bench localize`: global localization from unknown starts on every built-in world
//! with walls and on generated floors it has never seen (houses, and offices of identical
//! rooms), many trials each, one `mbot sim localize` process a world, a few at a time. The
//! figure that matters most is `wrong_convergences`: a wrong pose published as converged.

use anyhow::{bail, Context};
use clap::Args;
use mbot_drivers::sim::generated;
use mbot_scenarios::sim_localize::LOCALIZE_WORLDS;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

#[derive(Debug, Args)]
pub struct LocalizeBenchArgs {
    /// Trials on each world.
    #[arg(long, default_value_t = 100, allow_hyphen_values = true, value_parser = crate::cli::values::count(1, 10_000))]
    pub trials: usize,
    /// Generated houses (seeds 1 to N).
    #[arg(long, default_value_t = 3, allow_hyphen_values = true, value_parser = crate::cli::values::count(0, 100))]
    pub houses: usize,
    /// Generated offices of identical rooms (seeds 1 to N).
    #[arg(long, default_value_t = 3, allow_hyphen_values = true, value_parser = crate::cli::values::count(0, 100))]
    pub offices: usize,
    /// The trials' seed: starts and filters.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worlds run at once, each in its own process (default: the cores).
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::count(1, 64))]
    pub jobs: Option<usize>,
    /// Only these worlds (built-in names, `house-N`, `office-N`; comma separated).
    #[arg(long, value_delimiter = ',')]
    pub worlds: Vec<String>,
    /// Where the generated maps and the pictures go.
    #[arg(long, default_value = "bench-localize")]
    pub out: PathBuf,
    /// Print one JSON object: per world, the report of `mbot sim localize --json`.
    #[arg(long)]
    pub json: bool,
}

/// A world to run: its name and the `sim localize` arguments that select it.
struct Case {
    name: String,
    world_args: Vec<String>,
}

/// The built-in worlds with walls, then the generated ones, saved under `out`.
fn cases(args: &LocalizeBenchArgs) -> anyhow::Result<Vec<Case>> {
    let mut cases: Vec<Case> = LOCALIZE_WORLDS
        .iter()
        .map(|(name, _)| Case {
            name: name.to_string(),
            world_args: vec!["--world".into(), name.to_string()],
        })
        .collect();
    let generated = (1..=args.houses as u64)
        .map(|s| (format!("house-{s}"), generated::house(s)))
        .chain((1..=args.offices as u64).map(|s| (format!("office-{s}"), generated::office(s))));
    for (name, grid) in generated {
        if !args.worlds.is_empty() && !args.worlds.contains(&name) {
            continue;
        }
        let yaml = args.out.join(format!("{name}.yaml"));
        mbot_maps::map_server::save(&grid, &yaml)
            .with_context(|| format!("saving {}", yaml.display()))?;
        cases.push(Case {
            name,
            world_args: vec!["--world-file".into(), yaml.display().to_string()],
        });
    }
    if !args.worlds.is_empty() {
        cases.retain(|c| args.worlds.contains(&c.name));
        for w in &args.worlds {
            if !cases.iter().any(|c| &c.name == w) {
                bail!("--worlds: no world '{w}' (built in, house-N or office-N within --houses/--offices)");
            }
        }
    }
    Ok(cases)
}

fn start(args: &LocalizeBenchArgs, case: &Case, out: &Path) -> anyhow::Result<Child> {
    Ok(Command::new(std::env::current_exe()?)
        .args(["sim", "localize", "--json"])
        .args(&case.world_args)
        .args(["--trials", &args.trials.to_string()])
        .args(["--seed", &args.seed.to_string()])
        .arg("--picture-out")
        .arg(out.join(&case.name))
        .env("MBOT_LOG", "warn")
        .stdout(Stdio::piped())
        // A file, not a pipe: a child's stderr never fills up while it waits its turn.
        .stderr(std::fs::File::create(log_path(case, out))?)
        .spawn()?)
}

fn log_path(case: &Case, out: &Path) -> PathBuf {
    out.join(format!("{}.log", case.name))
}

fn finish(case: &Case, out: &Path, child: Child) -> anyhow::Result<Value> {
    let output = child.wait_with_output()?;
    if !output.status.success() {
        let log = std::fs::read_to_string(log_path(case, out)).unwrap_or_default();
        bail!("{}: {}", case.name, log.trim());
    }
    serde_json::from_slice(&output.stdout).with_context(|| format!("{}: its report", case.name))
}

fn print_line(name: &str, r: &Value) {
    println!(
        "{name}: {} wrong of {} trials, success {:.2}, median {} s, {} ambiguous",
        r["wrong_convergences"],
        r["trials"],
        r["success_rate"].as_f64().unwrap_or(f64::NAN),
        r["median_converge_s"]
            .as_f64()
            .map_or("-".into(), |s| format!("{s:.1}")),
        r["ambiguous_trials"],
    );
}

pub fn run(args: &LocalizeBenchArgs) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)?;
    let cases = cases(args)?;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    // A pool of `jobs` children; each report lands in its world's place.
    let mut reports = vec![Value::Null; cases.len()];
    let mut running: Vec<(usize, Child)> = Vec::new();
    let mut next = 0;
    while next < cases.len() || !running.is_empty() {
        while running.len() < jobs && next < cases.len() {
            running.push((next, start(args, &cases[next], &args.out)?));
            next += 1;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
        let mut i = 0;
        while i < running.len() {
            if running[i].1.try_wait()?.is_none() {
                i += 1;
                continue;
            }
            let (k, child) = running.swap_remove(i);
            let r = finish(&cases[k], &args.out, child)?;
            if !args.json {
                print_line(&cases[k].name, &r);
            }
            reports[k] = json!({ "world": cases[k].name, "report": r });
        }
    }
    let wrong: u64 = reports
        .iter()
        .filter_map(|r| r["report"]["wrong_convergences"].as_u64())
        .sum();
    if args.json {
        println!(
            "{}",
            json!({ "trials": args.trials, "seed": args.seed, "wrong_convergences": wrong, "worlds": reports })
        );
    } else {
        println!(
            "{wrong} wrong convergences in {} worlds of {} trials",
            reports.len(),
            args.trials
        );
    }
    Ok(())
}
