//! The success measures against hand-computed `room_suc` values.
//!
//! Room 1 is rebuilt here from `draw_room4` directly (a 210 x 360 matrix,
//! row 1 on top), independently of the simulator's room definitions, and
//! the expected values are computed on that matrix exactly as `room_suc`
//! does, with no grid or world types involved.

use arcmap_core::geometry::Segment;
use arcmap_core::metrics::{
    distance_transform, evaluate, evaluate_processed, first_max_index, line_measures, GroundTruth,
    Measures,
};
use arcmap_core::world::{Scoring, Strip, StripLines};
use arcmap_core::{Aabb, BinaryMap, GridSpec, Map, Point2, World};

mod common;

const X: usize = 360;
const Y: usize = 210;

/// Picture rows r0..=r1 and columns c0..=c1 (1-based, row 1 on top) as a
/// world box in metres (y up).
fn rect(r0: usize, r1: usize, c0: usize, c1: usize) -> Aabb {
    Aabb::new(
        ((c0 - 1) as f64 * 0.01, (Y - r1) as f64 * 0.01),
        (c1 as f64 * 0.01, (Y - r0 + 1) as f64 * 0.01),
    )
}

/// `draw_room4(1)`'s blocks as (r0, r1, c0, c1).
const ROOM1: [(usize, usize, usize, usize); 6] = [
    (1, 3, 1, 180),
    (28, 30, 181, 360),
    (1, 30, 178, 180),
    (1, 210, 1, 3),
    (30, 210, 358, 360),
    (208, 210, 1, 360),
];

/// `room_suc`'s strips for room 1 in its order: sag', sol', ust, alt.
const STRIPS: [(usize, usize, usize, usize, StripLines); 4] = [
    (33, 207, 301, 360, StripLines::Rows),
    (3, 207, 1, 60, StripLines::Rows),
    (1, 60, 3, 357, StripLines::Columns),
    (151, 210, 3, 357, StripLines::Columns),
];

fn matrix() -> Vec<Vec<f32>> {
    let mut m = vec![vec![0.0f32; X]; Y];
    for &(r0, r1, c0, c1) in &ROOM1 {
        for row in m.iter_mut().take(r1).skip(r0 - 1) {
            for v in row.iter_mut().take(c1).skip(c0 - 1) {
                *v = 1.0;
            }
        }
    }
    m
}

fn room1() -> World {
    // Inner faces of the walls (the reflecting surfaces), metres.
    let faces = vec![
        Segment::new((0.03, 2.07), (1.77, 2.07)),
        Segment::new((1.77, 2.07), (1.77, 1.80)),
        Segment::new((1.77, 1.80), (3.57, 1.80)),
        Segment::new((3.57, 1.80), (3.57, 0.03)),
        Segment::new((3.57, 0.03), (0.03, 0.03)),
        Segment::new((0.03, 0.03), (0.03, 2.07)),
    ];
    World {
        name: "room1-test".into(),
        bounds: Aabb::new((0.0, 0.0), (3.6, 2.1)),
        segments: faces,
        solids: ROOM1.iter().map(|&(a, b, c, d)| rect(a, b, c, d)).collect(),
        scoring: Scoring::Strips {
            strips: STRIPS
                .iter()
                .map(|&(a, b, c, d, lines)| Strip {
                    region: rect(a, b, c, d),
                    lines,
                })
                .collect(),
        },
    }
}

/// `room_suc` on matrices: per-line first-max indices of the concatenated
/// strips `[sag' sol' ust alt]`.
fn matlab_indices(m: &[Vec<f32>]) -> Vec<usize> {
    let mut out = Vec::new();
    for &(r0, r1, c0, c1, lines) in &STRIPS {
        match lines {
            // Transposed strip: each original row is a column of the
            // transpose, indexed along the original columns.
            StripLines::Rows => {
                for row in &m[r0 - 1..r1] {
                    out.push(first_max_index(row[c0 - 1..c1].iter().copied()));
                }
            }
            StripLines::Columns => {
                for c in c0 - 1..c1 {
                    out.push(first_max_index(m[r0 - 1..r1].iter().map(|row| row[c])));
                }
            }
        }
    }
    out
}

