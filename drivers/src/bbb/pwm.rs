//! One PWM channel through the Linux PWM sysfs interface, for a motor's speed.
//!
//! # Design
//!
//! - **Finding the channel.** The config names a `pwmchipN` folder, or the PWM device's
//!   `pwm/` folder holding exactly one (chip numbers change between kernels; the device
//!   path does not). A channel `M` not yet exported is exported by writing `M` to
//!   `export`; its folder is `pwmM` on mainline kernels and `pwm-N:M` on BeagleBoard's,
//!   and both are looked for. udev may still be fixing the new files' permissions when the
//!   folder appears, so the first write is retried until `export_timeout_ms`.
//! - **A channel left at another period.** ehrpwm's two channels share one period
//!   register, so the TI driver (pwm-tiehrpwm.c) refuses a period that differs from the
//!   other channel's while that one keeps its own (EINVAL, "period value conflicts with
//!   channel"), and forgets a channel's period only when it is freed (unexported). A
//!   channel a servo overlay or another program left exported at another period is
//!   therefore unexported first ([`release_foreign`], before either motor's channel is
//!   set up), as librobotcontrol's pwm.c unexports before it exports.
//! - **Setup order.** The PWM core (`pwm_apply_state`) refuses any state with a period
//!   of 0 or a duty above the period, and a fresh channel has period 0 (ehrpwm has no
//!   `get_state`). So [`setup_writes`] writes `period` first, then `duty_cycle` 0, unless
//!   the channel holds a duty above the new period, when the duty goes to 0 first (as
//!   librobotcontrol's pwm.c writes period before duty). Then `polarity` normal (only
//!   written if it is not, and only while disabled), then `enable`.
//! - **Writes.** A duty equal to the last one written is not written again (one sysfs
//!   store less per tick); whoever writes the file behind the channel's back (the
//!   emergency stopper) makes it [`PwmChannel::invalidate`] its memory. Dropping the
//!   channel zeroes it and disables it.

use super::error::BbbError;
use super::sysfs;
use super::time::Clock;
use std::path::{Path, PathBuf};

/// How often the export wait looks for the channel's folder.
const EXPORT_POLL_NS: u64 = 10_000_000;

/// The `pwmchipN` folder `dir` names, and N: `dir` itself, or the one `pwmchip*` in it.
pub fn resolve_chip(dir: &Path) -> Result<(PathBuf, u32), BbbError> {
    if let Some(n) = chip_number(dir) {
        if !dir.is_dir() {
            return Err(BbbError::device(dir, "no such PWM chip folder"));
        }
        return Ok((dir.to_path_buf(), n));
    }
    let entries = std::fs::read_dir(dir)
        .map_err(|e| BbbError::io(dir, "cannot list it to find its pwmchip", e))?;
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let path = entry.path();
        if let Some(n) = chip_number(&path) {
            found.push((path, n));
        }
    }
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(BbbError::device(dir, "holds no pwmchipN folder")),
        n => Err(BbbError::device(
            dir,
            format!("holds {n} pwmchip folders: name one of them"),
        )),
    }
}

fn chip_number(path: &Path) -> Option<u32> {
    path.file_name()?
        .to_str()?
        .strip_prefix("pwmchip")?
        .parse()
        .ok()
}

/// The exported channel's folder, in either layout, if it exists.
pub fn channel_dir(chip: &Path, chip_number: u32, channel: u32) -> Option<PathBuf> {
    [
        chip.join(format!("pwm{channel}")),
        chip.join(format!("pwm-{chip_number}:{channel}")),
    ]
    .into_iter()
    .find(|p| p.is_dir())
}

