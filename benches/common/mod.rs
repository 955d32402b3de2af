//! Set-up shared by the criterion benches: the echo sets they time.

use arcmap_core::{Echo, GridSpec, PlannerKind};

/// Echoes of room 1 with wall following for `seeds`, concatenated, and the
/// thesis grid of room 1 (860 x 710 cells). Seeds 0..1 are the thesis-sized
/// set (about 1700 arcs), seeds 0..10 the ten times larger one.
pub fn room1_wf_echoes(seeds: std::ops::Range<u64>) -> (Vec<Echo>, GridSpec) {
    // A bench cannot return an error; failing loudly at set-up is right.
    let world = arcmap_sim::world_by_name("room1").unwrap_or_else(|e| panic!("room1: {e}"));
    let spec = GridSpec::thesis(&world.bounds).unwrap_or_else(|e| panic!("grid: {e}"));
    let mut all = Vec::new();
    for seed in seeds {
        let set = arcmap_sim::simulate(
            &world,
            &PlannerKind::WallFollowing,
            &Default::default(),
            seed,
        )
        .unwrap_or_else(|e| panic!("simulate: {e}"));
        all.extend(set.echoes);
    }
    (all, spec)
}
