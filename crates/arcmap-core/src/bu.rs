//! BU: the Bayesian update of an occupancy grid (Elfes and Moravec), thesis
//! section 3.1 and the MATLAB `wall_foll_b_map` / `sonarPut5_d`.
//!
//! Each echo updates the cells of its beam's cone (within the half-beamwidth
//! theta_0 of the line of sight, out to r + r_eps) with
//! - p_O = O_r(sigma) O_a(theta), O_r = 1 - ((sigma - r) / r_eps)^2 on
//!   `[r - r_eps, r + r_eps]`, O_a = 1 - (theta / theta_0)^2;
//! - p_E = E_r(sigma) E_a(theta), E_r = 1 - ((sigma - r_min) / (r - r_eps -
//!   r_min))^2 on `[r_min, r - r_eps]`, E_a = O_a;
//!
//! and each array is updated by `p := p + p_r - p p_r` (the probabilistic
//! OR, `1 - (1 - p)(1 - p_r)`), starting from 0.
//!
//! # Choices where the thesis is vague or its code disagrees
//! - **r_min in E_r.** The code drops it (`1 - (sig/(R-epsi))^2`); the text
//!   keeps it. Default: the text (`r_min` = 5.7 cm); `r_min = 0` gives the
//!   code. It only changes the emptiness array, which is not scored.
//! - **Angular factor for occupancy.** The code uses E_a for p_O; the text's
//!   O_a is the same function, so there is nothing to choose.
//! - **Start value and update rule.** 0 and `p + p_r - p p_r`, as text and
//!   code agree.
//! - **Bearing difference.** The code subtracts the bearing without wrapping,
//!   which drops half the cone of beams looking along +x. Here the angle of a
//!   cell from the line of sight is `atan2(u x d, u . d)` for the unit line
//!   of sight `u` and the offset `d`: wrapped by construction.
//! - **r_eps.** 2 cm (`epsi=2`).
//! - **Bistatic echoes.** `sonarPut5_d` gives BU, for `ab`/`ba`, the pair
//!   centre and the ellipse's semi-minor axis `sqrt((d/2)^2 - 4.5^2)`: the
//!   exact distance from the centre to the ellipse along the line of sight
//!   (which is perpendicular to the pair). Default
//!   ([`BistaticModel::CentreCone`]): as the code, a cone from the pair
//!   centre with that range. [`BistaticModel::Ellipse`] instead measures
//!   sigma as half the path through the cell, `(|P - T| + |P - R|) / 2`,
//!   against the semi-major axis, so the occupied band follows the exact
//!   ellipse; angles are still taken about the pair centre.
//! - **Cell positions.** Cell centres in metres (the code uses integer pixel
//!   coordinates); cells on the cone's edges (`|theta| = theta_0`,
//!   `|sigma - r| = r_eps`) get a factor 0 and are untouched.
//! - **What is scored.** Only the occupancy array ([`occupancy`]), as in the
//!   code; [`emptiness`] gives the other one.
//!
//! # Speed and determinism
//! The cone is visited row by row over only the annulus of radii that can
//! give a non-zero factor (for occupancy `[r - r_eps, r + r_eps]`) and only
//! between the cone's two edges (half-planes through the apex, widened by
//! two cells), with the line of sight's sine and cosine computed once per
//! echo. Every cell visited still passes the per-cell test above, so the
//! culling changes no value (tested against the unculled test over random
//! cones). Rows are split into blocks processed in parallel, each block
//! with its own list of the beams that reach it (a growing
//! [`Mapper`](crate::mapper) splits by tiles instead); within a cell the
//! echoes are applied in input order, so the result is bit-identical with
//! any thread count.
//!
//! Per cell: the radial factor, then the angle, by an inlined Cephes `atan`
//! within two units in the last place of the C library's `atan2` (tested),
//! and products with reciprocals taken once per beam. Against the library
//! `atan2` and per-cell divisions this was 1.6 times fewer instructions for
//! the same cells (callgrind, the 20 k-echo floor) and left the `f32` maps
//! unchanged: the same bits on the 80 k-echo office floor for both arrays,
//! and `reproduce` the same.
//!
//! For half-beamwidths under 0.5 rad (the thesis's 12.5 degrees and any
//! practical sonar) the factors of a run of a row's cells are worked out
//! without branches, the cells outside the cone given a factor of 0 (which
//! leaves a cell's value as it was, bit for bit): the same operations, so
//! the same bits (tested against the cell-by-cell path), and the compiler
//! works two cells at a time, four on a CPU with AVX (detected at run
//! time; AVX has no fused multiply-add, so the bits stay the same). On the
//! 50 m floor at 1.05 M echoes this took p_O from 5.05 s to 3.8 s of CPU
//! and p_E (a twentieth of the echoes) from 2.76 s to 0.95 s of wall time
//! (1.18 s without AVX). The beams are worked out and applied 65,536
//! echoes at a time, so they stay in cache. A narrow beam's runs are
//! gathered across its rows, 64 cells at a time, before their factors are
//! worked out: p_O's thin band is about 3.5 cells a row there (122 M cells
//! on 36 M rows), which a row at a time left mostly to the loop's scalar
//! tail; gathered, BU's method time on that floor went from 1.92-2.03 s
//! to 1.51-1.56 s (`arcmap process -m bu`, three runs each, alternating).
//! Then the rows themselves were most of the time: their spans (two
//! square roots and two divisions a row, 37 M rows for 123 M cells) are
//! now worked out four rows at a time, in AVX where the CPU has it, with
//! the same operations, and clamped as integers: 1.41-1.51 s to 1.07-1.10
//! s, the same bits.
//!
//! p_O visits the thin band around the arc (about 110 cells an echo on the
//! floor); p_E the whole cone (about 4,600), which is why a growing
//! mapper defers p_E to [`Mapper::occupancy_grid`](crate::mapper::Mapper::occupancy_grid),
//! its only reader (docs/large-worlds.md).

use crate::echo::Echo;
use crate::geometry::Point2;
use crate::grid::GridSpec;
use crate::map::Map;
use crate::raster::floor_i64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How a bistatic (crosstalk) echo enters the update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BistaticModel {
    /// A cone from the pair centre with range the semi-minor axis, as
    /// `sonarPut5_d` does (the default).
    CentreCone,
    /// The exact ellipse: sigma is half the path through the cell.
    Ellipse,
    /// Ignore bistatic echoes.
    Skip,
}

/// Parameters of the Bayesian update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BuParams {
    /// Maximum range error r_eps, metres (2 cm, the code's `epsi=2`).
    pub range_error: f64,
    /// Near-field limit r_min of E_r, metres (5.7 cm, the text; 0 gives the
    /// code's E_r).
    pub r_min: f64,
    /// How bistatic echoes are used.
    pub bistatic: BistaticModel,
}

impl Default for BuParams {
    fn default() -> Self {
        BuParams {
            range_error: 0.02,
            r_min: 0.057,
            bistatic: BistaticModel::CentreCone,
        }
    }
}

/// Which of the two probability arrays to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Which {
    Occupied,
    Empty,
}

/// One echo prepared for the update.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Beam {
    /// Apex of the cone (sensor or pair centre), metres.
    apex: Point2,
    /// Unit line of sight.
    cos_b: f64,
    sin_b: f64,
    half_beamwidth: f64,
    /// Range r (CentreCone/monostatic) or semi-major axis (Ellipse), metres.
    range: f64,
    /// Foci for the exact ellipse (`None`: circular range about the apex).
    foci: Option<(Point2, Point2)>,
    /// Radii about the apex that can give a non-zero factor.
    r_lo: f64,
    r_hi: f64,
    /// The cone's bounding box in x, metres.
    x_min: f64,
    x_max: f64,
    /// Rows of the grid it covers (inclusive).
    row0: usize,
    row1: usize,
    /// The cone's two edges, as `(nx, ny / nx)` of their inward normals
    /// `(nx, ny)`: a cell centre at offset `d` from the apex is inside the
    /// cone only if `n . d >= 0` for both (the cone is convex: theta_0 <
    /// pi/2). The ratio is 0 where `|nx|` is too small to bound a row.
    edges: [(f64, f64); 2],
    /// `1 / theta_0`, `1 / r_eps`, and for p_E `1 / (r - r_eps - r_min)`:
    /// taken once a beam, not once a row.
    per_theta0: f64,
    per_eps: f64,
    per_empty: f64,
}

