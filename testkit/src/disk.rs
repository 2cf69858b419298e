//! A small real disk that fills: a tmpfs of a given size, mounted for a test (Linux's
//! tmpfs refuses a write past its `size=` with ENOSPC, as a full SD card does).

use std::path::{Path, PathBuf};

/// A mounted tmpfs, unmounted (and its folder removed) when dropped.
pub struct SmallDisk(PathBuf);

impl SmallDisk {
    /// A tmpfs of `size` (as mount(8) takes it: `256k`, `2m`); `None` where mounting is not
    /// allowed (a test not run as root).
    pub fn mount(tag: &str, size: &str) -> Option<Self> {
        let dir = std::env::temp_dir().join(format!("mbot-disk-{}-{tag}", std::process::id()));
        std::fs::create_dir_all(&dir).ok()?;
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            Some(Self(dir))
        } else {
            let _ = std::fs::remove_dir(&dir);
            None
        }
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
        let _ = std::fs::remove_dir(&self.0);
    }
}
