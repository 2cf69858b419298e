//! Executors in lockstep and on threads: triggers, telemetry and supervision, with test actors.

use mbot_runtime::actor::{Actor, ActorError, ActorRegistry, BuildContext, TickContext};
use mbot_runtime::bus::{Bus, Publisher, Subscriber, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::executor::threaded::{ThreadedConfig, ThreadedRun};
use mbot_runtime::executor::{ExecutorError, RunContext};
use mbot_runtime::msg::{Pose2D, RuntimeEventKind, Twist};
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::shutdown::StopToken;
use mbot_runtime::{topics, RobotConfig, Schedule};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Publishes a pose every tick (the trigger of the on-message executor).
struct Source(Publisher<Pose2D>);
impl Actor for Source {
    fn name(&self) -> &str {
        "source"
    }
    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        self.0.publish(&Pose2D {
            stamp_ns: ctx.now_ns(),
            x_m: ctx.tick as f64,
            ..Default::default()
        })?;
        Ok(())
    }
}

/// Counts its runs in a twist it publishes (so a test can read the count off a topic).
struct Counter {
    name: &'static str,
    runs: u64,
    input: Subscriber<Pose2D>,
    out: Publisher<Twist>,
}
impl Actor for Counter {
    fn name(&self) -> &str {
        self.name
    }
    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        while self.input.receive()?.is_some() {}
        self.runs += 1;
        self.out.publish(&Twist {
            stamp_ns: ctx.now_ns(),
            v_mps: self.runs as f32,
            w_radps: 0.0,
        })?;
        Ok(())
    }
}

/// Fails on its 3rd tick (an error, or a panic with `panics = true`), counting its starts.
struct Flaky {
    ticks: u64,
    panics: bool,
    starts: Arc<AtomicU64>,
}
impl Actor for Flaky {
    fn name(&self) -> &str {
        "flaky"
    }
    fn start(&mut self, _: &TickContext) -> Result<(), ActorError> {
        self.starts.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }
    fn tick(&mut self, _: &TickContext) -> Result<(), ActorError> {
        self.ticks += 1;
        if self.ticks == 3 {
            if self.panics {
                panic!("flaky panicked on purpose");
            }
            return Err(ActorError::Failed("flaky failed on purpose".into()));
        }
        Ok(())
    }
}

static FLAKY_STARTS: std::sync::OnceLock<Arc<AtomicU64>> = std::sync::OnceLock::new();

fn registry() -> ActorRegistry {
    let mut r = ActorRegistry::default();
    r.register("source", |ctx: &mut BuildContext| {
        Ok(Box::new(Source(ctx.bus.publisher(topics::POSE)?)))
    });
    r.register("counter", |ctx: &mut BuildContext| {
        Ok(Box::new(Counter {
            name: "counter",
            runs: 0,
            input: ctx.bus.subscriber(topics::POSE)?,
            out: ctx.bus.publisher(topics::CMD_VEL)?,
        }))
    });
    r.register("on_request", |ctx: &mut BuildContext| {
        Ok(Box::new(Counter {
            name: "on_request",
            runs: 0,
            input: ctx.bus.subscriber(topics::GOAL)?,
            out: ctx.bus.publisher(REQUEST_COUNT)?,
        }))
    });
    r.register("broken", |_: &mut BuildContext| {
        Err(ActorError::Failed("broken on purpose".into()))
    });
    r.register("flaky", |ctx: &mut BuildContext| {
        let panics = ctx
            .params
            .get("panics")
            .and_then(|v| v.as_bool())
            .unwrap_or(false);
        let starts = FLAKY_STARTS.get_or_init(Default::default).clone();
        Ok(Box::new(Flaky {
            ticks: 0,
            panics,
            starts,
        }))
    });
    r
}

/// Where the on-demand counter reports its runs.
const REQUEST_COUNT: mbot_runtime::Topic<Twist> =
    mbot_runtime::Topic::new("test_requests", mbot_runtime::topic::Qos::STREAM);

fn schedule(text: &str) -> Schedule {
    Schedule::parse(Path::new("test.toml"), text, &registry()).unwrap()
}

fn robot(tag: &str) -> RobotConfig {
    RobotConfig::with_name(&format!("x{}-{tag}", std::process::id()))
}

const CHAIN: &str = r#"
name = "chain"
[[executor]]
name = "control"
trigger = { fixed_rate = { rate_hz = 50.0 } }
actors = ["source"]
[[executor]]
name = "watch"
trigger = { on_message = { topic = "pose" } }
actors = ["counter"]
[[executor]]
name = "planner"
trigger = "on_demand"
actors = ["on_request"]
"#;

