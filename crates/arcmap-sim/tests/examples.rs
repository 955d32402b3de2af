//! The chapter 3 examples are what section 3.1 describes.

use arcmap_core::world::{Scoring, StripLines};
use arcmap_core::{PlannerKind, SensorParams};
use arcmap_sim::examples::{self, EXAMPLE2_CENTRE, SCANNER_RADIUS};
use std::f64::consts::PI;

fn deg(bearing: f64) -> f64 {
    bearing.to_degrees().rem_euclid(360.0)
}

#[test]
fn example1_has_three_rows_of_twenty_with_the_stated_spacings_and_sweeps() {
    let world = examples::example1();
    assert_eq!(world.name, "example1");
    assert_eq!((world.bounds.width(), world.bounds.height()), (8.0, 6.0));
    assert!(world.solids.is_empty());
    let poses = examples::sweeping_rows(&world, &SensorParams::default()).unwrap();
    assert_eq!(poses.len(), 60);
    for (i, p) in poses.iter().enumerate() {
        assert_eq!(p.id as usize, i);
    }
    let rows: Vec<_> = poses.chunks(20).collect();
    assert_eq!(rows.len(), 3);
    let ys: Vec<f64> = rows.iter().map(|r| r[0].position.y).collect();
    for r in &rows {
        assert!(r.iter().all(|p| p.position.y == r[0].position.y));
        // Uniformly spaced, left to right.
        let dx = r[1].position.x - r[0].position.x;
        assert!(dx > 0.0);
        for w in r.windows(2) {
            assert!((w[1].position.x - w[0].position.x - dx).abs() < 1e-9);
        }
    }
    assert!(
        (ys[0] - ys[1] - 0.5).abs() < 1e-12,
        "50 cm between rows 1 and 2"
    );
    assert!(
        (ys[1] - ys[2] - 1.0).abs() < 1e-12,
        "1 m between rows 2 and 3"
    );
    // Row 3 is nearest the surface, which lies below every row.
    let top_of_profile = world
        .segments
        .iter()
        .flat_map(|s| [s.a.y, s.b.y])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(ys[2] > top_of_profile && ys[2] < ys[1] && ys[1] < ys[0]);
    let sweeps = [(330.0, 210.0), (300.0, 240.0), (290.0, 250.0)];
    for (r, (first, last)) in rows.iter().zip(sweeps) {
        assert!((deg(r[0].bearing) - first).abs() < 1e-9);
        assert!((deg(r[19].bearing) - last).abs() < 1e-9);
        // A regular (linear, monotone decreasing) sweep, always looking down.
        let step = (last - first) / 19.0;
        for (k, p) in r.iter().enumerate() {
            assert!((deg(p.bearing) - (first + step * k as f64)).abs() < 1e-9);
            assert!(p.bearing.sin() < 0.0, "looks down");
        }
    }
    // Every pair lies inside the world.
    for p in &poses {
        assert!(world.bounds.contains(&p.position));
    }
}

#[test]
fn example1_is_scored_per_column_over_the_profile() {
    let world = examples::example1();
    let Scoring::Strips { strips } = &world.scoring else {
        panic!("example 1 is scored by strips");
    };
    assert_eq!(strips.len(), 1);
    assert_eq!(strips[0].lines, StripLines::Columns);
    for s in &world.segments {
        assert!(strips[0].region.contains(&s.a) && strips[0].region.contains(&s.b));
    }
    // The profile is a function of x: pieces run left to right, joined.
    for w in world.segments.windows(2) {
        assert_eq!(w[0].b, w[1].a);
        assert!(w[0].b.x > w[0].a.x);
    }
}

#[test]
fn example2_has_sixty_poses_on_the_circle_looking_at_the_centre() {
    let world = examples::example2();
    assert_eq!(world.name, "example2");
    let poses =
        examples::angular_scanner(&world, &SensorParams::default(), EXAMPLE2_CENTRE).unwrap();
    assert_eq!(poses.len(), 60);
    for (k, p) in poses.iter().enumerate() {
        let d = p.position - EXAMPLE2_CENTRE;
        assert!((d.norm() - SCANNER_RADIUS).abs() < 1e-9);
        assert!((d.norm() - 2.5).abs() < 1e-9);
        // Radially oriented, looking inward.
        let to_centre = -d / d.norm();
        let los = arcmap_core::Vector2::new(p.bearing.cos(), p.bearing.sin());
        assert!((los.dot(&to_centre) - 1.0).abs() < 1e-9);
        // Evenly spaced, 6 degrees apart.
        let phi = d.y.atan2(d.x).rem_euclid(2.0 * PI);
        assert!((phi - (k as f64) * 6f64.to_radians()).abs() < 1e-9);
    }
}

