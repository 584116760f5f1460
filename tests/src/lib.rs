//! Helpers shared by shoal's cross-crate integration and interop tests.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

pub mod child;
pub mod flood;
pub mod forge;
pub mod logger;
pub mod netns;
pub mod peers;
pub mod shoal_bin;
pub mod team;
