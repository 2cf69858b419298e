//! The robot-frame velocity controller of the seed's section II-E (eq. 7, Table III).

use super::config::VelocityConfig;
use super::filter::LowPass;

/// Turns a (v, w) command into wheel set points.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityController {
    wheelbase_m: f64,
    turn_kp: f64,
    fwd_kp: f64,
    forward: LowPass,
}

/// Left and right wheel ground speeds for a forward speed `v` and turn rate `w` (eq. 7).
pub fn wheel_speeds(v_mps: f64, w_radps: f64, wheelbase_m: f64) -> (f64, f64) {
    (
        v_mps - w_radps * wheelbase_m / 2.0,
        v_mps + w_radps * wheelbase_m / 2.0,
    )
}

impl VelocityController {
    pub fn new(cfg: &VelocityConfig, wheelbase_m: f64, dt_s: f64) -> Self {
        Self {
            wheelbase_m,
            turn_kp: cfg.turn_kp,
            fwd_kp: cfg.fwd_kp,
            forward: LowPass::new(cfg.fwd_filter_tau_s, dt_s),
        }
    }

    /// The forward command after the slip filter: rises through the low-pass, but a command
    /// that drops below the filtered value (or reverses) goes straight through, so the robot
    /// stops when told to.
    pub fn filter_forward(&mut self, v_mps: f64) -> f64 {
        let filtered = self.forward.value();
        if v_mps * filtered < 0.0 || v_mps.abs() < filtered.abs() {
            self.forward.reset(v_mps);
            v_mps
        } else {
            self.forward.filter(v_mps)
        }
    }

    /// Wheel set points for the command (v, w), given the measured (v, w).
    pub fn update(
        &mut self,
        v_mps: f64,
        w_radps: f64,
        measured_v: f64,
        measured_w: f64,
    ) -> (f64, f64) {
        let v = self.filter_forward(v_mps);
        let v = v + self.fwd_kp * (v - measured_v);
        let w = w_radps + self.turn_kp * (w_radps - measured_w);
        wheel_speeds(v, w, self.wheelbase_m)
    }

    pub fn reset(&mut self) {
        self.forward.reset(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller() -> VelocityController {
        VelocityController::new(&VelocityConfig::default(), 0.16, 0.02)
    }

    #[test]
    fn turning_left_speeds_up_the_right_wheel() {
        let (l, r) = wheel_speeds(0.2, 1.0, 0.16);
        assert!((l - 0.12).abs() < 1e-12 && (r - 0.28).abs() < 1e-12);
    }

    #[test]
    fn forward_commands_ramp_through_the_filter() {
        let mut c = controller();
        let first = c.filter_forward(0.5);
        assert!((first - 0.5 * 0.02 / 0.52).abs() < 1e-12, "{first}");
        let mut v = first;
        for _ in 0..25 {
            v = c.filter_forward(0.5);
        }
        assert!(v > 0.3 && v < 0.5, "{v}");
    }

    #[test]
    fn a_drop_in_the_command_bypasses_the_filter() {
        let mut c = controller();
        for _ in 0..200 {
            c.filter_forward(0.5);
        }
        assert_eq!(c.filter_forward(0.1), 0.1);
        assert_eq!(c.filter_forward(0.0), 0.0);
        // From a stop, reversing ramps through the filter like any start.
        assert!((c.filter_forward(-0.2) + 0.2 * 0.02 / 0.52).abs() < 1e-12);
        // A reversal while moving goes straight through.
        for _ in 0..200 {
            c.filter_forward(0.5);
        }
        assert_eq!(c.filter_forward(-0.2), -0.2);
    }

    #[test]
    fn the_turn_loop_corrects_a_slow_turn() {
        let mut c = controller();
        // Asked for 1 rad/s, measuring 0.5: the command grows by kp * 0.5.
        let (l, r) = c.update(0.0, 1.0, 0.0, 0.5);
        let w = (r - l) / 0.16;
        assert!((w - 1.35).abs() < 1e-9, "{w}");
    }
}
