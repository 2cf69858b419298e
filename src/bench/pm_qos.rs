//! Keeps idle CPUs from halting while the bench runs, as cyclictest does by default.
//!
//! Waking a halted CPU is slow, and in a VM very slow (the hypervisor has to reschedule the
//! vCPU: about 40 us more per cross-core wake-up on the 2-core test VM). That cost belongs to
//! the machine's idle policy, not to the transport, and it hits ours and raw alike. Writing 0
//! to /dev/cpu_dma_latency asks the kernel for zero exit latency, so idle CPUs poll instead;
//! the request lasts while the file stays open and ends when it is closed.

use std::fs::File;
use std::io::Write;

/// A held PM QoS request (or none, if it could not be made); released on drop.
pub struct PmQos {
    _file: Option<File>,
    held: bool,
}

impl PmQos {
    /// Requests zero CPU exit latency; on failure (not root) warns and carries on without.
    pub fn hold_zero() -> Self {
        let request = || -> std::io::Result<File> {
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/cpu_dma_latency")?;
            file.write_all(&0i32.to_ne_bytes())?;
            Ok(file)
        };
        match request() {
            Ok(file) => Self {
                _file: Some(file),
                held: true,
            },
            Err(e) => {
                eprintln!(
                    "warning: cannot hold /dev/cpu_dma_latency at 0 ({e}); idle CPUs may halt, \
                     which adds their wake-up time to the figures"
                );
                Self::none()
            }
        }
    }

    /// No request: the machine's own idle policy.
    pub fn none() -> Self {
        Self {
            _file: None,
            held: false,
        }
    }

    pub fn held(&self) -> bool {
        self.held
    }
}
