//! `mbot bench astar`: the seed's Table VII on the course's six A* test grids. Each query
//! is planned `--repeats` times; its runs count as successful (a path returned) or failed,
//! and each group's min / mean / max / median / std are in microseconds, as the course's
//! test printed them. A query passes by the course's rule (see
//! `mbot_actors::planning::queries`).
//!
//! Only `Planner::plan` is timed: the obstacle distances and the per-cell costs are
//! computed once per map in `Planner::set_map`, as a robot does when a map arrives, and that
//! time is printed apart. In the same run the `pathfinding` crate's A* is timed on the same
//! grid, the same integer costs and moves, the same heuristic and the same queries (its
//! timing covers the search alone, ours also the path's simplification), and its optimal
//! cost must equal ours.

use anyhow::Context;
use clap::Args;
use mbot_actors::planning::queries::{self, query_passes, Query};
use mbot_actors::planning::{Planner, PlannerConfig};
use mbot_drivers::lcm_log::resolve_log_path;
use mbot_maps::course_map;
use mbot_runtime::clock::monotonic_ns;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct AstarArgs {
    /// The shared data folder (its `astar/` is read), or a folder of `.map` grids and
    /// `_poses.txt` queries.
    #[arg(long, default_value = "$MBOT_DATA")]
    pub data: PathBuf,
    /// Plans of each query.
    #[arg(long, default_value_t = 100, allow_hyphen_values = true, value_parser = crate::cli::values::count(1, crate::cli::values::MAX_REPEATS))]
    pub repeats: usize,
    #[arg(long)]
    pub json: bool,
}

const GRIDS: [&str; 6] = ["convex", "empty", "filled", "maze", "narrow", "wide"];

/// Min, mean, max, median, std (population, as the course's) of a group of times.
#[derive(Debug, Clone, Copy)]
struct Stats {
    min: f64,
    mean: f64,
    max: f64,
    median: f64,
    std: f64,
}

fn stats(times_us: &mut [f64]) -> Option<Stats> {
    if times_us.is_empty() {
        return None;
    }
    times_us.sort_by(f64::total_cmp);
    let n = times_us.len();
    let mean = times_us.iter().sum::<f64>() / n as f64;
    let var = times_us.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / n as f64;
    let median = if n % 2 == 1 {
        times_us[n / 2]
    } else {
        (times_us[n / 2 - 1] + times_us[n / 2]) / 2.0
    };
    Some(Stats {
        min: times_us[0],
        mean,
        max: times_us[n - 1],
        median,
        std: var.sqrt(),
    })
}

fn stats_json(s: Option<Stats>) -> Value {
    s.map_or(
        Value::Null,
        |s| json!({"min": s.min, "mean": s.mean, "max": s.max, "median": s.median, "std": s.std}),
    )
}

struct Row {
    grid: String,
    queries: usize,
    passed: usize,
    set_map_us: f64,
    success: Option<Stats>,
    failure: Option<Stats>,
    pathfinding_mean_us: Option<f64>,
}

/// The `pathfinding` crate's A* on the planner's cost grid: its time (us) and cost, or
/// None when an end is off the map or blocked (no search to compare).
fn pathfinding_astar(planner: &Planner, q: &Query) -> Option<(f64, Option<u32>)> {
    let costs = planner.cost_grid();
    let start = costs.node_of(q.start[0], q.start[1])?;
    let goal = costs.node_of(q.goal[0], q.goal[1])?;
    if !(costs.node_is_free(start) && costs.node_is_free(goal)) {
        return None;
    }
    let t0 = monotonic_ns();
    let found = pathfinding::prelude::astar(
        &start,
        |&n| costs.successors(n),
        |&n| costs.heuristic(n, goal),
        |&n| n == goal,
    );
    let us = (monotonic_ns() - t0) as f64 * 1e-3;
    Some((us, std::hint::black_box(found).map(|(_, c)| c)))
}