/// The occupancy probabilities p_O after all `echoes`, in `[0, 1]`.
///
/// ```
/// use arcmap_core::{Echo, Firing, GridSpec, Point2};
/// use arcmap_core::bu::{occupancy, BuParams};
/// let s = Point2::new(0.0, 0.0);
/// let echo = Echo {
///     time: 0.0, pair_id: 0, firing: Firing::Aa, transmitter: s, receiver: s,
///     pair_position: s, bearing: 0.0, half_beamwidth: 12.5_f64.to_radians(),
///     path_length: 2.0,
/// };
/// let spec = GridSpec::new(Point2::new(-0.5, -1.5), 0.01, 300, 300).unwrap();
/// let map = occupancy(&[echo], &spec, &BuParams::default());
/// let (c, r) = spec.cell_of(&Point2::new(1.0, 0.001)).unwrap();
/// assert!(map.values()[spec.index(c, r)] > 0.9);
/// ```
pub fn occupancy(echoes: &[Echo], spec: &GridSpec, params: &BuParams) -> Map<f32> {
    update(echoes, spec, params, Which::Occupied)
}

/// The emptiness probabilities p_E after all `echoes`, in `[0, 1]`.
pub fn emptiness(echoes: &[Echo], spec: &GridSpec, params: &BuParams) -> Map<f32> {
    update(echoes, spec, params, Which::Empty)
}

/// The beam of one echo on `spec`, or `None` when it cannot change a cell
/// of `spec` (an invalid echo, a skipped bistatic one, a cone off the grid).
pub(crate) fn beam_of(
    echo: &Echo,
    spec: &GridSpec,
    params: &BuParams,
    which: Which,
) -> Option<Beam> {
    echo.validate().ok()?; // process::prepare names invalid echoes first
    let eps = params.range_error;
    let half_path = echo.path_length / 2.0;
    let (apex, range, foci) = if echo.firing.is_monostatic() || echo.transmitter == echo.receiver {
        (echo.transmitter, half_path, None)
    } else {
        let centre = echo.transmitter + (echo.receiver - echo.transmitter) / 2.0;
        let c = (echo.receiver - echo.transmitter).norm() / 2.0;
        match params.bistatic {
            BistaticModel::Skip => return None,
            BistaticModel::CentreCone => (centre, (half_path * half_path - c * c).sqrt(), None),
            BistaticModel::Ellipse => (centre, half_path, Some((echo.transmitter, echo.receiver))),
        }
    };
    if !(range.is_finite() && range > 0.0) {
        return None;
    }
    let (r_lo, r_hi) = match which {
        Which::Occupied => ((range - eps).max(0.0), range + eps),
        Which::Empty => {
            if range - eps <= params.r_min {
                return None;
            }
            (params.r_min.max(0.0), range - eps)
        }
    };
    // For the ellipse, the band of half-paths [lo, hi] lies within distance
    // [sqrt(lo^2 - c^2), hi] of the centre.
    let (r_lo, r_hi) = match foci {
        Some((t, r)) => {
            let c2 = ((r - t).norm() / 2.0).powi(2);
            ((r_lo * r_lo - c2).max(0.0).sqrt(), r_hi)
        }
        None => (r_lo, r_hi),
    };
    // Bounding box of the annular sector that can give a factor (r_lo to
    // r_hi within the cone): its four corners and the extreme points of the
    // outer circle whose directions lie inside the cone (for theta_0 <
    // pi/2 the inner arc adds nothing), widened by a cell so that rounding
    // in these points cannot cut a cell the exact test would keep. For
    // occupancy this is the thin band around the arc, not the whole cone.
    let theta0 = echo.half_beamwidth;
    let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut grow = |angle: f64, radius: f64| {
        let (s, c) = angle.sin_cos();
        let p = Point2::new(apex.x + radius * c, apex.y + radius * s);
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    };
    for radius in [r_lo, r_hi] {
        grow(echo.bearing - theta0, radius);
        grow(echo.bearing + theta0, radius);
    }
    for k in 0..4 {
        let axis = k as f64 * std::f64::consts::FRAC_PI_2;
        if crate::geometry::wrap_angle(axis - echo.bearing).abs() < theta0 {
            grow(axis, r_hi);
        }
    }
    let pad = spec.resolution;
    let (lo, hi) = (
        Point2::new(lo.x - pad, lo.y - pad),
        Point2::new(hi.x + pad, hi.y + pad),
    );
    let ext = spec.extent();
    if hi.y < ext.min.y || lo.y > ext.max.y || hi.x < ext.min.x || lo.x > ext.max.x {
        return None;
    }
    let row0 = spec.clamped_cell(&Point2::new(apex.x, lo.y)).1;
    let row1 = spec.clamped_cell(&Point2::new(apex.x, hi.y)).1;
    let (sin_b, cos_b) = echo.bearing.sin_cos();
    let (sr, cr) = (echo.bearing - theta0).sin_cos();
    let (sl, cl) = (echo.bearing + theta0).sin_cos();
    let edge = |nx: f64, ny: f64| (nx, if nx.abs() > EDGE_MIN { ny / nx } else { 0.0 });
    Some(Beam {
        edges: [edge(-sr, cr), edge(sl, -cl)],
        per_theta0: 1.0 / theta0,
        per_eps: 1.0 / eps,
        per_empty: 1.0 / (range - eps - params.r_min),
        apex,
        cos_b,
        sin_b,
        half_beamwidth: echo.half_beamwidth,
        range,
        foci,
        r_lo,
        r_hi,
        x_min: lo.x,
        x_max: hi.x,
        row0,
        row1,
    })
}

/// Rows per parallel block: large enough to amortise the per-block scan of
/// the beams, small enough to balance two to many threads (8, 16, 32 and
/// 64 were within noise of each other at 1 M echoes: 1.41-1.59 s of method
/// time for 16, 1.50-1.54 s for 32, 1.53-1.63 s for 64).
const ROW_BLOCK: usize = 16;

/// Echoes whose beams are worked out and applied at a time: the beams of
/// a million echoes (some 190 MB) were a tenth of p_O's time in page
/// faults alone; a batch's stay in cache. Batches are applied in input
/// order, so every cell sees the same sequence of updates.
const BEAM_BATCH: usize = 1 << 16;

fn update(echoes: &[Echo], spec: &GridSpec, params: &BuParams, which: Which) -> Map<f32> {
    let mut values = vec![0.0f64; spec.len()];
    let mut beams: Vec<Beam> = Vec::with_capacity(BEAM_BATCH.min(echoes.len()));
    for batch in echoes.chunks(BEAM_BATCH) {
        beams.clear();
        beams.par_extend(
            batch
                .par_iter()
                .filter_map(|e| beam_of(e, spec, params, which)),
        );
        apply_beams(&mut values, &beams, spec, params, which);
    }
    Map {
        spec: *spec,
        values: values.par_iter().map(|&v| v as f32).collect(),
    }
}

/// Applies `beams` in order to `values` (one per cell of `spec`), in
/// parallel over blocks of rows; within a cell the beams are applied in
/// input order, so the result equals applying them one by one.
pub(crate) fn apply_beams(
    values: &mut [f64],
    beams: &[Beam],
    spec: &GridSpec,
    params: &BuParams,
    which: Which,
) {
    let width = spec.width;
    let all_cols = (0, width - 1);
    // Each block's beams, in input order: scanning every beam per block
    // was a quarter of the time at 80 k echoes (a cache miss per beam).
    let blocks = spec.height.div_ceil(ROW_BLOCK);
    let mut lists: Vec<Vec<u32>> = vec![Vec::new(); blocks];
    for (i, beam) in beams.iter().enumerate() {
        for list in &mut lists[beam.row0 / ROW_BLOCK..=beam.row1 / ROW_BLOCK] {
            list.push(i as u32);
        }
    }
    values
        .par_chunks_mut(width * ROW_BLOCK)
        .zip(lists.par_iter())
        .enumerate()
        .for_each(|(block, (chunk, list))| {
            let first_row = block * ROW_BLOCK;
            let rows = chunk.len() / width;
            let last_row = first_row + rows - 1;
            let mut cells = CellBatch::new();
            for beam in list.iter().map(|&i| &beams[i as usize]) {
                let rows = (beam.row0.max(first_row), beam.row1.min(last_row));
                let cone = Cone::new(beam, spec, params, which);
                beam_cells(cone, rows, all_cols, &mut cells, |row, col, qs| {
                    let at = (row - first_row) * width + col;
                    combine_run(&mut chunk[at..at + qs.len()], qs)
                });
            }
        });
}

