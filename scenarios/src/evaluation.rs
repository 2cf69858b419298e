//! Comparing estimated trajectories with ground truth: time alignment between clocks, frame
//! alignment at the start, and error statistics at matching times.
//!
//! Ground truth (motion capture) is stamped by another clock than the robot's messages, so the
//! offset between the two is estimated rather than assumed: the yaw rate is the same in every
//! planar frame, so the offset that best matches the estimate's yaw rate to the truth's is the
//! clock offset, whatever the frames' relative pose.

use mbot_runtime::geometry::wrap_angle;

/// Timed poses, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    pub t_s: Vec<f64>,
    pub poses: Vec<[f64; 3]>,
}

impl Trajectory {
    pub fn push(&mut self, t_s: f64, pose: [f64; 3]) {
        self.t_s.push(t_s);
        self.poses.push(pose);
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    pub fn span_s(&self) -> Option<(f64, f64)> {
        Some((*self.t_s.first()?, *self.t_s.last()?))
    }

    /// The positions, for drawing.
    pub fn xy(&self) -> Vec<[f64; 2]> {
        self.poses.iter().map(|p| [p[0], p[1]]).collect()
    }

    /// The pose at `t_s`, linearly interpolated (heading along the shorter arc); None outside
    /// the trajectory's span.
    pub fn at(&self, t_s: f64) -> Option<[f64; 3]> {
        let (first, last) = self.span_s()?;
        if t_s < first || t_s > last {
            return None;
        }
        let i = self
            .t_s
            .partition_point(|&t| t <= t_s)
            .clamp(1, self.len().max(2) - 1);
        if self.len() == 1 {
            return Some(self.poses[0]);
        }
        let (t0, t1) = (self.t_s[i - 1], self.t_s[i]);
        let f = if t1 > t0 { (t_s - t0) / (t1 - t0) } else { 0.0 };
        let (a, b) = (self.poses[i - 1], self.poses[i]);
        Some([
            a[0] + f * (b[0] - a[0]),
            a[1] + f * (b[1] - a[1]),
            wrap_angle(a[2] + f * wrap_angle(b[2] - a[2])),
        ])
    }

    /// The time between the samples either side of `t_s` (0 on a sample); None outside the
    /// span.
    pub fn gap_around(&self, t_s: f64) -> Option<f64> {
        let (first, last) = self.span_s()?;
        if t_s < first || t_s > last {
            return None;
        }
        let i = self.t_s.partition_point(|&t| t < t_s);
        if self.t_s[i] == t_s {
            return Some(0.0);
        }
        Some(self.t_s[i] - self.t_s[i - 1])
    }

    /// Yaw rate sampled every `step_s` over [from, to], by central differences.
    pub(crate) fn yaw_rates(&self, from: f64, to: f64, step_s: f64) -> Vec<Option<f64>> {
        let n = ((to - from) / step_s).floor().max(0.0) as usize;
        (0..n)
            .map(|i| {
                let t = from + i as f64 * step_s;
                let (a, b) = (self.at(t - step_s)?, self.at(t + step_s)?);
                Some(wrap_angle(b[2] - a[2]) / (2.0 * step_s))
            })
            .collect()
    }

    /// This trajectory with every time shifted by `offset_s`.
    pub fn shifted(&self, offset_s: f64) -> Trajectory {
        Trajectory {
            t_s: self.t_s.iter().map(|t| t + offset_s).collect(),
            poses: self.poses.clone(),
        }
    }

    /// This trajectory moved rigidly so its pose at `t_s` becomes `target`.
    pub fn aligned_to(&self, t_s: f64, target: [f64; 3]) -> Option<Trajectory> {
        let at = self.at(t_s)?;
        let dtheta = wrap_angle(target[2] - at[2]);
        let (c, s) = (dtheta.cos(), dtheta.sin());
        let poses = self
            .poses
            .iter()
            .map(|p| {
                let (dx, dy) = (p[0] - at[0], p[1] - at[1]);
                [
                    target[0] + c * dx - s * dy,
                    target[1] + s * dx + c * dy,
                    wrap_angle(p[2] + dtheta),
                ]
            })
            .collect();
        Some(Trajectory {
            t_s: self.t_s.clone(),
            poses,
        })
    }
}

/// Errors of an estimate against the truth at the estimate's times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    pub samples: usize,
    pub rmse_x_m: f64,
    pub rmse_y_m: f64,
    pub rmse_xy_m: f64,
    pub rmse_theta_rad: f64,
    pub max_xy_m: f64,
    /// Largest error on each axis: x m, y m, theta rad.
    pub max_axis: [f64; 3],
    pub final_xy_m: f64,
    pub final_theta_rad: f64,
}

