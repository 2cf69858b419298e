//! Finding what runs on this machine: nodes, services, daemons; cleaning up after crashes.

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// A live (or dead) iceoryx2 node of ours.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeEntry {
    pub name: String,
    pub pid: i32,
    pub alive: bool,
}

/// A service under `mbot/`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceEntry {
    pub name: String,
    pub pattern: String,
    /// Nodes attached to the service.
    pub nodes: usize,
}

/// Why discovery failed.
#[derive(Debug, thiserror::Error)]
#[error("cannot list {what}: {reason}")]
pub struct DiscoveryError {
    what: &'static str,
    reason: String,
}

/// Every node whose name starts with `mbot/`.
pub fn list_nodes() -> Result<Vec<NodeEntry>, DiscoveryError> {
    let mut out = Vec::new();
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        let (view_details, alive) = match &state {
            NodeState::Alive(v) => (v.details().clone(), true),
            NodeState::Dead(v) => (v.details().clone(), false),
            _ => return CallbackProgression::Continue,
        };
        if let Some(d) = view_details {
            let name = d.name().to_string();
            if name.starts_with("mbot/") {
                out.push(NodeEntry {
                    name,
                    pid: d.process_id().value(),
                    alive,
                });
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| DiscoveryError {
        what: "nodes",
        reason: format!("{e:?}"),
    })?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// Every service whose name starts with `mbot/`.
pub fn list_services() -> Result<Vec<ServiceEntry>, DiscoveryError> {
    let mut out = Vec::new();
    ipc::Service::list(Config::global_config(), |details| {
        let name = details.static_details.name().to_string();
        if name.starts_with("mbot/") {
            let pattern = format!("{:?}", details.static_details.messaging_pattern());
            let nodes = details
                .dynamic_details
                .as_ref()
                .map_or(0, |d| d.nodes.len());
            out.push(ServiceEntry {
                name,
                pattern: pattern_name(&pattern),
                nodes,
            });
        }
        CallbackProgression::Continue
    })
    .map_err(|e| DiscoveryError {
        what: "services",
        reason: format!("{e:?}"),
    })?;
    out.sort_by(|a, b| a.name.cmp(&b.name).then(a.pattern.cmp(&b.pattern)));
    Ok(out)
}

fn pattern_name(debug: &str) -> String {
    let head = debug.split(['(', ' ', '{']).next().unwrap_or(debug);
    match head {
        "PublishSubscribe" => "publish_subscribe".into(),
        "Event" => "event".into(),
        other => other.to_lowercase(),
    }
}

/// Robots with a live daemon, with the daemon's pid.
pub fn running_daemons() -> Result<Vec<(String, i32)>, DiscoveryError> {
    Ok(list_nodes()?
        .into_iter()
        .filter(|n| n.alive)
        .filter_map(|n| {
            let robot = n
                .name
                .strip_prefix("mbot/")?
                .strip_suffix("/daemon")?
                .to_string();
            Some((robot, n.pid))
        })
        .collect())
}

/// Removes the resources of nodes whose process died (after a kill -9). Returns how many.
pub fn cleanup_dead_nodes() -> Result<usize, DiscoveryError> {
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| DiscoveryError {
        what: "nodes",
        reason: format!("{e:?}"),
    })?;
    let mut removed = 0;
    for view in dead {
        if view.try_remove_stale_resources().is_ok() {
            removed += 1;
        }
    }
    Ok(removed)
}
