//! Teleoperation beside path following: an operator's (v, w) (`mbot drive`) wins while it is
//! fresh, and is dropped when none newer has arrived for the timeout (the deadman), so a
//! sender that dies or loses its link leaves a robot that stops. Path following then takes
//! over again. A stop command ends the drive in progress: its later samples are not obeyed,
//! only a new drive's.
//!
//! Freshness counts from when a command arrived, on the robot's clock: the sender's stamp
//! may come from another clock.

/// What the motion controller's output should be this period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Select {
    /// Teleoperation holds: drive at this (clamped) command.
    Teleop { v_mps: f64, w_radps: f64 },
    /// Teleoperation just ended (timed out): path following resumes from where the robot is.
    Released,
    /// No teleoperation: follow the path.
    Follow,
}

/// The deadman and the choice between teleoperation and path following.
#[derive(Debug, Clone)]
pub struct Teleop {
    timeout_ns: u64,
    max_v_mps: f64,
    max_w_radps: f64,
    /// The latest command obeyed, and when it arrived.
    command: Option<(f64, f64)>,
    received_ns: u64,
    /// The drive session a stop ended, and when it was last heard.
    muted: Option<(u32, u64)>,
    active_session: u32,
    overriding: bool,
    rejected: u64,
}

impl Teleop {
    /// A deadman of `timeout_ns`, clamping commands to the robot's speed and turn limits.
    pub fn new(timeout_ns: u64, max_v_mps: f64, max_w_radps: f64) -> Self {
        Self {
            timeout_ns,
            max_v_mps,
            max_w_radps,
            command: None,
            received_ns: 0,
            muted: None,
            active_session: 0,
            overriding: false,
            rejected: 0,
        }
    }

    /// A command of drive session `session` arrived at `now_ns`. Non-finite values are
    /// refused (and counted); the rest are clamped to the limits.
    pub fn receive(&mut self, v_mps: f64, w_radps: f64, session: u32, now_ns: u64) {
        if !(v_mps.is_finite() && w_radps.is_finite()) {
            self.rejected += 1;
            return;
        }
        self.unmute_if_quiet(now_ns);
        if let Some((muted, heard_ns)) = self.muted.as_mut() {
            if *muted == session {
                *heard_ns = now_ns;
                return;
            }
        }
        self.command = Some((
            v_mps.clamp(-self.max_v_mps, self.max_v_mps),
            w_radps.clamp(-self.max_w_radps, self.max_w_radps),
        ));
        self.received_ns = now_ns;
        self.active_session = session;
    }

    /// Ends teleoperation now; the session in progress stays ignored until it goes quiet.
    pub fn stop(&mut self, now_ns: u64) {
        if self.command.take().is_some() {
            self.muted = Some((self.active_session, now_ns));
        }
    }

    /// What drives the robot at `now_ns`.
    pub fn select(&mut self, now_ns: u64) -> Select {
        self.unmute_if_quiet(now_ns);
        let fresh = now_ns.saturating_sub(self.received_ns) <= self.timeout_ns;
        match self.command {
            Some((v_mps, w_radps)) if fresh => {
                self.overriding = true;
                Select::Teleop { v_mps, w_radps }
            }
            _ => {
                self.command = None;
                if std::mem::take(&mut self.overriding) {
                    Select::Released
                } else {
                    Select::Follow
                }
            }
        }
    }

    fn unmute_if_quiet(&mut self, now_ns: u64) {
        if let Some((_, heard_ns)) = self.muted {
            if now_ns.saturating_sub(heard_ns) > self.timeout_ns {
                self.muted = None;
            }
        }
    }

    /// Commands refused for a NaN or infinite value.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn teleop() -> Teleop {
        Teleop::new(500_000_000, 0.25, 1.5)
    }

    #[test]
    fn a_fresh_command_drives_and_a_stale_one_releases_once() {
        let mut t = teleop();
        assert_eq!(t.select(0), Select::Follow);
        t.receive(0.2, -0.3, 1, 1000 * MS);
        let drive = Select::Teleop {
            v_mps: 0.2,
            w_radps: -0.3,
        };
        assert_eq!(t.select(1000 * MS), drive);
        // Exactly the timeout after it arrived it still holds; a nanosecond later it is gone.
        assert_eq!(t.select(1500 * MS), drive);
        assert_eq!(t.select(1500 * MS + 1), Select::Released);
        assert_eq!(t.select(1520 * MS), Select::Follow);
        // Only a newer command brings it back.
        t.receive(0.0, 0.0, 1, 1600 * MS);
        assert_eq!(
            t.select(1610 * MS),
            Select::Teleop {
                v_mps: 0.0,
                w_radps: 0.0
            }
        );
    }

    #[test]
    fn commands_are_clamped_to_the_limits_and_non_finite_ones_refused() {
        let mut t = teleop();
        t.receive(1.0, -9.0, 1, 0);
        assert_eq!(
            t.select(0),
            Select::Teleop {
                v_mps: 0.25,
                w_radps: -1.5
            }
        );
        t.receive(f64::NAN, 0.0, 1, 10 * MS);
        t.receive(0.1, f64::INFINITY, 1, 10 * MS);
        assert_eq!(t.rejected(), 2);
        // The refused ones did not refresh the deadman either.
        assert_eq!(t.select(500 * MS + 1), Select::Released);
    }

    #[test]
    fn a_stop_ends_the_drive_in_progress_but_not_a_new_one() {
        let mut t = teleop();
        t.receive(0.2, 0.0, 7, 0);
        assert!(matches!(t.select(0), Select::Teleop { .. }));
        t.stop(100 * MS);
        assert_eq!(t.select(100 * MS), Select::Released);
        // Session 7 keeps sending: ignored, however long it goes on.
        for i in 1..=20 {
            t.receive(0.2, 0.0, 7, (100 + 50 * i) * MS);
            assert_eq!(t.select((100 + 50 * i) * MS), Select::Follow);
        }
        // A new drive is obeyed at once.
        t.receive(0.1, 0.0, 8, 1200 * MS);
        assert!(matches!(t.select(1200 * MS), Select::Teleop { .. }));
        // Once session 7 has been quiet for the timeout (last heard at 1.1 s), its id is
        // free again.
        t.receive(0.15, 0.0, 7, 1601 * MS);
        assert_eq!(
            t.select(1601 * MS),
            Select::Teleop {
                v_mps: 0.15,
                w_radps: 0.0
            }
        );
    }

    #[test]
    fn a_stop_without_a_drive_mutes_nothing() {
        let mut t = teleop();
        t.stop(0);
        t.receive(0.1, 0.0, 3, 10 * MS);
        assert!(matches!(t.select(10 * MS), Select::Teleop { .. }));
    }
}
