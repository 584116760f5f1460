pub mod lcm_gen;