/// A map on the thesis grid from a 210 x 360 picture matrix (row 1 on top).
fn map_of(spec: GridSpec, m: &[Vec<f32>]) -> Map<f32> {
    let mut map = Map::empty(spec);
    for (r, row) in m.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            let p = Point2::new((c as f64 + 0.5) * 0.01, (Y - 1 - r) as f64 * 0.01 + 0.005);
            let (col, grow) = spec.cell_of(&p).expect("inside");
            map.values_mut()[spec.index(col, grow)] = v;
        }
    }
    map
}

fn spec(world: &World) -> GridSpec {
    GridSpec::thesis(&world.bounds).expect("grid")
}

#[test]
fn truth_scores_zero_error_and_matlab_fill() {
    let world = room1();
    let spec = spec(&world);
    let truth = world.truth_raster(&spec);
    let m = evaluate(&BinaryMap::from_bools(spec, &truth).unwrap(), &world);
    let idx = matlab_indices(&matrix());
    assert_eq!(m.lines, Some(175 + 205 + 355 + 355));
    assert_eq!(m.lines, Some(idx.len()));
    assert_eq!(m.mae_px, Some(0.0));
    // MATLAB's fill ratio: the truth's own lines whose wall is at index 1
    // (top wall, left wall) do not count as filled.
    let filled = idx.iter().filter(|&&i| i > 1).count();
    assert_eq!(m.fill_pct, Some(100.0 * filled as f64 / idx.len() as f64));
    assert!(filled < idx.len());
    assert_eq!(m.mae_filled_px, Some(0.0));
    assert_eq!(m.occupied_detection_pct, 100.0);
    assert_eq!(m.wall_within_2cm_pct, 100.0);
    assert_eq!(m.empty_detection_pct, 100.0);
    // The journal's rates: the truth finds every full cell, keeps every
    // empty one.
    assert_eq!(m.full_correct_detection_pct, 100.0);
    assert_eq!(m.empty_correct_detection_pct, 100.0);
}

#[test]
fn empty_map_scores_room_suc_value() {
    let world = room1();
    let spec = spec(&world);
    let m = evaluate(&BinaryMap::empty(spec), &world);
    let idx = matlab_indices(&matrix());
    let expected = idx.iter().map(|&i| (i - 1) as f64).sum::<f64>() / idx.len() as f64;
    let got = m.mae_px.expect("strips");
    assert!((got - expected).abs() < 1e-12, "{got} vs {expected}");
    // Bottom and right walls cost about 57 per line, top and left 0..27.
    assert!(got > 20.0 && got < 40.0, "{got}");
    assert_eq!(m.fill_pct, Some(0.0));
    assert_eq!(m.mae_filled_px, None);
    assert_eq!(m.occupied_cells, 0);
    assert_eq!(m.mean_cell_error_cm, None);
    assert_eq!(m.wall_within_5cm_pct, 0.0);
    assert_eq!(m.empty_detection_pct, 100.0);
    assert_eq!(m.full_correct_detection_pct, 0.0);
    assert_eq!(m.empty_correct_detection_pct, 100.0);
}

