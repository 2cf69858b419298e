//! GPIO output lines through the GPIO character device (`/dev/gpiochipN`, uAPI v2).
//!
//! A line is requested once, as an output with its initial level, and the kernel hands
//! back a file descriptor that owns it: nobody else can drive the line while we hold it,
//! and closing the descriptor (or dying) releases it. Setting the level is one
//! `GPIO_V2_LINE_SET_VALUES_IOCTL` on that descriptor, no allocation.
//!
//! The structs mirror `<linux/gpio.h>`; their sizes are asserted at compile time, and the
//! ioctl numbers are built the way `asm-generic/ioctl.h` builds them (x86 and ARM share
//! it). The sysfs GPIO interface is not used: it is deprecated, and a line exported there
//! is busy for the character device.
//!
//! [`OutputLine`] is what the motor driver sees, so tests use a fake line that records
//! its levels ([`super::fake::FakeLine`]) and the emergency stopper gets its own handle on
//! the standby line ([`OutputLine::duplicate`]: a second descriptor of the same request).

use super::error::BbbError;
use mbot_runtime::config::GpioLineConfig;
use std::fs::{File, OpenOptions};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};

/// A line the driver sets high or low.
pub trait OutputLine: Send {
    fn set(&mut self, high: bool) -> Result<(), BbbError>;
    /// Another handle driving the same line (for a second thread).
    fn duplicate(&self) -> Result<Box<dyn OutputLine>, BbbError>;
}

/// Makes the output lines a driver needs (the character device, or fakes in tests).
pub trait LineOpener {
    /// Requests `line` as an output at `initial_high`; `role` names it in errors.
    fn open(
        &mut self,
        line: &GpioLineConfig,
        role: &str,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, BbbError>;
}

/// Opens real lines through `/dev/gpiochipN`.
#[derive(Debug, Default)]
pub struct CdevLines;

impl LineOpener for CdevLines {
    fn open(
        &mut self,
        line: &GpioLineConfig,
        role: &str,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, BbbError> {
        Ok(Box::new(CdevLine::request(line, role, initial_high)?))
    }
}

const GPIO_MAX_NAME_SIZE: usize = 32;
const GPIO_V2_LINES_MAX: usize = 64;
const GPIO_V2_LINE_NUM_ATTRS_MAX: usize = 10;
const GPIO_V2_LINE_FLAG_OUTPUT: u64 = 1 << 3;
const GPIO_V2_LINE_ATTR_ID_OUTPUT_VALUES: u32 = 2;

#[repr(C)]
#[derive(Clone, Copy, Default)]
struct LineAttribute {
    id: u32,
    padding: u32,
    /// The kernel's union of flags, values and debounce period; values here.
    value: u64,
}

#[repr(C)]
#[derive(Clone, Copy, Default)]
struct LineConfigAttribute {
    attr: LineAttribute,
    mask: u64,
}

#[repr(C)]
struct LineConfig {
    flags: u64,
    num_attrs: u32,
    padding: [u32; 5],
    attrs: [LineConfigAttribute; GPIO_V2_LINE_NUM_ATTRS_MAX],
}

#[repr(C)]
struct LineRequest {
    offsets: [u32; GPIO_V2_LINES_MAX],
    consumer: [u8; GPIO_MAX_NAME_SIZE],
    config: LineConfig,
    num_lines: u32,
    event_buffer_size: u32,
    padding: [u32; 5],
    fd: i32,
}

#[repr(C)]
struct LineValues {
    bits: u64,
    mask: u64,
}

#[repr(C)]
struct RawChipInfo {
    name: [u8; GPIO_MAX_NAME_SIZE],
    label: [u8; GPIO_MAX_NAME_SIZE],
    lines: u32,
}

const _: () = assert!(core::mem::size_of::<LineAttribute>() == 16);
const _: () = assert!(core::mem::size_of::<LineConfigAttribute>() == 24);
const _: () = assert!(core::mem::size_of::<LineConfig>() == 272);
const _: () = assert!(core::mem::size_of::<LineRequest>() == 592);
const _: () = assert!(core::mem::size_of::<LineValues>() == 16);
const _: () = assert!(core::mem::size_of::<RawChipInfo>() == 68);

const fn ioc(dir: u32, nr: u32, size: usize) -> u32 {
    (dir << 30) | ((size as u32) << 16) | (0xB4 << 8) | nr
}
const IOC_READ: u32 = 2;
const IOC_READ_WRITE: u32 = 3;
const GPIO_GET_CHIPINFO_IOCTL: u32 = ioc(IOC_READ, 0x01, 68);
const GPIO_V2_GET_LINE_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x07, 592);
const GPIO_V2_LINE_SET_VALUES_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x0F, 16);

