//! `mbot bench latency`: cross-process topic latency (ours against raw iceoryx2) and 50 Hz
//! executor wake-up lateness, as tables or as one JSON object on stdout.

use super::ipc::{self, IpcResult};
use super::peer;
use super::pm_qos::PmQos;
use super::scheduler::{self, SchedResult};
use super::summary::ratio;
use super::wire::{Impl, Mode};
use anyhow::Result;
use clap::Args;
use serde_json::{json, Value};

#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// Seconds per measured configuration: each (payload, mode) publishes this long, shared
    /// by ours and raw iceoryx2 over the rounds; each 50 Hz run (idle, hog) lasts this long.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Let idle CPUs halt: do not hold /dev/cpu_dma_latency at 0 during the bench.
    #[arg(long)]
    pub allow_deep_idle: bool,
}

/// What the peer child measures; `run` fills these in.
#[derive(Debug, Args)]
pub struct PeerArgs {
    /// Which implementation to receive with.
    #[arg(long = "impl", value_enum)]
    pub imp: Impl,
    #[arg(long, value_enum)]
    pub mode: Mode,
    #[arg(long)]
    pub payload_bytes: usize,
    /// The robot namespace of this segment's services.
    #[arg(long)]
    pub robot: String,
    /// Leading samples to discard.
    #[arg(long)]
    pub warmup: u64,
    /// Samples to measure after the warm-up.
    #[arg(long)]
    pub samples: u64,
    /// Core to pin the peer to (the parent's affinity is inherited otherwise).
    #[arg(long)]
    pub core: Option<usize>,
}

/// How the machine was set up for the measurements, reported beside the figures.
#[derive(Debug, Clone, Copy)]
struct Conditions {
    /// Idle CPUs polled instead of halting (see `pm_qos`).
    pm_qos_zero: bool,
    /// (publisher core, peer core), when there are two cores to pin to.
    ipc_cores: Option<(usize, usize)>,
}

pub fn run(args: &LatencyArgs) -> Result<()> {
    super::bench_seconds("--seconds", args.seconds)?;
    let pm_qos = if args.allow_deep_idle {
        PmQos::none()
    } else {
        PmQos::hold_zero()
    };
    let conditions = Conditions {
        pm_qos_zero: pm_qos.held(),
        ipc_cores: ipc::ipc_cores(),
    };
    let ipc = ipc::measure_all(args.seconds)?;
    let sched = scheduler::measure_all(args.seconds)?;
    drop(pm_qos);
    if args.json {
        println!("{}", report_json(&ipc, &sched, conditions));
    } else {
        print_ipc_table(&ipc, conditions);
        println!();
        print_sched_table(&sched, conditions);
    }
    Ok(())
}

pub fn peer(args: &PeerArgs) -> Result<()> {
    peer::peer_main(args)
}

/// Nanoseconds as microseconds with one decimal (the executor's histograms resolve 1%).
fn us(ns: u64) -> f64 {
    (ns as f64 / 100.0).round() / 10.0
}

fn ratio_p50(r: &IpcResult) -> Option<f64> {
    ratio(r.ours.summary.p50_ns, r.raw.summary.p50_ns).map(|x| (x * 1000.0).round() / 1000.0)
}

fn ipc_json(r: &IpcResult, c: Conditions) -> Value {
    let (ours, raw) = (&r.ours.summary, &r.raw.summary);
    json!({
        "payload_bytes": r.payload_bytes,
        "mode": r.mode.as_str(),
        "p50_ns": ours.p50_ns,
        "p99_ns": ours.p99_ns,
        "p999_ns": ours.p999_ns,
        "max_ns": ours.max_ns,
        "raw_p50_ns": raw.p50_ns,
        "raw_p99_ns": raw.p99_ns,
        "raw_p999_ns": raw.p999_ns,
        "raw_max_ns": raw.max_ns,
        "ratio_p50": ratio_p50(r),
        "samples": ours.samples,
        "raw_samples": raw.samples,
        "lost": r.ours.lost,
        "raw_lost": r.raw.lost,
        "rounds": ipc::ROUNDS,
        "period_us": ipc::PERIOD_NS / 1000,
        "publisher_core": c.ipc_cores.map(|(p, _)| p),
        "peer_core": c.ipc_cores.map(|(_, p)| p),
        "pm_qos_zero": c.pm_qos_zero,
    })
}

fn sched_json(r: &SchedResult, c: Conditions) -> Value {
    json!({
        "rate_hz": scheduler::RATE_HZ,
        "load": r.load.as_str(),
        "ticks": r.ticks,
        "p50_late_us": us(r.p50_late_ns),
        "p99_late_us": us(r.p99_late_ns),
        "max_late_us": us(r.max_late_ns),
        "missed": r.missed,
        "fifo": r.fifo,
        "core": r.core,
        "hog_threads": r.hog_threads,
        "windows": r.windows,
        "pm_qos_zero": c.pm_qos_zero,
    })
}

/// The one JSON object `--json` prints.
fn report_json(ipc: &[IpcResult], sched: &[SchedResult], c: Conditions) -> Value {
    json!({
        "ipc": ipc.iter().map(|r| ipc_json(r, c)).collect::<Vec<_>>(),
        "scheduler": sched.iter().map(|r| sched_json(r, c)).collect::<Vec<_>>(),
    })
}

