//! The board as each kernel generation shows it: a sysfs tree with the real nesting, the
//! `device` links and the boot-time values, a thread that plays the PWM core's export and
//! unexport, and GPIO chips that answer the ioctls each kernel has.
//!
//! The facts each fake holds, and where they come from:
//! - 4.19-ti (the course images): PWM under `ocp/48302000.epwmss/48302200.pwm/pwm`
//!   (librobotcontrol's pwm.c), eQEP as platform devices with `enabled` and `position`
//!   (librobotcontrol's encoder_eqep.c), no IMU node in the device tree, GPIO v1 only:
//!   `gpio_ioctl` answers the v2 numbers with EINVAL.
//! - 5.10-ti: PWM under `ocp/48000000.interconnect/48000000.interconnect:segment@300000/
//!   48302000.target-module/48302000.epwmss/48302200.pwm/pwm` (BeagleBoard-DeviceTrees
//!   v5.10.x-ti am33xx-l4.dtsi); eQEP through the counter subsystem, numbered in probe
//!   order (here counter0 is eQEP1: nothing may assume counter0 is eQEP0), devices
//!   named `48300180.counter` after the 5.10 tree's `counter@180` nodes, with
//!   `ceiling` 0 after boot (mainline ti-eqep never sets QPOSMAX) and `enable` 0;
//!   `invensense,mpu9250@68` declared on i2c2, with inv-mpu6050 bound to 2-0068; GPIO
//!   v1 and v2.
//! - Both: ehrpwm1's channel 1 left exported at 20 ms with a 1.5 ms duty (what a servo
//!   overlay or an earlier program leaves), which the ehrpwm driver's shared period
//!   register makes the driver's 25 kHz refuse until it is unexported.

use super::super::gpio::{Abi, ChipInfo, ChipOpener, GpioChip, LineInfo, OutputLine};
use super::super::layout::SysRoot;
use super::{lock, FakeLine, TempTree};
use crate::bbb::error::BbbError;
use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// A kernel generation of the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    K419,
    K510,
}

impl Kernel {
    fn release(self) -> &'static str {
        match self {
            Kernel::K419 => "4.19.94-ti-r42",
            Kernel::K510 => "5.10.168-ti-r71",
        }
    }

    /// The eQEP's device name: 4.19's node is `eqep@48300180`, 5.10's `counter@180`.
    fn eqep_device(self, eqep: &str) -> String {
        match self {
            Kernel::K419 => eqep.to_string(),
            Kernel::K510 => eqep.replace(".eqep", ".counter"),
        }
    }

    fn ocp(self, module: &str) -> String {
        match self {
            Kernel::K419 => format!("sys/devices/platform/ocp/{module}.epwmss"),
            Kernel::K510 => format!(
                "sys/devices/platform/ocp/48000000.interconnect/\
                 48000000.interconnect:segment@300000/{module}.target-module/{module}.epwmss"
            ),
        }
    }
}

/// (epwmss module, PWM device, eQEP device, pwmchip number on 4.19, on 5.10).
const SUBSYSTEMS: [(&str, &str, &str, u32, u32); 3] = [
    ("48300000", "48300200.pwm", "48300180.eqep", 0, 2),
    ("48302000", "48302200.pwm", "48302180.eqep", 2, 4),
    ("48304000", "48304200.pwm", "48304180.eqep", 4, 0),
];
/// Which counterN each eQEP gets on 5.10 (probe order, not address order).
const COUNTER_OF_EQEP: [u32; 3] = [2, 0, 1];

