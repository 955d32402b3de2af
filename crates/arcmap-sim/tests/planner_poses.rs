//! The planners' poses in the built-in worlds are pinned: a change to how
//! the planners search the world (indexes, rasters, step caps for large
//! worlds) must leave every thesis world's poses exactly as they were. The
//! pins were taken from main before issue 12 (commit 9f6474c).

use arcmap_core::{PairPose, SensorParams};
use arcmap_sim::{plan, planner_by_name, world_by_name, WORLD_NAMES};

/// FNV-1a over the bits of every pose field, in order.
fn fingerprint(poses: &[PairPose]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |v: u64| {
        for byte in v.to_le_bytes() {
            h ^= byte as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for p in poses {
        eat(p.id as u64);
        eat(p.position.x.to_bits());
        eat(p.position.y.to_bits());
        eat(p.bearing.to_bits());
        eat(p.time.to_bits());
    }
    h
}

/// `world planner poses fingerprint` of every built-in world with each
/// planner that runs there.
fn table() -> Vec<String> {
    let sensor = SensorParams::default();
    let mut out = Vec::new();
    for name in WORLD_NAMES {
        let world = world_by_name(name).unwrap();
        for planner in ["wf", "vd", "rows", "scanner"] {
            let kind = planner_by_name(planner, &world).unwrap();
            if let Ok(poses) = plan(&world, &kind, &sensor) {
                out.push(format!(
                    "{name} {planner} {} {:016x}",
                    poses.len(),
                    fingerprint(&poses)
                ));
            }
        }
    }
    out
}

#[test]
fn built_in_worlds_keep_their_poses() {
    let pinned: Vec<String> = PINNED.iter().map(|s| s.to_string()).collect();
    assert_eq!(table(), pinned);
}

const PINNED: &[&str] = &[
    "room1 wf 441 27eb8d65e3e5abad",
    "room1 vd 432 008ff6c4a453ff5f",
    "room2 wf 481 6f733f926385b6ff",
    "room2 vd 418 45520219ca94db2f",
    "room3 wf 391 7037ab763cd521aa",
    "room3 vd 406 6001259ff6a9d056",
    "example1 wf 981 0ce356a1d603ad9b",
    "example1 vd 401 8a30be168f625675",
    "example1 rows 60 fe344ad9a93e4cec",
    "example1 scanner 60 1eb28a4246825217",
    "example2 wf 981 467546298f0f7026",
    "example2 vd 271 ef90ad63f088d669",
    "example2 rows 60 fe344ad9a93e4cec",
    "example2 scanner 60 1eb28a4246825217",
];
