//! Rust names for LCM names: `robot_status_t` -> `RobotStatus`, `type` -> `r#type`.

/// Rust keywords (2015-2024 editions, including reserved ones) that need `r#`.
const KEYWORDS: &[&str] = &[
    "abstract", "as", "async", "await", "become", "box", "break", "const", "continue", "do", "dyn",
    "else", "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl", "in", "let",
    "loop", "macro", "match", "mod", "move", "mut", "override", "priv", "pub", "ref", "return",
    "static", "struct", "trait", "true", "try", "type", "typeof", "unsafe", "unsized", "use",
    "virtual", "where", "while", "yield",
];

/// Keywords that cannot be raw identifiers.
const NOT_RAW: &[&str] = &["crate", "self", "Self", "super", "_"];

/// A Rust identifier for an LCM field, const or module name. `Err` for names Rust cannot
/// express at all (`self`, `crate`, ...).
pub fn rust_field_name(name: &str) -> Result<String, String> {
    if NOT_RAW.contains(&name) {
        return Err(format!(
            "`{name}` cannot be used as a name in Rust; rename it"
        ));
    }
    if KEYWORDS.contains(&name) {
        Ok(format!("r#{name}"))
    } else {
        Ok(name.to_string())
    }
}

/// The Rust type name of an LCM struct: drop a trailing `_t`, CamelCase the `_`-separated
/// words (keeping the case of the other letters).
///
/// `robot_status_t` -> `RobotStatus`, `imu_sample_t` -> `ImuSample`, `XYZ` -> `XYZ`.
pub fn rust_type_name(lcm_name: &str) -> Result<String, String> {
    let base = lcm_name.strip_suffix("_t").unwrap_or(lcm_name);
    let mut out = String::new();
    for word in base.split('_').filter(|w| !w.is_empty()) {
        let mut chars = word.chars();
        if let Some(first) = chars.next() {
            out.extend(first.to_uppercase());
            out.push_str(chars.as_str());
        }
    }
    if out.is_empty() || !out.starts_with(|c: char| c.is_ascii_alphabetic()) {
        return Err(format!(
            "type name `{lcm_name}` gives no usable Rust name (`{out}`); rename it"
        ));
    }
    if out == "Self" {
        return Err(format!(
            "type name `{lcm_name}` would become `Self` in Rust; rename it"
        ));
    }
    Ok(out)
}

/// The module path of a package: `a.b` -> `["a", "b"]` (keywords made raw).
pub fn rust_module_path(package: &str) -> Result<Vec<String>, String> {
    if package.is_empty() {
        return Ok(Vec::new());
    }
    package.split('.').map(rust_field_name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names() {
        assert_eq!(rust_type_name("robot_status_t").unwrap(), "RobotStatus");
        assert_eq!(rust_type_name("imu_sample_t").unwrap(), "ImuSample");
        assert_eq!(rust_type_name("pose_t").unwrap(), "Pose");
        assert_eq!(rust_type_name("pose").unwrap(), "Pose");
        assert_eq!(rust_type_name("multi__under_t").unwrap(), "MultiUnder");
        assert_eq!(rust_type_name("HTTPThing_t").unwrap(), "HTTPThing");
        assert_eq!(rust_type_name("a2b_t").unwrap(), "A2b");
        assert!(rust_type_name("_t").is_err());
        assert!(rust_type_name("_1_t").is_err());
        assert!(rust_type_name("self_t").is_err());
    }

    #[test]
    fn field_names() {
        assert_eq!(rust_field_name("type").unwrap(), "r#type");
        assert_eq!(rust_field_name("utime").unwrap(), "utime");
        assert!(rust_field_name("self").is_err());
        assert_eq!(
            rust_module_path("a.type").unwrap(),
            vec!["a".to_string(), "r#type".to_string()]
        );
    }
}
