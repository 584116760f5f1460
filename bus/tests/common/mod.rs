//! Hand-written `Message` impls for the bus tests (independent of generated types).
#![allow(dead_code)]

use lcm_types::runtime::{string_size, Reader, Writer};
use lcm_types::{DecodeError, EncodeError, Message};

/// `test.ping_t { int64_t seq; string text; }`
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ping {
    pub seq: i64,
    pub text: String,
}

impl Message for Ping {
    const TYPE_NAME: &'static str = "test.ping_t";
    const FINGERPRINT: u64 = 0x0123_4567_89ab_cdef;

    fn encode_body(&self, w: &mut Writer) -> Result<(), EncodeError> {
        w.put_i64(self.seq);
        w.put_string("text", &self.text)
    }
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            seq: r.get_i64()?,
            text: r.get_string("text")?,
        })
    }
    fn body_size(&self) -> usize {
        8 + string_size(&self.text)
    }
}

/// `test.blob_t { int32_t n; byte data[n]; }` for large messages.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Blob {
    pub data: Vec<u8>,
}

impl Message for Blob {
    const TYPE_NAME: &'static str = "test.blob_t";
    const FINGERPRINT: u64 = 0x0fed_cba9_8765_4321;

    fn encode_body(&self, w: &mut Writer) -> Result<(), EncodeError> {
        let n = i32::try_from(self.data.len()).map_err(|_| EncodeError::LengthMismatch {
            field: "data",
            declared: i64::MAX,
            actual: self.data.len(),
        })?;
        w.put_i32(n);
        w.put_bytes(&self.data);
        Ok(())
    }
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let n = i64::from(r.get_i32()?);
        let n = r.check_array_len("data", n, 1)?;
        Ok(Self {
            data: r.take(n)?.to_vec(),
        })
    }
    fn body_size(&self) -> usize {
        4 + self.data.len()
    }
}

pub fn ping(seq: i64) -> Ping {
    Ping {
        seq,
        text: format!("ping {seq}"),
    }
}
