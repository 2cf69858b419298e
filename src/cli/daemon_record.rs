//! `mbot daemon --record FILE`: the daemon records its own topics. In real time the recorder
//! runs on two low-priority threads behind a bounded queue and drops (and counts) what it
//! cannot keep up with; in lockstep it takes every sample after each step, so the recording
//! is as deterministic as the run.

use super::daemon::DaemonArgs;
use anyhow::Context;
use mbot_record::replay::{RECORDING_METADATA, ROBOT_CONFIG_METADATA, SCHEDULE_METADATA};
use mbot_record::{codec, writer, BackgroundRecorder, McapWriter, QueueLimits, Recorder};
use mbot_runtime::bus::{Bus, Transport};
use std::path::Path;
use std::time::Duration;

/// A crash loses at most this much of the recording.
const FLUSH_EVERY: Duration = Duration::from_secs(1);

pub fn topics(args: &DaemonArgs) -> anyhow::Result<Vec<&'static mbot_record::TopicCodec>> {
    Ok(if args.record_topics.is_empty() {
        codec::ALL.iter().collect()
    } else {
        codec::find_all(&args.record_topics)?
    })
}

/// Creates the file with its metadata: who recorded, on which clock, the config and schedule.
fn create(
    args: &DaemonArgs,
    out: &Path,
    robot: &str,
    topics: &[&'static mbot_record::TopicCodec],
    log_clock: &str,
) -> anyhow::Result<McapWriter> {
    let mut file = McapWriter::create(out, FLUSH_EVERY)?;
    let meta = writer::recording_metadata(robot, topics, log_clock, "mbot daemon", Some(args.seed));
    file.add_metadata(RECORDING_METADATA, meta)?;
    file.add_file_metadata(ROBOT_CONFIG_METADATA, &args.robot)?;
    file.add_file_metadata(SCHEDULE_METADATA, &args.schedule)?;
    Ok(file)
}

/// Starts the real-time recorder, if asked for.
pub fn start_background(
    args: &DaemonArgs,
    robot: &str,
) -> anyhow::Result<Option<BackgroundRecorder>> {
    let Some(out) = &args.record else {
        return Ok(None);
    };
    let topics = topics(args)?;
    let file = create(args, out, robot, &topics, "CLOCK_MONOTONIC")?;
    let recorder =
        BackgroundRecorder::start(Transport::Ipc, robot, &topics, file, QueueLimits::default())
            .with_context(|| format!("starting the recorder of {}", out.display()))?;
    tracing::info!("recording {} topic(s) to {}", topics.len(), out.display());
    Ok(Some(recorder))
}

/// Finishes the real-time recording and says what it holds; an error, after the counts,
/// when a write failed during the run (it was reported then too).
pub fn finish_background(args: &DaemonArgs, recorder: BackgroundRecorder) -> anyhow::Result<()> {
    let failure = recorder.failure();
    let counts = recorder.finish()?;
    let recorded: u64 = counts.iter().map(|c| c.recorded).sum();
    let dropped: u64 = counts.iter().map(|c| c.dropped).sum();
    report(args, recorded, dropped);
    for c in counts.iter().filter(|c| c.dropped > 0) {
        println!("  dropped {} of {}", c.dropped, c.topic);
    }
    match failure {
        Some(why) => anyhow::bail!(
            "the recording stopped early: {why} (what it holds can be read with `mbot replay \
             --salvage`)"
        ),
        None => Ok(()),
    }
}

/// Starts the lockstep recorder on the daemon's own bus, if asked for.
pub fn start_lockstep(
    args: &DaemonArgs,
    bus: &Bus,
    robot: &str,
) -> anyhow::Result<Option<Recorder>> {
    let Some(out) = &args.record else {
        return Ok(None);
    };
    let topics = topics(args)?;
    let file = create(args, out, robot, &topics, "simulated")?;
    let mut recorder = Recorder::attach(bus, &topics, file)?;
    recorder.writer().flush()?;
    Ok(Some(recorder))
}

/// Finishes the lockstep recording (it never drops).
pub fn finish_lockstep(args: &DaemonArgs, recorder: Recorder) -> anyhow::Result<()> {
    let counts = recorder.finish()?;
    report(args, counts.iter().map(|(_, n)| n).sum(), 0);
    Ok(())
}

fn report(args: &DaemonArgs, recorded: u64, dropped: u64) {
    let out = args.record.as_deref().unwrap_or(Path::new(""));
    let bytes = std::fs::metadata(out).map_or(0, |m| m.len());
    println!(
        "recorded {recorded} samples ({dropped} dropped), {:.1} MB in {}",
        bytes as f64 / 1e6,
        out.display()
    );
}
