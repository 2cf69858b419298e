// Each test crate uses a part of this module; what one leaves unused is not dead.
#![allow(dead_code)]

//! A `mbot bridge` process for the tests, and the free ports it listens on.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, ChildStdout, Stdio};
use std::time::Duration;

pub use mbot_testkit::free_port;

/// A loopback endpoint on a free port.
pub fn loopback_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

/// A running `mbot bridge`; [`BridgeProcess::stop`] ends it and returns what it printed.
pub struct BridgeProcess {
    child: Child,
    stdout: BufReader<ChildStdout>,
    pub banner: String,
}

impl BridgeProcess {
    /// Starts `mbot bridge --robot-name ROBOT ARGS` and waits until it is bridging.
    pub fn start(robot: &str, args: &[&str]) -> Self {
        Self::start_with(super::common::mbot_command(), robot, args)
    }

    /// The same, from a command prepared by the caller (another network namespace).
    pub fn start_with(mut command: std::process::Command, robot: &str, args: &[&str]) -> Self {
        let mut child = command
            .args(["bridge", "--robot-name", robot])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("mbot bridge starts");
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut banner = String::new();
        stdout.read_line(&mut banner).unwrap();
        assert!(
            banner.starts_with("bridging robot"),
            "bridge said: {banner:?}"
        );
        Self {
            child,
            stdout,
            banner,
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// SIGINT, then its summary.
    pub fn stop(mut self) -> String {
        super::common::signal(&self.child, libc::SIGINT);
        let status = super::common::wait_exit(&mut self.child, Duration::from_secs(15));
        let mut rest = String::new();
        self.stdout.read_to_string(&mut rest).unwrap();
        assert!(status.success(), "bridge failed: {rest}");
        rest
    }
}

impl Drop for BridgeProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
