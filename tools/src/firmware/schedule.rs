//! Parsing the emulator's timed faults: `AT:FOR` in seconds of robot time.

use firmware_emu::emulator::{FaultAction, UnplugMode};

/// `"2.5:1"` → (2 500 000 µs, 1 000 000 µs).
pub fn parse_at_for(s: &str) -> Result<(i64, i64), String> {
    let (at, dur) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: expected AT:FOR in seconds, e.g. 5:1.5"))?;
    let num = |v: &str, what: &str| -> Result<i64, String> {
        let x: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: {what} `{v}` is not a number"))?;
        if !(x.is_finite() && (0.0..=86_400.0).contains(&x)) {
            return Err(format!("`{s}`: {what} must be in 0..=86400 s"));
        }
        Ok((x * 1e6).round() as i64)
    };
    let at = num(at, "AT")?;
    let dur = num(dur, "FOR")?;
    if dur == 0 {
        return Err(format!("`{s}`: FOR must be > 0"));
    }
    Ok((at, dur))
}

/// The timed faults of the command line, in robot-clock µs.
pub fn build(
    stalls: &[String],
    unplugs: &[String],
    mode: UnplugMode,
) -> Result<Vec<(i64, FaultAction)>, String> {
    let mut out = Vec::new();
    for s in stalls {
        let (at, for_us) = parse_at_for(s)?;
        out.push((at, FaultAction::Stall { for_us }));
    }
    for s in unplugs {
        let (at, for_us) = parse_at_for(s)?;
        out.push((at, FaultAction::Unplug { for_us, mode }));
    }
    out.sort_by_key(|(t, _)| *t);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_rejects() {
        assert_eq!(parse_at_for("2.5:1"), Ok((2_500_000, 1_000_000)));
        assert!(parse_at_for("2.5").unwrap_err().contains("AT:FOR"));
        assert!(parse_at_for("x:1").unwrap_err().contains("not a number"));
        assert!(parse_at_for("1:0").unwrap_err().contains("> 0"));
        assert!(parse_at_for("-1:2").unwrap_err().contains("0..=86400"));
        let s = build(&["5:1".into()], &["2:3".into()], UnplugMode::Close).unwrap();
        assert_eq!(s.len(), 2);
        assert!(matches!(
            s[0],
            (
                2_000_000,
                FaultAction::Unplug {
                    for_us: 3_000_000,
                    mode: UnplugMode::Close
                }
            )
        ));
    }
}
