//! What can go wrong with the board's devices: every error names the device file it is
//! about, and says what was read where a value was wrong.

use mbot_runtime::config::Invalid;
use std::path::{Path, PathBuf};

/// A BeagleBone Blue device that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum BbbError {
    /// A system call on a device file failed.
    ///
    /// The system's error is part of the message and not also a `source`: printed with its
    /// chain, the cause would otherwise show twice.
    #[error("{}: {action}: {error}", path.display())]
    Io {
        path: PathBuf,
        /// What the driver was doing, e.g. "cannot write '40000' to it".
        action: String,
        error: std::io::Error,
    },
    /// A device answered something the driver cannot use (a wrong id, a bad value read, a
    /// missing reply).
    #[error("{}: {message}", path.display())]
    Device { path: PathBuf, message: String },
    /// The `[bbb]` section holds a value the drivers cannot work with.
    #[error("robot config: key 'bbb.{}': {}", .0.key, .0.message)]
    Config(Invalid),
}

impl BbbError {
    pub fn io(path: &Path, action: impl Into<String>, error: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            action: action.into(),
            error,
        }
    }

    pub fn device(path: &Path, message: impl Into<String>) -> Self {
        Self::Device {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// The device file the error is about.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Self::Io { path, .. } | Self::Device { path, .. } => Some(path),
            Self::Config(_) => None,
        }
    }
}
