//! The wheel encoders: quadrature counters read through sysfs, accumulated into ticks that
//! never jump at wraparound.
//!
//! Kernels 4.x show eQEP `n` as `.../4830x180.eqep/position` (a signed 32-bit value);
//! 5.x and later as `/sys/bus/counter/devices/counterN/count0/count` (unsigned, wrapping
//! at `ceiling`). The config names each wheel's eQEP unit (found in the board's layout,
//! [`super::layout::find_eqep`]) or its file, its sign and the counter's modulus.
//!
//! # Wraparound
//!
//! Each reading is brought into `[0, modulus)` (a negative value is the signed view of the
//! same count: -1 is `modulus - 1`), and the change since the previous reading is taken
//! modulo `modulus` into `[-modulus/2, modulus/2)`: the shortest way round. The driver
//! never writes the counter (the course firmware reset it each cycle; a reset between two
//! reads would lose the counts in between). Cumulative ticks are an `i64` from 0 at open.
//! Two reads must be less than half a turn of the counter apart: at 2^32 that is hours of
//! full speed; a small `modulus` (a 16-bit PRU counter) only needs a read every few
//! hundred ms.
//!
//! At open the driver turns the counter on if its `enable` (5.x) or `enabled` (4.x) file
//! says 0, and checks that a `ceiling` file beside it agrees with the configured modulus.
//! A `ceiling` of 0 is the 5.x boot state, not a choice: mainline ti-eqep never sets
//! QPOSMAX at probe, and the count then stays at 0 whatever the wheel does. So 0 is
//! written to `modulus - 1` (4294967295 for the 32-bit eQEP), as `enable` is written to 1.

use super::config::{BbbEncoderConfig, BbbEncodersConfig};
use super::error::BbbError;
use super::layout::{find_eqep, Layout, SysRoot};
use super::sysfs::{self, PolledAttr};
use crate::hardware::{DriverError, Encoders};
use std::path::{Path, PathBuf};

/// Accumulates a wrapping counter's readings into cumulative counts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unwrapper {
    modulus: u64,
    last: u64,
    total: i64,
}

/// Why a reading cannot be a count of the counter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutOfRange {
    pub raw: i64,
    pub modulus: u64,
}

impl std::fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = self.modulus;
        write!(
            f,
            "read {}, which a counter wrapping at {m} cannot hold (0 to {}, or -{} to -1 \
             signed): is `modulus` right?",
            self.raw,
            m - 1,
            m / 2
        )
    }
}

impl Unwrapper {
    /// Starts at 0 from the counter's first reading. `modulus` is at least 2.
    pub fn new(modulus: u64, first_raw: i64) -> Result<Self, OutOfRange> {
        let modulus = modulus.max(2);
        Ok(Self {
            modulus,
            last: normalize(first_raw, modulus)?,
            total: 0,
        })
    }

    /// Takes a new reading; returns the cumulative counts since the first.
    pub fn update(&mut self, raw: i64) -> Result<i64, OutOfRange> {
        let v = normalize(raw, self.modulus)?;
        let m = i128::from(self.modulus);
        let mut delta = (i128::from(v) - i128::from(self.last)).rem_euclid(m);
        if 2 * delta >= m {
            delta -= m;
        }
        self.last = v;
        // |delta| <= modulus / 2 <= 2^61, so the cast is exact.
        self.total = self.total.saturating_add(delta as i64);
        Ok(self.total)
    }

    pub fn total(&self) -> i64 {
        self.total
    }
}

/// `raw` as a count in `[0, modulus)`: unsigned values below the modulus, or the signed
/// (two's complement) view of one, down to `-modulus/2`.
fn normalize(raw: i64, modulus: u64) -> Result<u64, OutOfRange> {
    let out = || OutOfRange { raw, modulus };
    if raw >= 0 {
        let v = raw as u64;
        if v < modulus {
            Ok(v)
        } else {
            Err(out())
        }
    } else {
        let below = raw.unsigned_abs();
        if below <= modulus / 2 {
            Ok(modulus - below)
        } else {
            Err(out())
        }
    }
}

/// One wheel's counter.
#[derive(Debug)]
pub struct EncoderCounter {
    attr: PolledAttr,
    sign: i64,
    unwrap: Unwrapper,
}

/// The count file of a wheel's encoder: the config's `path` under `root`, else its eQEP
/// unit's in `layout`.
pub fn count_file(
    config: &BbbEncoderConfig,
    root: &SysRoot,
    layout: Layout,
) -> Result<PathBuf, BbbError> {
    match &config.path {
        Some(path) => Ok(root.path(path)),
        None => Ok(find_eqep(root, layout, &config.eqep)?.count),
    }
}

impl EncoderCounter {
    /// Finds and opens the counter file, turns the counter on if needed, checks the
    /// ceiling, and takes the first reading as 0.
    pub fn open(
        config: &BbbEncoderConfig,
        root: &SysRoot,
        layout: Layout,
    ) -> Result<Self, BbbError> {
        let path = &count_file(config, root, layout)?;
        Self::open_file(path, config)
    }

