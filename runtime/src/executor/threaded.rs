//! Real time: each executor on its own thread, woken by its trigger.

use super::{check_triggers, Executor, ExecutorError, RunContext, RunOutcome};
use crate::actor::ActorRegistry;
use crate::bus::{AnySubscriber, Bus, Listener, Transport};
use crate::clock::{monotonic_ns, sleep_until_ns, Clock, Deadlines};
use crate::config::RobotConfig;
use crate::msg::ExecutorStats;
use crate::rt;
use crate::safety::MotorSafety;
use crate::schedule::{Schedule, TriggerSpec};
use crate::shutdown::StopToken;
use crate::topic::topics;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Longest an event-woken executor sleeps before it checks for a stop and publishes stats.
const MAX_IDLE_WAIT: Duration = Duration::from_millis(100);

/// How a threaded run ended, per executor.
#[derive(Debug)]
pub struct ThreadedReport {
    pub executors: Vec<ExecutorStats>,
    /// Set when a failure policy stopped the run.
    pub failure: Option<ExecutorError>,
}

/// The executors of a schedule running on their threads.
pub struct ThreadedRun {
    handles: Vec<(String, JoinHandle<Result<ExecutorStats, ExecutorError>>)>,
    stop: StopToken,
}

/// Owned inputs of every executor thread.
#[derive(Clone)]
pub struct ThreadedConfig {
    pub schedule: Schedule,
    pub robot: RobotConfig,
    pub registry: ActorRegistry,
    pub safety: MotorSafety,
    pub seed: u64,
    pub transport: Transport,
}

impl ThreadedRun {
    /// Starts every executor; returns once all are built and started, or the first error.
    ///
    /// No executor begins its loop before every one is built: opening services maps and
    /// locks shared memory, which would otherwise stall an executor that already runs. An
    /// on-message executor that nothing would wake is refused
    /// ([`ExecutorError::NeverWoken`]) before any begins.
    pub fn start(config: ThreadedConfig, stop: StopToken) -> Result<Self, ExecutorError> {
        let mut run = ThreadedRun {
            handles: Vec::new(),
            stop: stop.clone(),
        };
        let mut go_senders = Vec::new();
        let mut published = Vec::new();
        for spec in &config.schedule.executors {
            let (ready_tx, ready_rx) = mpsc::channel();
            let (go_tx, go_rx) = mpsc::channel::<()>();
            go_senders.push(go_tx);
            let config = config.clone();
            let name = spec.name.clone();
            let stop = stop.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("exec-{name}"))
                .spawn(move || executor_thread(&config, &name, stop, ready_tx, go_rx));
            let handle = match spawned {
                Ok(handle) => handle,
                Err(source) => {
                    run.abandon(go_senders);
                    return Err(ExecutorError::Spawn {
                        executor: spec.name.clone(),
                        source,
                    });
                }
            };
            run.handles.push((spec.name.clone(), handle));
            match ready_rx.recv() {
                Ok(Ok(topics)) => published.extend(topics),
                Ok(Err(e)) => {
                    run.abandon(go_senders);
                    return Err(e);
                }
                Err(_) => {
                    // The thread ended before saying it was ready: join() carries its error.
                    let report = run.abandon(go_senders);
                    return Err(report.failure.unwrap_or_else(|| ExecutorError::GaveUp {
                        executor: spec.name.clone(),
                        actor: String::new(),
                        reason: "thread ended during start".into(),
                    }));
                }
            }
        }
        if let Err(e) = check_triggers(&config.schedule, &published) {
            run.abandon(go_senders);
            return Err(e);
        }
        for go in go_senders {
            // A thread that already ended has dropped its receiver; join() reports it.
            let _ = go.send(());
        }
        Ok(run)
    }

    /// Ends a start that failed. The threads already built wait on `go_senders` to begin:
    /// the stop comes first, so that dropping them wakes the threads into a loop that ends
    /// at once, not into a run; and it comes before the join, which would otherwise wait
    /// forever.
    fn abandon(self, go_senders: Vec<mpsc::Sender<()>>) -> ThreadedReport {
        self.stop.stop();
        drop(go_senders);
        self.stop_and_join()
    }

    /// Whether any executor thread has ended (by failure or stop).
    pub fn any_finished(&self) -> bool {
        self.handles.iter().any(|(_, h)| h.is_finished())
    }

    /// Stops every executor and waits for its thread.
    pub fn stop_and_join(self) -> ThreadedReport {
        self.stop.stop();
        let mut report = ThreadedReport {
            executors: Vec::new(),
            failure: None,
        };
        for (name, handle) in self.handles {
            match handle.join() {
                Ok(Ok(stats)) => report.executors.push(stats),
                Ok(Err(e)) => {
                    report.failure.get_or_insert(e);
                }
                Err(_) => {
                    report.failure.get_or_insert(ExecutorError::GaveUp {
                        executor: name,
                        actor: String::new(),
                        reason: "executor thread panicked".into(),
                    });
                }
            }
        }
        report
    }
}

enum Wake {
    Rate {
        period_ns: u64,
    },
    Message {
        listener: Listener,
        probe: Box<dyn AnySubscriber>,
    },
    Demand {
        listener: Listener,
    },
}