/// A board's tree, its PWM "kernel" thread running until dropped.
pub struct BoardTree {
    pub tree: TempTree,
    pub kernel: Kernel,
    events: Arc<Mutex<Vec<String>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl BoardTree {
    pub fn new(kernel: Kernel) -> Self {
        let tree = TempTree::new(match kernel {
            Kernel::K419 => "k419",
            Kernel::K510 => "k510",
        });
        tree.write(
            "proc/sys/kernel/osrelease",
            &format!("{}\n", kernel.release()),
        );
        let mut chips = Vec::new();
        for (i, (module, pwm, eqep, n419, n510)) in SUBSYSTEMS.iter().enumerate() {
            let n = if kernel == Kernel::K419 { *n419 } else { *n510 };
            let base = kernel.ocp(module);
            let chip = tree.pwm_chip(&format!("{base}/{pwm}/pwm"), n, 2);
            link(
                &tree,
                &format!("{chip}/device"),
                "../../../".to_string() + pwm,
            );
            link(&tree, &format!("sys/class/pwm/pwmchip{n}"), up(3, &chip));
            chips.push((tree.path(&chip), n));
            let eqep_dir = format!("{base}/{}", kernel.eqep_device(eqep));
            match kernel {
                Kernel::K419 => {
                    tree.write(&format!("{eqep_dir}/enabled"), "0\n");
                    tree.write(&format!("{eqep_dir}/position"), "0\n");
                    let devices = "sys/bus/platform/devices";
                    link(&tree, &format!("{devices}/{eqep}"), up(4, &eqep_dir));
                }
                Kernel::K510 => {
                    let counter = format!("{eqep_dir}/counter{}", COUNTER_OF_EQEP[i]);
                    for (file, value) in [("count", "0"), ("ceiling", "0"), ("enable", "0")] {
                        tree.write(&format!("{counter}/count0/{file}"), &format!("{value}\n"));
                    }
                    tree.write(&format!("{counter}/count0/function"), "quadrature x4\n");
                    // ti-eqep names its counter after its device.
                    tree.write(
                        &format!("{counter}/name"),
                        &format!("{}\n", kernel.eqep_device(eqep)),
                    );
                    let bus = format!("sys/bus/counter/devices/counter{}", COUNTER_OF_EQEP[i]);
                    link(&tree, &bus, up(4, &counter));
                }
            }
        }
        let name = move |ch: u32, n: u32| match kernel {
            Kernel::K419 => format!("pwm-{n}:{ch}"),
            Kernel::K510 => format!("pwm{ch}"),
        };
        // ehrpwm1's channel 1, left exported at another period.
        let (ehrpwm1, n1) = chips[1].clone();
        let left = ehrpwm1.join(name(1, n1));
        std::fs::create_dir_all(&left).unwrap();
        for (file, value) in [
            ("period", "20000000"),
            ("duty_cycle", "1500000"),
            ("enable", "1"),
            ("polarity", "normal"),
        ] {
            std::fs::write(left.join(file), format!("{value}\n")).unwrap();
        }
        if kernel == Kernel::K510 {
            let dev = "sys/devices/platform/ocp/48000000.interconnect/\
                       48000000.interconnect:segment@100000/4819c000.target-module/\
                       4819c000.i2c/i2c-2/2-0068";
            tree.write(&format!("{dev}/name"), "mpu9250\n");
            tree.mkdir("sys/bus/i2c/drivers/inv-mpu6050-i2c");
            let driver = up(10, "sys/bus/i2c/drivers/inv-mpu6050-i2c");
            link(&tree, &format!("{dev}/driver"), driver);
            link(&tree, "sys/bus/i2c/devices/2-0068", up(4, dev));
        }
        for dev in [
            "dev/gpiochip0",
            "dev/gpiochip1",
            "dev/gpiochip2",
            "dev/gpiochip3",
        ] {
            tree.write(dev, "");
        }
        let events = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (events, stop) = (events.clone(), stop.clone());
            std::thread::spawn(move || pwm_core(&chips, name, &events, &stop))
        };
        Self {
            tree,
            kernel,
            events,
            stop,
            thread: Some(thread),
        }
    }

    pub fn root(&self) -> SysRoot {
        SysRoot::at(self.tree.root())
    }

    /// Exports and unexports the PWM core carried out, in order ("export pwmchip4 1").
    pub fn pwm_events(&self) -> Vec<String> {
        lock(&self.events).clone()
    }

