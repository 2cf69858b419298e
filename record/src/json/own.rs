//! Schemas of our own for the topics no Foxglove schema fits: each wire struct's fields by
//! name, bulk arrays cut to their valid length, enums and names as strings. Every one has a
//! Foxglove-style `timestamp` beside the raw `stamp_ns`, so viewers can place it in time.

use super::{array_prop, num, nums, object, prop, time, time_schema, Recordable};
use mbot_runtime::msg::*;
use serde_json::{json, Value};

pub(super) fn stamp_props() -> Vec<(&'static str, Value)> {
    vec![
        (
            "timestamp",
            time_schema("stamp_ns as seconds and nanoseconds"),
        ),
        (
            "stamp_ns",
            prop("integer", "Sample time in ns on the publisher's clock"),
        ),
    ]
}

pub(super) fn schema(title: &'static str, description: &str, fields: Vec<(&str, Value)>) -> Value {
    let mut props = stamp_props();
    props.extend(fields);
    object(title, description, props)
}

pub(super) fn numbers_prop(description: &str) -> Value {
    array_prop(json!({ "type": "number" }), description)
}

impl Recordable for EncoderTicks {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.EncoderTicks",
            "Cumulative wheel encoder counts and the change since the previous reading",
            vec![
                ("left_ticks", prop("integer", "Cumulative left count")),
                ("right_ticks", prop("integer", "Cumulative right count")),
                ("left_delta", prop("integer", "Left change")),
                ("right_delta", prop("integer", "Right change")),
                ("dt_ns", prop("integer", "Time covered by the deltas, ns")),
            ],
        );
        ("mbot.EncoderTicks", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "left_ticks": self.left_ticks, "right_ticks": self.right_ticks,
            "left_delta": self.left_delta, "right_delta": self.right_delta, "dt_ns": self.dt_ns,
        })
    }
}

impl Recordable for ImuSample {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.ImuSample",
            "One IMU reading in the robot frame (z up)",
            vec![
                ("gyro_radps", numbers_prop("Turn rates x, y, z, rad/s")),
                ("accel_mps2", numbers_prop("Accelerations x, y, z, m/s^2")),
                ("yaw_rad", prop("number", "Integrated yaw, rad")),
            ],
        );
        ("mbot.ImuSample", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "gyro_radps": nums(&self.gyro_radps), "accel_mps2": nums(&self.accel_mps2),
            "yaw_rad": num(self.yaw_rad.into()),
        })
    }
}

/// The two-float topics share one shape: (left, right) or (v, w).
macro_rules! pair {
    ($ty:ty, $title:literal, $desc:literal, $a:ident: $da:literal, $b:ident: $db:literal) => {
        impl Recordable for $ty {
            fn json_schema() -> (&'static str, Value) {
                let s = schema(
                    $title,
                    $desc,
                    vec![
                        (stringify!($a), prop("number", $da)),
                        (stringify!($b), prop("number", $db)),
                    ],
                );
                ($title, s)
            }
            fn to_json(&self) -> Value {
                json!({
                    "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
                    stringify!($a): num(self.$a.into()), stringify!($b): num(self.$b.into()),
                })
            }
        }
    };
}

pair!(MotorPwm, "mbot.MotorPwm", "Motor duty cycles in [-1, 1]",
    left_duty: "Left duty", right_duty: "Right duty");
pair!(WheelSpeeds, "mbot.WheelSpeeds", "Wheel ground speeds (measured, or set points)",
    left_mps: "Left wheel, m/s", right_mps: "Right wheel, m/s");
pair!(Twist, "mbot.Twist", "A robot-frame velocity command",
    v_mps: "Forward speed, m/s", w_radps: "Turn rate, rad/s");

impl Recordable for TeleopTwist {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.TeleopTwist",
            "An operator's velocity command, obeyed only while fresh",
            vec![
                ("v_mps", prop("number", "Forward speed, m/s")),
                ("w_radps", prop("number", "Turn rate, rad/s")),
                ("session", prop("integer", "The drive it belongs to")),
            ],
        );
        ("mbot.TeleopTwist", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "v_mps": num(self.v_mps.into()), "w_radps": num(self.w_radps.into()),
            "session": self.session,
        })
    }
}

impl Recordable for Path {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.Path",
            "Waypoints for the motion controller",
            vec![
                (
                    "poses",
                    array_prop(
                        numbers_prop("x m, y m, theta rad"),
                        "The waypoints, pose_count of them",
                    ),
                ),
                (
                    "final_heading",
                    prop(
                        "boolean",
                        "The last waypoint's theta is the heading to end on",
                    ),
                ),
                (
                    "clearance_m",
                    numbers_prop(
                        "How close the way to each waypoint comes to an obstacle, m (null: none known)",
                    ),
                ),
            ],
        );
        ("mbot.Path", s)
    }
    fn to_json(&self) -> Value {
        let poses: Vec<Value> = self.waypoints().iter().map(|p| nums(p)).collect();
        json!({
            "timestamp": time(self.stamp_ns),
            "stamp_ns": self.stamp_ns,
            "poses": poses,
            "final_heading": self.final_heading_rad().is_some(),
            "clearance_m": nums(self.clearances_m()),
        })
    }
}

