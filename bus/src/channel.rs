//! Channel-name and channel-regex checks.

use crate::error::{Error, Result};

/// liblcm's channel-name limit (`LCM_MAX_CHANNEL_NAME_LENGTH`).
pub const MAX_CHANNEL_LEN: usize = 63;

/// liblcm's message-size limit (`LCM_MAX_MESSAGE_SIZE`, 2^28 bytes).
pub const MAX_MESSAGE_SIZE: usize = 1 << 28;

/// Checks a channel name: non-empty, at most 63 bytes, no NUL.
///
/// ```
/// assert!(bus::validate_channel("SHOAL_POSE_0").is_ok());
/// assert!(bus::validate_channel("").is_err());
/// assert!(bus::validate_channel(&"X".repeat(64)).is_err());
/// ```
pub fn validate_channel(channel: &str) -> Result<()> {
    let reason = if channel.is_empty() {
        "empty"
    } else if channel.len() > MAX_CHANNEL_LEN {
        "longer than 63 bytes"
    } else if channel.as_bytes().contains(&0) {
        "contains a NUL byte"
    } else {
        return Ok(());
    };
    Err(Error::InvalidChannel {
        channel: channel.to_owned(),
        reason,
    })
}

/// Checks a subscription regex before it goes to liblcm (which anchors it as `^regex$`).
pub(crate) fn validate_regex(regex: &str) -> Result<()> {
    if regex.is_empty() {
        return Err(Error::InvalidRegex {
            regex: regex.to_owned(),
            reason: "empty".into(),
        });
    }
    if regex.as_bytes().contains(&0) {
        return Err(Error::InvalidRegex {
            regex: regex.to_owned(),
            reason: "contains a NUL byte".into(),
        });
    }
    Ok(())
}

/// A channel name as a NUL-terminated stack buffer, so publishing does not allocate.
pub(crate) struct CChannel {
    buf: [u8; MAX_CHANNEL_LEN + 1],
}

impl CChannel {
    pub(crate) fn new(channel: &str) -> Result<Self> {
        validate_channel(channel)?;
        let mut buf = [0u8; MAX_CHANNEL_LEN + 1];
        if let Some(dst) = buf.get_mut(..channel.len()) {
            dst.copy_from_slice(channel.as_bytes());
        }
        Ok(Self { buf })
    }

    pub(crate) fn as_ptr(&self) -> *const std::os::raw::c_char {
        self.buf.as_ptr().cast()
    }
}

/// Matches channel names against a node's subscription regexes with liblcm's semantics
/// (each regex anchored as `^(?:regex)$`), for runners that deliver messages themselves.
///
/// ```
/// let m = bus::ChannelMatcher::new(&["SHOAL_POSE_[0-9]+".to_string(), "SHOAL_GOAL".into()]).unwrap();
/// assert!(m.matches("SHOAL_POSE_12"));
/// assert!(m.matches("SHOAL_GOAL"));
/// assert!(!m.matches("SHOAL_GOALX"));
/// assert!(!m.matches("XSHOAL_POSE_1"));
/// ```
#[derive(Debug, Clone)]
pub struct ChannelMatcher {
    set: regex::RegexSet,
}

impl ChannelMatcher {
    /// Compiles `regexes` (none matches nothing).
    pub fn new(regexes: &[String]) -> Result<Self> {
        for r in regexes {
            validate_regex(r)?;
        }
        let anchored: Vec<String> = regexes.iter().map(|r| format!("^(?:{r})$")).collect();
        let set = regex::RegexSet::new(&anchored).map_err(|e| Error::InvalidRegex {
            regex: regexes.join(" | "),
            reason: e.to_string(),
        })?;
        Ok(Self { set })
    }

    /// True if any regex matches the whole channel name.
    pub fn matches(&self, channel: &str) -> bool {
        self.set.is_match(channel)
    }
}

/// Combines several regexes into one that matches a channel if any of them does, keeping
/// liblcm's `^...$` anchoring correct (`^(?:(?:a)|(?:b))$`).
pub(crate) fn combine_regexes(regexes: &[String]) -> String {
    let alternatives: Vec<String> = regexes.iter().map(|r| format!("(?:{r})")).collect();
    format!("(?:{})", alternatives.join("|"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_limits() {
        assert!(validate_channel(&"A".repeat(63)).is_ok());
        assert!(validate_channel(&"A".repeat(64)).is_err());
        assert!(validate_channel("A\0B").is_err());
        let c = CChannel::new("ABC").unwrap();
        // SAFETY: CChannel always holds a NUL within its buffer.
        let s = unsafe { std::ffi::CStr::from_ptr(c.as_ptr()) };
        assert_eq!(s.to_str().unwrap(), "ABC");
    }

    #[test]
    fn combined_regex_keeps_anchoring() {
        let c = combine_regexes(&["A|B".into(), "C[0-9]".into()]);
        let re = regex::Regex::new(&format!("^{c}$")).unwrap();
        for yes in ["A", "B", "C1"] {
            assert!(re.is_match(yes), "{yes}");
        }
        for no in ["AB", "C", "C12", "xA"] {
            assert!(!re.is_match(no), "{no}");
        }
    }
}
