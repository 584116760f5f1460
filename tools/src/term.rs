//! Text from the bus or a log (channel names, decoded strings) made safe for a terminal: a
//! channel named `"\x1b[2J..."` or a string holding C1 controls or bidi overrides must not
//! reach the terminal raw (`shoal log info`, `shoal spy`, and the JSON lines of `log dump`
//! and `echo`).

use std::borrow::Cow;

/// Whether `c` must not be printed raw: C0 and C1 controls, DEL, and the Unicode bidi
/// embeddings, overrides and isolates (which reorder what follows them on screen).
fn unsafe_char(c: char) -> bool {
    c.is_control() || matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

/// `s` for a text table: every unsafe character as a visible escape (`\x1b`, `\u{9b}`).
pub fn text(s: &str) -> Cow<'_, str> {
    if !s.chars().any(unsafe_char) {
        return Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if !unsafe_char(c) {
            out.push(c);
        } else if (c as u32) < 0x80 {
            out.push_str(&format!("\\x{:02x}", c as u32));
        } else {
            out.push_str(&format!("\\u{{{:x}}}", c as u32));
        }
    }
    Cow::Owned(out)
}

/// Unsafe in JSON text: raw newlines, tabs and carriage returns there are only the pretty
/// printer's whitespace (serde_json escapes them inside strings).
fn unsafe_in_json(c: char) -> bool {
    unsafe_char(c) && !matches!(c, '\n' | '\r' | '\t')
}

/// JSON text with every unsafe character that serde_json leaves raw (DEL, C1 controls, bidi
/// controls; it escapes C0 itself) written as a `\uXXXX` escape: the same JSON value, safe
/// to print. Such characters can only occur inside JSON strings, where the escape is valid.
pub fn json(v: &serde_json::Value) -> String {
    let s = v.to_string();
    if !s.chars().any(unsafe_in_json) {
        return s;
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if unsafe_in_json(c) {
            // All of them are in the Basic Multilingual Plane: one \uXXXX each.
            out.push_str(&format!("\\u{:04x}", c as u32));
        } else {
            out.push(c);
        }
    }
    out
}

/// [`json`], pretty-printed.
pub fn json_pretty(v: &serde_json::Value) -> String {
    let s = serde_json::to_string_pretty(v).unwrap_or_default();
    if !s.chars().any(unsafe_in_json) {
        return s;
    }
    s.chars()
        .map(|c| {
            if unsafe_in_json(c) {
                format!("\\u{:04x}", c as u32)
            } else {
                c.to_string()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::channels;

    #[test]
    fn controls_are_escaped_and_json_keeps_its_value() {
        let channel = channels::POSE.name(0);
        assert_eq!(text(&channel), channel);
        assert_eq!(
            text("A\x1b[2JB\u{9b}C\u{202e}"),
            "A\\x1b[2JB\\u{9b}C\\u{202e}"
        );
        let v = serde_json::json!({ "s": "a\x1b\u{7f}\u{9b}\u{2066}z" });
        for j in [json(&v), json_pretty(&v)] {
            assert!(!j.chars().any(unsafe_in_json), "{j:?}");
            let back: serde_json::Value = serde_json::from_str(&j).unwrap();
            assert_eq!(back, v);
        }
    }
}
