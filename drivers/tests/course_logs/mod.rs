//! Where the course's recorded LCM logs are, for the replay tests: `$MBOT_DATA/lcm/logs`,
//! `MBOT_DATA` defaulting to `../shared/data` from the workspace root.

// Each test crate uses a part of this module; what one leaves unused is not dead.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The recorded logs; the tests fail without them rather than pass having tested nothing.
pub fn logs_dir() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let data = std::env::var_os("MBOT_DATA")
        .map_or_else(|| PathBuf::from("../shared/data"), PathBuf::from);
    let dir = root.join(data).join("lcm/logs");
    assert!(
        dir.is_dir(),
        "no LCM logs at {}: set MBOT_DATA to the shared data folder",
        dir.display()
    );
    dir
}

pub fn log(name: &str) -> PathBuf {
    let path = logs_dir().join(name);
    assert!(path.is_file(), "{} is missing", path.display());
    path
}

pub const SQUARE: &str = "sweep_drive_square_10mx10m_5cm.log";
pub const CONVEX: &str = "sweep_convex_10mx10m_5cm.log";
