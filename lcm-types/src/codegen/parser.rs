//! Recursive-descent parser for LCM schemas (the grammar of lcm-gen 1.3.1).
//!
//! ```text
//! file   := { "package" qname ";" | struct }
//! struct := "struct" qname "{" { const | member } "}"
//! const  := "const" type name "=" number { "," name "=" number } ";"
//! member := qname name dims { "," name dims } ";"
//! dims   := { "[" ( number | name ) "]" }
//! ```

use super::ast::{ConstDef, ConstValue, Dim, Member, Pos, Primitive, StructDef, TypeRef};
use super::lexer::{Tok, Token};
use super::{Error, Result};

struct Parser<'a> {
    file: &'a str,
    tokens: Vec<Token>,
    i: usize,
    package: String,
}

/// Parses a token stream (ending in `Tok::Eof`) into structs.
/// Most dotted parts of a package or type name (`a.b.c` has 3).
pub const MAX_NAME_PARTS: usize = 64;

pub fn parse(file: &str, tokens: Vec<Token>) -> Result<Vec<StructDef>> {
    let mut p = Parser {
        file,
        tokens,
        i: 0,
        package: String::new(),
    };
    let mut out = Vec::new();
    loop {
        match &p.peek().tok {
            Tok::Eof => return Ok(out),
            Tok::Ident(k) if k == "package" => {
                p.next();
                let (name, _) = p.qname("a package name")?;
                p.expect(';')?;
                p.package = name;
            }
            Tok::Ident(k) if k == "struct" => out.push(p.parse_struct()?),
            Tok::Ident(k) if k == "enum" => {
                return Err(
                    p.err_here("enums are not supported by lcm-gen 1.3.1; use int constants")
                )
            }
            other => {
                let msg = format!("expected `struct` or `package`, found {}", other.describe());
                return Err(p.err_here(msg));
            }
        }
    }
}