#[test]
fn lockstep_runs_fixed_rate_on_time_and_message_and_demand_executors_when_due() {
    let schedule = schedule(CHAIN);
    let robot = robot("lockstep");
    let registry = registry();
    let clock = SimClock::new(0);
    let run = RunContext {
        schedule: &schedule,
        robot: &robot,
        registry: &registry,
        clock: Clock::Simulated(clock.clone()),
        safety: MotorSafety::new(),
        seed: 1,
    };
    let bus = Bus::new(Transport::Local, &robot.name, "test").unwrap();
    let counts = bus.subscriber(topics::CMD_VEL).unwrap();
    let requests = bus.subscriber(REQUEST_COUNT).unwrap();
    let requester = bus.requester("planner").unwrap();
    let mut lockstep = Lockstep::start(&run, &bus).unwrap();
    lockstep.run_until(1_000_000_000).unwrap();
    assert_eq!(clock.now_ns(), 1_000_000_000);
    // 50 Hz for 1 s: 50 runs, and the on-message executor ran after each one.
    assert_eq!(counts.latest().unwrap().map(|t| t.v_mps), Some(50.0));
    assert!(
        requests.latest().unwrap().is_none(),
        "nobody asked the planner"
    );
    // Two requests before the next tick coalesce into one run.
    requester.request().unwrap();
    requester.request().unwrap();
    lockstep.step().unwrap();
    assert_eq!(requests.latest().unwrap().map(|t| t.v_mps), Some(1.0));
    let totals = lockstep.stop();
    assert_eq!(
        totals.iter().map(|t| t.total_ticks).collect::<Vec<_>>(),
        vec![51, 51, 1]
    );
}

fn flaky_schedule(policy: &str, panics: bool) -> Schedule {
    schedule(&format!(
        r#"
name = "flaky"
[[executor]]
name = "control"
trigger = {{ fixed_rate = {{ rate_hz = 100.0 }} }}
on_failure = "{policy}"
max_restarts = 1
actors = ["flaky"]
[params.flaky]
panics = {panics}
"#
    ))
}

fn run_flaky(
    tag: &str,
    policy: &str,
    panics: bool,
) -> (
    Result<(), ExecutorError>,
    MotorSafety,
    Arc<AtomicU64>,
    Vec<RuntimeEventKind>,
) {
    let schedule = flaky_schedule(policy, panics);
    let robot = robot(tag);
    let registry = registry();
    let safety = MotorSafety::new();
    let stops = Arc::new(AtomicU64::new(0));
    let s = stops.clone();
    safety.register_stopper(move || {
        s.fetch_add(1, Ordering::SeqCst);
    });
    let run = RunContext {
        schedule: &schedule,
        robot: &robot,
        registry: &registry,
        clock: Clock::Simulated(SimClock::new(0)),
        safety: safety.clone(),
        seed: 1,
    };
    let bus = Bus::new(Transport::Local, &robot.name, "test").unwrap();
    let events = bus.subscriber(topics::EVENTS).unwrap();
    let mut lockstep = Lockstep::start(&run, &bus).unwrap();
    let result = lockstep.run_until(100_000_000);
    let mut kinds = Vec::new();
    while let Some(e) = events.receive().unwrap() {
        kinds.push(RuntimeEventKind::from_wire(e.kind).unwrap());
    }
    (result, safety, stops, kinds)
}

#[test]
fn a_failing_actor_stops_the_motors_first_then_is_restarted() {
    let (result, safety, stops, kinds) = run_flaky("restart", "restart", false);
    result.unwrap();
    assert_eq!(stops.load(Ordering::SeqCst), 1, "the stopper ran once");
    assert!(!safety.is_engaged(), "released after a successful restart");
    let failed = kinds
        .iter()
        .position(|k| *k == RuntimeEventKind::ActorFailed)
        .unwrap();
    assert_eq!(kinds[failed + 1], RuntimeEventKind::MotorsStopped);
    assert_eq!(kinds[failed + 2], RuntimeEventKind::ActorRestarted);
}

#[test]
fn a_panicking_actor_is_contained_and_stop_daemon_policy_stops_the_run() {
    let (result, safety, stops, kinds) = run_flaky("panic", "stop_daemon", true);
    match result {
        Err(ExecutorError::GaveUp { actor, reason, .. }) => {
            assert_eq!(actor, "flaky");
            assert!(reason.contains("panicked on purpose"), "{reason}");
        }
        other => panic!("expected the run to give up, got {other:?}"),
    }
    assert!(
        safety.is_engaged(),
        "motors stay stopped when the daemon stops"
    );
    assert_eq!(stops.load(Ordering::SeqCst), 1);
    assert!(kinds.contains(&RuntimeEventKind::MotorsStopped));
}