/// The update rule `p := p + q - p q` (the probabilistic OR).
#[inline]
pub(crate) fn combine(p: &mut f64, q: f64) {
    *p = *p + q - *p * q;
}

/// [`combine`] cell by cell; a factor of `0.0` leaves `p` (in `[0, 1]`)
/// as it was, bit for bit.
#[inline]
pub(crate) fn combine_run(ps: &mut [f64], qs: &[f64]) {
    for (p, &q) in ps.iter_mut().zip(qs) {
        combine(p, q);
    }
}

impl Beam {
    /// The cells of `spec` the beam may change, `(col0, row0, col1, row1)`
    /// inclusive: its bounding box, clamped to the grid.
    pub(crate) fn cell_box(&self, spec: &GridSpec) -> (usize, usize, usize, usize) {
        let c0 = spec.clamped_cell(&Point2::new(self.x_min, self.apex.y)).0;
        let c1 = spec.clamped_cell(&Point2::new(self.x_max, self.apex.y)).0;
        (c0, self.row0, c1, self.row1)
    }
}

/// Applies one beam to every cell of `spec` it changes: `apply(col, row,
/// q)` with the factor `q > 0` of each cell of the cone, row by row.
pub(crate) fn beam_factors(
    beam: &Beam,
    spec: &GridSpec,
    params: &BuParams,
    which: Which,
    cells: &mut CellBatch,
    mut apply: impl FnMut(usize, usize, f64),
) {
    let all_cols = (0, spec.width - 1);
    let rows = (beam.row0, beam.row1);
    let cone = Cone::new(beam, spec, params, which);
    beam_cells(cone, rows, all_cols, cells, |row, col, qs| {
        for (k, &q) in qs.iter().enumerate() {
            if q > 0.0 {
                apply(col + k, row, q)
            }
        }
    });
}

/// Applies one beam to the square window of `size` x `size` cells of
/// `spec` whose first cell is `first` (column, row): `apply(k, factors)`
/// for each run of cells of a row that holds a cell it changes, `k` the
/// row-major index within the window of the run's first cell and
/// `factors` its cells' factors, `0.0` for those it leaves (which
/// [`combine_run`] leaves as they were, bit for bit), row by row. The
/// factors are those of the whole grid's update bit for bit (same cell
/// centres, same formulas).
#[allow(clippy::too_many_arguments)] // the window is `first` and `size`
pub(crate) fn window_factors(
    beam: &Beam,
    spec: &GridSpec,
    params: &BuParams,
    which: Which,
    first: (usize, usize),
    size: usize,
    cells: &mut CellBatch,
    mut apply: impl FnMut(usize, &[f64]),
) {
    let rows = (beam.row0.max(first.1), beam.row1.min(first.1 + size - 1));
    let cols = (first.0, first.0 + size - 1);
    let cone = Cone::new(beam, spec, params, which);
    beam_cells(cone, rows, cols, cells, |row, col, qs| {
        if qs.iter().any(|&q| q > 0.0) {
            apply((row - first.1) * size + col - first.0, qs)
        }
    });
}

/// Below this |n_x| a cone edge is nearly parallel to a row and bounds the
/// row's columns too loosely to be worth using (the exact test remains).
const EDGE_MIN: f64 = 0.05;

/// Calls `apply(row, col, factors)` for runs of cells of the beam's rows
/// `rows.0..=rows.1` (inclusive) within the columns `cols` (inclusive)
/// that the beam may change: `factors[k]` is the factor of cell `col + k`
/// of `row`, `0.0` where the cell is outside the cone (the update rule
/// leaves a cell unchanged by a factor of 0, bit for bit), rows in order
/// and each row's cells in column order, each cell at most once.
///
/// A narrow beam's runs are gathered in `cells` across rows and their
/// factors worked out together: the thin band of p_O gives about 3.5
/// cells a row on the office floor, which a row at a time left to the
/// scalar tail of a four-wide loop. Each cell's factor is the same
/// operations on the same values either way, so the same bits.
#[inline]
fn beam_cells(
    cone: Cone<'_>,
    rows: (usize, usize),
    cols: (usize, usize),
    cells: &mut CellBatch,
    mut apply: impl FnMut(usize, usize, &[f64]),
) {
    let Cone {
        beam,
        spec,
        params,
        which,
    } = cone;
    let Some(narrow) = NarrowFactors::new(beam, spec, params, which) else {
        rows_spans(rows, beam, spec, cols, |row, dy, c0, c1| {
            let factors = RowFactors::new(beam, spec, params, which, dy);
            let mut out = [0.0f64; SPAN];
            let mut col = c0;
            while col <= c1 {
                let out = &mut out[..(c1 + 1 - col).min(SPAN)];
                for (k, q) in out.iter_mut().enumerate() {
                    *q = factors.cell(col + k);
                }
                apply(row, col, out);
                col += out.len();
            }
        });
        return;
    };
    cells.clear();
    rows_spans(rows, beam, spec, cols, |row, dy, c0, c1| {
        let mut col = c0;
        while col <= c1 {
            if cells.is_full() {
                cells.flush(&narrow, &mut apply);
            }
            col += cells.push(row, col, c1 + 1 - col, dy);
        }
    });
    cells.flush(&narrow, &mut apply);
}

/// A beam with what its factors depend on: the grid, the update's
/// parameters and the array they are for.
#[derive(Clone, Copy)]
struct Cone<'a> {
    beam: &'a Beam,
    spec: &'a GridSpec,
    params: &'a BuParams,
    which: Which,
}

impl<'a> Cone<'a> {
    fn new(beam: &'a Beam, spec: &'a GridSpec, params: &'a BuParams, which: Which) -> Self {
        Cone {
            beam,
            spec,
            params,
            which,
        }
    }
}

/// [`rows_spans`] for one row, `span(dy, c0, c1)`, with branches and one
/// row at a time: the reference the tests compare it with.
#[cfg(test)]
fn row_spans(
    row: usize,
    beam: &Beam,
    spec: &GridSpec,
    cols: (usize, usize),
    mut span: impl FnMut(f64, usize, usize),
) {
    let res = spec.resolution;
    // Through `i64`, the same value (rows lie far below 2^53) in one
    // instruction where `usize` to `f64` takes a handful.
    let y = spec.origin.y + (row as i64 as f64 + 0.5) * res;
    let dy = y - beam.apex.y;
    let outer2 = beam.r_hi * beam.r_hi - dy * dy;
    if outer2 < 0.0 {
        return;
    }
    let outer = outer2.sqrt();
    let inner2 = beam.r_lo * beam.r_lo - dy * dy;
    let inner = if inner2 > 0.0 { inner2.sqrt() } else { 0.0 };
    // The cone's edges bound dx on this row: n . (dx, dy) >= 0.
    let margin = 2.0 * res;
    let (mut x_lo, mut x_hi) = (beam.x_min, beam.x_max);
    // (A product with the ratio rounds differently from `ny * dy / nx`, by
    // far less than the margin.)
    for &(nx, ratio) in &beam.edges {
        if nx > EDGE_MIN {
            x_lo = x_lo.max(beam.apex.x - ratio * dy - margin);
        } else if nx < -EDGE_MIN {
            x_hi = x_hi.min(beam.apex.x - ratio * dy + margin);
        }
    }
    if x_hi < x_lo {
        return;
    }
    // The annulus meets this row in [-outer, -inner] and [inner, outer]
    // (one interval when inner is 0); cells whose centres lie there.
    let to_col = |x: f64| (x - spec.origin.x) / res - 0.5;
    let (min_col, max_col) = (cols.0 as i64, cols.1 as i64);
    let mut spans = [(0.0f64, 0.0f64); 2];
    let n = if inner == 0.0 {
        spans[0] = (beam.apex.x - outer, beam.apex.x + outer);
        1
    } else {
        spans[0] = (beam.apex.x - outer, beam.apex.x - inner);
        spans[1] = (beam.apex.x + inner, beam.apex.x + outer);
        2
    };
    for &(x0, x1) in &spans[..n] {
        let (x0, x1) = (x0.max(x_lo), x1.min(x_hi));
        // Ending a cell or more before it starts, the span has no column
        // whatever the rounding of the two below (their values differ by
        // more than one): the narrow cone leaves one of the annulus's two
        // spans so on most rows, and its columns cost two divisions.
        if x1 < x0 - res {
            continue;
        }
        // raster's `floor` without a libm call (4 % of BU's time); it
        // saturates far beyond the grid, which the clamps absorb. Clamped
        // as integers: the columns the clamps in `f64` gave (the bounds are
        // exact there), without the saturating `f64` to `usize` casts,
        // which were a fifth of a row's instructions.
        let c0 = floor_i64(-to_col(x0)).saturating_neg().max(min_col);
        let c1 = floor_i64(to_col(x1)).min(max_col);
        if c1 < c0 {
            continue;
        }
        span(dy, c0 as usize, c1 as usize);
    }
}

