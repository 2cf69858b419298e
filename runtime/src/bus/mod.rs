//! Typed publish-subscribe over iceoryx2, one API for both transports.
//!
//! [`Transport::Ipc`] connects processes through shared memory (the daemon and its monitors);
//! [`Transport::Local`] keeps everything inside one process (tests, and lockstep runs that
//! want no machine-wide state). Each topic `mbot/<robot>/<topic>` is a publish-subscribe
//! service paired with an event service of the same name: a publisher notifies after every
//! send, so an on-message executor sleeps in the kernel until its topic receives.
//!
//! The ports' wrappers live in their own files: [`Publisher`] (`publisher.rs`),
//! [`Subscriber`] and [`Received`] (`subscriber.rs`), [`Listener`] and [`Requester`]
//! (`events.rs`); `services.rs` opens the iceoryx2 services and ports they wrap.

use crate::msg::Message;
use crate::topic::{Qos, Topic};
use iceoryx2::prelude::*;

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

// Declared after `either!`: a `macro_rules!` macro is visible only to the modules below it.
mod events;
mod publisher;
mod services;
mod subscriber;

pub use events::{Listener, Requester};
pub use publisher::Publisher;
pub use subscriber::{AnySubscriber, Received, Subscriber};

use events::{ListenerKind, NotifierKind};
use publisher::PubKind;
use services::{
    create_node, make_listener, make_notifier, make_publisher, make_subscriber, subscriber_pids_of,
};
use subscriber::SubKind;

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
    /// The topic of every publisher made, in order: what the executors' actors publish is
    /// known only once they are built, and only then can a trigger that nothing would send
    /// be refused. A mutex rather than a cell: it puts no new bound on where a `Bus` may go.
    published: std::sync::Mutex<Vec<&'static str>>,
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
            published: Default::default(),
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
        self.published
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .push(topic.name);
        Ok(Publisher {
            service,
            inner,
            notifier,
        })
    }

    /// The topic of every publisher this bus has made, in the order made (a topic as often
    /// as it got one).
    pub fn published_topics(&self) -> Vec<&'static str> {
        self.published
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clone()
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
