//! # arcmap
//!
//! Ultrasonic arc-map processing, after the thesis *A comparative study of five
//! algorithms for processing ultrasonic arc maps*: a seeded sonar simulator
//! ([`sim`]), and the five processors with the thesis's success measures,
//! plus the journal version's PM and TBF ([`core`]).
//!
//! This facade only re-exports the two libraries so that a robot can depend
//! on one crate.

#![warn(missing_docs)]
pub use arcmap_core as core;
pub use arcmap_sim as sim;
