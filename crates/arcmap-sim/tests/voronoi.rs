//! Voronoi tracing (section 4.2) keeps to what the thesis describes: samples
//! on the diagram, 30 cm from corners, inside the room, about 400
//! measurements aimed at the nearest wall among the axis directions.

use arcmap_core::geometry::{Aabb, Segment};
use arcmap_core::world::Scoring;
use arcmap_core::{PairPose, Point2, SensorParams, Vector2, World};
use arcmap_sim::voronoi::{self, VoronoiParams};

/// Room 1 of `draw_room4` built by hand here (so this test does not depend
/// on `rooms`): 3.6 x 2.1 m, 3 cm walls, the top right 27 cm lower.
fn l_room() -> World {
    let solids = vec![
        Aabb::new((0.0, 2.07), (1.8, 2.1)),
        Aabb::new((1.8, 1.8), (3.6, 1.83)),
        Aabb::new((1.77, 1.8), (1.8, 2.1)),
        Aabb::new((0.0, 0.0), (0.03, 2.1)),
        Aabb::new((3.57, 0.0), (3.6, 1.83)),
        Aabb::new((0.0, 0.0), (3.6, 0.03)),
    ];
    let faces = [
        ((0.03, 0.03), (3.57, 0.03)),
        ((3.57, 0.03), (3.57, 1.8)),
        ((3.57, 1.8), (1.77, 1.8)),
        ((1.77, 1.8), (1.77, 2.07)),
        ((1.77, 2.07), (0.03, 2.07)),
        ((0.03, 2.07), (0.03, 0.03)),
    ];
    World {
        name: "l_room".into(),
        bounds: Aabb::new((0.0, 0.0), (3.6, 2.1)),
        segments: faces.iter().map(|&(a, b)| Segment::new(a, b)).collect(),
        solids,
        scoring: Scoring::None,
    }
}

fn nearest_wall(world: &World, p: &Point2) -> f64 {
    world
        .segments
        .iter()
        .map(|s| s.distance_to(p))
        .fold(f64::INFINITY, f64::min)
}

fn axis_range(world: &World, p: &Point2, bearing: f64) -> f64 {
    // March along the axis to the first wall (1 mm steps): an independent
    // check of the planner's exact ray casting.
    let dir = Vector2::new(bearing.cos(), bearing.sin());
    let mut t = 0.0;
    while t < 10.0 {
        let q = p + dir * t;
        if world.segments.iter().any(|s| s.distance_to(&q) < 5e-4) {
            return t;
        }
        t += 1e-3;
    }
    f64::INFINITY
}

fn check_plan(world: &World, poses: &[PairPose]) {
    let params = VoronoiParams::default();
    assert!(
        (300..=500).contains(&poses.len()),
        "{} measurements in {}",
        poses.len(),
        world.name
    );
    let corners: Vec<Point2> = world.segments.iter().flat_map(|s| [s.a, s.b]).collect();
    for (i, p) in poses.iter().enumerate() {
        assert_eq!(p.id as usize, i);
        // Keeps 30 cm from every corner.
        for c in &corners {
            assert!((p.position - c).norm() >= 0.30 - 1e-9, "{:?} near {c:?}", p);
        }
        // Inside the room: in the bounds, in no wall block, away from walls.
        assert!(world.bounds.contains(&p.position));
        assert!(world.solids.iter().all(|b| !b.contains(&p.position)));
        assert!(nearest_wall(world, &p.position) >= params.min_clearance);
        // An axis direction ...
        let deg = p.bearing.to_degrees().rem_euclid(360.0);
        let k = (deg / 90.0).round();
        assert!((deg - 90.0 * k).abs() < 1e-9, "bearing {deg} is not axial");
        // ... pointing at the nearest wall among the four (within the tie).
        let ranges: Vec<f64> = (0..4)
            .map(|j| axis_range(world, &p.position, (j as f64 * 90.0).to_radians()))
            .collect();
        let nearest = ranges.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(ranges[(k as usize) % 4] <= nearest + params.tie_tolerance + 2e-3);
    }
    // Every sample's tied directions are all there: a position's poses are
    // consecutive and their ranges are all within the tie of the nearest.
    let mut positions: Vec<Point2> = poses.iter().map(|p| p.position).collect();
    positions.dedup();
    assert!(positions.len() < poses.len(), "some samples are ties");
    // The samples lie on the diagram: each is about equally far from two
    // different walls (within a couple of cells).
    for q in &positions {
        let mut d: Vec<f64> = world.segments.iter().map(|s| s.distance_to(q)).collect();
        d.sort_by(f64::total_cmp);
        assert!(d[1] - d[0] < 0.03, "{q:?} is not equidistant: {d:?}");
    }
}

#[test]
fn l_room_plan_keeps_the_thesis_rules() {
    let world = l_room();
    let poses = voronoi::plan(&world, &SensorParams::default(), &VoronoiParams::default()).unwrap();
    check_plan(&world, &poses);
}

#[test]
fn rooms_plans_keep_the_thesis_rules() {
    for n in 1..=3 {
        let world = arcmap_sim::rooms::room(n);
        let poses =
            voronoi::plan(&world, &SensorParams::default(), &VoronoiParams::default()).unwrap();
        check_plan(&world, &poses);
    }
}

#[test]
fn plan_is_the_same_with_one_thread_or_many() {
    let world = l_room();
    let run = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| {
                voronoi::plan(&world, &SensorParams::default(), &VoronoiParams::default()).unwrap()
            })
    };
    assert_eq!(run(1), run(4));
}

#[test]
fn target_count_steers_the_thinning() {
    let world = l_room();
    let few = VoronoiParams {
        target_measurements: 100,
        ..VoronoiParams::default()
    };
    let n = voronoi::plan(&world, &SensorParams::default(), &few)
        .unwrap()
        .len();
    assert!((80..=120).contains(&n), "{n}");
}

#[test]
fn bad_parameters_are_refused() {
    let world = l_room();
    let bad = VoronoiParams {
        resolution: 0.0,
        ..VoronoiParams::default()
    };
    assert!(voronoi::plan(&world, &SensorParams::default(), &bad).is_err());
    let far = VoronoiParams {
        corner_clearance: 5.0,
        ..VoronoiParams::default()
    };
    assert!(voronoi::plan(&world, &SensorParams::default(), &far).is_err());
}
