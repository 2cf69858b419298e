//! The `pwm_sweep` actor: each duty of the calibration sweep held for its window, the
//! wheels spinning in place, then the motors off.

use super::sweep::build_pwm_sweep as build;
use mbot_runtime::topics;
use mbot_testkit::Harness;

/// Steps of 0.5 (-1, -0.5, 0, 0.5, 1), each 0.5 s settling and 0.5 s measuring.
const PARAMS: &str = "duty_step = 0.5\nsettle_s = 0.5\nmeasure_s = 0.5";

fn duty(h: &Harness) -> (f32, f32) {
    let d = h.latest(topics::MOTOR_PWM).unwrap().unwrap();
    (d.left_duty, d.right_duty)
}

#[test]
fn each_duty_is_held_for_its_step_with_the_wheels_opposed_then_the_motors_stop() {
    let mut h = Harness::builder("pwm_sweep", build)
        .params(PARAMS)
        .start()
        .unwrap();
    h.watch(topics::MOTOR_PWM).unwrap();
    // The sweep's time starts at its first tick.
    h.tick().unwrap();
    assert_eq!(duty(&h), (-1.0, 1.0));
    // 0.98 s in: still the first step.
    h.ticks(49).unwrap();
    assert_eq!(duty(&h), (-1.0, 1.0));
    // 1.1 s in: the second.
    h.ticks(6).unwrap();
    assert_eq!(duty(&h), (-0.5, 0.5));
    // 4.1 s in: the last, full forward on the left.
    h.ticks(150).unwrap();
    assert_eq!(duty(&h), (1.0, -1.0));
    // 5.1 s in: the sweep is over and the motors stay off.
    h.ticks(50).unwrap();
    assert_eq!(duty(&h), (0.0, 0.0));
}

#[test]
fn a_duty_step_outside_zero_to_one_is_refused() {
    for step in ["0.0", "1.5", "nan"] {
        let err = Harness::builder("pwm_sweep", build)
            .params(&format!("duty_step = {step}"))
            .build()
            .err()
            .unwrap();
        assert!(
            err.to_string()
                .contains("key 'duty_step': must be in (0, 1]"),
            "{err}"
        );
    }
}
