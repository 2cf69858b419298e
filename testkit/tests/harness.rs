//! The harness itself, on a toy actor whose outputs report what it was given.

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::msg::{EncoderTicks, Twist, WheelSpeeds};
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, ActorRegistry, Publisher, RobotConfig, Schedule, Subscriber};
use mbot_testkit::{Harness, HarnessError};
use serde::Deserialize;
use std::path::Path;

/// Scales each encoder reading's left delta by `gain` onto `wheel_speeds` (with the tick's
/// number times 1000 plus its period in ms), and marks its start and stop on `cmd_vel`. A negative delta fails.
struct Toy {
    gain: f64,
    wheelbase_m: f64,
    seed: u64,
    encoders: Subscriber<EncoderTicks>,
    out: Publisher<WheelSpeeds>,
    lifecycle: Publisher<Twist>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ToyParams {
    gain: f64,
}

impl Validate for ToyParams {
    fn validate(&self) -> Result<(), Invalid> {
        mbot_runtime::config::check::finite("gain", self.gain)
    }
}

fn build_toy(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: ToyParams = ctx.params()?;
    Ok(Box::new(Toy {
        gain: p.gain,
        wheelbase_m: ctx.robot.geometry.wheelbase_m,
        seed: ctx.seed_for("toy"),
        encoders: ctx.bus.subscriber(topics::ENCODERS)?,
        out: ctx.bus.publisher(topics::WHEEL_SPEEDS)?,
        lifecycle: ctx.bus.publisher(topics::CMD_VEL)?,
    }))
}

impl Actor for Toy {
    fn name(&self) -> &str {
        "toy"
    }

    fn start(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        self.lifecycle.publish(&Twist {
            stamp_ns: ctx.now_ns(),
            v_mps: 1.0,
            w_radps: self.wheelbase_m as f32,
        })?;
        Ok(())
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let Some(e) = self.encoders.latest()? else {
            return Ok(());
        };
        if e.left_delta < 0 {
            return Err(ActorError::Failed("negative delta".into()));
        }
        self.out.publish(&WheelSpeeds {
            stamp_ns: ctx.scheduled_ns,
            left_mps: (f64::from(e.left_delta) * self.gain) as f32,
            right_mps: (ctx.tick * 1000 + ctx.period_ns / 1_000_000) as f32,
        })?;
        Ok(())
    }

