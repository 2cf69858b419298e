//! What the localization trials report: each trial's outcome, and the figures over all trials.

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
#[derive(Debug, Clone, PartialEq)]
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

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(converged_s: Option<f64>, final_error_m: f64) -> Trial {
        Trial {
            converged_s,
            final_error_m,
            ..Trial::default()
        }
    }

    #[test]
    fn figures_count_converged_trials_only_with_nearest_rank_percentiles() {
        let mut trials = vec![
            trial(Some(3.0), 0.02),
            trial(Some(1.0), 0.04),
            trial(None, 5.0),
            trial(Some(2.0), 0.01),
        ];
        trials[2].wrong_convergences = 2;
        trials[1].collisions = 1;
        trials[0].ended_ambiguous = true;
        trials[1].recovered_s = Some(4.0);
        let s = summarize(&trials, true);
        assert_eq!(s.success_rate, 0.75);
        assert_eq!(s.median_converge_s, Some(2.0));
        assert_eq!(s.p95_converge_s, Some(3.0));
        assert_eq!(s.median_error_m, Some(0.02));
        assert_eq!(
            (s.wrong_convergences, s.collisions, s.ambiguous_trials),
            (2, 1, 1)
        );
        assert_eq!(s.recovery_rate, Some(0.25));
        assert_eq!(summarize(&trials, false).recovery_rate, None);
        let none = summarize(&[], false);
        assert_eq!((none.success_rate, none.median_converge_s), (0.0, None));
    }

    #[test]
    fn a_trial_line_says_what_happened() {
        let t = trial(Some(2.3), 0.0312);
        let line = trial_line(3, [1.0, -2.0, 0.5], &t, true);
        assert_eq!(
            line,
            "trial 3: start (1.00, -2.00, 0.50): converged 2.3 s, error 0.031 m, wrong 0, \
             collisions 0, recovered -"
        );
    }
}