/// What a chip says of itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChipInfo {
    pub name: String,
    pub label: String,
    pub lines: u32,
}

fn c_text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

fn open_chip(chip: &Path, why: &str) -> Result<File, BbbError> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .open(chip)
        .map_err(|e| BbbError::io(chip, format!("cannot open the GPIO chip ({why})"), e))
}

fn query_chip(file: &File, chip: &Path) -> Result<ChipInfo, BbbError> {
    let mut info = RawChipInfo {
        name: [0; GPIO_MAX_NAME_SIZE],
        label: [0; GPIO_MAX_NAME_SIZE],
        lines: 0,
    };
    // SAFETY: the request's size matches `RawChipInfo`, which the kernel fills.
    let rc = unsafe { libc::ioctl(file.as_raw_fd(), GPIO_GET_CHIPINFO_IOCTL as _, &mut info) };
    if rc < 0 {
        let e = std::io::Error::last_os_error();
        return Err(BbbError::io(
            chip,
            "is not a GPIO chip (GPIO_GET_CHIPINFO)",
            e,
        ));
    }
    Ok(ChipInfo {
        name: c_text(&info.name),
        label: c_text(&info.label),
        lines: info.lines,
    })
}

/// Reads a chip's name, label and line count.
pub fn chip_info(chip: &Path) -> Result<ChipInfo, BbbError> {
    let file = open_chip(chip, "to read its info")?;
    query_chip(&file, chip)
}

/// One output line held through the character device.
#[derive(Debug)]
pub struct CdevLine {
    fd: OwnedFd,
    chip: PathBuf,
    line: u32,
}

impl CdevLine {
    /// Requests `config`'s line as an output driven to `initial_high`.
    pub fn request(
        config: &GpioLineConfig,
        role: &str,
        initial_high: bool,
    ) -> Result<Self, BbbError> {
        let chip = config.chip.as_path();
        let line = config.line;
        let file = open_chip(chip, &format!("for line {line}, {role}"))?;
        let mut consumer = [0u8; GPIO_MAX_NAME_SIZE];
        consumer[..4].copy_from_slice(b"mbot");
        let mut attrs = [LineConfigAttribute::default(); GPIO_V2_LINE_NUM_ATTRS_MAX];
        attrs[0] = LineConfigAttribute {
            attr: LineAttribute {
                id: GPIO_V2_LINE_ATTR_ID_OUTPUT_VALUES,
                padding: 0,
                value: u64::from(initial_high),
            },
            mask: 1,
        };
        let mut offsets = [0u32; GPIO_V2_LINES_MAX];
        offsets[0] = line;
        let mut req = LineRequest {
            offsets,
            consumer,
            config: LineConfig {
                flags: GPIO_V2_LINE_FLAG_OUTPUT,
                num_attrs: 1,
                padding: [0; 5],
                attrs,
            },
            num_lines: 1,
            event_buffer_size: 0,
            padding: [0; 5],
            fd: -1,
        };
        // SAFETY: `req` is a `gpio_v2_line_request` (size asserted above); the kernel
        // reads it and writes the line's descriptor into `req.fd`.
        let rc = unsafe { libc::ioctl(file.as_raw_fd(), GPIO_V2_GET_LINE_IOCTL as _, &mut req) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            let why = match e.raw_os_error() {
                Some(libc::EBUSY) => {
                    " (another program holds it, or it is exported in /sys/class/gpio)".into()
                }
                Some(libc::EINVAL) => match query_chip(&file, chip) {
                    Ok(info) => format!(
                        " ({} has lines 0 to {})",
                        info.label,
                        info.lines.saturating_sub(1)
                    ),
                    Err(_) => String::new(),
                },
                _ => String::new(),
            };
            let action = format!("cannot request line {line} ({role}) as an output{why}");
            return Err(BbbError::io(chip, action, e));
        }
        if req.fd < 0 {
            let message = format!("the kernel gave no descriptor for line {line} ({role})");
            return Err(BbbError::device(chip, message));
        }
        // SAFETY: the kernel just opened this descriptor for us; nothing else owns it.
        let fd = unsafe { OwnedFd::from_raw_fd(req.fd) };
        Ok(Self {
            fd,
            chip: chip.to_path_buf(),
            line,
        })
    }
}

