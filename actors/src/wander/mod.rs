//! Safe wandering for a robot that does not know where it is: spin, then drive straight
//! only while the LIDAR shows clearance ahead, then spin again, for random durations so the
//! robot does not retrace a cycle. It needs no pose and no map, so it cannot be misled by a
//! wrong pose estimate: every command is checked against the latest scan alone.
//!
//! It drives only forward, and only while two things hold in the latest scan: every return
//! within the cone ahead is farther than `clearance_m`, and the lane the robot's disc sweeps
//! is free for `lane_ahead_m`. A scan that is too old, or too few returns in the cone to
//! judge, stops it. When a spin's time is up and the way ahead is not clear, it keeps turning
//! the same way until it is (the seed team's "continue spinning until it is safe"), aiming
//! at the first clear heading the latest scan shows in that direction and slowing as it
//! comes round: in a corridor the clear headings are a window of a few degrees that a blind
//! spin, checked only at its end or five times a second, would turn straight past.
mod actor;
#[cfg(test)]
mod actor_tests;

pub use actor::build_wander;

use crate::localization::Rng;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::duration::saturating_ns_from_s;
use mbot_runtime::msg::LidarScan;

mod ahead;
mod config;

pub use ahead::Ahead;
pub use config::WanderConfig;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Spin {
        until_ns: u64,
        left: bool,
    },
    /// The spin's time is up but the way is not clear: turning on until it is.
    Search {
        left: bool,
    },
    Drive {
        until_ns: u64,
    },
}

/// Headings tried, per full turn, when looking for a clear one (5 degrees apart).
const HEADING_CANDIDATES: usize = 72;
/// The slowest turn toward a clear heading (rad/s), so it never stalls short of it.
const MIN_SEARCH_TURN_RADPS: f64 = 0.1;

/// The wanderer.
pub struct Wander {
    config: WanderConfig,
    rng: Rng,
    phase: Option<Phase>,
    /// When the last command was given, and its turn rate: what the robot has turned since
    /// the latest scan is estimated from the commands.
    last_command: Option<(u64, f64)>,
    /// The scan (by arrival time) the search aimed from, the clear heading it showed
    /// relative to the robot then, and the turn commanded since.
    aim: Option<(u64, Option<f64>)>,
    turned_since_aim_rad: f64,
    /// The steering a drive takes from a scan (by arrival time): computed once per scan,
    /// not on every tick of the control loop.
    steering: Option<(u64, f64)>,
}
impl Wander {
    pub fn new(config: WanderConfig, seed: u64) -> Result<Self, Invalid> {
        config.validate()?;
        Ok(Self {
            config,
            rng: Rng::new(seed),
            phase: None,
            last_command: None,
            aim: None,
            turned_since_aim_rad: 0.0,
            steering: None,
        })
    }

    /// The middle of the first window of headings with room, turning `left` (or right)
    /// from the robot's, as a turn still to make (rad, signed), if the scan shows any. The
    /// middle, not the edge: a drive started at a window's edge runs at an angle to the
    /// corridor and stops at its wall.
    fn clear_heading(&self, scan: &LidarScan, left: bool) -> Option<f64> {
        let step = std::f64::consts::TAU / HEADING_CANDIDATES as f64;
        let sign = if left { 1.0 } else { -1.0 };
        let room = |k: usize| {
            Ahead::toward(scan, &self.config, sign * step * k as f64).has_room(&self.config)
        };
        let first = (1..HEADING_CANDIDATES).find(|&k| room(k))?;
        let last = (first..HEADING_CANDIDATES)
            .take_while(|&k| room(k))
            .last()
            .unwrap_or(first);
        Some(sign * step * 0.5 * (first + last) as f64)
    }

    /// The turn rate that lines a drive up with the free space ahead.
    fn steer(&self, scan: &LidarScan) -> f64 {
        let c = &self.config;
        if c.steer_window_rad == 0.0 || c.steer_radps == 0.0 {
            return 0.0;
        }
        let step = std::f64::consts::TAU / HEADING_CANDIDATES as f64;
        let reach = (c.steer_window_rad / step).floor() as i64;
        // The heading nearest straight ahead among those whose lane is free within 10 %
        // of the farthest: in the open every lane is long, and it drives straight.
        let lane = |k: i64| {
            Ahead::toward(scan, c, step * k as f64)
                .lane_m
                .min(c.steer_far_m)
        };
        let farthest = (-reach..=reach).map(lane).fold(0.0, f64::max);
        let best = (0..=reach)
            .flat_map(|k| [k, -k])
            .find(|&k| lane(k) >= 0.9 * farthest)
            .map_or(0.0, |k| step * k as f64);
        (c.search_gain_per_s * best).clamp(-c.steer_radps, c.steer_radps)
    }

