//! Typed publish-subscribe over iceoryx2, one API for both transports.
//!
//! [`Transport::Ipc`] connects processes through shared memory (the daemon and its monitors);
//! [`Transport::Local`] keeps everything inside one process (tests, and lockstep runs that
//! want no machine-wide state). Each topic `mbot/<robot>/<topic>` is a publish-subscribe
//! service paired with an event service of the same name: a publisher notifies after every
//! send, so an on-message executor sleeps in the kernel until its topic receives.

use crate::msg::Message;
use crate::topic::{Qos, Topic};
use core::ops::Deref;
use core::time::Duration;
use iceoryx2::port::listener::Listener as IoxListener;
use iceoryx2::port::notifier::Notifier as IoxNotifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample as IoxSample;

/// Which iceoryx2 service flavour a [`Bus`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// Shared memory between processes.
    Ipc,
    /// Inside one process only.
    Local,
}

/// A failure of the bus, naming the service it happened on.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("invalid name '{name}': {reason}")]
    InvalidName { name: String, reason: String },
    #[error("cannot create iceoryx2 node '{node}': {reason}")]
    Node { node: String, reason: String },
    #[error("cannot open service '{service}': {reason}")]
    Service { service: String, reason: String },
    #[error("cannot create a port on '{service}': {reason}")]
    Port { service: String, reason: String },
    #[error("cannot publish on '{service}': {reason}")]
    Publish { service: String, reason: String },
    #[error("cannot receive on '{service}': {reason}")]
    Receive { service: String, reason: String },
    #[error("cannot wait for '{service}': {reason}")]
    Wait { service: String, reason: String },
}

fn reason(e: impl core::fmt::Debug) -> String {
    format!("{e:?}")
}

/// Runs `$body` with `$v` bound to the inner value of whichever transport variant `$e` holds.
macro_rules! either {
    ($e:expr, $ty:ident, $v:ident => $body:expr) => {
        match $e {
            $ty::Ipc($v) => $body,
            $ty::Local($v) => $body,
        }
    };
}

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
enum NodeKind {
    Ipc(Node<ipc::Service>),
    Local(Node<local::Service>),
}

/// One process's (or one executor's) attachment to the topics of one robot.
pub struct Bus {
    robot: String,
    node: NodeKind,
}

/// The service name of `topic` for `robot`.
pub fn service_name(robot: &str, topic: &str) -> String {
    format!("mbot/{robot}/{topic}")
}

/// The service name on which an on-demand executor is asked to run.
pub fn request_service_name(robot: &str, executor: &str) -> String {
    format!("mbot/{robot}/request/{executor}")
}

/// Checks that a robot or executor name can be part of a service name.
pub fn validate_name(name: &str) -> Result<(), BusError> {
    let ok = !name.is_empty()
        && name.len() <= 48
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(BusError::InvalidName {
            name: name.to_string(),
            reason: "use 1 to 48 ASCII letters, digits, '_' or '-'".into(),
        })
    }
}

fn iox_service_name(name: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(name).map_err(|e| BusError::InvalidName {
        name: name.into(),
        reason: reason(e),
    })
}

fn create_node<S: iceoryx2::service::Service>(name: &str) -> Result<Node<S>, BusError> {
    let node_name = NodeName::new(name).map_err(|e| BusError::InvalidName {
        name: name.into(),
        reason: reason(e),
    })?;
    NodeBuilder::new()
        .name(&node_name)
        // The daemon installs its own SIGINT/SIGTERM handling (see `crate::shutdown`).
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|e| BusError::Node {
            node: name.into(),
            reason: reason(e),
        })
}

impl Bus {
    /// Attaches to `robot`'s topics as node `mbot/<robot>/<role>`.
    pub fn new(transport: Transport, robot: &str, role: &str) -> Result<Self, BusError> {
        validate_name(robot)?;
        let node_name = format!("mbot/{robot}/{role}");
        let node = match transport {
            Transport::Ipc => NodeKind::Ipc(create_node(&node_name)?),
            Transport::Local => NodeKind::Local(create_node(&node_name)?),
        };
        Ok(Self {
            robot: robot.to_string(),
            node,
        })
    }

