//! Bytes -> JSON, walking a precompiled layout. Performs the same checks in the same order as
//! generated decoders, so both fail with the same [`DecodeError`] on the same input. One
//! addition: fixed-size arrays of zero-size rows may create at most `ZERO_SIZE_ELEMENTS`
//! values per decode (JSON allocates each; generated code holds them in Rust arrays).

use super::layout::{DimL, ElemL, Layout, MemberL};
use crate::codegen::Primitive;
use crate::runtime::{Reader, ZERO_SIZE_ELEMENTS};
use crate::DecodeError;
use serde_json::{Map, Number, Value};
use std::cell::Cell;

/// A JSON number for a float, or `"NaN"`, `"Infinity"`, `"-Infinity"`.
#[inline]
pub(crate) fn float_json(v: f64) -> Value {
    match Number::from_f64(v) {
        Some(n) => Value::Number(n),
        None if v.is_nan() => Value::String("NaN".into()),
        None if v > 0.0 => Value::String("Infinity".into()),
        None => Value::String("-Infinity".into()),
    }
}

pub(crate) struct Decoder<'l> {
    pub layouts: &'l [Layout],
    /// Zero-size rows of fixed-size arrays this decode may still create (see `level`).
    fixed_zero_budget: Cell<usize>,
}

impl<'l> Decoder<'l> {
    pub fn new(layouts: &'l [Layout]) -> Self {
        Self {
            layouts,
            fixed_zero_budget: Cell::new(ZERO_SIZE_ELEMENTS),
        }
    }
}

impl Decoder<'_> {
    pub fn decode_struct(&self, index: usize, r: &mut Reader<'_>) -> Result<Value, DecodeError> {
        let Some(l) = self.layouts.get(index) else {
            return Ok(Value::Object(Map::new()));
        };
        if l.recursive {
            r.nested(l.type_name, |r| self.members(l, r))
        } else {
            self.members(l, r)
        }
    }

    fn members(&self, l: &Layout, r: &mut Reader<'_>) -> Result<Value, DecodeError> {
        let mut map = Map::with_capacity(l.members.len());
        // Values of integer scalars, for the variable dimensions that name them.
        let mut ints = vec![0i64; l.members.len()];
        for (i, m) in l.members.iter().enumerate() {
            let v = self.level(m, 0, r, &ints)?;
            if m.dims.is_empty() {
                if let (ElemL::Prim(p), Some(n)) = (&m.elem, v.as_i64()) {
                    if p.is_integer() {
                        ints[i] = n;
                    }
                }
            }
            map.insert(m.name.clone(), v);
        }
        Ok(Value::Object(map))
    }

    fn level(
        &self,
        m: &MemberL,
        j: usize,
        r: &mut Reader<'_>,
        ints: &[i64],
    ) -> Result<Value, DecodeError> {
        let Some(dim) = m.dims.get(j) else {
            return self.scalar(m, r);
        };
        let count = match *dim {
            // Rows of size zero take no input, so only the schema bounds a fixed count of
            // them (`empty_t x[2147483647]`): each decode may create at most
            // `ZERO_SIZE_ELEMENTS` of them, from a budget of its own so that the variable
            // arrays' budget is spent exactly as in generated code (which holds fixed rows in
            // Rust arrays: memory the schema, not the input, bounds).
            DimL::Fixed(n) if m.row_bytes(j, ints) == 0 => {
                let left = self.fixed_zero_budget.get();
                if n > left {
                    return Err(DecodeError::ImpossibleLength {
                        field: m.err,
                        length: i64::try_from(n).unwrap_or(i64::MAX),
                        offset: r.offset(),
                        available: r.remaining(),
                    });
                }
                self.fixed_zero_budget.set(left - n);
                n
            }
            DimL::Fixed(n) => n,
            DimL::Var(i) => {
                let len = ints.get(i).copied().unwrap_or(0);
                r.check_count(m.err, len, m.row_bytes(j, ints))?
            }
        };
        if m.bulk(j) {
            if let ElemL::Prim(p) = m.elem {
                return bulk(p, count, m.inner_fixed(j), &m.dims[j + 1..], r);
            }
        }
        // Never reserve more than the input could fill.
        let cap = count.min(r.remaining() / m.row_bytes(j, ints).max(1) + 1);
        let mut out = Vec::with_capacity(cap);
        for _ in 0..count {
            out.push(self.level(m, j + 1, r, ints)?);
        }
        Ok(Value::Array(out))
    }

    fn scalar(&self, m: &MemberL, r: &mut Reader<'_>) -> Result<Value, DecodeError> {
        match m.elem {
            ElemL::Prim(p) => prim(p, m.err, r),
            ElemL::Struct { index, .. } => self.decode_struct(index, r),
        }
    }
}

#[inline]
fn prim(p: Primitive, err: &'static str, r: &mut Reader<'_>) -> Result<Value, DecodeError> {
    Ok(match p {
        Primitive::Int8 => r.get_i8()?.into(),
        Primitive::Int16 => r.get_i16()?.into(),
        Primitive::Int32 => r.get_i32()?.into(),
        Primitive::Int64 => r.get_i64()?.into(),
        Primitive::Byte => r.get_u8()?.into(),
        Primitive::Float => float_json(f64::from(r.get_f32()?)),
        Primitive::Double => float_json(r.get_f64()?),
        Primitive::String => Value::String(r.get_string(err)?),
        Primitive::Boolean => Value::Bool(r.get_bool()?),
    })
}

/// Reads `count * inner` fixed-size scalars in one take (as generated code does, so a
/// truncation reports the same offset), then builds the nested arrays `dims` describes.
fn bulk(
    p: Primitive,
    count: usize,
    inner: usize,
    dims: &[DimL],
    r: &mut Reader<'_>,
) -> Result<Value, DecodeError> {
    let size = p.wire_size().unwrap_or(1);
    let bytes = r.take(count.saturating_mul(inner).saturating_mul(size))?;
    build(p, count, dims, &mut Reader::new(bytes))
}

fn build(
    p: Primitive,
    count: usize,
    dims: &[DimL],
    sub: &mut Reader<'_>,
) -> Result<Value, DecodeError> {
    let mut out = Vec::with_capacity(count);
    match dims.split_first() {
        None => {
            for _ in 0..count {
                out.push(prim(p, "", sub)?);
            }
        }
        Some((DimL::Fixed(n), rest)) => {
            for _ in 0..count {
                out.push(build(p, *n, rest, sub)?);
            }
        }
        // `bulk` is only used when every inner dimension is fixed.
        Some((DimL::Var(_), _)) => {}
    }
    Ok(Value::Array(out))
}