/// Rows whose spans [`rows_spans`] works out at a time.
const ROW_LANES: usize = 4;

/// What [`rows_spans`] works out for [`ROW_LANES`] rows side by side:
/// each row's `dy`, and for each of its (up to) two spans the column
/// coordinates of its ends (`(x - origin) / res - 0.5`) and whether it may
/// hold a column at all.
struct LaneSpans {
    dy: [f64; ROW_LANES],
    from: [[f64; ROW_LANES]; 2],
    to: [[f64; ROW_LANES]; 2],
    open: [[bool; ROW_LANES]; 2],
}

/// Calls `span(row, dy, c0, c1)` for the runs of columns `c0..=c1` of the
/// rows `rows.0..=rows.1` (inclusive), within `cols` (inclusive), that the
/// beam may change (at most two a row, in column order, disjoint), rows
/// in order; `dy` is the row's cell centres' offset from the apex.
///
/// The columns are those in the annulus of radii that can give a non-zero
/// factor, in the cone's bounding box, and within two cells of the cone's
/// two edges (half-planes through the apex); every cell tried still passes
/// the exact `atan2` test, so the culling only skips cells that test would
/// reject: a skipped centre lies at least `0.1` cell outside an edge, an
/// angle far beyond rounding.
///
/// The floating-point part of each row (its
/// offset, the annulus's square roots, the edges' bounds and the spans'
/// ends in columns) is worked out [`ROW_LANES`] rows at a time, in AVX
/// where the CPU has it, with the same IEEE operations in the same order
/// as one row at a time; only the integer columns are then taken row by
/// row.
/// The same spans, bit for bit (tested): a row's scalar chain of two
/// square roots and two divisions was most of p_O's time on a floor,
/// where its thin band holds 3.3 cells a row.
#[inline]
fn rows_spans(
    rows: (usize, usize),
    beam: &Beam,
    spec: &GridSpec,
    cols: (usize, usize),
    mut span: impl FnMut(usize, f64, usize, usize),
) {
    let (min_col, max_col) = (cols.0 as i64, cols.1 as i64);
    let mut lanes = LaneSpans {
        dy: [0.0; ROW_LANES],
        from: [[0.0; ROW_LANES]; 2],
        to: [[0.0; ROW_LANES]; 2],
        open: [[false; ROW_LANES]; 2],
    };
    let mut first = rows.0;
    while first <= rows.1 {
        lane_spans(beam, spec, first, &mut lanes);
        for k in 0..ROW_LANES.min(rows.1 + 1 - first) {
            for s in 0..2 {
                if !lanes.open[s][k] {
                    continue;
                }
                // As in `row_spans`.
                let c0 = floor_i64(-lanes.from[s][k]).saturating_neg().max(min_col);
                let c1 = floor_i64(lanes.to[s][k]).min(max_col);
                if c1 >= c0 {
                    span(first + k, lanes.dy[k], c0 as usize, c1 as usize);
                }
            }
        }
        first += ROW_LANES;
    }
}

/// [`lane_spans_plain`], in AVX where the CPU has it.
#[inline]
fn lane_spans(beam: &Beam, spec: &GridSpec, first: usize, out: &mut LaneSpans) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        unsafe { lane_spans_avx(beam, spec, first, out) };
        return;
    }
    lane_spans_plain(beam, spec, first, out);
}

/// [`lane_spans_plain`] compiled for AVX: four rows at a time, the same
/// IEEE operations (AVX has no fused multiply-add), so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn lane_spans_avx(beam: &Beam, spec: &GridSpec, first: usize, out: &mut LaneSpans) {
    lane_spans_plain(beam, spec, first, out);
}

/// The floating-point part of [`rows_spans`] for the rows `first..first +
/// ROW_LANES`, without branches: a row outside the annulus, or whose
/// edges leave nothing, has no open span; a beam's edges that bound no
/// side bound it by an infinity, which changes no maximum or minimum.
#[inline(always)]
// The negated comparisons keep `row_spans`'s early returns' sense (where a
// value were NaN, the row would go on).
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn lane_spans_plain(beam: &Beam, spec: &GridSpec, first: usize, out: &mut LaneSpans) {
    let res = spec.resolution;
    let (origin_x, origin_y) = (spec.origin.x, spec.origin.y);
    let (apex_x, apex_y) = (beam.apex.x, beam.apex.y);
    let (r_hi, r_lo) = (beam.r_hi, beam.r_lo);
    let (x_min, x_max) = (beam.x_min, beam.x_max);
    let margin = 2.0 * res;
    let bounds = beam
        .edges
        .map(|(nx, ratio)| (nx > EDGE_MIN, nx < -EDGE_MIN, ratio));
    // `(first + k) as f64` exactly, for rows far below 2^53.
    let first = first as i64 as f64;
    for k in 0..ROW_LANES {
        let dy = origin_y + (first + k as f64 + 0.5) * res - apex_y;
        let outer2 = r_hi * r_hi - dy * dy;
        let outer = outer2.sqrt();
        let inner2 = r_lo * r_lo - dy * dy;
        let two = inner2 > 0.0;
        let inner = if two { inner2.sqrt() } else { 0.0 };
        let (mut x_lo, mut x_hi) = (x_min, x_max);
        for &(lo, hi, ratio) in &bounds {
            let lo_bound = if lo {
                apex_x - ratio * dy - margin
            } else {
                f64::NEG_INFINITY
            };
            let hi_bound = if hi {
                apex_x - ratio * dy + margin
            } else {
                f64::INFINITY
            };
            x_lo = x_lo.max(lo_bound);
            x_hi = x_hi.min(hi_bound);
        }
        let row_open = !(outer2 < 0.0) && !(x_hi < x_lo);
        let spans = [
            (
                apex_x - outer,
                if two { apex_x - inner } else { apex_x + outer },
                true,
            ),
            (apex_x + inner, apex_x + outer, two),
        ];
        for (s, &(x0, x1, exists)) in spans.iter().enumerate() {
            let (x0, x1) = (x0.max(x_lo), x1.min(x_hi));
            out.from[s][k] = (x0 - origin_x) / res - 0.5;
            out.to[s][k] = (x1 - origin_x) / res - 0.5;
            out.open[s][k] = row_open && exists && !(x1 < x0 - res);
        }
        out.dy[k] = dy;
    }
}

/// Cells of the cell-by-cell path worked out at a time: a run of one row.
const SPAN: usize = 32;

/// Cells of a narrow beam gathered before their factors are worked out.
const BATCH: usize = 64;

