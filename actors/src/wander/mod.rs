//! Safe wandering for a robot that does not know where it is: spin, then drive straight
//! only while the LIDAR shows clearance ahead, then spin again, for random durations so the
//! robot does not retrace a cycle. It needs no pose and no map, so it cannot be misled by a
//! wrong pose estimate: every command is checked against the latest scan alone.
//!
//! It drives only forward, and only while the nearest return within the cone ahead is
//! farther than the clearance; a scan that is too old, or too few returns in the cone to
//! judge, stops it.

mod actor;

pub use actor::build;

use crate::localization::Rng;
use mbot_runtime::msg::LidarScan;
use serde::Deserialize;

/// `[params.wander]`. Every field has a default.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WanderConfig {
    /// Drive only while every return within the cone is farther than this. Default 0.5 m.
    pub clearance_m: f64,
    /// Half-angle of the cone ahead that must be clear. Default 45 degrees.
    pub cone_half_angle_rad: f64,
    /// Returns shorter than this are not measurements (the LIDAR is blind nearer). 0.15 m.
    pub min_range_m: f64,
    /// The lane the robot's disc sweeps when driving straight must be clear for
    /// `clearance_m` ahead: its half-width is the robot's radius plus a margin (0.1 m +
    /// 0.05 m). The cone alone would let a wall just outside it graze the robot's side.
    pub robot_radius_m: f64,
    pub side_margin_m: f64,
    /// Fewer returns than this in the cone: cannot judge, do not drive. Default 5.
    pub min_returns: usize,
    pub speed_mps: f64,
    pub turn_radps: f64,
    /// Spin durations are drawn uniformly from this range (s). Default [2, 6].
    pub spin_s: [f64; 2],
    /// Drive durations are drawn uniformly from this range (s). Default [2, 8].
    pub drive_s: [f64; 2],
    /// A scan older than this stops the robot (s). Default 0.5.
    pub scan_timeout_s: f64,
}

impl Default for WanderConfig {
    fn default() -> Self {
        Self {
            clearance_m: 0.5,
            cone_half_angle_rad: std::f64::consts::FRAC_PI_4,
            min_range_m: 0.15,
            robot_radius_m: 0.1,
            side_margin_m: 0.05,
            min_returns: 5,
            speed_mps: 0.15,
            turn_radps: 1.0,
            spin_s: [2.0, 6.0],
            drive_s: [2.0, 8.0],
            scan_timeout_s: 0.5,
        }
    }
}

