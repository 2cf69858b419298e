//! Heading from the gyro: the seed's gyrodometry (Algorithm 1) and a gyro-first heading with
//! its bias learnt whenever the wheels stand still.

use mbot_runtime::geometry::wrap_angle;
use serde::Deserialize;

/// Where the odometry's heading changes come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Heading {
    /// The wheels alone (eqs. 4-6).
    Wheels,
    /// The wheels, unless the gyro disagrees by more than a threshold (Algorithm 1).
    Gyrodometry,
    /// The gyro, bias-corrected; the wheels give only the distance.
    Gyro,
}

/// Gyrodometry (Algorithm 1, after Borenstein): trust the gyro's heading change over the
/// wheels' only when their turn rates differ by more than a threshold, as when a bump or a
/// slip throws the wheels off.
///
/// The threshold is a rate: Borenstein's 0.105 (which the seed used) compares turn rates.
/// Read as an angle per 20 ms step it would ask for a 5 rad/s disagreement, which no bump
/// gives, and Algorithm 1 would never act.
#[derive(Debug, Clone, PartialEq)]
pub struct Gyrodometry {
    pub threshold_radps: f64,
    /// Steps where the gyro was used.
    pub gyro_steps: u64,
}

impl Gyrodometry {
    pub fn new(threshold_radps: f64) -> Self {
        Self {
            threshold_radps,
            gyro_steps: 0,
        }
    }

    /// The heading change to use for a step of `dt_s`.
    pub fn choose(&mut self, dtheta_odo: f64, dtheta_gyro: f64, dt_s: f64) -> f64 {
        if (dtheta_gyro - dtheta_odo).abs() > self.threshold_radps * dt_s {
            self.gyro_steps += 1;
            dtheta_gyro
        } else {
            dtheta_odo
        }
    }
}

/// The gyro's bias, learnt from its drift over the stretches when both wheels stand still
/// (after a settling time), weighted by their length.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroBias {
    settle_s: f64,
    min_window_s: f64,
    max_window_s: f64,
    still_since_s: Option<f64>,
    /// (start time, accumulated yaw change, last time, last yaw) of the current window.
    window: Option<(f64, f64, f64, f64)>,
    bias_radps: f64,
    observed_s: f64,
}

impl Default for GyroBias {
    fn default() -> Self {
        Self::new(0.2, 0.5, 2.0)
    }
}

impl GyroBias {
    pub fn new(settle_s: f64, min_window_s: f64, max_window_s: f64) -> Self {
        Self {
            settle_s,
            min_window_s,
            max_window_s,
            still_since_s: None,
            window: None,
            bias_radps: 0.0,
            observed_s: 0.0,
        }
    }

    pub fn bias_radps(&self) -> f64 {
        self.bias_radps
    }

    /// How long the robot has been seen standing still in all.
    pub fn observed_s(&self) -> f64 {
        self.observed_s
    }

    /// One reading: time, the gyro's integrated yaw, and whether the wheels stood still since
    /// the previous reading.
    pub fn update(&mut self, t_s: f64, yaw_rad: f64, still: bool) {
        if !still {
            self.close_window();
            self.still_since_s = None;
            return;
        }
        let since = *self.still_since_s.get_or_insert(t_s);
        if t_s - since < self.settle_s {
            return;
        }
        match &mut self.window {
            None => self.window = Some((t_s, 0.0, t_s, yaw_rad)),
            Some((start, change, last_t, last_yaw)) => {
                *change += wrap_angle(yaw_rad - *last_yaw);
                *last_t = t_s;
                *last_yaw = yaw_rad;
                if t_s - *start >= self.max_window_s {
                    self.close_window();
                    self.window = Some((t_s, 0.0, t_s, yaw_rad));
                }
            }
        }
    }

    fn close_window(&mut self) {
        let Some((start, change, last_t, _)) = self.window.take() else {
            return;
        };
        let span = last_t - start;
        if span >= self.min_window_s {
            let rate = change / span;
            self.bias_radps =
                (self.bias_radps * self.observed_s + rate * span) / (self.observed_s + span);
            self.observed_s += span;
        }
    }
}

/// The heading change of each odometry step, from the chosen [`Heading`] source.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingFusion {
    pub mode: Heading,
    pub bias: GyroBias,
    pub gyrodometry: Gyrodometry,
    last: Option<(f64, f64)>,
}