/// `0.0, 1.0, ...`: the offsets of a batch's cells from a run's first
/// column, as `f64`.
const OFFSETS: [f64; BATCH] = {
    let mut k = [0.0; BATCH];
    let mut i = 0;
    while i < BATCH {
        k[i] = i as f64;
        i += 1;
    }
    k
};

/// Scratch for [`beam_cells`]: a narrow beam's runs of cells, gathered
/// across rows (each cell's column as `f64` and its row's offset `dy`, the
/// inputs of its factor), so that [`NarrowFactors::fill`] works on whole
/// groups of four cells. Made once and reused for many beams: it is
/// 2.5 KB.
pub(crate) struct CellBatch {
    cols: [f64; BATCH],
    dys: [f64; BATCH],
    factors: [f64; BATCH],
    /// `(row, first column, cells)` of each run, in order.
    runs: [(usize, usize, usize); BATCH],
    cells: usize,
    n_runs: usize,
}

impl CellBatch {
    pub(crate) fn new() -> Self {
        CellBatch {
            cols: [0.0; BATCH],
            dys: [0.0; BATCH],
            factors: [0.0; BATCH],
            runs: [(0, 0, 0); BATCH],
            cells: 0,
            n_runs: 0,
        }
    }

    fn clear(&mut self) {
        self.cells = 0;
        self.n_runs = 0;
    }

    fn is_full(&self) -> bool {
        self.cells == BATCH
    }

    /// Adds the first cells of the run of `len` (> 0) from `col` on `row`
    /// that fit (at least one, as the batch is not full); returns how many.
    fn push(&mut self, row: usize, col: usize, len: usize, dy: f64) -> usize {
        let take = len.min(BATCH - self.cells);
        // `first + k` is `(col + k) as f64` exactly (integers below 2^53),
        // without an integer conversion a cell: p_E's rows are long.
        let first = col as i64 as f64;
        let at = self.cells..self.cells + take;
        for (c, k) in self.cols[at.clone()].iter_mut().zip(&OFFSETS) {
            *c = first + k;
        }
        self.dys[at].fill(dy);
        self.runs[self.n_runs] = (row, col, take);
        self.n_runs += 1;
        self.cells += take;
        take
    }

    /// Works out the gathered cells' factors, hands each run to `apply`
    /// as [`beam_cells`] does, and empties the batch.
    fn flush(&mut self, narrow: &NarrowFactors, apply: &mut impl FnMut(usize, usize, &[f64])) {
        let n = self.cells;
        narrow.fill(&self.cols[..n], &self.dys[..n], &mut self.factors[..n]);
        let mut at = 0;
        for &(row, col, len) in &self.runs[..self.n_runs] {
            apply(row, col, &self.factors[at..at + len]);
            at += len;
        }
        self.clear();
    }
}

/// Below this half-beamwidth (radians), every cell of the cone has
/// `|across| / along <= tan(theta_0) < 0.66`: the sight angle then only
/// takes the first branch of [`sight_angle`], and a cell past 0.66 is
/// outside the cone whatever its angle, so [`NarrowFactors::fill`] works
/// without branches (which lets the compiler work two or more cells at
/// once). Wider beams, and the exact ellipse, take the cell-by-cell path.
const BRANCH_FREE_MAX_HALF_BEAM: f64 = 0.5;

/// A narrow beam's constants for the branch-free factors of its cells
/// (see [`BRANCH_FREE_MAX_HALF_BEAM`]), copied out of the beam so the
/// loop need not reload them after each store.
struct NarrowFactors {
    origin_x: f64,
    res: f64,
    apex_x: f64,
    cos_b: f64,
    sin_b: f64,
    theta0: f64,
    per_theta0: f64,
    /// The radial factor is `1 - ((sigma - centre) * scale)^2`.
    centre: f64,
    scale: f64,
    /// p_E's band of radii (p_O's is `|u| < 1`).
    lo: f64,
    hi: f64,
    occupied: bool,
}

impl NarrowFactors {
    /// `None` for a beam that takes the cell-by-cell path (a wide beam,
    /// the exact ellipse).
    fn new(beam: &Beam, spec: &GridSpec, params: &BuParams, which: Which) -> Option<Self> {
        let wide = beam.half_beamwidth.is_nan() || beam.half_beamwidth >= BRANCH_FREE_MAX_HALF_BEAM;
        if beam.foci.is_some() || wide {
            return None;
        }
        let (centre, scale, lo, hi) = match which {
            // |sigma - r| < r_eps, as |u| < 1
            Which::Occupied => (beam.range, beam.per_eps, f64::NEG_INFINITY, f64::INFINITY),
            Which::Empty => (
                params.r_min,
                beam.per_empty,
                params.r_min,
                beam.range - params.range_error,
            ),
        };
        Some(NarrowFactors {
            origin_x: spec.origin.x,
            res: spec.resolution,
            apex_x: beam.apex.x,
            cos_b: beam.cos_b,
            sin_b: beam.sin_b,
            theta0: beam.half_beamwidth,
            per_theta0: beam.per_theta0,
            centre,
            scale,
            lo,
            hi,
            occupied: which == Which::Occupied,
        })
    }

    /// The factors of the cells in columns `cols` (as `f64`) of the rows
    /// at offsets `dys`, `0.0` outside the cone.
    #[inline]
    fn fill(&self, cols: &[f64], dys: &[f64], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            unsafe { self.fill_avx(cols, dys, out) };
            return;
        }
        self.fill_plain(cols, dys, out);
    }

    /// [`NarrowFactors::fill_plain`] compiled for AVX: four cells at a
    /// time. The same IEEE operations in the same order (AVX has no fused
    /// multiply-add, and Rust never fuses on its own), so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn fill_avx(&self, cols: &[f64], dys: &[f64], out: &mut [f64]) {
        self.fill_plain(cols, dys, out);
    }

    /// The branch-free factors: [`RowFactors::cell`]'s operations, with
    /// the tests that it returns early on folded into one mask.
    #[inline(always)]
    fn fill_plain(&self, cols: &[f64], dys: &[f64], out: &mut [f64]) {
        let NarrowFactors {
            origin_x,
            res,
            apex_x,
            cos_b,
            sin_b,
            theta0,
            per_theta0,
            centre,
            scale,
            lo,
            hi,
            occupied,
        } = *self;
        for ((q, &col), &dy) in out.iter_mut().zip(cols).zip(dys) {
            let dx = origin_x + (col + 0.5) * res - apex_x;
            let along = dx * cos_b + dy * sin_b;
            let sigma = (dx * dx + dy * dy).sqrt();
            let u = (sigma - centre) * scale;
            let radial = 1.0 - u * u;
            let (inside, theta) = small_sight_angle(cos_b * dy - sin_b * dx, along);
            let t = theta * per_theta0;
            let v = radial * (1.0 - t * t);
            let in_band = if occupied {
                u.abs() < 1.0
            } else {
                sigma >= lo && sigma <= hi
            };
            let keep = along > 0.0 && in_band && inside && theta < theta0 && v > 0.0;
            *q = if keep { v } else { 0.0 };
        }
    }
}

/// What the factors of one row's cells share: the beam's constants and the
/// row's offset from the apex. Reciprocals are taken once a beam: a
/// division per cell each was a third of the cell's time.
struct RowFactors<'a> {
    beam: &'a Beam,
    which: Which,
    origin_x: f64,
    res: f64,
    y: f64,
    dy: f64,
    r_min: f64,
    top: f64,
}

impl<'a> RowFactors<'a> {
    fn new(beam: &'a Beam, spec: &GridSpec, params: &BuParams, which: Which, dy: f64) -> Self {
        let eps = params.range_error;
        let top = beam.range - eps;
        RowFactors {
            beam,
            which,
            origin_x: spec.origin.x,
            res: spec.resolution,
            y: beam.apex.y + dy,
            dy,
            r_min: params.r_min,
            top,
        }
    }

