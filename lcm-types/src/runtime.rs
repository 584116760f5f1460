//! Wire-format runtime shared by generated code and the dynamic codec.
//!
//! LCM encodes big-endian with no padding: a top-level message starts with its 8-byte
//! fingerprint, nested structs carry none. Strings are an `int32` length that counts the
//! trailing NUL, the bytes, then the NUL. Booleans and `byte`s are one byte.
//!
//! Decoding never panics and never allocates more than the input can hold: every array
//! length is checked against the bytes left before anything is reserved.

use std::fmt::Debug;

/// Why a buffer could not be decoded. Each way a packet can be bad has its own variant.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The first 8 bytes are not this type's fingerprint.
    #[error("wrong fingerprint for {type_name}: expected {expected:#018x}, found {found:#018x}")]
    WrongFingerprint {
        /// The type being decoded, e.g. `shoal.pose_t`.
        type_name: &'static str,
        /// That type's fingerprint.
        expected: u64,
        /// The buffer's first 8 bytes, big-endian.
        found: u64,
    },
    /// The buffer ended before the message did.
    #[error("truncated buffer: needed {needed} more bytes at offset {offset}, {available} left")]
    Truncated {
        /// Offset of the read that failed, bytes from the start of the buffer.
        offset: usize,
        /// Bytes that read needed.
        needed: usize,
        /// Bytes left from `offset`.
        available: usize,
    },
    /// An array length or string length field is negative.
    #[error("negative length {length} for `{field}` at offset {offset}")]
    NegativeLength {
        /// The member, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// The length as read.
        length: i64,
        /// Where the elements (or the string's bytes) would start, bytes from the start of
        /// the buffer.
        offset: usize,
    },
    /// An array or string claims more elements than the bytes left could hold.
    #[error(
        "impossible length {length} for `{field}` at offset {offset}: only {available} bytes left"
    )]
    ImpossibleLength {
        /// The member, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// The element count claimed (for a string, its length prefix).
        length: i64,
        /// Where the elements (or the string's bytes) would start, bytes from the start of
        /// the buffer.
        offset: usize,
        /// Bytes left from `offset`.
        available: usize,
    },
    /// A string's last byte is not NUL (or its length is zero, which leaves no room for one).
    #[error("string `{field}` at offset {offset} is not NUL-terminated")]
    StringMissingNul {
        /// The member, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// Offset of the string's length prefix, bytes from the start of the buffer.
        offset: usize,
    },
    /// A string holds a NUL before its terminator (it could not be encoded again).
    #[error("string `{field}` at offset {offset} contains a NUL byte before its end")]
    StringInteriorNul {
        /// The member, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// Offset of the string's length prefix, bytes from the start of the buffer.
        offset: usize,
    },
    /// A string's bytes are not UTF-8.
    #[error("string `{field}` at offset {offset} is not valid UTF-8")]
    InvalidUtf8 {
        /// The member, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// Offset of the string's length prefix, bytes from the start of the buffer.
        offset: usize,
    },
    /// Recursive types nested deeper than [`MAX_NESTING`] (guards the decoder's stack).
    #[error("{type_name} nested more than {max} levels deep at offset {offset}")]
    NestingTooDeep {
        /// The recursive type, e.g. `lcmtest.node_t`.
        type_name: &'static str,
        /// The limit, [`MAX_NESTING`].
        max: u32,
        /// Where the value one level too deep starts, bytes from the start of the buffer.
        offset: usize,
    },
    /// Bytes were left over after a complete message.
    #[error("{extra} trailing bytes after a complete {type_name}")]
    TrailingBytes {
        /// The type decoded.
        type_name: &'static str,
        /// Bytes left over.
        extra: usize,
    },
}

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// A variable-length array's element count differs from its length member.
    #[error("`{field}` has {actual} elements but its length member says {declared}")]
    LengthMismatch {
        /// The array, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// The length member's value.
        declared: i64,
        /// The array's element count.
        actual: usize,
    },
    /// A length member is negative.
    #[error("length member for `{field}` is negative ({declared})")]
    NegativeLength {
        /// The array, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// The length member's value.
        declared: i64,
    },
    /// A string holds a NUL byte, which the wire format cannot carry.
    #[error("string `{field}` contains a NUL byte")]
    StringContainsNul {
        /// The string member, as `type_t.member` (the struct's short name).
        field: &'static str,
    },
    /// A string is longer than an `int32` length can describe.
    #[error("string `{field}` is too long for the wire format ({len} bytes)")]
    StringTooLong {
        /// The string member, as `type_t.member` (the struct's short name).
        field: &'static str,
        /// The string's length, bytes (without the NUL).
        len: usize,
    },
}