    pub fn robot(&self) -> &str {
        &self.robot
    }

    pub fn transport(&self) -> Transport {
        match self.node {
            NodeKind::Ipc(_) => Transport::Ipc,
            NodeKind::Local(_) => Transport::Local,
        }
    }

    /// A publisher for `topic`; it also notifies the topic's listeners after each send.
    pub fn publisher<T: Message>(&self, topic: Topic<T>) -> Result<Publisher<T>, BusError> {
        let service = service_name(&self.robot, topic.name);
        let inner = match &self.node {
            NodeKind::Ipc(n) => PubKind::Ipc(make_publisher(n, &service, topic.qos)?),
            NodeKind::Local(n) => PubKind::Local(make_publisher(n, &service, topic.qos)?),
        };
        let notifier = self.notifier_on(&service, topic.qos)?;
        Ok(Publisher {
            service,
            inner,
            notifier,
        })
    }

    /// A subscriber for `topic`, with the topic's buffer and history.
    pub fn subscriber<T: Message>(&self, topic: Topic<T>) -> Result<Subscriber<T>, BusError> {
        let service = service_name(&self.robot, topic.name);
        let inner = match &self.node {
            NodeKind::Ipc(n) => SubKind::Ipc(make_subscriber(n, &service, topic.qos)?),
            NodeKind::Local(n) => SubKind::Local(make_subscriber(n, &service, topic.qos)?),
        };
        Ok(Subscriber { service, inner })
    }

    /// A listener woken whenever a publisher sends on `topic`.
    pub fn listener<T: Message>(&self, topic: Topic<T>) -> Result<Listener, BusError> {
        self.listener_on(&service_name(&self.robot, topic.name), topic.qos)
    }

    /// A handle that asks the on-demand executor `executor` to run once.
    pub fn requester(&self, executor: &str) -> Result<Requester, BusError> {
        let service = request_service_name(&self.robot, executor);
        Ok(Requester {
            notifier: self.notifier_on(&service, REQUEST_QOS)?,
            service,
        })
    }

    /// The listener an on-demand executor waits on.
    pub fn request_listener(&self, executor: &str) -> Result<Listener, BusError> {
        self.listener_on(&request_service_name(&self.robot, executor), REQUEST_QOS)
    }

    /// The process id of every subscriber `topic` has now (one entry per subscriber), so a
    /// sender can tell whether anything in a given process reads what it sends.
    pub fn subscriber_pids<T: Message>(&self, topic: Topic<T>) -> Result<Vec<i32>, BusError> {
        let service = service_name(&self.robot, topic.name);
        match &self.node {
            NodeKind::Ipc(n) => subscriber_pids_of::<_, T>(n, &service, topic.qos),
            NodeKind::Local(n) => subscriber_pids_of::<_, T>(n, &service, topic.qos),
        }
    }

    /// A subscriber whose payload type is erased: for monitors and executors that pick
    /// topics by name.
    pub fn any_subscriber<T: Message>(
        &self,
        topic: Topic<T>,
    ) -> Result<Box<dyn AnySubscriber>, BusError> {
        Ok(Box::new(self.subscriber(topic)?))
    }

    fn notifier_on(&self, service: &str, qos: Qos) -> Result<NotifierKind, BusError> {
        Ok(match &self.node {
            NodeKind::Ipc(n) => NotifierKind::Ipc(make_notifier(n, service, qos)?),
            NodeKind::Local(n) => NotifierKind::Local(make_notifier(n, service, qos)?),
        })
    }

    fn listener_on(&self, service: &str, qos: Qos) -> Result<Listener, BusError> {
        let inner = match &self.node {
            NodeKind::Ipc(n) => ListenerKind::Ipc(make_listener(n, service, qos)?),
            NodeKind::Local(n) => ListenerKind::Local(make_listener(n, service, qos)?),
        };
        Ok(Listener {
            service: service.to_string(),
            inner,
        })
    }
}

const REQUEST_QOS: Qos = Qos {
    history: 0,
    buffer: 1,
    max_publishers: 16,
    max_subscribers: 4,
};
const MAX_NODES: usize = 32;

