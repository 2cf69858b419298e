//! Cross-process topic latency, receiving side: runs in the `bench latency-peer` child.
//!
//! Protocol on stdout: `ready` once the ports exist, then after the end marker one JSON line
//! `{"latencies_ns":[..],"lost":N,"timed_out":bool}`. Diagnostics go to stderr.

use super::latency::PeerArgs;
use super::wire::{
    iox_err, raw_buffer_size, raw_event, raw_node, raw_pubsub, raw_service_name, with_payload,
    BenchType, Impl, Mode, END_SEQ,
};
use anyhow::{Context, Result};
use core::time::Duration;
use iceoryx2::port::listener::Listener as IoxListener;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use mbot_runtime::bus::{self, Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use std::io::Write;

/// Longest one listener wait lasts before the peer checks whether the publisher is gone.
const WAIT_SLICE: Duration = Duration::from_millis(100);
/// Without any sample for this long the peer reports what it has and exits, so a lost end
/// marker or a dead parent cannot leave it running.
const IDLE_TIMEOUT_NS: u64 = 3_000_000_000;
/// Empty polls between two looks at the clock for the idle timeout.
const POLLS_PER_CLOCK_CHECK: u32 = 1024;

/// One received sample, stamped right after `receive()` handed it over.
struct Arrival {
    seq: u64,
    sent_ns: u64,
    received_ns: u64,
}

impl Arrival {
    /// A sample with header `(seq, sent_ns)`, received now.
    fn now(header: (u64, u64)) -> Self {
        let received_ns = monotonic_ns();
        let (seq, sent_ns) = header;
        Self {
            seq,
            sent_ns,
            received_ns,
        }
    }
}

trait Receiver {
    /// The oldest queued sample, if any.
    fn try_receive(&self) -> Result<Option<Arrival>>;
    /// Sleeps until the publisher notifies or `timeout` passes (event mode only).
    fn wait(&self, timeout: Duration) -> Result<()>;
}

/// Our layer. Fields drop in order: ports before their node.
struct OursReceiver<T: BenchType> {
    subscriber: bus::Subscriber<T>,
    /// Only in event mode: an unread listener would fill its socket in poll mode.
    listener: Option<bus::Listener>,
    _bus: Bus,
}

impl<T: BenchType> OursReceiver<T> {
    fn open(robot: &str, mode: Mode) -> Result<Self> {
        let bus = Bus::new(Transport::Ipc, robot, "bench-peer")?;
        let subscriber = bus.subscriber(T::TOPIC)?;
        let listener = match mode {
            Mode::Event => Some(bus.listener(T::TOPIC)?),
            Mode::Poll => None,
        };
        Ok(Self {
            subscriber,
            listener,
            _bus: bus,
        })
    }
}

impl<T: BenchType> Receiver for OursReceiver<T> {
    fn try_receive(&self) -> Result<Option<Arrival>> {
        Ok(self
            .subscriber
            .receive()?
            .map(|sample| Arrival::now(sample.header())))
    }

    fn wait(&self, timeout: Duration) -> Result<()> {
        if let Some(listener) = &self.listener {
            listener.wait(timeout)?;
        }
        Ok(())
    }
}

/// Raw iceoryx2 with the same service settings.
struct RawReceiver<T: BenchType> {
    subscriber: IoxSubscriber<ipc::Service, T, ()>,
    listener: Option<IoxListener<ipc::Service>>,
    _node: Node<ipc::Service>,
}

impl<T: BenchType> RawReceiver<T> {
    fn open(robot: &str, mode: Mode) -> Result<Self> {
        let name = raw_service_name::<T>(robot);
        let node = raw_node(&format!("mbot/{robot}/raw-peer"))?;
        let subscriber = raw_pubsub::<T>(&node, &name)?
            .subscriber_builder()
            .buffer_size(raw_buffer_size())
            .create()
            .map_err(|e| iox_err("cannot create subscriber", &name, e))?;
        let listener = match mode {
            Mode::Event => Some(
                raw_event(&node, &name)?
                    .listener_builder()
                    .create()
                    .map_err(|e| iox_err("cannot create listener", &name, e))?,
            ),
            Mode::Poll => None,
        };
        Ok(Self {
            subscriber,
            listener,
            _node: node,
        })
    }
}

impl<T: BenchType> Receiver for RawReceiver<T> {
    fn try_receive(&self) -> Result<Option<Arrival>> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?;
        Ok(sample.map(|sample| Arrival::now(sample.payload().header())))
    }

    fn wait(&self, timeout: Duration) -> Result<()> {
        if let Some(listener) = &self.listener {
            // Consumes every pending notification, as `bus::Listener::wait` does.
            listener
                .timed_wait(|_| {}, timeout)
                .map_err(|e| anyhow::anyhow!("wait: {e:?}"))?;
        }
        Ok(())
    }
}