fn bench_grid(dir: &Path, name: &str, repeats: usize) -> anyhow::Result<Row> {
    let grid = course_map::load(&dir.join(format!("{name}.map")))?;
    let qs = queries::load(&dir.join(format!("{name}_poses.txt")))?;
    let config = PlannerConfig::default();
    let radius = config.robot_radius_m;
    let mut planner = Planner::new(config)?;
    let t0 = monotonic_ns();
    planner.set_map(&grid);
    let set_map_us = (monotonic_ns() - t0) as f64 * 1e-3;
    let (mut ok_us, mut fail_us, mut theirs_us) = (Vec::new(), Vec::new(), Vec::new());
    let mut passed = 0;
    for (i, q) in qs.iter().enumerate() {
        let mut last = None;
        for _ in 0..repeats {
            let t0 = monotonic_ns();
            let ok = std::hint::black_box(planner.plan(q.start, q.goal)).is_ok();
            let us = (monotonic_ns() - t0) as f64 * 1e-3;
            if ok { &mut ok_us } else { &mut fail_us }.push(us);
            last = Some(ok);
        }
        let path = planner.plan(q.start, q.goal).ok().map(<[_]>::to_vec);
        anyhow::ensure!(
            last.is_none() || last == Some(path.is_some()),
            "{name}: repeats differ"
        );
        passed += usize::from(query_passes(&grid, radius, q, path.as_deref()));
        let ours = planner.last_plan_cost();
        for _ in 0..repeats {
            let Some((us, cost)) = pathfinding_astar(&planner, q) else {
                break;
            };
            let theirs = cost.map(|c| planner.cost_grid().units_to_m(u64::from(c)));
            anyhow::ensure!(
                theirs.is_some() == ours.is_some()
                    && theirs.zip(ours).is_none_or(|(a, b)| (a - b).abs() < 1e-9),
                "{name} query {}: pathfinding's cost {theirs:?} differs from ours {ours:?}",
                i + 1
            );
            if cost.is_some() {
                theirs_us.push(us);
            }
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    Ok(Row {
        grid: name.to_owned(),
        queries: qs.len(),
        passed,
        set_map_us,
        success: stats(&mut ok_us),
        failure: stats(&mut fail_us),
        pathfinding_mean_us: mean(&theirs_us),
    })
}

pub fn run(args: &AstarArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.repeats > 0, "--repeats must be at least 1");
    let dir = grid_dir(&args.data);
    let rows = GRIDS
        .iter()
        .map(|name| bench_grid(&dir, name, args.repeats).with_context(|| format!("grid {name}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if args.json {
        print_json(&rows);
    } else {
        print_text(&dir, args.repeats, &rows);
    }
    Ok(())
}

/// The shared data folder's `astar/`, or the folder itself when it holds the grids.
fn grid_dir(data: &Path) -> PathBuf {
    let data = resolve_log_path(data);
    if data.join("astar").is_dir() {
        data.join("astar")
    } else {
        data
    }
}

fn print_json(rows: &[Row]) {
    let v: Vec<Value> = rows
        .iter()
        .map(|r| {
            json!({
                "grid": r.grid,
                "queries": r.queries,
                "passed": r.passed,
                "success_us": stats_json(r.success),
                "failure_us": stats_json(r.failure),
                "pathfinding_mean_us": r.pathfinding_mean_us,
            })
        })
        .collect();
    println!("{}", Value::Array(v));
}

fn print_text(dir: &Path, repeats: usize, rows: &[Row]) {
    println!(
        "A* on {} ({} plans a query; plan() timed alone, set_map() once per grid)",
        dir.display(),
        repeats
    );
    println!(
        "{:<7} {:>6} {:>10} | {:^42} | {:^42} | {:>11} {:>6}",
        "grid",
        "passed",
        "set_map_us",
        "successful: min mean max median std (us)",
        "failed: min mean max median std (us)",
        "pathfinding",
        "ratio"
    );
    for r in rows {
        print_row(r);
    }
    println!("pathfinding: the pathfinding crate's A*, mean us per successful query, same costs");
}

fn print_row(r: &Row) {
    let theirs = r
        .pathfinding_mean_us
        .map_or_else(|| "NA".into(), |t| format!("{t:.1}"));
    let ratio = r
        .pathfinding_mean_us
        .zip(r.success)
        .map_or_else(|| "NA".into(), |(t, s)| format!("{:.1}", t / s.mean));
    println!(
        "{:<7} {:>6} {:>10.0} | {} | {} | {:>11} {:>6}",
        r.grid,
        format!("{}/{}", r.passed, r.queries),
        r.set_map_us,
        stats_cell(r.success),
        stats_cell(r.failure),
        theirs,
        ratio
    );
}

/// One group's min / mean / max / median / std, or NA across the cell's width.
fn stats_cell(s: Option<Stats>) -> String {
    s.map_or_else(
        || format!("{:>42}", "NA"),
        |s| {
            format!(
                "{:>8.1}{:>9.1}{:>9.1}{:>8.1}{:>8.1}",
                s.min, s.mean, s.max, s.median, s.std
            )
        },
    )
}
