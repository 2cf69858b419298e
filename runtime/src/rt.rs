//! Real-time thread settings: SCHED_FIFO, CPU affinity, locked memory. Each falls back with
//! one clear warning where the process lacks the permission (CAP_SYS_NICE, CAP_IPC_LOCK).

/// What a thread actually got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtGranted {
    pub fifo: bool,
    pub core: Option<usize>,
}

/// Applies `priority` (SCHED_FIFO 1-99) and `core` to the calling thread.
pub fn apply_to_current_thread(who: &str, priority: Option<i32>, core: Option<usize>) -> RtGranted {
    let mut granted = RtGranted::default();
    if let Some(prio) = priority {
        let param = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: pthread_self() is the calling thread; `param` is a valid sched_param.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 {
            granted.fifo = true;
        } else {
            tracing::warn!(
                "{who}: SCHED_FIFO priority {prio} not granted ({}); running at normal priority \
                 (grant CAP_SYS_NICE or run as root for real-time scheduling)",
                std::io::Error::from_raw_os_error(rc)
            );
        }
    }
    if let Some(cpu) = core {
        let cores = available_cores();
        if cpu >= cores {
            tracing::warn!(
                "{who}: core {cpu} does not exist (this machine has {cores}); not pinned"
            );
        } else {
            // SAFETY: the set is zeroed, then one valid CPU index is added; 0 is this thread.
            let rc = unsafe {
                let mut set: libc::cpu_set_t = core::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set)
            };
            if rc == 0 {
                granted.core = Some(cpu);
            } else {
                tracing::warn!(
                    "{who}: cannot pin to core {cpu} ({}); not pinned",
                    std::io::Error::last_os_error()
                );
            }
        }
    }
    granted
}

/// How the daemon keeps its pages in memory (a schedule's `lock_memory`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MemoryLock {
    /// Pages may be swapped or dropped and faulted back in later.
    #[default]
    Off,
    /// Every page the daemon touches stays resident (`mlockall` with `MCL_ONFAULT`): what an
    /// executor has run once cannot fault again, and what it never touches (most of a large
    /// binary's code, the unused slots of a bus segment sized for eight subscribers) costs
    /// nothing. A path first taken late faults once, then stays.
    Touched,
    /// Every page mapped, now and later, is faulted in and locked at once (`true`): no fault
    /// ever, at the price of the whole binary and every bus segment in full.
    All,
}

impl<'de> serde::Deserialize<'de> for MemoryLock {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = MemoryLock;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(r#"true, false, "all", "touched" or "off""#)
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<MemoryLock, E> {
                Ok(if v { MemoryLock::All } else { MemoryLock::Off })
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<MemoryLock, E> {
                match v {
                    "all" => Ok(MemoryLock::All),
                    "touched" => Ok(MemoryLock::Touched),
                    "off" => Ok(MemoryLock::Off),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// Locks the process's pages in memory as `mode` says, so that a page fault cannot stall a
/// real-time thread. Returns whether it was granted (`Off` is always granted).
pub fn lock_memory(mode: MemoryLock) -> bool {
    let flags = match mode {
        MemoryLock::Off => return true,
        MemoryLock::All => libc::MCL_CURRENT | libc::MCL_FUTURE,
        MemoryLock::Touched => libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT,
    };
    // SAFETY: mlockall takes flags only.
    let rc = unsafe { libc::mlockall(flags) };
    if rc != 0 {
        tracing::warn!(
            "memory not locked ({}); page faults may delay real-time executors \
             (grant CAP_IPC_LOCK or raise RLIMIT_MEMLOCK)",
            std::io::Error::last_os_error()
        );
    }
    rc == 0
}

/// CPUs online on this machine (not only those this thread may run on now: a process
/// started from a pinned thread inherits its mask, and may still pin itself elsewhere).
pub fn available_cores() -> usize {
    // SAFETY: sysconf takes a constant and has no side effects.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if online > 0 {
        online as usize
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
}

/// This process's resident memory now and at its peak (VmRSS and VmHWM of
/// /proc/self/status, bytes), if the kernel says.
pub fn resident_memory_bytes() -> Option<(u64, u64)> {
    let m = process_memory(None)?;
    Some((m.rss_bytes, m.peak_bytes))
}

/// A process's resident memory (bytes, from /proc/PID/status).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ProcessMemory {
    /// Resident now (VmRSS) and at its peak (VmHWM).
    pub rss_bytes: u64,
    pub peak_bytes: u64,
    /// Of the resident now: its own memory (RssAnon: heap, stacks), pages of files it
    /// mapped (RssFile: its binary and libraries) and shared memory (RssShmem: the bus).
    pub anon_bytes: u64,
    pub file_bytes: u64,
    pub shmem_bytes: u64,
    /// Resident now with each page counted once however often it is mapped, and shared
    /// pages split between the processes that map them (Pss of /proc/PID/smaps_rollup):
    /// every executor maps the bus segments it uses, so RSS counts those pages again for
    /// each.
    pub pss_bytes: u64,
}

/// The memory of process `pid` (None: this one), if the kernel says.
pub fn process_memory(pid: Option<u32>) -> Option<ProcessMemory> {
    let path = pid.map_or("/proc/self/status".to_string(), |p| {
        format!("/proc/{p}/status")
    });
    let status = std::fs::read_to_string(&path).ok()?;
    let rollup =
        std::fs::read_to_string(path.replace("/status", "/smaps_rollup")).unwrap_or_default();
    let field_of = |text: &str, key: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib * 1024)
    };
    let field = |key: &str| field_of(&status, key);
    Some(ProcessMemory {
        rss_bytes: field("VmRSS:")?,
        peak_bytes: field("VmHWM:")?,
        anon_bytes: field("RssAnon:").unwrap_or(0),
        file_bytes: field("RssFile:").unwrap_or(0),
        shmem_bytes: field("RssShmem:").unwrap_or(0),
        pss_bytes: field_of(&rollup, "Pss:").unwrap_or(0),
    })
}

#[cfg(test)]
mod memory_tests {
    #[test]
    fn resident_memory_is_read_and_the_peak_is_at_least_the_current() {
        let (rss, peak) = super::resident_memory_bytes().expect("Linux reports VmRSS and VmHWM");
        assert!(rss > 1 << 20 && peak >= rss, "{rss} {peak}");
        let own = super::process_memory(Some(std::process::id())).unwrap();
        assert!(
            own.anon_bytes + own.file_bytes + own.shmem_bytes > 0,
            "{own:?}"
        );
        assert!(own.anon_bytes <= own.rss_bytes, "{own:?}");
    }
}

#[cfg(test)]
mod lock_tests {
    use super::MemoryLock;

    #[derive(serde::Deserialize)]
    struct Doc {
        lock_memory: MemoryLock,
    }

    fn parse(value: &str) -> Result<MemoryLock, String> {
        toml::from_str::<Doc>(&format!("lock_memory = {value}"))
            .map(|d| d.lock_memory)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn lock_memory_takes_the_old_flags_and_the_named_modes() {
        assert_eq!(parse("true"), Ok(MemoryLock::All));
        assert_eq!(parse("false"), Ok(MemoryLock::Off));
        assert_eq!(parse("\"all\""), Ok(MemoryLock::All));
        assert_eq!(parse("\"touched\""), Ok(MemoryLock::Touched));
        assert_eq!(parse("\"off\""), Ok(MemoryLock::Off));
        let err = parse("\"some\"").unwrap_err();
        assert!(err.contains("\"touched\"") && err.contains("some"), "{err}");
        assert!(parse("3").is_err());
    }
}
