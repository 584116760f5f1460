//! Rust code for one member: its type, default value, encoder, decoder and encoded size.
//!
//! Arrays of fixed-size primitives whose inner dimensions are all fixed are copied in bulk
//! (one bounds check, one loop the optimiser vectorises); everything else is nested loops.

use super::ast::{Dim, Member, Primitive};

/// The element type of a member after resolution.
#[derive(Debug, Clone)]
pub enum Elem {
    Prim(Primitive),
    /// Rust path of the struct and its minimum encoded size.
    Struct {
        path: String,
        min_size: usize,
    },
}

/// Everything needed to emit code for one member.
pub struct MemberCode<'a> {
    pub member: &'a Member,
    /// Rust field name (possibly `r#...`).
    pub field: String,
    /// Local variable holding the decoded value.
    pub local: String,
    /// Name used in error values: `type_t.member`.
    pub err_name: String,
    pub elem: Elem,
    /// For each dimension, the (field, local, type) of its length member when variable.
    pub lens: Vec<Option<(String, String, Primitive)>>,
    /// Runtime crate path.
    pub rt: String,
}

fn ind(n: usize) -> String {
    "    ".repeat(n)
}

/// `{pad}{head}(args){tail}` on one line when it fits in 100 columns, else one argument per
/// line (as rustfmt lays calls out).
fn call(pad: &str, head: &str, args: &[String], tail: &str) -> String {
    let one = format!("{pad}{head}({}){tail}\n", args.join(", "));
    if one.chars().count() <= 101 {
        return one;
    }
    let mut s = format!("{pad}{head}(\n");
    for a in args {
        s.push_str(&format!("{pad}    {a},\n"));
    }
    s.push_str(&format!("{pad}){tail}\n"));
    s
}