fn idle_policy(c: Conditions) -> &'static str {
    if c.pm_qos_zero {
        "idle CPUs poll (PM QoS 0)"
    } else {
        "idle CPUs may halt"
    }
}

fn print_ipc_table(rows: &[IpcResult], c: Conditions) {
    let cores = c.ipc_cores.map_or_else(
        || "unpinned".to_string(),
        |(p, q)| format!("publisher on core {p}, peer on core {q}"),
    );
    println!("Cross-process topic latency, one way (ns); ours = mbot_runtime::bus, raw = iceoryx2");
    println!(
        "({cores}; {}; {} rounds, one sample per {} us)",
        idle_policy(c),
        ipc::ROUNDS,
        ipc::PERIOD_NS / 1000
    );
    let header = [
        "payload", "mode", "samples", "p50", "p99", "p99.9", "max", "raw_p50", "raw_p99",
        "ours/raw", "lost",
    ];
    println!("{}", row(&header.map(String::from)));
    for r in rows {
        let (ours, raw) = (&r.ours.summary, &r.raw.summary);
        println!(
            "{}",
            row(&[
                r.payload_bytes.to_string(),
                r.mode.as_str().to_string(),
                ours.samples.to_string(),
                ours.p50_ns.to_string(),
                ours.p99_ns.to_string(),
                ours.p999_ns.to_string(),
                ours.max_ns.to_string(),
                raw.p50_ns.to_string(),
                raw.p99_ns.to_string(),
                ratio_p50(r).map_or_else(|| "-".to_string(), |x| format!("{x:.3}")),
                (r.ours.lost + r.raw.lost).to_string(),
            ])
        );
    }
}

fn print_sched_table(rows: &[SchedResult], c: Conditions) {
    println!(
        "{} Hz executor wake-up lateness (us); SCHED_FIFO {}, {}",
        scheduler::RATE_HZ,
        scheduler::PRIORITY,
        idle_policy(c)
    );
    let header = [
        "load", "ticks", "p50", "p99", "max", "missed", "fifo", "core", "hogs",
    ];
    println!("{}", row(&header.map(String::from)));
    for r in rows {
        println!(
            "{}",
            row(&[
                r.load.as_str().to_string(),
                r.ticks.to_string(),
                format!("{:.1}", us(r.p50_late_ns)),
                format!("{:.1}", us(r.p99_late_ns)),
                format!("{:.1}", us(r.max_late_ns)),
                r.missed.to_string(),
                r.fifo.to_string(),
                r.core.map_or_else(|| "-".to_string(), |c| c.to_string()),
                r.hog_threads.to_string(),
            ])
        );
    }
}

/// Right-aligned columns, wide enough for nanosecond maxima.
fn row(cells: &[String]) -> String {
    cells
        .iter()
        .map(|c| format!("{c:>9}"))
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::ipc::Pooled;
    use crate::bench::scheduler::Load;
    use crate::bench::summary::Summary;

    fn pooled(p50_ns: u64) -> Pooled {
        let summary = Summary {
            samples: 10,
            p50_ns,
            p99_ns: 2,
            p999_ns: 3,
            max_ns: 4,
        };
        Pooled { summary, lost: 0 }
    }

    #[test]
    fn json_has_the_documented_shape() {
        let ipc = [IpcResult {
            payload_bytes: 64,
            mode: Mode::Event,
            ours: pooled(1100),
            raw: pooled(1000),
        }];
        let sched = [SchedResult {
            load: Load::Hog,
            ticks: 100,
            p50_late_ns: 12_345,
            p99_late_ns: 50_000,
            max_late_ns: 60_000,
            missed: 0,
            fifo: true,
            core: Some(1),
            hog_threads: 2,
            windows: 1,
        }];
        let c = Conditions {
            pm_qos_zero: true,
            ipc_cores: Some((0, 1)),
        };
        let v = report_json(&ipc, &sched, c);
        let obj = v.as_object().unwrap();
        assert_eq!(obj.keys().collect::<Vec<_>>(), ["ipc", "scheduler"]);
        let i = &v["ipc"][0];
        for key in [
            "payload_bytes",
            "p50_ns",
            "p99_ns",
            "p999_ns",
            "max_ns",
            "raw_p50_ns",
            "raw_p99_ns",
        ] {
            assert!(i[key].is_u64(), "{key}");
        }
        assert_eq!(i["mode"], "event");
        assert_eq!(i["ratio_p50"], 1.1);
        let s = &v["scheduler"][0];
        assert_eq!(
            (s["rate_hz"].as_u64(), s["load"].as_str()),
            (Some(50), Some("hog"))
        );
        assert_eq!(s["p50_late_us"], 12.3);
        for key in ["ticks", "missed"] {
            assert!(s[key].is_u64(), "{key}");
        }
        for key in ["p99_late_us", "max_late_us"] {
            assert!(s[key].is_f64(), "{key}");
        }
        assert_eq!(s["fifo"], true);
    }
}