impl Parser<'_> {
    fn peek(&self) -> &Token {
        // The stream always ends in Eof and `next` never moves past it.
        &self.tokens[self.i.min(self.tokens.len() - 1)]
    }

    fn next(&mut self) -> Token {
        let t = self.peek().clone();
        if self.i + 1 < self.tokens.len() {
            self.i += 1;
        }
        t
    }

    fn err_here(&self, msg: impl Into<String>) -> Error {
        Error::at(self.file, self.peek().pos, msg)
    }

    fn is_punct(&self, c: char) -> bool {
        self.peek().tok == Tok::Punct(c)
    }

    fn expect(&mut self, c: char) -> Result<()> {
        if self.is_punct(c) {
            self.next();
            Ok(())
        } else {
            let msg = format!("expected `{c}`, found {}", self.peek().tok.describe());
            Err(self.err_here(msg))
        }
    }

    fn ident(&mut self, what: &str) -> Result<(String, Pos, Vec<String>)> {
        if let Tok::Ident(name) = &self.peek().tok {
            let name = name.clone();
            let t = self.next();
            return Ok((name, t.pos, t.docs));
        }
        let msg = format!("expected {what}, found {}", self.peek().tok.describe());
        Err(self.err_here(msg))
    }

    /// A possibly dotted name: `a`, `a.b.c`.
    fn qname(&mut self, what: &str) -> Result<(String, Pos)> {
        let (mut name, pos, _) = self.ident(what)?;
        let mut parts = 1;
        while self.is_punct('.') {
            // Packages become nested modules, emitted recursively: keep them shallow.
            parts += 1;
            if parts > MAX_NAME_PARTS {
                return Err(Error::at(
                    self.file,
                    pos,
                    format!("{what} has more than {MAX_NAME_PARTS} dotted parts"),
                ));
            }
            self.next();
            let (part, _, _) = self.ident("a name after `.`")?;
            name.push('.');
            name.push_str(&part);
        }
        Ok((name, pos))
    }

    fn parse_struct(&mut self) -> Result<StructDef> {
        let kw = self.next();
        let (qname, pos) = self.qname("a struct name")?;
        let (package, name) = match qname.rsplit_once('.') {
            Some((p, n)) => (p.to_string(), n.to_string()),
            None => (self.package.clone(), qname),
        };
        self.expect('{')?;
        let mut s = StructDef {
            file: self.file.to_string(),
            pos,
            package,
            name,
            docs: kw.docs,
            consts: Vec::new(),
            members: Vec::new(),
        };
        loop {
            if self.is_punct('}') {
                self.next();
                return Ok(s);
            }
            match &self.peek().tok {
                Tok::Ident(k) if k == "const" => self.parse_const(&mut s)?,
                Tok::Ident(_) => self.parse_member(&mut s)?,
                Tok::Eof => return Err(self.err_here("missing `}` at the end of the struct")),
                other => {
                    let msg = format!(
                        "expected a member, a const or `}}`, found {}",
                        other.describe()
                    );
                    return Err(self.err_here(msg));
                }
            }
        }
    }

    fn parse_const(&mut self, s: &mut StructDef) -> Result<()> {
        let kw = self.next();
        let (ty_name, ty_pos, _) = self.ident("a const type")?;
        let ty = Primitive::from_lcm_name(&ty_name)
            .filter(|p| p.is_const_type())
            .ok_or_else(|| {
                Error::at(
                    self.file,
                    ty_pos,
                    format!(
                        "invalid type `{ty_name}` for a const (allowed: int8_t, int16_t, int32_t, int64_t, float, double)"
                    ),
                )
            })?;
        let mut docs = kw.docs;
        loop {
            let (name, pos, _) = self.ident("a const name")?;
            self.expect('=')?;
            let t = self.next();
            let Tok::Number(text) = t.tok else {
                let msg = format!(
                    "expected a value for const `{name}`, found {}",
                    t.tok.describe()
                );
                return Err(Error::at(self.file, t.pos, msg));
            };
            let value = const_value(ty, &text).map_err(|m| Error::at(self.file, t.pos, m))?;
            s.consts.push(ConstDef {
                name,
                pos,
                ty,
                value,
                text,
                docs: std::mem::take(&mut docs),
            });
            if self.is_punct(',') {
                self.next();
            } else {
                return self.expect(';');
            }
        }
    }

    fn parse_member(&mut self, s: &mut StructDef) -> Result<()> {
        let docs = self.peek().docs.clone();
        let (ty_text, ty_pos) = self.qname("a type")?;
        let ty = match Primitive::from_lcm_name(&ty_text) {
            Some(p) => TypeRef::Primitive(p),
            None if ty_text.contains('.') => TypeRef::Struct(ty_text.clone()),
            None => TypeRef::Struct(super::ast::full_name(&self.package, &ty_text)),
        };
        let mut docs = Some(docs);
        loop {
            let (name, pos, _) = self.ident("a member name")?;
            let mut dims = Vec::new();
            while self.is_punct('[') {
                self.next();
                let t = self.next();
                dims.push(match t.tok {
                    Tok::Number(text) => {
                        let size = fixed_dim(&text).map_err(|m| Error::at(self.file, t.pos, m))?;
                        Dim::Fixed {
                            size,
                            text,
                            pos: t.pos,
                        }
                    }
                    Tok::Ident(member) => Dim::Var { member, pos: t.pos },
                    other => {
                        let msg = format!(
                            "expected an array size (a number or an integer member), found {}",
                            other.describe()
                        );
                        return Err(Error::at(self.file, t.pos, msg));
                    }
                });
                self.expect(']')?;
            }
            s.members.push(Member {
                name,
                pos,
                ty: ty.clone(),
                ty_pos,
                ty_text: ty_text.clone(),
                dims,
                docs: docs.take().unwrap_or_default(),
            });
            if self.is_punct(',') {
                self.next();
            } else {
                return self.expect(';');
            }
        }
    }
}

/// Parses an integer literal: decimal or `0x` hex, optional leading `-`.
fn parse_int(text: &str) -> std::result::Result<i128, String> {
    let (neg, body) = match text.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, text),
    };
    let magnitude = if let Some(hex) = body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
        if hex.is_empty() || !hex.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(format!("invalid hex integer `{text}`"));
        }
        u128::from_str_radix(hex, 16).map_err(|_| format!("integer `{text}` is too large"))?
    } else {
        if body.is_empty() || !body.chars().all(|c| c.is_ascii_digit()) {
            return Err(format!("expected an integer, found `{text}`"));
        }
        if body.len() > 1 && body.starts_with('0') {
            return Err(format!(
                "integer `{text}` has a leading zero (C would read it as octal); write it without"
            ));
        }
        body.parse::<u128>()
            .map_err(|_| format!("integer `{text}` is too large"))?
    };
    let v = i128::try_from(magnitude).map_err(|_| format!("integer `{text}` is too large"))?;
    Ok(if neg { -v } else { v })
}