    /// A file of ehrpwm1's channel `channel`, wherever this kernel puts it.
    pub fn ehrpwm1_file(&self, channel: u32, file: &str) -> PathBuf {
        let (module, pwm, _, n419, n510) = SUBSYSTEMS[1];
        let (n, dir) = match self.kernel {
            Kernel::K419 => (n419, format!("pwm-{n419}:{channel}")),
            Kernel::K510 => (n510, format!("pwm{channel}")),
        };
        let chip = format!("{}/{pwm}/pwm/pwmchip{n}", self.kernel.ocp(module));
        self.tree.path(&format!("{chip}/{dir}/{file}"))
    }

    /// The count folder of eQEP unit `unit` (0 for E1).
    pub fn eqep_dir(&self, unit: usize) -> PathBuf {
        let (module, _, eqep, _, _) = SUBSYSTEMS[unit];
        let dir = format!(
            "{}/{}",
            self.kernel.ocp(module),
            self.kernel.eqep_device(eqep)
        );
        match self.kernel {
            Kernel::K419 => self.tree.path(&dir),
            Kernel::K510 => self
                .tree
                .path(&format!("{dir}/counter{}/count0", COUNTER_OF_EQEP[unit])),
        }
    }

    /// Sets eQEP unit `unit`'s count, as the wheel turning would.
    pub fn set_count(&self, unit: usize, count: i64) {
        let file = match self.kernel {
            Kernel::K419 => "position",
            Kernel::K510 => "count",
        };
        std::fs::write(self.eqep_dir(unit).join(file), format!("{count}\n")).unwrap();
    }
}

