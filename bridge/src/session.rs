//! Zenoh sessions made from the robot config's `[bridge]` section: the one a bridge runs
//! (a router: it listens, and routes between the monitors and robots that reach it) and the
//! one a remote monitor opens (a peer that connects to the endpoints it is given).
//!
//! Both leave multicast scouting off (and gossip connects nothing) unless the config turns
//! it on, so nothing is found, announced or connected to beyond the endpoints named; the
//! admin space stays closed.

use crate::error::BridgeError;
use crate::BridgeConfig;
use mbot_runtime::config::Validate;
use serde_json::{json, Value};
use zenoh::{Config, Session, Wait};

/// What a session is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// `mbot bridge`: listens on its endpoints, connects to the others, routes.
    Bridge,
    /// A monitor on another machine: connects only.
    Monitor,
}

/// The Zenoh settings, as `(key, JSON value)` pairs for `Config::insert_json5`.
pub fn settings(role: Role, config: &BridgeConfig) -> Vec<(&'static str, Value)> {
    let listen: &[String] = match role {
        Role::Bridge => &config.listen,
        Role::Monitor => &[],
    };
    let mut out = vec![
        (
            "mode",
            json!(match role {
                Role::Bridge => "router",
                Role::Monitor => "peer",
            }),
        ),
        ("listen/endpoints", json!(listen)),
        ("connect/endpoints", json!(config.connect)),
        // A monitor asked to reach a robot says so when it cannot, instead of waiting for
        // ever; once connected, lost links are retried by both sides.
        ("connect/timeout_ms", json!(5000)),
        ("connect/exit_on_failure", json!(role == Role::Monitor)),
        (
            "connect/retry",
            json!({ "period_init_ms": 250, "period_max_ms": 2000, "period_increase_factor": 2 }),
        ),
        (
            "scouting/multicast/enabled",
            json!(config.multicast_scouting),
        ),
        // Gossip would have a monitor connect to whatever endpoints the routers it reached
        // advertise; the bridges route instead, so only the endpoints named are connected.
        (
            "scouting/gossip/autoconnect",
            if config.multicast_scouting {
                json!({ "router": [], "peer": ["router", "peer"] })
            } else {
                json!({ "router": [], "peer": [] })
            },
        ),
        ("transport/link/tx/lease", json!(config.lease_ms)),
        ("adminspace/enabled", json!(false)),
    ];
    if let Some(tls) = &config.tls {
        let path = |p: &Option<std::path::PathBuf>| p.as_ref().map(|p| p.display().to_string());
        out.push((
            "transport/link/tls",
            json!({
                "root_ca_certificate": tls.root_ca_certificate.display().to_string(),
                "listen_certificate": path(&tls.listen_certificate),
                "listen_private_key": path(&tls.listen_private_key),
                "connect_certificate": path(&tls.connect_certificate),
                "connect_private_key": path(&tls.connect_private_key),
                "enable_mtls": tls.enable_mtls,
            }),
        ));
    }
    if let Some(auth) = &config.auth {
        out.push((
            "transport/auth/usrpwd",
            json!({
                "user": auth.user,
                "password": auth.password,
                "dictionary_file": auth.dictionary_file.as_ref().map(|p| p.display().to_string()),
            }),
        ));
    }
    out
}

/// The Zenoh config of [`settings`].
pub fn zenoh_config(role: Role, config: &BridgeConfig) -> Result<Config, BridgeError> {
    if let Err(e) = config.validate() {
        return Err(BridgeError::Config {
            key: e.key.to_string(),
            message: e.message,
        });
    }
    let mut zenoh = Config::default();
    for (key, value) in settings(role, config) {
        zenoh
            .insert_json5(key, &value.to_string())
            .map_err(|e| BridgeError::Config {
                key: key.to_string(),
                message: e.to_string(),
            })?;
    }
    Ok(zenoh)
}

/// Opens a session; an endpoint that cannot be listened on or reached is named.
pub fn open(role: Role, config: &BridgeConfig) -> Result<Session, BridgeError> {
    let zenoh = zenoh_config(role, config)?;
    let endpoints = match role {
        Role::Bridge => format!(
            "listening on [{}], connecting to [{}]",
            config.listen.join(", "),
            config.connect.join(", ")
        ),
        Role::Monitor => format!("connecting to [{}]", config.connect.join(", ")),
    };
    zenoh::open(zenoh)
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("opening a session {endpoints}"), e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BridgeAuthConfig, BridgeTlsConfig};

    fn value<'a>(settings: &'a [(&'static str, Value)], key: &str) -> &'a Value {
        &settings.iter().find(|(k, _)| *k == key).unwrap().1
    }

    #[test]
    fn defaults_scout_nothing_and_a_monitor_listens_nowhere() {
        let config = BridgeConfig::default();
        let bridge = settings(Role::Bridge, &config);
        assert_eq!(value(&bridge, "scouting/multicast/enabled"), &json!(false));
        assert_eq!(
            value(&bridge, "scouting/gossip/autoconnect"),
            &json!({ "router": [], "peer": [] })
        );
        assert_eq!(
            value(&bridge, "listen/endpoints"),
            &json!(["tcp/127.0.0.1:7447"])
        );
        assert_eq!(value(&bridge, "mode"), &json!("router"));
        let monitor = settings(Role::Monitor, &config);
        assert_eq!(value(&monitor, "listen/endpoints"), &json!([]));
        assert_eq!(value(&monitor, "connect/exit_on_failure"), &json!(true));
        // Zenoh accepts every key.
        zenoh_config(Role::Bridge, &config).unwrap();
        zenoh_config(Role::Monitor, &config).unwrap();
    }

    #[test]
    fn tls_and_user_password_reach_zenohs_own_keys() {
        let config = BridgeConfig {
            tls: Some(BridgeTlsConfig {
                root_ca_certificate: "ca.pem".into(),
                listen_certificate: Some("robot.pem".into()),
                listen_private_key: Some("robot.key".into()),
                connect_certificate: None,
                connect_private_key: None,
                enable_mtls: false,
            }),
            auth: Some(BridgeAuthConfig {
                user: "operator".into(),
                password: "secret".into(),
                dictionary_file: Some("users.txt".into()),
            }),
            ..BridgeConfig::default()
        };
        let s = settings(Role::Bridge, &config);
        assert_eq!(
            value(&s, "transport/link/tls")["listen_certificate"],
            "robot.pem"
        );
        assert_eq!(value(&s, "transport/auth/usrpwd")["user"], "operator");
        let zenoh = zenoh_config(Role::Bridge, &config).unwrap();
        let shown = format!("{:?}", zenoh.get_json("transport/auth/usrpwd/user"));
        assert!(shown.contains("operator"), "{shown}");
    }

    #[test]
    fn a_bad_endpoint_is_refused_with_its_key() {
        let config = BridgeConfig {
            listen: vec!["tcp/nowhere".into()],
            ..BridgeConfig::default()
        };
        let err = zenoh_config(Role::Bridge, &config).unwrap_err().to_string();
        assert!(
            err.contains("bridge.listen") && err.contains("tcp/nowhere"),
            "{err}"
        );
    }
}
