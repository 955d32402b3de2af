//! End-to-end simulation of the rooms with wall following.

use arcmap_core::{Firing, PlannerKind, SensorParams};
use arcmap_sim::{simulate, world_by_name};

#[test]
fn rooms_simulate_with_wall_following() {
    for name in ["room1", "room2", "room3"] {
        let w = world_by_name(name).unwrap();
        let set = simulate(&w, &PlannerKind::WallFollowing, &SensorParams::default(), 7).unwrap();
        let poses = set.scenario.poses.len();
        assert!((350..=550).contains(&poses), "{name}: {poses} poses");
        assert_eq!(set.scenario.world, w);
        assert_eq!(set.scenario.seed, 7);
        let mut counts = [0usize; 4];
        for e in &set.echoes {
            e.validate().unwrap();
            counts[e.firing.index()] += 1;
        }
        // Most firings register: the pair faces a wall at 60 cm on most
        // poses; misses are poses turning at corners.
        for (f, &c) in Firing::ALL.iter().zip(&counts) {
            assert!(
                c * 10 >= poses * 9,
                "{name}: {c} {f} echoes for {poses} poses"
            );
        }
        let mut ranges: Vec<f64> = set
            .echoes
            .iter()
            .filter(|e| e.firing == Firing::Aa)
            .map(|e| e.range())
            .collect();
        ranges.sort_by(f64::total_cmp);
        let median = ranges[ranges.len() / 2];
        assert!(
            (0.60..0.61).contains(&median),
            "{name}: median aa range {median}"
        );
        println!(
            "{name}: {poses} poses, {} echoes {:?} (aa ab ba bb), {} missed; aa range min {:.3} median {:.4} max {:.3}",
            set.echoes.len(),
            counts,
            set.missed_firings(),
            ranges[0],
            median,
            ranges[ranges.len() - 1]
        );
    }
}
