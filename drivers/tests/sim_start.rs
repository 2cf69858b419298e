//! Where the simulated robot may start: inside its world and clear of its walls.

use mbot_drivers::sim::SimRobot;
use mbot_drivers::Hardware;
use mbot_runtime::RobotConfig;

#[test]
fn a_start_inside_a_wall_is_refused() {
    let table: toml::Table = toml::from_str("start_pose = [4.85, 0.0, 0.0]").unwrap();
    let Err(e) = SimRobot::open(&RobotConfig::with_name("s"), &table, 1) else {
        panic!("opened inside a wall");
    };
    assert!(e.to_string().contains("setting 'start_pose'"), "{e}");
}

#[test]
fn a_start_outside_the_world_is_refused_with_the_worlds_extent() {
    let table: toml::Table =
        toml::from_str("world = \"maze\"\nstart_pose = [100.0, 100.0, 0.0]").unwrap();
    let Err(e) = SimRobot::open(&RobotConfig::with_name("s"), &table, 1) else {
        panic!("opened outside the world");
    };
    let text = e.to_string();
    assert!(
        text.contains("setting 'start_pose'") && text.contains("(100, 100) lies outside the world"),
        "{text}"
    );
    // The empty floor has no edge.
    let table: toml::Table =
        toml::from_str("world = \"empty\"\nstart_pose = [100.0, 100.0, 0.0]").unwrap();
    assert!(SimRobot::open(&RobotConfig::with_name("s"), &table, 1).is_ok());
}