/// What the peer has seen so far.
struct Collected {
    warmup: u64,
    latencies_ns: Vec<u64>,
    last_arrival_ns: u64,
}

impl Collected {
    fn new(warmup: u64, samples: u64) -> Self {
        // Preallocated: no allocation while samples arrive.
        let capacity = usize::try_from(samples).unwrap_or(0);
        Self {
            warmup,
            latencies_ns: Vec::with_capacity(capacity),
            last_arrival_ns: monotonic_ns(),
        }
    }

    /// Records `a`; returns true for the end marker.
    fn take(&mut self, a: Arrival) -> bool {
        if a.seq == END_SEQ {
            return true;
        }
        if a.seq >= self.warmup {
            self.latencies_ns
                .push(a.received_ns.saturating_sub(a.sent_ns));
        }
        self.last_arrival_ns = a.received_ns;
        false
    }

    fn idle(&self) -> bool {
        monotonic_ns().saturating_sub(self.last_arrival_ns) > IDLE_TIMEOUT_NS
    }
}

/// Sleeps on the listener and drains the queue after each wake-up. Returns false on timeout.
fn collect_event(rx: &impl Receiver, seen: &mut Collected) -> Result<bool> {
    loop {
        rx.wait(WAIT_SLICE)?;
        while let Some(a) = rx.try_receive()? {
            if seen.take(a) {
                return Ok(true);
            }
        }
        if seen.idle() {
            return Ok(false);
        }
    }
}

/// Spins on `receive()`. Returns false on timeout.
fn collect_poll(rx: &impl Receiver, seen: &mut Collected) -> Result<bool> {
    loop {
        for _ in 0..POLLS_PER_CLOCK_CHECK {
            if let Some(a) = rx.try_receive()? {
                if seen.take(a) {
                    return Ok(true);
                }
            }
        }
        if seen.idle() {
            return Ok(false);
        }
    }
}

fn serve(rx: &impl Receiver, mode: Mode, warmup: u64, samples: u64) -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready")
        .and_then(|_| out.flush())
        .context("cannot tell the parent 'ready'")?;
    let mut seen = Collected::new(warmup, samples);
    let ended = match mode {
        Mode::Event => collect_event(rx, &mut seen)?,
        Mode::Poll => collect_poll(rx, &mut seen)?,
    };
    let lost = samples.saturating_sub(seen.latencies_ns.len() as u64);
    let report = serde_json::json!({
        "latencies_ns": seen.latencies_ns,
        "lost": lost,
        "timed_out": !ended,
    });
    writeln!(out, "{report}")
        .and_then(|_| out.flush())
        .context("cannot send the report")?;
    Ok(())
}

/// Pins the peer to `core`. Not through `rt::apply_to_current_thread`: the child inherited
/// the publishing thread's one-core affinity, so that function would count one core and
/// refuse any other.
fn pin_to_core(core: usize) -> Result<()> {
    if core >= libc::CPU_SETSIZE as usize {
        anyhow::bail!("core {core} is out of range");
    }
    // SAFETY: the set is zeroed, then one in-range CPU index is added; 0 is this thread.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        return Err(anyhow::anyhow!(e).context(format!("cannot pin the peer to core {core}")));
    }
    Ok(())
}

/// The peer's entry point: opens the ports, says `ready`, measures until the end marker.
pub fn peer_main(args: &PeerArgs) -> Result<()> {
    if let Some(core) = args.core {
        pin_to_core(core)?;
    }
    let (robot, mode) = (args.robot.as_str(), args.mode);
    let (warmup, samples) = (args.warmup, args.samples);
    with_payload!(args.payload_bytes, T => match args.imp {
        Impl::Ours => serve(&OursReceiver::<T>::open(robot, mode)?, mode, warmup, samples),
        Impl::Raw => serve(&RawReceiver::<T>::open(robot, mode)?, mode, warmup, samples),
    })
}