    /// The factor of one cell, `0.0` outside the cone: the rules of the
    /// module docs, cell by cell.
    fn cell(&self, col: usize) -> f64 {
        let beam = self.beam;
        let x = self.origin_x + (col as f64 + 0.5) * self.res;
        let dx = x - beam.apex.x;
        let dy = self.dy;
        let along = dx * beam.cos_b + dy * beam.sin_b;
        if along <= 0.0 {
            return 0.0;
        }
        // The radial factor first: a square root is cheaper than the
        // angle, and the annulus's rounding lets a few cells through.
        let sigma = match beam.foci {
            None => (dx * dx + dy * dy).sqrt(),
            Some((t, r)) => {
                let p = Point2::new(x, self.y);
                ((p - t).norm() + (p - r).norm()) / 2.0
            }
        };
        let radial = match self.which {
            Which::Occupied => {
                let u = (sigma - beam.range) * beam.per_eps;
                if u.abs() >= 1.0 {
                    return 0.0;
                }
                1.0 - u * u
            }
            Which::Empty => {
                if sigma < self.r_min || sigma > self.top {
                    return 0.0;
                }
                let u = (sigma - self.r_min) * beam.per_empty;
                1.0 - u * u
            }
        };
        let across = beam.cos_b * dy - beam.sin_b * dx;
        // Wrapped angle from the line of sight, without a bearing
        // subtraction (the thesis code's unwrapped difference is a bug).
        let theta = sight_angle(across, along);
        if theta.abs() >= beam.half_beamwidth {
            return 0.0;
        }
        let t = theta * beam.per_theta0;
        let q = radial * (1.0 - t * t);
        if q > 0.0 {
            q
        } else {
            0.0
        }
    }
}

/// [`sight_angle`]'s magnitude where `|across| / along <= 0.66` (its first
/// branch, the same operations, so the same bits), and whether that holds.
#[inline(always)]
fn small_sight_angle(across: f64, along: f64) -> (bool, f64) {
    let x = across.abs() / along;
    (x <= ATAN_SMALL, atan_near_zero(x))
}

/// Cephes' rational approximation of `atan(x)` for `|x| <= 0.66`, on
/// which [`sight_angle`] reduces every argument.
#[inline(always)]
fn atan_near_zero(x: f64) -> f64 {
    const P: [f64; 5] = ATAN_P;
    const Q: [f64; 5] = ATAN_Q;
    let z = x * x;
    let p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    x * (z * p / q) + x
}

/// Cephes' `atan` coefficients (see [`sight_angle`]).
const ATAN_P: [f64; 5] = [
    -8.750_608_600_031_904e-1,
    -1.615_753_718_733_365e1,
    -7.500_855_792_314_705e1,
    -1.228_866_684_490_136_2e2,
    -6.485_021_904_942_025e1,
];
const ATAN_Q: [f64; 5] = [
    2.485_846_490_142_306_3e1,
    1.650_270_098_316_988_6e2,
    4.328_810_604_912_903e2,
    4.853_903_996_359_137e2,
    1.945_506_571_482_614e2,
];
/// The end of Cephes' first range, `|x| <= 0.66`.
const ATAN_SMALL: f64 = 0.66;

