//! The segment index changes where the sensor and the planners look, never
//! what they find: on random worlds the indexed sensor ([`Scene`]) gives the
//! brute-force sensor's echoes bit for bit, and its planner range the
//! brute-force range.

use arcmap_core::world::Scoring;
use arcmap_core::{Aabb, Firing, PairPose, Point2, Segment, SensorParams, World};
use arcmap_sim::sonar::{fire, planner_range, right_angle_corners, Scene, Scratch};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random world in a `side` x `side` box: free segments of any
/// orientation, and rectilinear polylines whose joints are right-angle
/// corners (so corner echoes are exercised too), some of them sharing end
/// points with each other.
fn random_world(rng: &mut ChaCha8Rng, side: f64, free: usize, polylines: usize) -> World {
    let mut segments = Vec::new();
    let point =
        |rng: &mut ChaCha8Rng| Point2::new(rng.gen_range(0.0..side), rng.gen_range(0.0..side));
    for _ in 0..free {
        let a = point(rng);
        let angle: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let len: f64 = rng.gen_range(0.05..4.0);
        let b = Point2::new(a.x + len * angle.cos(), a.y + len * angle.sin());
        segments.push(Segment::new((a.x, a.y), (b.x, b.y)));
    }
    for _ in 0..polylines {
        let mut p = point(rng);
        let mut horizontal = rng.gen_bool(0.5);
        for _ in 0..rng.gen_range(2..6) {
            let len: f64 = rng.gen_range(-3.0..3.0);
            let q = if horizontal {
                Point2::new(p.x + len, p.y)
            } else {
                Point2::new(p.x, p.y + len)
            };
            segments.push(Segment::new((p.x, p.y), (q.x, q.y)));
            p = q;
            horizontal = !horizontal;
        }
    }
    World {
        name: "random".into(),
        bounds: Aabb::new((-3.0, -3.0), (side + 3.0, side + 3.0)),
        segments,
        solids: Vec::new(),
        scoring: Scoring::None,
    }
}

fn random_pose(rng: &mut ChaCha8Rng, side: f64, id: u32) -> PairPose {
    PairPose {
        id,
        position: Point2::new(rng.gen_range(0.0..side), rng.gen_range(0.0..side)),
        bearing: rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI),
        time: id as f64 * 0.2,
    }
}

#[test]
fn indexed_sensor_gives_the_brute_force_echoes_bit_for_bit() {
    let sensors = [
        SensorParams::default(),
        // A wide beam and a long record: bigger sector boxes, more
        // candidates, more occlusion tests.
        SensorParams {
            half_beamwidth: 60f64.to_radians(),
            record_length: 0.1,
            ..SensorParams::default()
        },
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut fired, mut heard, mut corners_seen) = (0, 0, 0);
    for trial in 0..24 {
        let side = [4.0, 10.0, 30.0][trial % 3];
        let world = random_world(&mut rng, side, 10 + 8 * trial, 3 + trial);
        let corners = right_angle_corners(&world.segments);
        corners_seen += corners.len();
        let scene = Scene::new(&world.segments);
        assert_eq!(scene.corners(), &corners[..]);
        let mut brute_scratch = Vec::new();
        let mut scratch = Scratch::default();
        for k in 0..40 {
            let pose = random_pose(&mut rng, side, k);
            let sensor = &sensors[k as usize % 2];
            let seed = trial as u64;
            for f in Firing::ALL {
                let brute = fire(
                    &world.segments,
                    &corners,
                    &pose,
                    f,
                    sensor,
                    seed,
                    &mut brute_scratch,
                );
                let indexed = scene.fire(&pose, f, sensor, seed, &mut scratch);
                // Debug prints every f64 in its shortest round-trip form, so
                // equal strings are equal bits.
                assert_eq!(
                    format!("{brute:?}"),
                    format!("{indexed:?}"),
                    "trial {trial}, pose {pose:?}, firing {f:?}"
                );
                fired += 1;
                heard += usize::from(brute.is_some());
            }
            let ranges = (
                planner_range(&world, &pose.position, pose.bearing, sensor),
                scene.planner_range(&pose.position, pose.bearing, sensor),
            );
            assert_eq!(
                ranges.0.map(f64::to_bits),
                ranges.1.map(f64::to_bits),
                "trial {trial}, pose {pose:?}: planner range"
            );
        }
    }
    // The comparison means something only if echoes were heard and missed,
    // and corners were there to reflect.
    println!("{heard} of {fired} firings heard, {corners_seen} corners");
    assert!(heard > fired / 10 && heard < fired, "{heard} of {fired}");
    assert!(corners_seen > 100, "{corners_seen} corners");
}
