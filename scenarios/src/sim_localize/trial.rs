//! One localization trial: a start the localizer is not told, a run until the estimate has
//! held within tolerance (or the time is up), and, with a kidnapping, once more from there.

use super::summary::Trial;
use super::{method_name, Method, Params};
use crate::error::Result;
use crate::evaluation::Trajectory;
use crate::harness::{pose_value, RunWatch, Scenario};
use crate::localization_track::LocalizationTrack;
use crate::pictures::{CONVERGED_RGB, KIDNAPPED_RGB};
use crate::scoring::pose_error;
use mbot_runtime::msg::{LocalizationState, LocalizationStatus, Pose2D};
use mbot_runtime::topics;

/// Within this of the truth counts as localized: 0.10 m and 0.10 rad, held for 10 s.
const POSITION_TOLERANCE_M: f64 = 0.10;
const HEADING_TOLERANCE_RAD: f64 = 0.10;
const HOLD_S: f64 = 10.0;
/// A trial must converge within this (and then hold).
const CONVERGE_WITHIN_S: f64 = 60.0;

/// What a trial runs in and with.
pub(super) struct TrialSetup<'a> {
    pub world_param: &'a str,
    pub map: &'a str,
    pub method: Method,
    pub seed: u64,
    pub index: usize,
}

/// The trial's state between steps.
struct Judge<'a> {
    trial: Trial,
    index: usize,
    /// The latest truth, and the truth over the run: an estimate is scored against the
    /// truth at its own stamp.
    truth: [f64; 3],
    truths: Trajectory,
    /// Start of the current run of estimates within tolerance, if any.
    within_since: Option<f64>,
    phase_start_s: f64,
    kidnapped: bool,
    was_converged: bool,
    in_wrong: bool,
    trace: &'a mut Option<String>,
    track: Option<&'a mut LocalizationTrack>,
}

impl Judge<'_> {
    fn truth_at(&self, t_s: f64) -> [f64; 3] {
        self.truths.at(t_s).unwrap_or(self.truth)
    }

    fn on_status(&mut self, s: &LocalizationStatus) {
        self.was_converged = s.state() == Some(LocalizationState::Converged);
        self.trial.ended_ambiguous = s.state() == Some(LocalizationState::Ambiguous);
        let t_s = s.stamp_ns as f64 * 1e-9;
        let at = self.truth_at(t_s);
        if let Some(track) = self.track.as_deref_mut() {
            let (e_m, e_rad) = pose_error(s.mean_pose.map(f64::from), at);
            track.search_errors.push([t_s, e_m, e_rad]);
        }
        if let Some(out) = self.trace.as_mut() {
            out.push_str(&format!(
                "{},{:.3},{},{},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}\n",
                self.index,
                t_s,
                s.state().map_or("?", LocalizationState::as_str),
                s.particles,
                s.spread_m,
                s.spread_rad,
                s.mean_log_likelihood,
                s.relocalizations,
                at[0],
                at[1],
                at[2],
                s.wall_crossing_fraction,
                s.mean_pose[0],
                s.mean_pose[1],
                s.mean_pose[2]
            ));
        }
    }

    fn on_pose(&mut self, p: &Pose2D, t: f64) {
        let t_s = p.stamp_ns as f64 * 1e-9;
        let (e_m, e_rad) = pose_error([p.x_m, p.y_m, p.theta_rad], self.truth_at(t_s));
        if let Some(out) = self.trace.as_mut() {
            out.push_str(&format!(
                "{},{t_s:.3},estimate,,,,,,{:.4},{:.4},{:.4},,,,\n",
                self.index, p.x_m, p.y_m, p.theta_rad
            ));
        }
        self.trial.final_error_m = e_m;
        if let Some(track) = self.track.as_deref_mut() {
            track.estimate.push(t_s, [p.x_m, p.y_m, p.theta_rad]);
            track.estimate_errors.push([t_s, e_m, e_rad]);
        }
        let ok = e_m <= POSITION_TOLERANCE_M && e_rad <= HEADING_TOLERANCE_RAD;
        // A converged estimate far off: counted once per run of such estimates.
        // (After a kidnapping the old track is wrong by construction: not counted.)
        let wrong = self.was_converged && !self.kidnapped && e_m > 3.0 * POSITION_TOLERANCE_M;
        if wrong && !self.in_wrong {
            self.trial.wrong_convergences += 1;
        }
        self.in_wrong = wrong;
        self.within_since = match (ok, self.within_since) {
            (true, None) => Some(t),
            (true, since) => since,
            (false, _) => None,
        };
    }

    /// When the estimate has held long enough: the time it took from the phase's start, if
    /// within the limit (the moment marked on the pictures).
    fn held(&mut self, t: f64) -> Option<Option<f64>> {
        let since = self.within_since.filter(|since| t - since >= HOLD_S)?;
        let took = since - self.phase_start_s;
        if took > CONVERGE_WITHIN_S {
            return Some(None);
        }
        if let Some(track) = self.track.as_deref_mut() {
            track.marks.push((since, CONVERGED_RGB));
        }
        Some(Some(took))
    }
}

