//! The GPIO character device's ioctls, v1 and v2, as `<linux/gpio.h>` defines them.
//!
//! The structs mirror the header's; their sizes are asserted at compile time (equal on
//! x86_64 and 32-bit ARM: every `u64` is 8-aligned in both ABIs), and the ioctl numbers
//! are built the way `asm-generic/ioctl.h` builds them (x86 and ARM share it).

use super::{Abi, ChipInfo, GpioChip, LineInfo, OutputLine};
use crate::bbb::error::BbbError;
use std::fs::{File, OpenOptions};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};

const GPIO_MAX_NAME_SIZE: usize = 32;
const GPIO_LINES_MAX: usize = 64;
const GPIO_V2_LINE_NUM_ATTRS_MAX: usize = 10;
const GPIO_V2_LINE_FLAG_USED: u64 = 1 << 0;
const GPIO_V2_LINE_FLAG_OUTPUT: u64 = 1 << 3;
const GPIO_V2_LINE_ATTR_ID_OUTPUT_VALUES: u32 = 2;
const GPIOLINE_FLAG_KERNEL: u32 = 1 << 0;
const GPIOHANDLE_REQUEST_OUTPUT: u32 = 1 << 1;
/// Who holds our lines, as `gpioinfo` shows it.
const CONSUMER: &[u8] = b"mbot";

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
    offsets: [u32; GPIO_LINES_MAX],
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

/// `struct gpio_v2_line_info`.
#[repr(C)]
struct LineInfoV2 {
    name: [u8; GPIO_MAX_NAME_SIZE],
    consumer: [u8; GPIO_MAX_NAME_SIZE],
    offset: u32,
    num_attrs: u32,
    flags: u64,
    attrs: [LineAttribute; GPIO_V2_LINE_NUM_ATTRS_MAX],
    padding: [u32; 4],
}

/// `struct gpioline_info` (v1).
#[repr(C)]
struct LineInfoV1 {
    line_offset: u32,
    flags: u32,
    name: [u8; GPIO_MAX_NAME_SIZE],
    consumer: [u8; GPIO_MAX_NAME_SIZE],
}

/// `struct gpiohandle_request` (v1).
#[repr(C)]
struct HandleRequest {
    lineoffsets: [u32; GPIO_LINES_MAX],
    flags: u32,
    default_values: [u8; GPIO_LINES_MAX],
    consumer_label: [u8; GPIO_MAX_NAME_SIZE],
    lines: u32,
    fd: i32,
}

/// `struct gpiohandle_data` (v1).
#[repr(C)]
struct HandleData {
    values: [u8; GPIO_LINES_MAX],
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
const _: () = assert!(core::mem::size_of::<LineInfoV2>() == 256);
const _: () = assert!(core::mem::size_of::<LineInfoV1>() == 72);
const _: () = assert!(core::mem::size_of::<HandleRequest>() == 364);
const _: () = assert!(core::mem::size_of::<HandleData>() == 64);
const _: () = assert!(core::mem::size_of::<RawChipInfo>() == 68);

const fn ioc(dir: u32, nr: u32, size: usize) -> u32 {
    (dir << 30) | ((size as u32) << 16) | (0xB4 << 8) | nr
}
const IOC_READ: u32 = 2;
const IOC_READ_WRITE: u32 = 3;
const GPIO_GET_CHIPINFO_IOCTL: u32 = ioc(IOC_READ, 0x01, 68);
const GPIO_GET_LINEINFO_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x02, 72);
const GPIO_GET_LINEHANDLE_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x03, 364);
const GPIOHANDLE_SET_LINE_VALUES_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x09, 64);
const GPIO_V2_GET_LINEINFO_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x05, 256);
const GPIO_V2_GET_LINE_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x07, 592);
const GPIO_V2_LINE_SET_VALUES_IOCTL: u32 = ioc(IOC_READ_WRITE, 0x0F, 16);

fn c_text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// An ioctl whose argument is `arg`, the errno on failure.
///
/// # Safety
/// `arg` must be the struct the ioctl `request` reads and writes.
unsafe fn ioctl<T>(fd: &impl AsRawFd, request: u32, arg: &mut T) -> Result<(), std::io::Error> {
    // SAFETY: the caller vouches that `arg` has the request's layout and size.
    let rc = unsafe { libc::ioctl(fd.as_raw_fd(), request as _, arg as *mut T) };
    if rc < 0 {
        Err(std::io::Error::last_os_error())
    } else {
        Ok(())
    }
}

