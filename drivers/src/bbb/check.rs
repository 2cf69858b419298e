//! What of the board's devices is there, for `mbot hw check`: one entry per device, with
//! what was found, or what is missing and where it was looked for.
//!
//! Nothing is changed: no PWM channel is exported, no line requested, the serial port is
//! not opened (opening it would raise DTR and stop a spinning LIDAR; the LIDAR's health is
//! checked when the driver starts). The IMU's `WHO_AM_I`, a read-only register, is read.

use super::error::BbbError;
use super::gpio;
use super::i2c::{I2cDevice, LinuxI2c};
use super::mpu9250::{reg, WHO_AM_I_MPU9250};
use super::pwm::{channel_dir, resolve_chip};
use super::sysfs;
use mbot_runtime::config::{BbbConfig, BbbEncoderConfig, BbbMotorConfig, GpioLineConfig};
use std::os::unix::fs::FileTypeExt;
use std::path::Path;

/// One device's state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceCheck {
    /// e.g. "left motor PWM", "IMU".
    pub device: String,
    /// What was found, or what is missing and the path where it was looked for.
    pub result: Result<String, String>,
}

/// Looks at every device `config` names.
pub fn check(config: &BbbConfig) -> Vec<DeviceCheck> {
    let m = &config.motors;
    let mut out = Vec::new();
    let mut add = |device: &str, result: Result<String, String>| {
        out.push(DeviceCheck {
            device: device.to_string(),
            result,
        })
    };
    add("left motor PWM", pwm(&m.left));
    add("right motor PWM", pwm(&m.right));
    add("motor standby line", line(&m.standby));
    add("left motor in_a line", line(&m.left.in_a));
    add("left motor in_b line", line(&m.left.in_b));
    add("right motor in_a line", line(&m.right.in_a));
    add("right motor in_b line", line(&m.right.in_b));
    add("left encoder", encoder(&config.encoders.left));
    add("right encoder", encoder(&config.encoders.right));
    add("IMU", imu(config));
    add("LIDAR", lidar(config));
    out
}

fn text(e: BbbError) -> String {
    e.to_string()
}

fn pwm(motor: &BbbMotorConfig) -> Result<String, String> {
    let (chip, n) = resolve_chip(&motor.pwmchip).map_err(text)?;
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
            "channel {ch} exported at {} (period {} ns, duty {} ns, {enabled})",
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
            "pwmchip{n} at {}; channel {ch} not exported yet (the driver writes {ch} to {})",
            chip.display(),
            chip.join("export").display()
        )),
    }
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

fn line(config: &GpioLineConfig) -> Result<String, String> {
    let chip = config.chip.as_path();
    is_char_device(chip, "a GPIO chip")?;
    let info = gpio::chip_info(chip).map_err(text)?;
    if config.line >= info.lines {
        return Err(format!(
            "{}: {} [{}] has {} lines, no line {}",
            chip.display(),
            info.name,
            info.label,
            info.lines,
            config.line
        ));
    }
    Ok(format!(
        "line {} of {} [{}] ({} lines) at {}",
        config.line,
        info.name,
        info.label,
        info.lines,
        chip.display()
    ))
}

fn encoder(config: &BbbEncoderConfig) -> Result<String, String> {
    let path = config.path.as_path();
    match sysfs::read_i64(path) {
        Ok(v) => Ok(format!("{} reads {v}", path.display())),
        Err(e) if !path.exists() => Err(format!(
            "{e} (kernels 4.x name .../4830x180.eqep/position, 5.x and later \
             /sys/bus/counter/devices/counterN/count0/count)"
        )),
        Err(e) => Err(e.to_string()),
    }
}

fn imu(config: &BbbConfig) -> Result<String, String> {
    let i = &config.imu;
    is_char_device(&i.bus, "an I2C bus")?;
    let mut dev = LinuxI2c::open(&i.bus, i.address).map_err(text)?;
    let mut who = [0u8];
    dev.read_regs(reg::WHO_AM_I, &mut who).map_err(text)?;
    if who[0] != WHO_AM_I_MPU9250 {
        return Err(format!(
            "{}: device {:#04x} answers WHO_AM_I {:#04x}, not the MPU-9250's {WHO_AM_I_MPU9250:#04x}",
            i.bus.display(),
            i.address,
            who[0]
        ));
    }
    Ok(format!(
        "MPU-9250 (WHO_AM_I {:#04x}) at {:#04x} on {}",
        who[0],
        i.address,
        i.bus.display()
    ))
}

