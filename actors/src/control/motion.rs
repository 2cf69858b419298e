//! The waypoint motion controller of the seed's section II-F: IDLE, TURN toward the next
//! waypoint, then STRAIGHT with the control law of eqs. 8-12 and a trapezoidal speed ramp.

use super::config::MotionConfig;
use mbot_runtime::geometry::wrap_angle;
use mbot_runtime::msg::MAX_PATH_POSES;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionState {
    Idle,
    Turn,
    Straight,
}

/// Drives through a list of waypoints.
#[derive(Debug, Clone)]
pub struct MotionController {
    cfg: MotionConfig,
    waypoints: [[f64; 2]; MAX_PATH_POSES],
    count: usize,
    next: usize,
    state: MotionState,
    speed_mps: f64,
}

impl MotionController {
    pub fn new(cfg: &MotionConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            waypoints: [[0.0; 2]; MAX_PATH_POSES],
            count: 0,
            next: 0,
            state: MotionState::Idle,
            speed_mps: 0.0,
        }
    }

    pub fn state(&self) -> MotionState {
        self.state
    }

    /// Index of the waypoint being driven to.
    pub fn next_waypoint(&self) -> usize {
        self.next
    }

    /// Replaces the path. Waypoints within the arrival radius of `pose` are skipped.
    pub fn set_path(&mut self, waypoints: &[[f32; 3]], pose: [f64; 3]) {
        self.count = waypoints.len().min(MAX_PATH_POSES);
        for (slot, w) in self.waypoints.iter_mut().zip(waypoints) {
            *slot = [f64::from(w[0]), f64::from(w[1])];
        }
        self.next = 0;
        self.state = MotionState::Turn;
        self.advance_past_reached(pose);
    }

    /// Drops the path: the robot stops where it is and stays until a new path.
    pub fn stop(&mut self) {
        self.count = 0;
        self.next = 0;
        self.state = MotionState::Idle;
        self.speed_mps = 0.0;
    }

    /// Takes the path up again after something else drove the robot (teleoperation): turn
    /// toward the waypoint due from where the robot is now, then ramp up from standing.
    pub fn resume(&mut self, pose: [f64; 3]) {
        self.speed_mps = 0.0;
        if self.state != MotionState::Idle {
            self.state = MotionState::Turn;
            self.advance_past_reached(pose);
        }
    }

    fn reached(&self, pose: [f64; 3], i: usize) -> bool {
        let [x, y] = self.waypoints[i];
        let r = if i + 1 == self.count {
            self.cfg.final_arrive_radius_m
        } else {
            self.cfg.arrive_radius_m
        };
        (pose[0] - x).abs() <= r && (pose[1] - y).abs() <= r
    }

    fn advance_past_reached(&mut self, pose: [f64; 3]) {
        while self.next < self.count && self.reached(pose, self.next) {
            self.next += 1;
        }
        if self.next >= self.count {
            self.state = MotionState::Idle;
        }
    }

    /// The (v, w) command for `pose` after a step of `dt_s`.
    pub fn update(&mut self, pose: [f64; 3], dt_s: f64) -> (f64, f64) {
        if self.state == MotionState::Straight && self.reached(pose, self.next) {
            self.next += 1;
            self.state = MotionState::Turn;
            self.advance_past_reached(pose);
        }
        if self.state == MotionState::Idle {
            self.speed_mps = 0.0;
            return (0.0, 0.0);
        }
        let c = &self.cfg;
        let [tx, ty] = self.waypoints[self.next];
        let (dx, dy) = (tx - pose[0], ty - pose[1]);
        let heading_error = wrap_angle(pose[2] - dy.atan2(dx)); // eq. 8: theta - theta_T
        let w = (-c.k_w * heading_error).clamp(-c.max_turn_radps, c.max_turn_radps); // eq. 12
        if self.state == MotionState::Turn {
            if heading_error.abs() <= c.turn_tolerance_rad {
                self.state = MotionState::Straight;
            } else {
                self.speed_mps = 0.0;
                return (0.0, w);
            }
        }
        let r_sat = dx.hypot(dy).min(c.saturation_distance_m); // eqs. 9-10
                                                               // Eq. 11, with a floor so the last centimetres do not take forever.
        let alignment = heading_error.cos().powi(2);
        let law = r_sat / c.saturation_distance_m * c.max_speed_mps * alignment;
        let target = law.max(c.min_speed_mps * alignment);
        // Trapezoidal ramp up; slowing down follows the distance law at once.
        self.speed_mps = target.min(self.speed_mps + c.max_accel_mps2 * dt_s);
        (self.speed_mps, w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller() -> MotionController {
        MotionController::new(&MotionConfig::default())
    }

    /// Integrates unicycle motion under the controller's commands.
    fn drive(c: &mut MotionController, mut pose: [f64; 3], steps: usize) -> [f64; 3] {
        for _ in 0..steps {
            let (v, w) = c.update(pose, 0.02);
            pose[0] += v * 0.02 * pose[2].cos();
            pose[1] += v * 0.02 * pose[2].sin();
            pose[2] = wrap_angle(pose[2] + w * 0.02);
        }
        pose
    }

    #[test]
    fn a_new_path_starts_by_turning_toward_the_first_waypoint() {
        let mut c = controller();
        assert_eq!(c.update([0.0; 3], 0.02), (0.0, 0.0));
        c.set_path(&[[0.0, 1.0, 0.0]], [0.0; 3]);
        assert_eq!(c.state(), MotionState::Turn);
        let (v, w) = c.update([0.0; 3], 0.02);
        assert_eq!(v, 0.0);
        // Heading error -pi/2: w = k_w * pi/2 = pi, clamped to max_turn (pi/2).
        assert!((w - core::f64::consts::FRAC_PI_2).abs() < 1e-12, "{w}");
    }

    #[test]
    fn the_turn_ends_within_tolerance_and_straight_ramps_up() {
        let mut c = controller();
        c.set_path(&[[1.0, 0.0, 0.0]], [0.0, 0.0, 0.04]);
        let (v1, _) = c.update([0.0, 0.0, 0.04], 0.02);
        assert_eq!(c.state(), MotionState::Straight);
        // Ramp: 0.5 m/s^2 for 20 ms.
        assert!((v1 - 0.01).abs() < 1e-12, "{v1}");
        let (v2, _) = c.update([0.0, 0.0, 0.04], 0.02);
        assert!((v2 - 0.02).abs() < 1e-12);
    }

    #[test]
    fn the_speed_law_saturates_and_shrinks_with_heading_error() {
        let mut c = controller();
        c.set_path(&[[5.0, 0.0, 0.0]], [0.0; 3]);
        let mut v = 0.0;
        for _ in 0..100 {
            v = c.update([0.0, 0.0, 0.0], 0.02).0;
        }
        assert!(
            (v - 0.25).abs() < 1e-12,
            "saturated at v_max beyond 1 m: {v}"
        );
        let (v_off, _) = c.update([0.0, 0.0, 0.03], 0.02);
        assert!((v_off - 0.25 * 0.03f64.cos().powi(2)).abs() < 1e-12);
    }

    #[test]
    fn drives_a_square_and_goes_idle_within_the_arrival_radius() {
        let mut c = controller();
        let square = [
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0],
        ];
        c.set_path(&square, [0.0; 3]);
        let end = drive(&mut c, [0.0; 3], 20_000);
        assert_eq!(c.state(), MotionState::Idle);
        assert!(end[0].abs() <= 0.1 && end[1].abs() <= 0.1, "{end:?}");
    }

    #[test]
    fn a_new_path_replaces_the_old_one() {
        let mut c = controller();
        c.set_path(&[[3.0, 0.0, 0.0], [3.0, 3.0, 0.0]], [0.0; 3]);
        drive(&mut c, [0.0; 3], 50);
        c.set_path(&[[0.0, -1.0, 0.0]], [0.0; 3]);
        assert_eq!(c.next_waypoint(), 0);
        let end = drive(&mut c, [0.0; 3], 10_000);
        assert!(
            (end[1] + 1.0).abs() <= 0.1 && end[0].abs() <= 0.1,
            "{end:?}"
        );
    }

    #[test]
    fn reached_waypoints_are_skipped_and_the_last_one_is_approached_closely() {
        let mut c = controller();
        c.set_path(&[[0.05, 0.0, 0.0], [0.015, 0.0, 0.0]], [0.0; 3]);
        assert_eq!(c.state(), MotionState::Idle);
        // 5 cm short of the goal is close enough for a corner, not for the end of the path.
        c.set_path(&[[0.05, 0.0, 0.0]], [0.0; 3]);
        assert_eq!(c.state(), MotionState::Turn);
        let end = drive(&mut c, [0.0; 3], 2_000);
        assert_eq!(c.state(), MotionState::Idle);
        assert!((end[0] - 0.05).abs() <= 0.02, "{end:?}");
    }

    #[test]
    fn a_stop_drops_the_path_and_a_resume_turns_back_toward_it() {
        let mut c = controller();
        c.set_path(&[[2.0, 0.0, 0.0]], [0.0; 3]);
        drive(&mut c, [0.0; 3], 100);
        assert_eq!(c.state(), MotionState::Straight);
        c.stop();
        assert_eq!(c.state(), MotionState::Idle);
        assert_eq!(c.update([0.5, 0.0, 0.0], 0.02), (0.0, 0.0));
        // Resuming with no path stays idle.
        c.resume([0.5, 0.0, 0.0]);
        assert_eq!(c.state(), MotionState::Idle);

        // Teleoperation left the robot facing away: it turns first, standing, then goes on.
        c.set_path(&[[2.0, 0.0, 0.0]], [0.0; 3]);
        drive(&mut c, [0.0; 3], 100);
        c.resume([0.5, 0.5, core::f64::consts::FRAC_PI_2]);
        assert_eq!(c.state(), MotionState::Turn);
        let (v, w) = c.update([0.5, 0.5, core::f64::consts::FRAC_PI_2], 0.02);
        assert_eq!(v, 0.0);
        assert!(w < 0.0, "turns right, toward the waypoint: {w}");
        let end = drive(&mut c, [0.5, 0.5, core::f64::consts::FRAC_PI_2], 5_000);
        assert_eq!(c.state(), MotionState::Idle);
        assert!(
            (end[0] - 2.0).abs() <= 0.02 && end[1].abs() <= 0.02,
            "{end:?}"
        );
    }

    #[test]
    fn the_speed_never_drops_below_the_approach_floor() {
        let mut c = controller();
        c.set_path(&[[0.05, 0.0, 0.0]], [0.0; 3]);
        let mut v = 0.0;
        for _ in 0..20 {
            v = c.update([0.0; 3], 0.02).0;
        }
        // The distance law alone would give 0.05 * 0.25 = 0.0125 m/s.
        assert!((v - 0.03).abs() < 1e-12, "{v}");
    }
}
