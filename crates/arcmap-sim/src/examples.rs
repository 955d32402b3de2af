//! The two simulation examples of chapter 3 (thesis section 3.1) and their
//! planners: the three sweeping rows of example 1 and the angular scanner of
//! example 2.
//!
//! The thesis's figures 3.2 and 3.3 (the true profile and object) are lost,
//! so the surfaces here are designed from the text; every number below is a
//! choice, written down so that a reader can redraw the set-ups.
//!
//! # Example 1: a piecewise-linear surface profile
//!
//! World: 8 x 6 m (the thesis's world array is 800 x 600 pixels of 1 cm),
//! bounds `[0, 8] x [0, 6]`. The profile runs left to right near the bottom
//! of the world, below the pairs, as a polyline through
//! [`EXAMPLE1_PROFILE`]:
//!
//! ```text
//!  x (m):  0.5   2.0   3.0   3.6   4.4   5.1   5.8   7.5
//!  y (m):  1.5   1.5   1.0   1.0   1.6   1.0   1.6   1.2
//!          flat, down 26.6 deg, flat, up 36.9 deg, a V of +-40.6 deg, down 13.2 deg
//! ```
//!
//! The pieces have slopes from 0 to about 41 degrees, both ways, so that
//! every row's sweep (up to 60 degrees off the vertical) meets some piece
//! at normal incidence, which is the only way a specular surface returns a
//! monostatic echo; the V and the concave/convex breaks are the "corners"
//! that the thesis says no method represents fully.
//!
//! Pairs ([`sweeping_rows`]): three rows of 20 pair positions each (60 in
//! all), uniformly spaced from x = 1.0 m to x = 7.0 m (31.6 cm apart). Row
//! 1 is farthest from the surface at y = 4.5 m, row 2 at y = 4.0 m (50 cm
//! below row 1) and row 3, nearest the surface, at y = 3.0 m (1 m below row
//! 2); so row 3 is 1.4 - 2.0 m above the profile, inside the Polaroid's
//! range. The line of sight sweeps linearly with the position along each
//! row, from the leftmost to the rightmost pair: 330 -> 210 degrees (row
//! 1), 300 -> 240 (row 2), 290 -> 250 (row 3), measured counter-clockwise
//! from +x, so every pair looks down at the profile and the outer pairs
//! lean inwards. Measurement order: row 1 left to right, then row 2, then
//! row 3.
//!
//! Scoring ([`World::scoring`]): one [`StripLines::Columns`] strip covering
//! the profile's x range (0.5 - 7.5 m) and the band y in [0.7, 1.9] m
//! (the profile's y range widened by 30 cm each way, 120 cells, like
//! `room_suc`'s strips but tall enough for the whole profile). Each column
//! of the strip is one line; its first maximum from the top is compared
//! with the true profile's, as `room_suc` does for the rooms' floors and
//! ceilings.
//!
//! **Echo yield, and a redesign that was tried.** Under the thesis's raster
//! sensor ([`crate::thesis_sonar`]) this profile returns about 91 of the 240
//! firings (38 %; exact sensor 55), while the thesis's example-1 fill
//! ratios (73-94 %) imply that most of its firings returned. The design is
//! the cause: a trough under the same rows,
//! `docs/worlds/example1-trough.json` (a flat bottom at y = 1.0 m from
//! x = 1.6 to 6.4 m, end walls of 45 then 60 degrees up to y = 2.09 m at
//! x = 0.8 and 7.2 m; the outer pairs lean 60 degrees inwards and meet the
//! far end wall at normal incidence), returns 152 (63 %; exact 94); its
//! fill ratios (5 seeds: VT 80.8, MP 84.2, DM 93.8, BU 100, ATM 40.6 %)
//! meet the thesis's for VT and DM (77.3, 94.0) and pass them for MP, BU
//! and ATM (72.7, 86.4, 13.2). It is not
//! made the built-in example 1, for two reasons written down here so that
//! the choice can be revisited: its strip must be 170 cells tall, so that
//! `room_suc`'s charge for an empty column (its true index from the top)
//! grows and the sparse methods' errors move further from the thesis's
//! (ATM 73.5 px against 6.9, a figure at 13 % fill that implies the
//! thesis's example scoring did not charge empty columns as `room_suc`
//! does); and the text describes the profile only as "piece-wise linear",
//! so a shape chosen for its yield is no closer to the lost Figure 3.2
//! than this one. Simulate it with
//! `arcmap simulate --world docs/worlds/example1-trough.json --planner rows --sensor thesis`.
//!
//! # Example 2: an angular scanner
//!
//! World: the same 8 x 6 m frame. The object is a ten-sided polygon
//! 1.15 m wide and 1 m high centred on [`EXAMPLE2_CENTRE`] = (4, 3) m, with
//! vertices [`EXAMPLE2_OBJECT`] (relative to the centre): flat faces from
//! 0.32 m to 0.41 m long whose normals point every 30-50 degrees round the
//! circle, convex corners from 90 to 152 degrees and one reflex (concave)
//! corner of 276 degrees, a V notch in the top. With exact specular faces
//! a pair returns an echo only from a face whose perpendicular slab it
//! stands in, so about 13 of the 60 pairs register echoes (about 53 arcs
//! of the 240 possible); the thesis's pixel world, whose perpendicularity
//! test sees facets in every staircase, registered more (its Figure 3.4(b)
//! is "highly populated"). Under the thesis's raster sensor
//! ([`crate::thesis_sonar`]), where the faces are one pixel wide, about 72
//! echoes register (30 %; example 1: about 91, 38 %); the thesis's fill
//! ratios suggest most of its 240 firings returned, so the lost figures'
//! surfaces were probably thicker or rounder than these designs, which were
//! not redrawn (docs/reproduction.md). It is star-shaped about the centre,
//! so each radial line meets its boundary once.
//!
//! Pairs ([`angular_scanner`]): 60 pair positions evenly spaced (every 6
//! degrees, starting at angle 0, counter-clockwise) on the circle of radius
//! [`SCANNER_RADIUS`] = 2.5 m about the centre, each looking radially
//! inward at the centre. The thesis says the pairs are "at a constant
//! distance of 250 cm from the object"; as the object is not round, the
//! circle about its centre is the reading taken. The circle lies well
//! outside the object (its farthest vertex is 0.61 m from the centre).
//!
//! Scoring: [`Scoring::Radial`] about the centre, 360 lines (one per
//! degree) from 0.05 m to 1.25 m (half-way to the scanner, beyond the
//! object but inside the circle of pairs). Each radial line is sampled one
//! cell per step from the centre outwards (`metrics`' definition); its
//! first maximum is compared with the true object's, in the spirit of
//! `room_suc`. As the object is star-shaped about the centre and empty
//! inside, the true first maximum is where the line leaves the object.
//!
//! [`StripLines::Columns`]: arcmap_core::world::StripLines::Columns
//! [`Scoring::Radial`]: arcmap_core::world::Scoring::Radial
//! [`World::scoring`]: arcmap_core::World::scoring

