//! Words for `shoal replay`'s differences: both sides decoded as JSON with lcm-types' dynamic
//! codec, the first field that differs, the first byte that differs.

use bus::eventlog::LogEvent;
use lcm_types::dynamic::TypeRegistry;
use serde_json::Value;

use crate::replay::modules::{Difference, REGEN_HINT};

/// The first differing field of two JSON values: `(path, left, right)`; `None` if equal.
/// Paths look like `waypoints_in_world_m[3][1]`; a missing array element or key is `null`.
pub fn first_field_difference(a: &Value, b: &Value) -> Option<(String, Value, Value)> {
    fn walk(path: String, a: &Value, b: &Value) -> Option<(String, Value, Value)> {
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let keys = x.keys().chain(y.keys().filter(|k| !x.contains_key(*k)));
                for k in keys {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    let (va, vb) = (
                        x.get(k).unwrap_or(&Value::Null),
                        y.get(k).unwrap_or(&Value::Null),
                    );
                    if let Some(d) = walk(p, va, vb) {
                        return Some(d);
                    }
                }
                None
            }
            (Value::Array(x), Value::Array(y)) => {
                for i in 0..x.len().max(y.len()) {
                    let (va, vb) = (
                        x.get(i).unwrap_or(&Value::Null),
                        y.get(i).unwrap_or(&Value::Null),
                    );
                    if let Some(d) = walk(format!("{path}[{i}]"), va, vb) {
                        return Some(d);
                    }
                }
                None
            }
            _ if a == b => None,
            _ => Some((path, a.clone(), b.clone())),
        }
    }
    walk(String::new(), a, b)
}

/// The bytes decoded as `(type, JSON)`, or an error object.
fn decoded(reg: &TypeRegistry, data: &[u8]) -> (String, Value) {
    match reg.decode(data) {
        Ok((t, v)) => (t, v),
        Err(e) => (
            "undecodable".into(),
            serde_json::json!({ "error": e.to_string(), "bytes": data.len() }),
        ),
    }
}

fn secs(utime: i64) -> String {
    format!("{:.6} s", utime as f64 * 1e-6)
}

/// Lines comparing two messages: field, byte, and both sides as JSON.
pub fn compare_lines(
    reg: &TypeRegistry,
    left_name: &str,
    left: Option<&[u8]>,
    right_name: &str,
    right: Option<&[u8]>,
) -> Vec<String> {
    let mut lines = Vec::new();
    let l = left.map(|d| decoded(reg, d));
    let r = right.map(|d| decoded(reg, d));
    if let (Some((lt, lv)), Some((rt, rv)), Some(ld), Some(rd)) = (&l, &r, left, right) {
        if lt != rt {
            lines.push(format!("type:     {left_name} {lt}, {right_name} {rt}"));
        } else if let Some((path, a, b)) = first_field_difference(lv, rv) {
            lines.push(format!(
                "field:    {path}: {left_name} {a}, {right_name} {b}"
            ));
        } else if ld != rd {
            lines.push("field:    none (equal as JSON, different bytes)".into());
        }
        if let Some(at) = ld.iter().zip(rd.iter()).position(|(x, y)| x != y) {
            lines.push(format!(
                "byte:     first difference at byte {at} ({left_name} {} bytes, {right_name} {})",
                ld.len(),
                rd.len()
            ));
        } else if ld.len() != rd.len() {
            lines.push(format!(
                "byte:     {left_name} {} bytes, {right_name} {}",
                ld.len(),
                rd.len()
            ));
        }
    }
    for (name, side) in [(left_name, &l), (right_name, &r)] {
        let text = match side {
            Some((t, v)) => format!("{t} {v}"),
            None => "(none)".into(),
        };
        lines.push(format!("{:<9} {text}", format!("{name}:")));
    }
    lines
}

/// The report of a module replay's first difference.
pub fn module_difference(reg: &TypeRegistry, events: &[LogEvent], d: &Difference) -> String {
    let name = d.module.name();
    let rec = d.recorded.and_then(|j| events.get(j).map(|e| (j, e)));
    let mut out = match rec {
        Some((j, e)) => format!(
            "different: {name} output {} of {} is recorded event {j} (eventnum {}, utime {}, {}): {}\n",
            d.output_index + 1,
            d.recorded_outputs,
            e.eventnum,
            secs(e.utime),
            e.channel,
            d.what
        ),
        None => format!(
            "different: {name} output {} (the log holds {}): {}\n",
            d.output_index + 1,
            d.recorded_outputs,
            d.what
        ),
    };
    if let Some(r) = &d.replayed {
        if let Some(t) = events.get(r.trigger) {
            out.push_str(&format!(
                "  replayed: {} on {}, produced by input event {} ({}, utime {})\n",
                name,
                r.channel,
                r.trigger,
                t.channel,
                secs(t.utime)
            ));
        }
    }
    for l in compare_lines(
        reg,
        "recorded",
        rec.map(|(_, e)| e.data.as_slice()),
        "replayed",
        d.replayed.as_ref().map(|r| r.data.as_slice()),
    ) {
        out.push_str("  ");
        out.push_str(&l);
        out.push('\n');
    }
    out.push_str(&format!("  ({REGEN_HINT})\n"));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcm_types::shoal::Path;
    use lcm_types::Message;
    use serde_json::json;

    #[test]
    fn field_paths_name_the_first_difference() {
        let a = json!({"x": [1, 2], "y": {"z": "a"}});
        assert_eq!(first_field_difference(&a, &a), None);
        let b = json!({"x": [1, 3], "y": {"z": "b"}});
        assert_eq!(
            first_field_difference(&a, &b),
            Some(("x[1]".into(), json!(2), json!(3)))
        );
        let c = json!({"x": [1, 2, 4], "y": {"z": "a"}});
        assert_eq!(
            first_field_difference(&a, &c),
            Some(("x[2]".into(), Value::Null, json!(4)))
        );
        let d = json!({"x": [1, 2], "y": {"z": "a", "w": 1}});
        assert_eq!(first_field_difference(&a, &d).unwrap().0, "y.w");
    }

    #[test]
    fn compare_lines_name_field_and_byte() {
        let reg = TypeRegistry::shoal();
        let p = Path {
            cost_m: 2.5,
            ..Path::default()
        };
        let q = Path {
            cost_m: 3.5,
            ..p.clone()
        };
        let (a, b) = (p.encode().unwrap(), q.encode().unwrap());
        let lines = compare_lines(&reg, "recorded", Some(&a), "replayed", Some(&b)).join("\n");
        assert!(
            lines.contains("field:    cost_m: recorded 2.5, replayed 3.5"),
            "{lines}"
        );
        assert!(lines.contains("first difference at byte 26"), "{lines}");
        assert!(lines.contains("recorded: shoal.path_t {"), "{lines}");
        let lines = compare_lines(&reg, "recorded", Some(b"junk"), "replayed", None).join("\n");
        assert!(
            lines.contains("undecodable") && lines.contains("(none)"),
            "{lines}"
        );
    }
}
