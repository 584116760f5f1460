//! The parsed form of an LCM schema: structs, their consts and members.

use std::fmt;

/// A position in a schema file (1-based line and column, columns count characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Pos {
    /// Line, from 1 (0 in [`Pos::default`]: no position, the error is about a whole file).
    pub line: u32,
    /// Column, from 1, in characters (not bytes).
    pub col: u32,
}

impl fmt::Display for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// LCM's primitive types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    /// `int8_t`: Rust `i8`, 1 byte.
    Int8,
    /// `int16_t`: Rust `i16`, 2 bytes.
    Int16,
    /// `int32_t`: Rust `i32`, 4 bytes.
    Int32,
    /// `int64_t`: Rust `i64`, 8 bytes.
    Int64,
    /// `byte`: Rust `u8`, 1 byte.
    Byte,
    /// `float`: Rust `f32`, 4 bytes.
    Float,
    /// `double`: Rust `f64`, 8 bytes.
    Double,
    /// `string`: Rust `String`; on the wire an `int32` length counting the NUL, the UTF-8
    /// bytes, then the NUL.
    String,
    /// `boolean`: Rust `bool`, 1 byte (0 or 1; any non-zero byte decodes as true).
    Boolean,
}

impl Primitive {
    /// Looks up a primitive by its schema spelling (`int8_t`, `double`, ...).
    pub fn from_lcm_name(name: &str) -> Option<Self> {
        Some(match name {
            "int8_t" => Self::Int8,
            "int16_t" => Self::Int16,
            "int32_t" => Self::Int32,
            "int64_t" => Self::Int64,
            "byte" => Self::Byte,
            "float" => Self::Float,
            "double" => Self::Double,
            "string" => Self::String,
            "boolean" => Self::Boolean,
            _ => return None,
        })
    }

    /// The schema spelling, as hashed into fingerprints.
    pub fn lcm_name(self) -> &'static str {
        match self {
            Self::Int8 => "int8_t",
            Self::Int16 => "int16_t",
            Self::Int32 => "int32_t",
            Self::Int64 => "int64_t",
            Self::Byte => "byte",
            Self::Float => "float",
            Self::Double => "double",
            Self::String => "string",
            Self::Boolean => "boolean",
        }
    }

    /// The Rust type generated for this primitive.
    pub fn rust_name(self) -> &'static str {
        match self {
            Self::Int8 => "i8",
            Self::Int16 => "i16",
            Self::Int32 => "i32",
            Self::Int64 => "i64",
            Self::Byte => "u8",
            Self::Float => "f32",
            Self::Double => "f64",
            Self::String => "::std::string::String",
            Self::Boolean => "bool",
        }
    }

    /// Encoded size in bytes; `None` for strings (variable).
    pub fn wire_size(self) -> Option<usize> {
        match self {
            Self::Int8 | Self::Byte | Self::Boolean => Some(1),
            Self::Int16 => Some(2),
            Self::Int32 | Self::Float => Some(4),
            Self::Int64 | Self::Double => Some(8),
            Self::String => None,
        }
    }

    /// Smallest encoded size: a string needs its length and NUL.
    pub fn min_wire_size(self) -> usize {
        self.wire_size().unwrap_or(5)
    }

    /// True for the types a variable dimension may name (int8_t..int64_t).
    pub fn is_integer(self) -> bool {
        matches!(self, Self::Int8 | Self::Int16 | Self::Int32 | Self::Int64)
    }

    /// True for the types a const may have.
    pub fn is_const_type(self) -> bool {
        self.is_integer() || matches!(self, Self::Float | Self::Double)
    }

    /// Inclusive value range of an integer type.
    pub fn int_range(self) -> Option<(i64, i64)> {
        Some(match self {
            Self::Int8 => (i8::MIN.into(), i8::MAX.into()),
            Self::Int16 => (i16::MIN.into(), i16::MAX.into()),
            Self::Int32 => (i32::MIN.into(), i32::MAX.into()),
            Self::Int64 => (i64::MIN, i64::MAX),
            _ => return None,
        })
    }
}