/// A type that LCM can put on the wire. Implemented by generated code.
pub trait Message: Sized + Clone + Debug + PartialEq + Default + Send + 'static {
    /// Fully qualified LCM type name, e.g. `shoal.pose_t`.
    const TYPE_NAME: &'static str;
    /// The 64-bit fingerprint lcm-gen computes for this type.
    const FINGERPRINT: u64;

    /// Appends the body (no fingerprint) to `w`.
    fn encode_body(&self, w: &mut Writer) -> Result<(), EncodeError>;
    /// Reads a body (no fingerprint) from `r`.
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
    /// Size of the body in bytes, as `encode_body` would write it.
    fn body_size(&self) -> usize;

    /// Encodes a top-level message: fingerprint then body.
    #[inline]
    fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut w = Writer::with_capacity(8 + self.body_size());
        w.put_u64(Self::FINGERPRINT);
        self.encode_body(&mut w)?;
        Ok(w.into_bytes())
    }

    /// Encodes a top-level message into `buf` (cleared first), reusing its allocation: a
    /// publisher that keeps one buffer encodes without allocating.
    #[inline]
    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        buf.clear();
        let mut w = Writer::from_vec(std::mem::take(buf));
        w.reserve(8 + self.body_size());
        w.put_u64(Self::FINGERPRINT);
        let result = self.encode_body(&mut w);
        *buf = w.into_bytes();
        if result.is_err() {
            buf.clear();
        }
        result
    }

    /// Decodes a top-level message, checking the fingerprint and that nothing is left over.
    #[inline]
    fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(buf);
        let found = r.get_u64()?;
        if found != Self::FINGERPRINT {
            return Err(DecodeError::WrongFingerprint {
                type_name: Self::TYPE_NAME,
                expected: Self::FINGERPRINT,
                found,
            });
        }
        let msg = Self::decode_body(&mut r)?;
        if r.remaining() != 0 {
            return Err(DecodeError::TrailingBytes {
                type_name: Self::TYPE_NAME,
                extra: r.remaining(),
            });
        }
        Ok(msg)
    }
}

/// Reads the fingerprint of a top-level message without decoding it.
pub fn peek_fingerprint(buf: &[u8]) -> Option<u64> {
    let head: [u8; 8] = buf.get(..8)?.try_into().ok()?;
    Some(u64::from_be_bytes(head))
}

/// Big-endian byte sink.
#[derive(Debug, Default, Clone)]
pub struct Writer {
    buf: Vec<u8>,
}

macro_rules! put_num {
    ($($name:ident: $t:ty),* $(,)?) => {
        $(
            #[doc = concat!("Writes one `", stringify!($t), "`, big-endian.")]
            #[inline]
            pub fn $name(&mut self, v: $t) {
                self.buf.extend_from_slice(&v.to_be_bytes());
            }
        )*
    };
}

macro_rules! put_nums {
    ($($name:ident: $t:ty),* $(,)?) => {
        $(
            /// Writes a slice of numbers big-endian (arrays are copied in bulk).
            #[inline]
            pub fn $name(&mut self, v: &[$t]) {
                const N: usize = std::mem::size_of::<$t>();
                let start = self.buf.len();
                self.buf.resize(start + v.len() * N, 0);
                if let Some(dst) = self.buf.get_mut(start..) {
                    for (d, x) in dst.chunks_exact_mut(N).zip(v) {
                        d.copy_from_slice(&x.to_be_bytes());
                    }
                }
            }
        )*
    };
}

