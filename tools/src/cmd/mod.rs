pub mod lcm_gen;
pub mod formation;
pub mod robot;
pub mod plan;
pub mod planner;
pub mod run;
