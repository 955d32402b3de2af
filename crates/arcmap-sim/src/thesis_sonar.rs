//! The thesis's own sensor: the raster model of `sonarPut5`, `sonarPut5_d`,
//! `isPerp2` and `doesSee` (Appendix C), under the same amplitude, noise and
//! thresholding chain as the exact model ([`crate::sonar`]).
//!
//! The thesis did not trace specular reflections: it cast rays across the
//! beam on its 1 cm picture of the world and accepted a ray's first wall
//! pixel when the wall extends on both sides of it, perpendicular to the
//! ray. Near a concave corner that accepts oblique rays at their own range,
//! which fills the corner lines of the wall-following maps; the exact model
//! returns the corner's retro-reflection there, or nothing. This module
//! ports that model, step by step:
//!
//! - **The world raster** ([`WallRaster`]): cells of
//!   [`RasterSensor::cell_size`] (1 cm) covering exactly the world's
//!   bounds, so a room is `draw_room4`'s 360 x 210 array. A cell is wall when
//!   its centre lies in one of the world's solid blocks (the rooms' 3 cm
//!   walls, pixel for pixel), or when a reflecting segment passes through it
//!   (thin surfaces of user worlds and of the examples, one cell wide, every
//!   cell the segment crosses, so the line is 4-connected and no ray slips
//!   through it). Segments that lie on the solids' boundaries (the rooms'
//!   faces) are the solids' own edges and add nothing.
//! - **Transducer cells.** The pair's centre is the cell that contains the
//!   pose; transducer a is `(col - fix(h sin b), row + fix(h cos b))` and b
//!   `(col + fix(h sin b), row - fix(h cos b))`, `h` half the separation in
//!   cells (4.5), exactly `sonarPut5`'s `x_son1`, `y_son1`, `x_son2`,
//!   `y_son2` with the picture's row axis turned up. So the transducers are
//!   8 to 9 cm apart depending on the bearing, as in the thesis. Echoes carry
//!   these cells' centres as transmitter and receiver, and the pair's cell
//!   centre as its position.
//! - **Rays** (`p_line2`, missing from the appendix): from each transducer,
//!   at `b - theta0 + i * ray_step` for every `i` with the angle within
//!   `b + theta0` (MATLAB's `ang0:step:ang1`; 44 rays at 0.01 rad), stepping
//!   `k = 1, 2, ...` cells along the ray to the cell
//!   `(col + fix(k cos), row + fix(k sin))`, and stopping at the first wall
//!   cell. A ray that meets no wall within the record's reach has no hit.
//!   Cells outside the raster are free, so poses outside the world's bounds
//!   still see it.
//! - **`isPerp2`** for aa and bb: the hit is accepted when the cells
//!   `hit +- fix(tol (cos, sin)(ray + pi/2))`, `tol` =
//!   [`RasterSensor::perpendicular_tolerance`] (10), clamped to the raster as
//!   MATLAB's `median([1, v, X])` does, are both wall. The path is twice the
//!   distance between the transducer's and the hit's cell centres.
//! - **`doesSee`** for ab and ba, over every ray's hit of the transmitter
//!   (accepted by `isPerp2` or not, as `son1scan` holds them all): the same
//!   test with [`RasterSensor::crosstalk_tolerance`] (7) along the
//!   perpendicular of the bisector of the directions from the two
//!   transducers to the hit. The code averages the two `atan2` angles; the
//!   bisector here is taken with the difference wrapped, which differs from
//!   the average only by pi when the two straddle +-pi, and the test is
//!   symmetric under that. The path is the sum of the two legs.
//! - **The offsets' sign.** The printed code adds the row offset with the
//!   wrong sign on the picture's row axis (y down), which mirrors the test
//!   for oblique rays and removes the corner echoes the text discusses. Here
//!   the true perpendicular in the world frame is used;
//!   [`RasterSensor::mirrored_rows`] copies the slip.
//! - **First echo.** Every accepted ray is one candidate echo through the
//!   exact model's `pulser` chain ([`crate::sonar::thresholded_path`], with
//!   Appendix A's amplitude at the ray's angle off the line of sight, the
//!   firing's own random stream, one independent noisy record per ray as
//!   `pulser` is called once per ray), and the registered path is the
//!   smallest thresholded path, `min(mDist)`. Two choices where the code is
//!   odd: a ray whose record holds no detection (`pulser` returns 0) is
//!   left out, rather than making `min` zero and voiding the firing (it never
//!   happens in the rooms, where every echo is strong); and r_bb is measured
//!   from transducer b (the code's slip measures it from a). As in
//!   `sonarPut5`, a crosstalk path not longer than the two transducers'
//!   distance is discarded.
//!
//! The planners are not affected: their range is geometric in both models
//! (see [`crate::sonar::planner_range`]).
//!
//! `sonarPut5` also draws the arcs, and its drawing has a quirk that matters
//! as much as the rays: every plotted point is clamped to the room's last
//! column and bottom row (`median([X+250, x, 1])` in a picture `X+500`
//! wide). Drawing belongs to the processors, so it is not here: a log made
//! with this model carries [`arcmap_core::SensorModel::Thesis`], and
//! `arcmap_core::process::Params::for_scenario` then draws its arcs with
//! that clamp and runs the thesis's ATM variant, so that processing the log
//! gives the thesis's maps (docs/reproduction.md measures what each part
//! does).
//!
//! ```
//! use arcmap_core::{Firing, PairPose, Point2, RasterSensor, SensorModel, SensorParams};
//! use arcmap_sim::{rooms::room, thesis_sonar};
//! let world = room(1);
//! let sensor = SensorParams { model: SensorModel::Thesis(RasterSensor::default()), ..Default::default() };
//! // The pair about 60 cm from the left wall's face, facing it.
//! let pose = PairPose { id: 0, position: Point2::new(0.63, 1.0), bearing: std::f64::consts::PI, time: 0.0 };
//! let echoes = thesis_sonar::fire_all(&world, &sensor, &RasterSensor::default(), &[pose], 1).unwrap();
//! let aa = echoes.iter().find(|e| e.firing == Firing::Aa).unwrap();
//! // From the transducer's cell centre (x = 0.635 m) to the first wall
//! // pixel's (0.025 m, half a cell behind the face): 61 cm, biased long by
//! // the thresholding's few millimetres.
//! assert!(aa.range() > 0.61 && aa.range() < 0.618);
//! ```

