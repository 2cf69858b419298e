//! What of the board's devices is there, for `mbot hw check`: the kernel's layout, and one
//! entry per device with where it was looked for and what was found, or what is missing.
//!
//! It fails wherever the driver would, and changes nothing: the PWM chip and channel are
//! found as the driver finds them but not exported; GPIO lines are probed with the
//! read-only line-info ioctls, v2 then v1, as the driver's request is ([`probe_line`]),
//! never requested; the counters are read, not enabled; the serial port is not opened
//! (opening it would raise DTR and stop a spinning LIDAR; the LIDAR's health is checked
//! when the driver starts). The IMU's `WHO_AM_I`, a read-only register, is read. GPIO
//! chips and I2C buses come through seams ([`ChipOpener`], [`I2cOpener`]), so the check
//! runs in tests against each kernel's fakes.

use super::config::{BbbConfig, BbbEncoderConfig, BbbMotorConfig, GpioLineConfig};
use super::eqep::count_file;
use super::error::BbbError;
use super::gpio::{probe_line, Abi, ChipOpener};
use super::i2c::I2cOpener;
use super::layout::{kernel_release, Layout, SysRoot};
use super::motors::pwm_chip;
use super::mpu9250::{chip_name, reg, unknown_chip};
use super::pwm::{channel_dir, resolve_chip};
use super::sysfs;
use std::os::unix::fs::FileTypeExt;
use std::path::Path;

/// One device's state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceCheck {
    /// e.g. "left motor PWM", "IMU".
    pub device: String,
    /// Where it was looked for (under the root).
    pub path: String,
    /// What was found, or what is missing.
    pub result: Result<String, String>,
}

/// The board as the check saw it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckReport {
    pub layout: Layout,
    /// The kernel's release, where the tree shows it.
    pub kernel: Option<String>,
    pub devices: Vec<DeviceCheck>,
}

impl CheckReport {
    pub fn missing(&self) -> usize {
        self.devices.iter().filter(|d| d.result.is_err()).count()
    }
}

/// Looks at every device `config` names, under `root`.
pub fn check(
    config: &BbbConfig,
    root: &SysRoot,
    gpio: &mut dyn ChipOpener,
    i2c: &mut dyn I2cOpener,
) -> CheckReport {
    let layout = Layout::detect(root);
    let m = &config.motors;
    let mut devices = Vec::new();
    let mut add = |device: &str, (path, result): (String, Result<String, String>)| {
        devices.push(DeviceCheck {
            device: device.to_string(),
            path,
            result,
        })
    };
    add("left motor PWM", pwm(&m.left, root));
    add("right motor PWM", pwm(&m.right, root));
    add("motor standby line", line(&m.standby, gpio));
    add("left motor in_a line", line(&m.left.in_a, gpio));
    add("left motor in_b line", line(&m.left.in_b, gpio));
    add("right motor in_a line", line(&m.right.in_a, gpio));
    add("right motor in_b line", line(&m.right.in_b, gpio));
    add("left encoder", encoder(&config.encoders.left, root, layout));
    add(
        "right encoder",
        encoder(&config.encoders.right, root, layout),
    );
    add("IMU", imu(config, i2c));
    add("LIDAR", lidar(config, root));
    CheckReport {
        layout,
        kernel: kernel_release(root),
        devices,
    }
}

fn text(e: BbbError) -> String {
    e.to_string()
}

fn shown(path: &Path) -> String {
    path.display().to_string()
}

fn pwm(motor: &BbbMotorConfig, root: &SysRoot) -> (String, Result<String, String>) {
    let chip_dir = match pwm_chip(motor, root) {
        Ok(dir) => dir,
        Err(e) => {
            let path = e.path().map(shown).unwrap_or_default();
            return (path, Err(text(e)));
        }
    };
    let result = (|| {
        let (chip, n) = resolve_chip(&chip_dir).map_err(text)?;
        let ch = motor.channel;
        let npwm = chip.join("npwm");
        let count = if npwm.exists() {
            Some(sysfs::read_i64(&npwm).map_err(text)?)
        } else {
            None
        };
        if let Some(dir) = channel_dir(&chip, n, ch) {
            let value = |name: &str| sysfs::read_trimmed(&dir.join(name)).map_err(text);
            let enabled = if value("enable")? == "1" {
                "enabled"
            } else {
                "disabled"
            };
            return Ok(format!(
                "pwmchip{n} of {}: channel {ch} exported at {} (period {} ns, duty {} ns, \
                 {enabled})",
                motor.pwm_device,
                dir.display(),
                value("period")?,
                value("duty_cycle")?
            ));
        }
        match count {
            Some(c) if i64::from(ch) >= c => Err(format!(
                "{}: has {c} channels, no channel {ch}",
                chip.display()
            )),
            _ => Ok(format!(
                "pwmchip{n} of {} at {}; channel {ch} not exported yet (the driver writes \
                 {ch} to {})",
                motor.pwm_device,
                chip.display(),
                chip.join("export").display()
            )),
        }
    })();
    (shown(&chip_dir), result)
}

