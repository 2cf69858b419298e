//! The wheel-speed PID of the seed's section II-B (Table II): low-pass filters on the measured
//! speed and on the output, and parallel PD and I paths so the integrator can be limited and
//! reset on its own.

use super::config::WheelPidConfig;
use super::filter::LowPass;

/// One wheel's feedback correction, in duty, to add to the open-loop feedforward.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelPid {
    kp: f64,
    ki: f64,
    kd: f64,
    integrator_limit: f64,
    measured: LowPass,
    output: LowPass,
    integral: f64,
    previous_error: Option<f64>,
    previous_setpoint: f64,
}

impl WheelPid {
    pub fn new(cfg: &WheelPidConfig, dt_s: f64) -> Self {
        Self {
            kp: cfg.kp,
            ki: cfg.ki,
            kd: cfg.kd,
            integrator_limit: cfg.integrator_limit,
            measured: LowPass::new(cfg.measured_filter_tau_s, dt_s),
            output: LowPass::new(cfg.output_filter_tau_s, dt_s),
            integral: 0.0,
            previous_error: None,
            previous_setpoint: 0.0,
        }
    }

    /// The correction for one step of `dt_s` toward `setpoint_mps`, given the raw measured
    /// wheel speed. The integrator resets when the set point is zero or changes sign, so a
    /// stop is a stop and a reversal does not fight an old integral.
    pub fn update(&mut self, setpoint_mps: f64, measured_mps: f64, dt_s: f64) -> f64 {
        let measured = self.measured.filter(measured_mps);
        if setpoint_mps * self.previous_setpoint < 0.0 {
            self.reset_integral();
        }
        self.previous_setpoint = setpoint_mps;
        let error = setpoint_mps - measured;
        let derivative = self.previous_error.map_or(0.0, |e| (error - e) / dt_s);
        self.previous_error = Some(error);
        self.integral = if setpoint_mps == 0.0 {
            0.0
        } else {
            (self.integral + self.ki * error * dt_s)
                .clamp(-self.integrator_limit, self.integrator_limit)
        };
        let pd = self.kp * error + self.kd * derivative;
        self.output.filter(pd + self.integral)
    }

    pub fn reset_integral(&mut self) {
        self.integral = 0.0;
    }

    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Forgets everything (after a stop or a restart).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.previous_error = None;
        self.previous_setpoint = 0.0;
        self.measured.reset(0.0);
        self.output.reset(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> WheelPidConfig {
        WheelPidConfig {
            kp: 2.0,
            ki: 0.5,
            kd: 0.0,
            integrator_limit: 0.2,
            measured_filter_tau_s: 0.0,
            output_filter_tau_s: 0.0,
        }
    }

    #[test]
    fn proportional_and_integral_paths_add() {
        let mut pid = WheelPid::new(&cfg(), 0.02);
        let u = pid.update(0.5, 0.3, 0.02);
        // kp * 0.2 + ki * 0.2 * 0.02
        assert!((u - (0.4 + 0.002)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn the_integrator_saturates_at_its_limit() {
        let mut pid = WheelPid::new(&cfg(), 0.02);
        for _ in 0..10_000 {
            pid.update(1.0, 0.0, 0.02);
        }
        assert!((pid.integral() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn the_integrator_resets_on_stop_and_on_reversal() {
        let mut pid = WheelPid::new(&cfg(), 0.02);
        for _ in 0..100 {
            pid.update(0.5, 0.4, 0.02);
        }
        assert!(pid.integral() > 0.0);
        pid.update(-0.5, 0.4, 0.02);
        assert!(pid.integral() < 0.0, "reversal starts a fresh integral");
        pid.update(0.0, 0.1, 0.02);
        assert_eq!(pid.integral(), 0.0);
    }

    #[test]
    fn derivative_acts_on_the_error_change() {
        let mut c = cfg();
        c.kp = 0.0;
        c.ki = 0.0;
        c.kd = 0.1;
        let mut pid = WheelPid::new(&c, 0.02);
        assert_eq!(
            pid.update(0.5, 0.0, 0.02),
            0.0,
            "no derivative kick on the first step"
        );
        let u = pid.update(0.5, 0.1, 0.02);
        assert!((u - 0.1 * (-0.1 / 0.02)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn closed_loop_on_a_first_order_wheel_settles_to_the_set_point() {
        // A wheel whose speed follows 0.8 * duty with a 50 ms lag, behind a feedforward that
        // is 11% off: alone it would settle at 0.356 m/s; the loop removes the error.
        let c = WheelPidConfig {
            kp: 2.0,
            ki: 5.0,
            kd: 0.0,
            integrator_limit: 1.0,
            measured_filter_tau_s: 0.02,
            output_filter_tau_s: 0.0,
        };
        let mut pid = WheelPid::new(&c, 0.02);
        let mut speed = 0.0;
        for _ in 0..250 {
            let duty = 0.5 / 0.9 * 0.8 + pid.update(0.5, speed, 0.02);
            speed += (0.02 / 0.07) * (0.8 * duty - speed);
        }
        assert!((speed - 0.5).abs() < 0.005, "settled at {speed}");
    }
}
