//! lcm-gen's checks on one struct: unique names and valid variable dimensions.
//! Checks that need other types (references, recursion) live in `typeset.rs`.

use super::ast::{Dim, StructDef, TypeRef};
use super::{Error, Result};
use std::collections::HashMap;

/// Checks one parsed struct.
pub fn check_struct(s: &StructDef) -> Result<()> {
    let file = s.file.as_str();
    // Members and consts share one namespace (as in lcm-gen).
    let mut seen: HashMap<&str, super::ast::Pos> = HashMap::new();
    let names = s
        .consts
        .iter()
        .map(|c| (c.name.as_str(), c.pos, "const"))
        .chain(s.members.iter().map(|m| (m.name.as_str(), m.pos, "member")));
    for (name, pos, what) in names {
        if let Some(first) = seen.get(name) {
            return Err(Error::at(
                file,
                pos,
                format!(
                    "duplicate {what} name `{name}` in {} (first declared at {first})",
                    s.name
                ),
            ));
        }
        seen.insert(name, pos);
    }
    for (i, m) in s.members.iter().enumerate() {
        for d in &m.dims {
            let Dim::Var { member: dim, pos } = d else {
                continue;
            };
            let earlier = s.members[..i].iter().find(|e| &e.name == dim);
            let Some(len) = earlier else {
                let msg = if s.consts.iter().any(|c| &c.name == dim) {
                    format!(
                        "array size `{dim}` of `{}` names a const; lcm-gen 1.3.1 accepts only a number or an earlier integer member here",
                        m.name
                    )
                } else if s.members.iter().any(|e| &e.name == dim) {
                    format!(
                        "array size `{dim}` of `{}` must be declared before the array",
                        m.name
                    )
                } else {
                    format!(
                        "unknown array size `{dim}` for `{}`: expected a number or an earlier integer member",
                        m.name
                    )
                };
                return Err(Error::at(file, *pos, msg));
            };
            let int_scalar = matches!(len.ty, TypeRef::Primitive(p) if p.is_integer());
            if !int_scalar {
                return Err(Error::at(
                    file,
                    *pos,
                    format!(
                        "array size `{dim}` of `{}` must be an integer member (int8_t, int16_t, int32_t or int64_t), but it is {}",
                        m.name, len.ty_text
                    ),
                ));
            }
            if !len.dims.is_empty() {
                return Err(Error::at(
                    file,
                    *pos,
                    format!(
                        "array size `{dim}` of `{}` must not itself be an array",
                        m.name
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::parse_str;

    fn err(body: &str) -> String {
        parse_str("t.lcm", &format!("package p;\nstruct x_t {{\n{body}\n}}"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn duplicate_names() {
        assert_eq!(
            err("  int32_t a;\n  int8_t a;"),
            "t.lcm:4:10: error: duplicate member name `a` in x_t (first declared at 3:11)"
        );
        assert_eq!(
            err("  const int8_t A = 1, A = 2;"),
            "t.lcm:3:23: error: duplicate const name `A` in x_t (first declared at 3:16)"
        );
        assert!(err("  const int8_t a = 1;\n  int8_t a;").contains("duplicate member name `a`"));
    }

    #[test]
    fn variable_dimension_rules() {
        assert_eq!(
            err("  int32_t v[n];\n  int32_t n;"),
            "t.lcm:3:13: error: array size `n` of `v` must be declared before the array"
        );
        assert_eq!(
            err("  int32_t v[n];"),
            "t.lcm:3:13: error: unknown array size `n` for `v`: expected a number or an earlier integer member"
        );
        assert!(err("  double n;\n  int32_t v[n];").contains("must be an integer member"));
        assert!(err("  byte n;\n  int32_t v[n];").contains("but it is byte"));
        assert!(err("  boolean n;\n  int32_t v[n];").contains("but it is boolean"));
        assert!(err("  p.y_t n;\n  int32_t v[n];").contains("but it is p.y_t"));
        assert!(err("  int32_t n[2];\n  int32_t v[n];").contains("must not itself be an array"));
        assert!(err("  const int32_t N = 3;\n  int32_t v[N];").contains("names a const"));
    }

    #[test]
    fn good_dims_pass() {
        for ty in ["int8_t", "int16_t", "int32_t", "int64_t"] {
            let text = format!("package p; struct x_t {{ {ty} n; double v[n][3][n]; }}");
            assert!(parse_str("t.lcm", &text).is_ok(), "{ty}");
        }
    }
}
