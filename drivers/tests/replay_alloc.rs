//! The `replay` actor's ticks allocate nothing of their own: after the log is read at build
//! time, replaying ten seconds of it (scans written in place, poses, encoders, IMU) only
//! makes iceoryx2's one 48-byte handle per loaned sample, freed in the same tick (as in the
//! workspace's `tests/no_alloc.rs`). Skips when the logs are absent.

use mbot_drivers::replay;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::executor::RunContext;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};

const LOAN_HANDLE_BYTES: usize = 48;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static LOANS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
    static OTHER: Cell<u64> = const { Cell::new(0) };
}

fn bump(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    counter.with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            bump(if layout.size() == LOAN_HANDLE_BYTES {
                &LOANS
            } else {
                &OTHER
            });
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if COUNTING.with(Cell::get) && layout.size() == LOAN_HANDLE_BYTES {
            bump(&FREES);
        }
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            bump(&OTHER);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn square_log() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let data = std::env::var_os("MBOT_DATA")
        .map_or_else(|| PathBuf::from("../shared/data"), PathBuf::from);
    let path = root
        .join(data)
        .join("lcm/logs/sweep_drive_square_10mx10m_5cm.log");
    if path.is_file() {
        Some(path)
    } else {
        println!("skipped: no log at {} (set MBOT_DATA)", path.display());
        None
    }
}

#[test]
#[cfg(target_pointer_width = "64")]
fn replay_ticks_allocate_nothing_but_iceoryx2s_per_loan_handle() {
    let Some(path) = square_log() else { return };
    let mut registry = ActorRegistry::default();
    replay::register(&mut registry);
    let text = format!(
        "name = \"replay\"\n[[executor]]\nname = \"replay\"\n\
         trigger = {{ fixed_rate = {{ rate_hz = 100.0 }} }}\nactors = [\"replay\"]\n\
         [params.replay]\nlog = {}\n",
        toml::Value::String(path.display().to_string())
    );
    let schedule = Schedule::parse(Path::new("replay.toml"), &text, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("ra{}-alloc", std::process::id()));
    let run = RunContext {
        schedule: &schedule,
        robot: &robot,
        registry: &registry,
        clock: Clock::Simulated(SimClock::new(0)),
        safety: MotorSafety::new(),
        seed: 1,
    };
    let bus = Bus::new(Transport::Local, &robot.name, "test").unwrap();
    let mut lockstep = Lockstep::start(&run, &bus).unwrap();
    lockstep.run_until(2_000_000_000).unwrap();
    COUNTING.with(|c| c.set(true));
    lockstep.run_until(12_000_000_000).unwrap();
    COUNTING.with(|c| c.set(false));
    lockstep.stop();
    let (other, loans, frees) = (
        OTHER.with(Cell::get),
        LOANS.with(Cell::get),
        FREES.with(Cell::get),
    );
    assert_eq!(other, 0, "{other} allocations of our own while replaying");
    assert_eq!(loans, frees, "every loan handle is freed in its tick");
    // 10 s of the log: ~50 scans, ~980 true poses, ~500 odometry, ~250 encoders and IMU.
    assert!((1500..2500).contains(&loans), "{loans} loans");
}