use crate::SimError;
use arcmap_core::geometry::{Aabb, Segment};
use arcmap_core::world::{Scoring, Strip, StripLines};
use arcmap_core::{PairPose, Point2, SensorParams, World};

/// Centre of example 2's scanning circle and of its object, metres.
pub const EXAMPLE2_CENTRE: Point2 = Point2::new(4.0, 3.0);

/// Radius of example 2's circle of pair positions, metres (250 cm).
pub const SCANNER_RADIUS: f64 = 2.5;

/// Number of pair positions of each example (the thesis: 60).
pub const EXAMPLE_POSITIONS: usize = 60;

/// The vertices of example 1's surface profile, `(x, y)` in metres, left to
/// right.
pub const EXAMPLE1_PROFILE: [(f64, f64); 8] = [
    (0.5, 1.5),
    (2.0, 1.5),
    (3.0, 1.0),
    (3.6, 1.0),
    (4.4, 1.6),
    (5.1, 1.0),
    (5.8, 1.6),
    (7.5, 1.2),
];

/// The vertices of example 2's object, `(x, y)` in metres relative to
/// [`EXAMPLE2_CENTRE`], counter-clockwise; the fourth, (0, 0.25), is the
/// reflex corner of the notch in the top.
pub const EXAMPLE2_OBJECT: [(f64, f64); 10] = [
    (0.55, -0.05),
    (0.45, 0.30),
    (0.20, 0.50),
    (0.00, 0.25),
    (-0.25, 0.50),
    (-0.50, 0.30),
    (-0.60, -0.05),
    (-0.40, -0.40),
    (0.00, -0.50),
    (0.40, -0.40),
];

/// One of example 1's rows: height (m) and first and last line of sight
/// (degrees).
struct Row {
    y: f64,
    first_deg: f64,
    last_deg: f64,
}

/// Example 1's rows, farthest from the surface first.
const ROWS: [Row; 3] = [
    Row {
        y: 4.5,
        first_deg: 330.0,
        last_deg: 210.0,
    },
    Row {
        y: 4.0,
        first_deg: 300.0,
        last_deg: 240.0,
    },
    Row {
        y: 3.0,
        first_deg: 290.0,
        last_deg: 250.0,
    },
];

/// The x range of example 1's rows, metres.
const ROW_X: (f64, f64) = (1.0, 7.0);

/// The thesis's 8 x 6 m example frame.
fn example_bounds() -> Aabb {
    Aabb::new((0.0, 0.0), (8.0, 6.0))
}

