//! The processes of `mbot bench monitors`: the daemon under test and the monitors attached
//! to it.

use anyhow::{bail, Context, Result};
use mbot_runtime::discovery;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub(super) struct Proc(pub(super) Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub(super) fn interrupt(child: &mut Child) -> Result<std::process::ExitStatus> {
    // SAFETY: kill(2) on a child of ours that has not been reaped.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    Ok(child.wait()?)
}

/// `mbot daemon` on `schedule` for `duration_s`, recording itself to `recording`.
pub(super) fn start_daemon(
    exe: &Path,
    schedule: &Path,
    robot: &str,
    recording: &Path,
    duration_s: f64,
) -> Result<Proc> {
    Ok(Proc(
        Command::new(exe)
            .args(["daemon", "--schedule"])
            .arg(schedule)
            .args([
                "--robot-name",
                robot,
                "--duration-s",
                &duration_s.to_string(),
            ])
            .arg("--record")
            .arg(recording)
            .env("MBOT_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .context("starting the daemon")?,
    ))
}

/// Waits (up to 20 s from `t0`) until the daemon for `robot` can be discovered.
pub(super) fn wait_for_daemon(robot: &str, t0: Instant) -> Result<()> {
    while !discovery::running_daemons()?
        .iter()
        .any(|(r, _)| *r == robot)
    {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("the daemon for robot '{robot}' did not come up within 20 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

/// Interrupts the daemon and returns what it printed, once it ended well.
pub(super) fn stop_daemon(mut daemon: Proc) -> Result<String> {
    let status = interrupt(&mut daemon.0)?;
    let mut out = String::new();
    std::io::Read::read_to_string(daemon.0.stdout.as_mut().context("daemon stdout")?, &mut out)?;
    anyhow::ensure!(status.success(), "the daemon ended with {status}:\n{out}");
    Ok(out)
}

pub(super) fn monitor_command(i: usize, robot: &str, dir: &Path) -> Vec<String> {
    let r = robot.to_string();
    match i % 4 {
        0 => [
            "monitor",
            "echo",
            if i.is_multiple_of(8) { "scan" } else { "pose" },
            "--robot",
            &r,
        ]
        .map(String::from)
        .to_vec(),
        // The telemetry comes once per window: wait longer than one for it.
        1 => [
            "monitor",
            "stats",
            "--robot",
            &r,
            "--json",
            "--timeout-s",
            "60",
        ]
        .map(String::from)
        .to_vec(),
        2 => ["monitor", "top", "--robot", &r, "--refresh-ms", "200"]
            .map(String::from)
            .to_vec(),
        _ => {
            let out = dir.join(format!("monitor-{i}.mcap"));
            [
                "record",
                "--robot-name",
                &r,
                "--out",
                &out.display().to_string(),
            ]
            .map(String::from)
            .to_vec()
        }
    }
}

/// A monitor process with the arguments it was started with.
pub(super) type Monitor = (Vec<String>, Proc);

/// `monitors` monitor processes on `robot`, each logging to `dir/monitor-<i>.log`.
pub(super) fn start_monitors(
    exe: &Path,
    monitors: usize,
    robot: &str,
    dir: &Path,
) -> Result<Vec<Monitor>> {
    let mut procs = Vec::new();
    for i in 0..monitors {
        let argv = monitor_command(i, robot, dir);
        let log = std::fs::File::create(dir.join(format!("monitor-{i}.log")))?;
        let child = Command::new(exe)
            .args(&argv)
            .env("MBOT_LOG", "error")
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .with_context(|| format!("starting `mbot {}`", argv.join(" ")))?;
        procs.push((argv, Proc(child)));
    }
    Ok(procs)
}

/// Interrupts every monitor, failing if one had already ended or a recorder ended badly.
pub(super) fn stop_monitors(procs: Vec<Monitor>, dir: &Path) -> Result<()> {
    for (i, (argv, mut p)) in procs.into_iter().enumerate() {
        // A monitor that gave up early was no load: the figures would say too much.
        if let Some(status) = p.0.try_wait()? {
            let log =
                std::fs::read_to_string(dir.join(format!("monitor-{i}.log"))).unwrap_or_default();
            bail!(
                "`mbot {}` ended early with {status}: {}",
                argv.join(" "),
                log.trim()
            );
        }
        let status = interrupt(&mut p.0)?;
        if !status.success() && status.code() != Some(130) && argv[0] == "record" {
            bail!("`mbot {}` ended with {status}", argv.join(" "));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monitors_are_taken_in_turn_from_echo_stats_top_and_record() {
        let dir = Path::new("d");
        let kinds: Vec<String> = (0..8)
            .map(|i| monitor_command(i, "r", dir).join(" "))
            .collect();
        assert_eq!(kinds[0], "monitor echo scan --robot r");
        assert_eq!(kinds[4], "monitor echo pose --robot r");
        assert!(kinds[1].starts_with("monitor stats --robot r --json"));
        assert!(kinds[2].starts_with("monitor top --robot r"));
        assert_eq!(kinds[3], "record --robot-name r --out d/monitor-3.mcap");
        assert_eq!(kinds[7], "record --robot-name r --out d/monitor-7.mcap");
    }
}