#[test]
fn example2_object_is_inside_the_circle_and_star_shaped_about_the_centre() {
    let world = examples::example2();
    let Scoring::Radial {
        centre,
        inner_radius,
        outer_radius,
        lines,
    } = world.scoring
    else {
        panic!("example 2 is scored radially");
    };
    assert_eq!(centre, EXAMPLE2_CENTRE);
    assert!(lines >= 60);
    assert!(inner_radius < outer_radius && outer_radius < SCANNER_RADIUS);
    let mut turned = 0.0;
    for s in &world.segments {
        let (a, b) = (s.a - centre, s.b - centre);
        assert!(a.norm() > inner_radius && a.norm() < outer_radius);
        // Each face turns counter-clockwise as seen from the centre, so a
        // radial line meets the boundary once.
        let cross = a.x * b.y - a.y * b.x;
        assert!(cross > 0.0);
        turned += cross.atan2(a.dot(&b));
    }
    assert!(
        (turned - 2.0 * PI).abs() < 1e-9,
        "a closed loop about the centre"
    );
    // About 1 m across.
    let xs: Vec<f64> = world.segments.iter().map(|s| s.a.x).collect();
    let width = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - xs.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!((0.8..1.5).contains(&width));
}

#[test]
fn default_planners_of_the_examples_are_their_own() {
    let w1 = arcmap_sim::world_by_name("example1").unwrap();
    assert_eq!(arcmap_sim::default_planner(&w1), PlannerKind::SweepingRows);
    let w2 = arcmap_sim::world_by_name("example2").unwrap();
    assert_eq!(
        arcmap_sim::default_planner(&w2),
        PlannerKind::AngularScanner {
            centre: EXAMPLE2_CENTRE
        }
    );
    let p1 = arcmap_sim::plan(&w1, &PlannerKind::SweepingRows, &SensorParams::default()).unwrap();
    assert_eq!(p1.len(), 60);
    let p2 = arcmap_sim::plan(
        &w2,
        &arcmap_sim::default_planner(&w2),
        &SensorParams::default(),
    )
    .unwrap();
    assert_eq!(p2.len(), 60);
}

#[test]
fn the_planners_refuse_worlds_too_small_for_them() {
    let mut small = examples::example1();
    small.bounds = arcmap_core::Aabb::new((0.0, 0.0), (3.0, 2.0));
    assert!(examples::sweeping_rows(&small, &SensorParams::default()).is_err());
    assert!(examples::angular_scanner(&small, &SensorParams::default(), EXAMPLE2_CENTRE).is_err());
}

/// The trough of docs/worlds/example1-trough.json (flat bottom, 45 and 60
/// degree end walls) under the same rows: with the thesis's raster sensor
/// most firings return, as the thesis's example-1 fill ratios imply, where
/// example 1's own profile returns well under half. So the design, not the
/// sensor port, is what keeps Table 3.1's example-1 yield low (see the
/// module docs of `arcmap_sim::examples`).
#[test]
fn a_trough_profile_returns_most_firings_under_the_thesis_sensor() {
    use arcmap_core::{RasterSensor, SensorModel};
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/worlds/example1-trough.json"
    );
    let trough = arcmap_sim::rooms::load_world(path).unwrap();
    let thesis = SensorParams {
        model: SensorModel::Thesis(RasterSensor::default()),
        ..Default::default()
    };
    let rows = PlannerKind::SweepingRows;
    let yield_of = |w: &arcmap_core::World| {
        arcmap_sim::simulate(w, &rows, &thesis, 0)
            .unwrap()
            .echoes
            .len()
    };
    let (t, e) = (yield_of(&trough), yield_of(&examples::example1()));
    assert!(t * 100 >= 60 * 240, "trough: {t} of 240");
    assert!(e * 100 < 45 * 240, "example 1: {e} of 240");
}
