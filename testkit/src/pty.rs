//! A pseudo-terminal pair for tests that need a real terminal: a serial port for a driver
//! to open by name, or a screen of a given size for a full-screen monitor.

use std::os::fd::{FromRawFd, OwnedFd};
use std::path::PathBuf;

/// Both ends of a pseudo-terminal, closed when dropped.
pub struct Pty {
    pub master: OwnedFd,
    /// Kept open by the test so that the master never sees a hang-up between the opens of
    /// whatever it hands the slave's name to.
    pub slave: OwnedFd,
}

impl Pty {
    /// A new pair whose terminal is `cols` x `rows` characters.
    pub fn open(cols: u16, rows: u16) -> std::io::Result<Self> {
        let (mut master, mut slave) = (-1, -1);
        let size = libc::winsize {
            ws_row: rows,
            ws_col: cols,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        // SAFETY: openpty writes two descriptors; the name and termios are optional (null).
        let rc = unsafe {
            libc::openpty(
                &mut master,
                &mut slave,
                std::ptr::null_mut(),
                std::ptr::null(),
                &size,
            )
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: both descriptors were just opened and are owned by nothing else.
        Ok(unsafe {
            Self {
                master: OwnedFd::from_raw_fd(master),
                slave: OwnedFd::from_raw_fd(slave),
            }
        })
    }

    /// The slave's device path (`/dev/pts/N`), for a program that opens a port by name.
    pub fn slave_path(&self) -> std::io::Result<PathBuf> {
        use std::os::fd::AsRawFd;
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: `name` is a buffer of its length for ttyname_r to fill.
        let rc = unsafe { libc::ttyname_r(self.slave.as_raw_fd(), name.as_mut_ptr(), name.len()) };
        if rc != 0 {
            return Err(std::io::Error::from_raw_os_error(rc));
        }
        // SAFETY: ttyname_r wrote a NUL-terminated string.
        let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) };
        Ok(PathBuf::from(path.to_string_lossy().into_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::AsRawFd;

    #[test]
    fn a_pty_has_its_size_and_a_device_name() {
        let pty = Pty::open(70, 20).unwrap();
        // SAFETY: TIOCGWINSZ fills a winsize for a terminal descriptor.
        let mut size: libc::winsize = unsafe { std::mem::zeroed() };
        assert_eq!(
            unsafe { libc::ioctl(pty.slave.as_raw_fd(), libc::TIOCGWINSZ, &mut size) },
            0
        );
        assert_eq!((size.ws_col, size.ws_row), (70, 20));
        let path = pty.slave_path().unwrap();
        assert!(path.starts_with("/dev/pts"), "{}", path.display());
        assert!(path.exists());
    }
}