    /// Opens the counter file at `path`.
    pub fn open_file(path: &Path, config: &BbbEncoderConfig) -> Result<Self, BbbError> {
        if let Some(dir) = path.parent() {
            enable_counter(dir)?;
            check_ceiling(dir, config.modulus)?;
        }
        let mut attr = PolledAttr::open(path)?;
        let first = attr.read_i64()?;
        let unwrap = Unwrapper::new(config.modulus, first)
            .map_err(|e| BbbError::device(path, e.to_string()))?;
        Ok(Self {
            attr,
            sign: if config.sign < 0 { -1 } else { 1 },
            unwrap,
        })
    }

    /// Cumulative ticks since open, with the wheel's sign.
    pub fn read(&mut self) -> Result<i64, BbbError> {
        let raw = self.attr.read_i64()?;
        let total = self
            .unwrap
            .update(raw)
            .map_err(|e| BbbError::device(self.attr.path(), e.to_string()))?;
        Ok(self.sign * total)
    }

    pub fn path(&self) -> &Path {
        self.attr.path()
    }
}

fn enable_counter(dir: &Path) -> Result<(), BbbError> {
    for name in ["enable", "enabled"] {
        let file = dir.join(name);
        if file.exists() && sysfs::read_trimmed(&file)? == "0" {
            sysfs::write_bytes(&file, b"1")?;
        }
    }
    Ok(())
}

fn check_ceiling(dir: &Path, modulus: u64) -> Result<(), BbbError> {
    let file = dir.join("ceiling");
    if !file.exists() {
        return Ok(());
    }
    let mut ceiling = sysfs::read_i64(&file)?;
    if ceiling == 0 {
        sysfs::write_u64(&file, modulus - 1)?;
        ceiling = sysfs::read_i64(&file)?;
    }
    if i128::from(ceiling) + 1 != i128::from(modulus) {
        let message = format!(
            "reads {ceiling}, so the counter wraps at {}, but the config's modulus is {modulus} \
             (another program set the ceiling: write {} to it, or set `modulus` to match)",
            i128::from(ceiling) + 1,
            modulus - 1
        );
        return Err(BbbError::device(&file, message));
    }
    Ok(())
}

/// Both wheels' counters: the platform's [`Encoders`].
#[derive(Debug)]
pub struct EqepEncoders {
    pub left: EncoderCounter,
    pub right: EncoderCounter,
}

impl EqepEncoders {
    pub fn open(
        config: &BbbEncodersConfig,
        root: &SysRoot,
        layout: Layout,
    ) -> Result<Self, BbbError> {
        Ok(Self {
            left: EncoderCounter::open(&config.left, root, layout)?,
            right: EncoderCounter::open(&config.right, root, layout)?,
        })
    }
}

