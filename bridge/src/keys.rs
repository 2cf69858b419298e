//! Key expressions: everything of robot `R` lies under `mbot/R/`, so the robot's name
//! namespaces a fleet.
//!
//! - `mbot/R/<topic>`: the topic's samples, robot to network.
//! - `mbot/R/@in/<topic>`: commands, network to robot, as queries the bridge answers
//!   (accepted, or refused and why). `@` chunks match no wildcard, so a monitor's
//!   `mbot/R/*` never sees them, nor the two below.
//! - `mbot/R/@bridge`: a liveliness token while the robot's bridge runs; its queryable
//!   answers with what the bridge publishes and lets in (JSON).
//! - `mbot/R/@daemon/<pid>`: a liveliness token while the robot's daemon runs.

/// The samples of `topic`.
pub fn topic(robot: &str, topic: &str) -> String {
    format!("mbot/{robot}/{topic}")
}

/// Every topic of `robot`.
pub fn all_topics(robot: &str) -> String {
    format!("mbot/{robot}/*")
}

/// Where commands for `topic` are sent.
pub fn inbound(robot: &str, topic: &str) -> String {
    format!("mbot/{robot}/@in/{topic}")
}

pub fn bridge(robot: &str) -> String {
    format!("mbot/{robot}/@bridge")
}

pub fn daemon(robot: &str, pid: i32) -> String {
    format!("mbot/{robot}/@daemon/{pid}")
}

/// Every robot's bridge token.
pub const ALL_BRIDGES: &str = "mbot/*/@bridge";
/// Every robot's daemon token.
pub const ALL_DAEMONS: &str = "mbot/*/@daemon/*";

/// The robot and the last chunk of a key `mbot/R/.../LAST`.
pub fn split(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix("mbot/")?;
    let (robot, tail) = rest.split_once('/')?;
    Some((robot, tail.rsplit('/').next()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_put_the_robot_first_and_split_back() {
        assert_eq!(topic("r1", "pose"), "mbot/r1/pose");
        assert_eq!(split("mbot/r1/pose"), Some(("r1", "pose")));
        assert_eq!(split(&daemon("r2", 77)), Some(("r2", "77")));
        assert_eq!(split(&bridge("r2")), Some(("r2", "@bridge")));
        assert_eq!(split("other/r1/pose"), None);
    }
}