#[test]
fn shifted_map_costs_the_shift() {
    let world = room1();
    let spec = spec(&world);
    let truth = matrix();
    // Only the bottom wall band (rows 208..210), moved k rows up.
    let k = 4;
    let mut m = vec![vec![0.0f32; X]; Y];
    for row in &mut m[207 - k..210 - k] {
        row.fill(1.0);
    }
    let got = evaluate(&map_of(spec, &m), &world);
    // Independent: room_suc on matrices.
    let ti = matlab_indices(&truth);
    let mi = matlab_indices(&m);
    let expected = ti
        .iter()
        .zip(&mi)
        .map(|(&a, &b)| a.abs_diff(b) as f64)
        .sum::<f64>()
        / ti.len() as f64;
    assert!((got.mae_px.expect("strips") - expected).abs() < 1e-12);
    // On the bottom strip (the last 355 lines) every line is off by k,
    // but for the first, which runs inside the left wall (true index 1).
    let bottom = ti.len() - 355;
    let off_by_k = ti[bottom..]
        .iter()
        .zip(&mi[bottom..])
        .filter(|(&a, &b)| a == b + k)
        .count();
    assert_eq!(off_by_k, 354);
    assert_eq!(
        got.fill_pct,
        Some(100.0 * mi.iter().filter(|&&i| i > 1).count() as f64 / mi.len() as f64)
    );
    // Filled lines: the bottom strip's, all off by k; the side strips read
    // the band where it crosses them.
    assert!(got.mae_filled_px.expect("filled") > 0.0);
    // The band lies 1-3 cm inside the bottom face: only that face is near.
    assert!(
        got.wall_within_5cm_pct > 0.0 && got.wall_within_5cm_pct < 50.0,
        "{got:?}"
    );
}

#[test]
fn radial_scoring_on_a_circle() {
    let centre = Point2::new(0.0, 0.0);
    // A ring three cells thick (like draw_room4's walls), so that sampling
    // at one cell per step cannot jump over it on diagonal lines.
    let n = 64;
    let segments: Vec<Segment> = [0.50, 0.51, 0.52]
        .iter()
        .flat_map(|&radius| (0..n).map(move |k| (radius, k)))
        .map(|(radius, k)| {
            let a0 = std::f64::consts::TAU * k as f64 / n as f64;
            let a1 = std::f64::consts::TAU * (k + 1) as f64 / n as f64;
            Segment::new(
                (radius * a0.cos(), radius * a0.sin()),
                (radius * a1.cos(), radius * a1.sin()),
            )
        })
        .collect();
    let world = World {
        name: "circle".into(),
        bounds: Aabb::new((-1.0, -1.0), (1.0, 1.0)),
        segments,
        solids: vec![],
        scoring: Scoring::Radial {
            centre,
            inner_radius: 0.2,
            outer_radius: 0.9,
            lines: 90,
        },
    };
    let spec = GridSpec::around(&world.bounds, 0.1, 0.01).expect("grid");
    let truth = world.truth_raster(&spec);
    let m = evaluate(&BinaryMap::from_bools(spec, &truth).unwrap(), &world);
    assert_eq!(m.lines, Some(90));
    assert_eq!(m.mae_px, Some(0.0));
    assert_eq!(m.fill_pct, Some(100.0));
    // Empty map: the circle is about 30 samples out from the inner radius.
    let e = evaluate(&BinaryMap::empty(spec), &world);
    let mae = e.mae_px.expect("radial");
    assert!((mae - 29.0).abs() < 2.0, "{mae}");
    assert_eq!(e.fill_pct, Some(0.0));
    // A circle 5 cm smaller: every line off by about 5.
    let mut bigger = BinaryMap::empty(spec);
    for k in 0..3600 {
        let a = std::f64::consts::TAU * k as f64 / 3600.0;
        let p = Point2::new(0.45 * a.cos(), 0.45 * a.sin());
        if let Some((c, r)) = spec.cell_of(&p) {
            bigger.values_mut()[spec.index(c, r)] = 1;
        }
    }
    let b = evaluate(&bigger, &world);
    let mae = b.mae_px.expect("radial");
    assert!((mae - 5.0).abs() < 1.0, "{mae}");
    assert_eq!(b.wall_within_2cm_pct, 0.0);
    // Only the inner face ring (a third of the face cells) is within 5 cm.
    assert!(
        b.wall_within_5cm_pct > 20.0 && b.wall_within_5cm_pct < 45.0,
        "{}",
        b.wall_within_5cm_pct
    );
    let err = b.mean_cell_error_cm.expect("cells");
    assert!((err - 5.0).abs() < 1.0, "{err}");
    assert!(b.mae_filled_px.expect("filled") > 4.0);
}

