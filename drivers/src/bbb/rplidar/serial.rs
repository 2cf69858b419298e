//! The serial port: a small trait the LIDAR driver talks through, and the Linux terminal
//! implementation (termios through `libc`).
//!
//! The port is opened non-blocking and raw at 8N1 (no echo, no line editing, no flow
//! control, no translation of CR or NL: the protocol is binary), with `VMIN = VTIME = 0`,
//! so a read returns at once with what has arrived. It is taken exclusively
//! (`TIOCEXCL`): a second program reading the same port would steal bytes. Opening a
//! terminal raises DTR, which on the A1's adapter stops the LIDAR's motor.

use super::super::error::BbbError;
use std::ffi::CString;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

/// What the LIDAR driver needs of a serial port.
pub trait SerialPort: Send {
    /// Reads what has arrived, without waiting: 0 when nothing has.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, BbbError>;
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), BbbError>;
    /// Waits up to `timeout_ms` for something to read; says whether it came.
    fn wait_readable(&mut self, timeout_ms: u64) -> Result<bool, BbbError>;
    /// Drops what was received and not read yet.
    fn discard_input(&mut self) -> Result<(), BbbError>;
    /// Raises (true) or clears the DTR line.
    fn set_dtr(&mut self, high: bool) -> Result<(), BbbError>;
    /// The device, for messages.
    fn path(&self) -> &Path;
}

/// A terminal device (`/dev/ttyUSB0`, a pseudo-terminal).
#[derive(Debug)]
pub struct TtyPort {
    fd: OwnedFd,
    path: PathBuf,
}

fn speed(baud: u32) -> Option<libc::speed_t> {
    Some(match baud {
        57_600 => libc::B57600,
        115_200 => libc::B115200,
        230_400 => libc::B230400,
        460_800 => libc::B460800,
        921_600 => libc::B921600,
        _ => return None,
    })
}

impl TtyPort {
    /// Opens `path` raw at `baud` 8N1.
    pub fn open(path: &Path, baud: u32) -> Result<Self, BbbError> {
        let Some(speed) = speed(baud) else {
            let message = format!("cannot set {baud} baud (57600, 115200, 230400, 460800, 921600)");
            return Err(BbbError::device(path, message));
        };
        let c_path = CString::new(path.as_os_str().as_bytes())
            .map_err(|_| BbbError::device(path, "the path holds a NUL byte"))?;
        let flags = libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK | libc::O_CLOEXEC;
        // SAFETY: a valid C string and plain flags.
        let raw = unsafe { libc::open(c_path.as_ptr(), flags) };
        if raw < 0 {
            let e = std::io::Error::last_os_error();
            return Err(BbbError::io(path, "cannot open the serial port", e));
        }
        // SAFETY: `open` just returned this descriptor; nothing else owns it.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        let port = Self {
            fd,
            path: path.to_path_buf(),
        };
        port.configure(speed, baud)?;
        Ok(port)
    }

    /// The error of the call that just failed (taken before anything else can touch
    /// errno), with what was being done.
    fn os_err(&self, action: impl FnOnce() -> String) -> BbbError {
        let e = std::io::Error::last_os_error();
        BbbError::io(&self.path, action(), e)
    }

    fn configure(&self, speed: libc::speed_t, baud: u32) -> Result<(), BbbError> {
        let fd = self.fd.as_raw_fd();
        // SAFETY: `isatty` only looks at the descriptor.
        if unsafe { libc::isatty(fd) } != 1 {
            return Err(BbbError::device(
                &self.path,
                "is not a terminal (serial port)",
            ));
        }
        // SAFETY: all-zero is a valid termios for tcgetattr to overwrite.
        let mut t: libc::termios = unsafe { core::mem::zeroed() };
        // SAFETY: `t` is a termios to fill.
        if unsafe { libc::tcgetattr(fd, &mut t) } != 0 {
            return Err(self.os_err(|| "cannot read the terminal settings".into()));
        }
        // SAFETY: `t` is a valid termios.
        unsafe { libc::cfmakeraw(&mut t) };
        t.c_cflag |= libc::CLOCAL | libc::CREAD;
        // HUPCL would drop DTR when the port closes: on the A1's adapter that spins the
        // motor up again after the driver stopped it.
        t.c_cflag &= !(libc::CSTOPB | libc::PARENB | libc::CRTSCTS | libc::HUPCL);
        t.c_iflag &= !(libc::IXON | libc::IXOFF | libc::IXANY);
        t.c_cc[libc::VMIN] = 0;
        t.c_cc[libc::VTIME] = 0;
        // SAFETY: `t` is a valid termios; `speed` is a B* constant.
        let set_speed =
            unsafe { libc::cfsetispeed(&mut t, speed) | libc::cfsetospeed(&mut t, speed) };
        if set_speed != 0 {
            return Err(self.os_err(|| format!("cannot set {baud} baud")));
        }
        // SAFETY: `t` is a valid termios.
        if unsafe { libc::tcsetattr(fd, libc::TCSANOW, &t) } != 0 {
            return Err(self.os_err(|| format!("cannot set raw 8N1 at {baud} baud")));
        }
        // SAFETY: TIOCEXCL takes no argument.
        if unsafe { libc::ioctl(fd, libc::TIOCEXCL as _) } != 0 {
            return Err(self.os_err(|| "cannot take the port exclusively".into()));
        }
        // SAFETY: plain descriptor call.
        if unsafe { libc::tcflush(fd, libc::TCIOFLUSH) } != 0 {
            return Err(self.os_err(|| "cannot flush the port".into()));
        }
        Ok(())
    }

    fn poll(&self, events: libc::c_short, timeout_ms: u64) -> Result<bool, BbbError> {
        let mut p = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events,
            revents: 0,
        };
        let timeout = timeout_ms.min(i32::MAX as u64) as libc::c_int;
        loop {
            // SAFETY: one valid pollfd.
            let rc = unsafe { libc::poll(&mut p, 1, timeout) };
            if rc >= 0 {
                // Hang-ups and errors count as ready: the read that follows reports them.
                return Ok(rc > 0);
            }
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(BbbError::io(&self.path, "cannot wait on the port", e));
            }
        }
    }
}

