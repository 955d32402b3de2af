//! Wall following (Appendix B) in the three rooms.

use arcmap_core::{Point2, SensorParams, World};
use arcmap_sim::rooms::room;
use arcmap_sim::sonar::ray_hit;
use arcmap_sim::wall_follow::{plan, poses_from_steps, steps, StepKind, WallFollowParams};
use std::f64::consts::FRAC_PI_2;

fn nearest_wall(w: &World, p: &Point2) -> f64 {
    w.segments
        .iter()
        .map(|s| s.distance_to(p))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn terminates_near_the_start_in_every_room() {
    let sensor = SensorParams::default();
    let params = WallFollowParams::default();
    for n in 1..=3u8 {
        let w = room(n);
        let st = steps(&w, &sensor, &params).unwrap();
        let last = st.last().unwrap();
        let d = (last.position - params.start).norm();
        // Stopped by the proximity rule, not the step limit.
        assert!(
            st.len() > 10 && st.len() < 98,
            "room {n}: {} steps",
            st.len()
        );
        assert!(d < 0.20, "room {n}: ended {d} m from the start");
        // No earlier step after the tenth was that close (it would have stopped).
        for s in &st[9..st.len() - 1] {
            assert!((s.position - params.start).norm() >= 0.20);
        }
        // Every step stays inside the room, clear of the walls.
        for s in &st {
            assert!(nearest_wall(&w, &s.position) > 0.1, "room {n}: {s:?}");
        }
        let poses = plan(&w, &sensor, &params).unwrap();
        println!(
            "room{n}: {} steps, {} measurement poses",
            st.len(),
            poses.len()
        );
    }
}

#[test]
fn keeps_sixty_centimetres_from_the_followed_wall_on_straight_runs() {
    let sensor = SensorParams::default();
    let params = WallFollowParams::default();
    for n in 1..=3u8 {
        let w = room(n);
        let st = steps(&w, &sensor, &params).unwrap();
        let poses = plan(&w, &sensor, &params).unwrap();
        let m = params.interpolation as usize;
        let mut checked = 0;
        let mut corner_free = 0;
        for (k, pair) in st.windows(2).enumerate() {
            let (s0, s1) = (&pair[0], &pair[1]);
            let along = (s1.position - s0.position).normalize();
            let heading = Point2::new(s0.heading.cos(), s0.heading.sin()).coords;
            // A straight run: two rule-(b) steps, same heading, no sideways
            // correction between them.
            let straight = s0.kind == StepKind::Ahead
                && s1.kind == StepKind::Ahead
                && s0.heading == s1.heading
                && along.dot(&heading) > 1.0 - 1e-9;
            if !straight {
                continue;
            }
            for pose in &poses[k * m..(k + 1) * m] {
                checked += 1;
                // Away from corners (no segment end within 80 cm; at a corner
                // the vertex is 0.6 * sqrt(2) = 0.85 m away) ...
                let near_corner = w.segments.iter().any(|s| {
                    (s.a - pose.position).norm() < 0.8 || (s.b - pose.position).norm() < 0.8
                });
                if near_corner {
                    continue;
                }
                // ... the followed wall, the first segment on the pair's line
                // of sight, and the nearest wall are at the stand-off.
                let d = ray_hit(&w.segments, &pose.position, pose.bearing).unwrap();
                let dn = nearest_wall(&w, &pose.position);
                assert!(
                    (0.50..=0.70).contains(&d) && (0.50..=0.70).contains(&dn),
                    "room {n}: pose {} at {:?} is {d} m from the followed wall, {dn} m from the nearest",
                    pose.id,
                    pose.position
                );
                corner_free += 1;
            }
        }
        println!(
            "room{n}: {checked} poses on straight runs, {corner_free} of them away from corners"
        );
        assert!(
            corner_free >= 40,
            "room {n}: only {corner_free} poses checked"
        );
    }
}

#[test]
fn poses_interpolate_steps_ten_to_one_facing_the_wall() {
    let sensor = SensorParams::default();
    let params = WallFollowParams::default();
    let w = room(1);
    let st = steps(&w, &sensor, &params).unwrap();
    let poses = poses_from_steps(&st, 10, sensor.firing_interval);
    assert_eq!(poses, plan(&w, &sensor, &params).unwrap());
    assert_eq!(poses.len(), 10 * (st.len() - 1) + 1);
    for (i, p) in poses.iter().enumerate() {
        assert_eq!(p.id as usize, i);
        assert!((p.time - i as f64 * 4.0 * sensor.firing_interval).abs() < 1e-12);
    }
    for (k, s) in st.iter().enumerate() {
        let p = &poses[10 * k];
        assert_eq!(p.position, s.position);
        assert!((p.bearing - (s.heading + FRAC_PI_2)).abs() < 1e-12);
    }
    // Halfway between two steps: the mean of position and of bearing.
    let p = &poses[5];
    assert!(
        (p.position - (st[0].position + (st[1].position - st[0].position) * 0.5)).norm() < 1e-12
    );
    assert!((p.bearing - (0.5 * (st[0].heading + st[1].heading) + FRAC_PI_2)).abs() < 1e-12);
    // The first step faces the nearest wall of room 1 (the left one): the
    // pair looks west, the robot heads north.
    assert!((st[0].position.x - 0.63).abs() < 1e-9);
    assert!((st[0].heading - FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn thesis_start_is_the_converted_pixel() {
    let p = WallFollowParams::default();
    // MATLAB pixel (column 60, row 100): centre at (59.5, 210.5 - 100) cm.
    assert!((p.start.x - 0.595).abs() < 1e-12 && (p.start.y - 1.105).abs() < 1e-12);
}

#[test]
fn a_world_without_walls_in_reach_is_an_error() {
    let mut w = room(1);
    for s in &mut w.segments {
        s.a += arcmap_core::Vector2::new(100.0, 0.0);
        s.b += arcmap_core::Vector2::new(100.0, 0.0);
    }
    let r = steps(&w, &SensorParams::default(), &WallFollowParams::default());
    assert!(
        matches!(r, Err(arcmap_sim::SimError::Unsupported { .. })),
        "{r:?}"
    );
}

#[test]
fn a_robot_boxed_in_stops_instead_of_turning_for_ever() {
    use arcmap_core::world::Scoring;
    use arcmap_core::{Aabb, Segment};
    // A 1.1 m box, the start at its centre: after the first step (to 60 cm
    // from the nearest wall) every wall is within 60 cm ahead and 80 cm to
    // the left, so rule (c) turns in place and would turn for ever.
    let w = World {
        name: "box".into(),
        bounds: Aabb::new((0.0, 0.0), (1.1, 1.1)),
        segments: vec![
            Segment::new((0.0, 0.0), (1.1, 0.0)),
            Segment::new((1.1, 0.0), (1.1, 1.1)),
            Segment::new((1.1, 1.1), (0.0, 1.1)),
            Segment::new((0.0, 1.1), (0.0, 0.0)),
        ],
        solids: Vec::new(),
        scoring: Scoring::None,
    };
    let params = WallFollowParams {
        start: Point2::new(0.55, 0.55),
        ..WallFollowParams::default()
    };
    let st = steps(&w, &SensorParams::default(), &params).unwrap();
    assert_eq!(st.len(), 1, "{st:?}");
}

#[test]
fn an_office_tile_is_followed_round_and_back_to_the_start() {
    let w = arcmap_sim::floors::office_floor(1);
    let params = WallFollowParams::for_world(&w);
    assert_eq!(params.step, 0.5);
    assert!(params.max_steps > 2000, "{params:?}");
    let st = steps(&w, &SensorParams::default(), &params).unwrap();
    let last = st.last().unwrap();
    // Stopped by the stop-near-start rule, long before the cap, after
    // going through many of the 32 rooms' doors.
    assert!((last.position - params.start).norm() < params.stop_radius);
    assert!(
        st.len() > 1000 && st.len() < params.max_steps as usize - 10,
        "{}",
        st.len()
    );
    let lost = st.iter().filter(|s| s.kind == StepKind::LostWall).count();
    assert!(lost > 3 * 64, "{lost} lost-wall moves");
    // Never through a wall, never out of the tile.
    for s in &st {
        assert!(w.bounds.contains(&s.position), "{s:?}");
        assert!(nearest_wall(&w, &s.position) > 0.1, "{s:?}");
    }
    println!("{} steps, {lost} lost-wall moves", st.len());
    // The rooms keep the thesis's parameters.
    assert_eq!(
        WallFollowParams::for_world(&room(1)),
        WallFollowParams::default()
    );
}

#[test]
fn a_furnished_room_is_still_followed_as_a_thesis_room() {
    let w = arcmap_sim::floors::room1_furniture();
    assert_eq!(WallFollowParams::for_world(&w), WallFollowParams::default());
    let st = steps(
        &w,
        &SensorParams::default(),
        &WallFollowParams::for_world(&w),
    )
    .unwrap();
    // The furniture stays out of the follower's lane: it goes round.
    assert!(st.len() > 30, "{} steps", st.len());
}

#[test]
fn matlab_interpolation_gives_ten_poses_a_step_through_the_steps_on_whole_pixels() {
    // `wall_foll_map`: interp(x, 10) then fix, so n steps give 10 n poses,
    // every tenth the step itself (truncated to its pixel), all on pixel
    // centres and whole degrees.
    let world = room(1);
    let sensor = SensorParams::default();
    let linear = WallFollowParams::default();
    let matlab = WallFollowParams {
        pose_interpolation: arcmap_sim::wall_follow::PoseInterpolation::Matlab,
        ..linear
    };
    let steps = steps(&world, &sensor, &linear).unwrap();
    let poses = plan(&world, &sensor, &matlab).unwrap();
    assert_eq!(poses.len(), 10 * steps.len());
    let pixel = |v: f64| v * 100.0 - 0.5;
    for (k, s) in steps.iter().enumerate() {
        let p = &poses[10 * k];
        assert!(
            (p.position.x - s.position.x).abs() <= 0.01 + 1e-9,
            "step {k}"
        );
        assert!(
            (p.position.y - s.position.y).abs() <= 0.01 + 1e-9,
            "step {k}"
        );
    }
    for p in &poses {
        for v in [p.position.x, world.bounds.max.y - p.position.y] {
            let c = pixel(v) + 1.0;
            assert!((c - c.round()).abs() < 1e-6, "{v} is not a pixel centre");
        }
        let deg = p.bearing.to_degrees();
        assert!(
            (deg - deg.round()).abs() < 1e-9,
            "{deg} is not whole degrees"
        );
    }
}
