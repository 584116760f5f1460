pub mod lcm_gen;
pub mod formation;
pub mod robot;