/// A GPIO chip's character device, open.
#[derive(Debug)]
pub struct CdevChip {
    file: File,
    path: PathBuf,
}

impl CdevChip {
    pub fn open(path: &Path) -> Result<Self, BbbError> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| BbbError::io(path, "cannot open the GPIO chip", e))?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
        })
    }

    fn take_fd(&self, fd: i32, line: u32) -> Result<OwnedFd, std::io::Error> {
        if fd < 0 {
            return Err(std::io::Error::other(format!(
                "the kernel gave no descriptor for line {line}"
            )));
        }
        // SAFETY: the kernel just opened this descriptor for us; nothing else owns it.
        Ok(unsafe { OwnedFd::from_raw_fd(fd) })
    }
}

impl GpioChip for CdevChip {
    fn path(&self) -> &Path {
        &self.path
    }

    fn info(&self) -> Result<ChipInfo, std::io::Error> {
        let mut info = RawChipInfo {
            name: [0; GPIO_MAX_NAME_SIZE],
            label: [0; GPIO_MAX_NAME_SIZE],
            lines: 0,
        };
        // SAFETY: GPIO_GET_CHIPINFO fills a `gpiochip_info` (size asserted above).
        unsafe { ioctl(&self.file, GPIO_GET_CHIPINFO_IOCTL, &mut info)? };
        Ok(ChipInfo {
            name: c_text(&info.name),
            label: c_text(&info.label),
            lines: info.lines,
        })
    }

    fn line_info(&self, abi: Abi, line: u32) -> Result<LineInfo, std::io::Error> {
        match abi {
            Abi::V2 => {
                let mut info = LineInfoV2 {
                    name: [0; GPIO_MAX_NAME_SIZE],
                    consumer: [0; GPIO_MAX_NAME_SIZE],
                    offset: line,
                    num_attrs: 0,
                    flags: 0,
                    attrs: [LineAttribute::default(); GPIO_V2_LINE_NUM_ATTRS_MAX],
                    padding: [0; 4],
                };
                // SAFETY: a `gpio_v2_line_info` (size asserted above), offset filled in.
                unsafe { ioctl(&self.file, GPIO_V2_GET_LINEINFO_IOCTL, &mut info)? };
                Ok(LineInfo {
                    name: c_text(&info.name),
                    consumer: c_text(&info.consumer),
                    used: info.flags & GPIO_V2_LINE_FLAG_USED != 0,
                })
            }
            Abi::V1 => {
                let mut info = LineInfoV1 {
                    line_offset: line,
                    flags: 0,
                    name: [0; GPIO_MAX_NAME_SIZE],
                    consumer: [0; GPIO_MAX_NAME_SIZE],
                };
                // SAFETY: a `gpioline_info` (size asserted above), offset filled in.
                unsafe { ioctl(&self.file, GPIO_GET_LINEINFO_IOCTL, &mut info)? };
                Ok(LineInfo {
                    name: c_text(&info.name),
                    consumer: c_text(&info.consumer),
                    used: info.flags & GPIOLINE_FLAG_KERNEL != 0,
                })
            }
        }
    }

