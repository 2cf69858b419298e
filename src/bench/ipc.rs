//! Cross-process topic latency, publishing side: the `bench latency` process publishes, a
//! `bench latency-peer` child (see [`super::peer`]) receives and measures.
//!
//! Each (payload, mode) is measured through our layer (`mbot_runtime::bus`) and through raw
//! iceoryx2 with the same service settings, alternating in rounds so that machine noise hits
//! both alike. Every segment (one impl, one round) gets a fresh child and fresh services named
//! after this process's pid, so parallel runs cannot see each other.

use super::summary::Summary;
use super::wire::{
    iox_err, raw_event, raw_node, raw_pubsub, raw_service_name, with_payload, BenchType, Impl,
    Mode, PeerReport, END_SEQ, MAX_LOANED_SAMPLES,
};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::port::notifier::Notifier as IoxNotifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::prelude::*;
use mbot_runtime::bus::{self, Bus, Transport};
use mbot_runtime::clock::{monotonic_ns, sleep_until_ns};
use mbot_runtime::msg::{BenchLarge, BenchMedium, BenchPayload, BenchSmall};
use mbot_runtime::rt;
use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};

/// The payload sizes measured: pose-sized, scan-sized, map-sized.
pub const PAYLOAD_BYTES: [usize; 3] = [BenchSmall::SIZE, BenchMedium::SIZE, BenchLarge::SIZE];
/// Rounds of (ours, raw) per (payload, mode); the order alternates each round.
pub const ROUNDS: usize = 3;
/// One sample every 200 us: far apart enough that samples never queue at the peer.
pub const PERIOD_NS: u64 = 200_000;
/// Samples at the start of each segment that the peer discards (page faults, first wake-ups).
pub const WARMUP_SAMPLES: u64 = 100;
/// Fewest measured samples per segment, however short `--seconds` is.
const MIN_SAMPLES: u64 = 200;

/// Sends one stamped sample and wakes the peer.
trait Sender {
    fn send(&self, seq: u64) -> Result<()>;
}

/// Our layer. Fields drop in order: the port before its node.
struct OursSender<T: BenchType> {
    publisher: bus::Publisher<T>,
    _bus: Bus,
}

impl<T: BenchType> OursSender<T> {
    fn open(robot: &str) -> Result<Self> {
        let bus = Bus::new(Transport::Ipc, robot, "bench-pub")?;
        Ok(Self {
            publisher: bus.publisher(T::TOPIC)?,
            _bus: bus,
        })
    }
}

impl<T: BenchType> Sender for OursSender<T> {
    fn send(&self, seq: u64) -> Result<()> {
        // Only the header is written: the body stays as it is in shared memory (zero-copy).
        self.publisher
            .publish_with(|m| m.set_header(seq, monotonic_ns()))?;
        Ok(())
    }
}

/// Raw iceoryx2, doing what `bus::Publisher::publish_with` does without the layer.
struct RawSender<T: BenchType> {
    publisher: IoxPublisher<ipc::Service, T, ()>,
    notifier: IoxNotifier<ipc::Service>,
    _node: Node<ipc::Service>,
}

impl<T: BenchType> RawSender<T> {
    fn open(robot: &str) -> Result<Self> {
        let name = raw_service_name::<T>(robot);
        let node = raw_node(&format!("mbot/{robot}/raw-pub"))?;
        let publisher = raw_pubsub::<T>(&node, &name)?
            .publisher_builder()
            .max_loaned_samples(MAX_LOANED_SAMPLES)
            .create()
            .map_err(|e| iox_err("cannot create publisher", &name, e))?;
        let notifier = raw_event(&node, &name)?
            .notifier_builder()
            .create()
            .map_err(|e| iox_err("cannot create notifier", &name, e))?;
        Ok(Self {
            publisher,
            notifier,
            _node: node,
        })
    }
}

impl<T: BenchType> Sender for RawSender<T> {
    fn send(&self, seq: u64) -> Result<()> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| anyhow!("loan: {e:?}"))?;
        // SAFETY: as in bus.rs: bench payloads are padding-free plain data for which every bit
        // pattern is valid, and iceoryx2 zero-fills its data segment, so the slot holds a valid
        // value (zeros or an older sample). Writing only the header keeps the send zero-copy.
        let mut sample = unsafe { sample.assume_init() };
        sample.payload_mut().set_header(seq, monotonic_ns());
        sample.send().map_err(|e| anyhow!("send: {e:?}"))?;
        self.notifier
            .notify()
            .map_err(|e| anyhow!("notify: {e:?}"))?;
        Ok(())
    }
}

