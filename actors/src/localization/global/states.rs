//! The state machine: when a tight cluster counts as converged, when rivals keep it
//! ambiguous, and when a track (declared or not) is wrong and the search starts over.

use super::rivals::{Judge, Verdict};
use super::{GlobalLocalizer, GlobalState};

impl GlobalLocalizer {
    fn within(&self, spread: (f64, f64), factor: f64) -> bool {
        let c = &self.config.convergence;
        spread.0 <= factor * c.max_position_spread_m
            && spread.1 <= factor * c.max_heading_spread_rad
    }

    fn judge(&self) -> Judge {
        Judge {
            config: self.config.ambiguity,
            scale: self.config.sensor.log_likelihood_scale,
            crossing_margin_m: self.config.wall_crossing_margin_m,
            crossing_depth_m: self.config.wall_crossing_depth_m,
            max_crossing_fraction: self.config.convergence.max_wall_crossing_fraction,
        }
    }

    /// Whether no other place fits as well as the tight cluster at `estimate`: looks for
    /// rivals the first time, then lets each scan weigh them (see `rivals`).
    fn unambiguous(&mut self, estimate: [f64; 3], plain: bool, due: bool) -> bool {
        if plain || !self.config.ambiguity.enabled {
            return due;
        }
        let judge = self.judge();
        let (field, beams) = (&self.field, self.filter.beams());
        let verdict = if self.state == GlobalState::Ambiguous {
            self.rivals.weigh(&judge, field, beams, estimate)
        } else {
            Verdict::Jumped
        };
        match verdict {
            Verdict::Jumped => {
                if !due || self.rivals.search(&judge, field, beams, estimate) == 0 {
                    return due;
                }
                self.state = GlobalState::Ambiguous;
                false
            }
            Verdict::Resolved => due,
            Verdict::Pending => false,
            Verdict::MoveTo(pose) => {
                let c = &self.config.convergence;
                let (sxy, st) = (c.max_position_spread_m, c.max_heading_spread_rad);
                self.filter.init_at(pose, [0.3 * sxy, 0.3 * sxy, 0.3 * st]);
                false
            }
        }
    }

    fn advance_convergence(
        &mut self,
        (estimate, spread): ([f64; 3], (f64, f64)),
        crossing: f64,
        plain: bool,
    ) {
        let tight = self.within(spread, 1.0);
        let consistent = crossing <= self.config.convergence.max_wall_crossing_fraction;
        if tight && consistent {
            self.converged_streak += 1;
        } else {
            self.converged_streak = 0;
        }
        if self.state == GlobalState::Ambiguous && !tight {
            self.state = GlobalState::Searching;
            self.rivals.clear();
        }
        let due = self.converged_streak >= self.config.convergence.updates;
        if (due || self.state == GlobalState::Ambiguous) && self.unambiguous(estimate, plain, due) {
            self.state = GlobalState::Converged;
            self.rivals.clear();
            self.lost_streak = 0;
            // From here the long-term average is the converged match's level.
            self.w_slow = self.w_fast;
            return;
        }
        // One tight cluster whose scans run through walls: a look-alike place won, and
        // its likelihood, as good as the truth's would be, gives injection no reason to
        // start. It is a wrong convergence that was never declared; start over.
        let lost = &self.config.lost;
        if plain || !lost.enabled {
            return;
        }
        let wrong = tight && self.crossing_inconsistent();
        self.lost_streak = if wrong { self.lost_streak + 1 } else { 0 };
        if self.lost_streak >= lost.updates {
            self.relocalize();
        }
    }

    pub(super) fn advance(&mut self, moments: ([f64; 3], (f64, f64)), crossing: f64, plain: bool) {
        let spread = moments.1;
        let rate = self.config.lost.wall_crossing_rate;
        let tracking = self.state == GlobalState::Converged || self.within(spread, 1.0);
        self.crossing_average = tracking.then(|| {
            self.crossing_average
                .map_or(crossing, |a| a + rate * (crossing - a))
        });
        if self.state != GlobalState::Converged {
            self.advance_convergence(moments, crossing, plain);
            return;
        }
        let lost = &self.config.lost;
        if plain || !lost.enabled {
            return;
        }
        let (fast, slow) = (self.w_fast.unwrap_or(1.0), self.w_slow.unwrap_or(1.0));
        let poor = fast.ln() < lost.min_log_likelihood
            || fast < lost.min_likelihood_ratio * slow
            || self.crossing_inconsistent();
        let diverged = !self.within(spread, lost.diverged_factor);
        if poor || diverged {
            self.lost_streak += 1;
        } else {
            self.lost_streak = 0;
        }
        if self.lost_streak >= lost.updates {
            self.relocalize();
        }
    }

    fn crossing_inconsistent(&self) -> bool {
        self.crossing_average
            .is_some_and(|a| a > self.config.lost.max_wall_crossing_fraction)
    }

    /// Spreads a fresh set over the free space, keeping a sample of the current belief
    /// unless it is known to be wrong (its scans run through walls): kept, a look-alike's
    /// dense cluster would win again over the sparse fresh set at once.
    fn relocalize(&mut self) {
        let fraction = if self.crossing_inconsistent() {
            0.0
        } else {
            self.config.lost.keep_fraction
        };
        let keep = (fraction * self.initial_particles as f64) as usize;
        let keep = keep.min(self.initial_particles);
        if keep > 0 {
            // Systematic resampling: the kept ones are a fair sample of the belief.
            let _ = self.filter.set_particle_count(keep);
        }
        self.scatter(keep);
        self.rivals.clear();
        self.state = GlobalState::Relocalizing;
        self.converged_streak = 0;
        self.lost_streak = 0;
        self.relocalizations += 1;
        self.crossing_average = None;
        self.w_slow = None;
        self.w_fast = None;
    }

    /// Forgets everything and searches again from an unknown start, as when it was made:
    /// a fresh set over the free space, nothing kept of the belief (`mbot localize`).
    pub fn restart(&mut self) {
        self.scatter(0);
        self.rivals.clear();
        self.state = GlobalState::Searching;
        self.converged_streak = 0;
        self.lost_streak = 0;
        self.crossing_average = None;
        self.w_slow = None;
        self.w_fast = None;
        self.last = None;
    }
}