impl WanderConfig {
    pub fn check(&self) -> Result<(), String> {
        let range_ok = |r: [f64; 2]| r[0].is_finite() && r[0] >= 0.0 && r[1] >= r[0];
        let positive = [
            self.clearance_m,
            self.cone_half_angle_rad,
            self.turn_radps,
            self.scan_timeout_s,
        ];
        let ok = positive.iter().all(|&v| v > 0.0)
            && self.speed_mps >= 0.0
            && range_ok(self.spin_s)
            && range_ok(self.drive_s);
        if !ok {
            return Err("wander: clearance_m, cone_half_angle_rad, turn_radps and scan_timeout_s must be > 0, speed_mps >= 0, spin_s and drive_s [min, max] with 0 <= min <= max".into());
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Spin { until_ns: u64, left: bool },
    Drive { until_ns: u64 },
}

/// The wanderer.
pub struct Wander {
    config: WanderConfig,
    rng: Rng,
    phase: Option<Phase>,
}

/// The nearest return that blocks driving straight (within the cone ahead, or in the lane
/// the robot's disc sweeps, by distance ahead), and how many returns the cone holds.
pub fn nearest_ahead(scan: &LidarScan, config: &WanderConfig) -> (f64, usize) {
    let (mut nearest, mut returns) = (f64::INFINITY, 0usize);
    let half_lane = config.robot_radius_m + config.side_margin_m;
    for (range, angle, _) in scan.beams() {
        let (r, a) = (f64::from(range), f64::from(angle));
        if !(r.is_finite() && r >= config.min_range_m) {
            continue;
        }
        if a.abs() <= config.cone_half_angle_rad {
            nearest = nearest.min(r);
            returns += 1;
        }
        let (ahead, side) = (r * a.cos(), (r * a.sin()).abs());
        if ahead > 0.0 && side < half_lane {
            nearest = nearest.min(ahead);
        }
    }
    (nearest, returns)
}

impl Wander {
    pub fn new(config: WanderConfig, seed: u64) -> Result<Self, String> {
        config.check()?;
        Ok(Self {
            config,
            rng: Rng::new(seed),
            phase: None,
        })
    }

    fn draw_ns(&mut self, range: [f64; 2]) -> u64 {
        let s = range[0] + (range[1] - range[0]) * self.rng.uniform();
        (s * 1e9) as u64
    }

    fn spin(&mut self, now_ns: u64) -> Phase {
        let left = self.rng.uniform() < 0.5;
        Phase::Spin {
            until_ns: now_ns + self.draw_ns(self.config.spin_s),
            left,
        }
    }

    /// The command (v m/s, w rad/s) at `now_ns` given the latest scan (with its arrival
    /// time), if any.
    pub fn step(&mut self, now_ns: u64, scan: Option<(&LidarScan, u64)>) -> (f64, f64) {
        let fresh = scan.filter(|&(_, at)| {
            now_ns.saturating_sub(at) as f64 * 1e-9 <= self.config.scan_timeout_s
        });
        let Some((scan, _)) = fresh else {
            return (0.0, 0.0);
        };
        let (nearest, returns) = nearest_ahead(scan, &self.config);
        let clear = returns >= self.config.min_returns && nearest > self.config.clearance_m;
        let phase = match self.phase {
            None => self.spin(now_ns),
            Some(Phase::Spin { until_ns, .. }) if now_ns >= until_ns => {
                if clear {
                    Phase::Drive {
                        until_ns: now_ns + self.draw_ns(self.config.drive_s),
                    }
                } else {
                    self.spin(now_ns)
                }
            }
            Some(Phase::Drive { until_ns }) if now_ns >= until_ns || !clear => self.spin(now_ns),
            Some(p) => p,
        };
        self.phase = Some(phase);
        match phase {
            Phase::Spin { left, .. } => {
                let w = self.config.turn_radps;
                (0.0, if left { w } else { -w })
            }
            Phase::Drive { .. } => (self.config.speed_mps, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scan with every beam at `range` except those within `blocked_rad` of `toward`.
    fn scan(range: f32, toward: f32, blocked_rad: f32, blocked_range: f32) -> Box<LidarScan> {
        let mut s = LidarScan::boxed_empty();
        s.beam_count = 360;
        for i in 0..360 {
            let a = (i as f32).to_radians() - std::f32::consts::PI;
            s.angle_rad[i] = a;
            s.range_m[i] = if (a - toward).abs() <= blocked_rad {
                blocked_range
            } else {
                range
            };
        }
        s
    }

    const S: u64 = 1_000_000_000;

    #[test]
    fn it_spins_first_then_drives_where_it_is_clear() {
        let mut w = Wander::new(WanderConfig::default(), 1).unwrap();
        let open = scan(3.0, 0.0, 0.0, 3.0);
        let (v, omega) = w.step(0, Some((&open, 0)));
        assert_eq!(v, 0.0);
        assert_eq!(omega.abs(), 1.0);
        // Spins last at most 6 s; then the open room lets it drive.
        let (v, omega) = w.step(6 * S + 1, Some((&open, 6 * S)));
        assert_eq!((v, omega), (0.15, 0.0));
    }

    #[test]
    fn a_wall_ahead_stops_the_drive_and_no_scan_stops_everything() {
        let mut w = Wander::new(WanderConfig::default(), 2).unwrap();
        let open = scan(3.0, 0.0, 0.0, 3.0);
        w.step(0, Some((&open, 0)));
        assert_eq!(w.step(7 * S, Some((&open, 7 * S))).0, 0.15);
        // A wall 0.4 m away, 30 degrees to the right: inside the cone.
        let wall = scan(3.0, -0.5, 0.1, 0.4);
        assert_eq!(w.step(7 * S + S / 50, Some((&wall, 7 * S))).0, 0.0);
        // While it is there, every later spin ends in another spin, never a drive.
        for k in 0..200 {
            let t = 8 * S + k * S / 10;
            assert_eq!(w.step(t, Some((&wall, t))).0, 0.0);
        }
        // A wall 60 degrees off at 0.16 m (0.14 m aside, in the lane): it blocks, though
        // outside the cone; at 0.4 m (0.35 m aside) it does not.
        let beside = scan(3.0, 1.05, 0.02, 0.16);
        assert!(nearest_ahead(&beside, &WanderConfig::default()).0 < 0.09);
        let aside = scan(3.0, 1.05, 0.02, 0.4);
        assert!(nearest_ahead(&aside, &WanderConfig::default()).0 > 2.9);
        // The same wall behind the robot does not matter.
        let behind = scan(3.0, 3.0, 0.1, 0.4);
        assert!(nearest_ahead(&behind, &WanderConfig::default()).0 > 2.9);
        // A scan a second old: stop.
        assert_eq!(w.step(40 * S, Some((&open, 39 * S))), (0.0, 0.0));
        assert_eq!(w.step(40 * S, None), (0.0, 0.0));
    }

    #[test]
    fn blind_beams_do_not_count_as_clearance() {
        let mut w = Wander::new(WanderConfig::default(), 3).unwrap();
        // Every return ahead is a 0 (no echo): nothing to judge by, so it never drives.
        let blind = scan(3.0, 0.0, 1.0, 0.0);
        for k in 0..300 {
            let t = k * S / 10;
            assert_eq!(w.step(t, Some((&blind, t))).0, 0.0);
        }
    }

    #[test]
    fn the_same_seed_wanders_the_same_way() {
        let open = scan(3.0, 0.0, 0.0, 3.0);
        let run = |seed| {
            let mut w = Wander::new(WanderConfig::default(), seed).unwrap();
            (0..400)
                .map(|k| w.step(k * S / 10, Some((&open, k * S / 10))))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}
