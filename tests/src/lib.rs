//! Helpers shared by shoal's cross-crate integration and interop tests.
