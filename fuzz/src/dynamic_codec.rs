//! `dynamic_codec`: `TypeRegistry::shoal()` on arbitrary bytes and arbitrary JSON.
//!
//! Input: a mode byte, then mode-specific bytes.
//! - mode 0: raw bytes to `decode`; mode 1: a type selector byte, then a body that gets that
//!   type's fingerprint in front. Oracles: the dynamic codec fails exactly when the generated
//!   decoder fails, with the same `DecodeError`; on success `encode(type, json)` decodes back
//!   to the same JSON and equals the generated type's re-encoding, which is the input itself
//!   unless a `boolean` byte was not 0/1 (normalised to 1). The one documented exception:
//!   the JSON mapping has a single `"NaN"`, so a NaN's payload bits (and sign) are not kept;
//!   when the JSON holds `"NaN"` only the JSON round trip is compared.
//! - mode 2: a JSON value built from the bytes, guided by a type's schema (so it reaches
//!   deep members, with wrong types, lengths, ranges and missing or unknown members mixed
//!   in); mode 3: a type selector byte, then JSON text. Oracles: `encode` returns `Ok` or
//!   an error, never panics; on success the bytes decode (dynamically and with the
//!   generated type) to the same values and re-encode to the same bytes.

use crate::alloc::{assert_bounded, peak_during};
use crate::generated_decode::{self, by_fingerprint};
use arbitrary::{Result as AResult, Unstructured};
use lcm_types::codegen::{Dim, Primitive, StructDef, TypeRef};
use lcm_types::dynamic::{Error, TypeRegistry};
use lcm_types::runtime::peek_fingerprint;
use serde_json::{Map, Number, Value};
use std::sync::OnceLock;

/// JSON values are ~80 bytes each with `preserve_order`, one per input byte at most.
const PER_BYTE: usize = 256;
const SLACK: usize = 64 << 10;

fn registry() -> &'static TypeRegistry {
    static REG: OnceLock<TypeRegistry> = OnceLock::new();
    REG.get_or_init(TypeRegistry::shoal)
}

pub fn run(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    match mode % 4 {
        0 => check_decode(rest),
        1 => {
            let Some((&sel, body)) = rest.split_first() else {
                return;
            };
            let e = &generated_decode::TYPES[usize::from(sel) % generated_decode::TYPES.len()];
            let mut bytes = e.fingerprint.to_be_bytes().to_vec();
            bytes.extend_from_slice(body);
            check_decode(&bytes);
        }
        2 => {
            let mut u = Unstructured::new(rest);
            let Ok((name, value)) = guided_value(&mut u) else {
                return;
            };
            check_encode(&name, &value);
        }
        _ => {
            let Some((&sel, text)) = rest.split_first() else {
                return;
            };
            let names = registry().type_names();
            let name = names[usize::from(sel) % names.len()].to_string();
            if let Ok(value) = serde_json::from_slice::<Value>(text) {
                check_encode(&name, &value);
            }
        }
    }
}

/// True if a JSON string `"NaN"` occurs anywhere (a float's NaN, or a string that says so).
fn has_nan(v: &Value) -> bool {
    match v {
        Value::String(s) => s == "NaN",
        Value::Array(a) => a.iter().any(has_nan),
        Value::Object(o) => o.values().any(has_nan),
        _ => false,
    }
}

fn check_decode(x: &[u8]) {
    let reg = registry();
    let (res, peak) = peak_during(|| reg.decode(x));
    assert_bounded("dynamic decode", peak, x.len(), PER_BYTE, SLACK);
    let generated = peek_fingerprint(x).and_then(by_fingerprint);
    let (name, json) = match (res, generated) {
        (Ok(ok), Some(_)) => ok,
        (Err(Error::Decode(e)), Some(g)) => {
            assert_eq!(
                (g.round_trip)(x).err(),
                Some(e),
                "{}: dynamic and generated decoders disagree",
                g.name
            );
            return;
        }
        (Err(Error::UnknownFingerprint(_)), None) => return,
        (Err(Error::Decode(lcm_types::DecodeError::Truncated { .. })), None) if x.len() < 8 => {
            return
        }
        (other, g) => panic!(
            "unexpected dynamic result {other:?} for generated type {:?}",
            g.map(|g| g.name)
        ),
    };
    let g = generated.expect("matched above");
    assert_eq!(name, g.name, "dynamic type name");
    let canonical = (g.round_trip)(x)
        .unwrap_or_else(|e| panic!("{name}: dynamic decode succeeded, generated failed: {e}"));
    let y = reg
        .encode(&name, &json)
        .unwrap_or_else(|e| panic!("{name}: decoded JSON does not encode: {e}"));
    let back = reg
        .decode(&y)
        .unwrap_or_else(|e| panic!("{name}: re-encoded bytes do not decode: {e}"));
    assert_eq!(
        back,
        (name.clone(), json.clone()),
        "JSON changed through encode"
    );
    if has_nan(&json) {
        assert_eq!(y.len(), x.len(), "{name}: re-encoded length differs");
    } else {
        assert_eq!(
            y, canonical,
            "{name}: dynamic and generated re-encodings differ"
        );
    }
}

