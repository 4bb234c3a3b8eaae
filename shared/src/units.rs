//! Checked conversions of the time quantities users type: seconds as decimals, microseconds as
//! integers. Every command-line flag and scenario key of a duration goes through these, so a
//! negative, non-finite or overflowing value is a clear error, never a panic or a wrap.

use std::time::Duration;

/// The longest duration any flag may ask for: a day is far beyond any run of this rig.
pub const MAX_DURATION: Duration = Duration::from_secs(86_400);

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    #[error("{} is not a number", quote(.0))]
    NotANumber(String),
    #[error("{} is not a finite, non-negative duration", show(*.0))]
    Invalid(f64),
    #[error("{value} is longer than the limit of {limit_s} s")]
    TooLong { value: String, limit_s: u64 },
    #[error("{0} µs does not fit in nanoseconds")]
    Overflow(u64),
}

/// A number as a message shows it: plainly when it reads well so (`20`, `0.001`), in
/// scientific notation when plain digits would run to hundreds (`1e308`, `5e-324`).
pub fn show(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The most characters of a user's text an error message echoes.
pub const ECHO_CHARS: usize = 60;

/// A user's text as an error message echoes it: in backticks, control characters (a NUL, a
/// newline) escaped, at most [`ECHO_CHARS`] characters of it and then how long it was, so a
/// 50 MB token is named, not printed.
pub fn quote(s: &str) -> String {
    let mut out = String::from("`");
    let mut shown = 0;
    let mut chars = s.chars().peekable();
    while let Some(&c) = chars.peek() {
        let piece: String = if c.is_control() {
            c.escape_default().collect()
        } else {
            c.into()
        };
        if shown + piece.chars().count() > ECHO_CHARS {
            break;
        }
        shown += piece.chars().count();
        out.push_str(&piece);
        chars.next();
    }
    out.push('`');
    if chars.peek().is_some() {
        out.push_str(&format!("… ({} bytes in all)", s.len()));
    }
    out
}

/// The longest an error message gets on the terminal (characters): what a user's input can
/// put into one (a TOML parser quoting a 50 MB line) is cut there, with its length said.
pub const MAX_MESSAGE_CHARS: usize = 2000;

/// An error as the terminal shows it: its chain of causes, each said once (a cause already
/// in the text of the error it caused is not repeated, as `{:#}` would), the whole at most
/// [`MAX_MESSAGE_CHARS`]. For an `anyhow::Error` pass `e.as_ref()`.
pub fn error_message(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = String::new();
    for cause in std::iter::successors(Some(e), |e| e.source()) {
        let m = cause.to_string();
        if m.is_empty() || text.contains(&m) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&m);
    }
    match text.char_indices().nth(MAX_MESSAGE_CHARS) {
        Some((cut, _)) => format!("{}… ({} bytes in all)", &text[..cut], text.len()),
        None => text,
    }
}

/// Seconds (finite, ≥ 0, at most [`MAX_DURATION`]) as a [`Duration`].
pub fn seconds(value: f64) -> Result<Duration, UnitError> {
    if !(value.is_finite() && value >= 0.0) {
        return Err(UnitError::Invalid(value));
    }
    if value > MAX_DURATION.as_secs_f64() {
        return Err(UnitError::TooLong {
            value: format!("{} s", show(value)),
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
        assert_eq!(
            parse_seconds("1e300").unwrap_err(),
            "1e300 s is longer than the limit of 86400 s"
        );
        let long = "\0".repeat(1 << 20);
        let q = quote(&long);
        assert!(
            q.len() < 100 && q.starts_with("`\\u{0}") && q.ends_with("(1048576 bytes in all)"),
            "{q}"
        );
        assert_eq!(quote("1e"), "`1e`");
        assert_eq!(
            (show(20.0), show(1e308), show(5e-324)),
            ("20".to_string(), "1e308".to_string(), "5e-324".to_string())
        );
        assert_eq!(parse_millis("20").unwrap(), Duration::from_millis(20));
        assert!(parse_millis("-1").is_err());
    }

    #[test]
    fn an_error_says_each_cause_once_and_never_runs_on() {
        #[derive(Debug, thiserror::Error)]
        #[error("scenario file: unknown field `speed`")]
        struct Inner;
        #[derive(Debug, thiserror::Error)]
        #[error("in scenario file x.toml: {0}")]
        struct Outer(#[source] Inner);
        #[derive(Debug, thiserror::Error)]
        #[error("the run failed")]
        struct Top(#[source] Outer);
        let e = Top(Outer(Inner));
        assert_eq!(
            error_message(&e),
            "the run failed: in scenario file x.toml: scenario file: unknown field `speed`"
        );
        #[derive(Debug, thiserror::Error)]
        #[error("{0}")]
        struct Long(String);
        let long = Long("x".repeat(10 * MAX_MESSAGE_CHARS));
        let m = error_message(&long);
        assert!(m.chars().count() < MAX_MESSAGE_CHARS + 40, "{}", m.len());
        assert!(
            m.ends_with("(20000 bytes in all)"),
            "{}",
            &m[m.len() - 40..]
        );
    }
}