use crate::segment_index::walk_cells;
use crate::sonar::{
    bistatic_amplitude, firing_rng, monostatic_amplitude, thresholded_path, Reflection,
};
use crate::SimError;
use arcmap_core::budget::MemoryBudget;
use arcmap_core::geometry::wrap_angle;
use arcmap_core::{Echo, Firing, PairPose, Point2, RasterSensor, SensorParams, World};
use rayon::prelude::*;

/// The largest world raster built, in cells (one bit each: 512 MiB).
pub const MAX_RASTER_CELLS: u64 = 1 << 32;
/// The most rays cast across the beam from one transducer.
pub const MAX_RAYS: usize = 100_000;
/// The most cells a ray steps (its reach over the cell size).
pub const MAX_RAY_STEPS: i64 = 10_000_000;
/// The largest `isPerp2` / `doesSee` tolerance, in cells.
pub const MAX_TOLERANCE: u32 = 100_000;

/// Tolerance for "lies on a solid's boundary", metres.
const ON_EPS: f64 = 1e-9;

/// The world on the thesis's raster: one bit per cell, row 0 at the bottom
/// (y up), covering the world's bounds exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct WallRaster {
    origin: Point2,
    cell: f64,
    cols: i64,
    rows: i64,
    bits: Vec<u64>,
}

impl WallRaster {
    /// Rasterizes `world` with cells of `cell` metres (see the module docs):
    /// solids by their cells' centres, segments not on a solid's boundary by
    /// every cell they cross. Refuses a raster of more than
    /// [`MAX_RASTER_CELLS`], or one whose [`WallRaster::bytes`] exceed the
    /// process-wide memory budget ([`MemoryBudget::current`]).
    pub fn new(world: &World, cell: f64) -> Result<WallRaster, SimError> {
        WallRaster::within(world, cell, MemoryBudget::current())
    }

