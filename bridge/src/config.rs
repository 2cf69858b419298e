//! The `[bridge]` section of a robot config: how `mbot bridge` (and the monitors that reach
//! the robot through it) talk over the network with Zenoh.
//!
//! The defaults keep traffic where it belongs: the bridge listens on the loopback only,
//! multicast scouting is off, and nothing from the network is let in. Reaching the robot
//! from a laptop means naming an address to listen on; letting commands in means naming
//! each command. TLS and user/password authentication are Zenoh's own, set up from here.

use mbot_runtime::config::{Invalid, RobotSection, Validate};
use serde::Deserialize;
use std::path::PathBuf;

/// How the bridge talks over the network.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Zenoh endpoints the bridge listens on (`tcp/ADDR:PORT`, `tls/ADDR:PORT`).
    pub listen: Vec<String>,
    /// Zenoh endpoints the bridge connects to (another robot's bridge, a router).
    pub connect: Vec<String>,
    /// Find peers by UDP multicast: only on a real LAN where every peer is trusted.
    pub multicast_scouting: bool,
    /// A link that is silent this long is declared lost and retried.
    pub lease_ms: u64,
    /// The command names let in from the network (`goal`, `drive`, `stop`, `explore`,
    /// `localize`); `mbot bridge --allow-commands` overrides it. Empty: read-only.
    pub allow_commands: Vec<String>,
    /// Samples waiting to be sent before the newest are dropped (and counted).
    pub queue_samples: usize,
    /// Bytes waiting to be sent before the newest are dropped (and counted).
    pub queue_bytes: usize,
    /// Topics whose samples are large (map, particles) are sent at most this often.
    pub bulk_rate_hz: f64,
    pub tls: Option<BridgeTlsConfig>,
    pub auth: Option<BridgeAuthConfig>,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: Vec::new(),
            multicast_scouting: false,
            lease_ms: 10_000,
            allow_commands: Vec::new(),
            queue_samples: 1024,
            queue_bytes: 16 << 20,
            bulk_rate_hz: 2.0,
            tls: None,
            auth: None,
        }
    }
}

/// Zenoh's TLS (for `tls/...` endpoints): the files are PEM.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeTlsConfig {
    /// The authority that signed the other side's certificate.
    pub root_ca_certificate: PathBuf,
    /// This side's certificate and key, for the endpoints it listens on.
    pub listen_certificate: Option<PathBuf>,
    pub listen_private_key: Option<PathBuf>,
    /// This side's certificate and key when it connects (mutual TLS).
    pub connect_certificate: Option<PathBuf>,
    pub connect_private_key: Option<PathBuf>,
    /// Ask the other side for a certificate too.
    #[serde(default)]
    pub enable_mtls: bool,
}

/// Zenoh's user/password authentication: a link is refused unless both sides agree.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeAuthConfig {
    /// The name and password this side gives.
    pub user: String,
    pub password: String,
    /// `user:password` lines this side accepts (a listening bridge needs it).
    pub dictionary_file: Option<PathBuf>,
}

impl BridgeConfig {
    /// How often the bulk topics are forwarded, as a period.
    pub fn bulk_period_ns(&self) -> Result<u64, mbot_runtime::config::Invalid> {
        mbot_runtime::duration::period_ns_from_hz("bulk_rate_hz", self.bulk_rate_hz)
    }
}

impl Validate for BridgeConfig {
    /// Checks what Zenoh would only refuse later, or not at all.
    fn validate(&self) -> Result<(), Invalid> {
        let bad = |key, message: String| Err(Invalid::new(key, message));
        for (key, list) in [("listen", &self.listen), ("connect", &self.connect)] {
            for endpoint in list {
                if let Err(message) = check_endpoint(endpoint) {
                    return bad(key, message);
                }
            }
        }
        if self.lease_ms < 500 {
            return bad(
                "lease_ms",
                format!("must be at least 500, got {}", self.lease_ms),
            );
        }
        if self.queue_samples == 0 || self.queue_bytes < 1 << 20 {
            return bad(
                "queue_samples",
                "the queue needs at least 1 sample and queue_bytes at least 1 MiB".into(),
            );
        }
        if let Err(e) = self.bulk_period_ns() {
            return bad("bulk_rate_hz", e.message);
        }
        if let Some(tls) = &self.tls {
            if tls.listen_certificate.is_some() != tls.listen_private_key.is_some() {
                let message = "listen_certificate and listen_private_key go together".into();
                return bad("tls", message);
            }
            if tls.connect_certificate.is_some() != tls.connect_private_key.is_some() {
                let message = "connect_certificate and connect_private_key go together".into();
                return bad("tls", message);
            }
        }
        if let Some(auth) = &self.auth {
            if auth.user.is_empty() || auth.password.is_empty() {
                return bad("auth", "user and password must not be empty".into());
            }
        }
        Ok(())
    }
}

/// An endpoint is `PROTOCOL/ADDRESS`, with a protocol this build speaks.
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let Some((protocol, address)) = endpoint.split_once('/') else {
        return Err(format!(
            "'{endpoint}': expected PROTOCOL/ADDRESS:PORT, such as tcp/127.0.0.1:7447"
        ));
    };
    if !matches!(protocol, "tcp" | "tls") {
        return Err(format!(
            "'{endpoint}': protocol '{protocol}' is not one this build speaks (tcp, tls)"
        ));
    }
    let host_port = address.split('#').next().unwrap_or(address);
    match host_port.rsplit_once(':') {
        Some((host, port)) if !host.is_empty() && port.parse::<u16>().is_ok() => Ok(()),
        _ => Err(format!(
            "'{endpoint}': expected an address with a port, such as {protocol}/127.0.0.1:7447"
        )),
    }
}

impl RobotSection for BridgeConfig {
    const NAME: &'static str = "bridge";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_listen_on_the_loopback_only_and_let_nothing_in() {
        let c = BridgeConfig::default();
        assert_eq!(c.listen, ["tcp/127.0.0.1:7447"]);
        assert!(c.connect.is_empty() && c.allow_commands.is_empty());
        assert!(!c.multicast_scouting);
        c.validate().unwrap();
    }

    #[test]
    fn endpoints_without_a_known_protocol_or_port_are_refused() {
        check_endpoint("tcp/127.0.0.1:7447").unwrap();
        check_endpoint("tcp/[::1]:7447").unwrap();
        check_endpoint("tls/localhost:7448").unwrap();
        for bad in [
            "127.0.0.1:7447",
            "udp/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/:1",
        ] {
            let err = check_endpoint(bad).unwrap_err();
            assert!(err.contains(bad), "{err}");
        }
        let c = BridgeConfig {
            connect: vec!["quic/1.2.3.4:5".into()],
            ..BridgeConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "connect");
    }

    #[test]
    fn half_a_tls_identity_is_refused() {
        let c: BridgeConfig = toml::from_str(
            "[tls]\nroot_ca_certificate = \"ca.pem\"\nlisten_certificate = \"c.pem\"\n",
        )
        .unwrap();
        let err = c.validate().unwrap_err();
        assert_eq!(err.key, "tls");
        assert!(
            err.message.contains("listen_private_key"),
            "{}",
            err.message
        );
    }
}