impl Writer {
    // `#[inline]`: `Message::encode` is instantiated in the caller's crate, and an out-of-line
    // `with_capacity` there made `Pose::encode` 1.3-1.5x slower than lcm-gen's C (BENCHMARKS.md).
    /// An empty writer.
    #[inline]
    pub fn new() -> Self {
        Self::default()
    }
    /// An empty writer with room for `n` bytes.
    #[inline]
    pub fn with_capacity(n: usize) -> Self {
        Self {
            buf: Vec::with_capacity(n),
        }
    }
    /// A writer appending to `buf` (its contents are kept).
    #[inline]
    pub fn from_vec(buf: Vec<u8>) -> Self {
        Self { buf }
    }
    /// Reserves room for `n` more bytes.
    #[inline]
    pub fn reserve(&mut self, n: usize) {
        self.buf.reserve(n);
    }
    /// The bytes written (including those of the `Vec` given to [`Writer::from_vec`]).
    #[inline]
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    /// Bytes written so far.
    #[inline]
    pub fn len(&self) -> usize {
        self.buf.len()
    }
    /// True when nothing has been written.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }
    put_num!(put_i8: i8, put_i16: i16, put_i32: i32, put_i64: i64, put_u64: u64, put_f32: f32, put_f64: f64);
    /// Writes one `byte`.
    #[inline]
    pub fn put_u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// Writes a boolean as one byte, 1 or 0.
    #[inline]
    pub fn put_bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// Writes raw bytes as they are.
    #[inline]
    pub fn put_bytes(&mut self, v: &[u8]) {
        self.buf.extend_from_slice(v);
    }
    put_nums!(
        put_i16s: i16, put_i32s: i32, put_i64s: i64, put_f32s: f32, put_f64s: f64
    );
    /// Writes `int8_t`s, one byte each.
    #[inline]
    pub fn put_i8s(&mut self, v: &[i8]) {
        self.buf.extend(v.iter().map(|&x| x.to_be_bytes()[0]));
    }
    /// Writes booleans, one byte each.
    #[inline]
    pub fn put_bools(&mut self, v: &[bool]) {
        self.buf.extend(v.iter().map(|&x| u8::from(x)));
    }
    /// Writes an LCM string: length including NUL, bytes, NUL.
    pub fn put_string(&mut self, field: &'static str, s: &str) -> Result<(), EncodeError> {
        if s.as_bytes().contains(&0) {
            return Err(EncodeError::StringContainsNul { field });
        }
        let len = i32::try_from(s.len() + 1).map_err(|_| EncodeError::StringTooLong {
            field,
            len: s.len(),
        })?;
        self.put_i32(len);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        Ok(())
    }
}

/// Encoded size of an LCM string.
#[inline]
pub fn string_size(s: &str) -> usize {
    4 + s.len() + 1
}

/// Checks that a variable-length array matches its length member before encoding.
#[inline]
pub fn check_len(field: &'static str, declared: i64, actual: usize) -> Result<(), EncodeError> {
    if declared < 0 {
        return Err(EncodeError::NegativeLength { field, declared });
    }
    if usize::try_from(declared).ok() != Some(actual) {
        return Err(EncodeError::LengthMismatch {
            field,
            declared,
            actual,
        });
    }
    Ok(())
}

/// Big-endian byte source over a borrowed buffer.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    depth: u32,
    zero_size_budget: usize,
}

/// How deep recursive types (e.g. a tree of `node_t`) may nest when decoding.
pub const MAX_NESTING: u32 = 256;

/// How many array elements with an encoded size of zero (empty structs, rows whose inner
/// dimensions are zero) one decode may create: they take no input bytes, so the input
/// cannot bound them.
pub const ZERO_SIZE_ELEMENTS: usize = 1 << 16;

/// Smallest encoded size of an array row: `fixed` times every variable inner dimension
/// (negative dimensions count as zero; they are rejected when their own level is read).
#[inline]
pub fn row_size(var_dims: &[i64], fixed: usize) -> usize {
    var_dims.iter().fold(fixed, |acc, &d| {
        acc.saturating_mul(usize::try_from(d.max(0)).unwrap_or(usize::MAX))
    })
}

macro_rules! get_num {
    ($($name:ident: $t:ty),* $(,)?) => {
        $(
            #[doc = concat!(
                "Reads one big-endian `", stringify!($t), "`; ",
                "[`DecodeError::Truncated`] if too few bytes are left."
            )]
            #[inline]
            pub fn $name(&mut self) -> Result<$t, DecodeError> {
                const N: usize = std::mem::size_of::<$t>();
                let bytes = self.take(N)?;
                let mut a = [0u8; N];
                a.copy_from_slice(bytes);
                Ok(<$t>::from_be_bytes(a))
            }
        )*
    };
}

