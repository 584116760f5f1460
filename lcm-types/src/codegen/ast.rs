//! The parsed form of an LCM schema: structs, their consts and members.

use std::fmt;

/// A position in a schema file (1-based line and column, columns count characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Pos {
    pub line: u32,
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
    Int8,
    Int16,
    Int32,
    Int64,
    Byte,
    Float,
    Double,
    String,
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
    Primitive(Primitive),
    /// Fully qualified: `pkg.name_t`, or just `name_t` for a file without a package.
    Struct(String),
}

impl TypeRef {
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
    Fixed { size: usize, text: String, pos: Pos },
    /// A size given by an earlier integer member.
    Var { member: String, pos: Pos },
}

impl Dim {
    pub fn is_var(&self) -> bool {
        matches!(self, Self::Var { .. })
    }
    pub fn pos(&self) -> Pos {
        match self {
            Self::Fixed { pos, .. } | Self::Var { pos, .. } => *pos,
        }
    }
}

/// A member of a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub name: String,
    pub pos: Pos,
    pub ty: TypeRef,
    /// Position of the type name (for "unknown type" errors).
    pub ty_pos: Pos,
    /// The type as written in the schema.
    pub ty_text: String,
    pub dims: Vec<Dim>,
    /// `///` or `/** */` comments before the member.
    pub docs: Vec<String>,
}

/// The value of a const.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConstValue {
    Int(i64),
    Float(f64),
}

/// A `const` declaration inside a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstDef {
    pub name: String,
    pub pos: Pos,
    pub ty: Primitive,
    pub value: ConstValue,
    /// The literal as written.
    pub text: String,
    pub docs: Vec<String>,
}

/// One `struct` of a schema file.
#[derive(Debug, Clone, PartialEq)]
pub struct StructDef {
    /// File the struct was read from (as given to the parser).
    pub file: String,
    pub pos: Pos,
    /// Package (dotted), empty when the file has none.
    pub package: String,
    /// Short name, e.g. `pose_t`.
    pub name: String,
    pub docs: Vec<String>,
    pub consts: Vec<ConstDef>,
    pub members: Vec<Member>,
}

impl StructDef {
    /// `package.name`, or just `name` without a package.
    pub fn full_name(&self) -> String {
        full_name(&self.package, &self.name)
    }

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