/// Unexports `channel` of the chip `chip_dir` names if it is exported at a period other
/// than `period_ns`, and waits for its folder to go; returns whether it did.
pub fn release_foreign(
    chip_dir: &Path,
    channel: u32,
    period_ns: u32,
    timeout_ms: u64,
    clock: &dyn Clock,
) -> Result<bool, BbbError> {
    let (chip, n) = resolve_chip(chip_dir)?;
    let Some(dir) = channel_dir(&chip, n, channel) else {
        return Ok(false);
    };
    let period = sysfs::read_i64(&dir.join("period"))?;
    if period == 0 || period == i64::from(period_ns) {
        return Ok(false);
    }
    sysfs::write_u64(&chip.join("unexport"), u64::from(channel))?;
    let deadline = clock.now_ns() + timeout_ms * 1_000_000;
    while channel_dir(&chip, n, channel).is_some() {
        if clock.now_ns() >= deadline {
            let message = format!(
                "channel {channel} was exported at {period} ns; wrote {channel} to unexport, \
                 but {} stayed for {timeout_ms} ms",
                dir.display()
            );
            return Err(BbbError::device(&chip, message));
        }
        clock.sleep_ns(EXPORT_POLL_NS);
    }
    Ok(true)
}

/// The two writes that take a channel from `(period, duty)` ns to `period_ns` at duty 0,
/// in an order the PWM core takes at every step.
pub fn setup_writes(current: (u64, u64), period_ns: u32) -> [(&'static str, u64); 2] {
    let (_, duty) = current;
    let period = u64::from(period_ns);
    if duty > period {
        [("duty_cycle", 0), ("period", period)]
    } else {
        [("period", period), ("duty_cycle", 0)]
    }
}

/// One PWM channel, enabled at a fixed period.
#[derive(Debug)]
pub struct PwmChannel {
    dir: PathBuf,
    duty_path: PathBuf,
    period_ns: u32,
    /// The last duty written (None: unknown, write the next one).
    duty_ns: Option<u32>,
}

impl PwmChannel {
    /// Exports (if needed), configures and enables `channel` of the chip `chip_dir` names.
    pub fn open(
        chip_dir: &Path,
        channel: u32,
        period_ns: u32,
        export_timeout_ms: u64,
        clock: &dyn Clock,
    ) -> Result<Self, BbbError> {
        let (chip, n) = resolve_chip(chip_dir)?;
        let deadline = clock.now_ns() + export_timeout_ms * 1_000_000;
        let dir = match channel_dir(&chip, n, channel) {
            Some(dir) => dir,
            None => {
                let npwm = chip.join("npwm");
                if npwm.exists() {
                    let count = sysfs::read_i64(&npwm)?;
                    if i64::from(channel) >= count {
                        let message = format!("has {count} channels, no channel {channel}");
                        return Err(BbbError::device(&chip, message));
                    }
                }
                sysfs::write_u64(&chip.join("export"), u64::from(channel))?;
                loop {
                    if let Some(dir) = channel_dir(&chip, n, channel) {
                        break dir;
                    }
                    if clock.now_ns() >= deadline {
                        let message = format!(
                            "wrote {channel} to export, but neither pwm{channel} nor \
                             pwm-{n}:{channel} appeared within {export_timeout_ms} ms"
                        );
                        return Err(BbbError::device(&chip, message));
                    }
                    clock.sleep_ns(EXPORT_POLL_NS);
                }
            }
        };
        let duty_path = dir.join("duty_cycle");
        let period_path = dir.join("period");
        // udev may still be fixing the new files' permissions: retry the first write.
        let current = loop {
            match Self::current(&period_path, &duty_path) {
                Ok(current) => break current,
                Err(BbbError::Io { error, .. })
                    if error.kind() == std::io::ErrorKind::PermissionDenied
                        && clock.now_ns() < deadline =>
                {
                    clock.sleep_ns(EXPORT_POLL_NS);
                }
                Err(e) => return Err(e),
            }
        };
        for (file, value) in setup_writes(current, period_ns) {
            let path = if file == "period" {
                &period_path
            } else {
                &duty_path
            };
            loop {
                match sysfs::write_u64(path, value) {
                    Ok(()) => break,
                    Err(BbbError::Io { error, .. })
                        if error.kind() == std::io::ErrorKind::PermissionDenied
                            && clock.now_ns() < deadline =>
                    {
                        clock.sleep_ns(EXPORT_POLL_NS);
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        let polarity = dir.join("polarity");
        if polarity.exists() && sysfs::read_trimmed(&polarity)? != "normal" {
            sysfs::write_bytes(&dir.join("enable"), b"0")?;
            sysfs::write_bytes(&polarity, b"normal")?;
        }
        sysfs::write_bytes(&dir.join("enable"), b"1")?;
        Ok(Self {
            dir,
            duty_path,
            period_ns,
            duty_ns: Some(0),
        })
    }

    /// The channel's (period, duty) in ns now.
    fn current(period: &Path, duty: &Path) -> Result<(u64, u64), BbbError> {
        let read = |p: &Path| sysfs::read_i64(p).map(|v| v.max(0) as u64);
        Ok((read(period)?, read(duty)?))
    }

    /// The channel's folder (`pwmM` or `pwm-N:M`).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn duty_path(&self) -> &Path {
        &self.duty_path
    }

    pub fn period_ns(&self) -> u32 {
        self.period_ns
    }

    /// Writes the duty (at most the period) unless it is the one last written.
    pub fn set_duty_ns(&mut self, duty_ns: u32) -> Result<(), BbbError> {
        let duty_ns = duty_ns.min(self.period_ns);
        if self.duty_ns == Some(duty_ns) {
            return Ok(());
        }
        // Unknown until the write succeeds: a failed write is retried next time.
        self.duty_ns = None;
        sysfs::write_u64(&self.duty_path, u64::from(duty_ns))?;
        self.duty_ns = Some(duty_ns);
        Ok(())
    }

    /// Forgets the last duty written (someone else wrote the file).
    pub fn invalidate(&mut self) {
        self.duty_ns = None;
    }
}

impl Drop for PwmChannel {
    fn drop(&mut self) {
        let zero = sysfs::write_bytes(&self.duty_path, b"0");
        let off = sysfs::write_bytes(&self.dir.join("enable"), b"0");
        if let Err(e) = zero.and(off) {
            tracing::error!("stopping PWM: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fake::{FakeClock, TempTree};
    use super::super::time::MonotonicClock;
    use super::*;

    use super::super::fake::{
        pwm_board as board, pwm_board_file as channel_file, PWM_BOARD_CHIP as CHIP,
    };

    /// The kernel's rule (drivers/pwm/core.c `pwm_apply_state`): a state with period 0,
    /// or a duty above its period, is EINVAL.
    fn pwm_core_accepts(period: u64, duty: u64) -> bool {
        period != 0 && duty <= period
    }

    #[test]
    fn setup_writes_pass_the_pwm_cores_check_from_every_boot_state() {
        // Fresh (period 0), ours already, a servo's 20 ms at 1.5 ms, a duty above ours.
        for start in [
            (0, 0),
            (40_000, 0),
            (20_000_000, 1_500_000),
            (50_000, 45_000),
        ] {
            let (mut period, mut duty) = start;
            for (file, value) in setup_writes(start, 40_000) {
                match file {
                    "period" => period = value,
                    _ => duty = value,
                }
                assert!(
                    pwm_core_accepts(period, duty),
                    "from {start:?}: {file} {value}"
                );
            }
            assert_eq!((period, duty), (40_000, 0));
        }
        // Duty first on a fresh channel is what the kernel refuses.
        assert!(!pwm_core_accepts(0, 0));
    }

    #[test]
    fn a_pwm_m_channel_gets_duty_period_polarity_and_enable() {
        let tree = TempTree::new("pwm-m");
        let chip = tree.pwm_chip("pwm", 0, 2);
        tree.pwm_channel(&chip, "pwm1");
        tree.write(&format!("{chip}/pwm1/polarity"), "inversed\n");
        tree.write(&format!("{chip}/pwm1/duty_cycle"), "90000\n");
        let clock = FakeClock::new(0);
        let mut ch = PwmChannel::open(&tree.path(&chip), 1, 40_000, 100, &clock).unwrap();
        assert_eq!(ch.dir(), tree.path(&format!("{chip}/pwm1")));
        for (file, want) in [
            ("period", "40000"),
            ("duty_cycle", "0"),
            ("enable", "1"),
            ("polarity", "normal"),
        ] {
            assert_eq!(tree.read(&format!("{chip}/pwm1/{file}")), want, "{file}");
        }
        assert_eq!(
            tree.read(&format!("{chip}/export")),
            "",
            "exported an exported channel"
        );
        ch.set_duty_ns(12_345).unwrap();
        assert_eq!(tree.read(&format!("{chip}/pwm1/duty_cycle")), "12345");
        ch.set_duty_ns(99_999).unwrap();
        assert_eq!(tree.read(&format!("{chip}/pwm1/duty_cycle")), "40000");
        drop(ch);
        assert_eq!(tree.read(&format!("{chip}/pwm1/enable")), "0");
        assert_eq!(tree.read(&format!("{chip}/pwm1/duty_cycle")), "0");
    }

    #[test]
    fn a_pwm_dash_channel_is_found_from_the_devices_pwm_folder() {
        let (tree, config) = board();
        let clock = FakeClock::new(0);
        let ch = PwmChannel::open(
            config.left.pwmchip.as_deref().unwrap(),
            1,
            40_000,
            100,
            &clock,
        )
        .unwrap();
        assert_eq!(ch.dir(), tree.path(&format!("{CHIP}/pwm-4:1")));
        assert_eq!(tree.read(&channel_file("pwm-4:1", "period")), "40000");
        assert_eq!(tree.read(&channel_file("pwm-4:1", "enable")), "1");
    }

    #[test]
    fn an_unexported_channel_is_exported_and_waited_for() {
        let tree = TempTree::new("pwm-export");
        let chip = tree.pwm_chip("pwm", 3, 2);
        let export = tree.path(&format!("{chip}/export"));
        let channel = tree.path(&format!("{chip}/pwm-3:1"));
        let staging = tree.path(&format!("{chip}/staging"));
        // Plays the kernel: the channel's folder appears, with its files, once its number
        // is exported (made aside and renamed in, so the driver never sees it half made).
        let kernel = std::thread::spawn(move || {
            for _ in 0..2000 {
                if std::fs::read_to_string(&export).is_ok_and(|s| s.trim() == "1") {
                    std::fs::create_dir_all(&staging).unwrap();
                    for f in ["period", "duty_cycle", "enable"] {
                        std::fs::write(staging.join(f), "0\n").unwrap();
                    }
                    std::fs::rename(&staging, &channel).unwrap();
                    return true;
                }
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            false
        });
        let ch = PwmChannel::open(&tree.path(&chip), 1, 40_000, 2000, &MonotonicClock).unwrap();
        assert!(kernel.join().unwrap());
        assert_eq!(ch.dir(), tree.path(&format!("{chip}/pwm-3:1")));
        assert_eq!(tree.read(&format!("{chip}/pwm-3:1/period")), "40000");
        assert_eq!(tree.read(&format!("{chip}/pwm-3:1/enable")), "1");
    }

    #[test]
    fn chips_and_channels_that_are_not_there_are_named() {
        let tree = TempTree::new("pwm-missing");
        let chip = tree.pwm_chip("pwm", 3, 2);
        let clock = FakeClock::new(0);
        let e = PwmChannel::open(&tree.path(&chip), 0, 40_000, 50, &clock).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "{}: wrote 0 to export, but neither pwm0 nor pwm-3:0 appeared within 50 ms",
                tree.path(&chip).display()
            )
        );
        assert_eq!(tree.read(&format!("{chip}/export")), "0");
        let e = PwmChannel::open(&tree.path(&chip), 2, 40_000, 50, &clock).unwrap_err();
        assert!(
            e.to_string().ends_with("has 2 channels, no channel 2"),
            "{e}"
        );
        let e = PwmChannel::open(&tree.path("nowhere"), 0, 40_000, 50, &clock).unwrap_err();
        assert!(
            e.to_string().starts_with(&format!(
                "{}: cannot list it",
                tree.path("nowhere").display()
            )),
            "{e}"
        );
        tree.pwm_chip("two", 1, 2);
        tree.pwm_chip("two", 2, 2);
        let e = PwmChannel::open(&tree.path("two"), 0, 40_000, 50, &clock).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("holds 2 pwmchip folders: name one of them"),
            "{e}"
        );
    }
}