    /// The bytes of the raster of a `cols` x `rows` cell world: one bit a
    /// cell, in 64-bit words.
    pub fn bytes(cols: u64, rows: u64) -> u64 {
        cols.saturating_mul(rows).div_ceil(64).saturating_mul(8)
    }

    /// [`WallRaster::new`] under an explicit memory budget, checked before
    /// the raster is allocated.
    pub fn within(world: &World, cell: f64, budget: MemoryBudget) -> Result<WallRaster, SimError> {
        let b = &world.bounds;
        if !(cell.is_finite() && cell > 0.0) {
            return Err(SimError::InvalidSensor(format!(
                "raster cell_size must be a positive finite number, got {cell:?}"
            )));
        }
        // Bounds that are whole cells (every built-in world's) must not gain
        // a cell from rounding.
        let cols = (b.width() / cell - 1e-6).ceil().max(1.0);
        let rows = (b.height() / cell - 1e-6).ceil().max(1.0);
        if !(cols.is_finite() && rows.is_finite()) || cols * rows > MAX_RASTER_CELLS as f64 {
            return Err(SimError::InvalidWorld(format!(
                "the thesis sensor's raster of the world would be {cols} x {rows} cells of {cell} m, over the limit of {MAX_RASTER_CELLS}"
            )));
        }
        budget.check(
            || {
                format!(
                    "the thesis sensor's raster of world '{}' ({cols} x {rows} cells of {cell} m)",
                    world.name
                )
            },
            WallRaster::bytes(cols as u64, rows as u64),
        )?;
        let (cols, rows) = (cols as i64, rows as i64);
        let words = ((cols * rows) as usize).div_ceil(64);
        let mut raster = WallRaster {
            origin: b.min,
            cell,
            cols,
            rows,
            bits: vec![0; words],
        };
        for s in &world.solids {
            let c0 = raster.first_centre_at_or_after((s.min.x - b.min.x) / cell, cols);
            let c1 = raster.last_centre_at_or_before((s.max.x - b.min.x) / cell, cols);
            let r0 = raster.first_centre_at_or_after((s.min.y - b.min.y) / cell, rows);
            let r1 = raster.last_centre_at_or_before((s.max.y - b.min.y) / cell, rows);
            for r in r0..=r1 {
                for c in c0..=c1 {
                    if s.contains(&raster.centre(c, r)) {
                        raster.set(c, r);
                    }
                }
            }
        }
        for s in &world.segments {
            if !world.solids.is_empty() && on_solid_boundaries(world, s, cell) {
                continue;
            }
            raster.mark_segment(&s.a, &s.b);
        }
        Ok(raster)
    }

    /// Number of columns.
    pub fn cols(&self) -> i64 {
        self.cols
    }

    /// Number of rows.
    pub fn rows(&self) -> i64 {
        self.rows
    }

    /// Whether cell (`col`, `row`) is wall; cells outside the raster are not.
    pub fn is_wall(&self, col: i64, row: i64) -> bool {
        if col < 0 || row < 0 || col >= self.cols || row >= self.rows {
            return false;
        }
        let i = (row * self.cols + col) as usize;
        self.bits[i / 64] >> (i % 64) & 1 == 1
    }

    /// The centre of cell (`col`, `row`), metres.
    pub fn centre(&self, col: i64, row: i64) -> Point2 {
        Point2::new(
            self.origin.x + (col as f64 + 0.5) * self.cell,
            self.origin.y + (row as f64 + 0.5) * self.cell,
        )
    }

    /// The cell that contains `p`, as (col, row) in cell units, possibly
    /// outside the raster; `None` when it lies farther than `margin` cells
    /// from it (or is not finite).
    pub fn cell_of(&self, p: &Point2, margin: i64) -> Option<(i64, i64)> {
        let c = ((p.x - self.origin.x) / self.cell).floor();
        let r = ((p.y - self.origin.y) / self.cell).floor();
        let m = margin as f64;
        let inside = |v: f64, n: i64| v.is_finite() && v >= -m && v < n as f64 + m;
        (inside(c, self.cols) && inside(r, self.rows)).then_some((c as i64, r as i64))
    }

