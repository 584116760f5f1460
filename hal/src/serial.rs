//! The serial (hardware) backend: not built yet (issue 8).
//!
//! [`open`] exists so that `serial://` URLs parse, reach the factory and fail with a clear
//! error at open time rather than being silently faked.

use crate::backend::DynBackend;
use crate::error::{Error, Result};
use std::path::Path;

/// Opens a serial backend. Always fails until issue 8 lands.
pub fn open(device: &Path, _baud: u32, _obstacles: Option<&Path>) -> Result<DynBackend> {
    Err(Error::SerialNotBuilt {
        device: device.display().to_string(),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn open_fails_clearly() {
        let err = super::open(std::path::Path::new("/dev/ttyUSB0"), 115_200, None)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert_eq!(
            err,
            "serial backend not built yet (issue 8): cannot open /dev/ttyUSB0"
        );
    }
}