/// The value of a const literal of type `ty`, range-checked.
pub(super) fn const_value(ty: Primitive, text: &str) -> std::result::Result<ConstValue, String> {
    if let Some((lo, hi)) = ty.int_range() {
        let v = parse_int(text)?;
        if v < i128::from(lo) || v > i128::from(hi) {
            return Err(format!(
                "value {text} is out of range for {} ({lo}..={hi})",
                ty.lcm_name()
            ));
        }
        // In range of an i64 type, so the conversion cannot fail.
        return Ok(ConstValue::Int(i64::try_from(v).unwrap_or_default()));
    }
    let body = text.strip_prefix('-').unwrap_or(text);
    let mantissa_ok = {
        let m = body.split(['e', 'E']).next().unwrap_or("");
        let (int, frac) = m.split_once('.').unwrap_or((m, ""));
        (!int.is_empty() || !frac.is_empty())
            && int.chars().all(|c| c.is_ascii_digit())
            && frac.chars().all(|c| c.is_ascii_digit())
    };
    let exp_ok = match body.split_once(['e', 'E']) {
        None => true,
        Some((_, e)) => {
            let d = e.strip_prefix(['+', '-']).unwrap_or(e);
            !d.is_empty() && d.chars().all(|c| c.is_ascii_digit())
        }
    };
    if !mantissa_ok || !exp_ok {
        return Err(format!(
            "expected a decimal floating point value, found `{text}`"
        ));
    }
    let v: f64 = text
        .parse()
        .map_err(|_| format!("expected a floating point value, found `{text}`"))?;
    let max = if ty == Primitive::Float {
        f64::from(f32::MAX)
    } else {
        f64::MAX
    };
    if !v.is_finite() || v.abs() > max {
        return Err(format!(
            "value {text} is out of range for {}",
            ty.lcm_name()
        ));
    }
    Ok(ConstValue::Float(v))
}

/// A fixed array size: a positive integer that fits an `int32_t`.
fn fixed_dim(text: &str) -> std::result::Result<usize, String> {
    let v = parse_int(text).map_err(|e| format!("invalid array size: {e}"))?;
    if v <= 0 {
        return Err(format!("array size must be > 0, found {text}"));
    }
    if v > i128::from(i32::MAX) {
        return Err(format!(
            "array size {text} is too large (at most {})",
            i32::MAX
        ));
    }
    usize::try_from(v).map_err(|_| format!("array size {text} is too large"))
}

#[cfg(test)]
mod tests {
    use super::super::parse_str;
    use super::*;

    fn err(text: &str) -> String {
        parse_str("t.lcm", text).unwrap_err().to_string()
    }

    #[test]
    fn parses_members_dims_and_consts() {
        let s = parse_str(
            "t.lcm",
            "package p;\n/// The doc.\nstruct x_t {\n  const int32_t A=1, B=-2, C=0x10;\n  const double PI = 3.5;\n  /// n doc\n  int32_t n, m;\n  double w[n][2];\n  q.other_t o[3][m];\n  y_t local;\n}",
        )
        .unwrap();
        assert_eq!(s.len(), 1);
        let s = &s[0];
        assert_eq!(s.full_name(), "p.x_t");
        assert_eq!(s.docs, vec![" The doc."]);
        let names: Vec<_> = s
            .consts
            .iter()
            .map(|c| (c.name.as_str(), c.value))
            .collect();
        assert_eq!(
            names,
            vec![
                ("A", ConstValue::Int(1)),
                ("B", ConstValue::Int(-2)),
                ("C", ConstValue::Int(16)),
                ("PI", ConstValue::Float(3.5))
            ]
        );
        let m: Vec<_> = s.members.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(m, vec!["n", "m", "w", "o", "local"]);
        assert_eq!(s.members[0].docs, vec![" n doc"]);
        assert!(s.members[1].docs.is_empty());
        assert_eq!(s.members[3].ty, TypeRef::Struct("q.other_t".into()));
        assert_eq!(s.members[4].ty, TypeRef::Struct("p.y_t".into()));
        assert!(s.members[2].dims[0].is_var());
        assert!(matches!(s.members[2].dims[1], Dim::Fixed { size: 2, .. }));
    }