/// A pose estimate's errors per axis, as the SLAM reports print them (m, m, rad).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AxisErrors {
    pub max_err_theta: f64,
    pub max_err_x: f64,
    pub max_err_y: f64,
    pub rmse_theta: f64,
    pub rmse_x: f64,
    pub rmse_y: f64,
}

impl From<&ErrorStats> for AxisErrors {
    fn from(s: &ErrorStats) -> Self {
        Self {
            max_err_theta: s.max_axis[2],
            max_err_x: s.max_axis[0],
            max_err_y: s.max_axis[1],
            rmse_theta: s.rmse_theta_rad,
            rmse_x: s.rmse_x_m,
            rmse_y: s.rmse_y_m,
        }
    }
}

/// Compares `estimate` with `truth` (already on the same clock and frame) at each of the
/// estimate's times that the truth covers.
pub fn compare(estimate: &Trajectory, truth: &Trajectory) -> Option<ErrorStats> {
    compare_within(estimate, truth, f64::INFINITY)
}

/// [`compare`], skipping the estimate's times that fall in a gap of the truth longer than
/// `max_gap_s`: motion capture that lost the robot for a while says nothing about where it
/// was, and a line drawn across the gap is not ground truth.
pub fn compare_within(
    estimate: &Trajectory,
    truth: &Trajectory,
    max_gap_s: f64,
) -> Option<ErrorStats> {
    let (mut sx, mut sy, mut st, mut max, mut n) = (0.0, 0.0, 0.0, 0.0f64, 0usize);
    let mut max_axis = [0.0f64; 3];
    let mut last = None;
    for (_, [ex, ey, et]) in matched_errors(estimate, truth, max_gap_s) {
        sx += ex * ex;
        sy += ey * ey;
        st += et * et;
        max = max.max(ex.hypot(ey));
        for (m, e) in max_axis.iter_mut().zip([ex, ey, et]) {
            *m = m.max(e.abs());
        }
        n += 1;
        last = Some((ex.hypot(ey), et.abs()));
    }
    let (final_xy_m, final_theta_rad) = last?;
    let k = n as f64;
    Some(ErrorStats {
        samples: n,
        rmse_x_m: (sx / k).sqrt(),
        rmse_y_m: (sy / k).sqrt(),
        rmse_xy_m: ((sx + sy) / k).sqrt(),
        rmse_theta_rad: (st / k).sqrt(),
        max_xy_m: max,
        max_axis,
        final_xy_m,
        final_theta_rad,
    })
}

/// The error over time that [`compare_within`] sums up: at each estimate time it scores,
/// `[t_s, position error m, heading error rad]` (both errors as magnitudes), for plotting.
pub fn errors_over_time(
    estimate: &Trajectory,
    truth: &Trajectory,
    max_gap_s: f64,
) -> Vec<[f64; 3]> {
    matched_errors(estimate, truth, max_gap_s)
        .map(|(t, [ex, ey, et])| [t, ex.hypot(ey), et.abs()])
        .collect()
}

