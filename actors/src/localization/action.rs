//! The odometry action model (the seed's eqs. 14-18): the motion between two odometry poses
//! as a rotation, a translation and a second rotation, each perturbed by a normal whose
//! standard deviation is `sqrt(k * |value|)`, with a floor.
//!
//! Two changes to the textbook model:
//!
//! - Reverse motion. Eq. 14 turns a backward move into a half turn, a forward move and a
//!   half turn back, so the noise of two large rotations lands on a short straight move.
//!   When `|rot1| > pi/2` the motion is a reverse: rot1 is flipped by pi and the
//!   translation is negative.
//! - A noise floor. `sqrt(k * |value|)` is zero when the robot stands still (and the
//!   translation noise is zero when it turns in place), so resampled copies of a particle
//!   would stay identical and the cloud would collapse to a few distinct poses. The floor
//!   (default 2 mm and 2 mrad per prediction) is far below the map's 5 cm cells and the
//!   sensor model's 0.1 m sigma, so it never blurs the estimate, yet keeps resampled copies
//!   distinct; 2 mrad moves a 5 m beam end by 1 cm. It only matters below 0.4 mm or 0.4 mrad
//!   of motion (where `sqrt(0.01 * |value|)` falls under it).
//!
//! Below [`TURN_IN_PLACE_M`] of travel the direction of travel is noise (`atan2` of two tiny
//! numbers), so rot1 is taken as zero and the whole heading change goes to rot2.

use super::rng::Rng;
use mbot_runtime::config::check::non_negative;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::geometry::wrap_angle;
use serde::Deserialize;
use std::f64::consts::{FRAC_PI_2, PI};

/// Below this travel (m) the motion counts as a turn in place (rot1 = 0).
pub const TURN_IN_PLACE_M: f64 = 1e-4;

/// The action model's noise parameters (`[action]` in a config).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActionConfig {
    /// Rotation noise: variance k1 * |rot| (rad^2 per rad). The seed's Table IV: 0.01.
    pub k1: f64,
    /// Translation noise: variance k2 * |trans| (m^2 per m). The seed's Table IV: 0.01.
    pub k2: f64,
    /// Least standard deviation of each rotation (rad).
    pub min_rot_std_rad: f64,
    /// Least standard deviation of the translation (m).
    pub min_trans_std_m: f64,
}

impl Default for ActionConfig {
    fn default() -> Self {
        Self {
            k1: 0.01,
            k2: 0.01,
            min_rot_std_rad: 0.002,
            min_trans_std_m: 0.002,
        }
    }
}

impl Validate for ActionConfig {
    fn validate(&self) -> Result<(), Invalid> {
        non_negative("k1", self.k1)?;
        non_negative("k2", self.k2)?;
        non_negative("min_rot_std_rad", self.min_rot_std_rad)?;
        non_negative("min_trans_std_m", self.min_trans_std_m)
    }
}

/// One motion in the robot frame of its start (eqs. 14-15), reverse motion flipped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    pub rot1_rad: f64,
    /// Travel along the heading after rot1; negative when driving backwards.
    pub trans_m: f64,
    pub rot2_rad: f64,
}

impl Motion {
    /// The motion from odometry pose `before` to `after` ([x, y, theta]).
    pub fn between(before: [f64; 3], after: [f64; 3]) -> Self {
        let (dx, dy) = (after[0] - before[0], after[1] - before[1]);
        let dtheta = wrap_angle(after[2] - before[2]);
        let mut trans = dx.hypot(dy);
        let mut rot1 = 0.0;
        if trans >= TURN_IN_PLACE_M {
            rot1 = wrap_angle(dy.atan2(dx) - before[2]);
            if rot1.abs() > FRAC_PI_2 {
                rot1 = wrap_angle(rot1 + PI);
                trans = -trans;
            }
        }
        Self {
            rot1_rad: rot1,
            trans_m: trans,
            rot2_rad: wrap_angle(dtheta - rot1),
        }
    }

    /// True when the robot did not move at all.
    pub fn is_zero(&self) -> bool {
        self.rot1_rad == 0.0 && self.trans_m == 0.0 && self.rot2_rad == 0.0
    }
}

/// Standard deviations of (rot1, trans, rot2) for a motion (eqs. 16-18, with the floor).
pub fn motion_std(config: &ActionConfig, m: &Motion) -> [f64; 3] {
    let rot = |r: f64| (config.k1 * r.abs()).sqrt().max(config.min_rot_std_rad);
    [
        rot(m.rot1_rad),
        (config.k2 * m.trans_m.abs())
            .sqrt()
            .max(config.min_trans_std_m),
        rot(m.rot2_rad),
    ]
}

/// Draws one successor of `pose` under motion `m` with standard deviations `std`.
#[inline]
pub fn sample_motion(pose: [f64; 3], m: &Motion, std: &[f64; 3], rng: &mut Rng) -> [f64; 3] {
    let rot1 = m.rot1_rad + std[0] * rng.normal();
    let trans = m.trans_m + std[1] * rng.normal();
    let rot2 = m.rot2_rad + std[2] * rng.normal();
    let (s, c) = (pose[2] + rot1).sin_cos();
    [
        pose[0] + trans * c,
        pose[1] + trans * s,
        wrap_angle(pose[2] + rot1 + rot2),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_forward_arc_decomposes_as_eqs_14_15() {
        let m = Motion::between([1.0, 1.0, FRAC_PI_2], [1.0, 2.0, PI]);
        assert!(m.rot1_rad.abs() < 1e-12 && (m.trans_m - 1.0).abs() < 1e-12);
        assert!((m.rot2_rad - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn a_backward_move_is_a_negative_translation_not_a_half_turn() {
        let m = Motion::between([0.0, 0.0, 0.3], [-0.3f64.cos(), -0.3f64.sin(), 0.3]);
        assert!(m.rot1_rad.abs() < 1e-12, "{m:?}");
        assert!((m.trans_m + 1.0).abs() < 1e-12 && m.rot2_rad.abs() < 1e-12);
    }

    #[test]
    fn a_turn_in_place_puts_all_rotation_in_rot2() {
        let m = Motion::between([2.0, 3.0, 3.0], [2.0 + 1e-6, 3.0, -3.0]);
        assert_eq!(m.rot1_rad, 0.0);
        assert!((m.rot2_rad - (2.0 * PI - 6.0)).abs() < 1e-12);
        let std = motion_std(&ActionConfig::default(), &m);
        assert_eq!(std[0], 0.002);
        assert_eq!(std[1], 0.002);
        assert!((std[2] - (0.01 * (2.0 * PI - 6.0)).sqrt()).abs() < 1e-12);
    }
}
