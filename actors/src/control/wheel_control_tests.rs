//! The `wheel_control` actor: set points to duty, open loop (eq. 3) or with the wheel PID.

use super::build_wheel_control as build;
use mbot_runtime::msg::WheelSpeeds;
use mbot_runtime::topics;
use mbot_testkit::Harness;

fn started(params: &str) -> Harness {
    let mut h = Harness::builder("wheel_control", build)
        .params(params)
        .start()
        .unwrap();
    h.watch(topics::MOTOR_PWM).unwrap();
    h
}

fn speeds(left_mps: f32, right_mps: f32) -> WheelSpeeds {
    WheelSpeeds {
        stamp_ns: 0,
        left_mps,
        right_mps,
    }
}

fn duty(h: &Harness) -> (f64, f64) {
    let d = h.latest(topics::MOTOR_PWM).unwrap().unwrap();
    (f64::from(d.left_duty), f64::from(d.right_duty))
}

/// The default robot's calibration (Table I) at +-0.3 m/s.
const LEFT_FWD: f64 = 1.02867 * 0.3 + 0.09117;
const RIGHT_FWD: f64 = 1.1124 * 0.3 + 0.08181;

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

#[test]
fn open_loop_gives_the_calibrated_duty_of_each_wheel_and_direction() {
    let mut h = started(r#"mode = "open""#);
    h.publish(topics::WHEEL_SPEED_CMD, &speeds(0.3, -0.3))
        .unwrap();
    h.tick().unwrap();
    let (l, r) = duty(&h);
    assert!(near(l, LEFT_FWD) && near(r, -RIGHT_FWD), "{l} {r}");
    // Past full speed: saturated.
    h.publish(topics::WHEEL_SPEED_CMD, &speeds(5.0, -5.0))
        .unwrap();
    h.tick().unwrap();
    assert_eq!(duty(&h), (1.0, -1.0));
}

#[test]
fn closed_loop_adds_the_pid_to_a_slow_wheel_and_a_zero_set_point_stops_dead() {
    let mut h = started("");
    h.publish(topics::WHEEL_SPEED_CMD, &speeds(0.3, 0.3))
        .unwrap();
    h.publish(topics::WHEEL_SPEEDS, &speeds(0.0, 0.0)).unwrap();
    h.tick().unwrap();
    // Error 0.3: kp 0.6 + ki 0.05 * 0.3 * 0.02, through the 0.1 s output filter (1/6).
    let correction = (2.0 * 0.3 + 0.05 * 0.3 * 0.02) * 0.02 / 0.12;
    let (l, r) = duty(&h);
    assert!(near(l, LEFT_FWD + correction), "{l}");
    assert!(near(r, RIGHT_FWD + correction), "{r}");
    // Stop, while the wheels still turn: nothing may creep them.
    h.publish(topics::WHEEL_SPEED_CMD, &speeds(0.0, 0.0))
        .unwrap();
    h.publish(topics::WHEEL_SPEEDS, &speeds(0.2, 0.2)).unwrap();
    h.tick().unwrap();
    assert_eq!(duty(&h), (0.0, 0.0));
}

#[test]
fn a_restart_forgets_the_pid_state() {
    let mut h = started("");
    h.publish(topics::WHEEL_SPEED_CMD, &speeds(0.3, 0.3))
        .unwrap();
    h.publish(topics::WHEEL_SPEEDS, &speeds(0.0, 0.0)).unwrap();
    h.tick().unwrap();
    let first = duty(&h);
    h.ticks(20).unwrap();
    assert!(
        duty(&h).0 > first.0 + 0.1,
        "the filters and integrator have built up"
    );
    h.stop().unwrap();
    h.start().unwrap();
    // Same set point and measurement as the first tick: the same duty as then.
    h.tick().unwrap();
    assert_eq!(duty(&h), first);
}

#[test]
fn an_unknown_mode_is_refused() {
    let err = Harness::builder("wheel_control", build)
        .params(r#"mode = "half""#)
        .build()
        .err()
        .unwrap();
    assert!(err.to_string().contains("unknown variant `half`"), "{err}");
}