    fn request_output(
        &self,
        abi: Abi,
        line: u32,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, std::io::Error> {
        let mut consumer = [0u8; GPIO_MAX_NAME_SIZE];
        consumer[..CONSUMER.len()].copy_from_slice(CONSUMER);
        let fd = match abi {
            Abi::V2 => {
                let mut attrs = [LineConfigAttribute::default(); GPIO_V2_LINE_NUM_ATTRS_MAX];
                attrs[0] = LineConfigAttribute {
                    attr: LineAttribute {
                        id: GPIO_V2_LINE_ATTR_ID_OUTPUT_VALUES,
                        padding: 0,
                        value: u64::from(initial_high),
                    },
                    mask: 1,
                };
                let mut offsets = [0u32; GPIO_LINES_MAX];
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
                // SAFETY: a `gpio_v2_line_request` (size asserted above); the kernel
                // writes the line's descriptor into `req.fd`.
                unsafe { ioctl(&self.file, GPIO_V2_GET_LINE_IOCTL, &mut req)? };
                self.take_fd(req.fd, line)?
            }
            Abi::V1 => {
                let mut lineoffsets = [0u32; GPIO_LINES_MAX];
                lineoffsets[0] = line;
                let mut default_values = [0u8; GPIO_LINES_MAX];
                default_values[0] = u8::from(initial_high);
                let mut req = HandleRequest {
                    lineoffsets,
                    flags: GPIOHANDLE_REQUEST_OUTPUT,
                    default_values,
                    consumer_label: consumer,
                    lines: 1,
                    fd: -1,
                };
                // SAFETY: a `gpiohandle_request` (size asserted above); the kernel writes
                // the handle's descriptor into `req.fd`.
                unsafe { ioctl(&self.file, GPIO_GET_LINEHANDLE_IOCTL, &mut req)? };
                self.take_fd(req.fd, line)?
            }
        };
        Ok(Box::new(CdevLine {
            fd,
            abi,
            chip: self.path.clone(),
            line,
        }))
    }
}

/// One output line held through the character device.
#[derive(Debug)]
pub struct CdevLine {
    fd: OwnedFd,
    abi: Abi,
    chip: PathBuf,
    line: u32,
}

impl OutputLine for CdevLine {
    fn set(&mut self, high: bool) -> Result<(), BbbError> {
        let result = match self.abi {
            Abi::V2 => {
                let mut values = LineValues {
                    bits: u64::from(high),
                    mask: 1,
                };
                // SAFETY: a `gpio_v2_line_values` (size asserted above).
                unsafe { ioctl(&self.fd, GPIO_V2_LINE_SET_VALUES_IOCTL, &mut values) }
            }
            Abi::V1 => {
                let mut data = HandleData {
                    values: [0; GPIO_LINES_MAX],
                };
                data.values[0] = u8::from(high);
                // SAFETY: a `gpiohandle_data` (size asserted above).
                unsafe { ioctl(&self.fd, GPIOHANDLE_SET_LINE_VALUES_IOCTL, &mut data) }
            }
        };
        result.map_err(|e| {
            let level = if high { "high" } else { "low" };
            BbbError::io(
                &self.chip,
                format!("cannot set line {} {level}", self.line),
                e,
            )
        })
    }

    fn duplicate(&self) -> Result<Box<dyn OutputLine>, BbbError> {
        let fd = self.fd.try_clone().map_err(|e| {
            let action = format!("cannot duplicate line {}", self.line);
            BbbError::io(&self.chip, action, e)
        })?;
        Ok(Box::new(Self {
            fd,
            abi: self.abi,
            chip: self.chip.clone(),
            line: self.line,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{probe_line, request_output};
    use super::*;

    /// The numbers `<linux/gpio.h>` gives (printed by a C program on x86_64; ARM encodes
    /// them alike): v2 from 5.10, v1 from 4.8 (librobotcontrol's gpio.c uses the v1 ones).
    #[test]
    fn ioctl_numbers_are_the_kernels() {
        assert_eq!(GPIO_V2_GET_LINE_IOCTL, 0xC250_B407);
        assert_eq!(GPIO_V2_LINE_SET_VALUES_IOCTL, 0xC010_B40F);
        assert_eq!(GPIO_V2_GET_LINEINFO_IOCTL, 0xC100_B405);
        assert_eq!(GPIO_GET_CHIPINFO_IOCTL, 0x8044_B401);
        assert_eq!(GPIO_GET_LINEINFO_IOCTL, 0xC048_B402);
        assert_eq!(GPIO_GET_LINEHANDLE_IOCTL, 0xC16C_B403);
        assert_eq!(GPIOHANDLE_SET_LINE_VALUES_IOCTL, 0xC040_B409);
    }

    #[test]
    fn a_missing_chip_is_named_in_the_error() {
        let e = CdevChip::open(Path::new("/nonexistent/mbot/gpiochip9")).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("/nonexistent/mbot/gpiochip9: cannot open the GPIO chip: "),
            "{text}"
        );
        assert!(text.contains("No such file"), "{text}");
    }

    #[test]
    fn a_file_that_is_not_a_chip_is_refused_with_its_path() {
        // /dev/null opens, but answers no GPIO ioctl.
        let chip = CdevChip::open(Path::new("/dev/null")).unwrap();
        let e = probe_line(&chip, 3).unwrap_err();
        assert!(
            e.to_string().starts_with("/dev/null: is not a GPIO chip"),
            "{e}"
        );
        let e = request_output(&chip, 3, "motor left in_a", false)
            .err()
            .unwrap();
        assert!(
            e.to_string().starts_with("/dev/null: is not a GPIO chip"),
            "{e}"
        );
    }
}
