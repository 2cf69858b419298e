//! The `velocity_control` actor: (v, w) commands to wheel set points (eq. 7), with the slip
//! filter on v, the turn loop on the measured w, and the command timeout.

use super::build_velocity_control as build;
use mbot_runtime::msg::{Twist, WheelSpeeds};
use mbot_runtime::topics;
use mbot_testkit::Harness;

const MS: u64 = 1_000_000;
/// The default robot's wheelbase.
const HALF_BASE_M: f64 = 0.1584 / 2.0;

fn started(params: &str) -> Harness {
    let mut h = Harness::builder("velocity_control", build)
        .params(params)
        .start()
        .unwrap();
    h.watch(topics::WHEEL_SPEED_CMD).unwrap();
    h
}

fn twist(stamp_ns: u64, v_mps: f32, w_radps: f32) -> Twist {
    Twist {
        stamp_ns,
        v_mps,
        w_radps,
    }
}

fn set_points(h: &Harness) -> (f64, f64) {
    let s = h.latest(topics::WHEEL_SPEED_CMD).unwrap().unwrap();
    (f64::from(s.left_mps), f64::from(s.right_mps))
}

fn near(a: (f64, f64), b: (f64, f64)) -> bool {
    (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6
}

#[test]
fn a_forward_command_rises_through_the_slip_filter_on_both_wheels() {
    let mut h = started("");
    h.publish(topics::CMD_VEL, &twist(0, 0.2, 0.0)).unwrap();
    h.tick().unwrap();
    // The first step of the 0.5 s low-pass at 20 ms: 0.2 * 0.02 / 0.52.
    let v = 0.2 * 0.02 / 0.52;
    let got = set_points(&h);
    assert!(near(got, (v, v)), "{got:?}");
    h.tick().unwrap();
    let v2 = v + (0.2 - v) * 0.02 / 0.52;
    let got = set_points(&h);
    assert!(near(got, (v2, v2)), "{got:?}");
}

#[test]
fn a_turn_is_split_across_the_wheels_and_corrected_by_the_measured_turn_rate() {
    let mut h = started("");
    h.publish(topics::CMD_VEL, &twist(0, 0.0, 1.0)).unwrap();
    h.tick().unwrap();
    // Nothing measured yet: w = 1 + 0.7 (1 - 0).
    let got = set_points(&h);
    assert!(
        near(got, (-1.7 * HALF_BASE_M, 1.7 * HALF_BASE_M)),
        "{got:?}"
    );
    // The wheels turn at 0.5 rad/s: w = 1 + 0.7 (1 - 0.5).
    let wheel = 0.5 * HALF_BASE_M;
    let measured = WheelSpeeds {
        stamp_ns: 20 * MS,
        left_mps: -wheel as f32,
        right_mps: wheel as f32,
    };
    h.publish(topics::WHEEL_SPEEDS, &measured).unwrap();
    h.tick().unwrap();
    let got = set_points(&h);
    assert!(
        near(got, (-1.35 * HALF_BASE_M, 1.35 * HALF_BASE_M)),
        "{got:?}"
    );
}

#[test]
fn a_command_older_than_the_timeout_is_a_stop() {
    let mut h = started("command_timeout_s = 0.1");
    h.publish(topics::CMD_VEL, &twist(0, 0.2, 0.1)).unwrap();
    // Ticks at 20, 40, ... 100 ms: within 0.1 s of the command's stamp.
    h.ticks(5).unwrap();
    let (l, r) = set_points(&h);
    assert!(l > 0.0 && r > l, "{l} {r}");
    h.tick().unwrap();
    assert_eq!(set_points(&h), (0.0, 0.0));
}

#[test]
fn an_unknown_parameter_is_refused() {
    let err = Harness::builder("velocity_control", build)
        .params("command_timeout = 0.1")
        .build()
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("unknown field `command_timeout`"),
        "{err}"
    );
}
