//! Wake-ups over iceoryx2's event services: the notifier a publisher wakes its topic's
//! listeners with, the [`Listener`] an executor sleeps on, and the [`Requester`] that asks an
//! on-demand executor to run.

use super::{reason, BusError};
use core::time::Duration;
use iceoryx2::port::listener::Listener as IoxListener;
use iceoryx2::port::notifier::Notifier as IoxNotifier;
use iceoryx2::prelude::*;

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
pub(super) enum NotifierKind {
    Ipc(IoxNotifier<ipc::Service>),
    Local(IoxNotifier<local::Service>),
}
// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
pub(super) enum ListenerKind {
    Ipc(IoxListener<ipc::Service>),
    Local(IoxListener<local::Service>),
}

/// Sleeps until a topic's publisher (or an on-demand requester) notifies.
pub struct Listener {
    pub(super) service: String,
    pub(super) inner: ListenerKind,
}

impl Listener {
    /// Blocks until notified or `timeout` passes; returns how many notifications arrived.
    /// Every pending notification is consumed, so the next wait blocks again.
    pub fn wait(&self, timeout: Duration) -> Result<u64, BusError> {
        // The socket's receive timeout has microseconds: one that rounds to zero means no
        // timeout at all, and the wait would block until the next notification, forever
        // if none comes (as at shutdown).
        if timeout < Duration::from_micros(1) {
            return self.drain();
        }
        either!(&self.inner, ListenerKind, l => l.timed_wait(|_| {}, timeout)).map_err(|e| {
            BusError::Wait {
                service: self.service.clone(),
                reason: reason(e),
            }
        })
    }

    /// Consumes pending notifications without blocking; returns how many there were.
    pub fn drain(&self) -> Result<u64, BusError> {
        either!(&self.inner, ListenerKind, l => l.try_wait(|_| {})).map_err(|e| BusError::Wait {
            service: self.service.clone(),
            reason: reason(e),
        })
    }

    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// The file descriptor that becomes readable when notified, for waiting on many
    /// listeners at once ([`crate::wakeup::Wakeup`]); `None` for
    /// [`Transport::Local`](super::Transport::Local), whose events live in the process's
    /// memory.
    pub fn raw_fd(&self) -> Option<i32> {
        match &self.inner {
            // SAFETY: the descriptor is only read (registered with epoll) while this
            // listener, which owns it, is alive.
            ListenerKind::Ipc(l) => Some(unsafe { l.file_descriptor().native_handle() }),
            ListenerKind::Local(_) => None,
        }
    }
}

/// Asks an on-demand executor to run.
pub struct Requester {
    pub(super) service: String,
    pub(super) notifier: NotifierKind,
}

impl Requester {
    /// Requests one run; requests that arrive while the executor runs coalesce into one more.
    pub fn request(&self) -> Result<(), BusError> {
        either!(&self.notifier, NotifierKind, n => n.notify().map(|_| ()).map_err(reason)).map_err(
            |reason| BusError::Publish {
                service: self.service.clone(),
                reason,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::bus::{Bus, Transport};
    use crate::topics;
    use std::time::Duration;

    /// iceoryx2's socket listener turns its timeout into a receive timeout in microseconds;
    /// zero there means none, and an executor whose stats were due (a wait of zero) slept
    /// through its stop until the next sample, which never came.
    #[test]
    fn a_wait_of_no_time_returns_at_once_instead_of_blocking_for_ever() {
        let robot = format!("events{}", std::process::id());
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let bus = Bus::new(Transport::Ipc, &robot, "test").unwrap();
            let pose = bus.listener(topics::POSE).unwrap();
            for wait in [Duration::ZERO, Duration::from_nanos(500)] {
                done_tx.send(pose.wait(wait).unwrap()).unwrap();
            }
        });
        for _ in 0..2 {
            let notified = done_rx.recv_timeout(Duration::from_secs(5));
            assert_eq!(notified, Ok(0), "the wait did not return");
        }
    }
}