impl HeadingFusion {
    pub fn new(mode: Heading, gyro_threshold_radps: f64) -> Self {
        Self {
            mode,
            bias: GyroBias::default(),
            gyrodometry: Gyrodometry::new(gyro_threshold_radps),
            last: None,
        }
    }

    /// The heading change for a step ending at `t_s`, given the wheels' change, the gyro's
    /// yaw (None when no IMU reading has come yet) and whether the wheels stood still.
    pub fn dtheta(&mut self, t_s: f64, dtheta_odo: f64, yaw_rad: Option<f64>, still: bool) -> f64 {
        let Some(yaw) = yaw_rad else {
            return dtheta_odo;
        };
        if self.mode == Heading::Wheels {
            return dtheta_odo;
        }
        self.bias.update(t_s, yaw, still);
        let Some((t0, yaw0)) = self.last.replace((t_s, yaw)) else {
            return dtheta_odo;
        };
        let dt = t_s - t0;
        let dtheta_gyro = wrap_angle(yaw - yaw0) - self.bias.bias_radps() * dt;
        match self.mode {
            Heading::Wheels => dtheta_odo,
            Heading::Gyrodometry => self.gyrodometry.choose(dtheta_odo, dtheta_gyro, dt),
            // Standing wheels cannot turn the robot: what the gyro sees then is drift.
            Heading::Gyro if still => 0.0,
            Heading::Gyro => dtheta_gyro,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gyrodometry_takes_the_gyro_only_beyond_the_rate_threshold() {
        let mut g = Gyrodometry::new(0.105);
        // Within 0.105 rad/s over 20 ms (0.0021 rad): the wheels.
        assert_eq!(g.choose(0.010, 0.011, 0.02), 0.010);
        // A bump: the wheels say 0.01 rad, the gyro 0.03 rad in 20 ms (1 rad/s apart).
        assert_eq!(g.choose(0.010, 0.030, 0.02), 0.030);
        assert_eq!(g.gyro_steps, 1);
    }

    #[test]
    fn the_bias_is_learnt_while_the_wheels_stand_still() {
        let mut b = GyroBias::default();
        let bias = 0.002;
        let mut yaw = 0.0;
        for i in 0..250 {
            // 5 s still at 50 Hz, the integrated yaw drifting by the bias.
            yaw += bias * 0.02;
            b.update(i as f64 * 0.02, yaw, true);
        }
        assert!((b.bias_radps() - bias).abs() < 1e-9, "{}", b.bias_radps());
        assert!(b.observed_s() > 3.0);
        // Motion closes the window; a yaw jump while moving does not count.
        b.update(5.0, yaw + 1.0, false);
        assert!((b.bias_radps() - bias).abs() < 1e-9);
    }

    #[test]
    fn short_stops_and_the_settling_time_are_left_out() {
        let mut b = GyroBias::default();
        // 0.4 s still: 0.2 s settling, then a 0.2 s window, too short to count.
        for i in 0..20 {
            b.update(i as f64 * 0.02, i as f64 * 0.1, true);
        }
        b.update(0.4, 5.0, false);
        assert_eq!(b.observed_s(), 0.0);
        assert_eq!(b.bias_radps(), 0.0);
    }

    #[test]
    fn gyro_heading_removes_the_bias_and_holds_still_when_the_wheels_do() {
        let mut h = HeadingFusion::new(Heading::Gyro, 0.105);
        let bias = 0.003;
        let mut yaw = 0.0;
        let mut t = 0.0;
        for _ in 0..200 {
            t += 0.02;
            yaw += bias * 0.02;
            assert_eq!(h.dtheta(t, 0.0, Some(yaw), true), 0.0);
        }
        // Turning at 1 rad/s for a step, the wheels claiming 1.2 rad/s: the gyro is believed.
        t += 0.02;
        yaw += (1.0 + bias) * 0.02;
        let d = h.dtheta(t, 0.024, Some(yaw), false);
        assert!((d - 0.02).abs() < 1e-6, "{d}");
        // Wheels-only ignores the gyro.
        let mut w = HeadingFusion::new(Heading::Wheels, 0.105);
        assert_eq!(w.dtheta(0.02, 0.5, Some(3.0), false), 0.5);
    }
}
