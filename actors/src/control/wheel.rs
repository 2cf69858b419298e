//! Wheel set points to motor duty: the inverse motor map (eq. 3) as feedforward, with the
//! wheel PID on top in closed loop.

use super::config::WheelPidConfig;
use super::pid::WheelPid;
use mbot_runtime::config::MotorCalibration;
use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WheelMode {
    Open,
    Closed,
}

/// Duty cycles for wheel speeds by the calibration alone, clamped to [-1, 1].
pub fn open_loop_duty(cal: &MotorCalibration, left_mps: f64, right_mps: f64) -> (f64, f64) {
    (
        cal.left.duty_for(left_mps).clamp(-1.0, 1.0),
        cal.right.duty_for(right_mps).clamp(-1.0, 1.0),
    )
}

/// Both wheels' controllers.
#[derive(Debug, Clone)]
pub struct WheelController {
    mode: WheelMode,
    calibration: MotorCalibration,
    left: WheelPid,
    right: WheelPid,
}

impl WheelController {
    pub fn new(
        mode: WheelMode,
        calibration: &MotorCalibration,
        pid: &WheelPidConfig,
        dt_s: f64,
    ) -> Self {
        Self {
            mode,
            calibration: calibration.clone(),
            left: WheelPid::new(pid, dt_s),
            right: WheelPid::new(pid, dt_s),
        }
    }

    /// Duty for the set points, given the measured wheel speeds.
    pub fn update(&mut self, setpoint: (f64, f64), measured: (f64, f64), dt_s: f64) -> (f64, f64) {
        let (ff_left, ff_right) = open_loop_duty(&self.calibration, setpoint.0, setpoint.1);
        if self.mode == WheelMode::Open {
            return (ff_left, ff_right);
        }
        let left = self.left.update(setpoint.0, measured.0, dt_s);
        let right = self.right.update(setpoint.1, measured.1, dt_s);
        // A zero set point is a stop: no correction may creep the wheel.
        let duty = |sp: f64, ff: f64, fb: f64| {
            if sp == 0.0 {
                0.0
            } else {
                (ff + fb).clamp(-1.0, 1.0)
            }
        };
        (
            duty(setpoint.0, ff_left, left),
            duty(setpoint.1, ff_right, right),
        )
    }

    pub fn reset(&mut self) {
        self.left.reset();
        self.right.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_loop_applies_the_deadband_map_and_saturates() {
        let cal = MotorCalibration::default();
        assert_eq!(open_loop_duty(&cal, 0.0, 0.0), (0.0, 0.0));
        assert_eq!(open_loop_duty(&cal, 5.0, -5.0), (1.0, -1.0));
        let (l, r) = open_loop_duty(&cal, 0.3, -0.3);
        assert!((l - (1.02867 * 0.3 + 0.09117)).abs() < 1e-12);
        assert!((r - (1.1124 * -0.3 - 0.08181)).abs() < 1e-12);
    }

    #[test]
    fn closed_loop_adds_the_pid_and_stops_dead_on_zero() {
        let cal = MotorCalibration::default();
        let mut c = WheelController::new(WheelMode::Closed, &cal, &WheelPidConfig::default(), 0.02);
        let (l, _) = c.update((0.3, 0.3), (0.0, 0.0), 0.02);
        let (ff, _) = open_loop_duty(&cal, 0.3, 0.3);
        assert!(
            l > ff,
            "a slow wheel gets more than the feedforward: {l} vs {ff}"
        );
        assert_eq!(c.update((0.0, 0.0), (0.2, 0.2), 0.02), (0.0, 0.0));
    }
}
