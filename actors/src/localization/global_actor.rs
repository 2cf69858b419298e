//! The `global_localizer` actor: localization on a given map from an unknown start, woken
//! by every scan (an on-message executor). It publishes the estimate on `pose` once the
//! particles agree, its state and spread on `localization`, and the particles. `mbot
//! localize` makes it start over from an unknown start.

use super::{GlobalConfig, GlobalLocalizer, GlobalState};
use crate::command::CommandInbox;
use crate::odometry::OdometryHistory;
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::geometry::relative_to;
use mbot_runtime::msg::{
    CommandKind, LidarScan, LocalizationState, LocalizationStatus, Particles, Pose2D,
};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// The map: a map_server YAML (+ PGM) or a course `.map` file.
    map: PathBuf,
    #[serde(default)]
    localizer: GlobalConfig,
}

impl Validate for Params {
    // The map itself is read and checked at build, with the localizer against it.
    fn validate(&self) -> Result<(), Invalid> {
        self.localizer.validate().map_err(|e| e.within("localizer"))
    }
}

struct GlobalLocalizerActor {
    localizer: GlobalLocalizer,
    commands: CommandInbox,
    scans: Subscriber<LidarScan>,
    odometry_in: Subscriber<Pose2D>,
    history: OdometryHistory,
    last_odometry: Option<[f64; 3]>,
    pose_out: Publisher<Pose2D>,
    status_out: Publisher<LocalizationStatus>,
    particles_out: Publisher<Particles>,
}

pub fn build_global_localizer(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let params_error = |reason: String| ActorError::Params {
        actor: ctx.actor.into(),
        reason,
    };
    let path = mbot_maps::files::resolve_data_path(&p.map);
    let grid = match path.extension().and_then(|e| e.to_str()) {
        Some("map") => mbot_maps::course_map::load(&path),
        _ => mbot_maps::map_server::load(&path),
    }
    .map_err(|e| params_error(format!("map {}: {e}", path.display())))?;
    let localizer = GlobalLocalizer::new(p.localizer, &grid, ctx.seed_for("global"))
        .map_err(|e| params_error(e.to_string()))?;
    Ok(Box::new(GlobalLocalizerActor {
        localizer,
        commands: CommandInbox::new(ctx.bus, ctx.actor)?,
        scans: ctx.bus.subscriber(topics::SCAN)?,
        odometry_in: ctx.bus.subscriber(topics::ODOMETRY)?,
        history: OdometryHistory::new(),
        last_odometry: None,
        pose_out: ctx.bus.publisher(topics::POSE)?,
        status_out: ctx.bus.publisher(topics::LOCALIZATION)?,
        particles_out: ctx.bus.publisher(topics::PARTICLES)?,
    }))
}

impl Actor for GlobalLocalizerActor {
    fn name(&self) -> &str {
        "global_localizer"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        self.commands.take(ctx.now_ns(), |kind| match kind {
            CommandKind::Localize => {
                self.localizer.restart();
                true
            }
            _ => false,
        })?;
        self.history.receive(&self.odometry_in)?;
        let Some(scan) = self.scans.latest()? else {
            return Ok(());
        };
        let Some((start, end)) = self.history.over_scan(&scan) else {
            return Ok(());
        };
        let odo_start = [start.x_m, start.y_m, start.theta_rad];
        let odo_end = [end.x_m, end.y_m, end.theta_rad];
        if let Some(last) = self.last_odometry.replace(odo_start) {
            self.localizer.predict(last, odo_start);
        }
        let report = self
            .localizer
            .update(&scan, relative_to(odo_start, odo_end));
        let state = match self.localizer.state() {
            GlobalState::Searching => LocalizationState::Searching,
            GlobalState::Converged => LocalizationState::Converged,
            GlobalState::Relocalizing => LocalizationState::Relocalizing,
            GlobalState::Ambiguous => LocalizationState::Ambiguous,
        };
        if state == LocalizationState::Converged {
            let pose = Pose2D::at(scan.stamp_ns, report.estimate, start.stamp_ns);
            self.pose_out.publish(&pose)?;
        }
        self.status_out.publish(&LocalizationStatus {
            stamp_ns: scan.stamp_ns,
            state: state as u32,
            particles: report.particles as u32,
            spread_m: report.spread.0 as f32,
            spread_rad: report.spread.1 as f32,
            mean_log_likelihood: report.mean_log_likelihood as f32,
            relocalizations: self.localizer.relocalizations(),
            beams: report.beams_used as u32,
            wall_crossing_fraction: report.wall_crossing_fraction as f32,
            mean_pose: report.estimate.map(|v| v as f32),
            injected: report.injected as u32,
        })?;
        let filter = self.localizer.filter();
        self.particles_out
            .publish_with(|out| filter.write_particles(scan.stamp_ns, out))?;
        Ok(())
    }
}
