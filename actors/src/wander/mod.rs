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

pub use actor::build;

use crate::localization::Rng;
use mbot_runtime::msg::LidarScan;
use serde::Deserialize;

/// `[params.wander]`. Every field has a default.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WanderConfig {
    /// Drive only while every return within the cone is farther than this. Default 0.25 m:
    /// a 0.5 m corridor's walls are 0.35 m away at 45 degrees from its axis.
    pub clearance_m: f64,
    /// Half-angle of the cone ahead that must be clear. Default 45 degrees.
    pub cone_half_angle_rad: f64,
    /// Returns shorter than this are not measurements (the LIDAR is blind nearer). 0.15 m.
    pub min_range_m: f64,
    /// The lane the robot's disc sweeps when driving straight must be clear for
    /// `lane_ahead_m` (default 0.5 m); its half-width is the robot's radius plus a margin
    /// (0.1 m + 0.05 m). The cone alone would let a wall just outside it graze the robot's
    /// side.
    pub lane_ahead_m: f64,
    /// A drive starts only where the lane is free this far (m; default 0.4): a drive that
    /// would stop a few centimetres on shows nothing new.
    pub start_lane_ahead_m: f64,
    pub robot_radius_m: f64,
    pub side_margin_m: f64,
    /// Fewer returns than this in the cone: cannot judge, do not drive. Default 5.
    pub min_returns: usize,
    pub speed_mps: f64,
    pub turn_radps: f64,
    /// Highest turn rate while turning toward a clear heading after a spin (rad/s).
    /// Default 0.5.
    pub search_turn_radps: f64,
    /// Turn rate per radian still to go toward that heading (1/s). Default 2.
    pub search_gain_per_s: f64,
    /// While driving, it turns toward the heading within this of straight ahead along
    /// which the lane is free the farthest (rad; default 0.35, 0 drives dead straight), at
    /// `search_gain_per_s` per radian, at most `steer_radps` (default 0.3): down a corridor
    /// it lines up with the walls instead of drifting into one and stopping.
    pub steer_window_rad: f64,
    pub steer_radps: f64,
    /// Lanes free beyond this count as free this far when steering (m; default 3).
    pub steer_far_m: f64,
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
            clearance_m: 0.2,
            cone_half_angle_rad: std::f64::consts::FRAC_PI_4,
            min_range_m: 0.15,
            lane_ahead_m: 0.2,
            start_lane_ahead_m: 0.4,
            robot_radius_m: 0.1,
            side_margin_m: 0.05,
            min_returns: 5,
            speed_mps: 0.15,
            turn_radps: 1.0,
            search_turn_radps: 0.5,
            search_gain_per_s: 2.0,
            steer_window_rad: 0.35,
            steer_radps: 0.3,
            steer_far_m: 3.0,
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
            self.lane_ahead_m,
            self.turn_radps,
            self.search_turn_radps,
            self.search_gain_per_s,
            self.steer_far_m,
            self.scan_timeout_s,
        ];
        let ok = positive.iter().all(|&v| v > 0.0)
            && self.speed_mps >= 0.0
            && self.start_lane_ahead_m >= self.lane_ahead_m
            && self.steer_window_rad >= 0.0
            && self.steer_radps >= 0.0
            && range_ok(self.spin_s)
            && range_ok(self.drive_s);
        if !ok {
            return Err("wander: clearance_m, cone_half_angle_rad, lane_ahead_m, turn_radps, search_turn_radps, search_gain_per_s, steer_far_m and scan_timeout_s must be > 0, start_lane_ahead_m >= lane_ahead_m, speed_mps, steer_window_rad and steer_radps >= 0, spin_s and drive_s [min, max] with 0 <= min <= max".into());
        }
        Ok(())
    }
}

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
            let a = crate::odometry::wrap(f64::from(angle) - heading_rad);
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

