//! V/triangle and line formations with leader fault detection.
//!
//! A team of robots keeps a triangle / V formation around a *virtual leader* in open water and
//! switches to a *line* behind a real leader (who follows the planner's path) when obstacles
//! appear. Followers in line mode track their predecessor's breadcrumb trail. A robot that
//! silently stops is detected from its observed positions and replaced.
//!
//! - [`geometry`]: slots `(d, theta)` around a virtual leader, shapes, the leader's heading.
//! - [`polyline`]: closest points and arc lengths on paths.
//! - [`breadcrumbs`]: recorded tracks and the point `d` behind a predecessor along its track.
//! - [`separation`]: clearance and detour filters applied to every target.
//! - [`mode`]: modes, switching, ranks and the ordered release at the V -> line switch.
//! - [`faults`]: motion and heartbeat fault state machines.
//! - [`metrics`]: formation, spacing and cross-track errors with running RMS / max.
//! - [`engine`]: all of the above combined, fed with plain observations, stepped in message time.
//! - [`node`]: the bus node (`bus::node::Node`) around the engine.
//! - [`config`]: TOML configuration.

pub mod breadcrumbs;
pub mod config;
pub mod engine;
pub mod error;
pub mod faults;
pub mod geometry;
pub mod metrics;
pub mod mode;
pub mod node;
pub mod polyline;
pub mod route;
pub mod separation;

pub use error::{Error, Result};
