//! Differential-drive dynamics with wheel slip.
//!
//! Each motor is a DC motor seen through its calibration: at duty `d` it would settle the
//! wheel's tread at `v_ss(d)`, the inverse of `d = slope * v + intercept` (zero inside the
//! deadband), and it pushes the tread with a force proportional to `v_ss(d) - u`, where `u`
//! is the tread speed (a back-EMF motor: force falls linearly with speed). The tread pushes
//! the ground with a traction force `F`; the ground pushes the body back with `F`:
//!
//! ```text
//! m_w du_i/dt = (v_ss_i - u_i) - F_i          (each wheel, force units where k = 1)
//! M   dv/dt   = F_l + F_r                     (body speed)
//! J   dw/dt   = (b / 2) (F_r - F_l)           (body yaw rate)
//! ```
//!
//! A gripping wheel's tread moves with the ground under it, `u_i = v -+ w b / 2`; that fixes
//! `F_i` (a 2 x 2 linear solve). When the needed `|F_i|` exceeds the traction limit
//! `(M / 2) * traction_limit_mps2`, the wheel slips: `F_i` is the limit, signed against the
//! tread's motion over the ground, and the wheel spins on its own inertia until the tread
//! speed meets the ground speed again. The encoders count `u`, the pose follows `v` and `w`.
//!
//! The masses come from time constants: `m_w = wheel_tau_s` (a free wheel's time constant
//! `m_w / k`), `M / 2 = body_tau_s - wheel_tau_s` (driving straight, `(m_w + M / 2) / k`),
//! and `J = yaw_inertia_ratio * M * (b / 2)^2`. In steady state the forces vanish, so a
//! wheel's speed is exactly `v_ss(duty)`.

use super::config::PhysicsConfig;
use mbot_runtime::config::WheelCalibration;

/// Wheel speed a duty settles at: the calibration inverted, zero inside the deadband.
pub fn steady_speed(cal: &WheelCalibration, duty: f64) -> f64 {
    if duty > cal.intercept_fwd {
        (duty - cal.intercept_fwd) / cal.slope_fwd
    } else if duty < cal.intercept_rev {
        (duty - cal.intercept_rev) / cal.slope_rev
    } else {
        0.0
    }
}

/// The state of the drive: tread speeds, body speed and yaw rate, and slip.
#[derive(Debug, Clone)]
pub(crate) struct Drive {
    motors: [WheelCalibration; 2],
    half_track_m: f64,
    m_wheel: f64,
    inv_mass: f64,
    inv_yaw_inertia: f64,
    max_traction: f64,
    /// Tread speeds (what the encoders see), left and right.
    pub u: [f64; 2],
    /// Body speed along its heading and yaw rate.
    pub v: f64,
    pub w: f64,
    /// Body acceleration of the last step.
    pub dv: f64,
    /// Which wheels slip, and in which direction (sign of tread minus ground speed).
    slip: [Option<f64>; 2],
}

impl Drive {
    pub fn new(motors: [WheelCalibration; 2], wheelbase_m: f64, p: &PhysicsConfig) -> Self {
        let half_track_m = wheelbase_m / 2.0;
        let m_wheel = p.wheel_tau_s;
        let half_mass = p.body_tau_s - p.wheel_tau_s;
        let mass = 2.0 * half_mass;
        let yaw_inertia = p.yaw_inertia_ratio * mass * half_track_m * half_track_m;
        Self {
            motors,
            half_track_m,
            m_wheel,
            inv_mass: 1.0 / mass,
            inv_yaw_inertia: 1.0 / yaw_inertia,
            max_traction: half_mass * p.traction_limit_mps2,
            u: [0.0; 2],
            v: 0.0,
            w: 0.0,
            dv: 0.0,
            slip: [None; 2],
        }
    }

    /// Ground speed under each wheel.
    pub fn ground(&self) -> [f64; 2] {
        let s = self.w * self.half_track_m;
        [self.v - s, self.v + s]
    }

    pub fn slipping(&self) -> [bool; 2] {
        [self.slip[0].is_some(), self.slip[1].is_some()]
    }