macro_rules! get_nums {
    ($($name:ident: $t:ty),* $(,)?) => {
        $(
            /// Fills `out` with big-endian numbers (arrays are copied in bulk).
            #[inline]
            pub fn $name(&mut self, out: &mut [$t]) -> Result<(), DecodeError> {
                const N: usize = std::mem::size_of::<$t>();
                let bytes = self.take(out.len() * N)?;
                for (d, c) in out.iter_mut().zip(bytes.chunks_exact(N)) {
                    let mut a = [0u8; N];
                    a.copy_from_slice(c);
                    *d = <$t>::from_be_bytes(a);
                }
                Ok(())
            }
        )*
    };
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`, at nesting depth 0 with a full zero-size budget
    /// ([`ZERO_SIZE_ELEMENTS`]).
    pub fn new(buf: &'a [u8]) -> Self {
        Self {
            buf,
            pos: 0,
            depth: 0,
            zero_size_budget: ZERO_SIZE_ELEMENTS,
        }
    }
    /// Bytes not yet read.
    #[inline]
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    /// Offset of the next byte.
    #[inline]
    pub fn offset(&self) -> usize {
        self.pos
    }
    /// Takes the next `n` bytes.
    #[inline]
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                offset: self.pos,
                needed: n,
                available: self.remaining(),
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    get_num!(get_i8: i8, get_i16: i16, get_i32: i32, get_i64: i64, get_u64: u64, get_f32: f32, get_f64: f64);
    /// Reads one `byte`.
    #[inline]
    pub fn get_u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }
    /// LCM booleans are one byte; any non-zero value is true (as in liblcm's C and Python).
    #[inline]
    pub fn get_bool(&mut self) -> Result<bool, DecodeError> {
        Ok(self.get_u8()? != 0)
    }
    /// Validates an array length read from the wire: not negative, and `len * min_elem_size`
    /// bytes must still be available. Returns it as `usize`, safe to reserve.
    #[inline]
    pub fn check_array_len(
        &self,
        field: &'static str,
        len: i64,
        min_elem_size: usize,
    ) -> Result<usize, DecodeError> {
        if len < 0 {
            return Err(DecodeError::NegativeLength {
                field,
                length: len,
                offset: self.pos,
            });
        }
        let n = usize::try_from(len).map_err(|_| DecodeError::ImpossibleLength {
            field,
            length: len,
            offset: self.pos,
            available: self.remaining(),
        })?;
        let fits = n
            .checked_mul(min_elem_size.max(1))
            .is_some_and(|b| b <= self.remaining());
        if !fits {
            return Err(DecodeError::ImpossibleLength {
                field,
                length: len,
                offset: self.pos,
                available: self.remaining(),
            });
        }
        Ok(n)
    }
    /// Validates the element count of an array level whose elements take at least
    /// `elem_wire_size` bytes each. Elements of size zero draw on a per-decode budget
    /// ([`ZERO_SIZE_ELEMENTS`]) instead, so a decode never allocates more than a fixed
    /// multiple of its input.
    #[inline]
    pub fn check_count(
        &mut self,
        field: &'static str,
        len: i64,
        elem_wire_size: usize,
    ) -> Result<usize, DecodeError> {
        if elem_wire_size > 0 || len <= 0 {
            return self.check_array_len(field, len, elem_wire_size);
        }
        let n = usize::try_from(len).unwrap_or(usize::MAX);
        if n > self.zero_size_budget {
            return Err(DecodeError::ImpossibleLength {
                field,
                length: len,
                offset: self.pos,
                available: self.remaining(),
            });
        }
        self.zero_size_budget -= n;
        Ok(n)
    }

    /// Runs `f` one nesting level deeper, failing past [`MAX_NESTING`]. Generated decoders of
    /// recursive types wrap their body in this.
    #[inline]
    pub fn nested<T>(
        &mut self,
        type_name: &'static str,
        f: impl FnOnce(&mut Self) -> Result<T, DecodeError>,
    ) -> Result<T, DecodeError> {
        if self.depth >= MAX_NESTING {
            return Err(DecodeError::NestingTooDeep {
                type_name,
                max: MAX_NESTING,
                offset: self.pos,
            });
        }
        self.depth += 1;
        let out = f(self);
        self.depth -= 1;
        out
    }

    get_nums!(
        get_i16s_into: i16, get_i32s_into: i32, get_i64s_into: i64,
        get_f32s_into: f32, get_f64s_into: f64
    );
    /// Fills `out` with raw bytes.
    #[inline]
    pub fn get_bytes_into(&mut self, out: &mut [u8]) -> Result<(), DecodeError> {
        out.copy_from_slice(self.take(out.len())?);
        Ok(())
    }
    /// Fills `out` with `int8_t`s.
    #[inline]
    pub fn get_i8s_into(&mut self, out: &mut [i8]) -> Result<(), DecodeError> {
        let bytes = self.take(out.len())?;
        for (d, &b) in out.iter_mut().zip(bytes) {
            *d = i8::from_be_bytes([b]);
        }
        Ok(())
    }
    /// Fills `out` with booleans (non-zero is true).
    #[inline]
    pub fn get_bools_into(&mut self, out: &mut [bool]) -> Result<(), DecodeError> {
        let bytes = self.take(out.len())?;
        for (d, &b) in out.iter_mut().zip(bytes) {
            *d = b != 0;
        }
        Ok(())
    }
    /// Reads an LCM string.
    pub fn get_string(&mut self, field: &'static str) -> Result<String, DecodeError> {
        let start = self.pos;
        let len = i64::from(self.get_i32()?);
        let n = self.check_array_len(field, len, 1)?;
        if n == 0 {
            return Err(DecodeError::StringMissingNul {
                field,
                offset: start,
            });
        }
        let bytes = self.take(n)?;
        let (body, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(DecodeError::StringMissingNul {
                field,
                offset: start,
            });
        }
        if body.contains(&0) {
            return Err(DecodeError::StringInteriorNul {
                field,
                offset: start,
            });
        }
        String::from_utf8(body.to_vec()).map_err(|_| DecodeError::InvalidUtf8 {
            field,
            offset: start,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_round_trip_and_size() {
        let mut w = Writer::new();
        w.put_string("s", "héllo").unwrap();
        let bytes = w.into_bytes();
        assert_eq!(bytes.len(), string_size("héllo"));
        assert_eq!(&bytes[..4], &7i32.to_be_bytes());
        let mut r = Reader::new(&bytes);
        assert_eq!(r.get_string("s").unwrap(), "héllo");
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn string_errors_are_distinct() {
        // Length 3 but last byte not NUL.
        let mut r = Reader::new(&[0, 0, 0, 3, b'a', b'b', b'c']);
        assert!(matches!(
            r.get_string("s"),
            Err(DecodeError::StringMissingNul { .. })
        ));
        // Zero length has no room for the NUL.
        let mut r = Reader::new(&[0, 0, 0, 0]);
        assert!(matches!(
            r.get_string("s"),
            Err(DecodeError::StringMissingNul { .. })
        ));
        // A NUL inside the string.
        let mut r = Reader::new(&[0, 0, 0, 3, b'a', 0, 0]);
        assert!(matches!(
            r.get_string("s"),
            Err(DecodeError::StringInteriorNul { offset: 0, .. })
        ));
        // Invalid UTF-8.
        let mut r = Reader::new(&[0, 0, 0, 2, 0xff, 0]);
        assert!(matches!(
            r.get_string("s"),
            Err(DecodeError::InvalidUtf8 { .. })
        ));
        // Negative length.
        let mut r = Reader::new(&[0xff, 0xff, 0xff, 0xfe]);
        assert!(matches!(
            r.get_string("s"),
            Err(DecodeError::NegativeLength { .. })
        ));
        // Longer than the buffer.
        let mut r = Reader::new(&[0, 0, 0, 9, b'a', 0]);
        assert!(matches!(
            r.get_string("s"),
            Err(DecodeError::ImpossibleLength { .. })
        ));
        // Interior NUL cannot be encoded.
        assert_eq!(
            Writer::new().put_string("s", "a\0b"),
            Err(EncodeError::StringContainsNul { field: "s" })
        );
    }

    #[test]
    fn array_len_never_overallocates() {
        let r = Reader::new(&[0u8; 16]);
        assert_eq!(r.check_array_len("a", 2, 8).unwrap(), 2);
        assert!(matches!(
            r.check_array_len("a", 3, 8),
            Err(DecodeError::ImpossibleLength { .. })
        ));
        assert!(matches!(
            r.check_array_len("a", i64::MAX, 8),
            Err(DecodeError::ImpossibleLength { .. })
        ));
        assert!(matches!(
            r.check_array_len("a", -1, 8),
            Err(DecodeError::NegativeLength { .. })
        ));
    }

    #[test]
    fn truncated_reads_report_offset() {
        let mut r = Reader::new(&[1, 2, 3]);
        assert_eq!(
            r.get_i32(),
            Err(DecodeError::Truncated {
                offset: 0,
                needed: 4,
                available: 3
            })
        );
    }

    #[test]
    fn check_len_catches_mismatch() {
        assert!(check_len("a", 2, 2).is_ok());
        assert!(matches!(
            check_len("a", 3, 2),
            Err(EncodeError::LengthMismatch { .. })
        ));
        assert!(matches!(
            check_len("a", -1, 0),
            Err(EncodeError::NegativeLength { .. })
        ));
    }
}
