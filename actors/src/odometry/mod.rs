//! Wheel odometry (the seed's eqs. 4-6, heading taken at the arc's midpoint) and
//! gyrodometry (Algorithm 1).

use mbot_runtime::geometry::wrap_angle;

mod actor;
#[cfg(test)]
mod actor_tests;
mod config;
mod gyro;
mod history;

pub use actor::build_odometry;
pub use config::OdometryConfig;
pub use gyro::{GyroBias, Gyrodometry, Heading, HeadingFusion};
pub use history::{compose_delta, OdometryHistory};

/// Integrates wheel travel into a pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    pub meters_per_tick: f64,
    pub wheelbase_m: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl Odometry {
    pub fn new(meters_per_tick: f64, wheelbase_m: f64) -> Self {
        Self {
            meters_per_tick,
            wheelbase_m,
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
        }
    }

    /// Applies one encoder reading (eqs. 4-6); returns the heading change used.
    pub fn update(&mut self, left_delta: i32, right_delta: i32) -> f64 {
        self.update_with_heading(left_delta, right_delta, None)
    }

    /// Like [`Odometry::update`], but with the heading change taken from `dtheta_rad` when
    /// given (gyrodometry decides when).
    pub fn update_with_heading(
        &mut self,
        left_delta: i32,
        right_delta: i32,
        dtheta_rad: Option<f64>,
    ) -> f64 {
        let (ds, dtheta_odo) = self.arc(left_delta, right_delta);
        let dtheta = dtheta_rad.unwrap_or(dtheta_odo);
        let mid = self.theta_rad + 0.5 * dtheta;
        self.x_m += ds * mid.cos();
        self.y_m += ds * mid.sin();
        self.theta_rad = wrap_angle(self.theta_rad + dtheta);
        dtheta
    }

    /// Travel and heading change of one reading (eq. 4). Counter-clockwise positive: the
    /// right wheel travelling further turns left.
    pub fn arc(&self, left_delta: i32, right_delta: i32) -> (f64, f64) {
        let sl = f64::from(left_delta) * self.meters_per_tick;
        let sr = f64::from(right_delta) * self.meters_per_tick;
        (0.5 * (sl + sr), (sr - sl) / self.wheelbase_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_travel_moves_along_the_heading() {
        let mut o = Odometry::new(0.001, 0.16);
        for _ in 0..10 {
            o.update(100, 100);
        }
        assert!((o.x_m - 1.0).abs() < 1e-12);
        assert_eq!(o.y_m, 0.0);
        assert_eq!(o.theta_rad, 0.0);
    }

    #[test]
    fn opposite_wheels_turn_in_place_counter_clockwise() {
        let mut o = Odometry::new(0.001, 0.16);
        // dtheta = 2 s / b: each wheel travelling pi b / 4 makes a quarter turn.
        let quarter = (core::f64::consts::PI * 0.16 / 4.0 / 0.001) as i32;
        let dtheta = o.update(-quarter, quarter);
        assert!(
            (dtheta - core::f64::consts::FRAC_PI_2).abs() < 0.01,
            "{dtheta}"
        );
        assert!(o.x_m.abs() < 1e-12 && o.y_m.abs() < 1e-12);
    }

    #[test]
    fn a_gyro_heading_override_bends_the_path() {
        let mut o = Odometry::new(0.001, 0.2);
        o.update_with_heading(1000, 1000, Some(1.0));
        assert!((o.x_m - 0.5f64.cos()).abs() < 1e-12 && (o.theta_rad - 1.0).abs() < 1e-12);
    }

    #[test]
    fn an_arc_uses_the_midpoint_heading() {
        let mut o = Odometry::new(0.001, 0.2);
        o.update(900, 1100);
        // ds = 1.0, dtheta = 1.0: x = cos(0.5), y = sin(0.5).
        assert!((o.x_m - 0.5f64.cos()).abs() < 1e-12);
        assert!((o.y_m - 0.5f64.sin()).abs() < 1e-12);
        assert!((o.theta_rad - 1.0).abs() < 1e-12);
    }
}
