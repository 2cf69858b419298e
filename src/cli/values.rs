//! The numbers a command line may carry, checked as clap parses them: every numeric flag
//! and argument names one of these parsers, so a NaN, an infinity, a negative duration or
//! one too long for the clock is refused before the command does anything, with the flag
//! in the message (`invalid value '1e30' for '--timeout-s <S>': ...`).
//!
//! The limits are the runtime's ([`mbot_runtime::duration`]) where they are about time;
//! the rest are named here.

use mbot_runtime::duration::{self, MAX_DURATION_S};

/// The slowest and fastest a recording can be replayed in real time: at 1/1000 a 10 min
/// recording already takes a week.
pub const MIN_REPLAY_SPEED: f64 = 1e-3;
pub const MAX_REPLAY_SPEED: f64 = 1e3;

/// The most simulated time one lockstep run may cover: a day. A lockstep run costs wall
/// time in proportion (a day of the full stack is about an hour here), so a longer one is
/// a mistake more often than a wish; run several instead.
pub const MAX_SIM_S: f64 = 24.0 * 3600.0;

/// A whole count from `min` to `max` (`--trials`, `--repeats`, `--particles`): a count
/// beyond its limit would run for days or allocate what the machine does not have.
pub fn count(min: u64, max: u64) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(min..=max)
}

/// [`count`] for a `u32` field.
pub fn count_u32(min: u64, max: u64) -> clap::builder::RangedU64ValueParser<u32> {
    clap::builder::RangedU64ValueParser::<u32>::new().range(min..=max)
}

/// The most trials of one `sim localize` run, and repeats of one benchmark.
pub const MAX_TRIALS: u64 = 1000;
pub const MAX_REPEATS: u64 = 100_000;

fn number(text: &str) -> Result<f64, String> {
    text.trim()
        .parse::<f64>()
        .map_err(|_| format!("not a number: '{text}'"))
}

/// `text` as a number that `ok` accepts, else the refusal: what it `must` be, and the
/// value as it was typed.
fn parse(text: &str, ok: impl Fn(f64) -> bool, must: &str) -> Result<f64, String> {
    let v = number(text)?;
    if ok(v) {
        Ok(v)
    } else {
        Err(format!("must be {must}, got {}", text.trim()))
    }
}

/// A finite number that a message's `f32` carries without becoming infinite.
pub fn finite(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| v.is_finite() && v.abs() <= f64::from(f32::MAX),
        "a finite number (at most 3.4e38 either way)",
    )
}

/// The farthest a goal may lie from the map's origin: 1000 km, beyond any map a robot
/// could hold (a 4096-cell map at 10 m a cell is 41 km).
pub const MAX_COORDINATE_M: f64 = 1e6;

/// A coordinate or angle of a goal: finite, at most [`MAX_COORDINATE_M`] either way.
pub fn coordinate(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| v.is_finite() && v.abs() <= MAX_COORDINATE_M,
        "a finite number within ±1000000",
    )
}

/// A length above zero, at most [`MAX_COORDINATE_M`].
pub fn length_m(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| v > 0.0 && v <= MAX_COORDINATE_M,
        "a positive length in metres, at most 1000000",
    )
}

/// A finite number above zero.
pub fn positive(text: &str) -> Result<f64, String> {
    parse(text, |v| v.is_finite() && v > 0.0, "a positive number")
}

/// A duration in seconds, above zero and at most [`MAX_DURATION_S`] (366 days).
pub fn seconds(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| duration::positive_ns_from_s("", v).is_ok(),
        "a positive number of seconds, at most 31622400 (366 days)",
    )
}

/// A duration in seconds that may be 0 (no wait, no settling), at most [`MAX_DURATION_S`].
pub fn seconds_or_zero(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| duration::ns_from_s("", v).is_ok(),
        "0 or more seconds, at most 31622400 (366 days)",
    )
}

/// Simulated seconds for a lockstep run: above zero, at most [`MAX_SIM_S`].
pub fn sim_seconds(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| v > 0.0 && v <= MAX_SIM_S,
        "a positive number of simulated seconds, at most 86400 (a day) for one lockstep run",
    )
}