impl Drop for BoardTree {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A relative link target like the kernel's: up `levels` folders (the link's own folder's
/// depth, back to the tree's top), then down to `rel`.
fn up(levels: usize, rel: &str) -> String {
    "../".repeat(levels) + rel
}

fn link(tree: &TempTree, rel: &str, target: String) {
    let path = tree.path(rel);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    symlink(target, &path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

/// Plays the PWM core: a number written to `export` makes the channel's folder (made
/// aside and renamed in, as the kernel's appear whole), one written to `unexport`
/// removes it. Each write is taken once and the file emptied.
fn pwm_core(
    chips: &[(PathBuf, u32)],
    name: impl Fn(u32, u32) -> String,
    events: &Mutex<Vec<String>>,
    stop: &AtomicBool,
) {
    while !stop.load(Ordering::SeqCst) {
        for (chip, n) in chips {
            for verb in ["unexport", "export"] {
                let file = chip.join(verb);
                let Ok(text) = std::fs::read_to_string(&file) else {
                    continue;
                };
                let Ok(ch) = text.trim().parse::<u32>() else {
                    continue;
                };
                let _ = std::fs::write(&file, "");
                let dir = chip.join(name(ch, *n));
                if verb == "export" {
                    let staging = chip.join(".staging");
                    let _ = std::fs::create_dir_all(&staging);
                    for (f, v) in [
                        ("period", "0"),
                        ("duty_cycle", "0"),
                        ("enable", "0"),
                        ("polarity", "normal"),
                    ] {
                        let _ = std::fs::write(staging.join(f), format!("{v}\n"));
                    }
                    let _ = std::fs::rename(&staging, &dir);
                } else {
                    let _ = std::fs::remove_dir_all(&dir);
                }
                lock(events).push(format!("{verb} pwmchip{n} {ch}"));
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

#[derive(Debug, Default)]
struct GpioState {
    /// (chip, line, ABI used, the line) for every granted request.
    granted: Vec<(PathBuf, u32, Abi, FakeLine)>,
    /// v2 ioctls a 4.19 kernel refused.
    v2_refused: usize,
    /// Lines someone else holds: (chip, line, consumer).
    held: Vec<(PathBuf, u32, String)>,
}

/// The board's four GPIO banks as `kernel` serves them: 32 lines each, v2 ioctls
/// refused with EINVAL on 4.19.
#[derive(Debug, Clone)]
pub struct FakeChips {
    kernel: Kernel,
    state: Arc<Mutex<GpioState>>,
}

impl FakeChips {
    pub fn new(kernel: Kernel) -> Self {
        Self {
            kernel,
            state: Arc::default(),
        }
    }

    /// Someone else holds `line` of `chip`.
    pub fn hold(&self, chip: &str, line: u32, consumer: &str) {
        lock(&self.state)
            .held
            .push((PathBuf::from(chip), line, consumer.to_string()));
    }

    /// Every granted request: chip, line, ABI.
    pub fn granted(&self) -> Vec<(PathBuf, u32, Abi)> {
        let s = lock(&self.state);
        s.granted
            .iter()
            .map(|(c, l, a, _)| (c.clone(), *l, *a))
            .collect()
    }

    /// The line granted for `line` of `chip`.
    pub fn line(&self, chip: &str, line: u32) -> FakeLine {
        let s = lock(&self.state);
        s.granted
            .iter()
            .find(|(c, l, _, _)| c == Path::new(chip) && *l == line)
            .map(|(_, _, _, f)| f.clone())
            .unwrap_or_else(|| panic!("no request granted for line {line} of {chip}"))
    }

    /// How many v2 ioctls the kernel refused.
    pub fn v2_refused(&self) -> usize {
        lock(&self.state).v2_refused
    }
}

impl ChipOpener for FakeChips {
    fn open_chip(&mut self, path: &Path) -> Result<Box<dyn GpioChip>, BbbError> {
        let bank = [
            "/dev/gpiochip0",
            "/dev/gpiochip1",
            "/dev/gpiochip2",
            "/dev/gpiochip3",
        ]
        .iter()
        .position(|c| Path::new(c) == path);
        let Some(bank) = bank else {
            let e = std::io::Error::from_raw_os_error(libc::ENOENT);
            return Err(BbbError::io(path, "cannot open the GPIO chip", e));
        };
        Ok(Box::new(FakeChip {
            path: path.to_path_buf(),
            bank,
            chips: self.clone(),
        }))
    }
}

struct FakeChip {
    path: PathBuf,
    bank: usize,
    chips: FakeChips,
}

const BANK_ADDRESSES: [&str; 4] = ["44e07000", "4804c000", "481ac000", "481ae000"];

impl FakeChip {
    fn refuses(&self, abi: Abi) -> Option<std::io::Error> {
        if abi == Abi::V2 && self.chips.kernel == Kernel::K419 {
            lock(&self.chips.state).v2_refused += 1;
            return Some(std::io::Error::from_raw_os_error(libc::EINVAL));
        }
        None
    }

    fn holder(&self, line: u32) -> Option<String> {
        let s = lock(&self.chips.state);
        let held = s
            .held
            .iter()
            .find(|(c, l, _)| *c == self.path && *l == line);
        let ours = s
            .granted
            .iter()
            .any(|(c, l, _, _)| *c == self.path && *l == line);
        held.map(|(_, _, who)| who.clone())
            .or_else(|| ours.then(|| "mbot".to_string()))
    }
}

impl GpioChip for FakeChip {
    fn path(&self) -> &Path {
        &self.path
    }

    fn info(&self) -> Result<ChipInfo, std::io::Error> {
        Ok(ChipInfo {
            name: format!("gpiochip{}", self.bank),
            label: format!("{}.gpio", BANK_ADDRESSES[self.bank]),
            lines: 32,
        })
    }

    fn line_info(&self, abi: Abi, line: u32) -> Result<LineInfo, std::io::Error> {
        if let Some(e) = self.refuses(abi) {
            return Err(e);
        }
        if line >= 32 {
            return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
        }
        let holder = self.holder(line);
        Ok(LineInfo {
            name: String::new(),
            used: holder.is_some(),
            consumer: holder.unwrap_or_default(),
        })
    }

    fn request_output(
        &self,
        abi: Abi,
        line: u32,
        initial_high: bool,
    ) -> Result<Box<dyn OutputLine>, std::io::Error> {
        if let Some(e) = self.refuses(abi) {
            return Err(e);
        }
        if self.holder(line).is_some() {
            return Err(std::io::Error::from_raw_os_error(libc::EBUSY));
        }
        let mut fake = FakeLine::default();
        let _ = fake.set(initial_high);
        lock(&self.chips.state)
            .granted
            .push((self.path.clone(), line, abi, fake.clone()));
        Ok(Box::new(fake))
    }
}
