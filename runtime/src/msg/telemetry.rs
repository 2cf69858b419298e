//! What the runtime says about itself.

use super::{assert_no_padding, describe_fmt, read_name, Message};
use iceoryx2::prelude::ZeroCopySend;

/// How an executor is woken (stored as `u32` on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum TriggerKind {
    FixedRate = 0,
    OnMessage = 1,
    OnDemand = 2,
}

impl TriggerKind {
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::FixedRate),
            1 => Some(Self::OnMessage),
            2 => Some(Self::OnDemand),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Self::FixedRate => "fixed_rate",
            Self::OnMessage => "on_message",
            Self::OnDemand => "on_demand",
        }
    }
}

/// One executor's timing over the last reporting window, plus running totals.
///
/// Lateness is wake-up time minus deadline (fixed rate) or minus the trigger's publish time
/// (on message); run time is the time the whole actor list took.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::ExecutorStats")]
pub struct ExecutorStats {
    pub stamp_ns: u64,
    pub name: [u8; 32],
    pub trigger: u32,
    /// 1 when SCHED_FIFO was granted.
    pub fifo: u32,
    /// The CPU the thread is pinned to, or -1.
    pub core: i32,
    pub actor_count: u32,
    pub period_ns: u64,
    pub total_ticks: u64,
    pub total_missed: u64,
    pub total_failures: u64,
    pub total_restarts: u64,
    pub window_ticks: u64,
    pub window_ns: u64,
    pub run_p50_ns: u64,
    pub run_p99_ns: u64,
    pub run_max_ns: u64,
    pub late_p50_ns: u64,
    pub late_p99_ns: u64,
    pub late_max_ns: u64,
    /// Worst lateness since the executor started.
    pub late_max_total_ns: u64,
    /// Run time summed over every run since the executor started (for the mean).
    pub run_total_ns: u64,
}
assert_no_padding!(ExecutorStats, 8 + 32 + 16 + 8 * 15);

impl ExecutorStats {
    pub fn name(&self) -> &str {
        read_name(&self.name)
    }
    pub fn trigger_kind(&self) -> Option<TriggerKind> {
        TriggerKind::from_wire(self.trigger)
    }
}

unsafe impl Message for ExecutorStats {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} executor={} ticks={} missed={} failures={} run_p99_us={:.1} late_p99_us={:.1} late_max_us={:.1}",
                self.stamp_ns,
                self.name(),
                self.total_ticks,
                self.total_missed,
                self.total_failures,
                self.run_p99_ns as f64 / 1e3,
                self.late_p99_ns as f64 / 1e3,
                self.late_max_ns as f64 / 1e3
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

/// What a [`RuntimeEvent`] reports (stored as `u32` on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum RuntimeEventKind {
    Started = 0,
    ActorFailed = 1,
    ActorRestarted = 2,
    MotorsStopped = 3,
    Stopping = 4,
    /// The robot touched the world (the simulator, or a bumper, says so).
    Collision = 5,
    /// The daemon's recording could not be written (a full disk, an I/O error); the robot
    /// runs on, unrecorded from then.
    RecordingFailed = 6,
}

impl RuntimeEventKind {
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Started),
            1 => Some(Self::ActorFailed),
            2 => Some(Self::ActorRestarted),
            3 => Some(Self::MotorsStopped),
            4 => Some(Self::Stopping),
            5 => Some(Self::Collision),
            6 => Some(Self::RecordingFailed),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Started => "started",
            Self::ActorFailed => "actor_failed",
            Self::ActorRestarted => "actor_restarted",
            Self::MotorsStopped => "motors_stopped",
            Self::Stopping => "stopping",
            Self::Collision => "collision",
            Self::RecordingFailed => "recording_failed",
        }
    }
}

/// A supervision event: failures, restarts, motor stops.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::RuntimeEvent")]
pub struct RuntimeEvent {
    pub stamp_ns: u64,
    pub kind: u32,
    pub _reserved: u32,
    pub executor: [u8; 32],
    pub actor: [u8; 32],
    pub detail: [u8; 192],
}
assert_no_padding!(RuntimeEvent, 16 + 32 + 32 + 192);

unsafe impl Message for RuntimeEvent {
    fn describe(&self, out: &mut String) {
        let kind = RuntimeEventKind::from_wire(self.kind).map_or("unknown", |k| k.as_str());
        describe_fmt(
            out,
            format_args!(
                "t={} {} executor={} actor={} {}",
                self.stamp_ns,
                kind,
                read_name(&self.executor),
                read_name(&self.actor),
                read_name(&self.detail)
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}