/// Simulated seconds that may be 0 (no settling), at most [`MAX_SIM_S`].
pub fn sim_seconds_or_zero(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| (0.0..=MAX_SIM_S).contains(&v),
        "0 or more simulated seconds, at most 86400 (a day) for one lockstep run",
    )
}

/// A signed time offset in seconds, at most [`MAX_DURATION_S`] either way.
pub fn offset_seconds(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| v.is_finite() && v.abs() <= MAX_DURATION_S,
        "a number of seconds within ±31622400 (366 days)",
    )
}

/// A rate in Hz, above zero and at most [`duration::MAX_RATE_HZ`].
pub fn rate_hz(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| duration::period_ns_from_hz("", v).is_ok(),
        "a rate in Hz, above 3.2e-8 (one a year) and at most 1000000",
    )
}

/// A real-time replay's speed factor, [`MIN_REPLAY_SPEED`] to [`MAX_REPLAY_SPEED`].
pub fn replay_speed(text: &str) -> Result<f64, String> {
    parse(
        text,
        |v| (MIN_REPLAY_SPEED..=MAX_REPLAY_SPEED).contains(&v),
        "a factor between 0.001 and 1000",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOSTILE: [&str; 8] = ["nan", "inf", "-inf", "-1", "1e30", "1e400", "", "x"];

    #[test]
    fn every_parser_refuses_nan_infinities_huge_and_garbage() {
        type Parser = fn(&str) -> Result<f64, String>;
        let parsers: [(&str, Parser); 11] = [
            ("sim_seconds_or_zero", sim_seconds_or_zero),
            ("length_m", length_m),
            ("coordinate", coordinate),
            ("sim_seconds", sim_seconds),
            ("finite", finite),
            ("positive", positive),
            ("seconds", seconds),
            ("seconds_or_zero", seconds_or_zero),
            ("offset_seconds", offset_seconds),
            ("rate_hz", rate_hz),
            ("replay_speed", replay_speed),
        ];
        for (name, parse) in parsers {
            for text in HOSTILE {
                // A negative offset or number is fine where the sign means something, and
                // a plain number may be large.
                let fine = match (name, text) {
                    ("finite" | "offset_seconds" | "coordinate", "-1") => Some(-1.0),
                    ("finite" | "positive", "1e30") => Some(1e30),
                    _ => None,
                };
                if let Some(v) = fine {
                    assert_eq!(parse(text), Ok(v), "{name}");
                    continue;
                }
                let e = parse(text).expect_err(&format!("{name}({text:?})"));
                assert!(!e.is_empty(), "{name}({text:?})");
            }
        }
    }

    #[test]
    fn values_at_the_limits_pass_and_just_past_them_are_refused() {
        assert_eq!(seconds("31622400"), Ok(MAX_DURATION_S));
        assert!(seconds("31622401").unwrap_err().contains("366 days"));
        assert_eq!(seconds_or_zero("0"), Ok(0.0));
        assert_eq!(sim_seconds("86400"), Ok(MAX_SIM_S));
        assert!(sim_seconds("86401").unwrap_err().contains("a day"));
        // The limits in the messages are the constants'.
        assert_eq!(MAX_DURATION_S, 31_622_400.0);
        assert!((1.0 / MAX_DURATION_S - 3.2e-8).abs() < 1e-9);
        assert_eq!(duration::MAX_RATE_HZ, 1e6);
        assert_eq!((MIN_REPLAY_SPEED, MAX_REPLAY_SPEED), (0.001, 1000.0));
        assert_eq!(
            seconds("1e30").unwrap_err(),
            "must be a positive number of seconds, at most 31622400 (366 days), got 1e30"
        );
        assert!(seconds("0").is_err());
        assert_eq!(rate_hz("1000000"), Ok(1e6));
        assert!(rate_hz("1000001").is_err());
        assert_eq!(replay_speed("0.001"), Ok(0.001));
        assert!(replay_speed("1e-30")
            .unwrap_err()
            .contains("between 0.001 and 1000"));
        assert!(replay_speed("1001").is_err());
        // 1e39 is a finite f64 but an infinite f32 on the wire.
        assert!(finite("1e39").unwrap_err().contains("finite"));
        assert_eq!(finite(" 0.25 "), Ok(0.25));
        assert_eq!(coordinate("-1000000"), Ok(-MAX_COORDINATE_M));
        assert!(coordinate("1000001").is_err());
    }
}
