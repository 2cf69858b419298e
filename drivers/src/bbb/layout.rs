//! Where the board's devices sit, on either kernel generation the BeagleBone Blue ships.
//!
//! # Design
//!
//! - **A root.** Every `/sys`, `/dev` and `/proc` path is looked up under a [`SysRoot`]:
//!   `/` on the robot, a copy of a board's tree in tests and in `mbot hw check --root`.
//! - **Two layouts.** The 4.19-ti kernels of the course images show eQEP `n` as a platform
//!   device with `enabled` and `position` files (librobotcontrol's encoder_eqep.c); 5.10-ti
//!   and later move it to the counter subsystem (`/sys/bus/counter/devices/counterN`,
//!   mainline ti-eqep). [`Layout::detect`] tells them apart by the kernel release, and by
//!   the counter bus where the release cannot be read.
//! - **Devices by name, never by number.** 5.10-ti nests the PWM device under
//!   `ocp/48000000.interconnect/.../48302000.target-module/...` where 4.19 has
//!   `ocp/48302000.epwmss/...`, and both number chips and counters in probe order. So a
//!   PWM chip is the `/sys/class/pwm/pwmchip*` whose device is `48302200.pwm`, and a
//!   counter the one whose device (its `device` link, its parent folder, or its `name`)
//!   is eQEP0's. Devices are matched by their unit address, the part before the dot: the
//!   4.19 tree calls eQEP0's node `eqep@48300180` (device `48300180.eqep`), the 5.10 tree
//!   `counter@180` (device `48300180.counter`, which ti-eqep also gives as the counter's
//!   `name`).

use super::error::BbbError;
use std::path::{Path, PathBuf};

/// The folder every absolute device path is looked up under.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SysRoot {
    dir: PathBuf,
}

impl SysRoot {
    /// The running system's own tree.
    pub fn real() -> Self {
        Self::at("/")
    }

    pub fn at(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `path` (absolute, as the config and the kernel's docs write it) under the root.
    pub fn path(&self, path: &Path) -> PathBuf {
        if self.dir == Path::new("/") {
            return path.to_path_buf();
        }
        self.dir.join(path.strip_prefix("/").unwrap_or(path))
    }
}

/// The board's sysfs layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// 4.19-ti: eQEP `enabled`/`position` files.
    Eqep419,
    /// 5.10-ti and later: the counter subsystem.
    Counter510,
}

impl Layout {
    /// As `mbot hw check --json` names it.
    pub fn name(self) -> &'static str {
        match self {
            Layout::Eqep419 => "4.19",
            Layout::Counter510 => "5.10+",
        }
    }

    /// The layout of the tree under `root`.
    pub fn detect(root: &SysRoot) -> Self {
        match kernel_release(root).as_deref().and_then(major_minor) {
            Some(version) if version >= (5, 10) => Layout::Counter510,
            // A kernel between the two with the counter bus (5.4 has ti-eqep) reads as 5.x.
            _ if root.path(Path::new(COUNTER_DEVICES)).is_dir() => Layout::Counter510,
            _ => Layout::Eqep419,
        }
    }
}

const COUNTER_DEVICES: &str = "/sys/bus/counter/devices";
const PWM_CLASS: &str = "/sys/class/pwm";
const PLATFORM_DEVICES: &str = "/sys/bus/platform/devices";

/// The running kernel's release (`uname -r`), where the tree shows it.
pub fn kernel_release(root: &SysRoot) -> Option<String> {
    let path = root.path(Path::new("/proc/sys/kernel/osrelease"));
    let text = std::fs::read_to_string(path).ok()?;
    Some(text.trim().to_string()).filter(|s| !s.is_empty())
}

/// "5.10.168-ti-r71" is (5, 10).
fn major_minor(release: &str) -> Option<(u32, u32)> {
    let mut parts = release.split(|c: char| !c.is_ascii_digit());
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next()?.parse().ok()?;
    Some((major, minor))
}

/// The name of the device a sysfs entry belongs to: its `device` link's target, else the
/// folder the entry really sits in.
fn device_of(entry: &Path, levels_up: usize) -> Option<String> {
    if let Ok(target) = std::fs::read_link(entry.join("device")) {
        return target.file_name()?.to_str().map(str::to_string);
    }
    let real = std::fs::canonicalize(entry).ok()?;
    let mut dir = real.as_path();
    for _ in 0..levels_up {
        dir = dir.parent()?;
    }
    dir.file_name()?.to_str().map(str::to_string)
}

/// Whether two device names are the same unit: `48300180.eqep` is `48300180.counter`.
pub fn same_unit(a: &str, b: &str) -> bool {
    let unit = |s: &str| s.split('.').next().unwrap_or(s).to_string();
    unit(a) == unit(b)
}

