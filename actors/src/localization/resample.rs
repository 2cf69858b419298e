//! Weights and resampling: log-sum-exp normalization, the effective sample size, systematic
//! (low-variance) resampling and the weighted circular mean.

/// Normalizes log weights in place so that `sum exp(log_w) = 1` and writes the linear
/// weights to `w`; returns the log-sum-exp that was subtracted. Non-finite input (all
/// weights `-inf` or a NaN) resets to uniform weights.
pub fn normalize_log_weights(log_w: &mut [f64], w: &mut [f64]) -> f64 {
    let n = log_w.len();
    let max = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = if max.is_finite() {
        log_w.iter().map(|&l| (l - max).exp()).sum()
    } else {
        f64::NAN
    };
    if !(sum.is_finite() && sum > 0.0) {
        let uniform = -(n as f64).ln();
        log_w.fill(uniform);
        w[..n].fill(1.0 / n as f64);
        return f64::NAN;
    }
    let lse = max + sum.ln();
    for (l, out) in log_w.iter_mut().zip(w.iter_mut()) {
        *l -= lse;
        *out = l.exp();
    }
    lse
}

/// Kish's effective sample size `1 / sum w^2` of normalized weights.
pub fn effective_sample_size(w: &[f64]) -> f64 {
    1.0 / w.iter().map(|&x| x * x).sum::<f64>()
}

/// Systematic resampling: `out.len()` evenly spaced pointers `(u + i) / out.len()`, u in
/// [0, 1), through the cumulative normalized weights; `out[i]` is the index the i-th new
/// particle copies. Each index is drawn `floor` or `ceil` of `n w_i` times.
pub fn systematic_resample(w: &[f64], u: f64, out: &mut [usize]) {
    let m = out.len();
    let step = 1.0 / m as f64;
    let last = w.len() - 1;
    let (mut j, mut cum) = (0usize, w[0]);
    for (i, o) in out.iter_mut().enumerate() {
        let target = (u + i as f64) * step;
        while cum < target && j < last {
            j += 1;
            cum += w[j];
        }
        *o = j;
    }
}

/// Weighted circular mean of angles (rad): `atan2(sum w sin, sum w cos)`.
pub fn circular_mean(angles: impl Iterator<Item = f64>, w: &[f64]) -> f64 {
    let (mut s, mut c) = (0.0, 0.0);
    for (a, &wi) in angles.zip(w) {
        let (sa, ca) = a.sin_cos();
        s += wi * sa;
        c += wi * ca;
    }
    s.atan2(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_sum_exp_survives_huge_log_weights() {
        let mut lw = [-1000.0, -1000.0 + 2f64.ln(), -5000.0];
        let mut w = [0.0; 3];
        let lse = normalize_log_weights(&mut lw, &mut w);
        assert!((lse - (-1000.0 + 3f64.ln())).abs() < 1e-9);
        assert!((w[0] - 1.0 / 3.0).abs() < 1e-12 && (w[1] - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(w[2], 0.0);
        assert!((effective_sample_size(&w) - 1.8).abs() < 1e-9);
    }

    #[test]
    fn all_impossible_weights_reset_to_uniform() {
        let mut lw = [f64::NEG_INFINITY; 4];
        let mut w = [0.0; 4];
        assert!(normalize_log_weights(&mut lw, &mut w).is_nan());
        assert_eq!(w, [0.25; 4]);
    }
}
