//! simulator backend implementing the shoal HAL for a team of SURs
