//! One daemon per robot name on this machine, decided by the kernel.
//!
//! Looking for a running daemon's iceoryx2 node and then creating our own leaves a window in
//! which two daemons started at once both find none. A [`RobotLock`] closes it: an exclusive
//! `flock(2)` on a file named after the robot, taken before anything is created and held for
//! the life of the value. The kernel drops it when the process ends, however it ends (kill -9
//! included), so no stale lock is ever left to clean up.
//!
//! The lock files live in [`lock_dir`]: `$XDG_RUNTIME_DIR/mbot/` where that is set to a
//! writable directory (the per-user runtime directory, emptied at logout or reboot), else
//! `/tmp/mbot-<uid>/`, created with mode 0700 and refused unless this user owns it. Either
//! way the lock is per user: a daemon started as another user (root by a service unit) uses
//! another directory, and only the check on iceoryx2 nodes stands between the two.

use crate::bus::validate_name;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Why a robot could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum RobotLockError {
    /// Another process holds the robot's lock. `pid` is what the holder wrote in the file,
    /// absent when it has not written it yet or the file was tampered with.
    #[error(
        "a daemon for robot '{robot}' is already running ({}; lock file {})",
        pid.map_or("pid unknown".to_string(), |p| format!("pid {p}")),
        path.display()
    )]
    Held {
        robot: String,
        pid: Option<i32>,
        path: PathBuf,
    },
    /// The name cannot be a lock file's name (the same rule as the bus's service names,
    /// which also keeps the file inside its directory).
    #[error("cannot lock robot '{robot}': {reason}")]
    InvalidName { robot: String, reason: String },
    /// The lock directory cannot be created or is not safe to use.
    #[error("cannot use the lock directory {}: {reason}", path.display())]
    Dir { path: PathBuf, reason: String },
    /// Opening, locking or writing the lock file failed.
    #[error("cannot lock robot '{robot}' with {}: {source}", path.display())]
    Io {
        robot: String,
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The exclusive right to run robot `robot` on this machine (for this user), held until
/// dropped or until the process ends.
#[derive(Debug)]
pub struct RobotLock {
    // Never read: the open file description is what holds the lock.
    _file: File,
    robot: String,
    path: PathBuf,
}

impl RobotLock {
    /// Locks `robot` in [`lock_dir`]; fails at once, naming the holder's pid, when another
    /// process (or another `RobotLock` in this one) holds it.
    pub fn acquire(robot: &str) -> Result<Self, RobotLockError> {
        check_name(robot)?;
        Self::acquire_in(&lock_dir()?, robot)
    }

    /// Locks `robot` with a file in `dir`, which must exist (tests give their own folder).
    pub fn acquire_in(dir: &Path, robot: &str) -> Result<Self, RobotLockError> {
        check_name(robot)?;
        let path = dir.join(format!("{robot}.lock"));
        let io = |source| RobotLockError::Io {
            robot: robot.to_string(),
            path: path.clone(),
            source,
        };
        // No truncation on open: the file may be the holder's, with its pid in it.
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(libc::O_CLOEXEC | libc::O_NOFOLLOW)
            .open(&path)
            .map_err(io)?;
        // SAFETY: flock(2) on a descriptor this function owns.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                return Err(RobotLockError::Held {
                    robot: robot.to_string(),
                    pid: holder_pid(&mut file),
                    path,
                });
            }
            return Err(io(e));
        }
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        Ok(Self {
            _file: file,
            robot: robot.to_string(),
            path,
        })
    }

    /// The robot this lock is for.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

// The file is left in place on drop: unlinking it would let a newcomer lock a fresh file of
// the same name while a third process still waits to lock the unlinked one, and both would
// then hold "the" lock.

fn check_name(robot: &str) -> Result<(), RobotLockError> {
    validate_name(robot).map_err(|e| RobotLockError::InvalidName {
        robot: robot.to_string(),
        reason: e.to_string(),
    })
}

/// The pid the holder wrote. It writes right after it locks, so an empty file means it is
/// between the two: give it a moment rather than print no pid.
fn holder_pid(file: &mut File) -> Option<i32> {
    for _ in 0..20 {
        let mut text = String::new();
        if file.rewind().is_ok() && file.read_to_string(&mut text).is_ok() {
            if let Ok(pid) = text.trim().parse() {
                return Some(pid);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

/// The directory the lock files are in (created when missing); see the module docs.
pub fn lock_dir() -> Result<PathBuf, RobotLockError> {
    if let Some(runtime) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) {
        if runtime.is_absolute() && writable_dir(&runtime) {
            let dir = runtime.join("mbot");
            make_private_dir(&dir)?;
            return Ok(dir);
        }
    }
    // SAFETY: getuid(2) cannot fail.
    let uid = unsafe { libc::getuid() };
    let dir = PathBuf::from(format!("/tmp/mbot-{uid}"));
    make_private_dir(&dir)?;
    Ok(dir)
}

fn writable_dir(path: &Path) -> bool {
    let Ok(c) = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()) else {
        return false;
    };
    // SAFETY: access(2) on a NUL-terminated path that outlives the call.
    path.is_dir() && unsafe { libc::access(c.as_ptr(), libc::W_OK) } == 0
}

/// Creates `dir` with mode 0700, or checks that the one there is a directory of ours: in
/// /tmp anyone could have made it first, to read our pids or keep our daemons from starting.
fn make_private_dir(dir: &Path) -> Result<(), RobotLockError> {
    let refuse = |reason: String| RobotLockError::Dir {
        path: dir.to_path_buf(),
        reason,
    };
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => return Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(refuse(e.to_string())),
    }
    let meta = std::fs::symlink_metadata(dir).map_err(|e| refuse(e.to_string()))?;
    if !meta.is_dir() {
        return Err(refuse("it is not a directory".into()));
    }
    // SAFETY: getuid(2) cannot fail.
    let uid = unsafe { libc::getuid() };
    if meta.uid() != uid {
        return Err(refuse(format!(
            "it belongs to uid {}, not to this user (uid {uid})",
            meta.uid()
        )));
    }
    if meta.mode() & 0o077 != 0 {
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| refuse(e.to_string()))?;
    }
    Ok(())
}

#[cfg(test)]
#[path = "robot_lock_tests.rs"]
mod tests;
