//! GPIO output lines through the GPIO character device (`/dev/gpiochipN`), on both
//! kernel generations.
//!
//! # Design
//!
//! - **Two ABIs, found by asking.** The v2 uAPI needs 5.10 or later; the 4.19-ti kernels
//!   of the course images only have v1 (the line-handle ioctls since 4.8, which
//!   librobotcontrol's gpio.c uses), and answer any v2 ioctl with EINVAL. So a line is
//!   first probed with the read-only line-info ioctls, v2 then v1 ([`probe_line`]): the
//!   one that answers is the one the request uses. `mbot hw check` probes the same way and
//!   never requests a line, so it fails exactly where the driver would, changing nothing.
//! - **Ownership.** A requested line comes back as a file descriptor that owns it: nobody
//!   else can drive the line while we hold it, and closing the descriptor (or dying)
//!   releases it. Setting the level is one ioctl on that descriptor, no allocation.
//! - **Seams.** [`GpioChip`] is one chip's ioctls (the real one in [`uapi`], fakes of each
//!   kernel in [`super::fake`]); [`OutputLine`] is what the motor driver sees, and
//!   [`LineOpener`] makes lines for it. The sysfs GPIO interface is not used: it is
//!   deprecated, and a line exported there is busy for the character device.

pub mod uapi;

use super::error::BbbError;
use super::layout::SysRoot;
use crate::bbb::config::GpioLineConfig;
use std::path::Path;

pub use uapi::CdevChip;

/// A line the driver sets high or low.
pub trait OutputLine: Send {
    fn set(&mut self, high: bool) -> Result<(), BbbError>;
    /// Another handle driving the same line (for a second thread).
    fn duplicate(&self) -> Result<Box<dyn OutputLine>, BbbError>;
}

/// Makes the output lines a driver needs.
pub trait LineOpener {
    /// Requests `line` as an output at `initial_high`; `role` names it in errors.
    fn open(
        &mut self,
        line: &GpioLineConfig,
        role: &str,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, BbbError>;
}

/// The character device's two generations of line ioctls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Abi {
    /// `GPIO_GET_LINEINFO_IOCTL` and `GPIO_GET_LINEHANDLE_IOCTL` (Linux 4.8 and later).
    V1,
    /// `GPIO_V2_GET_LINEINFO_IOCTL` and `GPIO_V2_GET_LINE_IOCTL` (Linux 5.10 and later).
    V2,
}

/// What a chip says of itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChipInfo {
    pub name: String,
    pub label: String,
    pub lines: u32,
}

/// What a line-info ioctl says of one line.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LineInfo {
    pub name: String,
    pub consumer: String,
    /// Held by someone (a kernel driver, sysfs, another program).
    pub used: bool,
}

/// One GPIO chip's ioctls; errors are the kernel's, for [`probe_line`] to read.
pub trait GpioChip {
    fn path(&self) -> &Path;
    fn info(&self) -> Result<ChipInfo, std::io::Error>;
    fn line_info(&self, abi: Abi, line: u32) -> Result<LineInfo, std::io::Error>;
    /// Requests `line` as an output driven to `initial_high`, labelled `consumer`.
    fn request_output(
        &self,
        abi: Abi,
        line: u32,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, std::io::Error>;
}

/// Opens chips by path (the real character devices, or fakes).
pub trait ChipOpener {
    fn open_chip(&mut self, path: &Path) -> Result<Box<dyn GpioChip>, BbbError>;
}

/// The real `/dev/gpiochipN` under a root.
#[derive(Debug, Clone)]
pub struct CdevChips {
    root: SysRoot,
}

impl CdevChips {
    pub fn new(root: SysRoot) -> Self {
        Self { root }
    }
}

impl ChipOpener for CdevChips {
    fn open_chip(&mut self, path: &Path) -> Result<Box<dyn GpioChip>, BbbError> {
        Ok(Box::new(CdevChip::open(&self.root.path(path))?))
    }
}

/// A line as probed: which ABI answered, and its state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LineProbe {
    pub abi: Abi,
    pub chip: ChipInfo,
    pub line: LineInfo,
}

