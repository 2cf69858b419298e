//! A path follower that carries speed through corners, after Nav2's Regulated Pure Pursuit
//! (Macenski et al., 2023): it steers on the arc through a carrot a lookahead ahead on the
//! path, the lookahead growing with speed; the speed is cut where the arc is tight, where the
//! path runs close to obstacles, and before the end of the path, so that the robot stops on
//! its goal; accelerations are bounded; it turns on the spot only when the path lies far off
//! its heading, and at the end to the goal's heading when the path carries one.
//!
//! The seed's TURN/STRAIGHT machine ([`super::motion::MotionController`]) turns on the spot
//! at every corner and saturates its speed a metre before each waypoint: on a maze's 0.5 m
//! segments it never reaches cruising speed.
//!
//! Everything is preallocated: `update` runs in the 50 Hz chain.

use super::config::{FollowerConfig, MotionConfig};
use mbot_runtime::geometry::{project_to_segment, shortest_arc};
use mbot_runtime::msg::MAX_PATH_POSES;

/// Points of a path: where the robot stood when it came, then its waypoints.
const MAX_POINTS: usize = MAX_PATH_POSES + 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FollowState {
    Idle,
    /// Turning on the spot toward the path (it lies far off the robot's heading).
    Align,
    /// Pure pursuit along the path.
    Track,
    /// At the end, turning on the spot to the goal's heading.
    FinalHeading,
}

/// Follows a path of waypoints with (v, w) commands.
#[derive(Debug, Clone)]
pub struct PathFollower {
    m: MotionConfig,
    f: FollowerConfig,
    points: [[f64; 2]; MAX_POINTS],
    /// Arc length from the first point to each point.
    s_m: [f64; MAX_POINTS],
    /// How close the segment ending at each point comes to an obstacle (the first: none).
    clear_m: [f64; MAX_POINTS],
    count: usize,
    /// The segment the robot was last nearest and the arc length there (they only move
    /// forward).
    segment: usize,
    progress_m: f64,
    final_heading_rad: Option<f64>,
    state: FollowState,
    v_mps: f64,
    w_radps: f64,
}

impl PathFollower {
    pub fn new(m: &MotionConfig) -> Self {
        Self {
            m: m.clone(),
            f: m.follower.clone(),
            points: [[0.0; 2]; MAX_POINTS],
            s_m: [0.0; MAX_POINTS],
            clear_m: [f64::INFINITY; MAX_POINTS],
            count: 0,
            segment: 0,
            progress_m: 0.0,
            final_heading_rad: None,
            state: FollowState::Idle,
            v_mps: 0.0,
            w_radps: 0.0,
        }
    }

    pub fn state(&self) -> FollowState {
        self.state
    }

    /// Replaces the path with one from where the robot is through `waypoints`, the way to
    /// each coming within `clearance_m` of an obstacle (missing values: none known), ending
    /// at `final_heading_rad` if given. The robot's motion carries on: a replan of the way
    /// it is going does not stop it.
    pub fn set_path(
        &mut self,
        waypoints: &[[f32; 3]],
        clearance_m: &[f32],
        pose: [f64; 3],
        final_heading_rad: Option<f64>,
    ) {
        self.points[0] = [pose[0], pose[1]];
        self.s_m[0] = 0.0;
        self.clear_m[0] = f64::INFINITY;
        let mut n = 1;
        let mut pending = f64::INFINITY;
        for (k, w) in waypoints.iter().take(MAX_PATH_POSES).enumerate() {
            let p = [f64::from(w[0]), f64::from(w[1])];
            let clear = clearance_m.get(k).map_or(f64::INFINITY, |&c| f64::from(c));
            // NaN says nothing: as if none were known.
            pending = pending.min(if clear.is_nan() { f64::INFINITY } else { clear });
            let step = (p[0] - self.points[n - 1][0]).hypot(p[1] - self.points[n - 1][1]);
            // A repeated point makes a segment of no direction (its clearance goes on to
            // the next).
            if step > 1e-6 {
                self.points[n] = p;
                self.s_m[n] = self.s_m[n - 1] + step;
                self.clear_m[n] = pending;
                pending = f64::INFINITY;
                n += 1;
            }
        }
        self.count = n;
        self.segment = 0;
        self.progress_m = 0.0;
        self.final_heading_rad = final_heading_rad.filter(|h| h.is_finite());
        self.state = if n >= 2 {
            if self.state == FollowState::Idle {
                FollowState::Align
            } else {
                FollowState::Track
            }
        } else if self.final_heading_rad.is_some() {
            FollowState::FinalHeading
        } else {
            FollowState::Idle
        };
        if n >= 2 && self.state == FollowState::Track {
            // Already moving: keep going unless the new path turns far off the heading.
            let carrot = self.carrot(pose);
            if self.bearing(pose, carrot).abs() > self.f.rotate_to_path_rad {
                self.state = FollowState::Align;
            }
        }
        if self.state != FollowState::Idle && n >= 2 && self.at_goal(pose) {
            self.finish();
        }
    }

