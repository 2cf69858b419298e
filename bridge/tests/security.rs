//! Zenoh's TLS and user/password authentication, set up from the `[bridge]` section: the
//! right credentials reach the robot's bridge, wrong ones are turned away.
//!
//! The certificates are made for the test by the `openssl` command (Debian's `openssl`,
//! which `scripts/setup` installs where it is missing).

mod common;

use common::free_port;

use mbot_bridge::{commands, Bridge, BridgeOptions, Remote};
use mbot_bridge::{BridgeAuthConfig, BridgeConfig, BridgeTlsConfig};
use mbot_record::codec;
use mbot_testkit::temp_dir;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the openssl command (Debian's openssl; scripts/setup installs it)");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A certificate authority named `name` in `dir`: `<name>.pem` and `<name>.key`.
fn authority(dir: &Path, name: &str) {
    let (pem, key) = (format!("{name}.pem"), format!("{name}.key"));
    let subject = format!("/CN={name}");
    openssl(
        dir,
        &[
            "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-keyout", &key, "-out",
            &pem, "-subj", &subject,
        ],
    );
}

/// A certificate for `localhost` signed by authority `ca`: `robot.pem`, `robot.key`.
fn robot_certificate(dir: &Path, ca: &str) {
    std::fs::write(
        dir.join("san.ext"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\n",
    )
    .unwrap();
    openssl(
        dir,
        &[
            "req",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            "robot.key",
            "-out",
            "robot.csr",
            "-subj",
            "/CN=localhost",
        ],
    );
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            "robot.csr",
            "-CA",
            &format!("{ca}.pem"),
            "-CAkey",
            &format!("{ca}.key"),
            "-CAcreateserial",
            "-out",
            "robot.pem",
            "-days",
            "1",
            "-extfile",
            "san.ext",
        ],
    );
}

fn start(robot: &str, config: BridgeConfig) -> Bridge {
    Bridge::start(BridgeOptions {
        robot: robot.to_string(),
        topics: codec::ALL.iter().collect(),
        allow: commands::parse_list::<&str>(&[]).unwrap(),
        config,
    })
    .unwrap()
}

/// Whether a monitor with `config` reaches the robot's bridge at `endpoint`.
fn reaches(endpoint: &str, config: &BridgeConfig, robot: &str) -> Result<bool, String> {
    let remote = Remote::connect(&[endpoint.to_string()], config).map_err(|e| e.to_string())?;
    let robots = remote
        .robots(Duration::from_secs(3))
        .map_err(|e| e.to_string())?;
    Ok(robots.iter().any(|r| r.robot == robot))
}

#[test]
fn tls_lets_in_a_monitor_that_trusts_the_robots_authority_and_no_other() {
    let dir = temp_dir("tls");
    authority(&dir, "ca");
    authority(&dir, "other-ca");
    robot_certificate(&dir, "ca");
    let robot = format!("tls{}", std::process::id());
    let endpoint = format!("tls/localhost:{}", free_port());
    let _bridge = start(
        &robot,
        BridgeConfig {
            listen: vec![endpoint.clone()],
            tls: Some(BridgeTlsConfig {
                root_ca_certificate: dir.join("ca.pem"),
                listen_certificate: Some(dir.join("robot.pem")),
                listen_private_key: Some(dir.join("robot.key")),
                connect_certificate: None,
                connect_private_key: None,
                enable_mtls: false,
            }),
            ..BridgeConfig::default()
        },
    );
    let trusting = |ca: &str| BridgeConfig {
        tls: Some(BridgeTlsConfig {
            root_ca_certificate: dir.join(ca),
            listen_certificate: None,
            listen_private_key: None,
            connect_certificate: None,
            connect_private_key: None,
            enable_mtls: false,
        }),
        ..BridgeConfig::default()
    };
    assert_eq!(reaches(&endpoint, &trusting("ca.pem"), &robot), Ok(true));
    let stranger = reaches(&endpoint, &trusting("other-ca.pem"), &robot);
    assert!(
        stranger != Ok(true),
        "a monitor trusting another authority got in"
    );
    // Plain TCP to the TLS port gets nowhere either.
    let plain = endpoint.replace("tls/", "tcp/");
    assert!(reaches(&plain, &BridgeConfig::default(), &robot) != Ok(true));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn user_and_password_are_checked_by_the_robots_bridge() {
    let dir = temp_dir("auth");
    std::fs::write(dir.join("users.txt"), "operator:right-password\n").unwrap();
    let robot = format!("auth{}", std::process::id());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let _bridge = start(
        &robot,
        BridgeConfig {
            listen: vec![endpoint.clone()],
            auth: Some(BridgeAuthConfig {
                user: "robot".into(),
                password: "robot-password".into(),
                dictionary_file: Some(dir.join("users.txt")),
            }),
            ..BridgeConfig::default()
        },
    );
    let as_user = |password: &str| BridgeConfig {
        auth: Some(BridgeAuthConfig {
            user: "operator".into(),
            password: password.into(),
            dictionary_file: None,
        }),
        ..BridgeConfig::default()
    };
    assert_eq!(
        reaches(&endpoint, &as_user("right-password"), &robot),
        Ok(true)
    );
    assert!(reaches(&endpoint, &as_user("wrong-password"), &robot) != Ok(true));
    assert!(reaches(&endpoint, &BridgeConfig::default(), &robot) != Ok(true));
    let _ = std::fs::remove_dir_all(&dir);
}
