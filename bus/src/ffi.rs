//! Raw bindgen bindings over liblcm's `<lcm/lcm.h>` and `<lcm/eventlog.h>` (Debian 1.3.1).
//!
//! Nothing outside this crate should need these; [`crate::Lcm`] is the safe API. They are
//! public for tools that want to compare against raw liblcm.

#![allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code
)]
#![allow(clippy::all, missing_docs)]

include!(concat!(env!("OUT_DIR"), "/lcm_bindings.rs"));