    /// Drops the path: the robot stops where it is.
    pub fn stop(&mut self) {
        self.count = 0;
        self.state = FollowState::Idle;
        self.v_mps = 0.0;
        self.w_radps = 0.0;
    }

    /// Takes the path up again from standing after something else drove the robot.
    pub fn resume(&mut self, pose: [f64; 3]) {
        self.v_mps = 0.0;
        self.w_radps = 0.0;
        if self.state == FollowState::Track {
            self.advance(pose);
            self.state = FollowState::Align;
        }
    }

    fn length_m(&self) -> f64 {
        self.s_m[self.count - 1]
    }

    fn end(&self) -> [f64; 2] {
        self.points[self.count - 1]
    }

    /// The segment nearest `pose` from the current one on, within a window of arc length
    /// ahead of the progress so far (a path that comes back on itself is not cut short),
    /// and the arc length there.
    fn nearest(&self, pose: [f64; 3]) -> (usize, f64) {
        let mut best = (self.segment, self.progress_m, f64::INFINITY);
        for i in self.segment..self.count - 1 {
            if self.s_m[i] > self.progress_m + self.f.search_window_m {
                break;
            }
            let (t, d) = project_to_segment([pose[0], pose[1]], self.points[i], self.points[i + 1]);
            let len = self.s_m[i + 1] - self.s_m[i];
            if d < best.2 {
                best = (i, self.s_m[i] + t * len, d);
            }
        }
        (best.0, best.1)
    }

