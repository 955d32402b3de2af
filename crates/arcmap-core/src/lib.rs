//! # arcmap-core
//!
//! Everything needed to turn ultrasonic echoes into maps, with no simulation
//! and no command-line concerns, so that a robot can embed it:
//!
//! - the echo model ([`Echo`], [`EchoSet`], [`Scenario`]) and its MCAP log
//!   format ([`echolog`]);
//! - arcs ([`Arc`]) and the dense `u16` vote grid ([`VoteGrid`]);
//! - the five processors of the thesis, one module each: voting and
//!   thresholding ([`vt`]), morphological processing ([`mp`]), directional
//!   maximum ([`dm`]), arc-transversal median ([`atm`]) and Bayesian update
//!   ([`bu`]), and the two its journal version adds, point marking along
//!   the line of sight ([`pm`]) and triangulation-based fusion ([`tbf`]),
//!   behind one entry point ([`process`]);
//! - processed maps ([`Map`]): [`BinaryMap`] (one byte a cell, so that VT
//!   writes no more than it reads) for VT, MP, DM, ATM, PM and TBF, `Map<f32>`
//!   (occupancy probabilities) for BU, either as a [`ProcessedMap`];
//! - the success measures ([`metrics`]).
//!
//! Units are SI throughout (metres, radians, seconds); the world frame has x
//! right, y up and bearings counter-clockwise from +x.

#![warn(missing_docs)]

pub mod arc;
pub mod atm;
pub mod bu;
pub mod budget;
pub mod dm;
pub mod echo;
pub mod echolog;
pub mod geometry;
pub mod grid;
pub mod map;
pub mod mapper;
pub mod metrics;
pub mod morphology;
pub mod mp;
pub mod pm;
pub mod process;
pub mod raster;
pub mod scenario;
pub mod sensor;
pub mod tbf;
pub mod votes;
pub mod vt;
pub mod world;

pub use arc::{Arc, ArcOptions};
pub use echo::{Echo, Firing, PairPose};
pub use geometry::{Aabb, Point2, Segment, Vector2};
pub use grid::{GridError, GridSpec};
pub use map::{BinaryMap, Map, Occupancy, ProcessedMap};
pub use mapper::{Mapper, Method, Params};
pub use scenario::{EchoSet, PlannerKind, Scenario};
pub use sensor::{RasterSensor, SensorModel, SensorParams};
pub use votes::VoteGrid;
pub use world::World;

/// The version of arcmap that wrote a log or a report.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The tests' deterministic pseudo-random numbers: Knuth's MMIX linear
/// congruential generator, one copy for every module's tests.
#[cfg(test)]
pub(crate) mod test_rng {
    /// The generator's state.
    pub(crate) struct Lcg(pub(crate) u64);

    impl Lcg {
        /// The next state.
        pub(crate) fn next_u64(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            self.0
        }

        /// A number in `[0, 1)` from the state's top 53 bits.
        pub(crate) fn unit(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
    }
}