    fn set(&mut self, col: i64, row: i64) {
        if col >= 0 && row >= 0 && col < self.cols && row < self.rows {
            let i = (row * self.cols + col) as usize;
            self.bits[i / 64] |= 1 << (i % 64);
        }
    }

    /// First cell index whose centre (`i + 0.5`) is at or after `v`.
    fn first_centre_at_or_after(&self, v: f64, n: i64) -> i64 {
        ((v - 0.5).ceil().max(0.0) as i64).min(n)
    }

    /// Last cell index whose centre is at or before `v`.
    fn last_centre_at_or_before(&self, v: f64, n: i64) -> i64 {
        (v - 0.5).floor().min(n as f64 - 1.0).max(-1.0) as i64
    }

    /// Marks every cell the segment from `a` to `b` crosses (Amanatides and
    /// Woo's traversal), after clipping it to the raster.
    fn mark_segment(&mut self, a: &Point2, b: &Point2) {
        let to_cells = |p: &Point2| {
            (
                (p.x - self.origin.x) / self.cell,
                (p.y - self.origin.y) / self.cell,
            )
        };
        let (from, to) = (to_cells(a), to_cells(b));
        let mut cells = Vec::new();
        walk_cells(from, to, self.cols as usize, self.rows as usize, |c, r| {
            cells.push((c as i64, r as i64));
            false
        });
        for (c, r) in cells {
            self.set(c, r);
        }
    }

    /// The first wall cell on the ray from cell `from` at `angle`, stepping
    /// `k = 1 ..= max_steps` cells with truncated offsets (`p_line2`).
    fn first_wall(&self, from: (i64, i64), angle: f64, max_steps: i64) -> Option<(i64, i64)> {
        let (sin, cos) = angle.sin_cos();
        (1..=max_steps).find_map(|k| {
            let c = from.0 + (k as f64 * cos).trunc() as i64;
            let r = from.1 + (k as f64 * sin).trunc() as i64;
            self.is_wall(c, r).then_some((c, r))
        })
    }

    /// `isPerp2` / `doesSee`: whether the cells `tol` cells either side of
    /// `cell`, perpendicular to `direction`, are both wall, each clamped to
    /// the raster first.
    fn flanked(&self, cell: (i64, i64), direction: f64, tol: u32, mirrored_rows: bool) -> bool {
        let (sin, cos) = (direction + std::f64::consts::FRAC_PI_2).sin_cos();
        let dc = (tol as f64 * cos).trunc() as i64;
        let mut dr = (tol as f64 * sin).trunc() as i64;
        if mirrored_rows {
            dr = -dr;
        }
        let clamp = |c: i64, r: i64| (c.clamp(0, self.cols - 1), r.clamp(0, self.rows - 1));
        let (c1, r1) = clamp(cell.0 + dc, cell.1 + dr);
        let (c2, r2) = clamp(cell.0 - dc, cell.1 - dr);
        self.is_wall(c1, r1) && self.is_wall(c2, r2)
    }
}

/// Whether every point of `s` (sampled every half cell) lies on the closure
/// of some solid of `world`: a face of the solids, not a surface of its own.
fn on_solid_boundaries(world: &World, s: &arcmap_core::Segment, cell: f64) -> bool {
    let n = (s.length() / (cell / 2.0)).ceil().clamp(1.0, 1e6) as usize;
    (0..=n).all(|k| {
        let p = s.a + (s.b - s.a) * (k as f64 / n as f64);
        world.solids.iter().any(|b| {
            p.x >= b.min.x - ON_EPS
                && p.x <= b.max.x + ON_EPS
                && p.y >= b.min.y - ON_EPS
                && p.y <= b.max.y + ON_EPS
        })
    })
}