/// `evaluate`'s measures written out cell by cell from their definitions
/// (the module docs of `metrics`), with nothing worked out ahead: the
/// reference for `GroundTruth`, which works the truth's part out once.
fn cell_by_cell<T: arcmap_core::Occupancy>(map: &Map<T>, world: &World) -> Measures {
    let spec = map.spec();
    let (w, h) = (spec.width, spec.height);
    let occupied = map.occupied();
    let truth = world.truth_raster(&spec);
    let faces = world.face_raster(&spec);
    let lines = line_measures(map, &truth, world);
    let to_map = distance_transform(&occupied, w, h);
    let to_face = distance_transform(&faces, w, h);
    let res_cm: f64 = spec.resolution * 100.0;
    let (tol2, tol5) = (
        (2.0f64 / res_cm).powi(2) + 1e-9,
        (5.0f64 / res_cm).powi(2) + 1e-9,
    );
    let face_cells: Vec<usize> = (0..spec.len()).filter(|&i| faces[i]).collect();
    let share = |n: usize, of: usize| {
        if of == 0 {
            0.0
        } else {
            100.0 * n as f64 / of as f64
        }
    };
    let within = |tol: f64| face_cells.iter().filter(|&&i| to_map[i] <= tol).count();
    let inside = |col: usize, row: usize| world.bounds.contains(&spec.cell_centre(col, row));
    let near_wall = |col: usize, row: usize| {
        (row.saturating_sub(1)..=(row + 1).min(h - 1)).any(|r| {
            (col.saturating_sub(1)..=(col + 1).min(w - 1)).any(|c| truth[spec.index(c, r)])
        })
    };
    let (mut empty, mut kept) = (0, 0);
    for row in 0..h {
        for col in 0..w {
            if inside(col, row) && !near_wall(col, row) {
                empty += 1;
                kept += usize::from(!occupied[spec.index(col, row)]);
            }
        }
    }
    // The journal's regions: inside and not wall; wall with such a cell
    // among its 4-neighbours.
    let free = |col: usize, row: usize| !truth[spec.index(col, row)] && inside(col, row);
    let (mut full, mut full_hit, mut open, mut open_kept) = (0, 0, 0, 0);
    for row in 0..h {
        for col in 0..w {
            let i = spec.index(col, row);
            let surface = truth[i]
                && ((col > 0 && free(col - 1, row))
                    || (col + 1 < w && free(col + 1, row))
                    || (row > 0 && free(col, row - 1))
                    || (row + 1 < h && free(col, row + 1)));
            if surface {
                full += 1;
                full_hit += usize::from(occupied[i]);
            } else if free(col, row) {
                open += 1;
                open_kept += usize::from(!occupied[i]);
            }
        }
    }
    let mut err_sum = 0.0;
    let mut occupied_cells = 0;
    for i in (0..spec.len()).filter(|&i| occupied[i]) {
        occupied_cells += 1;
        err_sum += to_face[i].sqrt() * res_cm;
    }
    Measures {
        mae_px: lines.map(|l| l.mae_px),
        fill_pct: lines.map(|l| l.fill_pct),
        lines: lines.map(|l| l.lines),
        mae_filled_px: lines.and_then(|l| l.mae_filled_px),
        occupied_detection_pct: share(within(2.0), face_cells.len()),
        empty_detection_pct: share(kept, empty),
        wall_within_2cm_pct: share(within(tol2), face_cells.len()),
        wall_within_5cm_pct: share(within(tol5), face_cells.len()),
        mean_cell_error_cm: (occupied_cells > 0 && !face_cells.is_empty())
            .then(|| err_sum / occupied_cells as f64),
        full_correct_detection_pct: share(full_hit, full),
        empty_correct_detection_pct: share(open_kept, open),
        occupied_cells,
    }
}

