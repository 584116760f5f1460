//! JSON -> bytes, walking a precompiled layout. Errors name the JSON path of the bad value.

use super::layout::{DimL, ElemL, Layout, MemberL};
use super::Error;
use crate::codegen::Primitive;
use crate::runtime::{Writer, MAX_NESTING};
use serde_json::Value;

/// One step of a JSON path.
#[derive(Debug, Clone)]
pub(crate) enum Seg<'a> {
    Field(&'a str),
    Index(usize),
}

fn render(path: &[Seg<'_>]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Field(f) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(f);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    if s.is_empty() {
        "(top level)".to_string()
    } else {
        s
    }
}

/// A short rendering of a JSON value for error messages.
fn show(v: &Value) -> String {
    let s = match v {
        Value::Array(a) => format!("an array of {} elements", a.len()),
        Value::Object(_) => "an object".to_string(),
        other => other.to_string(),
    };
    if s.chars().count() > 40 {
        format!("{}...", s.chars().take(40).collect::<String>())
    } else {
        s
    }
}

pub(crate) struct Encoder<'l> {
    pub layouts: &'l [Layout],
}

impl<'l> Encoder<'l> {
    fn fail(path: &[Seg<'_>], message: impl Into<String>) -> Error {
        Error::Encode {
            path: render(path),
            message: message.into(),
        }
    }

    pub fn encode_struct(
        &self,
        index: usize,
        v: &Value,
        w: &mut Writer,
        path: &mut Vec<Seg<'l>>,
        depth: u32,
    ) -> Result<(), Error> {
        let Some(l) = self.layouts.get(index) else {
            return Err(Self::fail(path, "internal error: unknown layout"));
        };
        if depth > MAX_NESTING {
            return Err(Self::fail(path, format!("{} nested too deep", l.type_name)));
        }
        let Value::Object(obj) = v else {
            return Err(Self::fail(
                path,
                format!("expected an object ({}), found {}", l.type_name, show(v)),
            ));
        };
        if let Some(extra) = obj
            .keys()
            .find(|k| !l.members.iter().any(|m| &m.name == *k))
        {
            return Err(Self::fail(
                path,
                format!("unknown member `{extra}` for {}", l.type_name),
            ));
        }
        let mut ints = vec![0i64; l.members.len()];
        for (i, m) in l.members.iter().enumerate() {
            let Some(mv) = obj.get(&m.name) else {
                path.push(Seg::Field(&m.name));
                let e = Self::fail(path, format!("missing member of {}", l.type_name));
                return Err(e);
            };
            path.push(Seg::Field(&m.name));
            if m.dims.is_empty() {
                if let ElemL::Prim(p) = m.elem {
                    if p.is_integer() {
                        ints[i] = int(mv, p).map_err(|e| Self::fail(path, e))?;
                    }
                }
            }
            self.level(m, 0, mv, w, path, &ints, l, depth)?;
            path.pop();
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn level(
        &self,
        m: &'l MemberL,
        j: usize,
        v: &Value,
        w: &mut Writer,
        path: &mut Vec<Seg<'l>>,
        ints: &[i64],
        l: &'l Layout,
        depth: u32,
    ) -> Result<(), Error> {
        let Some(dim) = m.dims.get(j) else {
            return match m.elem {
                ElemL::Prim(p) => prim(p, v, w).map_err(|e| Self::fail(path, e)),
                ElemL::Struct { index, .. } => self.encode_struct(index, v, w, path, depth + 1),
            };
        };
        let Value::Array(items) = v else {
            return Err(Self::fail(
                path,
                format!("expected an array, found {}", show(v)),
            ));
        };
        match *dim {
            DimL::Fixed(n) if items.len() != n => {
                return Err(Self::fail(
                    path,
                    format!("expected an array of {n} elements, found {}", items.len()),
                ));
            }
            DimL::Var(i) => {
                let declared = ints.get(i).copied().unwrap_or(0);
                let len_name = l.members.get(i).map_or("?", |lm| lm.name.as_str());
                if declared < 0 {
                    return Err(Self::fail(
                        path,
                        format!("length member `{len_name}` is negative ({declared})"),
                    ));
                }
                if usize::try_from(declared).ok() != Some(items.len()) {
                    return Err(Self::fail(
                        path,
                        format!(
                            "has {} elements but its length member `{len_name}` says {declared}",
                            items.len()
                        ),
                    ));
                }
            }
            DimL::Fixed(_) => {}
        }
        for (k, item) in items.iter().enumerate() {
            path.push(Seg::Index(k));
            self.level(m, j + 1, item, w, path, ints, l, depth)?;
            path.pop();
        }
        Ok(())
    }
}

/// An integer of type `p` from JSON (integral floats such as `3.0` are accepted).
pub(crate) fn int(v: &Value, p: Primitive) -> Result<i64, String> {
    let (lo, hi) = p.int_range().unwrap_or((i64::MIN, i64::MAX));
    let Value::Number(n) = v else {
        return Err(format!("expected an integer, found {}", show(v)));
    };
    let x = if let Some(x) = n.as_i64() {
        x
    } else if n.as_u64().is_some() {
        return Err(format!(
            "{n} is out of range for {} ({lo}..={hi})",
            p.lcm_name()
        ));
    } else {
        let f = n.as_f64().unwrap_or(f64::NAN);
        // -2^63 and 2^63 bound the exactly convertible range.
        if f.fract() != 0.0 || !(-9.223_372_036_854_776e18..9.223_372_036_854_776e18).contains(&f) {
            return Err(format!("expected an integer, found {n}"));
        }
        f as i64
    };
    if x < lo || x > hi {
        return Err(format!(
            "{x} is out of range for {} ({lo}..={hi})",
            p.lcm_name()
        ));
    }
    Ok(x)
}

fn float(v: &Value) -> Result<f64, String> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .ok_or_else(|| format!("expected a number, found {n}")),
        Value::String(s) if s == "NaN" => Ok(f64::NAN),
        Value::String(s) if s == "Infinity" => Ok(f64::INFINITY),
        Value::String(s) if s == "-Infinity" => Ok(f64::NEG_INFINITY),
        other => Err(format!(
            "expected a number (or \"NaN\", \"Infinity\", \"-Infinity\"), found {}",
            show(other)
        )),
    }
}

fn prim(p: Primitive, v: &Value, w: &mut Writer) -> Result<(), String> {
    match p {
        // `int` range-checks against `p`, so the narrowing casts below are exact.
        Primitive::Int8 => w.put_i8(int(v, p)? as i8),
        Primitive::Int16 => w.put_i16(int(v, p)? as i16),
        Primitive::Int32 => w.put_i32(int(v, p)? as i32),
        Primitive::Int64 => w.put_i64(int(v, p)?),
        Primitive::Byte => {
            let x = int(v, Primitive::Int64)?;
            let b =
                u8::try_from(x).map_err(|_| format!("{x} is out of range for byte (0..=255)"))?;
            w.put_u8(b);
        }
        Primitive::Float => {
            let x = float(v)?;
            if x.is_finite() && x.abs() > f64::from(f32::MAX) {
                return Err(format!("{} is out of range for float", show(v)));
            }
            w.put_f32(x as f32);
        }
        Primitive::Double => w.put_f64(float(v)?),
        Primitive::String => {
            let Value::String(s) = v else {
                return Err(format!("expected a string, found {}", show(v)));
            };
            w.put_string("", s).map_err(|e| match e {
                crate::EncodeError::StringContainsNul { .. } => {
                    "string contains a NUL byte".to_string()
                }
                other => other.to_string(),
            })?;
        }
        Primitive::Boolean => match v {
            Value::Bool(b) => w.put_bool(*b),
            other => return Err(format!("expected true or false, found {}", show(other))),
        },
    }
    Ok(())
}