impl Wander {
    pub fn new(config: WanderConfig, seed: u64) -> Result<Self, String> {
        config.check()?;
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
        (s * 1e9) as u64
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
        // A wall 0.2 m away, 30 degrees to the right: inside the cone.
        let wall = scan(3.0, -0.5, 0.1, 0.2);
        assert_eq!(w.step(7 * S + S / 50, Some((&wall, 7 * S))).0, 0.0);
        // While it is there (the scan does not turn with the robot here), it only turns.
        for k in 0..200 {
            let t = 8 * S + k * S / 10;
            assert_eq!(w.step(t, Some((&wall, t))).0, 0.0);
        }
        let c = WanderConfig::default();
        // A wall 60 degrees off at 0.16 m (0.14 m aside, in the lane): it blocks, though
        // outside the cone; at 0.4 m (0.35 m aside) it does not.
        let beside = Ahead::of(&scan(3.0, 1.05, 0.02, 0.16), &c);
        assert!(beside.lane_m < 0.09 && beside.cone_m > 2.9 && !beside.is_clear(&c));
        assert!(Ahead::of(&scan(3.0, 1.05, 0.02, 0.4), &c).is_clear(&c));
        // With a wider clearance, a wall in the cone nearer than it blocks though it is off
        // the lane (with the defaults the lane is the stricter test near the robot).
        let wide = WanderConfig {
            clearance_m: 0.5,
            ..WanderConfig::default()
        };
        let cone = Ahead::of(&scan(3.0, 0.7, 0.02, 0.4), &wide);
        assert!(cone.lane_m > 2.9 && cone.cone_m < 0.5 && !cone.is_clear(&wide));
        assert!(cone.is_clear(&c));
        // The same wall behind the robot does not matter.
        assert!(Ahead::of(&scan(3.0, 3.0, 0.1, 0.16), &c).is_clear(&c));
        // A scan a second old: stop.
        assert_eq!(w.step(40 * S, Some((&open, 39 * S))), (0.0, 0.0));
        assert_eq!(w.step(40 * S, None), (0.0, 0.0));
    }

    /// A scan in a corridor `width_m` wide along x, from its centre line, the robot turned
    /// `heading_rad` from the corridor's axis; beams reach at most 5 m.
    fn corridor(width_m: f32, heading_rad: f32) -> Box<LidarScan> {
        let mut s = LidarScan::boxed_empty();
        s.beam_count = 360;
        for i in 0..360 {
            let a = (i as f32).to_radians() - std::f32::consts::PI;
            let lateral = (a + heading_rad).sin().abs();
            s.angle_rad[i] = a;
            s.range_m[i] = (0.5 * width_m / lateral.max(1e-6)).min(5.0);
        }
        s
    }

    #[test]
    fn a_half_metre_corridor_has_room_along_its_axis_and_none_across_it() {
        let c = WanderConfig::default();
        for heading in [0.0, 0.1, -0.1, std::f32::consts::PI] {
            assert!(
                Ahead::of(&corridor(0.5, heading), &c).has_room(&c),
                "{heading}"
            );
        }
        for heading in [0.8, -0.8, 1.2, std::f32::consts::FRAC_PI_2] {
            assert!(
                !Ahead::of(&corridor(0.5, heading), &c).has_room(&c),
                "{heading}"
            );
        }
        // Across it, the far wall 0.25 m ahead: a drive under way may creep on, none starts.
        let across = Ahead::of(&corridor(0.5, std::f32::consts::FRAC_PI_2), &c);
        assert!(across.is_clear(&c) && !across.has_room(&c));
    }

    #[test]
    fn after_its_spin_it_turns_on_slowly_until_it_faces_the_corridor_then_drives() {
        let mut w = Wander::new(WanderConfig::default(), 4).unwrap();
        let (_, first) = w.step(0, Some((&corridor(0.5, 1.2), 0)));
        // Long after any spin's time, facing a wall: turning the same way, at most 0.5 rad/s,
        // slower as the corridor's axis comes round.
        let t = 7 * S;
        let (v, omega) = w.step(t, Some((&corridor(0.5, 1.2), t)));
        assert_eq!(v, 0.0);
        assert_eq!(omega.signum(), first.signum());
        assert!(omega.abs() <= 0.5 && omega.abs() >= 0.1, "{omega}");
        // The corridor comes into view, 3 degrees to the right: it drives at once, turning
        // right to line up with it.
        let t = t + S / 5;
        let (v, omega) = w.step(t, Some((&corridor(0.5, 0.05), t)));
        assert_eq!(v, 0.15);
        assert!((-0.3..0.0).contains(&omega), "{omega}");
        // Lined up, it drives straight.
        let t = t + S / 5;
        assert_eq!(w.step(t, Some((&corridor(0.5, 0.0), t))), (0.15, 0.0));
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