impl Recordable for ExplorationStatus {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.ExplorationStatus",
            "The explorer's state and the target it drives to",
            vec![
                ("state", prop("string", "INITIALIZING, EXPLORING_MAP, RETURNING_HOME, COMPLETED_EXPLORATION, FAILED_EXPLORATION, MAP_NOT_TRUSTED (or the number if unknown)")),
                ("frontiers", prop("integer", "Frontiers in the latest map")),
                ("reachable_frontiers", prop("integer", "Frontiers the robot can still drive to")),
                ("too_small_frontiers", prop("integer", "Borders with unknown space below the minimum size")),
                ("inside_clearance_frontiers", prop("integer", "Frontiers within the robot's clearance of a wall")),
                ("unreachable_frontiers", prop("integer", "Frontiers no path reaches")),
                ("seen_from_there_frontiers", prop("integer", "Frontiers reached that showed nothing more")),
                ("timed_out_frontiers", prop("integer", "Frontiers not reached in time, twice")),
                ("targets", prop("integer", "Targets chosen so far")),
                ("target_x_m", prop("number", "Target x, m")),
                ("target_y_m", prop("number", "Target y, m")),
                ("paused", prop("boolean", "Whether exploration is paused")),
            ],
        );
        ("mbot.ExplorationStatus", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "state": self.state().map_or(json!(self.state), |s| json!(s.as_str())),
            "frontiers": self.frontiers, "reachable_frontiers": self.reachable_frontiers,
            "too_small_frontiers": self.too_small_frontiers,
            "inside_clearance_frontiers": self.inside_clearance_frontiers,
            "unreachable_frontiers": self.unreachable_frontiers,
            "seen_from_there_frontiers": self.seen_from_there_frontiers,
            "timed_out_frontiers": self.timed_out_frontiers,
            "targets": self.targets,
            "target_x_m": num(self.target_x_m.into()), "target_y_m": num(self.target_y_m.into()),
            "paused": self.is_paused(),
        })
    }
}

impl Recordable for LocalizationStatus {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.LocalizationStatus",
            "Global localization's state and the particles' spread",
            vec![
                (
                    "state",
                    prop(
                        "string",
                        "SEARCHING, CONVERGED, RELOCALIZING, AMBIGUOUS (or the number if unknown)",
                    ),
                ),
                ("particles", prop("integer", "Particles in the filter")),
                ("spread_m", prop("number", "Spread of the positions, m")),
                ("spread_rad", prop("number", "Spread of the headings, rad")),
                (
                    "mean_log_likelihood",
                    prop("number", "Mean log-likelihood of a beam at the estimate"),
                ),
                (
                    "relocalizations",
                    prop("integer", "Times the localizer started over"),
                ),
                ("beams", prop("integer", "Beams the scan was scored with")),
                (
                    "wall_crossing_fraction",
                    prop("number", "Fraction of beams through a mapped wall"),
                ),
                (
                    "mean_pose",
                    numbers_prop("Weighted mean x m, y m, theta rad"),
                ),
                (
                    "injected",
                    prop("integer", "Particles replaced by random ones"),
                ),
            ],
        );
        ("mbot.LocalizationStatus", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "state": self.state().map_or(json!(self.state), |s| json!(s.as_str())),
            "particles": self.particles,
            "spread_m": num(self.spread_m.into()), "spread_rad": num(self.spread_rad.into()),
            "mean_log_likelihood": num(self.mean_log_likelihood.into()),
            "relocalizations": self.relocalizations, "beams": self.beams,
            "wall_crossing_fraction": num(self.wall_crossing_fraction.into()),
            "mean_pose": nums(&self.mean_pose), "injected": self.injected,
        })
    }
}

impl Recordable for Particles {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.Particles",
            "A subset of the localization's particles",
            vec![
                (
                    "filter_count",
                    prop("integer", "Particles the filter holds in all"),
                ),
                (
                    "particles",
                    array_prop(
                        numbers_prop("x m, y m, theta rad, weight"),
                        "The published particles, particle_count of them",
                    ),
                ),
            ],
        );
        ("mbot.Particles", s)
    }
    fn to_json(&self) -> Value {
        let n = (self.particle_count as usize).min(MAX_PARTICLES);
        let particles: Vec<Value> = self.particles[..n]
            .iter()
            .map(|p| nums(&[p.x_m, p.y_m, p.theta_rad, p.weight]))
            .collect();
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "filter_count": self.filter_count, "particles": particles,
        })
    }
}

