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
        duplicates_by(&self.echoes, key_hash)
    }
}

/// Everything that makes an echo the same reading, bit for bit.
type EchoKey = (u64, u32, usize, [[u64; 2]; 3], [u64; 3]);

fn echo_key(e: &Echo) -> EchoKey {
    let f = |x: f64| x.to_bits();
    let p = |q: &Point2| [f(q.x), f(q.y)];
    (
        f(e.time),
        e.pair_id,
        e.firing.index(),
        [p(&e.transmitter), p(&e.receiver), p(&e.pair_position)],
        [f(e.bearing), f(e.half_beamwidth), f(e.path_length)],
    )
}

/// A 64-bit digest of a key (multiply and rotate a word at a time):
/// equal keys have equal digests; unequal ones may too, rarely, which
/// costs [`duplicates_by`] time, not results.
fn key_hash(k: &EchoKey) -> u64 {
    let (time, pair, firing, points, values) = *k;
    let words = [time, u64::from(pair), firing as u64]
        .into_iter()
        .chain(points.into_iter().flatten())
        .chain(values);
    words.fold(0u64, |h, w| {
        (h ^ w).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(31)
    })
}

/// [`EchoSet::duplicate_echoes`] of `echoes`, grouped first by `hash` of
/// their keys. Sorted by (digest, index) in parallel, 16 bytes an echo (a
/// hash map, in order, was 0.3 s of `process` at 0.78 M echoes; the whole
/// keys, 128 bytes an echo, took 60 ms and 135 MB, the peak of a run
/// at 10^6 echoes); the echoes of a run of equal digests are then sorted
/// by (key, index), so each repeat is paired with the first occurrence of
/// its exact key whatever collides with it.
fn duplicates_by(echoes: &[Echo], hash: impl Fn(&EchoKey) -> u64 + Sync) -> Vec<(usize, usize)> {
    use rayon::prelude::*;
    let mut digests: Vec<(u64, usize)> = echoes
        .par_iter()
        .enumerate()
        .map(|(i, e)| (hash(&echo_key(e)), i))
        .collect();
    digests.par_sort_unstable();
    let mut repeats = Vec::new();
    let mut run: Vec<(EchoKey, usize)> = Vec::new();
    for group in digests.chunk_by(|a, b| a.0 == b.0) {
        if group.len() < 2 {
            continue;
        }
        run.clear();
        run.extend(group.iter().map(|&(_, i)| (echo_key(&echoes[i]), i)));
        run.sort_unstable();
        let mut first = 0;
        for k in 1..run.len() {
            if run[k].0 == run[first].0 {
                repeats.push((run[first].1, run[k].1));
            } else {
                first = k;
            }
        }
    }
    repeats.sort_unstable_by_key(|&(_, repeat)| repeat);
    repeats
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// Each repeat with the first echo of its exact key, in order of the
    /// repeats: the definition, one echo at a time.
    fn repeats_one_by_one(echoes: &[Echo]) -> Vec<(usize, usize)> {
        let mut first: BTreeMap<EchoKey, usize> = BTreeMap::new();
        let mut out = Vec::new();
        for (i, e) in echoes.iter().enumerate() {
            match first.get(&echo_key(e)) {
                Some(&f) => out.push((f, i)),
                None => {
                    first.insert(echo_key(e), i);
                }
            }
        }
        out
    }

    #[test]
    fn repeats_are_found_whatever_the_digests_collide() {
        let mut rng = crate::test_rng::Lcg(77);
        let mut echoes: Vec<Echo> = (0..3000)
            .map(|k| {
                let at = Point2::new(rng.unit(), rng.unit());
                let mut e = Echo::monostatic(at, rng.unit() * 6.0, 0.2, 0.1 + rng.unit()).unwrap();
                e.time = (k / 4) as f64 * 0.05;
                e
            })
            .collect();
        // Repeats of earlier echoes, of repeats, and near misses: one bit
        // off in one value, or another pair id.
        for k in 0..600 {
            let from = (rng.next_u64() % echoes.len() as u64) as usize;
            let mut e = echoes[from];
            match k % 4 {
                0 => e.path_length = f64::from_bits(e.path_length.to_bits() ^ 1),
                1 => e.pair_id += 1,
                _ => {}
            }
            echoes.push(e);
        }
        let expected = repeats_one_by_one(&echoes);
        assert!(expected.len() > 250, "{}", expected.len());
        assert_eq!(duplicates_by(&echoes, key_hash), expected);
        // Every digest equal, or equal per time: the exact keys decide.
        assert_eq!(duplicates_by(&echoes, |_| 7), expected);
        assert_eq!(duplicates_by(&echoes, |k| k.0), expected);
        assert!(duplicates_by(&echoes[..3000], key_hash).is_empty());
    }
}