impl OutputLine for CdevLine {
    fn set(&mut self, high: bool) -> Result<(), BbbError> {
        let mut values = LineValues {
            bits: u64::from(high),
            mask: 1,
        };
        // SAFETY: `values` is a `gpio_v2_line_values` (size asserted above).
        let rc = unsafe {
            libc::ioctl(
                self.fd.as_raw_fd(),
                GPIO_V2_LINE_SET_VALUES_IOCTL as _,
                &mut values,
            )
        };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            let action = format!("cannot set line {} {}", self.line, level(high));
            return Err(BbbError::io(&self.chip, action, e));
        }
        Ok(())
    }

    fn duplicate(&self) -> Result<Box<dyn OutputLine>, BbbError> {
        let fd = self.fd.try_clone().map_err(|e| {
            BbbError::io(
                &self.chip,
                format!("cannot duplicate line {}", self.line),
                e,
            )
        })?;
        Ok(Box::new(Self {
            fd,
            chip: self.chip.clone(),
            line: self.line,
        }))
    }
}

fn level(high: bool) -> &'static str {
    if high {
        "high"
    } else {
        "low"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ioctl_numbers_are_the_kernels() {
        // From <linux/gpio.h>, printed by a C program on x86_64 (ARM encodes them alike).
        assert_eq!(GPIO_V2_GET_LINE_IOCTL, 0xC250_B407);
        assert_eq!(GPIO_V2_LINE_SET_VALUES_IOCTL, 0xC010_B40F);
        assert_eq!(GPIO_GET_CHIPINFO_IOCTL, 0x8044_B401);
    }

    #[test]
    fn a_missing_chip_is_named_in_the_error() {
        let config = GpioLineConfig {
            chip: PathBuf::from("/nonexistent/mbot/gpiochip9"),
            line: 20,
        };
        let e = CdevLine::request(&config, "standby", false).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with(
                "/nonexistent/mbot/gpiochip9: cannot open the GPIO chip (for line 20, standby): "
            ),
            "{text}"
        );
        assert!(text.contains("No such file"), "{text}");
        let e = chip_info(Path::new("/nonexistent/mbot/gpiochip9")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/mbot/gpiochip9"), "{e}");
    }

    #[test]
    fn a_file_that_is_not_a_chip_is_refused_with_its_path() {
        // /dev/null opens, but answers no GPIO ioctl.
        let config = GpioLineConfig {
            chip: PathBuf::from("/dev/null"),
            line: 3,
        };
        let e = CdevLine::request(&config, "motor left in_a", false).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/dev/null: cannot request line 3 (motor left in_a) as an output"),
            "{e}"
        );
        let e = chip_info(Path::new("/dev/null")).unwrap_err();
        assert!(
            e.to_string().starts_with("/dev/null: is not a GPIO chip"),
            "{e}"
        );
    }
}
