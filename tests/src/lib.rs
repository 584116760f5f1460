//! Helpers shared by shoal's cross-crate integration and interop tests.

pub mod child;
pub mod flood;
pub mod logger;
pub mod netns;
pub mod peers;
pub mod shoal_bin;
pub mod team;