fn line(config: &GpioLineConfig, gpio: &mut dyn ChipOpener) -> (String, Result<String, String>) {
    let path = shown(&config.chip);
    let result = (|| {
        let chip = gpio.open_chip(&config.chip).map_err(text)?;
        let probe = probe_line(chip.as_ref(), config.line).map_err(text)?;
        let abi = match probe.abi {
            Abi::V2 => "uAPI v2",
            Abi::V1 => "uAPI v1 (this kernel has no v2)",
        };
        if probe.line.used {
            let who = if probe.line.consumer.is_empty() {
                "someone".to_string()
            } else {
                format!("'{}'", probe.line.consumer)
            };
            return Err(format!(
                "{path}: line {} of {} [{}] is held by {who}",
                config.line, probe.chip.name, probe.chip.label
            ));
        }
        Ok(format!(
            "line {} of {} [{}] ({} lines), free, {abi}",
            config.line, probe.chip.name, probe.chip.label, probe.chip.lines
        ))
    })();
    (path, result)
}

fn encoder(
    config: &BbbEncoderConfig,
    root: &SysRoot,
    layout: Layout,
) -> (String, Result<String, String>) {
    let path = match count_file(config, root, layout) {
        Ok(p) => p,
        Err(e) => {
            let path = e.path().map(shown).unwrap_or_default();
            return (path, Err(text(e)));
        }
    };
    let result = (|| {
        let v = sysfs::read_i64(&path).map_err(text)?;
        let dir = path.parent().unwrap_or(Path::new("/"));
        let mut notes = Vec::new();
        for name in ["enable", "enabled"] {
            if sysfs::read_trimmed(&dir.join(name)).is_ok_and(|s| s == "0") {
                notes.push("off (the driver turns it on)".to_string());
            }
        }
        if let Ok(ceiling) = sysfs::read_i64(&dir.join("ceiling")) {
            if ceiling == 0 {
                let full = config.modulus - 1;
                notes.push(format!("ceiling 0 (the driver writes {full})"));
            } else if i128::from(ceiling) + 1 != i128::from(config.modulus) {
                return Err(format!(
                    "{}: ceiling {ceiling}, but the config's modulus is {} (another program \
                     set it: write {} to it, or set `modulus` to match)",
                    dir.join("ceiling").display(),
                    config.modulus,
                    config.modulus - 1
                ));
            }
        }
        let notes = if notes.is_empty() {
            String::new()
        } else {
            format!("; {}", notes.join(", "))
        };
        Ok(format!(
            "{} of {} reads {v}{notes}",
            path.display(),
            config.eqep
        ))
    })();
    (shown(&path), result)
}

fn imu(config: &BbbConfig, i2c: &mut dyn I2cOpener) -> (String, Result<String, String>) {
    let i = &config.imu;
    let path = shown(&i.bus);
    let result = (|| {
        let mut dev = i2c.open(&i.bus, i.address, i.force).map_err(text)?;
        let mut who = [0u8];
        dev.read_regs(reg::WHO_AM_I, &mut who).map_err(text)?;
        let Some(chip) = chip_name(who[0]) else {
            return Err(format!(
                "{path}: device {:#04x}: {}",
                i.address,
                unknown_chip(who[0])
            ));
        };
        Ok(format!(
            "{chip} (WHO_AM_I {:#04x}) at {:#04x} on {path}",
            who[0], i.address
        ))
    })();
    (path, result)
}

fn is_char_device(path: &Path, what: &str) -> Result<(), String> {
    match std::fs::metadata(path) {
        Ok(meta) if meta.file_type().is_char_device() => Ok(()),
        Ok(_) => Err(format!(
            "{}: exists but is not a character device ({what})",
            path.display()
        )),
        Err(e) => Err(format!("{}: missing ({what}): {e}", path.display())),
    }
}

fn lidar(config: &BbbConfig, root: &SysRoot) -> (String, Result<String, String>) {
    let l = &config.lidar;
    let port = root.path(&l.port);
    if !l.enabled {
        let found = "disabled in the config (bbb.lidar.enabled = false)".to_string();
        return (shown(&port), Ok(found));
    }
    let what = "the LIDAR's serial port: is the USB adapter plugged in?";
    let result = is_char_device(&port, what).map(|()| {
        format!(
            "{} is there (not opened: the driver checks the LIDAR's health when it starts)",
            port.display()
        )
    });
    (shown(&port), result)
}