/// Sends `count` samples one period apart, to absolute times so the rate does not drift.
fn pace(sender: &impl Sender, count: u64) -> Result<()> {
    let mut next_ns = monotonic_ns() + PERIOD_NS;
    for seq in 0..count {
        sleep_until_ns(next_ns);
        sender.send(seq)?;
        next_ns += PERIOD_NS;
        // After a stall (preemption), start afresh rather than send a burst that would queue.
        let now_ns = monotonic_ns();
        if next_ns < now_ns {
            next_ns = now_ns + PERIOD_NS;
        }
    }
    // One more period so the end marker does not queue behind the last sample.
    sleep_until_ns(next_ns);
    sender.send(END_SEQ)
}

/// The peer child process; killed and reaped on drop if it was not reaped already.
struct PeerChild {
    child: Child,
    stdout: BufReader<ChildStdout>,
    reaped: bool,
}

impl PeerChild {
    fn spawn(args: &[String]) -> Result<Self> {
        let exe =
            std::env::current_exe().context("cannot find the mbot executable for the peer")?;
        let mut child = Command::new(&exe)
            .args(["bench", "latency-peer"])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start the peer {}", exe.display()))?;
        let Some(stdout) = child.stdout.take() else {
            let _ = child.kill();
            let _ = child.wait();
            bail!("the peer has no stdout pipe");
        };
        Ok(Self {
            child,
            stdout: BufReader::new(stdout),
            reaped: false,
        })
    }

    fn read_line(&mut self, what: &str) -> Result<String> {
        let mut line = String::new();
        let n = self
            .stdout
            .read_line(&mut line)
            .context("cannot read from the peer")?;
        if n == 0 {
            let status = self.reap()?;
            bail!("the peer exited ({status}) before sending {what}");
        }
        Ok(line)
    }

    /// Waits until the peer's ports exist.
    fn wait_ready(&mut self) -> Result<()> {
        let line = self.read_line("'ready'")?;
        if line.trim() != "ready" {
            bail!("the peer said '{}' instead of 'ready'", line.trim());
        }
        Ok(())
    }

    /// Reads the peer's report and reaps it.
    fn finish(mut self) -> Result<PeerReport> {
        let line = self.read_line("its report")?;
        let status = self.reap()?;
        if !status.success() {
            bail!("the peer failed ({status})");
        }
        PeerReport::parse(&line)
    }

    fn reap(&mut self) -> Result<ExitStatus> {
        let status = self.child.wait().context("cannot wait for the peer")?;
        self.reaped = true;
        Ok(status)
    }
}

