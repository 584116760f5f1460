//! Numeric command-line values, checked where clap parses them: every numeric flag of every
//! subcommand goes through [`in_range`] (via the named parsers below, its `value_parser`s), so
//! NaN, infinities, zero or negative values where they make no sense, and values too large
//! or too small to become a `Duration` or an `Instant` are refused with exit 2 and a message
//! naming the flag (clap's `invalid value 'X' for '--flag <V>': ...`), never a panic.

/// Longest time any flag accepts, s (about 31 years: far inside `Instant`'s range).
pub const MAX_SECONDS: f64 = 1e9;
/// Lowest rate, Hz (a period of about 11.6 days).
pub const MIN_RATE_HZ: f64 = 1e-6;
/// Highest rate, Hz (a period of 1 µs).
pub const MAX_RATE_HZ: f64 = 1e6;
/// Most seeds (runs) of one evaluation.
pub const MAX_RUNS: u64 = 1_000_000;

/// The one check: `s` parses as a finite number in `lo..=hi` (`lo` itself excluded when
/// `lo_open`); `what` says what the value is, for the message.
pub fn in_range(s: &str, lo: f64, lo_open: bool, hi: f64, what: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("not a number (expected {what})"))?;
    if !v.is_finite() {
        return Err(format!("must be a finite number (expected {what})"));
    }
    let low = if lo_open { v <= lo } else { v < lo };
    if low || v > hi {
        let open = if lo_open { "(" } else { "[" };
        return Err(format!("{v} is out of range {open}{lo}, {hi}] ({what})"));
    }
    Ok(v)
}

/// A time in seconds: positive, at most [`MAX_SECONDS`].
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    in_range(s, 0.0, true, MAX_SECONDS, "seconds, > 0")
}

/// A time in seconds where 0 is meaningful (now / off): 0 ..= [`MAX_SECONDS`].
pub fn parse_seconds_or_zero(s: &str) -> Result<f64, String> {
    in_range(s, 0.0, false, MAX_SECONDS, "seconds, >= 0")
}

/// A rate in Hz: [`MIN_RATE_HZ`] ..= [`MAX_RATE_HZ`] (so its period is a valid `Duration`).
pub fn parse_rate(s: &str) -> Result<f64, String> {
    in_range(s, MIN_RATE_HZ, false, MAX_RATE_HZ, "a rate in Hz")
}

/// A probability: 0 ..= 1.
pub fn parse_probability(s: &str) -> Result<f64, String> {
    in_range(s, 0.0, false, 1.0, "a probability")
}

/// A speed-up of sim time over wall time: 0.001 ..= 1e6.
pub fn parse_speed(s: &str) -> Result<f64, String> {
    in_range(s, 1e-3, false, 1e6, "a factor of real time")
}

/// An integer in `lo..=hi`, checked by [`in_range`] after parsing as an integer.
fn integer_in(s: &str, lo: u64, hi: u64, what: &str) -> Result<u64, String> {
    let v: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("not a whole number (expected {what})"))?;
    // Both bounds are far below 2^53, so the comparison in f64 is exact.
    in_range(&v.to_string(), lo as f64, false, hi as f64, what)?;
    Ok(v)
}

/// A number of runs: 1 ..= [`MAX_RUNS`].
pub fn parse_runs(s: &str) -> Result<u64, String> {
    integer_in(s, 1, MAX_RUNS, "a number of runs")
}

/// A number of threads: 1 ..= 256.
pub fn parse_jobs(s: &str) -> Result<usize, String> {
    integer_in(s, 1, 256, "a number of threads").map(|v| v as usize)
}

/// Milliseconds: 1 ..= one day.
pub fn parse_millis(s: &str) -> Result<i64, String> {
    integer_in(s, 1, 86_400_000, "milliseconds, > 0").map(|v| v as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostile_values_are_refused_and_ordinary_ones_kept() {
        for bad in [
            "NaN", "nan", "inf", "-inf", "1e30", "-1", "0", "", "x", "1e-330",
        ] {
            assert!(parse_seconds(bad).is_err(), "{bad}");
        }
        for bad in ["NaN", "inf", "1e30", "1e-300", "-1", "0"] {
            assert!(parse_rate(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_seconds("2.5"), Ok(2.5));
        assert_eq!(parse_seconds_or_zero("0"), Ok(0.0));
        assert_eq!(parse_rate("100"), Ok(100.0));
        assert!(parse_probability("1.5").is_err() && parse_probability("0.25").is_ok());
        assert!(parse_runs("0").is_err() && parse_runs("18446744073709551615").is_err());
        assert_eq!(parse_runs("20"), Ok(20));
        assert!(parse_jobs("0").is_err() && parse_jobs("257").is_err());
        assert!(parse_millis("-5").is_err() && parse_millis("500") == Ok(500));
        let e = parse_seconds("1e30").unwrap_err();
        assert!(e.contains("out of range"), "{e}");
    }
}