/// The type of a member: a primitive or a (fully qualified) struct name.
#[derive(Debug, Clone, PartialEq)]
pub enum TypeRef {
    /// A primitive type.
    Primitive(Primitive),
    /// Fully qualified: `pkg.name_t`, or just `name_t` for a file without a package.
    Struct(String),
}

impl TypeRef {
    /// The primitive, or `None` for a struct.
    pub fn primitive(&self) -> Option<Primitive> {
        match self {
            Self::Primitive(p) => Some(*p),
            Self::Struct(_) => None,
        }
    }
}

/// One array dimension.
#[derive(Debug, Clone, PartialEq)]
pub enum Dim {
    /// A fixed size; `text` is the literal as written (hashed into the fingerprint).
    Fixed {
        /// The number of elements, 1..=`i32::MAX`.
        size: usize,
        /// The literal as written, e.g. `3` or `0x10`.
        text: String,
        /// Position of the literal.
        pos: Pos,
    },
    /// A size given by an earlier integer member.
    Var {
        /// Name of the length member (in the same struct).
        member: String,
        /// Position of the name in the brackets.
        pos: Pos,
    },
}

impl Dim {
    /// True for a variable dimension (one named by a length member).
    pub fn is_var(&self) -> bool {
        matches!(self, Self::Var { .. })
    }
    /// Where the dimension is written in the schema.
    pub fn pos(&self) -> Pos {
        match self {
            Self::Fixed { pos, .. } | Self::Var { pos, .. } => *pos,
        }
    }
}

/// A member of a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// The member's name as written (Rust keywords become raw identifiers in generated code).
    pub name: String,
    /// Position of the name.
    pub pos: Pos,
    /// The element type (resolved to a fully qualified name for structs).
    pub ty: TypeRef,
    /// Position of the type name (for "unknown type" errors).
    pub ty_pos: Pos,
    /// The type as written in the schema.
    pub ty_text: String,
    /// Array dimensions, outermost first; empty for a scalar.
    pub dims: Vec<Dim>,
    /// `///` or `/** */` comments before the member.
    pub docs: Vec<String>,
}

/// The value of a const.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConstValue {
    /// The value of an integer const, checked to fit its type.
    Int(i64),
    /// The value of a `float` or `double` const (finite; a `float` is rounded to `f32` when
    /// emitted).
    Float(f64),
}

/// A `const` declaration inside a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstDef {
    /// The const's name as written.
    pub name: String,
    /// Position of the name.
    pub pos: Pos,
    /// An integer type, `float` or `double` ([`Primitive::is_const_type`]).
    pub ty: Primitive,
    /// The parsed value.
    pub value: ConstValue,
    /// The literal as written.
    pub text: String,
    /// `///` or `/** */` comments before the `const` (one declaration listing several
    /// consts gives them to the first).
    pub docs: Vec<String>,
}

/// One `struct` of a schema file.
#[derive(Debug, Clone, PartialEq)]
pub struct StructDef {
    /// File the struct was read from (as given to the parser).
    pub file: String,
    /// Position of the struct's name.
    pub pos: Pos,
    /// Package (dotted), empty when the file has none.
    pub package: String,
    /// Short name, e.g. `pose_t`.
    pub name: String,
    /// `///` or `/** */` comments before `struct`, one entry per line.
    pub docs: Vec<String>,
    /// Consts in schema order.
    pub consts: Vec<ConstDef>,
    /// Members in schema order (the order on the wire).
    pub members: Vec<Member>,
}

impl StructDef {
    /// `package.name`, or just `name` without a package.
    pub fn full_name(&self) -> String {
        full_name(&self.package, &self.name)
    }

    /// The member called `name`, if any.
    pub fn member(&self, name: &str) -> Option<&Member> {
        self.members.iter().find(|m| m.name == name)
    }
}

/// Joins a package and a short name.
pub fn full_name(package: &str, name: &str) -> String {
    if package.is_empty() {
        name.to_string()
    } else {
        format!("{package}.{name}")
    }
}