fn executor_thread(
    config: &ThreadedConfig,
    name: &str,
    stop: StopToken,
    ready: mpsc::Sender<Result<Vec<&'static str>, ExecutorError>>,
    go: mpsc::Receiver<()>,
) -> Result<ExecutorStats, ExecutorError> {
    let spec = config
        .schedule
        .executor(name)
        .expect("executor exists in its own schedule");
    let granted =
        rt::apply_to_current_thread(&format!("executor '{name}'"), spec.priority, spec.core);
    let setup = || -> Result<(Executor, Wake, Bus), ExecutorError> {
        let bus_err = |source| ExecutorError::Bus {
            executor: name.to_string(),
            source,
        };
        let bus = Bus::new(config.transport, &config.robot.name, name).map_err(bus_err)?;
        let run = RunContext {
            schedule: &config.schedule,
            robot: &config.robot,
            registry: &config.registry,
            clock: Clock::Monotonic,
            safety: config.safety.clone(),
            seed: config.seed,
        };
        let mut exec = Executor::build(spec, &run, &bus)?;
        exec.set_rt(granted.fifo, granted.core);
        let wake = match &spec.trigger {
            TriggerSpec::FixedRate { .. } => Wake::Rate {
                period_ns: spec.trigger.period_ns(),
            },
            TriggerSpec::OnMessage { topic } => {
                let info = topics::find(topic).expect("schedule validation checked the topic");
                let probe = (info.open)(&bus).map_err(bus_err)?;
                let listener = (info.open_listener)(&bus).map_err(bus_err)?;
                Wake::Message { listener, probe }
            }
            TriggerSpec::OnDemand => Wake::Demand {
                listener: bus.request_listener(name).map_err(bus_err)?,
            },
        };
        exec.start()?;
        Ok((exec, wake, bus))
    };
    let (mut exec, wake, _bus) = match setup() {
        Ok(parts) => {
            let _ = ready.send(Ok(parts.0.publishes().to_vec()));
            parts
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return Err(ExecutorError::GaveUp {
                executor: name.to_string(),
                actor: String::new(),
                reason: "setup failed".into(),
            });
        }
    };
    // Dropped sender: the run was abandoned during start; the stop token says so too.
    let _ = go.recv();
    let outcome = match wake {
        Wake::Rate { period_ns } => run_fixed_rate(&mut exec, period_ns, &stop),
        Wake::Message {
            listener,
            mut probe,
        } => run_woken(&mut exec, &listener, Some(probe.as_mut()), &stop),
        Wake::Demand { listener } => run_woken(&mut exec, &listener, None, &stop),
    };
    exec.stop();
    exec.publish_stats_now(monotonic_ns());
    match outcome {
        RunOutcome::Continue => Ok(exec.totals()),
        RunOutcome::StopDaemon { actor, reason } => {
            stop.stop();
            Err(ExecutorError::GaveUp {
                executor: name.to_string(),
                actor,
                reason,
            })
        }
    }
}

/// Sleeps to absolute deadlines; a run that overruns skips the deadlines it missed.
fn run_fixed_rate(exec: &mut Executor, period_ns: u64, stop: &StopToken) -> RunOutcome {
    let mut deadlines = Deadlines::after(monotonic_ns(), period_ns);
    while !stop.is_stopped() {
        let deadline = deadlines.next_ns();
        sleep_until_ns(deadline);
        let woke = monotonic_ns();
        let outcome = exec.run(deadline, woke.saturating_sub(deadline));
        let end = monotonic_ns();
        exec.publish_stats_if_due(end);
        if outcome != RunOutcome::Continue {
            return outcome;
        }
        let missed = deadlines.advance(end);
        if missed > 0 {
            exec.record_missed(missed);
        }
    }
    RunOutcome::Continue
}

/// Sleeps in the kernel until notified; lateness is measured from the trigger sample's stamp.
fn run_woken(
    exec: &mut Executor,
    listener: &Listener,
    mut probe: Option<&mut dyn AnySubscriber>,
    stop: &StopToken,
) -> RunOutcome {
    let mut next_stats = exec.publish_stats_if_due(monotonic_ns());
    while !stop.is_stopped() {
        let now = monotonic_ns();
        let wait = Duration::from_nanos(next_stats.saturating_sub(now)).min(MAX_IDLE_WAIT);
        let notified = match listener.wait(wait) {
            Ok(n) => n,
            Err(e) => {
                return RunOutcome::StopDaemon {
                    actor: String::new(),
                    reason: e.to_string(),
                };
            }
        };
        let woke = monotonic_ns();
        if notified > 0 {
            let stamp = probe
                .as_mut()
                .and_then(|p| p.latest_stamp_ns().ok().flatten());
            let late = stamp.map_or(0, |s| woke.saturating_sub(s));
            let outcome = exec.run(woke, late);
            if outcome != RunOutcome::Continue {
                return outcome;
            }
        }
        next_stats = exec.publish_stats_if_due(monotonic_ns());
    }
    RunOutcome::Continue
}
