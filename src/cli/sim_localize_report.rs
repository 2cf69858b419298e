//! What `mbot sim localize` reports: each trial's outcome, and the figures over all trials.

use mbot_runtime::stats::percentile;

/// One trial's outcome.
#[derive(Debug, Clone, Default)]
pub struct Trial {
    pub converged_s: Option<f64>,
    pub final_error_m: f64,
    pub wrong_convergences: u32,
    pub collisions: u64,
    /// After the kidnapping: time to converge again.
    pub recovered_s: Option<f64>,
    /// The localizer's last word was that other places fit as well.
    pub ended_ambiguous: bool,
}

/// One line about a trial, as `--per-trial` prints it.
pub fn trial_line(i: usize, start: [f64; 3], t: &Trial, kidnap: bool) -> String {
    let secs = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1} s"));
    format!(
        "trial {i}: start ({:.2}, {:.2}, {:.2}): converged {}, error {:.3} m, wrong {}, \
         collisions {}{}{}",
        start[0],
        start[1],
        start[2],
        secs(t.converged_s),
        t.final_error_m,
        t.wrong_convergences,
        t.collisions,
        if t.ended_ambiguous { ", ambiguous" } else { "" },
        if kidnap {
            format!(", recovered {}", secs(t.recovered_s))
        } else {
            String::new()
        }
    )
}

/// The figures over all trials of one method.
pub struct Summary {
    pub success_rate: f64,
    pub median_converge_s: Option<f64>,
    pub p95_converge_s: Option<f64>,
    pub median_error_m: Option<f64>,
    pub wrong_convergences: u32,
    pub collisions: u64,
    pub recovery_rate: Option<f64>,
    pub ambiguous_trials: usize,
}

pub fn summarize(trials: &[Trial], kidnap: bool) -> Summary {
    let n = trials.len().max(1) as f64;
    let mut times: Vec<f64> = trials.iter().filter_map(|t| t.converged_s).collect();
    let mut errors: Vec<f64> = trials
        .iter()
        .filter(|t| t.converged_s.is_some())
        .map(|t| t.final_error_m)
        .collect();
    times.sort_by(f64::total_cmp);
    errors.sort_by(f64::total_cmp);
    Summary {
        success_rate: times.len() as f64 / n,
        median_converge_s: percentile(&times, 0.5),
        p95_converge_s: percentile(&times, 0.95),
        median_error_m: percentile(&errors, 0.5),
        wrong_convergences: trials.iter().map(|t| t.wrong_convergences).sum(),
        collisions: trials.iter().map(|t| t.collisions).sum(),
        ambiguous_trials: trials.iter().filter(|t| t.ended_ambiguous).count(),
        recovery_rate: kidnap
            .then(|| trials.iter().filter(|t| t.recovered_s.is_some()).count() as f64 / n),
    }
}