type PubSubFactory<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
type EventFactory<S> = iceoryx2::service::port_factory::event::PortFactory<S>;

fn pubsub_service<S: iceoryx2::service::Service, T: Message>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<PubSubFactory<S, T>, BusError> {
    node.service_builder(&iox_service_name(service)?)
        .publish_subscribe::<T>()
        .history_size(qos.history)
        .subscriber_max_buffer_size(qos.buffer.max(qos.history))
        .subscriber_max_borrowed_samples(2)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(MAX_NODES)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| BusError::Service {
            service: service.into(),
            reason: reason(e),
        })
}

fn subscriber_pids_of<S: iceoryx2::service::Service, T: Message>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<Vec<i32>, BusError> {
    let factory = pubsub_service::<S, T>(node, service, qos)?;
    let mut pids = Vec::new();
    factory.dynamic_config().list_subscribers(|details| {
        // A node whose process cannot be told is not one to count on.
        if let Ok(pid) = details.node_id.pid::<S>() {
            pids.push(pid.value());
        }
        CallbackProgression::Continue
    });
    Ok(pids)
}

fn event_service<S: iceoryx2::service::Service>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<EventFactory<S>, BusError> {
    node.service_builder(&iox_service_name(service)?)
        .event()
        .max_notifiers(qos.max_publishers + 2)
        .max_listeners(8)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| BusError::Service {
            service: service.into(),
            reason: reason(e),
        })
}

fn make_publisher<S: iceoryx2::service::Service, T: Message>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<IoxPublisher<S, T, ()>, BusError> {
    pubsub_service::<S, T>(node, service, qos)?
        .publisher_builder()
        .max_loaned_samples(2)
        .create()
        .map_err(|e| BusError::Port {
            service: service.into(),
            reason: reason(e),
        })
}

fn make_subscriber<S: iceoryx2::service::Service, T: Message>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<IoxSubscriber<S, T, ()>, BusError> {
    pubsub_service::<S, T>(node, service, qos)?
        .subscriber_builder()
        .buffer_size(qos.buffer.max(qos.history))
        .create()
        .map_err(|e| BusError::Port {
            service: service.into(),
            reason: reason(e),
        })
}

fn make_notifier<S: iceoryx2::service::Service>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<IoxNotifier<S>, BusError> {
    event_service(node, service, qos)?
        .notifier_builder()
        .create()
        .map_err(|e| BusError::Port {
            service: service.into(),
            reason: reason(e),
        })
}

fn make_listener<S: iceoryx2::service::Service>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<IoxListener<S>, BusError> {
    event_service(node, service, qos)?
        .listener_builder()
        .create()
        .map_err(|e| BusError::Port {
            service: service.into(),
            reason: reason(e),
        })
}

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
enum PubKind<T: Message> {
    Ipc(IoxPublisher<ipc::Service, T, ()>),
    Local(IoxPublisher<local::Service, T, ()>),
}

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
enum NotifierKind {
    Ipc(IoxNotifier<ipc::Service>),
    Local(IoxNotifier<local::Service>),
}

/// Publishes `T` on one topic. Samples are written in place in shared memory.
pub struct Publisher<T: Message> {
    service: String,
    inner: PubKind<T>,
    notifier: NotifierKind,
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

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
enum SubKind<T: Message> {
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
    service: String,
    inner: SubKind<T>,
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

// The ports live as long as their owner; boxing the larger one would only add a
// pointer chase to every call.
#[allow(clippy::large_enum_variant)]
enum ListenerKind {
    Ipc(IoxListener<ipc::Service>),
    Local(IoxListener<local::Service>),
}

/// Sleeps until a topic's publisher (or an on-demand requester) notifies.
pub struct Listener {
    service: String,
    inner: ListenerKind,
}

impl Listener {
    /// Blocks until notified or `timeout` passes; returns how many notifications arrived.
    /// Every pending notification is consumed, so the next wait blocks again.
    pub fn wait(&self, timeout: Duration) -> Result<u64, BusError> {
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
    /// listeners at once ([`crate::wakeup::Wakeup`]); `None` for [`Transport::Local`], whose
    /// events live in the process's memory.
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
    service: String,
    notifier: NotifierKind,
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