fn scenario(params: &Params, setup: &TrialSetup, start: [f64; 3]) -> Result<Scenario> {
    let mut scenario = Scenario::load(&params.schedule, &params.robot, setup.seed)?;
    scenario.set_param("driver_read", "world", setup.world_param)?;
    scenario.set_param("driver_read", "start_pose", pose_value(&start))?;
    scenario.set_param("global_localizer", "map", setup.map)?;
    let mut settings = vec![format!(
        "localizer.method=\"{}\"",
        method_name(setup.method)
    )];
    if let (Method::Seed, Some(n)) = (setup.method, params.seed_grid_side) {
        settings.push(format!("localizer.seed_grid_side={n}"));
    }
    scenario.apply_settings("global_localizer", &settings)?;
    Ok(scenario)
}

/// Runs one trial from `start`; with `kidnap_to`, moves the robot there once localized.
/// With `track`, gathers what the trial's pictures show.
pub(super) fn run_trial(
    params: &Params,
    setup: &TrialSetup,
    start: [f64; 3],
    kidnap_to: Option<[f64; 3]>,
    trace: &mut Option<String>,
    track: Option<&mut LocalizationTrack>,
) -> Result<Trial> {
    let (bus, mut lockstep) = scenario(params, setup, start)?.start()?;
    let truth_sub = bus.subscriber(topics::TRUE_POSE)?;
    let poses = bus.subscriber(topics::POSE)?;
    let status = bus.subscriber(topics::LOCALIZATION)?;
    let teleport = bus.publisher(topics::SIM_TELEPORT)?;
    let mut watch = RunWatch::new(&bus)?;
    let mut judge = Judge {
        trial: Trial::default(),
        index: setup.index,
        truth: start,
        truths: Trajectory::default(),
        within_since: None,
        phase_start_s: 0.0,
        kidnapped: false,
        was_converged: false,
        in_wrong: false,
        trace,
        track,
    };
    let total_s = CONVERGE_WITHIN_S + HOLD_S + if kidnap_to.is_some() { 80.0 } else { 0.0 };
    loop {
        let t_ns = lockstep.step()?;
        let t = t_ns as f64 * 1e-9;
        watch.poll()?;
        while let Some(p) = truth_sub.receive()? {
            judge.truth = [p.x_m, p.y_m, p.theta_rad];
            judge.truths.push(p.stamp_ns as f64 * 1e-9, judge.truth);
        }
        while let Some(s) = status.receive()? {
            judge.on_status(&s);
        }
        while let Some(p) = poses.receive()? {
            judge.on_pose(&p, t);
        }
        match judge.held(t) {
            Some(took) if judge.kidnapped => {
                judge.trial.recovered_s = took;
                break;
            }
            Some(took) => {
                judge.trial.converged_s = took;
                let Some(to) = kidnap_to else { break };
                if let Some(track) = judge.track.as_deref_mut() {
                    track.marks.push((t, KIDNAPPED_RGB));
                }
                teleport.publish(&Pose2D {
                    stamp_ns: t_ns,
                    x_m: to[0],
                    y_m: to[1],
                    theta_rad: to[2],
                    utime_ref_ns: t_ns,
                })?;
                judge.kidnapped = true;
                judge.within_since = None;
                judge.phase_start_s = t;
                continue;
            }
            None => {}
        }
        if t - judge.phase_start_s > CONVERGE_WITHIN_S + HOLD_S || t > total_s {
            break;
        }
    }
    lockstep.stop();
    let mut trial = judge.trial;
    trial.collisions = watch.collisions;
    if let Some(track) = judge.track {
        track.truth = judge.truths;
    }
    Ok(trial)
}