/// One transducer of a pair on the raster, with its rays' first wall cells.
struct Transducer {
    cell: (i64, i64),
    /// (ray angle, first wall cell) for every ray that met a wall.
    hits: Vec<(f64, (i64, i64))>,
}

/// The model's per-run constants, derived once.
struct Model<'a> {
    raster: WallRaster,
    sensor: &'a SensorParams,
    params: RasterSensor,
    rays: usize,
    max_steps: i64,
}

impl Model<'_> {
    fn transducer(&self, cell: (i64, i64), bearing: f64) -> Transducer {
        let start = bearing - self.sensor.half_beamwidth;
        let hits = (0..self.rays)
            .filter_map(|i| {
                let angle = start + i as f64 * self.params.ray_step;
                self.raster
                    .first_wall(cell, angle, self.max_steps)
                    .map(|hit| (angle, hit))
            })
            .collect();
        Transducer { cell, hits }
    }

    fn distance(&self, p: (i64, i64), q: (i64, i64)) -> f64 {
        (((p.0 - q.0) as f64).hypot((p.1 - q.1) as f64)) * self.params.cell_size
    }

    /// The accepted rays of one firing as candidate reflections.
    fn candidates(
        &self,
        firing: Firing,
        tx: &Transducer,
        rx: &Transducer,
        bearing: f64,
    ) -> Vec<Reflection> {
        let mono = firing.is_monostatic();
        tx.hits
            .iter()
            .filter_map(|&(angle, hit)| {
                let theta1 = wrap_angle(angle - bearing);
                let point = self.raster.centre(hit.0, hit.1);
                if mono {
                    let tol = self.params.perpendicular_tolerance;
                    if !self
                        .raster
                        .flanked(hit, angle, tol, self.params.mirrored_rows)
                    {
                        return None;
                    }
                    let r = self.distance(tx.cell, hit);
                    return Some(Reflection {
                        path_length: 2.0 * r,
                        amplitude: monostatic_amplitude(self.sensor, r, theta1),
                        point,
                        second_point: point,
                        transmit_angle: theta1,
                        receive_angle: theta1,
                    });
                }
                let dir =
                    |from: (i64, i64)| ((hit.1 - from.1) as f64).atan2((hit.0 - from.0) as f64);
                let (a1, a2) = (dir(tx.cell), dir(rx.cell));
                let bisector = a1 + wrap_angle(a2 - a1) / 2.0;
                let tol = self.params.crosstalk_tolerance;
                if !self
                    .raster
                    .flanked(hit, bisector, tol, self.params.mirrored_rows)
                {
                    return None;
                }
                let (r1, r2) = (self.distance(tx.cell, hit), self.distance(rx.cell, hit));
                let theta2 = wrap_angle(a2 - bearing);
                Some(Reflection {
                    path_length: r1 + r2,
                    amplitude: bistatic_amplitude(self.sensor, r1, r2, theta1, theta2),
                    point,
                    second_point: point,
                    transmit_angle: theta1,
                    receive_angle: theta2,
                })
            })
            .collect()
    }

    fn fire_pose(&self, pose: &PairPose, seed: u64) -> Vec<Echo> {
        // A pair farther from the raster than any ray reaches sees nothing.
        let Some(centre) = self.raster.cell_of(&pose.position, self.max_steps + 16) else {
            return Vec::new();
        };
        let h = self.sensor.separation / 2.0 / self.params.cell_size;
        let (sin, cos) = pose.bearing.sin_cos();
        let (dc, dr) = ((h * sin).trunc() as i64, (h * cos).trunc() as i64);
        let a = self.transducer((centre.0 - dc, centre.1 + dr), pose.bearing);
        let b = self.transducer((centre.0 + dc, centre.1 - dr), pose.bearing);
        let cell_centre = |c: (i64, i64)| self.raster.centre(c.0, c.1);
        Firing::ALL
            .iter()
            .filter_map(|&firing| {
                let (tx, rx) = match firing {
                    Firing::Aa => (&a, &a),
                    Firing::Ab => (&a, &b),
                    Firing::Ba => (&b, &a),
                    Firing::Bb => (&b, &b),
                };
                let mut rng = firing_rng(seed, pose.id, firing);
                let path = self
                    .candidates(firing, tx, rx, pose.bearing)
                    .iter()
                    .filter_map(|r| {
                        thresholded_path(std::slice::from_ref(r), self.sensor, &mut rng)
                    })
                    .min_by(f64::total_cmp)?;
                let (transmitter, receiver) = (cell_centre(tx.cell), cell_centre(rx.cell));
                if path <= (receiver - transmitter).norm() {
                    return None;
                }
                Some(Echo {
                    time: pose.time + firing.index() as f64 * self.sensor.firing_interval,
                    pair_id: pose.id,
                    firing,
                    transmitter,
                    receiver,
                    pair_position: cell_centre(centre),
                    bearing: pose.bearing,
                    half_beamwidth: self.sensor.half_beamwidth,
                    path_length: path,
                })
            })
            .collect()
    }
}