fn check_encode(name: &str, value: &Value) {
    let reg = registry();
    let Ok(bytes) = reg.encode(name, value) else {
        return;
    };
    let (got_name, json) = reg
        .decode(&bytes)
        .unwrap_or_else(|e| panic!("{name}: encoded bytes do not decode: {e}"));
    assert_eq!(got_name, name);
    assert_eq!(
        reg.encode(name, &json).ok().as_ref(),
        Some(&bytes),
        "{name}: encode/decode is not a fixed point"
    );
    let g = by_fingerprint(peek_fingerprint(&bytes).unwrap_or(0)).expect("a shoal type");
    assert_eq!(
        (g.round_trip)(&bytes).as_ref(),
        Ok(&bytes),
        "{name}: the generated type does not reproduce the dynamic encoding"
    );
    assert_same_values(value, &json, name);
}

/// The decoded JSON holds the values that were encoded: same shape, equal strings and
/// booleans, integers exact, floats equal up to `float` (f32) rounding.
fn assert_same_values(input: &Value, decoded: &Value, at: &str) {
    match (input, decoded) {
        (Value::Object(a), Value::Object(b)) => {
            assert_eq!(a.len(), b.len(), "{at}: member count");
            for (k, v) in a {
                let w = b
                    .get(k)
                    .unwrap_or_else(|| panic!("{at}.{k} missing after decode"));
                assert_same_values(v, w, &format!("{at}.{k}"));
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{at}: array length");
            for (i, (v, w)) in a.iter().zip(b).enumerate() {
                assert_same_values(v, w, &format!("{at}[{i}]"));
            }
        }
        (Value::Number(a), Value::Number(b)) => {
            if let (Some(x), Some(y)) = (b.as_i64(), a.as_i64()) {
                assert_eq!(x, y, "{at}: integer changed");
            } else {
                let (x, y) = (
                    a.as_f64().unwrap_or(f64::NAN),
                    b.as_f64().unwrap_or(f64::NAN),
                );
                let close = x == y || (x - y).abs() <= 1e-6 * x.abs() + 1e-37;
                assert!(close, "{at}: {x} decoded as {y}");
            }
        }
        // A float out of f32 range but finite is an encode error, so strings match exactly.
        (a, b) => assert_eq!(a, b, "{at}: value changed"),
    }
}

// ---- schema-guided JSON -------------------------------------------------------------

fn guided_value(u: &mut Unstructured<'_>) -> AResult<(String, Value)> {
    let reg = registry();
    let names = reg.type_names();
    let name = names[u.choose_index(names.len())?].to_string();
    let v = gen_struct(u, reg, &name, 0)?;
    Ok((name, v))
}

fn gen_struct(
    u: &mut Unstructured<'_>,
    reg: &TypeRegistry,
    name: &str,
    depth: u32,
) -> AResult<Value> {
    let Some(s) = reg.by_name(name) else {
        return Ok(Value::Object(Map::new()));
    };
    if depth > 4 || u.ratio(1, 64)? {
        return gen_any(u, 0);
    }
    let lengths = pick_lengths(u, s)?;
    let mut map = Map::new();
    for m in &s.members {
        if u.ratio(1, 48)? {
            continue; // a missing member
        }
        let v = if let Some(&(_, n)) = lengths.iter().find(|(l, _)| *l == m.name) {
            if u.ratio(1, 16)? {
                gen_prim(u, Primitive::Int32)?
            } else {
                Value::from(n)
            }
        } else {
            gen_dims(u, reg, &m.ty, &m.dims, &lengths, depth)?
        };
        map.insert(m.name.clone(), v);
    }
    if u.ratio(1, 48)? {
        map.insert(take_string(u)?, gen_any(u, 0)?);
    }
    Ok(Value::Object(map))
}

fn take_string(u: &mut Unstructured<'_>) -> AResult<String> {
    let s: &str = u.arbitrary()?;
    Ok(s.to_string())
}

/// Small lengths for the members used as variable dimensions.
fn pick_lengths(u: &mut Unstructured<'_>, s: &StructDef) -> AResult<Vec<(String, i64)>> {
    let mut out: Vec<(String, i64)> = Vec::new();
    for m in &s.members {
        for d in &m.dims {
            if let Dim::Var { member, .. } = d {
                if !out.iter().any(|(n, _)| n == member) {
                    out.push((member.clone(), u.int_in_range(0..=4)?));
                }
            }
        }
    }
    Ok(out)
}

fn gen_dims(
    u: &mut Unstructured<'_>,
    reg: &TypeRegistry,
    ty: &TypeRef,
    dims: &[Dim],
    lengths: &[(String, i64)],
    depth: u32,
) -> AResult<Value> {
    let Some((d, rest)) = dims.split_first() else {
        return match ty {
            TypeRef::Primitive(p) => gen_prim(u, *p),
            TypeRef::Struct(t) => gen_struct(u, reg, t, depth + 1),
        };
    };
    let mut n = match d {
        Dim::Fixed { size, .. } => *size,
        Dim::Var { member, .. } => lengths
            .iter()
            .find(|(l, _)| l == member)
            .map_or(0, |&(_, n)| n as usize),
    };
    if u.ratio(1, 24)? {
        n = if u.arbitrary()? {
            n + 1
        } else {
            n.saturating_sub(1)
        };
    }
    if u.ratio(1, 64)? {
        return gen_any(u, 0);
    }
    let mut items = Vec::with_capacity(n.min(64));
    for _ in 0..n.min(64) {
        items.push(gen_dims(u, reg, ty, rest, lengths, depth)?);
    }
    Ok(Value::Array(items))
}

fn float_value(x: f64) -> Value {
    match Number::from_f64(x) {
        Some(n) => Value::Number(n),
        None if x.is_nan() => Value::from("NaN"),
        None if x > 0.0 => Value::from("Infinity"),
        None => Value::from("-Infinity"),
    }
}

fn gen_prim(u: &mut Unstructured<'_>, p: Primitive) -> AResult<Value> {
    if u.ratio(1, 32)? {
        return gen_any(u, 0);
    }
    Ok(match p {
        Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64 => {
            let (lo, hi) = p.int_range().unwrap_or((i64::MIN, i64::MAX));
            match u.int_in_range(0..=9)? {
                0 => Value::from(lo),
                1 => Value::from(hi),
                2 => Value::from(hi.saturating_add(1)),
                3 => Value::from(u64::MAX),
                4 => float_value(f64::from(u.int_in_range(-3i32..=3)?)),
                5 => float_value(u.arbitrary::<f64>()?),
                _ => Value::from(u.int_in_range(lo..=hi)?),
            }
        }
        Primitive::Byte => match u.int_in_range(0..=5)? {
            0 => Value::from(256),
            1 => Value::from(-1),
            _ => Value::from(u.arbitrary::<u8>()?),
        },
        Primitive::Float => match u.int_in_range(0..=5)? {
            0 => float_value(1e39),
            1 => float_value(f64::from(f32::MAX)),
            2 => float_value(u.arbitrary::<f64>()?),
            _ => float_value(f64::from(u.arbitrary::<f32>()?)),
        },
        Primitive::Double => match u.int_in_range(0..=5)? {
            0 => Value::from(u.arbitrary::<i64>()?),
            1 => Value::from(u.arbitrary::<u64>()?),
            _ => float_value(u.arbitrary::<f64>()?),
        },
        Primitive::String => {
            let s = take_string(u)?;
            if u.ratio(1, 16)? {
                Value::from(format!("{s}\0"))
            } else {
                Value::from(s)
            }
        }
        Primitive::Boolean => match u.int_in_range(0..=5)? {
            0 => Value::from(1),
            _ => Value::from(u.arbitrary::<bool>()?),
        },
    })
}

/// Any JSON value (small).
fn gen_any(u: &mut Unstructured<'_>, depth: u32) -> AResult<Value> {
    Ok(match u.int_in_range(0..=7)? {
        0 => Value::Null,
        1 => Value::from(u.arbitrary::<bool>()?),
        2 => Value::from(u.arbitrary::<i64>()?),
        3 => float_value(u.arbitrary::<f64>()?),
        4 => Value::from(take_string(u)?),
        5 if depth < 3 => {
            let n = u.int_in_range(0..=4)?;
            let mut a = Vec::new();
            for _ in 0..n {
                a.push(gen_any(u, depth + 1)?);
            }
            Value::Array(a)
        }
        6 if depth < 3 => {
            let n = u.int_in_range(0..=3)?;
            let mut m = Map::new();
            for _ in 0..n {
                m.insert(take_string(u)?, gen_any(u, depth + 1)?);
            }
            Value::Object(m)
        }
        _ => Value::from(u.arbitrary::<u64>()?),
    })
}