    /// The point at arc length `s_m`; beyond the end, on along the last segment, so that the
    /// robot closing on the goal keeps aiming along the path.
    fn point_at(&self, s_m: f64) -> [f64; 2] {
        let last = self.count - 1;
        let mut i = self.segment.min(last - 1);
        while i + 1 < last && self.s_m[i + 1] < s_m {
            i += 1;
        }
        let (a, b) = (self.points[i], self.points[i + 1]);
        let len = self.s_m[i + 1] - self.s_m[i];
        let t = (s_m - self.s_m[i]) / len;
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// Moves the progress on to the robot's nearest point; returns its arc length.
    fn advance(&mut self, pose: [f64; 3]) -> f64 {
        let (segment, s) = self.nearest(pose);
        self.segment = segment;
        self.progress_m = self.progress_m.max(s);
        s
    }

    fn lookahead_m(&self) -> f64 {
        (self.v_mps.abs() * self.f.lookahead_time_s)
            .clamp(self.f.min_lookahead_m, self.f.max_lookahead_m)
    }

    /// The carrot for the robot at `pose`: the lookahead on from its nearest point.
    fn carrot(&self, pose: [f64; 3]) -> [f64; 2] {
        let (_, s) = self.nearest(pose);
        self.point_at(s + self.lookahead_m())
    }

    /// Angle from the robot's heading to `p`.
    fn bearing(&self, pose: [f64; 3], p: [f64; 2]) -> f64 {
        shortest_arc(pose[2], (p[1] - pose[1]).atan2(p[0] - pose[0]))
    }

    /// On the last segment, and within the arrival radius of the end or past it (a path
    /// that ends where it began is not over at its start).
    fn at_goal(&self, pose: [f64; 3]) -> bool {
        let (i, s) = self.nearest(pose);
        if i + 2 != self.count {
            return false;
        }
        let end = self.end();
        (pose[0] - end[0]).hypot(pose[1] - end[1]) <= self.m.final_arrive_radius_m
            || s >= self.length_m() - 1e-9
    }

    fn finish(&mut self) {
        self.state = if self.final_heading_rad.is_some() {
            FollowState::FinalHeading
        } else {
            FollowState::Idle
        };
        if self.state == FollowState::Idle {
            self.v_mps = 0.0;
            self.w_radps = 0.0;
        }
    }

    /// The (v, w) command for `pose` after a step of `dt_s`, with `clearance_m` the distance
    /// from the robot to the nearest obstacle the map knows (infinite when none is known).
    pub fn update(&mut self, pose: [f64; 3], clearance_m: f64, dt_s: f64) -> (f64, f64) {
        if matches!(self.state, FollowState::Align | FollowState::Track) && self.at_goal(pose) {
            self.finish();
        }
        match self.state {
            FollowState::Idle => {
                self.v_mps = 0.0;
                self.w_radps = 0.0;
                (0.0, 0.0)
            }
            FollowState::FinalHeading => {
                let target = self.final_heading_rad.unwrap_or(pose[2]);
                let error = shortest_arc(pose[2], target);
                if error.abs() <= self.m.turn_tolerance_rad {
                    self.state = FollowState::Idle;
                    return self.update(pose, clearance_m, dt_s);
                }
                self.turn_on_the_spot(error, dt_s)
            }
            FollowState::Align => {
                self.advance(pose);
                let bearing = self.bearing(pose, self.carrot(pose));
                if bearing.abs() <= self.f.aligned_rad {
                    self.state = FollowState::Track;
                    return self.update(pose, clearance_m, dt_s);
                }
                self.turn_on_the_spot(bearing, dt_s)
            }
            FollowState::Track => self.track(pose, clearance_m, dt_s),
        }
    }

    /// Slows to a stop, then turns toward `error_rad`.
    fn turn_on_the_spot(&mut self, error_rad: f64, dt_s: f64) -> (f64, f64) {
        let dv = self.m.max_accel_mps2 * dt_s;
        self.v_mps = (self.v_mps - dv).max(0.0);
        let floor = self.f.min_turn_radps.min(self.m.max_turn_radps);
        let w = (self.m.k_w * error_rad)
            .clamp(-self.m.max_turn_radps, self.m.max_turn_radps)
            .abs()
            .max(floor)
            .copysign(error_rad);
        self.w_radps = self.limit_w(w, dt_s);
        (self.v_mps, self.w_radps)
    }

    fn limit_w(&self, w: f64, dt_s: f64) -> f64 {
        let dw = self.f.max_angular_accel_radps2 * dt_s;
        w.clamp(self.w_radps - dw, self.w_radps + dw)
    }

    fn track(&mut self, pose: [f64; 3], clearance_m: f64, dt_s: f64) -> (f64, f64) {
        let s = self.advance(pose);
        let lookahead = self.lookahead_m();
        let carrot = self.point_at(s + lookahead);
        let bearing = self.bearing(pose, carrot);
        // The narrowest of the way from here to the carrot.
        let mut clearance_m = clearance_m;
        let mut i = self.segment;
        while i + 1 < self.count && self.s_m[i] <= s + lookahead {
            clearance_m = clearance_m.min(self.clear_m[i + 1]);
            i += 1;
        }
        if bearing.abs() > self.f.rotate_to_path_rad {
            self.state = FollowState::Align;
            return self.turn_on_the_spot(bearing, dt_s);
        }
        let (dx, dy) = (carrot[0] - pose[0], carrot[1] - pose[1]);
        let (c, sn) = (pose[2].cos(), pose[2].sin());
        let lateral = -sn * dx + c * dy;
        let curvature = 2.0 * lateral / (dx * dx + dy * dy).max(1e-9);

        let mut v = self.m.max_speed_mps;
        // Regulated by the arc: slower where it is tight.
        let radius = 1.0 / curvature.abs().max(1e-9);
        if radius < self.f.regulated_min_radius_m {
            v *= radius / self.f.regulated_min_radius_m;
        }
        // Regulated by obstacles: slower where the way is narrow.
        if clearance_m < self.f.slow_within_m {
            v *= (clearance_m / self.f.slow_within_m).max(0.0);
        }
        v = v.max(self.f.min_regulated_speed_mps);
        // Before the end: no faster than stops at the arrival radius at the deceleration
        // limit (and then no slower than the approach floor).
        let remaining = (self.length_m() - s - self.m.final_arrive_radius_m).max(0.0);
        let stopping = (2.0 * self.m.max_accel_mps2 * remaining).sqrt();
        v = v.min(stopping.max(self.m.min_speed_mps));
        // The turn rate bounds the speed on a tight arc.
        if (v * curvature).abs() > self.m.max_turn_radps {
            v = self.m.max_turn_radps / curvature.abs();
        }
        let dv = self.m.max_accel_mps2 * dt_s;
        self.v_mps = v.clamp(self.v_mps - dv, self.v_mps + dv).max(0.0);
        self.w_radps = self.limit_w(self.v_mps * curvature, dt_s);
        (self.v_mps, self.w_radps)
    }
}