    #[test]
    fn qualified_struct_name_sets_its_package_and_no_package_is_allowed() {
        let s = parse_str("t.lcm", "struct a_t { int8_t x; } struct q.b_t { a_t y; }").unwrap();
        assert_eq!(s[0].full_name(), "a_t");
        assert_eq!(s[1].full_name(), "q.b_t");
        assert_eq!(s[1].members[0].ty, TypeRef::Struct("a_t".into()));
    }

    #[test]
    fn const_ranges_per_type() {
        assert!(const_value(Primitive::Int8, "-128").is_ok());
        assert!(const_value(Primitive::Int8, "127").is_ok());
        assert!(const_value(Primitive::Int8, "128").is_err());
        assert!(const_value(Primitive::Int8, "0xff").is_err());
        assert!(const_value(Primitive::Int16, "32768").is_err());
        assert!(const_value(Primitive::Int32, "0xffffffff").is_err());
        assert_eq!(
            const_value(Primitive::Int32, "-0x80000000"),
            Ok(ConstValue::Int(-0x8000_0000))
        );
        assert_eq!(
            const_value(Primitive::Int64, "-9223372036854775808"),
            Ok(ConstValue::Int(i64::MIN))
        );
        assert!(const_value(Primitive::Int64, "9223372036854775808").is_err());
        assert!(const_value(Primitive::Int64, "0xffffffffffffffff").is_err());
        assert!(const_value(Primitive::Int32, "010").is_err());
        assert!(const_value(Primitive::Int32, "1.5").is_err());
        assert!(const_value(Primitive::Float, "1e39").is_err());
        assert!(const_value(Primitive::Double, "1e400").is_err());
        assert!(const_value(Primitive::Double, "nan").is_err());
        assert!(const_value(Primitive::Double, "0x1p3").is_err());
        assert_eq!(
            const_value(Primitive::Double, ".5"),
            Ok(ConstValue::Float(0.5))
        );
        assert_eq!(
            const_value(Primitive::Double, "5."),
            Ok(ConstValue::Float(5.0))
        );
        assert_eq!(
            const_value(Primitive::Double, "-1e-3"),
            Ok(ConstValue::Float(-1e-3))
        );
        assert_eq!(
            const_value(Primitive::Float, "2"),
            Ok(ConstValue::Float(2.0))
        );
    }

    #[test]
    fn syntax_errors_have_positions() {
        assert_eq!(
            err("package p; struct x_t { int32_t a }"),
            "t.lcm:1:35: error: expected `;`, found `}`"
        );
        assert_eq!(
            err("package p;\nstruct x_t {\n  const string S = 1;\n}"),
            "t.lcm:3:9: error: invalid type `string` for a const (allowed: int8_t, int16_t, int32_t, int64_t, float, double)"
        );
        assert_eq!(
            err("package p; struct x_t { const int8_t A = 200; }"),
            "t.lcm:1:42: error: value 200 is out of range for int8_t (-128..=127)"
        );
        assert_eq!(
            err("package p; struct x_t { const int32_t A; }"),
            "t.lcm:1:40: error: expected `=`, found `;`"
        );
        assert_eq!(
            err("package p; struct x_t { int32_t a[0]; }"),
            "t.lcm:1:35: error: array size must be > 0, found 0"
        );
        assert_eq!(
            err("package p; struct x_t { int32_t a[-1]; }"),
            "t.lcm:1:35: error: array size must be > 0, found -1"
        );
        assert_eq!(
            err("package p; struct x_t { int32_t a[2147483648]; }"),
            "t.lcm:1:35: error: array size 2147483648 is too large (at most 2147483647)"
        );
        assert_eq!(
            err("package p; struct x_t { int32_t a; };"),
            "t.lcm:1:37: error: expected `struct` or `package`, found `;`"
        );
        assert_eq!(
            err("package p; struct x_t { int32_t a;"),
            "t.lcm:1:35: error: missing `}` at the end of the struct"
        );
        assert_eq!(
            err("package p; struct x_t { int32_t a[]; }"),
            "t.lcm:1:35: error: expected an array size (a number or an integer member), found `]`"
        );
        assert!(err("package p; enum e_t { A = 1 }").contains("enums are not supported"));
    }
}
