//! The 50 Hz path allocates nothing of its own: over a thousand ticks of the demo schedule
//! (the control chain, the geofence it wakes, and the stats windows) the only heap traffic is
//! the one 48-byte handle iceoryx2 0.10 allocates per loaned sample (an `Rc` around the loan's
//! shared state, upstream issue eclipse-iceoryx/iceoryx2#101), freed again in the same tick.

use mbot_drivers::DriverKind;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::executor::RunContext;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

/// Size of iceoryx2 0.10's per-loan `Rc<ChunkMutInnerSharedState>` on 64-bit targets.
const LOAN_HANDLE_BYTES: usize = 48;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static LOAN_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static LOAN_FREES: Cell<u64> = const { Cell::new(0) };
    static OTHER_ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn bump(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    counter.with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            bump(if layout.size() == LOAN_HANDLE_BYTES {
                &LOAN_ALLOCS
            } else {
                &OTHER_ALLOCS
            });
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if COUNTING.with(Cell::get) && layout.size() == LOAN_HANDLE_BYTES {
            bump(&LOAN_FREES);
        }
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            bump(&OTHER_ALLOCS);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
#[cfg(target_pointer_width = "64")]
fn the_control_chain_allocates_nothing_but_iceoryx2s_per_loan_handle() {
    let mut registry = ActorRegistry::default();
    mbot_actors::register(&mut registry);
    mbot_drivers::register(&mut registry, DriverKind::Sim);
    let schedule = Schedule::load(Path::new("schedules/demo.toml"), &registry).unwrap();
    let robot = RobotConfig {
        name: format!("na{}", std::process::id()),
        ..RobotConfig::load(Path::new("configs/robots/sim.toml")).unwrap()
    };
    let clock = SimClock::new(0);
    let run = RunContext {
        schedule: &schedule,
        robot: &robot,
        registry: &registry,
        clock: Clock::Simulated(clock.clone()),
        safety: MotorSafety::new(),
        seed: 3,
    };
    let bus = Bus::new(Transport::Local, &robot.name, "test").unwrap();
    let mut lockstep = Lockstep::start(&run, &bus).unwrap();
    // Warm up: first samples, first stats window.
    lockstep.run_until(2_000_000_000).unwrap();
    COUNTING.with(|c| c.set(true));
    lockstep.run_until(22_000_000_000).unwrap();
    COUNTING.with(|c| c.set(false));
    let totals = lockstep.stop();
    assert_eq!(totals[0].total_ticks, 1100);
    let other = OTHER_ALLOCS.with(Cell::get);
    let (loans, frees) = (LOAN_ALLOCS.with(Cell::get), LOAN_FREES.with(Cell::get));
    assert_eq!(
        other, 0,
        "{other} allocations of our own on the control path"
    );
    assert_eq!(loans, frees, "every loan handle is freed in its tick");
    // Ten loans a tick: encoders, IMU, scan (loaned, not sent), true pose, odometry, pose,
    // wheel speeds, command, set points, PWM; plus the stats windows.
    assert!((10_000..=10_100).contains(&loans), "{loans} loan handles");
}