impl Drop for PeerChild {
    fn drop(&mut self) {
        if !self.reaped {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// One measured segment: one impl, one (payload, mode), one round.
#[derive(Debug, Clone, Copy)]
pub struct Segment {
    pub payload_bytes: usize,
    pub mode: Mode,
    pub imp: Impl,
    pub samples: u64,
    /// The core the peer pins itself to.
    pub peer_core: Option<usize>,
}

impl Segment {
    fn peer_args(&self, robot: &str) -> Vec<String> {
        let args = [
            ("--impl", self.imp.as_str().to_string()),
            ("--mode", self.mode.as_str().to_string()),
            ("--payload-bytes", self.payload_bytes.to_string()),
            ("--robot", robot.to_string()),
            ("--warmup", WARMUP_SAMPLES.to_string()),
            ("--samples", self.samples.to_string()),
        ];
        let core = self.peer_core.map(|c| ("--core", c.to_string()));
        args.into_iter()
            .chain(core)
            .flat_map(|(k, v)| [k.to_string(), v])
            .collect()
    }
}

/// Runs one segment on the robot namespace `robot` (unique per segment).
fn run_segment(seg: &Segment, robot: &str) -> Result<PeerReport> {
    with_payload!(seg.payload_bytes, T => match seg.imp {
        // The publisher exists before the peer starts; iceoryx2 connects the peer's subscriber
        // on the next send, and the warm-up covers that first sample.
        Impl::Ours => drive(&OursSender::<T>::open(robot)?, seg, robot),
        Impl::Raw => drive(&RawSender::<T>::open(robot)?, seg, robot),
    })
}

fn drive(sender: &impl Sender, seg: &Segment, robot: &str) -> Result<PeerReport> {
    let mut peer = PeerChild::spawn(&seg.peer_args(robot))?;
    peer.wait_ready()?;
    pace(sender, WARMUP_SAMPLES + seg.samples)?;
    peer.finish()
}

/// Pooled results of one (payload, mode).
#[derive(Debug, Clone)]
pub struct IpcResult {
    pub payload_bytes: usize,
    pub mode: Mode,
    pub ours: Pooled,
    pub raw: Pooled,
}

/// One impl's segments of a (payload, mode), pooled.
#[derive(Debug, Clone, Default)]
pub struct Pooled {
    pub summary: Summary,
    /// Measured samples that never arrived (overwritten in a full queue during a stall).
    pub lost: u64,
}

/// Collects one impl's segments.
#[derive(Default)]
struct Pool {
    latencies_ns: Vec<u64>,
    lost: u64,
}

impl Pool {
    fn add(&mut self, report: PeerReport) {
        self.latencies_ns.extend(report.latencies_ns);
        self.lost += report.lost;
    }

    fn finish(mut self) -> Pooled {
        Pooled {
            summary: Summary::of(&mut self.latencies_ns),
            lost: self.lost,
        }
    }
}

/// Measured samples per segment: `seconds` of publishing per (payload, mode), shared by the
/// two impls and the rounds.
pub fn samples_per_segment(seconds: f64) -> u64 {
    let segments = (2 * ROUNDS) as f64;
    ((seconds * 1e9 / PERIOD_NS as f64 / segments) as u64).max(MIN_SAMPLES)
}

/// Cores for the publisher and the peer: pinned apart, as the robot's executors are, so that
/// the kernel's placement (a wake-up pulled onto the publisher's core, a poller sharing it)
/// and migrations do not differ from one segment, or impl, to the next. `None` on one core.
pub fn ipc_cores() -> Option<(usize, usize)> {
    let cores = rt::available_cores();
    (cores >= 2).then(|| (0, cores - 1))
}

/// Measures every (payload, mode), ours and raw, publishing from a thread of its own so that
/// pinning it leaves the caller's affinity alone.
pub fn measure_all(seconds: f64) -> Result<Vec<IpcResult>> {
    let cores = ipc_cores();
    std::thread::Builder::new()
        .name("bench-ipc".into())
        .spawn(move || {
            if let Some((publisher_core, _)) = cores {
                rt::apply_to_current_thread("bench publisher", None, Some(publisher_core));
            }
            measure_pinned(seconds, cores.map(|(_, peer)| peer))
        })
        .context("cannot start the publishing thread")?
        .join()
        .map_err(|_| anyhow!("the publishing thread panicked"))?
}

fn measure_pinned(seconds: f64, peer_core: Option<usize>) -> Result<Vec<IpcResult>> {
    let samples = samples_per_segment(seconds);
    let mut segments = 0usize;
    let mut results = Vec::new();
    for payload_bytes in PAYLOAD_BYTES {
        for mode in [Mode::Event, Mode::Poll] {
            eprintln!(
                "ipc: {payload_bytes} B, {}: {ROUNDS} rounds of {samples} samples",
                mode.as_str()
            );
            let (mut ours, mut raw) = (Pool::default(), Pool::default());
            for round in 0..ROUNDS {
                // Alternating who goes first keeps a slow start or end of a round from always
                // landing on the same impl.
                let order = if round % 2 == 0 {
                    [Impl::Ours, Impl::Raw]
                } else {
                    [Impl::Raw, Impl::Ours]
                };
                for imp in order {
                    let seg = Segment {
                        payload_bytes,
                        mode,
                        imp,
                        samples,
                        peer_core,
                    };
                    let robot = format!("lat{}-{segments}", std::process::id());
                    segments += 1;
                    let report = run_segment(&seg, &robot).with_context(|| {
                        format!(
                            "{payload_bytes} B {} {} round {}",
                            mode.as_str(),
                            imp.as_str(),
                            round + 1
                        )
                    })?;
                    if report.timed_out {
                        eprintln!("warning: {robot}: the peer timed out before the end marker");
                    }
                    let pool = if imp == Impl::Ours {
                        &mut ours
                    } else {
                        &mut raw
                    };
                    pool.add(report);
                }
            }
            results.push(IpcResult {
                payload_bytes,
                mode,
                ours: ours.finish(),
                raw: raw.finish(),
            });
        }
    }
    Ok(results)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_sizes() {
        // 2 s over 6 segments of 200 us periods.
        assert_eq!(samples_per_segment(2.0), 1666);
        assert_eq!(samples_per_segment(0.01), MIN_SAMPLES);
    }
}
