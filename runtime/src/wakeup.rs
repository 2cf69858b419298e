//! Sleeping until any of several topics receives: the listeners' descriptors in one epoll
//! set, for a process that forwards many topics (the bridge) and wants each sample at once
//! without polling every topic in a loop.

use crate::bus::{BusError, Listener};
use core::time::Duration;

/// An epoll set over listeners' descriptors. It does not own the listeners: they must
/// outlive it, and are drained by their owner after each wake.
pub struct Wakeup {
    epoll_fd: i32,
}

fn os_error(what: &str) -> BusError {
    BusError::Wait {
        service: what.to_string(),
        reason: std::io::Error::last_os_error().to_string(),
    }
}

impl Wakeup {
    /// A set over `listeners`; `None` when one has no descriptor ([`crate::Transport::Local`]):
    /// the caller then polls.
    pub fn new(listeners: &[&Listener]) -> Result<Option<Self>, BusError> {
        let Some(fds) = listeners
            .iter()
            .map(|l| l.raw_fd())
            .collect::<Option<Vec<_>>>()
        else {
            return Ok(None);
        };
        // SAFETY: plain syscall; the result is checked.
        let epoll_fd = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        if epoll_fd < 0 {
            return Err(os_error("epoll"));
        }
        let set = Self { epoll_fd };
        for fd in fds {
            let mut event = libc::epoll_event {
                events: libc::EPOLLIN as u32,
                u64: fd as u64,
            };
            // SAFETY: both descriptors are open; `event` lives across the call.
            if unsafe { libc::epoll_ctl(set.epoll_fd, libc::EPOLL_CTL_ADD, fd, &mut event) } < 0 {
                return Err(os_error("epoll_ctl"));
            }
        }
        Ok(Some(set))
    }

    /// Sleeps until a listener is notified or `timeout` passes; true when notified.
    pub fn wait(&self, timeout: Duration) -> Result<bool, BusError> {
        let mut events = [libc::epoll_event { events: 0, u64: 0 }; 8];
        let ms = i32::try_from(timeout.as_millis()).unwrap_or(i32::MAX);
        // SAFETY: `events` is writable for its whole length.
        let n = unsafe { libc::epoll_wait(self.epoll_fd, events.as_mut_ptr(), 8, ms) };
        if n < 0 {
            if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(os_error("epoll_wait"));
        }
        Ok(n > 0)
    }
}

impl Drop for Wakeup {
    fn drop(&mut self) {
        // SAFETY: the set's own descriptor, closed once.
        unsafe { libc::close(self.epoll_fd) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::{Bus, Transport};
    use crate::msg::Pose2D;
    use crate::topics;
    use std::time::Instant;

    #[test]
    fn a_publish_on_any_of_the_topics_wakes_the_set_and_silence_times_out() {
        let robot = format!("wakeup{}", std::process::id());
        let bus = Bus::new(Transport::Ipc, &robot, "test").unwrap();
        let pose = bus.listener(topics::POSE).unwrap();
        let goal = bus.listener(topics::GOAL).unwrap();
        let set = Wakeup::new(&[&pose, &goal])
            .unwrap()
            .expect("ipc has descriptors");
        let started = Instant::now();
        assert!(!set.wait(Duration::from_millis(50)).unwrap());
        assert!(started.elapsed() >= Duration::from_millis(40));
        let goals = bus.publisher(topics::GOAL).unwrap();
        goals.publish(&Pose2D::default()).unwrap();
        assert!(set.wait(Duration::from_secs(5)).unwrap());
        assert!(goal.drain().unwrap() >= 1);
        assert_eq!(pose.drain().unwrap(), 0);
        // Drained: the next wait sleeps again.
        assert!(!set.wait(Duration::from_millis(20)).unwrap());
    }

    #[test]
    fn local_listeners_have_no_descriptor_and_make_no_set() {
        let bus = Bus::new(Transport::Local, "wakeup_local", "test").unwrap();
        let pose = bus.listener(topics::POSE).unwrap();
        assert!(pose.raw_fd().is_none());
        assert!(Wakeup::new(&[&pose]).unwrap().is_none());
    }
}
