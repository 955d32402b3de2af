//! Values built by hand through the public types, finite but far outside
//! anything an echo gives (radii of 1e300 m, parameters near `f64::MAX`,
//! spans of many turns, baselines of 1e-300 m): every processor returns,
//! without a panic, with a map of its grid's size and finite points. Echoes
//! cannot carry such values (`Echo::validate` bounds them); `Arc` and
//! `tbf::Reading` have public fields, so a library user's can. Valid echoes
//! at the validator's limits go onto grids of any scale (cells of 1e-300 m
//! to 1e300 m, origins at 1e300 m) through the vote grid and BU. An arc of
//! `f64::MAX` radius once held the rasterizer for ever.

use arcmap_core::arc::Arc;
use arcmap_core::atm::{self, AtmParams, AtmVariant};
use arcmap_core::grid::GridSpec;
use arcmap_core::tbf::{self, Reading, TbfParams};
use arcmap_core::Point2;

mod common;

/// The draws of [`common::Xorshift`] from `seed`.
fn draws(seed: u64) -> impl FnMut() -> u64 {
    let mut rng = common::Xorshift(seed);
    move || rng.next_u64()
}

/// Finite values from tiny to `f64::MAX`, of both signs, with a few
/// ordinary ones among them so that some pairs still meet.
const VALUES: [f64; 22] = [
    0.0,
    f64::MIN_POSITIVE,
    1e-300,
    1e-10,
    0.3,
    1.0,
    1.5,
    3.1,
    6.3,
    1e10,
    1e16,
    1e154,
    1e200,
    1e300,
    3.5e38,
    f64::MAX,
    -0.3,
    -1e16,
    -3.5e38,
    -1e300,
    -f64::MAX,
    0.5,
];

#[test]
fn tbf_on_readings_of_any_finite_values_returns_finite_points() {
    let mut next = draws(0x1234_5678_9abc_def0);
    let params = [
        TbfParams::default(),
        TbfParams {
            max_baseline: f64::MAX,
            min_confirmations: 0,
            max_partners: Some(1),
            ..TbfParams::default()
        },
        TbfParams {
            max_baseline: 1e300,
            min_crossing_angle: 0.0,
            range_tolerance: 1e300,
            min_confirmations: 0,
            max_partners: None,
        },
        TbfParams {
            max_baseline: 1e-300,
            min_crossing_angle: 3.0,
            range_tolerance: 0.0,
            min_confirmations: 1,
            max_partners: Some(3),
        },
    ];
    for round in 0..1000 {
        let n = (next() % 40) as usize + 2;
        let mut pick = || VALUES[(next() % VALUES.len() as u64) as usize];
        let readings: Vec<Reading> = (0..n)
            .map(|_| Reading {
                sensor: Point2::new(pick(), pick()),
                bearing: pick(),
                half_beamwidth: pick().abs(),
                range: pick().abs(),
            })
            .collect();
        for p in &params {
            let points = tbf::points(&readings, p);
            assert!(
                points.iter().all(|q| q.x.is_finite() && q.y.is_finite()),
                "round {round}: {points:?}"
            );
        }
    }
}

#[test]
fn atm_and_pm_on_arcs_of_any_finite_values_return_maps_of_their_grid() {
    let spec = GridSpec::new(Point2::new(-1.0, -1.0), 0.05, 60, 50).unwrap();
    let mut next = draws(0x2545_f491_4f6c_dd1d);
    for _ in 0..1000 {
        let n = (next() % 30) as usize + 2;
        let mut pick = || VALUES[(next() % VALUES.len() as u64) as usize];
        let arcs: Vec<Arc> = (0..n)
            .map(|_| {
                let r = pick().abs();
                // Half circles, half ellipses of any eccentricity.
                let other = if pick() > 0.5 { r } else { pick().abs() };
                Arc {
                    centre: Point2::new(pick(), pick()),
                    a: r.max(other),
                    b: r.min(other),
                    axis: pick(),
                    start: pick(),
                    end: pick(),
                }
            })
            .collect();
        for variant in [AtmVariant::Published, AtmVariant::ThesisSharedCells] {
            for max_partners in [None, Some(2)] {
                let params = AtmParams {
                    variant,
                    max_partners,
                    ..AtmParams::default()
                };
                let map = atm::transversal_median(&arcs, &spec, &params);
                assert_eq!(map.values().len(), spec.len());
            }
        }
        let map = arcmap_core::pm::mark(&arcs, &spec);
        assert_eq!(map.values().len(), spec.len());
    }
}