impl SerialPort for TtyPort {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, BbbError> {
        loop {
            // SAFETY: `buf` is valid for `buf.len()` bytes.
            let n = unsafe { libc::read(self.fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
            if n >= 0 {
                return Ok(n as usize);
            }
            let e = std::io::Error::last_os_error();
            match e.kind() {
                std::io::ErrorKind::WouldBlock => return Ok(0),
                std::io::ErrorKind::Interrupted => continue,
                _ => {
                    let action = "cannot read (was the adapter unplugged?)";
                    return Err(BbbError::io(&self.path, action, e));
                }
            }
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), BbbError> {
        let mut rest = bytes;
        while !rest.is_empty() {
            // SAFETY: `rest` is valid for `rest.len()` bytes.
            let n = unsafe { libc::write(self.fd.as_raw_fd(), rest.as_ptr().cast(), rest.len()) };
            if n >= 0 {
                rest = &rest[n as usize..];
                continue;
            }
            let e = std::io::Error::last_os_error();
            match e.kind() {
                std::io::ErrorKind::Interrupted => {}
                std::io::ErrorKind::WouldBlock => {
                    if !self.poll(libc::POLLOUT, 1000)? {
                        let message =
                            format!("cannot send {bytes:02x?}: the port took nothing for 1 s");
                        return Err(BbbError::device(&self.path, message));
                    }
                }
                _ => {
                    return Err(BbbError::io(
                        &self.path,
                        format!("cannot send {bytes:02x?}"),
                        e,
                    ))
                }
            }
        }
        Ok(())
    }

    fn wait_readable(&mut self, timeout_ms: u64) -> Result<bool, BbbError> {
        self.poll(libc::POLLIN, timeout_ms)
    }

    fn discard_input(&mut self) -> Result<(), BbbError> {
        // SAFETY: plain descriptor call.
        if unsafe { libc::tcflush(self.fd.as_raw_fd(), libc::TCIFLUSH) } != 0 {
            return Err(self.os_err(|| "cannot flush the port's input".into()));
        }
        Ok(())
    }

    fn set_dtr(&mut self, high: bool) -> Result<(), BbbError> {
        let bits: libc::c_int = libc::TIOCM_DTR;
        let request = if high { libc::TIOCMBIS } else { libc::TIOCMBIC };
        // SAFETY: TIOCMBIS/TIOCMBIC read one int of modem bits.
        if unsafe { libc::ioctl(self.fd.as_raw_fd(), request as _, &bits) } != 0 {
            let action = if high {
                "cannot raise DTR"
            } else {
                "cannot clear DTR"
            };
            return Err(self.os_err(|| {
                format!("{action} (a port without modem lines needs motor_dtr = false)")
            }));
        }
        Ok(())
    }

    fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_that_cannot_work_are_named() {
        let e = TtyPort::open(Path::new("/nonexistent/mbot/ttyUSB0"), 115_200).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/mbot/ttyUSB0: cannot open the serial port: "),
            "{e}"
        );
        let e = TtyPort::open(Path::new("/dev/null"), 115_200).unwrap_err();
        assert_eq!(e.to_string(), "/dev/null: is not a terminal (serial port)");
        let e = TtyPort::open(Path::new("/dev/null"), 9600).unwrap_err();
        assert!(e.to_string().contains("cannot set 9600 baud"), "{e}");
    }
}