    fn stop(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        self.lifecycle.publish(&Twist {
            stamp_ns: ctx.now_ns(),
            v_mps: -1.0,
            w_radps: (self.seed % 1000) as f32,
        })?;
        Ok(())
    }
}

fn encoders(left_delta: i32) -> EncoderTicks {
    EncoderTicks {
        left_delta,
        ..EncoderTicks::default()
    }
}

#[test]
fn a_tick_advances_the_clock_by_the_period_and_reaches_the_actor_with_its_inputs() {
    let mut h = Harness::builder("toy", build_toy)
        .params("gain = 0.5")
        .rate_hz(25.0)
        .start_at_ns(1_000)
        .start()
        .unwrap();
    h.watch(topics::WHEEL_SPEEDS).unwrap();
    // No input: no output, but the tick still counts.
    h.tick().unwrap();
    assert!(h.latest(topics::WHEEL_SPEEDS).unwrap().is_none());
    h.publish(topics::ENCODERS, &encoders(8)).unwrap();
    h.tick().unwrap();
    let out = *h.latest(topics::WHEEL_SPEEDS).unwrap().unwrap();
    // The second run (tick 1) of a 25 Hz executor: 40 ms per period.
    assert_eq!(out.stamp_ns, 1_000 + 2 * 40_000_000);
    assert_eq!(out.left_mps, 4.0);
    assert_eq!(out.right_mps, 1040.0);
    assert_eq!((h.now_ns(), h.tick_count()), (80_001_000, 2));
    // Read once: nothing is left.
    assert!(h.latest(topics::WHEEL_SPEEDS).unwrap().is_none());
}

#[test]
fn an_on_message_executor_has_no_period_and_only_advance_moves_its_clock() {
    let mut h = Harness::builder("toy", build_toy)
        .params("gain = 1.0")
        .on_message("encoders")
        .start()
        .unwrap();
    h.watch(topics::WHEEL_SPEEDS).unwrap();
    h.advance_ns(5_000);
    h.publish(topics::ENCODERS, &encoders(3)).unwrap();
    h.tick().unwrap();
    let out = *h.latest(topics::WHEEL_SPEEDS).unwrap().unwrap();
    assert_eq!(
        (out.stamp_ns, out.left_mps, out.right_mps),
        (5_000, 3.0, 0.0)
    );
    assert_eq!(h.period_ns(), 0);
}

#[test]
fn start_and_stop_run_the_lifecycle_and_a_stopped_actor_is_not_ticked() {
    let mut h = Harness::builder("toy", build_toy)
        .params("gain = 1.0")
        .seed(7)
        .build()
        .unwrap();
    h.watch(topics::CMD_VEL).unwrap();
    assert!(matches!(h.tick(), Err(HarnessError::NotRunning)));
    h.start().unwrap();
    assert!(matches!(h.start(), Err(HarnessError::AlreadyRunning)));
    h.ticks(3).unwrap();
    h.stop().unwrap();
    let marks: Vec<_> = h
        .received(topics::CMD_VEL)
        .unwrap()
        .iter()
        .map(|t| (t.stamp_ns, t.v_mps))
        .collect();
    assert_eq!(marks, [(0, 1.0), (60_000_000, -1.0)]);
    assert!(matches!(h.tick(), Err(HarnessError::NotRunning)));
    // Started again, as supervision restarts an actor.
    h.start().unwrap();
    h.tick().unwrap();
    assert_eq!(h.tick_count(), 4);
}

#[test]
fn the_seed_reaches_the_actor_as_the_executor_passes_it() {
    let stop_mark = |seed: u64| {
        let mut h = Harness::builder("toy", build_toy)
            .params("gain = 1.0")
            .seed(seed)
            .start()
            .unwrap();
        h.watch(topics::CMD_VEL).unwrap();
        h.stop().unwrap();
        h.latest(topics::CMD_VEL).unwrap().unwrap().w_radps
    };
    assert_eq!(stop_mark(3), stop_mark(3));
    assert_ne!(stop_mark(3), stop_mark(4));
}

#[test]
fn an_actor_failure_names_the_actor_and_the_tick() {
    let mut h = Harness::builder("toy", build_toy)
        .params("gain = 1.0")
        .start()
        .unwrap();
    h.tick().unwrap();
    h.publish(topics::ENCODERS, &encoders(-1)).unwrap();
    let err = h.tick().unwrap_err();
    assert!(matches!(err, HarnessError::Tick { tick: 1, .. }), "{err}");
    assert!(matches!(err.actor_error(), Some(ActorError::Failed(m)) if m == "negative delta"));
}

#[test]
fn a_robot_config_from_toml_reaches_the_actor() {
    let mut h = Harness::builder("toy", build_toy)
        .params("gain = 1.0")
        .robot_toml("name = \"m\"\n[geometry]\nwheelbase_m = 0.25\n")
        .build()
        .unwrap();
    h.watch(topics::CMD_VEL).unwrap();
    h.start().unwrap();
    assert_eq!(h.latest(topics::CMD_VEL).unwrap().unwrap().w_radps, 0.25);
    assert_eq!(h.robot().name, "m");
    // A bad config is refused as `--robot` refuses it, naming the key.
    let err = Harness::builder("toy", build_toy)
        .robot_toml("name = \"m\"\n[geometry]\nwheelbase_m = -1.0\n")
        .build()
        .err()
        .unwrap();
    assert!(matches!(&err, HarnessError::Robot(e) if e.key() == Some("geometry.wheelbase_m")));
}

/// A refusal without its `file.toml:line: ` part.
fn without_location(refusal: &str) -> String {
    let Some(at) = refusal.find(".toml") else {
        return refusal.to_string();
    };
    let start = refusal[..at].rfind(' ').map_or(0, |i| i + 1);
    let end = at + refusal[at..].find(": ").map_or(0, |i| i + 2);
    format!("{}{}", &refusal[..start], &refusal[end..])
}

/// What a daemon says of the toy's parameters in a real schedule.
fn schedule_refusal(params: &str) -> String {
    let text = format!(
        "name = \"s\"\n[[executor]]\nname = \"e\"\ntrigger = {{ fixed_rate = {{ rate_hz = 50.0 }} }}\nactors = [\"toy\"]\n[params.toy]\n{params}\n"
    );
    let mut registry = ActorRegistry::default();
    registry.register("toy", build_toy);
    let schedule = Schedule::parse(Path::new("s.toml"), &text, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("refusal-{}", std::process::id()));
    let Err(err) = Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 0)
    else {
        panic!("the schedule's parameters were accepted");
    };
    match err {
        mbot_runtime::executor::ExecutorError::Build { error, .. } => error.to_string(),
        other => panic!("{other}"),
    }
}

