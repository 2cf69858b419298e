//! The sending side of a topic: [`Publisher`] writes samples in place in shared memory
//! and wakes the topic's listeners after each send.

use super::events::NotifierKind;
use super::{reason, BusError};
use crate::msg::Message;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::prelude::*;

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
pub(super) enum PubKind<T: Message> {
    Ipc(IoxPublisher<ipc::Service, T, ()>),
    Local(IoxPublisher<local::Service, T, ()>),
}
/// Publishes `T` on one topic. Samples are written in place in shared memory.
pub struct Publisher<T: Message> {
    pub(super) service: String,
    pub(super) inner: PubKind<T>,
    pub(super) notifier: NotifierKind,
}

fn send_in_place<S: iceoryx2::service::Service, T: Message>(
    publisher: &IoxPublisher<S, T, ()>,
    fill: impl FnOnce(&mut T) -> bool,
) -> Result<bool, String> {
    let sample = publisher.loan_uninit().map_err(reason)?;
    // SAFETY: `T: Message` promises a padding-free type for which every bit pattern is valid,
    // and iceoryx2 zero-fills a data segment when it creates it; a loaned slot therefore
    // holds either zeros or an older sample of `T`, both valid values of `T`.
    let mut sample = unsafe { sample.assume_init() };
    if !fill(sample.payload_mut()) {
        // Dropping an unsent sample returns its slot to the publisher.
        return Ok(false);
    }
    sample.send().map(|_| true).map_err(reason)
}

impl<T: Message> Publisher<T> {
    /// Loans a slot, lets `fill` write the sample in place, sends it and wakes listeners.
    ///
    /// The slot holds an older sample (or zeros): `fill` must set every field it means.
    pub fn publish_with(&self, fill: impl FnOnce(&mut T)) -> Result<(), BusError> {
        self.publish_when(|slot| {
            fill(slot);
            true
        })
        .map(|_| ())
    }

    /// Like [`Publisher::publish_with`], but sends only when `fill` returns true (a driver
    /// that loans a slot for a scan that has not finished yet). Returns whether it sent.
    pub fn publish_when(&self, fill: impl FnOnce(&mut T) -> bool) -> Result<bool, BusError> {
        let sent =
            either!(&self.inner, PubKind, p => send_in_place(p, fill)).map_err(|reason| {
                BusError::Publish {
                    service: self.service.clone(),
                    reason,
                }
            })?;
        if sent {
            either!(&self.notifier, NotifierKind, n => n.notify().map(|_| ()).map_err(reason))
                .map_err(|reason| BusError::Publish {
                    service: self.service.clone(),
                    reason,
                })?;
        }
        Ok(sent)
    }

    /// Publishes a copy of `value` (for small messages built on the stack).
    pub fn publish(&self, value: &T) -> Result<(), BusError> {
        self.publish_with(|slot| *slot = *value)
    }

    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Connects subscribers that appeared since the last send and hands them the history:
    /// a publisher that sends rarely (a mirror of a state) calls it so a late subscriber
    /// still finds the latest value.
    pub fn update_connections(&self) -> Result<(), BusError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        either!(&self.inner, PubKind, p => p.update_connections()).map_err(|e| BusError::Port {
            service: self.service.clone(),
            reason: reason(e),
        })
    }
}