fn lidar(config: &BbbConfig) -> Result<String, String> {
    let l = &config.lidar;
    if !l.enabled {
        return Ok("disabled in the config (bbb.lidar.enabled = false)".into());
    }
    is_char_device(
        &l.port,
        "the LIDAR's serial port: is the USB adapter plugged in?",
    )?;
    Ok(format!(
        "{} is there (not opened: the driver checks the LIDAR's health when it starts)",
        l.port.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::super::fake::TempTree;
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn a_fake_tree_with_some_devices_missing_is_reported_device_by_device() {
        let tree = TempTree::new("check");
        let chip = tree.pwm_chip("ehrpwm1/pwm", 4, 2);
        tree.pwm_channel(&chip, "pwm-4:0");
        tree.write(&format!("{chip}/pwm-4:0/period"), "40000\n");
        tree.write(&format!("{chip}/pwm-4:0/enable"), "1\n");
        tree.write("counter0/count0/count", "1234\n");
        tree.write("gpiochip0", "not a device");
        let mut config = BbbConfig::default();
        config.motors.left.pwmchip = tree.path("ehrpwm1/pwm");
        config.motors.right.pwmchip = tree.path(&chip);
        config.motors.standby.chip = tree.path("gpiochip0");
        config.motors.left.in_a.chip = tree.path("gpiochip2");
        config.encoders.left.path = tree.path("counter0/count0/count");
        config.encoders.right.path = tree.path("counter1/count0/count");
        config.imu.bus = tree.path("i2c-2");
        config.lidar.port = tree.path("ttyUSB0");
        let checks = check(&config);
        let result = |device: &str| {
            checks
                .iter()
                .find(|c| c.device == device)
                .unwrap_or_else(|| panic!("no check of {device}: {checks:?}"))
                .result
                .clone()
        };
        let chip_path = tree.path(&chip);
        assert_eq!(
            result("left motor PWM"),
            Ok(format!(
                "channel 0 exported at {} (period 40000 ns, duty 0 ns, enabled)",
                chip_path.join("pwm-4:0").display()
            ))
        );
        assert_eq!(
            result("right motor PWM"),
            Ok(format!(
                "pwmchip4 at {}; channel 1 not exported yet (the driver writes 1 to {})",
                chip_path.display(),
                chip_path.join("export").display()
            ))
        );
        let standby = result("motor standby line").unwrap_err();
        assert_eq!(
            standby,
            format!(
                "{}: exists but is not a character device (a GPIO chip)",
                tree.path("gpiochip0").display()
            )
        );
        let in_a = result("left motor in_a line").unwrap_err();
        assert!(
            in_a.starts_with(&format!(
                "{}: missing (a GPIO chip)",
                tree.path("gpiochip2").display()
            )),
            "{in_a}"
        );
        assert_eq!(
            result("left encoder"),
            Ok(format!(
                "{} reads 1234",
                config.encoders.left.path.display()
            ))
        );
        let right = result("right encoder").unwrap_err();
        assert!(
            right.starts_with(&config.encoders.right.path.display().to_string()),
            "{right}"
        );
        assert!(right.contains("count0/count)"), "{right}");
        let imu = result("IMU").unwrap_err();
        assert!(
            imu.starts_with(&format!(
                "{}: missing (an I2C bus)",
                config.imu.bus.display()
            )),
            "{imu}"
        );
        let lidar = result("LIDAR").unwrap_err();
        assert!(
            lidar.starts_with(&format!("{}: missing", config.lidar.port.display())),
            "{lidar}"
        );
        assert_eq!(checks.len(), 11);
    }

    #[test]
    fn a_channel_beyond_the_chip_and_a_chip_folder_without_chips_are_errors() {
        let tree = TempTree::new("check-pwm");
        let chip = tree.pwm_chip("pwm", 0, 2);
        tree.mkdir("empty/pwm");
        let mut config = BbbConfig::default();
        config.motors.left.pwmchip = tree.path(&chip);
        config.motors.left.channel = 2;
        config.motors.right.pwmchip = tree.path("empty/pwm");
        config.lidar.port = PathBuf::from("/dev/null");
        let checks = check(&config);
        assert_eq!(
            checks[0].result,
            Err(format!(
                "{}: has 2 channels, no channel 2",
                tree.path(&chip).display()
            ))
        );
        assert_eq!(
            checks[1].result,
            Err(format!(
                "{}: holds no pwmchipN folder",
                tree.path("empty/pwm").display()
            ))
        );
        assert!(checks[10]
            .result
            .as_ref()
            .is_ok_and(|s| s.starts_with("/dev/null is there")));
        config.lidar.enabled = false;
        let checks = check(&config);
        assert_eq!(
            checks[10].result,
            Ok("disabled in the config (bbb.lidar.enabled = false)".into())
        );
    }
}