#[test]
fn threaded_executors_tick_on_time_wake_on_messages_and_publish_stats() {
    let schedule =
        schedule(&CHAIN.replace("name = \"chain\"", "name = \"chain\"\nstats_period_s = 0.2"));
    let robot = robot("threaded");
    let bus = Bus::new(Transport::Ipc, &robot.name, "test").unwrap();
    let stats = bus.subscriber(topics::EXECUTOR_STATS).unwrap();
    let config = ThreadedConfig {
        schedule,
        robot,
        registry: registry(),
        safety: MotorSafety::new(),
        seed: 1,
        transport: Transport::Ipc,
    };
    let run = ThreadedRun::start(config, StopToken::new()).unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    // Read while the publishers live: a subscriber loses what a dropped publisher sent.
    let mut names = std::collections::BTreeSet::new();
    while let Some(s) = stats.receive().unwrap() {
        assert!(s.window_ns > 0);
        names.insert(s.name().to_string());
    }
    let report = run.stop_and_join();
    assert!(report.failure.is_none(), "{:?}", report.failure);
    let by_name = |n: &str| report.executors.iter().find(|e| e.name() == n).unwrap();
    let control = by_name("control");
    // About 50 ticks in 1 s; a loaded machine may lose some (stalls), never gain.
    assert!(
        (10..=52).contains(&control.total_ticks),
        "control ran {} times",
        control.total_ticks
    );
    // The on-message executor ran once per pose, give or take the one in flight at stop.
    let watch = by_name("watch");
    assert!(
        watch.total_ticks + 2 >= control.total_ticks && watch.total_ticks <= control.total_ticks,
        "{} vs {}",
        watch.total_ticks,
        control.total_ticks
    );
    assert_eq!(by_name("planner").total_ticks, 0);
    assert_eq!(
        names.into_iter().collect::<Vec<_>>(),
        vec!["control", "planner", "watch"]
    );
}

/// CHAIN with its on-message executor woken by `topic` instead of the pose.
fn chain_on(topic: &str) -> String {
    CHAIN.replace("topic = \"pose\"", &format!("topic = \"{topic}\""))
}

fn threaded(schedule: Schedule, tag: &str) -> Result<ThreadedRun, ExecutorError> {
    let config = ThreadedConfig {
        schedule,
        robot: robot(tag),
        registry: registry(),
        safety: MotorSafety::new(),
        seed: 1,
        transport: Transport::Local,
    };
    ThreadedRun::start(config, StopToken::new())
}

#[test]
fn an_on_message_executor_on_a_topic_no_actor_publishes_is_refused_when_built() {
    // Odometry: a topic actors publish, but none of this schedule's does.
    let text = chain_on("odometry");
    let line = text.lines().position(|l| l.contains("on_message")).unwrap() + 1;
    let check = |err: ExecutorError| {
        let ExecutorError::NeverWoken {
            line: at,
            executor,
            topic,
            ..
        } = &err
        else {
            panic!("expected NeverWoken, got {err:?}");
        };
        assert_eq!(
            (*at, executor.as_str(), topic.as_str()),
            (Some(line), "watch", "odometry")
        );
        let message = err.to_string();
        assert!(
            message.starts_with(&format!(
                "test.toml:{line}: executor 'watch' is woken by topic 'odometry'"
            )),
            "{message}"
        );
    };
    let schedule = schedule(&text);
    let robot = robot("deaf-lockstep");
    let registry = registry();
    let built = Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 1);
    check(built.err().expect("refused in lockstep"));
    check(
        threaded(schedule, "deaf-threaded")
            .err()
            .expect("refused on threads"),
    );
}

#[test]
fn an_on_message_executor_on_an_external_input_is_accepted_and_woken_from_outside() {
    // The goal comes from operators and monitors: no actor of the schedule need publish it.
    let schedule = schedule(&chain_on("goal"));
    let robot = robot("external");
    let registry = registry();
    let (bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 1).unwrap();
    let counts = bus.subscriber(topics::CMD_VEL).unwrap();
    lockstep.run_until(100_000_000).unwrap();
    assert!(counts.latest().unwrap().is_none(), "no goal yet");
    // Kept until read: a subscriber loses what a dropped publisher sent.
    let goals = bus.publisher(topics::GOAL).unwrap();
    goals.publish(&Pose2D::default()).unwrap();
    lockstep.step().unwrap();
    assert_eq!(counts.latest().unwrap().map(|t| t.v_mps), Some(1.0));
    lockstep.stop();
    threaded(schedule, "external-threaded")
        .unwrap()
        .stop_and_join();

    // Odometry that another process publishes, as the schedule says.
    let listed = chain_on("odometry").replace(
        "name = \"chain\"",
        "name = \"chain\"\nexternal_inputs = [\"odometry\"]",
    );
    let listed = self::schedule(&listed);
    Lockstep::start_local(&listed, &robot, &registry, MotorSafety::new(), 1)
        .unwrap()
        .1
        .stop();
}

#[test]
fn a_threaded_start_that_fails_ends_the_executors_it_already_built() {
    let text = format!(
        "{CHAIN}[[executor]]\nname = \"last\"\ntrigger = \"on_demand\"\nactors = [\"broken\"]\n"
    );
    // Before the fix, the executors built before the broken one waited forever to begin,
    // and so did the start.
    match threaded(schedule(&text), "broken") {
        Err(ExecutorError::Build { executor, .. }) => assert_eq!(executor, "last"),
        other => panic!("expected a build error, got {:?}", other.err()),
    }
}