fn not_answered(e: &std::io::Error) -> bool {
    // 4.19's gpio_ioctl ends in `return -EINVAL` for a number it does not know; a chip
    // driver that is no GPIO chip at all says ENOTTY.
    matches!(e.raw_os_error(), Some(libc::EINVAL) | Some(libc::ENOTTY))
}

/// Probes `line` of `chip` read-only: the chip's info, then line info v2, then v1.
pub fn probe_line(chip: &dyn GpioChip, line: u32) -> Result<LineProbe, BbbError> {
    let path = chip.path().to_path_buf();
    let info = chip
        .info()
        .map_err(|e| BbbError::io(&path, "is not a GPIO chip (GPIO_GET_CHIPINFO)", e))?;
    if line >= info.lines {
        let message = format!(
            "{} [{}] has {} lines (0 to {}), no line {line}",
            info.name,
            info.label,
            info.lines,
            info.lines.saturating_sub(1)
        );
        return Err(BbbError::device(&path, message));
    }
    let v2 = chip.line_info(Abi::V2, line);
    let (abi, line_info) = match v2 {
        Ok(l) => (Abi::V2, l),
        Err(e) if not_answered(&e) => match chip.line_info(Abi::V1, line) {
            Ok(l) => (Abi::V1, l),
            Err(e) => {
                let action = format!("answers neither line-info ioctl (v2, v1) for line {line}");
                return Err(BbbError::io(&path, action, e));
            }
        },
        Err(e) => {
            return Err(BbbError::io(
                &path,
                format!("cannot read line {line}'s info"),
                e,
            ));
        }
    };
    Ok(LineProbe {
        abi,
        chip: info,
        line: line_info,
    })
}

/// Probes `line` and requests it as an output through the ABI that answered.
pub fn request_output(
    chip: &dyn GpioChip,
    line: u32,
    role: &str,
    initial_high: bool,
) -> Result<Box<dyn OutputLine>, BbbError> {
    let probe = probe_line(chip, line)?;
    let path = chip.path();
    if probe.line.used {
        let holder = if probe.line.consumer.is_empty() {
            "someone (a kernel driver, or /sys/class/gpio)".to_string()
        } else {
            format!("'{}'", probe.line.consumer)
        };
        let message = format!("line {line} ({role}) is held by {holder}");
        return Err(BbbError::device(path, message));
    }
    chip.request_output(probe.abi, line, initial_high)
        .map_err(|e| {
            let why = match e.raw_os_error() {
                Some(libc::EBUSY) => " (another program took it)",
                _ => "",
            };
            let abi = match probe.abi {
                Abi::V1 => "v1 line handle",
                Abi::V2 => "v2 line request",
            };
            let action = format!("cannot request line {line} ({role}) as an output{why} ({abi})");
            BbbError::io(path, action, e)
        })
}

/// Output lines through the chips an opener gives: [`CdevChips`] on the robot.
#[derive(Debug, Clone)]
pub struct CdevLines<O: ChipOpener = CdevChips> {
    chips: O,
}

impl CdevLines<CdevChips> {
    /// The real chips under `root`.
    pub fn real(root: SysRoot) -> Self {
        Self::new(CdevChips::new(root))
    }
}

impl<O: ChipOpener> CdevLines<O> {
    pub fn new(chips: O) -> Self {
        Self { chips }
    }

    pub fn chips(&self) -> &O {
        &self.chips
    }
}

impl<O: ChipOpener> LineOpener for CdevLines<O> {
    fn open(
        &mut self,
        line: &GpioLineConfig,
        role: &str,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, BbbError> {
        let chip = self.chips.open_chip(&line.chip).map_err(|e| match e {
            BbbError::Io { path, error, .. } => BbbError::Io {
                path,
                action: format!("cannot open the GPIO chip (for line {}, {role})", line.line),
                error,
            },
            other => other,
        })?;
        request_output(chip.as_ref(), line.line, role, initial_high)
    }
}
