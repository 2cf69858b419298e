//! The receiving side of a topic: [`Subscriber`] reads samples in place, typed or (for
//! monitors picking topics by name) through [`AnySubscriber`].

use super::{reason, BusError};
use crate::msg::Message;
use core::ops::Deref;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample as IoxSample;

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
pub(super) enum SubKind<T: Message> {
    Ipc(IoxSubscriber<ipc::Service, T, ()>),
    Local(IoxSubscriber<local::Service, T, ()>),
}

/// A received sample, read in place from shared memory; dropping it returns the slot.
// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
pub enum Received<T: Message> {
    Ipc(IoxSample<ipc::Service, T, ()>),
    Local(IoxSample<local::Service, T, ()>),
}

impl<T: Message> Deref for Received<T> {
    type Target = T;
    fn deref(&self) -> &T {
        either!(self, Received, s => s.payload())
    }
}

/// Receives `T` from one topic.
pub struct Subscriber<T: Message> {
    pub(super) service: String,
    pub(super) inner: SubKind<T>,
}

impl<T: Message> Subscriber<T> {
    /// The oldest queued sample, if any.
    pub fn receive(&self) -> Result<Option<Received<T>>, BusError> {
        let map = |e| BusError::Receive {
            service: self.service.clone(),
            reason: reason(e),
        };
        Ok(match &self.inner {
            SubKind::Ipc(s) => s.receive().map_err(map)?.map(Received::Ipc),
            SubKind::Local(s) => s.receive().map_err(map)?.map(Received::Local),
        })
    }

    /// The newest queued sample, dropping the older ones.
    pub fn latest(&self) -> Result<Option<Received<T>>, BusError> {
        let mut newest = None;
        while let Some(sample) = self.receive()? {
            newest = Some(sample);
        }
        Ok(newest)
    }

    /// Whether a sample is waiting.
    pub fn has_samples(&self) -> Result<bool, BusError> {
        either!(&self.inner, SubKind, s => s.has_samples()).map_err(|e| BusError::Receive {
            service: self.service.clone(),
            reason: reason(e),
        })
    }

    pub fn service_name(&self) -> &str {
        &self.service
    }
}

/// A subscriber seen without its payload type.
pub trait AnySubscriber {
    /// Describes the next queued sample into `out`; returns false when none was waiting.
    fn describe_next(&mut self, out: &mut String) -> Result<bool, BusError>;
    /// Drains the queue and returns the newest sample's stamp, if any sample was waiting.
    fn latest_stamp_ns(&mut self) -> Result<Option<u64>, BusError>;
    /// Drops every queued sample and returns how many there were (a monitor counting rates).
    fn drain(&mut self) -> Result<usize, BusError>;
    /// Whether a sample is waiting.
    fn has_samples(&self) -> Result<bool, BusError>;
}

impl<T: Message> AnySubscriber for Subscriber<T> {
    fn describe_next(&mut self, out: &mut String) -> Result<bool, BusError> {
        match self.receive()? {
            Some(sample) => {
                sample.describe(out);
                Ok(true)
            }
            None => Ok(false),
        }
    }

    fn latest_stamp_ns(&mut self) -> Result<Option<u64>, BusError> {
        Ok(self.latest()?.map(|s| s.stamp_ns()))
    }

    fn drain(&mut self) -> Result<usize, BusError> {
        let mut count = 0;
        while self.receive()?.is_some() {
            count += 1;
        }
        Ok(count)
    }

    fn has_samples(&self) -> Result<bool, BusError> {
        Subscriber::has_samples(self)
    }
}