    /// The turn rate toward the clear heading, re-aimed at each new scan.
    fn search_turn(&mut self, scan: &LidarScan, at_ns: u64, left: bool) -> f64 {
        if self.aim.is_none_or(|(aimed_at, _)| aimed_at != at_ns) {
            self.aim = Some((at_ns, self.clear_heading(scan, left)));
            self.turned_since_aim_rad = 0.0;
        }
        let sign = if left { 1.0 } else { -1.0 };
        let max = self.config.search_turn_radps;
        let Some((_, Some(target))) = self.aim else {
            // No clear heading anywhere: turning in place is safe, and shows more.
            return sign * max;
        };
        // Still to go in the turning direction; past it (the scan is late), creep on.
        let to_go = (target - self.turned_since_aim_rad) * sign;
        let rate = (self.config.search_gain_per_s * to_go).clamp(MIN_SEARCH_TURN_RADPS, max);
        sign * rate
    }

    fn draw_ns(&mut self, range: [f64; 2]) -> u64 {
        let s = range[0] + (range[1] - range[0]) * self.rng.uniform();
        saturating_ns_from_s(s)
    }

    fn spin(&mut self, now_ns: u64) -> Phase {
        let left = self.rng.uniform() < 0.5;
        Phase::Spin {
            until_ns: now_ns + self.draw_ns(self.config.spin_s),
            left,
        }
    }

    fn drive(&mut self, now_ns: u64) -> Phase {
        Phase::Drive {
            until_ns: now_ns + self.draw_ns(self.config.drive_s),
        }
    }

    /// The command (v m/s, w rad/s) at `now_ns` given the latest scan (with its arrival
    /// time), if any.
    pub fn step(&mut self, now_ns: u64, scan: Option<(&LidarScan, u64)>) -> (f64, f64) {
        if let Some((then_ns, w)) = self.last_command {
            self.turned_since_aim_rad += w * now_ns.saturating_sub(then_ns) as f64 * 1e-9;
        }
        let command = self.command(now_ns, scan);
        self.last_command = Some((now_ns, command.1));
        command
    }

    fn command(&mut self, now_ns: u64, scan: Option<(&LidarScan, u64)>) -> (f64, f64) {
        let fresh = scan.filter(|&(_, at)| {
            now_ns.saturating_sub(at) as f64 * 1e-9 <= self.config.scan_timeout_s
        });
        let Some((scan, scan_at_ns)) = fresh else {
            return (0.0, 0.0);
        };
        let ahead = Ahead::of(scan, &self.config);
        let (clear, room) = (ahead.is_clear(&self.config), ahead.has_room(&self.config));
        let phase = match self.phase {
            None => self.spin(now_ns),
            Some(Phase::Spin { until_ns, left }) if now_ns >= until_ns => {
                if room {
                    self.drive(now_ns)
                } else {
                    Phase::Search { left }
                }
            }
            Some(Phase::Search { .. }) if room => self.drive(now_ns),
            Some(Phase::Drive { until_ns }) if now_ns >= until_ns || !clear => self.spin(now_ns),
            Some(p) => p,
        };
        self.phase = Some(phase);
        match phase {
            Phase::Spin { left, .. } => {
                let w = self.config.turn_radps;
                (0.0, if left { w } else { -w })
            }
            Phase::Search { left } => (0.0, self.search_turn(scan, scan_at_ns, left)),
            Phase::Drive { .. } => {
                let w = match self.steering {
                    Some((at, w)) if at == scan_at_ns => w,
                    _ => {
                        let w = self.steer(scan);
                        self.steering = Some((scan_at_ns, w));
                        w
                    }
                };
                (self.config.speed_mps, w)
            }
        }
    }
}
#[cfg(test)]
mod tests;