/// Entries of `dir` whose names start with `prefix`, sorted.
fn entries(dir: &Path, prefix: &str) -> Result<Vec<PathBuf>, std::io::Error> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(prefix))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// The `pwmchipN` of PWM device `device` (e.g. `48302200.pwm`), as `/sys/class/pwm/pwmchipN`.
pub fn find_pwm_chip(root: &SysRoot, device: &str) -> Result<PathBuf, BbbError> {
    let class = root.path(Path::new(PWM_CLASS));
    let chips = entries(&class, "pwmchip")
        .map_err(|e| BbbError::io(&class, "cannot list the PWM chips", e))?;
    let mut seen = Vec::new();
    for chip in chips {
        // .../48302200.pwm/pwm/pwmchipN: the device is two folders up.
        let of = device_of(&chip, 2);
        if of.as_deref().is_some_and(|of| same_unit(of, device)) {
            return Ok(chip);
        }
        let name = chip.file_name().unwrap_or_default().to_string_lossy();
        seen.push(format!("{name} of {}", of.as_deref().unwrap_or("?")));
    }
    let seen = if seen.is_empty() {
        "there is none".to_string()
    } else {
        format!("there are {}", seen.join(", "))
    };
    Err(BbbError::device(
        &class,
        format!(
            "no pwmchip of {device} ({seen}): is the PWM enabled in the device tree? \
             (or name the chip with the motor's `pwmchip`)"
        ),
    ))
}

/// Where an eQEP unit's count is read, and the folder of its control files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EqepFiles {
    /// `position` (4.19) or `count0/count` (5.10+).
    pub count: PathBuf,
}

/// Finds eQEP unit `eqep` (e.g. `48300180.eqep`) in `layout`.
pub fn find_eqep(root: &SysRoot, layout: Layout, eqep: &str) -> Result<EqepFiles, BbbError> {
    match layout {
        Layout::Eqep419 => {
            let dev = root.path(Path::new(PLATFORM_DEVICES)).join(eqep);
            // The 4.19 device is named as the config names it (`48300180.eqep`).
            let count = dev.join("position");
            if count.is_file() {
                return Ok(EqepFiles { count });
            }
            Err(BbbError::device(
                &count,
                "missing: the 4.19 eQEP driver shows a `position` file here (is the eQEP \
                 enabled in the device tree?)",
            ))
        }
        Layout::Counter510 => {
            let bus = root.path(Path::new(COUNTER_DEVICES));
            let counters = entries(&bus, "counter").map_err(|e| {
                BbbError::io(&bus, "cannot list the counters (is ti-eqep loaded?)", e)
            })?;
            let mut seen = Vec::new();
            for counter in counters {
                let name = std::fs::read_to_string(counter.join("name"))
                    .map(|s| s.trim().to_string())
                    .ok();
                // .../48300180.eqep/counterN: the device is the folder it sits in.
                let of = device_of(&counter, 1);
                let matches = |n: &Option<String>| n.as_deref().is_some_and(|n| same_unit(n, eqep));
                if matches(&name) || matches(&of) {
                    return Ok(EqepFiles {
                        count: counter.join("count0/count"),
                    });
                }
                let label = counter.file_name().unwrap_or_default().to_string_lossy();
                seen.push(format!(
                    "{label} of {}",
                    of.or(name).as_deref().unwrap_or("?")
                ));
            }
            let seen = if seen.is_empty() {
                "there is none".to_string()
            } else {
                format!("there are {}", seen.join(", "))
            };
            Err(BbbError::device(
                &bus,
                format!("no counter of {eqep} ({seen}): is ti-eqep loaded?"),
            ))
        }
    }
}

/// The kernel driver bound to I2C device `bus_number-address` (e.g. `2-0068`), if any.
pub fn i2c_driver(root: &SysRoot, bus_number: u32, address: u8) -> Option<String> {
    let link = root
        .path(Path::new("/sys/bus/i2c/devices"))
        .join(format!("{bus_number}-{address:04x}"))
        .join("driver");
    let target = std::fs::read_link(link).ok()?;
    target.file_name()?.to_str().map(str::to_string)
}

#[cfg(test)]
mod tests {
    use super::super::fake::TempTree;
    use super::*;

    #[test]
    fn paths_are_prefixed_by_the_root_but_not_on_the_robot() {
        let p = Path::new("/sys/class/pwm");
        assert_eq!(SysRoot::real().path(p), p);
        assert_eq!(
            SysRoot::at("/tmp/board").path(p),
            Path::new("/tmp/board/sys/class/pwm")
        );
    }

    #[test]
    fn units_match_by_address_across_the_two_device_trees() {
        assert!(same_unit("48300180.eqep", "48300180.counter"));
        assert!(same_unit("48302200.pwm", "48302200.pwm"));
        assert!(!same_unit("48300180.eqep", "48302180.eqep"));
    }

    #[test]
    fn the_layout_follows_the_kernel_release_then_the_counter_bus() {
        let tree = TempTree::new("layout");
        let root = SysRoot::at(tree.root());
        assert_eq!(Layout::detect(&root), Layout::Eqep419);
        tree.mkdir("sys/bus/counter/devices");
        assert_eq!(Layout::detect(&root), Layout::Counter510);
        tree.write("proc/sys/kernel/osrelease", "4.19.94-ti-r42\n");
        assert_eq!(
            Layout::detect(&root).name(),
            "5.10+",
            "4.19 has no counter bus"
        );
        std::fs::remove_dir_all(tree.path("sys/bus/counter")).unwrap();
        assert_eq!(Layout::detect(&root).name(), "4.19");
        tree.write("proc/sys/kernel/osrelease", "5.10.168-ti-r71\n");
        assert_eq!(Layout::detect(&root), Layout::Counter510);
        tree.write("proc/sys/kernel/osrelease", "6.1.83-ti-r32\n");
        assert_eq!(Layout::detect(&root), Layout::Counter510);
        assert_eq!(major_minor("5.4.106"), Some((5, 4)));
        assert_eq!(major_minor("junk"), None);
    }
}
