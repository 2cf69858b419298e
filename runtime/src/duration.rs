//! Seconds and rates into the runtime's time units: the one checked conversion.
//!
//! A duration typed by a user, written in a config or read from a log is an `f64` of
//! seconds. Turned into nanoseconds with a bare `as u64`, NaN becomes 0 and 1e30 becomes
//! `u64::MAX`; turned into a `Duration` or added to an `Instant`, a huge value panics. So
//! every conversion goes through here, and every duration has one documented ceiling,
//! [`MAX_DURATION_S`]: long enough for any run of a robot, short enough that a clock
//! reading plus it never overflows (not `Instant`, not a `u64` of nanoseconds).
//!
//! The refusals are [`Invalid`] values naming the key or flag, as every other refused
//! setting is, so whoever read the value adds where it was.

use crate::config::Invalid;
use std::time::{Duration, Instant};

/// The longest duration, timeout or period accepted anywhere: 366 days.
pub const MAX_DURATION_S: f64 = 366.0 * 24.0 * 3600.0;

/// The fastest rate of anything periodic (a 1 µs period): faster is no rate a robot runs.
pub const MAX_RATE_HZ: f64 = 1e6;

fn refuse(key: &str, what: &str, seconds: f64) -> Invalid {
    Invalid::new(
        key,
        format!("must be {what} seconds, at most {MAX_DURATION_S} (366 days), got {seconds}"),
    )
}

/// `seconds` (0 allowed) as nanoseconds.
pub fn ns_from_s(key: &str, seconds: f64) -> Result<u64, Invalid> {
    if seconds.is_finite() && (0.0..=MAX_DURATION_S).contains(&seconds) {
        // In range: at most 3.2e16 ns, exact to well under a nanosecond's rounding.
        Ok((seconds * 1e9).round() as u64)
    } else {
        Err(refuse(key, "a number of", seconds))
    }
}

/// `seconds`, above zero, as nanoseconds (at least 1).
pub fn positive_ns_from_s(key: &str, seconds: f64) -> Result<u64, Invalid> {
    if seconds > 0.0 {
        ns_from_s(key, seconds).map(|ns| ns.max(1))
    } else {
        Err(refuse(key, "a positive number of", seconds))
    }
}

/// `seconds`, above zero, as a `Duration`; one that can be added to any `Instant` now.
pub fn duration_from_s(key: &str, seconds: f64) -> Result<Duration, Invalid> {
    positive_ns_from_s(key, seconds).map(Duration::from_nanos)
}

/// A duration the code computed itself (a timeout grown with a path's length, a random
/// wait) as nanoseconds, held to [0, [`MAX_DURATION_S`]]: NaN and negatives give 0. For
/// values that entered from outside, use a checked conversion, which refuses instead.
pub fn saturating_ns_from_s(seconds: f64) -> u64 {
    if seconds.is_nan() {
        return 0;
    }
    (seconds.clamp(0.0, MAX_DURATION_S) * 1e9).round() as u64
}

/// The instant `seconds` from now (above zero).
pub fn deadline_from_s(key: &str, seconds: f64) -> Result<Instant, Invalid> {
    let d = duration_from_s(key, seconds)?;
    Instant::now()
        .checked_add(d)
        .ok_or_else(|| refuse(key, "a shorter", seconds))
}

/// The period of `rate_hz` in nanoseconds: a rate above zero and at most [`MAX_RATE_HZ`],
/// whose period is at most [`MAX_DURATION_S`].
pub fn period_ns_from_hz(key: &str, rate_hz: f64) -> Result<u64, Invalid> {
    let min_hz = 1.0 / MAX_DURATION_S;
    if rate_hz.is_finite() && (min_hz..=MAX_RATE_HZ).contains(&rate_hz) {
        Ok((1e9 / rate_hz).round() as u64)
    } else {
        Err(Invalid::new(
            key,
            format!("must be a rate between {min_hz:.3e} and {MAX_RATE_HZ} Hz, got {rate_hz}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_convert_to_nanoseconds_rounded() {
        assert_eq!(ns_from_s("t", 0.0), Ok(0));
        assert_eq!(ns_from_s("t", 1.5), Ok(1_500_000_000));
        // 0.1 s is 99_999_999.99... ns in binary: rounded, not truncated.
        assert_eq!(ns_from_s("t", 0.1), Ok(100_000_000));
        assert_eq!(positive_ns_from_s("t", 1e-12), Ok(1));
        let max = ns_from_s("t", MAX_DURATION_S).unwrap();
        assert_eq!(max, 31_622_400_000_000_000);
    }

    #[test]
    fn nan_infinite_negative_and_huge_durations_are_refused_with_the_key() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, 1e30, 1e19] {
            let e = ns_from_s("--timeout-s", bad).unwrap_err();
            assert_eq!(e.key, "--timeout-s");
            assert!(e.message.contains("366 days"), "{e}");
            assert!(duration_from_s("--timeout-s", bad).is_err());
            assert!(deadline_from_s("--timeout-s", bad).is_err());
        }
        assert!(ns_from_s("t", MAX_DURATION_S * (1.0 + 1e-15)).is_err());
        let e = positive_ns_from_s("t", 0.0).unwrap_err();
        assert!(e.message.contains("positive"), "{e}");
    }

    #[test]
    fn computed_durations_saturate_at_the_limits() {
        assert_eq!(saturating_ns_from_s(2.0), 2_000_000_000);
        assert_eq!(saturating_ns_from_s(f64::NAN), 0);
        assert_eq!(saturating_ns_from_s(-3.0), 0);
        assert_eq!(
            saturating_ns_from_s(f64::INFINITY),
            ns_from_s("t", MAX_DURATION_S).unwrap()
        );
    }

    #[test]
    fn the_longest_duration_fits_after_any_clock_reading() {
        // CLOCK_MONOTONIC counts from boot: centuries of uptime still leave room.
        let max = ns_from_s("t", MAX_DURATION_S).unwrap();
        assert!(crate::clock::monotonic_ns().checked_add(max).is_some());
        assert!(u64::MAX / 2 > max);
        assert!(deadline_from_s("t", MAX_DURATION_S).is_ok());
    }

    #[test]
    fn rates_convert_to_periods_within_their_limits() {
        assert_eq!(period_ns_from_hz("rate_hz", 50.0), Ok(20_000_000));
        assert_eq!(period_ns_from_hz("rate_hz", MAX_RATE_HZ), Ok(1_000));
        for bad in [0.0, -5.0, f64::NAN, f64::INFINITY, 1e7, 1e-9] {
            let e = period_ns_from_hz("rate_hz", bad).unwrap_err();
            assert_eq!(e.key, "rate_hz", "{bad}");
        }
    }
}