/// `atan2(across, along)` for `along > 0`: the angle of a cell from the
/// line of sight. Cephes' `atan` (S. L. Moshier; its rational
/// approximations and range reduction at tan(3 pi / 8) and 0.66), inlined:
/// within two units in the last place of the C library's `atan2` (tested),
/// without the call and its error handling (see the module docs, "Speed").
#[inline]
fn sight_angle(across: f64, along: f64) -> f64 {
    const MOREBITS: f64 = 6.123_233_995_736_766e-17;
    const T3P8: f64 = 2.414_213_562_373_095;
    let x = across.abs() / along;
    let (base, x, extra) = if x > T3P8 {
        (std::f64::consts::FRAC_PI_2, -1.0 / x, MOREBITS)
    } else if x > ATAN_SMALL {
        (
            std::f64::consts::FRAC_PI_4,
            (x - 1.0) / (x + 1.0),
            0.5 * MOREBITS,
        )
    } else {
        (0.0, x, 0.0)
    };
    let angle = base + (atan_near_zero(x) + extra);
    if across < 0.0 {
        -angle
    } else {
        angle
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::Firing;
    use crate::geometry::Vector2;

    fn mono(at: (f64, f64), bearing_deg: f64, range: f64) -> Echo {
        let s = Point2::new(at.0, at.1);
        Echo {
            time: 0.0,
            pair_id: 0,
            firing: Firing::Aa,
            transmitter: s,
            receiver: s,
            pair_position: s,
            bearing: bearing_deg.to_radians(),
            half_beamwidth: 12.5_f64.to_radians(),
            path_length: 2.0 * range,
        }
    }

    fn spec() -> GridSpec {
        GridSpec::new(Point2::new(-2.0, -2.0), 0.01, 400, 400).unwrap()
    }

    fn value(map: &Map<f32>, x: f64, y: f64) -> f32 {
        let (c, r) = map.spec.cell_of(&Point2::new(x, y)).unwrap();
        map.values[map.spec.index(c, r)]
    }

    #[test]
    fn values_stay_in_unit_interval() {
        let echoes: Vec<Echo> = (0..200)
            .map(|k| {
                mono(
                    (0.01 * (k % 7) as f64, 0.0),
                    (k * 13) as f64,
                    1.0 + 0.001 * k as f64,
                )
            })
            .collect();
        for map in [
            occupancy(&echoes, &spec(), &BuParams::default()),
            emptiness(&echoes, &spec(), &BuParams::default()),
        ] {
            assert!(map.values.iter().all(|&v| (0.0..=1.0).contains(&v)));
            assert!(map.values.iter().any(|&v| v > 0.99));
        }
    }

    #[test]
    fn measured_range_on_los_is_occupied_and_beyond_is_untouched() {
        let map = occupancy(
            &[mono((0.0, 0.0), 90.0, 1.0)],
            &spec(),
            &BuParams::default(),
        );
        assert!(value(&map, 0.001, 1.001) > 0.9);
        // Beyond r + r_eps and short of r - r_eps: nothing.
        let sp = map.spec;
        for row in 0..sp.height {
            for col in 0..sp.width {
                let c = sp.cell_centre(col, row);
                let d = c.coords.norm();
                if (d - 1.0).abs() >= 0.02 {
                    assert_eq!(map.values[sp.index(col, row)], 0.0, "{c:?}");
                }
            }
        }
        let empty = emptiness(
            &[mono((0.0, 0.0), 90.0, 1.0)],
            &spec(),
            &BuParams::default(),
        );
        assert!(value(&empty, 0.001, 0.5) > 0.5);
        assert_eq!(value(&empty, 0.001, 1.001), 0.0);
        assert_eq!(value(&empty, 0.001, 0.03), 0.0); // inside r_min
    }

    #[test]
    fn cone_respects_half_beamwidth_around_bearing_zero() {
        // Bearing 0: the cone straddles the +x axis, where an unwrapped
        // bearing difference would lose the half below it.
        let map = occupancy(&[mono((0.0, 0.0), 0.0, 1.0)], &spec(), &BuParams::default());
        let half = 12.5_f64.to_radians();
        for deg in [-12.0f64, -6.0, -1.0, 1.0, 6.0, 12.0] {
            let a = deg.to_radians();
            assert!(value(&map, a.cos(), a.sin()) > 0.0, "{deg}");
        }
        for deg in [-14.0f64, 14.0, 180.0] {
            let a = deg.to_radians();
            assert_eq!(value(&map, a.cos(), a.sin()), 0.0, "{deg}");
        }
        // Symmetric about the line of sight.
        let up = value(&map, (half / 2.0).cos(), (half / 2.0).sin());
        let down = value(&map, (half / 2.0).cos(), -(half / 2.0).sin());
        assert!((up - down).abs() < 0.05, "{up} {down}");
    }

    #[test]
    fn bistatic_centre_cone_uses_semi_minor_axis() {
        let t = Point2::new(-0.045, 0.0);
        let r = Point2::new(0.045, 0.0);
        let b = 1.0f64;
        let a = (b * b + 0.045f64 * 0.045).sqrt();
        let echo = Echo {
            time: 0.0,
            pair_id: 0,
            firing: Firing::Ab,
            transmitter: t,
            receiver: r,
            pair_position: Point2::origin(),
            bearing: std::f64::consts::FRAC_PI_2,
            half_beamwidth: 12.5_f64.to_radians(),
            path_length: 2.0 * a,
        };
        for model in [BistaticModel::CentreCone, BistaticModel::Ellipse] {
            let p = BuParams {
                bistatic: model,
                ..BuParams::default()
            };
            let map = occupancy(&[echo], &spec(), &p);
            assert!(value(&map, 0.001, 1.001) > 0.9, "{model:?}");
            assert_eq!(value(&map, 0.001, 1.05), 0.0, "{model:?}");
        }
        let skip = BuParams {
            bistatic: BistaticModel::Skip,
            ..BuParams::default()
        };
        assert_eq!(occupancy(&[echo], &spec(), &skip).count_occupied(), 0);
    }

    #[test]
    fn cone_and_annulus_culling_miss_nothing() {
        // Brute force: every cell against every beam, same formulas.
        let echoes: Vec<Echo> = (0..24)
            .map(|k| {
                mono(
                    (0.05 * (k % 5) as f64, -0.3),
                    (k * 15) as f64,
                    0.4 + 0.03 * k as f64,
                )
            })
            .collect();
        let sp = GridSpec::new(Point2::new(-1.5, -1.5), 0.01, 300, 300).unwrap();
        let params = BuParams::default();
        let fast = occupancy(&echoes, &sp, &params);
        let mut slow = vec![0.0f64; sp.len()];
        for e in &echoes {
            let (sb, cb) = e.bearing.sin_cos();
            for row in 0..sp.height {
                for col in 0..sp.width {
                    let c = sp.cell_centre(col, row);
                    let (dx, dy) = (c.x - e.transmitter.x, c.y - e.transmitter.y);
                    let along = dx * cb + dy * sb;
                    if along <= 0.0 {
                        continue; // behind the apex: |theta| >= 90 degrees
                    }
                    let theta = sight_angle(cb * dy - sb * dx, along);
                    let u = ((dx * dx + dy * dy).sqrt() - e.range()) / params.range_error;
                    if theta.abs() < e.half_beamwidth && u.abs() < 1.0 {
                        let q = (1.0 - u * u) * (1.0 - (theta / e.half_beamwidth).powi(2));
                        let p = &mut slow[sp.index(col, row)];
                        *p = *p + q - *p * q;
                    }
                }
            }
        }
        let slow: Vec<f32> = slow.into_iter().map(|v| v as f32).collect();
        assert!(fast.count_occupied() > 1000);
        assert_eq!(fast.values, slow);
    }

    #[test]
    fn several_rows_at_once_give_each_rows_spans_bit_for_bit() {
        // Random cones (narrow and wide, monostatic and both bistatic
        // models, both arrays) on a grid they may overhang, over random
        // runs of rows (any start, partial lanes, none) and column windows:
        // `rows_spans` gives exactly the spans `row_spans` gives row by
        // row, and the plain lanes are the AVX ones bit for bit.
        let sp = GridSpec::new(Point2::new(-1.5, -1.0), 0.01, 300, 200).unwrap();
        let mut rng = crate::test_rng::Lcg(41);
        let mut next = || rng.unit();
        let (mut spans, mut rows_tried) = (0, 0);
        for k in 0..400 {
            let at = Point2::new(3.0 * next() - 1.5, 2.4 * next() - 1.2);
            let mut e = mono((at.x, at.y), next() * 360.0, 0.03 + 1.5 * next());
            e.half_beamwidth = (1.0 + 60.0 * next()).to_radians();
            if k % 3 == 0 {
                // A pair 9 cm apart about the sensor, along the bearing's normal.
                let n = Vector2::new(-e.bearing.sin(), e.bearing.cos()) * 0.045;
                (e.firing, e.transmitter, e.receiver) = (Firing::Ab, at - n, at + n);
                e.path_length = 2.0 * (0.05 + 1.5 * next());
            }
            let bistatic = [BistaticModel::CentreCone, BistaticModel::Ellipse][k % 2];
            let params = BuParams {
                bistatic,
                ..BuParams::default()
            };
            for which in [Which::Occupied, Which::Empty] {
                let Some(beam) = beam_of(&e, &sp, &params, which) else {
                    continue;
                };
                let first = beam.row0 + (next() * 6.0) as usize;
                let rows = (first, (first + (next() * 12.0) as usize).min(beam.row1));
                let c0 = (next() * 150.0) as usize;
                let cols = if k % 4 == 0 {
                    (0, sp.width - 1)
                } else {
                    (c0, c0 + (next() * 150.0) as usize)
                };
                let mut got = Vec::new();
                rows_spans(rows, &beam, &sp, cols, |row, dy, c0, c1| {
                    got.push((row, dy.to_bits(), c0, c1))
                });
                let mut want = Vec::new();
                for row in rows.0..=rows.1 {
                    rows_tried += 1;
                    row_spans(row, &beam, &sp, cols, |dy, c0, c1| {
                        want.push((row, dy.to_bits(), c0, c1))
                    });
                }
                assert_eq!(got, want, "echo {k} {which:?}");
                spans += got.len();
                let lanes = || LaneSpans {
                    dy: [0.0; ROW_LANES],
                    from: [[0.0; ROW_LANES]; 2],
                    to: [[0.0; ROW_LANES]; 2],
                    open: [[false; ROW_LANES]; 2],
                };
                let (mut fast, mut plain) = (lanes(), lanes());
                lane_spans(&beam, &sp, first, &mut fast);
                lane_spans_plain(&beam, &sp, first, &mut plain);
                let bits = |l: &LaneSpans| {
                    let f = |a: &[[f64; ROW_LANES]; 2]| a.map(|r| r.map(f64::to_bits));
                    (l.dy.map(f64::to_bits), f(&l.from), f(&l.to), l.open)
                };
                assert_eq!(bits(&fast), bits(&plain), "echo {k} {which:?}");
            }
        }
        assert!(
            spans > 1000 && rows_tried > 2000,
            "{spans} spans of {rows_tried} rows"
        );
    }

    #[test]
    fn the_branch_free_factors_are_the_cell_by_cell_ones_bit_for_bit() {
        // Random narrow cones, both arrays: every cell `beam_cells` hands
        // on (gathered across rows in batches, worked out by `fill`, AVX
        // where the CPU has it, and by the plain build of the same loop)
        // against the per-cell rules, which wide beams and the exact
        // ellipse take; and batches of cells from anywhere on the grid
        // (behind the apex, beside the cone, on and off the band).
        let sp = GridSpec::new(Point2::new(-1.5, -1.5), 0.01, 300, 300).unwrap();
        let mut rng = crate::test_rng::Lcg(23);
        let mut next = || rng.unit();
        let mut cells = CellBatch::new();
        let (mut kept, mut handed) = (0, 0);
        for k in 0..200 {
            let at = Point2::new(next() - 0.5, next() - 0.5);
            let mut e = mono((at.x, at.y), next() * 360.0, 0.07 + 1.2 * next());
            e.half_beamwidth = if k % 4 == 0 {
                BRANCH_FREE_MAX_HALF_BEAM * (1.0 - 1e-9)
            } else {
                (2.0 + 20.0 * next()).to_radians()
            };
            let params = BuParams::default();
            for which in [Which::Occupied, Which::Empty] {
                let Some(beam) = beam_of(&e, &sp, &params, which) else {
                    continue;
                };
                let narrow = NarrowFactors::new(&beam, &sp, &params, which).unwrap();
                let dy_of =
                    |row: usize| sp.origin.y + (row as f64 + 0.5) * sp.resolution - beam.apex.y;
                let cell = |col: usize, row: usize| {
                    RowFactors::new(&beam, &sp, &params, which, dy_of(row)).cell(col)
                };
                let all = (0, sp.width - 1);
                let mut runs = Vec::new();
                beam_cells(
                    Cone::new(&beam, &sp, &params, which),
                    (beam.row0, beam.row1),
                    all,
                    &mut cells,
                    |row, col, qs| {
                        runs.push((row, col, qs.len()));
                        for (j, &q) in qs.iter().enumerate() {
                            assert_eq!(
                                q.to_bits(),
                                cell(col + j, row).to_bits(),
                                "echo {k} {which:?}"
                            );
                            handed += 1;
                        }
                    },
                );
                // The runs are the rows' spans, in order, split only where
                // a batch filled up.
                let mut spans = Vec::new();
                for row in beam.row0..=beam.row1 {
                    row_spans(row, &beam, &sp, all, |_, c0, c1| {
                        spans.push((row, c0, c1 + 1 - c0))
                    });
                }
                let mut merged: Vec<(usize, usize, usize)> = Vec::new();
                for (row, col, len) in runs {
                    match merged.last_mut() {
                        Some(last) if last.0 == row && last.1 + last.2 == col => last.2 += len,
                        _ => merged.push((row, col, len)),
                    }
                }
                assert_eq!(merged, spans, "echo {k} {which:?}");
                for _ in 0..8 {
                    let picked: Vec<(usize, usize)> = (0..BATCH)
                        .map(|_| ((next() * 300.0) as usize, (next() * 300.0) as usize))
                        .collect();
                    let cols: Vec<f64> = picked.iter().map(|&(c, _)| c as f64).collect();
                    let dys: Vec<f64> = picked.iter().map(|&(_, r)| dy_of(r)).collect();
                    let (mut fast, mut plain) = ([0.0; BATCH], [0.0; BATCH]);
                    narrow.fill(&cols, &dys, &mut fast);
                    narrow.fill_plain(&cols, &dys, &mut plain);
                    for (j, &(c, r)) in picked.iter().enumerate() {
                        let slow = cell(c, r).to_bits();
                        assert_eq!(fast[j].to_bits(), slow, "echo {k} {which:?}");
                        assert_eq!(plain[j].to_bits(), slow, "echo {k} {which:?}");
                        kept += usize::from(fast[j] > 0.0);
                    }
                }
            }
        }
        assert!(handed > 100_000, "{handed}");
        assert!(kept > 1000, "{kept}");
    }

    /// A cone from `at` at any bearing, 0.1 to 1.3 m long; every third
    /// one (by `k`) a crosstalk echo of a pair 9 cm wide.
    fn random_echo(k: usize, at: Point2, next: &mut impl FnMut() -> f64) -> Echo {
        let bearing = next() * std::f64::consts::TAU;
        let mut e = mono((at.x, at.y), bearing.to_degrees(), 0.1 + 1.2 * next());
        if k.is_multiple_of(3) {
            let half = Vector2::new(-bearing.sin(), bearing.cos()) * 0.045;
            e.firing = Firing::Ab;
            e.transmitter = at - half;
            e.receiver = at + half;
            e.path_length += 0.01;
        }
        e
    }

    #[test]
    fn windows_give_the_whole_grids_update_bit_for_bit() {
        // The growing mapper's path (a beam window by window, a run at a
        // time) against the fixed grid's (row blocks), both arrays, mono-
        // and bistatic echoes, both bistatic models.
        let sp = GridSpec::new(Point2::new(-1.5, -1.5), 0.01, 300, 300).unwrap();
        let size = 60; // five windows a side
        let mut rng = crate::test_rng::Lcg(31);
        let mut next = || rng.unit();
        let echoes: Vec<Echo> = (0..120)
            .map(|k| {
                let at = Point2::new(2.0 * next() - 1.0, 2.0 * next() - 1.0);
                random_echo(k, at, &mut next)
            })
            .collect();
        let mut cells = CellBatch::new();
        for bistatic in [BistaticModel::CentreCone, BistaticModel::Ellipse] {
            let params = BuParams {
                bistatic,
                ..BuParams::default()
            };
            for which in [Which::Occupied, Which::Empty] {
                let beams: Vec<Beam> = echoes
                    .iter()
                    .filter_map(|e| beam_of(e, &sp, &params, which))
                    .collect();
                let mut whole = vec![0.0f64; sp.len()];
                apply_beams(&mut whole, &beams, &sp, &params, which);
                let mut windows = vec![0.0f64; sp.len()];
                for beam in &beams {
                    for first_row in (0..sp.height).step_by(size) {
                        for first_col in (0..sp.width).step_by(size) {
                            let first = (first_col, first_row);
                            window_factors(
                                beam,
                                &sp,
                                &params,
                                which,
                                first,
                                size,
                                &mut cells,
                                |k, qs| {
                                    let at =
                                        (first_row + k / size) * sp.width + first_col + k % size;
                                    assert!(qs.iter().any(|&q| q > 0.0));
                                    combine_run(&mut windows[at..at + qs.len()], qs);
                                },
                            );
                        }
                    }
                }
                let changed = whole.iter().filter(|&&p| p > 0.0).count();
                assert!(changed > 5_000, "{bistatic:?} {which:?}: {changed}");
                assert!(
                    whole
                        .iter()
                        .zip(&windows)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{bistatic:?} {which:?}"
                );
            }
        }
    }

    #[test]
    fn culling_skips_only_cells_the_exact_test_rejects() {
        // Random cones (apex off the cell centres, any bearing, mono- and
        // bistatic, both arrays, both bistatic models) against the same
        // per-cell test run over the whole grid without any culling.
        let sp = GridSpec::new(Point2::new(-1.0, -1.0), 0.02, 100, 100).unwrap();
        let mut rng = crate::test_rng::Lcg(7);
        let mut next = || rng.unit();
        let mut cells = CellBatch::new();
        let mut tried = 0;
        for k in 0..300 {
            let at = Point2::new(next() - 0.5, next() - 0.5);
            let e = random_echo(k, at, &mut next);
            let params = BuParams {
                bistatic: if k % 2 == 0 {
                    BistaticModel::CentreCone
                } else {
                    BistaticModel::Ellipse
                },
                ..BuParams::default()
            };
            for which in [Which::Occupied, Which::Empty] {
                let Some(beam) = beam_of(&e, &sp, &params, which) else {
                    continue;
                };
                let mut culled = Vec::new();
                beam_factors(&beam, &sp, &params, which, &mut cells, |c, r, q| {
                    culled.push((c, r, q))
                });
                let open = Beam {
                    edges: [(0.0, 0.0); 2],
                    r_lo: 0.0,
                    r_hi: 10.0,
                    x_min: f64::NEG_INFINITY,
                    x_max: f64::INFINITY,
                    row0: 0,
                    row1: sp.height - 1,
                    ..beam
                };
                let mut all = Vec::new();
                beam_factors(&open, &sp, &params, which, &mut cells, |c, r, q| {
                    all.push((c, r, q))
                });
                assert_eq!(culled, all, "echo {k}, {which:?}");
                tried += all.len();
            }
        }
        assert!(tried > 50_000, "{tried}");
    }

    #[test]
    fn the_sight_angle_is_the_c_librarys_atan2_within_two_ulps() {
        let mut rng = crate::test_rng::Lcg(11);
        let mut next = || rng.unit();
        let mut worst = 0.0f64;
        for k in 0..200_000 {
            // Angles over the whole half-plane along > 0, denser near 0.
            let angle = (next() - 0.5) * std::f64::consts::PI * if k % 2 == 0 { 1.0 } else { 0.1 };
            let r = 1e-3 + 10.0 * next();
            let (across, along) = (r * angle.sin(), r * angle.cos());
            if along <= 0.0 {
                continue;
            }
            let (fast, libm) = (sight_angle(across, along), across.atan2(along));
            let ulp = f64::EPSILON * libm.abs().max(f64::MIN_POSITIVE);
            worst = worst.max((fast - libm).abs() / ulp);
        }
        assert!(worst <= 2.0, "{worst} ulp");
        assert_eq!(sight_angle(0.0, 1.0), 0.0);
        assert_eq!(sight_angle(-1.0, 1.0), -std::f64::consts::FRAC_PI_4);
    }

    #[test]
    fn one_and_two_threads_agree() {
        let echoes: Vec<Echo> = (0..300)
            .map(|k| {
                mono(
                    (0.003 * (k % 11) as f64, -0.5),
                    (k * 7) as f64,
                    0.8 + 0.002 * k as f64,
                )
            })
            .collect();
        let run = |n: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| occupancy(&echoes, &spec(), &BuParams::default()))
        };
        assert_eq!(run(1).values, run(2).values);
    }
}
