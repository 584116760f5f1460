//! D* Lite path planner on an 8-connected grid with obstacle inflation.
//!
//! - [`cost`]: exact fixed-point costs (1 cell = 1_000_000 units) and the octile heuristic;
//! - [`graph`]: the [`Graph`](graph::Graph) trait the searches are generic over, and
//!   [`Potentials`](graph::Potentials), the heuristic as the largest of a few potentials
//!   (implemented for the grid's octile distance in [`potentials`]);
//! - [`heap`]: the indexed 4-ary heaps of D* Lite's queue, one per facet;
//! - [`grid`] and [`inflation`]: the occupancy grid, circular obstacles, change tracking;
//! - [`dstar`]: D* Lite (optimized version, Koenig & Likhachev 2002);
//! - [`astar`]: A* from scratch with the same costs (baseline and oracle);
//! - [`grid_planner`]: a grid plus D* Lite with world coordinates and plan statuses;
//! - [`movingai`]: the Moving AI `.map` / `.scen` benchmark formats;
//! - [`world`]: the small world TOML used by `shoal plan --scenario`;
//! - [`mapgen`]: seeded map generators; [`nav`]: navigation in unknown terrain;
//! - [`fusion`]: per-obstacle fusion of noisy reports (recursive mean with variance);
//! - [`obstacle_map`]: the node's fused obstacle reports;
//! - [`path_choice`]: plan hysteresis (keep the current path unless blocked, invalid or
//!   clearly longer), path flips;
//! - [`tracking`]: the leader's setpoint on its path (velocity feed-forward);
//! - [`node`]: the planner bus node ([`config`]: its TOML configuration).
// Documentation debt (issue 18): some public items are not documented yet; this allow goes
// when they are (`[workspace.lints.rust] missing_docs`).
#![allow(missing_docs)]

pub mod astar;
pub mod config;
pub mod cost;
pub mod dstar;
pub mod engine;
pub mod fusion;
pub mod graph;
pub mod grid;
pub mod grid_planner;
pub mod heap;
pub mod inflation;
pub mod mapgen;
pub mod movingai;
pub mod nav;
pub mod node;
pub mod obstacle_map;
pub mod path_choice;
pub mod polyline;
pub mod potentials;
pub mod tracking;
pub mod world;

#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

/// Errors of the planner crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error("invalid grid configuration: {0}")]
    InvalidConfig(String),
    #[error("invalid obstacle: {0}")]
    InvalidObstacle(String),
    #[error("planner state inconsistent: {0}")]
    Inconsistent(&'static str),
    #[error("{file}:{line}: {message}")]
    Parse {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("invalid world file {file}: {message}")]
    World { file: String, message: String },
}

/// Result with the planner [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
