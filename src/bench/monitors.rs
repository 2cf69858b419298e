//! `mbot bench monitors`: whether monitors attached to a running daemon disturb it. A real
//! daemon process runs the SLAM schedule on the simulator and records itself (`--record`);
//! monitor processes (echo, stats, top, record) attach to it; the control executor's own
//! telemetry says how late it ran, and the daemon's recorder how much it kept. The same run
//! without monitors, in the same invocation, is the reference, and a bare timer at the
//! executor's rate, priority and core the machine's own floor.

use super::bare_timer::BareTimerRun;
use super::monitor_procs::{
    start_daemon, start_monitors, stop_daemon, stop_monitors, wait_for_daemon,
};
use anyhow::{bail, Context, Result};
use clap::Args;
use mbot_runtime::bus::{Bus, Subscriber, Transport};
use mbot_runtime::duration::saturating_ns_from_s;
use mbot_runtime::msg::ExecutorStats;
use mbot_runtime::topics;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct MonitorsArgs {
    /// The daemon's schedule.
    #[arg(long, default_value = "schedules/slam.toml")]
    pub schedule: PathBuf,
    /// The fixed-rate executor whose deadlines are measured.
    #[arg(long, default_value = "control")]
    pub executor: String,
    /// Monitor processes to attach, taken in turn from echo, stats, top and record.
    #[arg(long, default_value_t = 8, allow_hyphen_values = true, value_parser = crate::cli::values::count(0, 64))]
    pub monitors: usize,
    /// Seconds measured, after the monitors have attached.
    #[arg(long, default_value_t = 60.0, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Skip the reference run without monitors.
    #[arg(long)]
    pub no_reference: bool,
    #[arg(long)]
    pub json: bool,
}

/// Telemetry windows: long enough that each window's p99 is over 500 ticks at 50 Hz.
const WINDOW_S: f64 = 10.0;

/// One daemon run's figures.
struct Figures {
    monitors: usize,
    ticks: u64,
    missed: u64,
    late_p50_ns: u64,
    late_p99_ns: u64,
    late_max_ns: u64,
    recorded: u64,
    dropped: u64,
    /// Encoder samples the `mbot record` monitors lost: ticks in the daemon's own recording
    /// that are missing from theirs.
    monitor_record_gaps: u64,
}

/// The schedule with its telemetry window set to [`WINDOW_S`], written beside the run.
fn schedule_copy(args: &MonitorsArgs, dir: &Path) -> Result<PathBuf> {
    let text = std::fs::read_to_string(&args.schedule)
        .with_context(|| format!("reading {}", args.schedule.display()))?;
    let mut doc: toml::Table =
        toml::from_str(&text).with_context(|| format!("parsing {}", args.schedule.display()))?;
    doc.insert("stats_period_s".into(), toml::Value::Float(WINDOW_S));
    let path = dir.join("schedule.toml");
    std::fs::write(&path, toml::to_string(&doc)?)?;
    Ok(path)
}

fn measure(args: &MonitorsArgs, monitors: usize, tag: &str) -> Result<Figures> {
    let exe = std::env::current_exe()?;
    let robot = format!("benchmon{}{tag}", std::process::id());
    let dir = std::env::temp_dir().join(format!("mbot-bench-{robot}"));
    std::fs::create_dir_all(&dir)?;
    let schedule = schedule_copy(args, &dir)?;
    let recording = dir.join("daemon.mcap");
    // Long enough for the warm-up window, the measured ones and the monitors' goodbyes.
    let duration_s = WINDOW_S + args.seconds + 15.0;
    let daemon = start_daemon(&exe, &schedule, &robot, &recording, duration_s)?;
    let t0 = Instant::now();
    wait_for_daemon(&robot, t0)?;
    let bus = Bus::new(Transport::Ipc, &robot, &crate::cli::monitor_role("bench"))?;
    let stats = bus.subscriber(topics::EXECUTOR_STATS)?;
    let procs = start_monitors(&exe, monitors, &robot, &dir)?;
    eprintln!(
        "{monitors} monitor(s) on robot '{robot}'; measuring {} s after a {WINDOW_S} s warm-up",
        args.seconds
    );
    let windows = collect_windows(args, &stats, monitors, t0)?;
    stop_monitors(procs, &dir)?;
    let out = stop_daemon(daemon)?;
    let (recorded, dropped) = recorder_line(&out)?;
    let monitor_record_gaps = record_gaps(&dir, monitors, &recording)?;
    let measured = &windows[1..];
    let (late_p50_ns, late_p99_ns, late_max_ns) = super::scheduler::combine_windows(measured);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(Figures {
        monitors,
        ticks: measured.iter().map(|w| w.window_ticks).sum(),
        missed: measured.last().map_or(0, |l| l.total_missed) - windows[0].total_missed,
        late_p50_ns,
        late_p99_ns,
        late_max_ns,
        recorded,
        dropped,
        monitor_record_gaps,
    })
}