/// Checks the raster model's constants: a positive finite cell size and ray
/// step, at most [`MAX_RAYS`] rays per beam and [`MAX_RAY_STEPS`] steps per
/// ray, tolerances up to [`MAX_TOLERANCE`] cells.
pub fn validate(sensor: &SensorParams, params: &RasterSensor) -> Result<(), SimError> {
    for (name, v) in [
        ("cell_size", params.cell_size),
        ("ray_step", params.ray_step),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(SimError::InvalidSensor(format!(
                "thesis model {name} must be a positive finite number, got {v:?}"
            )));
        }
    }
    if ray_count(sensor, params) > MAX_RAYS as f64 {
        return Err(SimError::InvalidSensor(format!(
            "thesis model ray_step {} casts more than {MAX_RAYS} rays across the beam",
            params.ray_step
        )));
    }
    if max_steps(sensor, params) > MAX_RAY_STEPS as f64 {
        return Err(SimError::InvalidSensor(format!(
            "thesis model cell_size {} m makes rays of more than {MAX_RAY_STEPS} cells",
            params.cell_size
        )));
    }
    for (name, v) in [
        ("perpendicular_tolerance", params.perpendicular_tolerance),
        ("crosstalk_tolerance", params.crosstalk_tolerance),
    ] {
        if v > MAX_TOLERANCE {
            return Err(SimError::InvalidSensor(format!(
                "thesis model {name} must be at most {MAX_TOLERANCE} cells, got {v:?}"
            )));
        }
    }
    Ok(())
}

/// Rays across the beam: `ang0:ray_step:ang1`.
fn ray_count(sensor: &SensorParams, params: &RasterSensor) -> f64 {
    (2.0 * sensor.half_beamwidth / params.ray_step * (1.0 + 1e-12)).floor() + 1.0
}

/// Steps a ray needs to reach every cell whose echo can still be recorded:
/// half the record's path, plus slack for the truncated offsets (a cell at
/// step `k` lies at least `k - sqrt 2` cells away).
fn max_steps(sensor: &SensorParams, params: &RasterSensor) -> f64 {
    (sensor.reach() / params.cell_size).ceil() + 2.0
}

/// Fires the pair (aa, ab, ba, bb) at every pose of `poses` in `world` with
/// the raster model `params`, in parallel over poses, and returns the
/// registered echoes in pose order and then firing order. Call
/// [`crate::sonar::validate`] on `sensor` first; `params` is checked here.
pub fn fire_all(
    world: &World,
    sensor: &SensorParams,
    params: &RasterSensor,
    poses: &[PairPose],
    seed: u64,
) -> Result<Vec<Echo>, SimError> {
    validate(sensor, params)?;
    let model = Model {
        raster: WallRaster::new(world, params.cell_size)?,
        sensor,
        params: *params,
        rays: ray_count(sensor, params) as usize,
        max_steps: max_steps(sensor, params) as i64,
    };
    let per_pose: Vec<Vec<Echo>> = poses
        .par_iter()
        .map(|pose| model.fire_pose(pose, seed))
        .collect();
    Ok(per_pose.concat())
}
