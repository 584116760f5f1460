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

pub mod astar;
pub mod circle;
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
    /// A grid or planner configuration that cannot be used: TOML that does not parse, a
    /// value that is not finite or out of range, a grid of more than
    /// [`MAX_CELLS`](grid::MAX_CELLS) cells. The message says which.
    #[error("invalid grid configuration: {0}")]
    InvalidConfig(String),
    /// A circle with a non-finite centre or a negative or non-finite radius; the grid is left
    /// unchanged.
    #[error("invalid obstacle: {0}")]
    InvalidObstacle(String),
    /// D* Lite cannot vouch for its answer (the message says why): a queue key did not fit
    /// its 48 bits (costs or facets beyond what the queue supports; never on a grid, see
    /// [`dstar`], "Keys"), or the path descent dead-ended or did not reach the goal.
    #[error("planner state inconsistent: {0}")]
    Inconsistent(&'static str),
    /// A malformed line of a Moving AI `.map` or `.scen` file.
    #[error("{file}:{line}: {message}")]
    Parse {
        /// The file, as the caller named it.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong with the line.
        message: String,
    },
    /// A file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// The file's path.
        file: String,
        /// Why reading it failed.
        #[source]
        source: std::io::Error,
    },
    /// A world file (`shoal plan --scenario`) that does not parse or holds invalid values.
    #[error("invalid world file {file}: {message}")]
    World {
        /// The file, as the caller named it.
        file: String,
        /// What is wrong (for an obstacle, with its index in the list).
        message: String,
    },
}

/// Result with the planner [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
