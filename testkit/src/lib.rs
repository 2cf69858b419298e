//! # mbot-testkit
//!
//! Test support shared by the workspace's crates. [`CountingAlloc`] wraps the system
//! allocator and counts, per thread and only while asked to, the allocations made, so a test
//! can prove that a hot path (the 50 Hz chain, a SLAM update) allocates nothing of its own.
//!
//! ```text
//! #[global_allocator]
//! static ALLOC: mbot_testkit::CountingAlloc = mbot_testkit::CountingAlloc;
//!
//! let counts = mbot_testkit::count_allocations(|| hot_path());
//! assert_eq!(counts.other, 0);
//! ```
//!
//! [`Picture`] reads a PNG that a command wrote back into pixels, so a test can check its
//! size and what it shows.
//!
//! [`disk::SmallDisk`] mounts a small tmpfs that fills, for tests of a full disk.
//!
//! [`pty::Pty`] opens a pseudo-terminal pair: a serial port for a driver, a screen for a
//! full-screen monitor.
//!
//! [`Harness`] runs an actor as a function of time and inputs: built by its registry
//! factory with parameters from TOML text, fed hand-built messages, ticked on a clock the
//! test moves, its outputs read back. A process-local bus and a simulated clock suffice,
//! because past what it is built with (parameters, robot config, seed) an actor meets the
//! runtime only through its ports and its clock: the ports are the daemon's own iceoryx2
//! ports, only kept inside the process (and named per harness, so parallel tests never
//! meet), and its time is whatever its clock says, so a test that owns the clock owns
//! every timeout and rate, exactly and repeatably. See [`harness`].
//!
//! ```text
//! let mut h = Harness::builder("odometry", mbot_actors::odometry::build)
//!     .params("heading = \"wheels\"")
//!     .start()?;
//! h.watch(topics::ODOMETRY)?;
//! let ticks = EncoderTicks { left_delta: 100, right_delta: 100, ..Default::default() };
//! h.publish(topics::ENCODERS, &ticks)?;
//! h.tick()?;
//! let pose = h.latest(topics::ODOMETRY)?.expect("a pose");
//! ```

pub mod disk;
pub mod harness;
mod picture;
pub mod pty;
pub use harness::{Harness, HarnessBuilder, HarnessError};
pub use picture::Picture;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Size of iceoryx2 0.10's per-loan handle (an `Rc` around the loan's shared state, upstream
/// issue eclipse-iceoryx/iceoryx2#101) on 64-bit targets: the one allocation a publish makes.
pub const LOAN_HANDLE_BYTES: usize = 48;

/// What a counted stretch allocated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AllocCounts {
    /// Allocations of [`LOAN_HANDLE_BYTES`] bytes (iceoryx2's loan handles, on a publish path).
    pub loan_sized: u64,
    /// Frees of that size.
    pub loan_sized_freed: u64,
    /// Every other allocation or reallocation.
    pub other: u64,
}

impl AllocCounts {
    /// Fails the test unless the stretch allocated nothing of its own (`what` names it) and
    /// freed every loan handle it took within it; returns how many loans it took.
    #[track_caller]
    pub fn assert_only_loans(&self, what: &str) -> u64 {
        assert_eq!(self.other, 0, "{self:?}: allocations of our own {what}");
        assert_eq!(
            self.loan_sized, self.loan_sized_freed,
            "{self:?}: every loan handle is freed in its tick"
        );
        self.loan_sized
    }
}

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNTS: Cell<AllocCounts> = const { Cell::new(AllocCounts { loan_sized: 0, loan_sized_freed: 0, other: 0 }) };
}

fn bump(f: impl FnOnce(&mut AllocCounts)) {
    // try_with: the thread may be tearing down its locals.
    let _ = COUNTS.try_with(|c| {
        let mut v = c.get();
        f(&mut v);
        c.set(v);
    });
}

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

/// The system allocator, counting while [`count_allocations`] runs on this thread.
pub struct CountingAlloc;

// SAFETY: every call is forwarded unchanged to the system allocator; the counters are plain
// thread-local cells that never allocate.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            bump(|c| {
                if layout.size() == LOAN_HANDLE_BYTES {
                    c.loan_sized += 1
                } else {
                    c.other += 1
                }
            });
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if counting() && layout.size() == LOAN_HANDLE_BYTES {
            bump(|c| c.loan_sized_freed += 1);
        }
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            bump(|c| c.other += 1);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns what it allocated on this thread (only meaningful when the test
/// binary installed [`CountingAlloc`] as its global allocator).
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, AllocCounts) {
    COUNTS.with(|c| c.set(AllocCounts::default()));
    COUNTING.with(|c| c.set(true));
    let result = f();
    COUNTING.with(|c| c.set(false));
    (result, COUNTS.with(Cell::get))
}

/// The shared data folder (`$MBOT_DATA`, default `../shared/data`, relative to the workspace
/// root). Tests that read recorded data fail without it rather than pass having tested
/// nothing.
pub fn data_dir() -> std::path::PathBuf {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the testkit lives in the workspace");
    let data = std::env::var_os("MBOT_DATA")
        .map_or_else(|| std::path::PathBuf::from("../shared/data"), Into::into);
    let dir = root.join(data);
    assert!(
        dir.join("lcm").is_dir() && dir.join("astar").is_dir(),
        "no recorded data at {}: set MBOT_DATA to the shared data folder",
        dir.display()
    );
    dir
}

/// A file of the shared data folder, which must exist.
pub fn data_file(relative: &str) -> std::path::PathBuf {
    let path = data_dir().join(relative);
    assert!(path.is_file(), "{} is missing", path.display());
    path
}

/// A fresh, empty folder for one test's files: `mbot-TAG-PID` under the system's temporary
/// folder, emptied first if a killed run left it behind. Tags must differ between the
/// tests of one test binary, which run in parallel.
pub fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mbot-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)
        .unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
    dir
}

/// A loopback TCP port nothing listens on now (the kernel's choice, released at once), for
/// a test's own server.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a loopback port")
        .port()
}