    /// Traction forces that keep the gripping wheels' treads on the ground (slipping wheels
    /// take the limit), with `fm` the motor forces.
    fn traction(&mut self, fm: [f64; 2], g: [f64; 2]) -> [f64; 2] {
        // d(ground_i)/dt = a F_i + c F_j; gripping: (fm_i - F_i) / m_w = a F_i + c F_j.
        let (a, c) = {
            let b = self.half_track_m * self.half_track_m * self.inv_yaw_inertia;
            (self.inv_mass + b, self.inv_mass - b)
        };
        let d = 1.0 / self.m_wheel + a;
        let mut f = [0.0; 2];
        for _ in 0..3 {
            for i in 0..2 {
                if let Some(sign) = self.slip[i] {
                    let rel = self.u[i] - g[i];
                    let sign = if rel != 0.0 { rel.signum() } else { sign };
                    self.slip[i] = Some(sign);
                    f[i] = sign * self.max_traction;
                }
            }
            let rhs = [fm[0] / self.m_wheel, fm[1] / self.m_wheel];
            match self.slip {
                [None, None] => {
                    // d F_l + c F_r = rhs_l; c F_l + d F_r = rhs_r
                    let det = d * d - c * c;
                    f = [
                        (d * rhs[0] - c * rhs[1]) / det,
                        (d * rhs[1] - c * rhs[0]) / det,
                    ];
                }
                [None, Some(_)] => f[0] = (rhs[0] - c * f[1]) / d,
                [Some(_), None] => f[1] = (rhs[1] - c * f[0]) / d,
                [Some(_), Some(_)] => {}
            }
            let mut changed = false;
            let limit = self.max_traction;
            for (slip, force) in self.slip.iter_mut().zip(f) {
                if slip.is_none() && force.abs() > limit {
                    *slip = Some(force.signum());
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        f
    }

    /// Advances by `dt_s` with the motors at `duty`.
    pub fn step(&mut self, duty: [f64; 2], dt_s: f64) {
        let vss = [
            steady_speed(&self.motors[0], duty[0]),
            steady_speed(&self.motors[1], duty[1]),
        ];
        let fm = [vss[0] - self.u[0], vss[1] - self.u[1]];
        let g = self.ground();
        let f = self.traction(fm, g);
        self.dv = (f[0] + f[1]) * self.inv_mass;
        let dw = self.half_track_m * (f[1] - f[0]) * self.inv_yaw_inertia;
        for i in 0..2 {
            self.u[i] += (fm[i] - f[i]) / self.m_wheel * dt_s;
        }
        self.v += self.dv * dt_s;
        self.w += dw * dt_s;
        self.settle();
    }

    /// Puts gripping treads on the ground again and lets slipping ones grip once their speed
    /// meets the ground's.
    fn settle(&mut self) {
        let g = self.ground();
        for (i, g) in g.into_iter().enumerate() {
            match self.slip[i] {
                None => self.u[i] = g,
                Some(sign) if (self.u[i] - g) * sign <= 0.0 => {
                    self.slip[i] = None;
                    self.u[i] = g;
                }
                Some(_) => {}
            }
        }
    }

    /// The body hit something: it stops moving along its heading (turning in place is still
    /// free, as the robot is a disc). Gripping wheels stall with it.
    pub fn stop_translation(&mut self) {
        self.v = 0.0;
        self.dv = 0.0;
        self.settle();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive() -> Drive {
        let cal = WheelCalibration::symmetric(1.0, 0.1);
        Drive::new([cal, cal], 0.16, &PhysicsConfig::default())
    }

    #[test]
    fn the_body_time_constant_is_the_configured_one() {
        let mut d = drive();
        // 0.2 m/s target: gentle enough not to slip.
        for _ in 0..100 {
            d.step([0.3, 0.3], 1e-3);
        }
        // After one time constant a first-order lag is at 1 - 1/e of the step.
        let expected = 0.2 * (1.0 - (-1.0f64).exp());
        assert!((d.v - expected).abs() < 0.004, "v = {}", d.v);
        assert_eq!(d.slipping(), [false, false]);
        assert!(d.w.abs() < 1e-12);
    }

    #[test]
    fn turning_in_place_has_no_forward_speed() {
        let mut d = drive();
        for _ in 0..2000 {
            d.step([0.3, -0.3], 1e-3);
        }
        assert!(d.v.abs() < 1e-12);
        // Left forward, right back: clockwise.
        assert!((d.w + 0.4 / 0.16).abs() < 1e-6, "w = {}", d.w);
    }
}
