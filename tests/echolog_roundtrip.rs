//! The echo log through the public API, on real simulations: every built-in
//! world's log reads back to exactly the set that was written, and the bytes
//! are identical with 1 or 2 rayon threads and on a second run.

use arcmap::core::echolog::{read_echo_set, write_echo_set_stream};
use arcmap::core::{EchoSet, SensorParams};

fn simulate(world: &str, seed: u64, threads: usize) -> EchoSet {
    let w = arcmap::sim::world_by_name(world).unwrap();
    let p = arcmap::sim::default_planner(&w);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| arcmap::sim::simulate(&w, &p, &SensorParams::default(), seed).unwrap())
}

fn bytes(set: &EchoSet) -> Vec<u8> {
    let mut v = Vec::new();
    write_echo_set_stream(set, &mut v).unwrap();
    v
}

#[test]
fn every_world_roundtrips_exactly() {
    for world in arcmap::sim::WORLD_NAMES {
        let set = simulate(world, 1, 2);
        let back = read_echo_set(&bytes(&set)[..]).unwrap();
        assert_eq!(back, set, "{world}");
    }
}

#[test]
fn log_bytes_do_not_depend_on_threads_or_runs() {
    for world in ["room1", "room3", "example2"] {
        let one = bytes(&simulate(world, 21, 1));
        let two = bytes(&simulate(world, 21, 2));
        let again = bytes(&simulate(world, 21, 2));
        assert_eq!(one, two, "{world}: 1 vs 2 threads");
        assert_eq!(two, again, "{world}: second run");
    }
}
