//! Checked conversions of the time quantities users type: seconds as decimals, microseconds as
//! integers. Every command-line flag and scenario key of a duration goes through these, so a
//! negative, non-finite or overflowing value is a clear error, never a panic or a wrap.

use std::time::Duration;

/// The longest duration any flag may ask for: a day is far beyond any run of this rig.
pub const MAX_DURATION: Duration = Duration::from_secs(86_400);

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    #[error("'{0}' is not a number")]
    NotANumber(String),
    #[error("{0} is not a finite, non-negative duration")]
    Invalid(f64),
    #[error("{value} is longer than the limit of {limit_s} s")]
    TooLong { value: String, limit_s: u64 },
    #[error("{0} µs does not fit in nanoseconds")]
    Overflow(u64),
}

/// Seconds (finite, ≥ 0, at most [`MAX_DURATION`]) as a [`Duration`].
pub fn seconds(value: f64) -> Result<Duration, UnitError> {
    if !(value.is_finite() && value >= 0.0) {
        return Err(UnitError::Invalid(value));
    }
    if value > MAX_DURATION.as_secs_f64() {
        return Err(UnitError::TooLong {
            value: format!("{value} s"),
            limit_s: MAX_DURATION.as_secs(),
        });
    }
    Ok(Duration::from_secs_f64(value))
}

/// Microseconds as nanoseconds, at most [`MAX_DURATION`].
pub fn micros_to_ns(us: u64) -> Result<u64, UnitError> {
    let ns = us.checked_mul(1_000).ok_or(UnitError::Overflow(us))?;
    if ns > MAX_DURATION.as_nanos() as u64 {
        return Err(UnitError::TooLong {
            value: format!("{us} µs"),
            limit_s: MAX_DURATION.as_secs(),
        });
    }
    Ok(ns)
}

/// A clap value parser for a flag in seconds.
pub fn parse_seconds(s: &str) -> Result<Duration, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| UnitError::NotANumber(s.to_string()).to_string())?;
    seconds(v).map_err(|e| e.to_string())
}

/// A clap value parser for a flag in milliseconds (a decimal).
pub fn parse_millis(s: &str) -> Result<Duration, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| UnitError::NotANumber(s.to_string()).to_string())?;
    seconds(v / 1e3).map_err(|e| e.to_string())
}

/// A clap value parser for a flag in microseconds, giving nanoseconds.
pub fn parse_micros(s: &str) -> Result<u64, String> {
    let v: u64 = s
        .trim()
        .parse()
        .map_err(|_| UnitError::NotANumber(s.to_string()).to_string())?;
    micros_to_ns(v).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_durations_are_errors_not_panics() {
        for bad in ["-1", "NaN", "inf", "1e30", "x", ""] {
            assert!(parse_seconds(bad).is_err(), "{bad} accepted");
        }
        assert_eq!(parse_seconds("2.5").unwrap(), Duration::from_millis(2500));
        assert_eq!(parse_seconds("0").unwrap(), Duration::ZERO);
        for bad in ["18446744073709552", "18446744073709551615", "-3", "1.5"] {
            assert!(parse_micros(bad).is_err(), "{bad} accepted");
        }
        assert_eq!(parse_micros("1000").unwrap(), 1_000_000);
        assert_eq!(parse_millis("20").unwrap(), Duration::from_millis(20));
        assert!(parse_millis("-1").is_err());
    }
}
