//! lcm-gen's fingerprint: a base hash per struct over member names, primitive type names and
//! dimensions, then a recursive sum over nested struct types with a one-bit rotation.

use super::ast::{Dim, StructDef, TypeRef};

/// `((v << 8) ^ (v >> 55)) + c` on `i64` (arithmetic shift, `c` as a signed char).
pub fn hash_update(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(i64::from(c))
}

/// Hashes a string's length (as a signed char) and then its bytes.
pub fn hash_string_update(v: i64, s: &str) -> i64 {
    // lcm-gen passes strlen() as a `char`: the truncation is part of the algorithm.
    let mut v = hash_update(v, s.len() as i8);
    for b in s.bytes() {
        v = hash_update(v, b as i8);
    }
    v
}

/// The per-struct base hash (the literal in lcm-gen's C `_hash_recursive`).
pub fn base_hash(s: &StructDef) -> u64 {
    let mut v: i64 = 0x1234_5678;
    for m in &s.members {
        v = hash_string_update(v, &m.name);
        if let TypeRef::Primitive(p) = m.ty {
            v = hash_string_update(v, p.lcm_name());
        }
        // At most a handful of dims in any real schema; truncation mirrors lcm-gen's `char`.
        v = hash_update(v, m.dims.len() as i8);
        for d in &m.dims {
            match d {
                Dim::Fixed { text, .. } => {
                    v = hash_update(v, 0);
                    v = hash_string_update(v, text);
                }
                Dim::Var { member, .. } => {
                    v = hash_update(v, 1);
                    v = hash_string_update(v, member);
                }
            }
        }
    }
    v as u64
}

/// Combines a base hash with the fingerprints of the nested struct members.
pub fn finish(base: u64, nested: impl IntoIterator<Item = u64>) -> u64 {
    let h = nested.into_iter().fold(base, u64::wrapping_add);
    h.rotate_left(1)
}

#[cfg(test)]
mod tests {
    use super::super::parse_str;
    use super::*;

    #[test]
    fn base_hash_matches_lcm_gen_c_literal() {
        // `lcm-gen -c` prints this base for the struct below (checked against 1.3.1).
        let s = parse_str(
            "t.lcm",
            "package p; struct x_t { int8_t n; int8_t m; int32_t a[n][m]; int16_t b[m][3][n]; }",
        )
        .unwrap();
        assert_eq!(base_hash(&s[0]), 0x648f_4769_3b8b_3a43);
    }

    #[test]
    fn hash_update_is_signed() {
        assert_eq!(hash_update(0, -1), -1);
        assert_eq!(hash_update(-1, 0), (-1i64 << 8) ^ -1);
    }
}
