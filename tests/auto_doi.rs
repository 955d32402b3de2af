//! DM without a given direction (`dm::spread_of`, issue 11): on the
//! thesis's own set-ups the automatic direction is the one the thesis gave
//! by hand.

use arcmap_core::dm::{spread_of, Doi, SubMaps};
use arcmap_core::{ArcOptions, GridSpec, VoteGrid};

fn simulate(world: &str) -> (Vec<arcmap_core::Echo>, GridSpec) {
    let world = arcmap_sim::world_by_name(world).unwrap();
    let planner = arcmap_sim::default_planner(&world);
    let set = arcmap_sim::simulate(&world, &planner, &Default::default(), 0).unwrap();
    (set.echoes, GridSpec::thesis(&world.bounds).unwrap())
}

#[test]
fn room1_with_wall_following_gets_the_thesis_axis_per_group() {
    let world = arcmap_sim::world_by_name("room1").unwrap();
    let set = arcmap_sim::simulate(
        &world,
        &arcmap_core::PlannerKind::WallFollowing,
        &Default::default(),
        0,
    )
    .unwrap();
    let spec = GridSpec::thesis(&world.bounds).unwrap();
    let given = SubMaps::from_echoes(spec, &set.echoes, &ArcOptions::default()).unwrap();
    // The thesis's hand-given directions: rows for the groups looking along
    // +-x, columns for +-y.
    let hand: Vec<Doi> = given.grids.iter().map(|(d, _)| *d).collect();
    assert_eq!(hand, [Doi::Rows, Doi::Cols, Doi::Rows, Doi::Cols]);
    for (g, (_, grid)) in given.grids.iter().enumerate() {
        let s = spread_of(grid).unwrap();
        // The spread runs along the wall each group faces.
        let along = if g % 2 == 0 { 90f64 } else { 0.0 };
        let off = (s.axis.to_degrees().abs() - along).abs();
        assert!(off < 20.0, "group {g}: spread axis {}", s.axis.to_degrees());
    }
    let auto: Vec<Doi> = given
        .clone()
        .with_auto_doi()
        .grids
        .iter()
        .map(|(d, _)| *d)
        .collect();
    assert_eq!(auto, hand);
}

#[test]
fn example1_finds_the_vertical() {
    let (echoes, spec) = simulate("example1");
    let votes = VoteGrid::from_echoes(spec, &echoes, &ArcOptions::default()).unwrap();
    let s = spread_of(&votes).unwrap();
    // Section 3.5: "column-wise for the indoor profile case".
    assert_eq!(s.doi, Doi::Cols, "spread axis {} deg", s.axis.to_degrees());
}

#[test]
fn a_map_spread_along_y_is_scanned_per_row_and_an_empty_one_has_no_direction() {
    let spec = GridSpec::new(arcmap_core::Point2::new(0.0, 0.0), 0.01, 30, 30).unwrap();
    let mut v = vec![0u16; 900];
    for r in 3..27 {
        v[r * 30 + 7 + r / 6] = 2;
    }
    let s = spread_of(&VoteGrid::from_votes(spec, v).unwrap()).unwrap();
    assert_eq!(s.doi, Doi::Rows);
    assert!(s.axis.to_degrees().abs() > 70.0);
    assert!(spread_of(&VoteGrid::from_votes(spec, vec![0; 900]).unwrap()).is_none());
}
