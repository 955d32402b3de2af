//! What produced an echo set: world, planner, sensor, seed and the poses
//! measured at, and the set itself ([`EchoSet`]). Stored in the echo log so
//! that a log is self-describing. This sits above echoes and arcs: the
//! processors need neither a world nor a planner.

use crate::echo::{Echo, PairPose};
use crate::geometry::Point2;
use crate::sensor::SensorParams;
use crate::world::World;
use serde::{Deserialize, Serialize};

/// The motion planner that chose the measurement poses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlannerKind {
    /// Rule-based wall following, thesis Appendix B (`wf`).
    WallFollowing,
    /// Tracing the generalized Voronoi diagram, thesis section 4.2 (`vd`).
    VoronoiTracing,
    /// The three sweeping rows of pairs of example 1, section 3.1 (`rows`).
    SweepingRows,
    /// The angular scanner of example 2, section 3.1 (`scanner`): poses on a
    /// circle about `centre`, looking inward.
    AngularScanner {
        /// Centre of the scanning circle, metres.
        centre: Point2,
    },
    /// Poses given by the user; no planner.
    Given,
}

impl PlannerKind {
    /// The short name used on the command line and in reports.
    pub fn short_name(&self) -> &'static str {
        match self {
            PlannerKind::WallFollowing => "wf",
            PlannerKind::VoronoiTracing => "vd",
            PlannerKind::SweepingRows => "rows",
            PlannerKind::AngularScanner { .. } => "scanner",
            PlannerKind::Given => "given",
        }
    }
}

/// Everything about how an echo set was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// The world the echoes came from (its reflecting segments, its true
    /// walls for scoring, and how maps of it are scored).
    pub world: World,
    /// The planner that chose the poses.
    pub planner: PlannerKind,
    /// The sensor's parameters.
    pub sensor: SensorParams,
    /// The seed of every random draw of the simulation.
    pub seed: u64,
    /// The arcmap version that made the set.
    pub arcmap_version: String,
    /// The poses of the pair, in measurement order.
    pub poses: Vec<PairPose>,
}

/// A set of echoes together with the scenario that produced them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EchoSet {
    /// World, planner, sensor, seed and poses.
    pub scenario: Scenario,
    /// Registered echoes in firing order.
    pub echoes: Vec<Echo>,
}

impl EchoSet {
    /// Number of firings that registered no echo: four per pose, less the
    /// echoes.
    pub fn missed_firings(&self) -> usize {
        (self.scenario.poses.len() * 4).saturating_sub(self.echoes.len())
    }

    /// Echoes that repeat an earlier one exactly (same time, pair, firing
    /// and every value, bit for bit): `(earlier, repeat)` index pairs, in
    /// order of the repeats. A simulated log has none; processing keeps
    /// them as given (each counts), and `arcmap process` warns about them.
    pub fn duplicate_echoes(&self) -> Vec<(usize, usize)> {
        let key = |e: &Echo| {
            let f = |x: f64| x.to_bits();
            let p = |q: &Point2| [f(q.x), f(q.y)];
            (
                f(e.time),
                e.pair_id,
                e.firing.index(),
                [p(&e.transmitter), p(&e.receiver), p(&e.pair_position)],
                [f(e.bearing), f(e.half_beamwidth), f(e.path_length)],
            )
        };
        // Sorted by (key, index) in parallel: a run of equal keys starts at
        // the first occurrence (a hash map, in order, was 0.3 s of
        // `process` at 0.78 M echoes).
        use rayon::prelude::*;
        let mut keyed: Vec<_> = self
            .echoes
            .par_iter()
            .enumerate()
            .map(|(i, e)| (key(e), i))
            .collect();
        keyed.par_sort_unstable();
        let mut repeats = Vec::new();
        let mut first = 0;
        for k in 1..keyed.len() {
            if keyed[k].0 == keyed[first].0 {
                repeats.push((keyed[first].1, keyed[k].1));
            } else {
                first = k;
            }
        }
        repeats.sort_unstable_by_key(|&(_, repeat)| repeat);
        repeats
    }
}
