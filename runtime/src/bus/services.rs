//! Opening iceoryx2's services and ports: every topic's publish-subscribe service and its
//! event service are opened (or created) with the same limits, whoever comes first.

use super::{reason, BusError};
use crate::msg::Message;
use crate::topic::Qos;
use iceoryx2::port::listener::Listener as IoxListener;
use iceoryx2::port::notifier::Notifier as IoxNotifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;

pub(super) fn iox_service_name(name: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(name).map_err(|e| BusError::InvalidName {
        name: name.into(),
        reason: reason(e),
    })
}

pub(super) fn create_node<S: iceoryx2::service::Service>(name: &str) -> Result<Node<S>, BusError> {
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
const MAX_NODES: usize = 32;

type PubSubFactory<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
type EventFactory<S> = iceoryx2::service::port_factory::event::PortFactory<S>;

pub(super) fn pubsub_service<S: iceoryx2::service::Service, T: Message>(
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

pub(super) fn subscriber_pids_of<S: iceoryx2::service::Service, T: Message>(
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

pub(super) fn event_service<S: iceoryx2::service::Service>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<EventFactory<S>, BusError> {
    node.service_builder(&iox_service_name(service)?)
        .event()
        .max_notifiers(qos.max_publishers + 2)
        // One listener for each subscriber the topic admits: a monitor that waits for
        // samples (`monitor echo`) takes one of each, so the two limits are one.
        .max_listeners(qos.max_subscribers)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| BusError::Service {
            service: service.into(),
            reason: reason(e),
        })
}

pub(super) fn make_publisher<S: iceoryx2::service::Service, T: Message>(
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

/// iceoryx2's refusal of a port, said with the limit it hit and how to raise it when the
/// topic is full.
fn port_refusal(iceoryx: String, port: &str, limit: usize) -> String {
    if iceoryx.contains("ExceedsMaxSupported") {
        format!(
            "all {limit} {port} slots of the topic are taken (by the daemon's actors and the \
             monitors attached; `mbot monitor list` shows them): detach a monitor, or raise \
             the topic's max_subscribers in runtime/src/topic.rs and rebuild ({iceoryx})"
        )
    } else {
        iceoryx
    }
}

pub(super) fn make_subscriber<S: iceoryx2::service::Service, T: Message>(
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
            reason: port_refusal(reason(e), "subscriber", qos.max_subscribers),
        })
}

pub(super) fn make_notifier<S: iceoryx2::service::Service>(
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

pub(super) fn make_listener<S: iceoryx2::service::Service>(
    node: &Node<S>,
    service: &str,
    qos: Qos,
) -> Result<IoxListener<S>, BusError> {
    event_service(node, service, qos)?
        .listener_builder()
        .create()
        .map_err(|e| BusError::Port {
            service: service.into(),
            reason: port_refusal(reason(e), "listener", qos.max_subscribers),
        })
}