/// Maps of every density on `spec`: empty, sparse, dense, full, the truth
/// itself and the truth a cell off, binary and graded.
fn assorted_maps(spec: GridSpec, truth: &[bool]) -> Vec<arcmap_core::ProcessedMap> {
    use arcmap_core::ProcessedMap;
    let mut rng = common::Xorshift(0x9E37_79B9_7F4A_7C15);
    let mut next = move || rng.unit();
    let mut maps = vec![
        ProcessedMap::Binary(BinaryMap::empty(spec)),
        ProcessedMap::Binary(BinaryMap::from_bools(spec, truth).unwrap()),
    ];
    let shifted: Vec<bool> = (0..spec.len())
        .map(|i| i % spec.width > 0 && truth[i - 1])
        .collect();
    maps.push(ProcessedMap::Binary(
        BinaryMap::from_bools(spec, &shifted).unwrap(),
    ));
    for density in [0.0005, 0.02, 0.5, 1.0] {
        let cells: Vec<bool> = (0..spec.len()).map(|_| next() < density).collect();
        maps.push(ProcessedMap::Binary(
            BinaryMap::from_bools(spec, &cells).unwrap(),
        ));
        let mut graded = Map::<f32>::empty(spec);
        for v in graded.values_mut() {
            let u = next();
            *v = if u < density {
                (u / density) as f32
            } else {
                0.0
            };
        }
        maps.push(ProcessedMap::Graded(graded));
    }
    maps
}

#[test]
fn one_ground_truth_scores_every_map_as_the_measures_definitions_do() {
    let circle = {
        let segments = (0..48)
            .map(|k| {
                let a = |k: i32| std::f64::consts::TAU * k as f64 / 48.0;
                Segment::new(
                    (0.5 * a(k).cos(), 0.5 * a(k).sin()),
                    (0.5 * a(k + 1).cos(), 0.5 * a(k + 1).sin()),
                )
            })
            .collect();
        World {
            name: "circle".into(),
            bounds: Aabb::new((-0.7, -0.6), (0.7, 0.6)),
            segments,
            solids: vec![],
            scoring: Scoring::Radial {
                centre: Point2::new(0.0, 0.0),
                inner_radius: 0.1,
                outer_radius: 0.8,
                lines: 36,
            },
        }
    };
    // Faces on cell boundaries, bounds short of the grid on every side.
    let corridor = World {
        name: "corridor".into(),
        bounds: Aabb::new((0.0, 0.0), (2.0, 0.6)),
        segments: vec![
            Segment::new((0.0, 0.1), (2.0, 0.1)),
            Segment::new((0.0, 0.5), (2.0, 0.5)),
        ],
        solids: vec![],
        scoring: Scoring::None,
    };
    // 4 mm: too many cells within 5 cm of a face to look around each; 5 cm:
    // the 3x3 neighbourhood reaches past the 5 cm tolerance.
    let cases = [
        (room1(), 0.01),
        (room1(), 0.03),
        (room1(), 0.004),
        (circle.clone(), 0.01),
        (circle, 0.05),
        (corridor, 0.02),
    ];
    for (world, resolution) in cases {
        let spec = GridSpec::around(&world.bounds, 0.05, resolution).unwrap();
        let truth = GroundTruth::new(&world, &spec);
        assert_eq!(truth.walls(), world.truth_raster(&spec).as_slice());
        for map in assorted_maps(spec, truth.walls()) {
            let reference = match &map {
                arcmap_core::ProcessedMap::Binary(m) => cell_by_cell(m, &world),
                arcmap_core::ProcessedMap::Graded(m) => cell_by_cell(m, &world),
            };
            let got = truth.evaluate_processed(&map).unwrap();
            // Bit for bit, floats included (`assert_eq!` on `f64`).
            assert_eq!(got, reference, "{} at {resolution} m", world.name);
            assert_eq!(got, evaluate_processed(&map, &world));
        }
    }
}

#[test]
fn a_map_on_another_grid_is_refused_by_the_truth() {
    let world = room1();
    let spec = GridSpec::around(&world.bounds, 0.05, 0.01).unwrap();
    let truth = GroundTruth::new(&world, &spec);
    let other = GridSpec::around(&world.bounds, 0.06, 0.01).unwrap();
    let err = truth.evaluate(&BinaryMap::empty(other)).unwrap_err();
    assert_eq!((err.map, err.truth), (other, spec));
    assert!(err.to_string().contains("is not the truth's"), "{err}");
}