/// The executor's telemetry windows: the warm-up one, then enough to cover the measured
/// seconds. `t0` is when the daemon started.
fn collect_windows(
    args: &MonitorsArgs,
    stats: &Subscriber<ExecutorStats>,
    monitors: usize,
    t0: Instant,
) -> Result<Vec<ExecutorStats>> {
    // The first window holds the start and the monitors' attaching: it is left out.
    let windows_wanted = (args.seconds / WINDOW_S).ceil() as usize + 1;
    let mut windows: Vec<ExecutorStats> = Vec::new();
    let progress = crate::cli::progress::bar(
        &format!("{monitors} monitors"),
        windows_wanted as u64,
        "telemetry windows",
    );
    let limit = Duration::from_nanos(saturating_ns_from_s(
        WINDOW_S * (windows_wanted as f64 + 2.0) + 10.0,
    ));
    while windows.len() < windows_wanted {
        if t0.elapsed() > limit {
            bail!(
                "the daemon sent {} of {windows_wanted} telemetry windows",
                windows.len()
            );
        }
        while let Some(s) = stats.receive()? {
            if s.name() == args.executor {
                windows.push(*s);
                progress.set_position(windows.len() as u64);
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    progress.finish_and_clear();
    Ok(windows)
}

/// "recorded 2512 samples (0 dropped), ..." from the daemon's summary.
fn recorder_line(out: &str) -> Result<(u64, u64)> {
    let line = out
        .lines()
        .find(|l| l.starts_with("recorded "))
        .with_context(|| format!("the daemon said nothing of its recording:\n{out}"))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    let recorded = words.get(1).and_then(|w| w.parse().ok());
    let dropped = words
        .get(3)
        .and_then(|w| w.trim_start_matches('(').parse().ok());
    match (recorded, dropped) {
        (Some(r), Some(d)) => Ok((r, d)),
        _ => bail!("cannot read the recording line: {line}"),
    }
}

/// The encoder stamps of a recording, in order.
fn encoder_stamps(file: &Path) -> Result<Vec<u64>> {
    let recording = mbot_record::Recording::open(file, false)?;
    let encoders = mbot_record::codec::find("encoders")?;
    let stamps = recording
        .play(&[encoders])?
        .map(|s| s.map(|s| s.publish_time))
        .collect::<Result<Vec<u64>, _>>()?;
    Ok(stamps)
}

/// Encoder samples missing from the `mbot record` monitors' files: those the daemon's own
/// recording (which holds every control tick) has between a monitor's first and last.
fn record_gaps(dir: &Path, monitors: usize, daemon_recording: &Path) -> Result<u64> {
    let all = encoder_stamps(daemon_recording)?;
    let mut gaps = 0;
    for i in (0..monitors).filter(|i| i % 4 == 3) {
        let got = encoder_stamps(&dir.join(format!("monitor-{i}.mcap")))?;
        let (Some(first), Some(last)) = (got.first(), got.last()) else {
            bail!("monitor {i} recorded no encoder sample");
        };
        let expected = all.iter().filter(|t| (*first..=*last).contains(t)).count();
        gaps += expected.saturating_sub(got.len()) as u64;
    }
    Ok(gaps)
}

fn figures_json(f: &Figures, seconds: f64) -> Value {
    json!({
        "monitors": f.monitors,
        "seconds": seconds,
        "ticks": f.ticks,
        "p50_late_us": f.late_p50_ns as f64 * 1e-3,
        "p99_late_us": f.late_p99_ns as f64 * 1e-3,
        "max_late_us": f.late_max_ns as f64 * 1e-3,
        "missed": f.missed,
        "recorded": f.recorded,
        "dropped": f.dropped,
        "monitor_record_gaps": f.monitor_record_gaps,
    })
}
pub fn run(args: &MonitorsArgs) -> Result<()> {
    super::bench_seconds("--seconds", args.seconds)?;
    anyhow::ensure!(
        args.seconds >= WINDOW_S,
        "--seconds must be at least {WINDOW_S} (one telemetry window)"
    );
    let loaded = measure(args, args.monitors, "m")?;
    let reference = if args.no_reference {
        None
    } else {
        eprintln!("the same without monitors");
        Some(measure(args, 0, "r")?)
    };
    let bare = if args.no_reference {
        None
    } else {
        eprintln!("a bare timer at the executor's rate, priority and core");
        Some(measure_bare(args)?)
    };
    if args.json {
        println!(
            "{}",
            report_json(args, &loaded, reference.as_ref(), bare.as_ref())
        );
    } else {
        print_text(args, &loaded, reference.as_ref(), bare.as_ref());
    }
    Ok(())
}

fn measure_bare(args: &MonitorsArgs) -> Result<BareTimerRun> {
    let (period_ns, priority, core) = super::bare_timer::timing_of(&args.schedule, &args.executor)?;
    Ok(super::bare_timer::measure(
        period_ns,
        args.seconds,
        priority,
        core,
    ))
}

fn report_json(
    args: &MonitorsArgs,
    loaded: &Figures,
    reference: Option<&Figures>,
    bare: Option<&BareTimerRun>,
) -> Value {
    let mut out = figures_json(loaded, args.seconds);
    if let Some(r) = reference {
        out["without_monitors"] = figures_json(r, args.seconds);
    }
    if let Some(b) = bare {
        out["bare_timer"] = json!({
            "ticks": b.ticks,
            "missed": b.missed,
            "p50_late_us": b.late_p50_ns as f64 * 1e-3,
            "p99_late_us": b.late_p99_ns as f64 * 1e-3,
            "max_late_us": b.late_max_ns as f64 * 1e-3,
        });
    }
    out
}

fn print_text(
    args: &MonitorsArgs,
    loaded: &Figures,
    reference: Option<&Figures>,
    bare: Option<&BareTimerRun>,
) {
    println!(
        "{} '{}', {} s measured (p99: the worst {WINDOW_S} s window's)",
        args.schedule.display(),
        args.executor,
        args.seconds
    );
    println!(
        "{:<18} {:>7} {:>7} {:>12} {:>12} {:>12} {:>9} {:>8} {:>6}",
        "",
        "ticks",
        "missed",
        "late_p50_us",
        "late_p99_us",
        "late_max_us",
        "recorded",
        "dropped",
        "gaps"
    );
    let rows = [
        (format!("{} monitors", loaded.monitors), Some(loaded)),
        ("no monitors".into(), reference),
    ];
    for (label, f) in rows {
        let Some(f) = f else { continue };
        println!(
            "{label:<18} {:>7} {:>7} {:>12.1} {:>12.1} {:>12.1} {:>9} {:>8} {:>6}",
            f.ticks,
            f.missed,
            f.late_p50_ns as f64 * 1e-3,
            f.late_p99_ns as f64 * 1e-3,
            f.late_max_ns as f64 * 1e-3,
            f.recorded,
            f.dropped,
            f.monitor_record_gaps
        );
    }
    if let Some(b) = bare {
        println!(
            "{:<18} {:>7} {:>7} {:>12.1} {:>12.1} {:>12.1}   (the machine's own misses)",
            "bare timer",
            b.ticks,
            b.missed,
            b.late_p50_ns as f64 * 1e-3,
            b.late_p99_ns as f64 * 1e-3,
            b.late_max_ns as f64 * 1e-3
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_daemons_recording_line_gives_recorded_and_dropped() {
        let out = "robot x\nrecorded 2512 samples (3 dropped), 1.7 MB in run.mcap\n";
        assert_eq!(recorder_line(out).unwrap(), (2512, 3));
        assert!(recorder_line("robot x\n")
            .unwrap_err()
            .to_string()
            .contains("nothing of its recording"));
        assert!(recorder_line("recorded many samples").is_err());
    }
}
