//! Motor calibration (the seed's section II-A): fit the inverse motor map of eq. 3,
//! duty = m v + c, per wheel and direction, by least squares over a PWM sweep.

use mbot_runtime::config::WheelCalibration;

/// One settled step of a sweep: the duty applied and the wheel speed measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    pub duty: f64,
    pub speed_mps: f64,
}

/// A fitted line with its residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    pub slope: f64,
    pub intercept: f64,
    /// Root-mean-square duty residual.
    pub rms_residual: f64,
    pub points: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("{direction} fit of the {wheel} wheel needs at least 2 moving points, got {points}")]
    TooFewPoints {
        wheel: &'static str,
        direction: &'static str,
        points: usize,
    },
    #[error("{direction} speeds of the {wheel} wheel do not vary: cannot fit a slope")]
    Degenerate {
        wheel: &'static str,
        direction: &'static str,
    },
}

/// Least squares duty = slope * speed + intercept.
pub fn fit_line(points: &[SweepPoint]) -> Option<LineFit> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mean_v = points.iter().map(|p| p.speed_mps).sum::<f64>() / n;
    let mean_d = points.iter().map(|p| p.duty).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.speed_mps - mean_v).powi(2)).sum();
    if sxx <= 1e-12 {
        return None;
    }
    let sxy: f64 = points
        .iter()
        .map(|p| (p.speed_mps - mean_v) * (p.duty - mean_d))
        .sum();
    let slope = sxy / sxx;
    let intercept = mean_d - slope * mean_v;
    let sse: f64 = points
        .iter()
        .map(|p| (p.duty - (slope * p.speed_mps + intercept)).powi(2))
        .sum();
    Some(LineFit {
        slope,
        intercept,
        rms_residual: (sse / n).sqrt(),
        points: points.len(),
    })
}

/// Both directions of one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelFit {
    pub forward: LineFit,
    pub reverse: LineFit,
}

impl WheelFit {
    pub fn calibration(&self) -> WheelCalibration {
        WheelCalibration {
            slope_fwd: self.forward.slope,
            intercept_fwd: self.forward.intercept,
            slope_rev: self.reverse.slope,
            intercept_rev: self.reverse.intercept,
        }
    }
}

/// Fits one wheel from its sweep. Points where the wheel did not move (inside the deadband,
/// below `min_speed_mps`) carry no information about the line and are left out; the deadband
/// shows up as the intercept.
pub fn fit_wheel(
    wheel: &'static str,
    sweep: &[SweepPoint],
    min_speed_mps: f64,
) -> Result<WheelFit, FitError> {
    let side = |direction: &'static str, forward: bool| {
        let moving: Vec<SweepPoint> = sweep
            .iter()
            .copied()
            .filter(|p| {
                if forward {
                    p.speed_mps > min_speed_mps && p.duty > 0.0
                } else {
                    p.speed_mps < -min_speed_mps && p.duty < 0.0
                }
            })
            .collect();
        if moving.len() < 2 {
            return Err(FitError::TooFewPoints {
                wheel,
                direction,
                points: moving.len(),
            });
        }
        fit_line(&moving).ok_or(FitError::Degenerate { wheel, direction })
    };
    Ok(WheelFit {
        forward: side("forward", true)?,
        reverse: side("reverse", false)?,
    })
}

/// The duties of the seed's sweep: -1 to 1 in steps of 0.05.
pub fn sweep_duties(step: f64) -> Vec<f64> {
    let n = (2.0 / step).round() as i64;
    (0..=n)
        .map(|i| ((-1.0 + i as f64 * step) * 1e6).round() / 1e6)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wheel with a deadband of `c` and duty = m v + c beyond it, measured with a little noise.
    fn sweep(m: f64, c: f64) -> Vec<SweepPoint> {
        sweep_duties(0.05)
            .into_iter()
            .enumerate()
            .map(|(i, duty)| {
                let speed = if duty > c {
                    (duty - c) / m
                } else if duty < -c {
                    (duty + c) / m
                } else {
                    0.0
                };
                let noise = if i % 2 == 0 { 1e-3 } else { -1e-3 };
                SweepPoint {
                    duty,
                    speed_mps: if speed == 0.0 { 0.0 } else { speed + noise },
                }
            })
            .collect()
    }

    #[test]
    fn the_sweep_has_41_duties_from_minus_one_to_one() {
        let d = sweep_duties(0.05);
        assert_eq!(d.len(), 41);
        assert_eq!((d[0], d[20], d[40]), (-1.0, 0.0, 1.0));
    }

    #[test]
    fn the_fit_recovers_slope_and_deadband_per_direction() {
        let fit = fit_wheel("left", &sweep(1.06783, 0.03394), 0.01).unwrap();
        assert!(
            (fit.forward.slope - 1.06783).abs() < 0.01,
            "{:?}",
            fit.forward
        );
        assert!((fit.forward.intercept - 0.03394).abs() < 0.005);
        assert!((fit.reverse.intercept + 0.03394).abs() < 0.005);
        assert!(fit.forward.rms_residual < 0.002);
        // Points inside the deadband were left out.
        assert_eq!(fit.forward.points + fit.reverse.points, 40);
        let cal = fit.calibration();
        assert!((cal.duty_for(0.5) - (1.06783 * 0.5 + 0.03394)).abs() < 0.01);
    }

    #[test]
    fn a_wheel_that_never_moves_cannot_be_fitted() {
        let still: Vec<_> = sweep_duties(0.05)
            .into_iter()
            .map(|duty| SweepPoint {
                duty,
                speed_mps: 0.0,
            })
            .collect();
        assert_eq!(
            fit_wheel("right", &still, 0.01),
            Err(FitError::TooFewPoints {
                wheel: "right",
                direction: "forward",
                points: 0
            })
        );
    }
}