/// (t, [x, y, heading] error) at each of the estimate's times that the truth covers without
/// a gap over `max_gap_s`.
fn matched_errors<'a>(
    estimate: &'a Trajectory,
    truth: &'a Trajectory,
    max_gap_s: f64,
) -> impl Iterator<Item = (f64, [f64; 3])> + 'a {
    estimate
        .t_s
        .iter()
        .zip(&estimate.poses)
        .filter_map(move |(&t, p)| {
            if truth.gap_around(t).is_some_and(|g| g > max_gap_s) {
                return None;
            }
            let q = truth.at(t)?;
            Some((t, [p[0] - q[0], p[1] - q[1], wrap_angle(p[2] - q[2])]))
        })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A robot driving a circle: x = sin t, y = 1 - cos t, heading t, over `secs` seconds.
    pub(crate) fn circle(secs: f64, rate_hz: f64, speed: f64) -> Trajectory {
        let mut t = Trajectory::default();
        for i in 0..=(secs * rate_hz) as usize {
            let s = i as f64 / rate_hz;
            // Speed varies, so the yaw rate has features to align on.
            let a = speed * s + 0.3 * (0.7 * s).sin();
            t.push(s, [a.sin(), 1.0 - a.cos(), wrap_angle(a)]);
        }
        t
    }

    #[test]
    fn interpolation_follows_the_shorter_arc() {
        let mut t = Trajectory::default();
        t.push(0.0, [0.0, 0.0, 3.0]);
        t.push(1.0, [1.0, 2.0, -3.0]);
        let p = t.at(0.5).unwrap();
        assert_eq!((p[0], p[1]), (0.5, 1.0));
        assert!((p[2].abs() - core::f64::consts::PI).abs() < 0.01, "{p:?}");
        assert!(t.at(1.5).is_none());
    }

    #[test]
    fn compare_reports_rmse_and_final_error() {
        let truth = circle(10.0, 50.0, 0.5);
        let mut estimate = truth.clone();
        for p in &mut estimate.poses {
            p[0] += 0.03;
            p[1] -= 0.04;
        }
        let s = compare(&estimate, &truth).unwrap();
        assert!((s.rmse_x_m - 0.03).abs() < 1e-9 && (s.rmse_y_m - 0.04).abs() < 1e-9);
        assert!((s.rmse_xy_m - 0.05).abs() < 1e-9 && (s.final_xy_m - 0.05).abs() < 1e-9);
        assert!(s.rmse_theta_rad < 1e-9);
        assert!((s.max_axis[0] - 0.03).abs() < 1e-9 && (s.max_axis[1] - 0.04).abs() < 1e-9);
        assert_eq!(s.samples, 501);
    }

    #[test]
    fn estimate_times_inside_a_truth_gap_are_not_scored() {
        let mut truth = Trajectory::default();
        for i in 0..=10 {
            truth.push(f64::from(i) * 0.1, [f64::from(i), 0.0, 0.0]);
        }
        // Motion capture lost the robot for 0.5 s, and the robot went somewhere else.
        truth.t_s.drain(3..7);
        truth.poses.drain(3..7);
        let mut estimate = Trajectory::default();
        for i in 0..=10 {
            estimate.push(f64::from(i) * 0.1, [f64::from(i), 0.0, 0.0]);
        }
        assert_eq!(truth.gap_around(0.45), Some(0.5));
        assert_eq!(truth.gap_around(0.2), Some(0.0));
        let all = compare(&estimate, &truth).unwrap();
        let dense = compare_within(&estimate, &truth, 0.15).unwrap();
        assert_eq!((all.samples, dense.samples), (11, 7));
        assert!(all.rmse_x_m < 1e-9 && dense.rmse_x_m < 1e-9);
        estimate.poses[5][0] += 1.0;
        assert!(compare(&estimate, &truth).unwrap().rmse_x_m > 0.2);
        assert!(compare_within(&estimate, &truth, 0.15).unwrap().rmse_x_m < 1e-9);
    }

    #[test]
    fn errors_over_time_are_magnitudes_at_the_scored_times_only() {
        let mut truth = Trajectory::default();
        let mut estimate = Trajectory::default();
        for i in 0..=10 {
            let t = f64::from(i) * 0.1;
            truth.push(t, [t, 0.0, 0.0]);
            // 3-4-5 off in position, heading off by -0.2 rad.
            estimate.push(t, [t + 0.03, -0.04, -0.2]);
        }
        estimate.push(2.0, [0.0; 3]);
        let rows = errors_over_time(&estimate, &truth, f64::INFINITY);
        assert_eq!(rows.len(), 11, "the estimate at 2 s is after the truth");
        for (i, r) in rows.iter().enumerate() {
            assert!((r[0] - i as f64 * 0.1).abs() < 1e-12);
            assert!(
                (r[1] - 0.05).abs() < 1e-12 && (r[2] - 0.2).abs() < 1e-12,
                "{r:?}"
            );
        }
        truth.t_s.drain(3..7);
        truth.poses.drain(3..7);
        assert_eq!(errors_over_time(&estimate, &truth, 0.15).len(), 7);
    }

    #[test]
    fn aligning_maps_the_chosen_pose_onto_the_target() {
        let t = circle(5.0, 50.0, 0.5);
        let a = t.aligned_to(2.0, [1.0, 1.0, 0.0]).unwrap();
        let p = a.at(2.0).unwrap();
        assert!((p[0] - 1.0).abs() < 1e-9 && (p[1] - 1.0).abs() < 1e-9 && p[2].abs() < 1e-9);
    }
}