#[test]
fn unknown_and_missing_params_are_refused_as_a_schedule_refuses_them() {
    for params in ["gain = 1.0\ngian = 2.0", "", "gain = \"high\""] {
        let err = Harness::builder("toy", build_toy)
            .params(params)
            .build()
            .err()
            .unwrap();
        let Some(source @ ActorError::Params { .. }) = err.actor_error() else {
            panic!("{err}");
        };
        // Each names its own file and line; what they say of the parameters is the same.
        assert_eq!(
            without_location(&source.to_string()),
            without_location(&schedule_refusal(params)),
            "{params}"
        );
    }
    let err = Harness::builder("toy", build_toy)
        .params("gain = ")
        .build()
        .err()
        .unwrap();
    assert!(matches!(&err, HarnessError::Params { source, .. } if source.line() == Some(1)));
}

#[test]
fn a_trigger_topic_is_checked_as_in_a_schedule() {
    let err = Harness::builder("toy", build_toy)
        .params("gain = 1.0")
        .on_message("encodres")
        .build()
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("unknown topic 'encodres'"),
        "{err}"
    );
}

#[test]
fn harnesses_side_by_side_do_not_share_topics() {
    let start = || {
        let mut h = Harness::builder("toy", build_toy)
            .params("gain = 1.0")
            .start()
            .unwrap();
        h.watch(topics::WHEEL_SPEEDS).unwrap();
        h
    };
    let (mut a, mut b) = (start(), start());
    a.publish(topics::ENCODERS, &encoders(5)).unwrap();
    a.tick().unwrap();
    b.tick().unwrap();
    assert_eq!(a.received(topics::WHEEL_SPEEDS).unwrap().len(), 1);
    assert!(b.received(topics::WHEEL_SPEEDS).unwrap().is_empty());
    assert_ne!(a.bus().robot(), b.bus().robot());
}

#[test]
fn reading_a_topic_not_watched_is_an_error_not_silence() {
    let mut h = Harness::builder("toy", build_toy)
        .params("gain = 1.0")
        .start()
        .unwrap();
    h.publish(topics::ENCODERS, &encoders(5)).unwrap();
    h.tick().unwrap();
    assert!(matches!(
        h.latest(topics::WHEEL_SPEEDS),
        Err(HarnessError::NotWatched("wheel_speeds"))
    ));
}

/// Counts its ticks into a counter the executor's actors share; the kind `report` publishes
/// the count it sees instead.
struct Counter {
    shared: std::rc::Rc<std::cell::Cell<u32>>,
    report: Option<Publisher<WheelSpeeds>>,
}

fn build_counter(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let shared = ctx.resources.get_or_try_insert("count", || {
        Ok::<_, ActorError>(std::rc::Rc::new(std::cell::Cell::new(0)))
    })?;
    let report = match ctx.actor {
        "report" => Some(ctx.bus.publisher(topics::WHEEL_SPEEDS)?),
        _ => None,
    };
    Ok(Box::new(Counter { shared, report }))
}

impl Actor for Counter {
    fn name(&self) -> &str {
        if self.report.is_some() {
            "report"
        } else {
            "count"
        }
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        match &self.report {
            None => self.shared.set(self.shared.get() + 1),
            Some(out) => out.publish(&WheelSpeeds {
                stamp_ns: ctx.scheduled_ns,
                left_mps: self.shared.get() as f32,
                right_mps: 0.0,
            })?,
        }
        Ok(())
    }
}

#[test]
fn actors_of_one_executor_tick_in_order_and_share_its_resources() {
    let mut h = Harness::builder("count", build_counter)
        .actor("report", build_counter)
        .start()
        .unwrap();
    h.watch(topics::WHEEL_SPEEDS).unwrap();
    h.ticks(2).unwrap();
    let seen: Vec<f32> = h
        .received(topics::WHEEL_SPEEDS)
        .unwrap()
        .iter()
        .map(|s| s.left_mps)
        .collect();
    // `report` runs after `count` in the same tick, on the same counter.
    assert_eq!(seen, [1.0, 2.0]);
}