impl Recordable for ExecutorStats {
    fn json_schema() -> (&'static str, Value) {
        let int = |d| prop("integer", d);
        let s = schema(
            "mbot.ExecutorStats",
            "One executor's timing over the last reporting window, plus running totals (ns)",
            vec![
                ("executor", prop("string", "The executor's name")),
                (
                    "trigger",
                    prop("string", "fixed_rate, on_message or on_demand"),
                ),
                ("fifo", prop("boolean", "Whether SCHED_FIFO was granted")),
                ("core", int("The CPU the thread is pinned to, or -1")),
                ("actor_count", int("Actors run")),
                ("period_ns", int("Period, 0 if not periodic")),
                ("total_ticks", int("Runs since the start")),
                ("total_missed", int("Missed deadlines since the start")),
                ("total_failures", int("Actor failures since the start")),
                ("total_restarts", int("Actor restarts since the start")),
                ("window_ticks", int("Runs in this window")),
                ("window_ns", int("Length of this window")),
                ("run_p50_ns", int("Run time, median of the window")),
                ("run_p99_ns", int("Run time, 99th percentile of the window")),
                ("run_max_ns", int("Run time, worst of the window")),
                ("late_p50_ns", int("Lateness, median of the window")),
                (
                    "late_p99_ns",
                    int("Lateness, 99th percentile of the window"),
                ),
                ("late_max_ns", int("Lateness, worst of the window")),
                ("late_max_total_ns", int("Lateness, worst since the start")),
                ("run_total_ns", int("Run time summed since the start")),
            ],
        );
        ("mbot.ExecutorStats", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "executor": self.name(),
            "trigger": self.trigger_kind().map_or(json!(self.trigger), |t| json!(t.as_str())),
            "fifo": self.fifo == 1, "core": self.core, "actor_count": self.actor_count,
            "period_ns": self.period_ns, "total_ticks": self.total_ticks,
            "total_missed": self.total_missed, "total_failures": self.total_failures,
            "total_restarts": self.total_restarts, "window_ticks": self.window_ticks,
            "window_ns": self.window_ns, "run_p50_ns": self.run_p50_ns,
            "run_p99_ns": self.run_p99_ns, "run_max_ns": self.run_max_ns,
            "late_p50_ns": self.late_p50_ns, "late_p99_ns": self.late_p99_ns,
            "late_max_ns": self.late_max_ns, "late_max_total_ns": self.late_max_total_ns,
            "run_total_ns": self.run_total_ns,
        })
    }
}

impl Recordable for RuntimeEvent {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.RuntimeEvent",
            "A supervision event: failures, restarts, motor stops, collisions",
            vec![
                ("kind", prop("string", "started, actor_failed, actor_restarted, motors_stopped, stopping, collision (or the number if unknown)")),
                ("executor", prop("string", "The executor it happened in")),
                ("actor", prop("string", "The actor it happened to")),
                ("detail", prop("string", "What happened")),
            ],
        );
        ("mbot.RuntimeEvent", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "kind": RuntimeEventKind::from_wire(self.kind).map_or(json!(self.kind), |k| json!(k.as_str())),
            "executor": read_name(&self.executor), "actor": read_name(&self.actor),
            "detail": read_name(&self.detail),
        })
    }
}

impl Recordable for Command {
    fn json_schema() -> (&'static str, Value) {
        let s =
            schema(
                "mbot.Command",
                "A command to the robot from another process",
                vec![
                (
                    "kind",
                    prop(
                        "string",
                        "stop, explore start, explore stop, localize (or the number if unknown)",
                    ),
                ),
                ("seq", prop("integer", "Chosen by the sender, answered in acks")),
            ],
            );
        ("mbot.Command", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns,
            "kind": self.kind().map_or(json!(self.kind), |k| json!(k.as_str())),
            "seq": self.seq,
        })
    }
}

impl Recordable for CommandAck {
    fn json_schema() -> (&'static str, Value) {
        let s = schema(
            "mbot.CommandAck",
            "A command reader's answer to one command",
            vec![
                ("seq", prop("integer", "The command's seq")),
                (
                    "kind",
                    prop("string", "The command's kind (or the number if unknown)"),
                ),
                (
                    "outcome",
                    prop(
                        "string",
                        "ignored, obeyed, unknown_kind (or the number if unknown)",
                    ),
                ),
                ("actor", prop("string", "The answering actor")),
            ],
        );
        ("mbot.CommandAck", s)
    }
    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns), "stamp_ns": self.stamp_ns, "seq": self.seq,
            "kind": CommandKind::from_wire(self.kind).map_or(json!(self.kind), |k| json!(k.as_str())),
            "outcome": self.outcome().map_or(json!(self.outcome), |o| json!(o.as_str())),
            "actor": self.actor(),
        })
    }
}

#[cfg(test)]
#[path = "own_tests.rs"]
mod tests;
