//! An actor's parameters are refused with the schedule file, the line and the key, whether
//! serde refuses them (an unknown key) or the type's own rules do (a value out of range).

use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use std::path::Path;

fn refusal(params: &str, tag: &str) -> String {
    let mut registry = ActorRegistry::default();
    mbot_actors::register(&mut registry);
    let text = format!(
        "name = \"p\"\n[[executor]]\nname = \"plan\"\ntrigger = \"on_demand\"\n\
         actors = [\"line_planner\", \"explorer\"]\n{params}"
    );
    let schedule = Schedule::parse(Path::new("plan.toml"), &text, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("pe{}-{tag}", std::process::id()));
    match Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 1) {
        Ok(_) => panic!("{params} was accepted"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn a_value_out_of_range_names_file_line_and_key() {
    let e = refusal("[params.line_planner]\n\nspacing_m = -1.0\n", "range");
    assert!(
        e.contains("plan.toml:8: key 'spacing_m': must be a positive number, got -1"),
        "{e}"
    );
}

#[test]
fn a_nested_value_out_of_range_names_its_whole_key() {
    let e = refusal("[params.explorer.planner]\ncost_exponent = 0.0\n", "nested");
    assert!(
        e.contains("plan.toml:7: key 'planner.cost_exponent': must be a positive number"),
        "{e}"
    );
}

#[test]
fn an_unknown_key_names_its_line() {
    let e = refusal("[params.line_planner]\nspacing = 0.2\n", "unknown");
    assert!(
        e.contains("plan.toml:7: key 'spacing': unknown field"),
        "{e}"
    );
}

#[test]
fn a_nan_gain_is_refused() {
    let e = refusal("[params.explorer]\narrive_m = nan\n", "nan");
    assert!(
        e.contains("key 'arrive_m': must be a positive number, got NaN"),
        "{e}"
    );
}
