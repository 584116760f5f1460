//! `shoal eval`: many seeds of one scenario, aggregated (filled in below).