impl MemberCode<'_> {
    fn k(&self) -> usize {
        self.member.dims.len()
    }

    fn fixed(&self, j: usize) -> Option<usize> {
        match self.member.dims.get(j) {
            Some(Dim::Fixed { size, .. }) => Some(*size),
            _ => None,
        }
    }

    /// Fixed-size primitive element (not string, not struct).
    fn elem_size(&self) -> Option<usize> {
        match self.elem {
            Elem::Prim(p) => p.wire_size(),
            Elem::Struct { .. } => None,
        }
    }

    /// Whether level `j` (an array) can be copied in bulk: fixed-size primitive elements and
    /// every inner dimension fixed.
    fn bulk(&self, j: usize) -> bool {
        j < self.k()
            && self.elem_size().is_some()
            && (j + 1..self.k()).all(|i| self.fixed(i).is_some())
    }

    /// Product of the fixed dimensions from `j` on (saturating); `None` if any is variable.
    fn fixed_product(&self, from: usize) -> Option<usize> {
        (from..self.k()).try_fold(1usize, |acc, i| {
            self.fixed(i).map(|n| acc.saturating_mul(n))
        })
    }

    /// The Rust type of the value at level `j`.
    pub fn rust_type(&self, j: usize) -> String {
        if j == self.k() {
            return match &self.elem {
                Elem::Prim(p) => p.rust_name().to_string(),
                Elem::Struct { path, .. } => path.clone(),
            };
        }
        match self.fixed(j) {
            Some(n) => format!("[{}; {n}]", self.rust_type(j + 1)),
            None => format!("::std::vec::Vec<{}>", self.rust_type(j + 1)),
        }
    }

    /// The default value at level `j`.
    pub fn default_expr(&self, j: usize) -> String {
        if j == self.k() {
            return match &self.elem {
                Elem::Prim(Primitive::Float | Primitive::Double) => "0.0".to_string(),
                Elem::Prim(Primitive::Boolean) => "false".to_string(),
                Elem::Prim(Primitive::String) => "::std::string::String::new()".to_string(),
                Elem::Prim(_) => "0".to_string(),
                Elem::Struct { path, .. } => {
                    format!("<{path} as ::core::default::Default>::default()")
                }
            };
        }
        match self.fixed(j) {
            Some(n) if self.elem_size().is_some() && self.fixed_product(j).is_some() => {
                format!("[{}; {n}]", self.default_expr(j + 1))
            }
            Some(_) => format!("::core::array::from_fn(|_| {})", self.default_expr(j + 1)),
            None => "::std::vec::Vec::new()".to_string(),
        }
    }

    /// `i64` expression of the length member of dimension `j`, from `self` or from locals.
    fn len_expr(&self, j: usize, from_self: bool) -> String {
        let Some(Some((field, local, ty))) = self.lens.get(j) else {
            return "0".to_string();
        };
        let v = if from_self {
            format!("self.{field}")
        } else {
            local.clone()
        };
        if *ty == Primitive::Int64 {
            v
        } else {
            format!("i64::from({v})")
        }
    }

    fn bulk_suffix(&self) -> (&'static str, &'static str) {
        // (writer method, reader method)
        match self.elem {
            Elem::Prim(Primitive::Int8) => ("put_i8s", "get_i8s_into"),
            Elem::Prim(Primitive::Int16) => ("put_i16s", "get_i16s_into"),
            Elem::Prim(Primitive::Int32) => ("put_i32s", "get_i32s_into"),
            Elem::Prim(Primitive::Int64) => ("put_i64s", "get_i64s_into"),
            Elem::Prim(Primitive::Float) => ("put_f32s", "get_f32s_into"),
            Elem::Prim(Primitive::Double) => ("put_f64s", "get_f64s_into"),
            Elem::Prim(Primitive::Boolean) => ("put_bools", "get_bools_into"),
            _ => ("put_bytes", "get_bytes_into"),
        }
    }

    fn flat(&self, expr: &str, j: usize, is_ref: bool, suffix: &str) -> String {
        let n = self.k() - 1 - j;
        if n == 0 {
            let amp = if suffix.is_empty() { "&" } else { "&mut " };
            return if is_ref {
                expr.to_string()
            } else {
                format!("{amp}{expr}")
            };
        }
        let mut s = expr.to_string();
        for _ in 0..n {
            s.push_str(&format!(".as_flattened{suffix}()"));
        }
        s
    }

    /// Encoded size when it never changes: fixed-size primitive, every dimension fixed.
    pub fn static_size(&self) -> Option<usize> {
        Some(self.elem_size()?.saturating_mul(self.fixed_product(0)?))
    }

    /// Statements that write this (static-size) member into the block buffer `b` at `off`.
    /// Runs of such members are encoded into one stack buffer and appended at once, which
    /// saves a capacity check per field.
    pub fn encode_into_block(&self, out: &mut String, off: usize, depth: usize) {
        let pad = ind(depth);
        let size = self.static_size().unwrap_or(0);
        let end = off + size;
        let field = format!("self.{}", self.field);
        let is_bool = matches!(self.elem, Elem::Prim(Primitive::Boolean));
        let is_byte = matches!(self.elem, Elem::Prim(Primitive::Byte));
        if self.k() == 0 {
            let line = if is_bool {
                format!("b[{off}] = u8::from({field});")
            } else if is_byte {
                format!("b[{off}] = {field};")
            } else {
                format!("b[{off}..{end}].copy_from_slice(&{field}.to_be_bytes());")
            };
            out.push_str(&format!("{pad}{line}\n"));
            return;
        }
        let mut flat = field.clone();
        for _ in 1..self.k() {
            flat.push_str(".as_flattened()");
        }
        let es = self.elem_size().unwrap_or(1);
        if is_byte {
            let src = if self.k() == 1 {
                format!("&{flat}")
            } else {
                flat
            };
            out.push_str(&format!("{pad}b[{off}..{end}].copy_from_slice({src});\n"));
        } else if is_bool {
            out.push_str(&format!(
                "{pad}for (c, v) in b[{off}..{end}].iter_mut().zip({flat}.iter()) {{\n{pad}    *c = u8::from(*v);\n{pad}}}\n"
            ));
        } else {
            out.push_str(&format!(
                "{pad}for (c, v) in b[{off}..{end}].chunks_exact_mut({es}).zip({flat}.iter()) {{\n{pad}    c.copy_from_slice(&v.to_be_bytes());\n{pad}}}\n"
            ));
        }
    }

    /// Statements that encode `expr` (level `j`; `is_ref` when `expr` is a reference).
    pub fn encode(&self, out: &mut String, expr: &str, is_ref: bool, j: usize, depth: usize) {
        let pad = ind(depth);
        let star = if is_ref { "*" } else { "" };
        let amp = if is_ref { "" } else { "&" };
        let rt = &self.rt;
        if j == self.k() {
            let line = match &self.elem {
                Elem::Prim(Primitive::String) => {
                    format!("w.put_string({:?}, {amp}{expr})?;", self.err_name)
                }
                Elem::Prim(p) => {
                    let m = match p {
                        Primitive::Int8 => "put_i8",
                        Primitive::Int16 => "put_i16",
                        Primitive::Int32 => "put_i32",
                        Primitive::Int64 => "put_i64",
                        Primitive::Byte => "put_u8",
                        Primitive::Float => "put_f32",
                        Primitive::Double => "put_f64",
                        _ => "put_bool",
                    };
                    format!("w.{m}({star}{expr});")
                }
                Elem::Struct { .. } => format!("{rt}::Message::encode_body({amp}{expr}, w)?;"),
            };
            out.push_str(&format!("{pad}{line}\n"));
            return;
        }
        if self.fixed(j).is_none() {
            out.push_str(&call(
                &pad,
                &format!("{rt}::runtime::check_len"),
                &[
                    format!("{:?}", self.err_name),
                    self.len_expr(j, true),
                    format!("{expr}.len()"),
                ],
                "?;",
            ));
        }
        if self.bulk(j) {
            let (put, _) = self.bulk_suffix();
            out.push_str(&format!(
                "{pad}w.{put}({});\n",
                self.flat(expr, j, is_ref, "")
            ));
            return;
        }
        let v = format!("v{j}");
        out.push_str(&format!("{pad}for {v} in {expr}.iter() {{\n"));
        self.encode(out, &v, true, j + 1, depth + 1);
        out.push_str(&format!("{pad}}}\n"));
    }

    /// Encoded size of the value at level `j`: (constant part, dynamic expressions).
    pub fn size(&self, expr: &str, is_ref: bool, j: usize) -> (usize, Vec<String>) {
        let rt = &self.rt;
        let amp = if is_ref { "" } else { "&" };
        if let (Some(es), Some(n)) = (self.elem_size(), self.fixed_product(j)) {
            return (es.saturating_mul(n), Vec::new());
        }
        if j == self.k() {
            return match &self.elem {
                Elem::Struct { .. } => (0, vec![format!("{rt}::Message::body_size({amp}{expr})")]),
                _ => (0, vec![format!("{rt}::runtime::string_size({amp}{expr})")]),
            };
        }
        if self.bulk(j) {
            // Variable dimension at `j`, fixed below.
            let per = self
                .fixed_product(j + 1)
                .unwrap_or(1)
                .saturating_mul(self.elem_size().unwrap_or(1));
            let e = if per == 1 {
                format!("{expr}.len()")
            } else {
                format!("{expr}.len() * {per}")
            };
            return (0, vec![e]);
        }
        let v = format!("v{j}");
        let is_struct_leaf = j + 1 == self.k() && matches!(self.elem, Elem::Struct { .. });
        let is_string_leaf =
            j + 1 == self.k() && matches!(self.elem, Elem::Prim(Primitive::String));
        let e = if is_struct_leaf {
            format!("{expr}.iter().map({rt}::Message::body_size).sum::<usize>()")
        } else if is_string_leaf {
            format!("{expr}.iter().map(|{v}| {v}.len() + 5).sum::<usize>()")
        } else {
            let (c, d) = self.size(&v, true, j + 1);
            format!(
                "{expr}.iter().map(|{v}| {}).sum::<usize>()",
                join_size(c, &d)
            )
        };
        (0, vec![e])
    }

    /// An expression decoding level `j`, formatted for indentation `depth`.
    pub fn decode(&self, j: usize, depth: usize) -> String {
        let rt = &self.rt;
        let err = format!("{:?}", self.err_name);
        if j == self.k() {
            return match &self.elem {
                Elem::Prim(Primitive::String) => format!("r.get_string({err})?"),
                Elem::Prim(p) => {
                    let m = match p {
                        Primitive::Int8 => "get_i8",
                        Primitive::Int16 => "get_i16",
                        Primitive::Int32 => "get_i32",
                        Primitive::Int64 => "get_i64",
                        Primitive::Byte => "get_u8",
                        Primitive::Float => "get_f32",
                        Primitive::Double => "get_f64",
                        _ => "get_bool",
                    };
                    format!("r.{m}()?")
                }
                Elem::Struct { path, .. } => format!("<{path} as {rt}::Message>::decode_body(r)?"),
            };
        }
        let p1 = ind(depth + 1);
        let p2 = ind(depth + 2);
        let end = ind(depth);
        let a = format!("a{j}");
        let n = format!("n{j}");
        let mut s = String::from("{\n");
        let var = self.fixed(j).is_none();
        if var {
            s.push_str(&call(
                &p1,
                &format!("let {n} = r.check_count"),
                &[err.clone(), self.len_expr(j, false), self.row_bytes(j)],
                "?;",
            ));
        }
        if self.bulk(j) {
            let (_, get) = self.bulk_suffix();
            if var && self.k() == 1 && matches!(self.elem, Elem::Prim(Primitive::Byte)) {
                s.push_str(&format!("{p1}r.take({n})?.to_vec()\n{end}}}"));
                return s;
            }
            let init = if var {
                format!("::std::vec![{}; {n}]", self.default_expr(j + 1))
            } else {
                self.default_expr(j)
            };
            s.push_str(&format!(
                "{p1}let mut {a}: {} = {init};\n",
                self.rust_type(j)
            ));
            s.push_str(&format!(
                "{p1}r.{get}({})?;\n",
                self.flat(&a, j, false, "_mut")
            ));
            s.push_str(&format!("{p1}{a}\n{end}}}"));
            return s;
        }
        let inner = self.decode(j + 1, depth + 2);
        if var {
            s.push_str(&format!(
                "{p1}let mut {a} = ::std::vec::Vec::with_capacity({n});\n"
            ));
            s.push_str(&format!(
                "{p1}for _ in 0..{n} {{\n{p2}{a}.push({inner});\n{p1}}}\n"
            ));
        } else {
            s.push_str(&format!(
                "{p1}let mut {a}: {} = {};\n",
                self.rust_type(j),
                self.default_expr(j)
            ));
            s.push_str(&format!(
                "{p1}for s{j} in {a}.iter_mut() {{\n{p2}*s{j} = {inner};\n{p1}}}\n"
            ));
        }
        s.push_str(&format!("{p1}{a}\n{end}}}"));
        s
    }

    /// Minimum encoded size of one element of the variable level `j`.
    fn row_bytes(&self, j: usize) -> String {
        let elem_min = match &self.elem {
            Elem::Prim(p) => p.min_wire_size(),
            Elem::Struct { min_size, .. } => *min_size,
        };
        let mut fixed = elem_min;
        let mut vars = Vec::new();
        for i in j + 1..self.k() {
            match self.fixed(i) {
                Some(n) => fixed = fixed.saturating_mul(n),
                None => vars.push(self.len_expr(i, false)),
            }
        }
        if vars.is_empty() {
            fixed.to_string()
        } else {
            format!(
                "{}::runtime::row_size(&[{}], {fixed})",
                self.rt,
                vars.join(", ")
            )
        }
    }
}

/// `c + a + b`, or just the parts that are there.
pub fn join_size(c: usize, dynamic: &[String]) -> String {
    let mut parts: Vec<String> = Vec::new();
    if c != 0 || dynamic.is_empty() {
        parts.push(c.to_string());
    }
    parts.extend(dynamic.iter().cloned());
    parts.join(" + ")
}
