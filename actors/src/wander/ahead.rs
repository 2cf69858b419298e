//! Reading the latest scan for the way ahead: the nearest return in the cone and how far
//! the lane the robot's disc sweeps is free, straight on or after a turn.

use super::WanderConfig;
use mbot_runtime::msg::LidarScan;

/// What the latest scan says about driving straight ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ahead {
    /// The nearest return within the cone (m).
    pub cone_m: f64,
    /// Returns within the cone.
    pub cone_returns: usize,
    /// How far ahead the lane the robot's disc sweeps is free (m).
    pub lane_m: f64,
}

impl Ahead {
    pub fn of(scan: &LidarScan, config: &WanderConfig) -> Self {
        Self::toward(scan, config, 0.0)
    }

    /// What driving straight would meet were the robot turned by `heading_rad` first.
    pub fn toward(scan: &LidarScan, config: &WanderConfig, heading_rad: f64) -> Self {
        let mut me = Ahead {
            cone_m: f64::INFINITY,
            cone_returns: 0,
            lane_m: f64::INFINITY,
        };
        let half_lane = config.robot_radius_m + config.side_margin_m;
        for (range, angle, _) in scan.beams() {
            let r = f64::from(range);
            let a = mbot_runtime::geometry::wrap_angle(f64::from(angle) - heading_rad);
            if !(r.is_finite() && r >= config.min_range_m && a.is_finite()) {
                continue;
            }
            if a.abs() <= config.cone_half_angle_rad {
                me.cone_m = me.cone_m.min(r);
                me.cone_returns += 1;
            }
            let (ahead, side) = (r * a.cos(), (r * a.sin()).abs());
            if ahead > 0.0 && side < half_lane {
                me.lane_m = me.lane_m.min(ahead);
            }
        }
        me
    }

    /// Whether a drive may go on.
    pub fn is_clear(&self, config: &WanderConfig) -> bool {
        self.cone_returns >= config.min_returns
            && self.cone_m > config.clearance_m
            && self.lane_m > config.lane_ahead_m
    }

    /// Whether a drive may start.
    pub fn has_room(&self, config: &WanderConfig) -> bool {
        self.is_clear(config) && self.lane_m > config.start_lane_ahead_m
    }
}