impl Encoders for EqepEncoders {
    fn read_ticks(&mut self) -> Result<(i64, i64), DriverError> {
        let wrap = |e| DriverError::new("encoders", e);
        Ok((
            self.left.read().map_err(wrap)?,
            self.right.read().map_err(wrap)?,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::super::fake::TempTree;
    use super::*;

    const U32: u64 = 1 << 32;

    #[test]
    fn forward_wraparound_of_an_unsigned_counter_adds_up() {
        let mut u = Unwrapper::new(U32, 4_294_967_290).unwrap();
        assert_eq!(u.update(4_294_967_295).unwrap(), 5);
        assert_eq!(u.update(3).unwrap(), 9);
        assert_eq!(u.update(1000).unwrap(), 1006);
    }

    #[test]
    fn backward_wraparound_of_an_unsigned_counter_subtracts() {
        let mut u = Unwrapper::new(U32, 3).unwrap();
        assert_eq!(u.update(0).unwrap(), -3);
        assert_eq!(u.update(4_294_967_293).unwrap(), -6);
        assert_eq!(u.update(4_294_967_200).unwrap(), -99);
        assert_eq!(u.update(10).unwrap(), 7);
    }

    #[test]
    fn the_signed_view_of_a_32_bit_counter_wraps_both_ways() {
        let mut u = Unwrapper::new(U32, 2_147_483_646).unwrap();
        assert_eq!(u.update(2_147_483_647).unwrap(), 1);
        assert_eq!(u.update(-2_147_483_648).unwrap(), 2);
        assert_eq!(u.update(-2_147_483_640).unwrap(), 10);
        assert_eq!(u.update(2_147_483_600).unwrap(), -46);
        let mut u = Unwrapper::new(U32, -2).unwrap();
        assert_eq!(u.update(1).unwrap(), 3);
        assert_eq!(u.update(-5).unwrap(), -3);
        // The same count seen unsigned is no change.
        assert_eq!(u.update(4_294_967_291).unwrap(), -3);
    }

    #[test]
    fn a_small_modulus_wraps_at_its_own_ceiling() {
        let mut u = Unwrapper::new(1000, 990).unwrap();
        assert_eq!(u.update(10).unwrap(), 20);
        assert_eq!(u.update(995).unwrap(), 5);
        // 499 forward is the longest step taken forward; 500 is taken backward.
        assert_eq!(u.update(494).unwrap(), 504);
        assert_eq!(u.update(994).unwrap(), 4);
    }

    #[test]
    fn a_value_the_counter_cannot_hold_is_an_error() {
        let e = Unwrapper::new(1000, 1000).unwrap_err();
        assert_eq!(
            e,
            OutOfRange {
                raw: 1000,
                modulus: 1000
            }
        );
        let mut u = Unwrapper::new(1000, 0).unwrap();
        assert!(u.update(-501).is_err());
        assert_eq!(u.update(-500).unwrap(), -500);
        assert!(e.to_string().contains("read 1000"), "{e}");
    }

    fn config(tree: &TempTree, rel: &str, sign: i32, modulus: u64) -> BbbEncoderConfig {
        BbbEncoderConfig {
            eqep: "48300180.eqep".into(),
            path: Some(tree.path(rel)),
            sign,
            modulus,
        }
    }

    fn open(config: &BbbEncoderConfig) -> Result<EncoderCounter, BbbError> {
        EncoderCounter::open(config, &SysRoot::real(), Layout::Counter510)
    }

    #[test]
    fn counters_read_from_files_wrap_without_jumps_and_keep_their_sign() {
        let tree = TempTree::new("eqep");
        tree.write("counter0/count0/count", "4294967294\n");
        tree.write("counter0/count0/enable", "0\n");
        tree.write("counter0/count0/ceiling", "4294967295\n");
        tree.write("eqep1/position", "-3\n");
        tree.write("eqep1/enabled", "1\n");
        let mut enc = EqepEncoders::open(
            &BbbEncodersConfig {
                left: config(&tree, "counter0/count0/count", 1, U32),
                right: config(&tree, "eqep1/position", -1, U32),
            },
            &SysRoot::real(),
            Layout::Counter510,
        )
        .unwrap();
        assert_eq!(tree.read("counter0/count0/enable"), "1");
        assert_eq!(enc.read_ticks().unwrap(), (0, 0));
        tree.write("counter0/count0/count", "5\n");
        tree.write("eqep1/position", "4\n");
        assert_eq!(enc.read_ticks().unwrap(), (7, -7));
        tree.write("counter0/count0/count", "4294967295\n");
        tree.write("eqep1/position", "-2147483648\n");
        assert_eq!(enc.read_ticks().unwrap(), (1, -2_147_483_651));
    }

    #[test]
    fn bad_counter_files_name_the_path_and_the_value() {
        let tree = TempTree::new("eqep-bad");
        let missing = config(&tree, "counter9/count0/count", 1, U32);
        let e = open(&missing).unwrap_err().to_string();
        let path = missing.path.as_ref().unwrap();
        assert!(
            e.starts_with(&format!("{}: cannot open", path.display())),
            "{e}"
        );

        tree.write("c/count0/count", "12\n");
        tree.write("c/count0/ceiling", "65535\n");
        let e = open(&config(&tree, "c/count0/count", 1, U32)).unwrap_err();
        assert!(e.to_string().contains("ceiling: reads 65535, so the counter wraps at 65536, but the config's modulus is 4294967296"), "{e}");

        let mut c = open(&config(&tree, "c/count0/count", 1, 65536)).unwrap();
        tree.write("c/count0/count", "banana\n");
        let e = c.read().unwrap_err().to_string();
        assert!(
            e.ends_with("count: read 'banana', which is not an integer"),
            "{e}"
        );
        tree.write("c/count0/count", "70000\n");
        let e = c.read().unwrap_err().to_string();
        assert!(
            e.contains("read 70000, which a counter wrapping at 65536"),
            "{e}"
        );
        tree.write("c/count0/count", "20\n");
        assert_eq!(c.read().unwrap(), 8);
    }

    /// Mainline ti-eqep (drivers/counter/ti-eqep.c) never writes QPOSMAX at probe: after
    /// boot `ceiling` reads 0 and the count stays 0. Opening writes the 32-bit ceiling.
    #[test]
    fn a_ceiling_of_zero_after_boot_is_set_to_the_counters_full_range() {
        let tree = TempTree::new("eqep-ceiling");
        tree.write("c/count0/count", "0\n");
        tree.write("c/count0/ceiling", "0\n");
        tree.write("c/count0/enable", "0\n");
        let mut c = open(&config(&tree, "c/count0/count", 1, U32)).unwrap();
        assert_eq!(tree.read("c/count0/ceiling"), "4294967295");
        assert_eq!(tree.read("c/count0/enable"), "1");
        tree.write("c/count0/count", "4294967290\n");
        assert_eq!(c.read().unwrap(), -6);
    }
}
