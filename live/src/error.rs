//! What can go wrong starting the live view. Once it runs, nothing a viewer does stops it:
//! a viewer's bad request is answered with a `status` message, a lost viewer is dropped.

use mbot_runtime::BusError;
use std::net::SocketAddr;

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("cannot serve the Foxglove live view on {addr}: the address is already in use (another program, or another daemon's live view, listens there)")]
    AddressInUse { addr: SocketAddr },
    #[error("cannot serve the Foxglove live view on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("live view setting '{setting}': {reason}")]
    Setting { setting: String, reason: String },
    #[error("cannot start the live view's thread: {0}")]
    Thread(std::io::Error),
    #[error("the live view cannot attach to the topics: {0}")]
    Bus(#[from] BusError),
}

impl LiveError {
    pub(crate) fn bind(addr: SocketAddr, source: std::io::Error) -> Self {
        if source.kind() == std::io::ErrorKind::AddrInUse {
            Self::AddressInUse { addr }
        } else {
            Self::Bind { addr, source }
        }
    }
}