#[test]
fn votes_and_bu_on_valid_echoes_return_maps_of_grids_of_any_scale() {
    use arcmap_core::arc::ArcOptions;
    use arcmap_core::bu::{self, BistaticModel, BuParams};
    use arcmap_core::echo::{Echo, Firing};
    use arcmap_core::votes::VoteGrid;
    let mut next = draws(0x0bad_cafe_dead_beef);
    // Echoes as valid as `Echo::validate` allows, to its limits.
    let coords = [0.0, 0.3, -0.7, 1.0, 5.0, -1e3, 1e6, -1e6, 999_999.9];
    let bearings = [0.0, 0.3, -3.0, 1e6, -1e6, 6.3, 1e-300];
    let beams = [1e-300, 0.01, 0.2, 1.5, std::f64::consts::FRAC_PI_2 - 1e-12];
    let paths = [0.0901, 0.1, 1.0, 16.0, 999.0, 1e3];
    let grids = [
        (Point2::new(-1.0, -1.0), 0.05),
        (Point2::new(0.0, 0.0), 1e-300),
        (Point2::new(0.0, 0.0), 1e-12),
        (Point2::new(-1e300, 1e300), 1.0),
        (Point2::new(-1e6, -1e6), 1e300),
        (Point2::new(1e6, -1e6), 1e4),
    ];
    let options = [
        ArcOptions::default(),
        ArcOptions {
            bistatic_half_span: Some(1e300),
            ..ArcOptions::default()
        },
        ArcOptions {
            bistatic_half_span: Some(f64::NAN),
            ..ArcOptions::default()
        },
        ArcOptions {
            bistatic_half_span: None,
            thesis_clamp: Some(Point2::new(-1e300, f64::MAX)),
        },
    ];
    let bu_params = [
        BuParams::default(),
        BuParams {
            range_error: 1e-300,
            r_min: 0.0,
            bistatic: BistaticModel::Ellipse,
        },
        BuParams {
            range_error: 1e300,
            r_min: 1e300,
            bistatic: BistaticModel::CentreCone,
        },
    ];
    let mut valid = 0;
    for round in 0..150 {
        let mut pick = |v: &[f64]| v[(next() % v.len() as u64) as usize];
        let echoes: Vec<Echo> = (0..6)
            .filter_map(|k| {
                let centre = Point2::new(pick(&coords), pick(&coords));
                let (bearing, beam, path) = (pick(&bearings), pick(&beams), pick(&paths));
                if k % 2 == 0 {
                    Echo::monostatic(centre, bearing, beam, path / 2.0).ok()
                } else {
                    Echo::from_pair(centre, bearing, 0.09, beam, Firing::Ab, path).ok()
                }
            })
            .collect();
        valid += echoes.len();
        let (origin, resolution) = grids[round % grids.len()];
        let spec = GridSpec::new(origin, resolution, 60, 50).unwrap();
        for opts in &options {
            let votes = VoteGrid::from_echoes(spec, &echoes, opts).unwrap();
            assert_eq!((votes.spec(), votes.votes().len()), (spec, spec.len()));
        }
        for p in &bu_params {
            let map = bu::occupancy(&echoes, &spec, p);
            assert_eq!(map.values().len(), spec.len());
            assert!(
                map.values().iter().all(|v| (0.0..=1.0).contains(v)),
                "round {round}"
            );
        }
    }
    // Most draws are echoes (the limits are the validator's own).
    assert!(valid > 600, "{valid} of 900 echoes valid");
}