/// Example 1's world: the piecewise-linear profile of [`EXAMPLE1_PROFILE`]
/// in an 8 x 6 m frame, scored per column (see the module docs).
pub fn example1() -> World {
    let segments = EXAMPLE1_PROFILE
        .windows(2)
        .map(|w| Segment::new(w[0], w[1]))
        .collect();
    let (x0, x1) = (EXAMPLE1_PROFILE[0].0, EXAMPLE1_PROFILE[7].0);
    let (ymin, ymax) = EXAMPLE1_PROFILE
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    World {
        name: "example1".into(),
        bounds: example_bounds(),
        segments,
        solids: Vec::new(),
        scoring: Scoring::Strips {
            strips: vec![Strip {
                region: Aabb::new((x0, ymin - 0.3), (x1, ymax + 0.3)),
                lines: StripLines::Columns,
            }],
        },
    }
}

/// Example 2's world: the polygon of [`EXAMPLE2_OBJECT`] about
/// [`EXAMPLE2_CENTRE`] in an 8 x 6 m frame, scored per radial line (see the
/// module docs).
pub fn example2() -> World {
    let c = EXAMPLE2_CENTRE;
    let n = EXAMPLE2_OBJECT.len();
    let segments = (0..n)
        .map(|i| {
            let (a, b) = (EXAMPLE2_OBJECT[i], EXAMPLE2_OBJECT[(i + 1) % n]);
            Segment::new((c.x + a.0, c.y + a.1), (c.x + b.0, c.y + b.1))
        })
        .collect();
    World {
        name: "example2".into(),
        bounds: example_bounds(),
        segments,
        solids: Vec::new(),
        scoring: Scoring::Radial {
            centre: c,
            inner_radius: 0.05,
            outer_radius: 1.25,
            lines: 360,
        },
    }
}

/// The time of the first firing at pose `id`: four firings per pose.
fn pose_time(id: usize, sensor: &SensorParams) -> f64 {
    id as f64 * 4.0 * sensor.firing_interval
}

/// Example 1's three sweeping rows: 60 poses, row 1 (farthest from the
/// surface) first, each row left to right (see the module docs).
///
/// The rows are laid out in absolute coordinates for the 8 x 6 m frame;
/// a world whose bounds do not contain them is refused with
/// [`SimError::Unsupported`].
pub fn sweeping_rows(world: &World, sensor: &SensorParams) -> Result<Vec<PairPose>, SimError> {
    let per_row = EXAMPLE_POSITIONS / ROWS.len();
    let mut poses = Vec::with_capacity(EXAMPLE_POSITIONS);
    for row in &ROWS {
        for k in 0..per_row {
            let t = k as f64 / (per_row - 1) as f64;
            let position = Point2::new(ROW_X.0 + t * (ROW_X.1 - ROW_X.0), row.y);
            if !world.bounds.contains(&position) {
                return Err(SimError::Unsupported {
                    planner: "rows".into(),
                    world: world.name.clone(),
                    why: format!(
                        "the sweeping rows need x in [{}, {}] m and y in [3, 4.5] m inside the world",
                        ROW_X.0, ROW_X.1
                    ),
                });
            }
            let deg = row.first_deg + t * (row.last_deg - row.first_deg);
            let id = poses.len();
            poses.push(PairPose {
                id: id as u32,
                position,
                bearing: arcmap_core::geometry::wrap_angle(deg.to_radians()),
                time: pose_time(id, sensor),
            });
        }
    }
    Ok(poses)
}

/// Example 2's angular scanner: 60 poses evenly spaced on the circle of
/// radius [`SCANNER_RADIUS`] about `centre`, starting at angle 0 and going
/// counter-clockwise, each looking at `centre`.
///
/// A circle that leaves the world's bounds is refused with
/// [`SimError::Unsupported`].
pub fn angular_scanner(
    world: &World,
    sensor: &SensorParams,
    centre: Point2,
) -> Result<Vec<PairPose>, SimError> {
    if !(centre.x.is_finite() && centre.y.is_finite()) {
        return Err(SimError::Unsupported {
            planner: "scanner".into(),
            world: world.name.clone(),
            why: "the scanner's centre is not finite".into(),
        });
    }
    let mut poses = Vec::with_capacity(EXAMPLE_POSITIONS);
    for k in 0..EXAMPLE_POSITIONS {
        let phi = std::f64::consts::TAU * k as f64 / EXAMPLE_POSITIONS as f64;
        let position = centre + arcmap_core::Vector2::new(phi.cos(), phi.sin()) * SCANNER_RADIUS;
        if !world.bounds.contains(&position) {
            return Err(SimError::Unsupported {
                planner: "scanner".into(),
                world: world.name.clone(),
                why: format!(
                    "the scanning circle of radius {SCANNER_RADIUS} m about ({}, {}) leaves the world",
                    centre.x, centre.y
                ),
            });
        }
        poses.push(PairPose {
            id: k as u32,
            position,
            bearing: arcmap_core::geometry::wrap_angle(phi + std::f64::consts::PI),
            time: pose_time(k, sensor),
        });
    }
    Ok(poses)
}
