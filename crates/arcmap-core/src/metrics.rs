//! Success measures: the thesis's mean absolute error and fill ratio exactly
//! as `room_suc` computes them (sections 3.6 and 4.3, Appendix C), plus
//! measures that do not reward emptiness.
//!
//! # The thesis's measures (`room_suc`)
//! `room_suc` cuts strips of the map along the walls (60 cells deep), lays
//! their lines side by side (`[sag' sol' ust alt]`) and takes, per line, the
//! index of the first maximum (`[Y, idx] = max(lines)`), for the map and for
//! the true room alike. Then
//! - `mae_px = sum |idx_true - idx_map| / lines`, in cells (pixels);
//! - `fill_pct = 100 * #(idx_map > 1) / lines`.
//!
//! Here a strip is a [`Strip`] of the world's [`Scoring::Strips`]: the cells
//! whose centres lie in its region. [`StripLines::Columns`] strips (the top
//! and bottom ones, `ust`/`alt`) are cut into columns indexed from the top of
//! the picture (highest y) downwards; [`StripLines::Rows`] strips (the
//! transposed side ones, `sag'`/`sol'`) into rows indexed from the left
//! (lowest x) rightwards. Semantics kept on purpose, to compare with the
//! tables:
//! - MATLAB's `max` returns index 1 for an all-zero line, so an empty line
//!   counts at `|idx_true - 1|`: almost free where the wall is at the start
//!   of the line (top and left strips), about 57 cells on the bottom and
//!   right;
//! - ties go to the first maximum, so for BU's probabilities the strongest
//!   cell wins and for binary maps the first occupied cell met;
//! - the truth is [`World::truth_raster`] (`draw_room4`'s 3-cell walls: the
//!   per-line argmax meets the first wall cell of each band). A line whose
//!   true wall starts at index 1 does not count as filled even for the truth
//!   itself, so the truth's own `fill_pct` is below 100.
//!
//! Lines follow the strips' order; within a strip, rows run from the top of
//! the picture down and columns from left to right (`room_suc`'s order; the
//! mean does not depend on it).
//!
//! [`Scoring::Radial`] (example 2's angular scanner): one line per direction
//! `2 pi k / lines` about the centre, sampled at one cell per step from
//! `inner_radius` to `outer_radius` (nearest cell; samples off the grid read
//! 0), indexed from the centre outwards; the same argmax, MAE and fill.
//! [`Scoring::None`]: the thesis's measures are absent.
//!
//! # The journal's criteria
//! Barshan (IJRR 26(8):797-820, 2007) replaces the fill ratio with "correct
//! detection rate for full and empty regions" beside the mean absolute error
//! and CPU time (its abstract; the companion Electronics Letters paper
//! speaks of the "correct detection of pixels as full and empty"). Her
//! exact formulas could not be retrieved (only the abstracts and first
//! pages are in reach), so arcmap states the pixel-wise reading of those
//! words:
//! - the true *full* region is the surface layer of the true walls
//!   ([`World::truth_raster`]): wall cells with a 4-neighbour that is free
//!   space (not wall, centre inside the world's bounds). In the rooms this
//!   is the first wall cell behind each face, the cell `room_suc`'s argmax
//!   meets, one cell wide; in a world without solid blocks the truth is the
//!   faces' one-cell-wide lines, all of them surface. (The face raster is
//!   not used here: where a face lies on a cell boundary, as all of
//!   `draw_room4`'s do, rounding puts its cell on one side or the other
//!   from wall to wall.)
//! - the true *empty* region is every cell whose centre lies inside the
//!   world's bounds and that is not wall;
//! - `full_correct_detection_pct = 100 * #(full and occupied) / #full`;
//! - `empty_correct_detection_pct = 100 * #(empty and not occupied) /
//!   #empty`; cell for cell, no tolerance (0 when a region has no cell);
//! - the error: the journal's "mean absolute error" is taken as arcmap's
//!   `mean_cell_error_cm` below (map cells to the true faces), which, unlike
//!   `room_suc`'s, neither charges nor forgives empty lines; the thesis's
//!   `mae_px` is kept beside it.
//!
//! These differ from arcmap's earlier `occupied_detection_pct` and
//! `empty_detection_pct` (below) in three ways: no slack (those accept an
//! occupied cell anywhere in a face cell's 3x3 neighbourhood, and ignore
//! empty cells within one cell of a wall); the full region is the walls'
//! surface layer, not the face raster (whose cells lie on either side of a
//! face on a cell boundary); and the empty region runs up to the walls. A map one cell off everywhere scores 100 % on the earlier
//! full measure and 0 % on the journal's.
//!
//! # Measures that do not reward emptiness
//! Stated precisely, with one cell of slack:
//! - `occupied_detection_pct`: share of the true reflecting-face cells
//!   ([`World::face_raster`], one cell wide) that have an occupied map cell
//!   in their 3x3 neighbourhood (one cell of slack, because a face lies on a
//!   cell boundary and a correct map may mark either side of it);
//! - `empty_detection_pct`: share of the cells inside the world's bounds that
//!   are true empty space — not a true-wall cell ([`World::truth_raster`])
//!   and not within one cell of one — that the map leaves empty;
//! - `wall_within_2cm_pct`, `wall_within_5cm_pct`: share of face cells whose
//!   centre lies within 2 cm / 5 cm (centre to centre) of an occupied map
//!   cell;
//! - `mean_cell_error_cm`: mean distance from the occupied map cells (all of
//!   them, inside the world or not) to the nearest face cell, centre to
//!   centre.
//!
//! Distances come from exact Euclidean distance transforms (Felzenszwalb and
//! Huttenlocher's lower-envelope algorithm), so every measure is linear in
//! the number of cells. A map cell is occupied when its value is above 0
//! ([`Map::occupied`]).
//!
//! # Scoring several maps
//! [`GroundTruth`] holds what the measures need of a world on one grid
//! (its rasters, its face cells by block, its regions), so that the
//! maps of one run are scored against one truth: [`evaluate`] builds one
//! for its map. Each occupied cell's distance to the nearest face is
//! looked for among the face cells of the blocks around it, ring by
//! ring, until the next ring cannot hold a nearer one (the transform's
//! value, exactly); a map with more than half its cells occupied reads
//! them from one transform of the faces instead, kept for the maps after
//! it. A map's part is then its occupied cells and, per face
//! cell, the squared distance to the nearest of them where it is within
//! the 5 cm tolerance (or 2 cells, whichever is farther): looked for
//! among the few cells that near, nearest first, which gives the
//! transform's value wherever a measure compares it (integers in cells,
//! exact either way), and the whole transform only on grids finer than
//! 5 mm. On the 50 m office floor at 2 cm (1.05 M echoes), `arcmap
//! process -m vt,mp,dm,pm` went from 3.5-4.0 s to 2.7-2.8 s end to end
//! and its peak from 485-495 MB to 355-365 MB, `-m all` from 16.5 s to
//! 13.8 s; `-m vt` on the 80 k-echo log, one thread, from 6.53 G to
//! 6.03 G instructions.

use crate::grid::GridSpec;
use crate::map::{Map, Occupancy, ProcessedMap};
use crate::world::{Scoring, Strip, StripLines, World};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::OnceLock;

/// The success measures of one map. Field names are those of `report.json`.
///
/// The journal's criteria ([`Measures::full_correct_detection_pct`],
/// [`Measures::empty_correct_detection_pct`]) are cell-exact; arcmap's
/// earlier `occupied_detection_pct` and `empty_detection_pct` allow one
/// cell of slack. See the module docs for both.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measures {
    /// The thesis's mean absolute error, cells (pixels): mean over all scored
    /// lines of `|idx_true - idx_map|`, empty lines at index 1 (`room_suc`).
    /// `None` when the world defines no thesis scoring.
    pub mae_px: Option<f64>,
    /// The thesis's fill ratio, percent: lines whose map index exceeds 1.
    /// `None` when the world defines no thesis scoring.
    pub fill_pct: Option<f64>,
    /// Number of scored lines. `None` when the world defines no thesis
    /// scoring.
    pub lines: Option<usize>,
    /// Mean absolute error over the lines the map fills (index above 1)
    /// only, cells; `None` without thesis scoring or when no line is filled.
    pub mae_filled_px: Option<f64>,
    /// Share of true face cells with an occupied map cell in their 3x3
    /// neighbourhood, percent.
    pub occupied_detection_pct: f64,
    /// Share of true empty cells inside the world (farther than one cell from
    /// any true wall cell) that the map leaves empty, percent.
    pub empty_detection_pct: f64,
    /// Share of true face cells within 2 cm of an occupied map cell, percent.
    pub wall_within_2cm_pct: f64,
    /// Share of true face cells within 5 cm of an occupied map cell, percent.
    pub wall_within_5cm_pct: f64,
    /// Mean distance from the occupied map cells to the nearest true face
    /// cell, centimetres; `None` for an empty map. The journal's error
    /// criterion as arcmap takes it (see the module docs).
    pub mean_cell_error_cm: Option<f64>,
    /// The journal's correct detection rate for full regions, percent:
    /// true full cells (the walls' surface layer) that the map marks
    /// occupied, cell for cell.
    pub full_correct_detection_pct: f64,
    /// The journal's correct detection rate for empty regions, percent:
    /// true empty cells (inside the world, not wall) that the map leaves
    /// empty, cell for cell.
    pub empty_correct_detection_pct: f64,
    /// Number of occupied map cells (value above 0).
    pub occupied_cells: usize,
}

/// The thesis's per-line measures on their own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LineMeasures {
    /// Mean absolute error over all lines, cells.
    pub mae_px: f64,
    /// Lines with map index above 1, percent.
    pub fill_pct: f64,
    /// Number of lines.
    pub lines: usize,
    /// Mean absolute error over the filled lines, cells.
    pub mae_filled_px: Option<f64>,
}

/// Scores `map` against `world` (its true walls and its scoring rule).
///
/// The truth is rasterised on the map's own grid, so any grid works. Both
/// kinds of map are accepted: binary ([`crate::BinaryMap`]) and BU's
/// probabilities (`Map<f32>`); only the occupied cells and, for the line
/// measures, the values as `f32` count.
///
/// ```
/// use arcmap_core::{Aabb, BinaryMap, GridSpec, World};
/// use arcmap_core::world::Scoring;
/// use arcmap_core::geometry::Segment;
/// let world = World {
///     name: "wall".into(),
///     bounds: Aabb::new((0.0, 0.0), (1.0, 1.0)),
///     segments: vec![Segment::new((0.0, 0.5), (1.0, 0.5))],
///     solids: vec![],
///     scoring: Scoring::None,
/// };
/// let spec = GridSpec::around(&world.bounds, 0.1, 0.01).unwrap();
/// let truth = world.face_raster(&spec);
/// let m = arcmap_core::metrics::evaluate(&BinaryMap::from_bools(spec, &truth).unwrap(), &world);
/// assert_eq!(m.wall_within_2cm_pct, 100.0);
/// assert_eq!(m.mae_px, None);
/// ```
pub fn evaluate<T: Occupancy>(map: &Map<T>, world: &World) -> Measures {
    GroundTruth::new(world, &map.spec).measure(map)
}

/// A map scored against a [`GroundTruth`] on another grid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the map's grid ({}x{} cells of {} m) is not the truth's ({}x{} cells of {} m)",
    map.width, map.height, map.resolution, truth.width, truth.height, truth.resolution
)]
pub struct OtherGridError {
    /// The map's grid.
    pub map: GridSpec,
    /// The grid the truth was laid out on.
    pub truth: GridSpec,
}

/// A map with more occupied cells than the grid's cells over this has its
/// cells' distances to the faces read from one distance transform of the
/// grid, kept for the maps after it; a sparser one looks for each of its
/// cells' nearest face ([`FaceBlocks`]). On the 50 m floor at 2 cm (7.6 M
/// cells, 1.05 M echoes) the maps hold 69 k (DM) to 1.53 M (VT) cells:
/// looking for VT's took as long as the transform, which held 61 MB for
/// the run and 122 MB while it was worked out. Looking instead, `process
/// -m M` peaked 30 MB lower for VT, 50 MB for BU and 20-70 MB for DM, in
/// the same time within the noise.
const DENSE_MAP: usize = 2;

/// Everything [`evaluate`] needs of a world on one grid, worked out once:
/// to score several maps of one run (the seven methods of `arcmap process
/// -m all`), build it once and call [`GroundTruth::evaluate`] for each,
/// which gives [`evaluate`]'s measures bit for bit. On the 50 m office
/// floor at 2 cm (7.6 M cells) the truth's rasters, its face cells by
/// block and its regions are most of a map's scoring.
///
/// ```
/// use arcmap_core::{Aabb, BinaryMap, GridSpec, World};
/// use arcmap_core::metrics::{evaluate, GroundTruth};
/// use arcmap_core::world::Scoring;
/// use arcmap_core::geometry::Segment;
/// let world = World {
///     name: "wall".into(),
///     bounds: Aabb::new((0.0, 0.0), (1.0, 1.0)),
///     segments: vec![Segment::new((0.0, 0.5), (1.0, 0.5))],
///     solids: vec![],
///     scoring: Scoring::None,
/// };
/// let spec = GridSpec::around(&world.bounds, 0.1, 0.01).unwrap();
/// let truth = GroundTruth::new(&world, &spec);
/// let walls = BinaryMap::from_bools(spec, truth.walls()).unwrap();
/// let m = truth.evaluate(&walls).unwrap();
/// assert_eq!(m, evaluate(&walls, &world));
/// assert_eq!(m.full_correct_detection_pct, 100.0);
/// ```
#[derive(Debug, Clone)]
pub struct GroundTruth {
    spec: GridSpec,
    scoring: Scoring,
    /// [`World::truth_raster`].
    walls: Vec<bool>,
    /// The cells of [`World::face_raster`], ascending.
    faces: Vec<usize>,
    /// The face cells by block, where a sparse map's occupied cells look
    /// for their nearest face.
    face_blocks: FaceBlocks,
    /// Per cell, the distance to the nearest face cell times the cell
    /// size in centimetres (`sqrt` of the squared transform, as the mean
    /// cell error takes it): worked out for the first map dense enough
    /// that one transform of the grid is cheaper than looking for each of
    /// its cells' nearest face ([`DENSE_MAP`]).
    to_face_cm: OnceLock<Vec<f64>>,
    /// The cell offsets within the farthest tolerance of a face cell
    /// (squared distance `max(2, tol5)`), nearest first, with their
    /// squared distances; `None` on grids so fine that there are more
    /// than [`NEAR_OFFSETS_MAX`], where a map's whole distance transform
    /// is cheaper than looking around each face cell.
    near: Option<Vec<(isize, isize, f64)>>,
    /// The slack measures' empty region: inside the bounds, farther than
    /// one cell from a wall cell.
    far_from_walls: Vec<bool>,
    far_from_walls_cells: usize,
    /// The journal's full region (the walls' surface layer), ascending.
    surface: Vec<usize>,
    /// The journal's empty region: inside the bounds and not wall.
    free: Vec<bool>,
    free_cells: usize,
}

impl GroundTruth {
    /// The truth of `world` on `spec`: its rasters, its face cells (by
    /// block, for the nearest face of a map's cells) and the regions the
    /// measures count.
    pub fn new(world: &World, spec: &GridSpec) -> GroundTruth {
        let (width, height) = (spec.width, spec.height);
        let walls = world.truth_raster(spec);
        // Without solid blocks the truth is the faces' raster.
        let face_mask = if world.solids.is_empty() {
            walls.clone()
        } else {
            world.face_raster(spec)
        };
        let faces = indices_of(&face_mask);
        drop(face_mask);
        let inside = Inside::new(&world.bounds, spec);
        let near_wall = dilate3(&walls, width, height);
        let far_from_walls = mask_by_rows(spec, &|i, col, row| {
            !near_wall[i] && inside.rows[row] && inside.cols[col]
        });
        drop(near_wall);
        let (free, surface) = journal_regions(&walls, spec, &inside);
        let surface = indices_of(&surface);
        GroundTruth {
            spec: *spec,
            near: near_offsets(spec),
            scoring: world.scoring.clone(),
            far_from_walls_cells: count(&far_from_walls),
            free_cells: count(&free),
            walls,
            face_blocks: FaceBlocks::new(&faces, spec),
            faces,
            to_face_cm: OnceLock::new(),
            far_from_walls,
            surface,
            free,
        }
    }

    /// The grid the truth is laid out on.
    pub fn spec(&self) -> GridSpec {
        self.spec
    }

    /// The true walls, [`World::truth_raster`] on [`GroundTruth::spec`].
    pub fn walls(&self) -> &[bool] {
        &self.walls
    }

    /// The measures of `map` ([`evaluate`]'s, bit for bit), or an error
    /// when it lies on another grid.
    pub fn evaluate<T: Occupancy>(&self, map: &Map<T>) -> Result<Measures, OtherGridError> {
        if map.spec != self.spec {
            return Err(OtherGridError {
                map: map.spec,
                truth: self.spec,
            });
        }
        Ok(self.measure(map))
    }

    /// [`GroundTruth::evaluate`] on either kind of processor output.
    pub fn evaluate_processed(&self, map: &ProcessedMap) -> Result<Measures, OtherGridError> {
        match map {
            ProcessedMap::Binary(m) => self.evaluate(m),
            ProcessedMap::Graded(m) => self.evaluate(m),
        }
    }

    /// The measures of `map`, on this truth's grid.
    fn measure<T: Occupancy>(&self, map: &Map<T>) -> Measures {
        let spec = self.spec;
        let occupied = map.occupied();
        let lines = lines_of(map, &self.walls, &self.scoring);
        // Per face cell, the squared distance (in cells) to the nearest
        // occupied map cell, where it is within the farthest tolerance
        // (beyond, any larger value: only the comparisons below read it).
        let (width, height) = (spec.width as isize, spec.height as isize);
        let to_map: Vec<f64> = match &self.near {
            Some(offsets) => self
                .faces
                .par_iter()
                .map(|&i| {
                    let (col, row) = ((i % spec.width) as isize, (i / spec.width) as isize);
                    offsets
                        .iter()
                        .find(|&&(dc, dr, _)| {
                            let (c, r) = (col + dc, row + dr);
                            (0..width).contains(&c)
                                && (0..height).contains(&r)
                                && occupied[(r * width + c) as usize]
                        })
                        .map_or(f64::INFINITY, |&(_, _, d2)| d2)
                })
                .collect(),
            None => {
                let all = distance_transform(&occupied, spec.width, spec.height);
                self.faces.iter().map(|&i| all[i]).collect()
            }
        };
        let (tol2, tol5) = tolerances(&spec);
        let (mut face_detected, mut within2, mut within5) = (0usize, 0usize, 0usize);
        for &d2 in &to_map {
            // 3x3 neighbourhood = Chebyshev distance <= 1 = squared
            // Euclidean distance <= 2 on the integer lattice.
            face_detected += usize::from(d2 <= 2.0);
            within2 += usize::from(d2 <= tol2);
            within5 += usize::from(d2 <= tol5);
        }
        let empty_kept = in_region(&self.far_from_walls, &occupied, false);
        let free_kept = in_region(&self.free, &occupied, false);
        let full_hit = self.surface.iter().filter(|&&i| occupied[i]).count();

        let (occupied_cells, err_sum) = self.face_errors(&occupied);
        let face_cells = self.faces.len();

        Measures {
            mae_px: lines.map(|l| l.mae_px),
            fill_pct: lines.map(|l| l.fill_pct),
            lines: lines.map(|l| l.lines),
            mae_filled_px: lines.and_then(|l| l.mae_filled_px),
            occupied_detection_pct: pct(face_detected, face_cells),
            empty_detection_pct: pct(empty_kept, self.far_from_walls_cells),
            wall_within_2cm_pct: pct(within2, face_cells),
            wall_within_5cm_pct: pct(within5, face_cells),
            mean_cell_error_cm: if occupied_cells == 0 || face_cells == 0 {
                None
            } else {
                Some(err_sum / occupied_cells as f64)
            },
            full_correct_detection_pct: pct(full_hit, self.surface.len()),
            empty_correct_detection_pct: pct(free_kept, self.free_cells),
            occupied_cells,
        }
    }

    /// The occupied cells of a map, and the sum of their distances to the
    /// nearest face in centimetres, in index order (a sum's bits depend on
    /// it); the sum is 0 where there are no faces (the mean is then not
    /// defined).
    fn face_errors(&self, occupied: &[bool]) -> (usize, f64) {
        let cells = indices_of(occupied);
        if self.faces.is_empty() {
            return (cells.len(), 0.0);
        }
        let res_cm = self.spec.resolution * 100.0;
        let sum = if cells.len() > self.spec.len() / DENSE_MAP {
            let to_face_cm = self.to_face_cm.get_or_init(|| {
                let mut mask = vec![false; self.spec.len()];
                for &i in &self.faces {
                    mask[i] = true;
                }
                let mut d = distance_transform(&mask, self.spec.width, self.spec.height);
                d.par_iter_mut().for_each(|d| *d = d.sqrt() * res_cm);
                d
            });
            cells.iter().map(|&i| to_face_cm[i]).sum()
        } else {
            let width = self.spec.width;
            let errors: Vec<f64> = cells
                .par_iter()
                .map(|&i| {
                    let d2 = self.face_blocks.nearest_d2(i % width, i / width);
                    (d2 as f64).sqrt() * res_cm
                })
                .collect();
            errors.iter().sum()
        };
        (cells.len(), sum)
    }
}

/// Edge of a [`FaceBlocks`] block, in cells.
const FACE_BLOCK: usize = 16;

/// The face cells of a grid listed by square block of [`FACE_BLOCK`]
/// cells, for the nearest face of a cell: the blocks around it ring by
/// ring, until the next ring cannot hold a nearer one.
#[derive(Debug, Clone)]
struct FaceBlocks {
    /// Blocks across and down.
    across: usize,
    down: usize,
    /// Block `b`'s faces are `cells[start[b]..start[b + 1]]`.
    start: Vec<u32>,
    /// (column, row) of each face cell.
    cells: Vec<(u32, u32)>,
}

impl FaceBlocks {
    fn new(faces: &[usize], spec: &GridSpec) -> FaceBlocks {
        let (across, down) = (
            spec.width.div_ceil(FACE_BLOCK),
            spec.height.div_ceil(FACE_BLOCK),
        );
        let block_of = |i: usize| {
            let (col, row) = (i % spec.width, i / spec.width);
            (row / FACE_BLOCK) * across + col / FACE_BLOCK
        };
        let mut start = vec![0u32; across * down + 1];
        for &i in faces {
            start[block_of(i) + 1] += 1;
        }
        for b in 0..across * down {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut cells = vec![(0, 0); faces.len()];
        for &i in faces {
            let b = block_of(i);
            cells[fill[b] as usize] = ((i % spec.width) as u32, (i / spec.width) as u32);
            fill[b] += 1;
        }
        FaceBlocks {
            across,
            down,
            start,
            cells,
        }
    }

    /// The squared distance, in cells, from (`col`, `row`) to the nearest
    /// face cell (`u64::MAX` where there is none): the distance
    /// transform's value there, exactly.
    fn nearest_d2(&self, col: usize, row: usize) -> u64 {
        let (bc, br) = (col / FACE_BLOCK, row / FACE_BLOCK);
        // Rings of blocks farther than this hold none of the grid.
        let last = bc.max(self.across - 1 - bc).max(br).max(self.down - 1 - br);
        let mut best = u64::MAX;
        let look = |x: usize, y: usize, best: &mut u64| {
            let b = y * self.across + x;
            for &(c, r) in &self.cells[self.start[b] as usize..self.start[b + 1] as usize] {
                let (dc, dr) = (c as i64 - col as i64, r as i64 - row as i64);
                *best = (*best).min((dc * dc + dr * dr) as u64);
            }
        };
        // The cell's offsets within its block: ring k's blocks lie at
        // least this far along one axis (their sides off the grid aside).
        let (left, right) = (col % FACE_BLOCK + 1, FACE_BLOCK - col % FACE_BLOCK);
        let (above, below) = (row % FACE_BLOCK + 1, FACE_BLOCK - row % FACE_BLOCK);
        for k in 0..=last {
            if k > 0 {
                let span = (k - 1) * FACE_BLOCK;
                let mut bound = usize::MAX;
                if bc >= k {
                    bound = bound.min(span + left);
                }
                if bc + k < self.across {
                    bound = bound.min(span + right);
                }
                if br >= k {
                    bound = bound.min(span + above);
                }
                if br + k < self.down {
                    bound = bound.min(span + below);
                }
                let bound = bound as u64;
                if best <= bound.saturating_mul(bound) {
                    break;
                }
            }
            let (x0, x1) = (bc.saturating_sub(k), (bc + k).min(self.across - 1));
            let (y0, y1) = (br.saturating_sub(k), (br + k).min(self.down - 1));
            for y in y0..=y1 {
                if y + k == br || y == br + k {
                    // The ring's top or bottom row of blocks.
                    for x in x0..=x1 {
                        look(x, y, &mut best);
                    }
                } else {
                    // Its sides, where they lie on the grid.
                    if bc >= k {
                        look(bc - k, y, &mut best);
                    }
                    if bc + k < self.across {
                        look(bc + k, y, &mut best);
                    }
                }
            }
        }
        best
    }
}

/// A mask on `spec` whose cell `i` (at `col`, `row`) is `cell(i, col,
/// row)`, row by row in parallel: a cell's column and row without a
/// division a cell.
fn mask_by_rows(spec: &GridSpec, cell: &(dyn Fn(usize, usize, usize) -> bool + Sync)) -> Vec<bool> {
    let width = spec.width;
    let mut mask = vec![false; spec.len()];
    mask.par_chunks_mut(width.max(1))
        .enumerate()
        .for_each(|(row, line)| {
            for (col, m) in line.iter_mut().enumerate() {
                *m = cell(row * width + col, col, row);
            }
        });
    mask
}

/// The journal's regions on `spec` (see the module docs) as masks: the
/// empty one, cells inside the bounds that are not wall, and the full
/// one, the walls' surface layer (wall cells with a 4-neighbour in the
/// empty region).
fn journal_regions(walls: &[bool], spec: &GridSpec, inside: &Inside) -> (Vec<bool>, Vec<bool>) {
    let (width, height) = (spec.width, spec.height);
    let free = mask_by_rows(spec, &|i, col, row| {
        !walls[i] && inside.rows[row] && inside.cols[col]
    });
    let surface = mask_by_rows(spec, &|i, col, row| {
        walls[i]
            && ((col > 0 && free[i - 1])
                || (col + 1 < width && free[i + 1])
                || (row > 0 && free[i - width])
                || (row + 1 < height && free[i + width]))
    });
    (free, surface)
}

/// The squared distances, in cells, within which a face cell counts as
/// found within 2 cm and 5 cm, with a little slack for the rounding of
/// `2 / res`.
fn tolerances(spec: &GridSpec) -> (f64, f64) {
    let res_cm = spec.resolution * 100.0;
    ((2.0 / res_cm).powi(2) + 1e-9, (5.0 / res_cm).powi(2) + 1e-9)
}

/// Most offsets [`GroundTruth`] looks at around a face cell (a radius of
/// 10 cells, 5 cm on a 5 mm grid); beyond, it takes the whole distance
/// transform of a map. At 2 cm a face cell has 21 offsets to look at,
/// and most find an occupied cell among the first few: on the 50 m
/// floor's 7.6 M cells the transform took about 110 ms a map.
const NEAR_OFFSETS_MAX: usize = 441;

/// The offsets `(dc, dr)` with `dc^2 + dr^2` at most `max(2, tol5)`
/// ([`tolerances`]), nearest first, with their squared distances
/// (integers, exact in `f64`, as the distance transform's are); `None`
/// when there are more than [`NEAR_OFFSETS_MAX`].
fn near_offsets(spec: &GridSpec) -> Option<Vec<(isize, isize, f64)>> {
    let reach = tolerances(spec).1.max(2.0);
    let radius = reach.sqrt().floor();
    if !(radius.is_finite() && (2.0 * radius + 1.0).powi(2) <= 4.0 * NEAR_OFFSETS_MAX as f64) {
        return None;
    }
    let r = radius as isize;
    let mut offsets: Vec<(isize, isize, f64)> = (-r..=r)
        .flat_map(|dr| (-r..=r).map(move |dc| (dc, dr, (dc * dc + dr * dr) as f64)))
        .filter(|&(_, _, d2)| d2 <= reach)
        .collect();
    if offsets.len() > NEAR_OFFSETS_MAX {
        return None;
    }
    offsets.sort_by(|a, b| a.2.total_cmp(&b.2));
    Some(offsets)
}

/// The indices of a mask's set cells, ascending.
fn indices_of(mask: &[bool]) -> Vec<usize> {
    mask.par_iter()
        .enumerate()
        .filter(|&(_, &m)| m)
        .map(|(i, _)| i)
        .collect()
}

/// The cells of `region` whose occupancy is `occupancy`.
fn in_region(region: &[bool], occupied: &[bool], occupancy: bool) -> usize {
    region
        .par_iter()
        .zip(occupied.par_iter())
        .filter(|&(&r, &o)| r && o == occupancy)
        .count()
}

/// A mask's set cells.
fn count(mask: &[bool]) -> usize {
    mask.par_iter().filter(|&&m| m).count()
}

/// Which cells of a grid have their centres inside a world's bounds, by
/// column and by row: a centre's x depends on its column only and its y
/// on its row, so `rows[row] && cols[col]` is
/// `bounds.contains(&spec.cell_centre(col, row))`, the same comparisons of
/// the same values, without a point a cell (the scoring's loops over every
/// cell spent most of their time there).
struct Inside {
    cols: Vec<bool>,
    rows: Vec<bool>,
}

impl Inside {
    fn new(bounds: &crate::Aabb, spec: &GridSpec) -> Inside {
        Inside {
            cols: (0..spec.width)
                .map(|col| {
                    let x = spec.cell_centre(col, 0).x;
                    x >= bounds.min.x && x <= bounds.max.x
                })
                .collect(),
            rows: (0..spec.height)
                .map(|row| {
                    let y = spec.cell_centre(0, row).y;
                    y >= bounds.min.y && y <= bounds.max.y
                })
                .collect(),
        }
    }
}

/// The journal's two correct detection rates of a map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectionRates {
    /// Correct detection rate for full regions, percent.
    pub full_pct: f64,
    /// Correct detection rate for empty regions, percent.
    pub empty_pct: f64,
}

/// Barshan's (IJRR 2007) correct detection rates for full and empty
/// regions, cell for cell, as defined in the module docs: `occupied` is
/// the map's occupancy and `truth` [`World::truth_raster`], both on `spec`.
pub fn journal_rates(
    occupied: &[bool],
    truth: &[bool],
    spec: &GridSpec,
    world: &World,
) -> DetectionRates {
    let (free, surface) = journal_regions(truth, spec, &Inside::new(&world.bounds, spec));
    DetectionRates {
        full_pct: pct(in_region(&surface, occupied, true), count(&surface)),
        empty_pct: pct(in_region(&free, occupied, false), count(&free)),
    }
}

/// [`evaluate`] on either kind of processor output.
pub fn evaluate_processed(map: &ProcessedMap, world: &World) -> Measures {
    match map {
        ProcessedMap::Binary(m) => evaluate(m, world),
        ProcessedMap::Graded(m) => evaluate(m, world),
    }
}

/// The thesis's per-line measures of `map` against the true-wall raster
/// `truth` (on the map's grid), following `world.scoring`; `None` for
/// [`Scoring::None`] or when no line could be cut.
pub fn line_measures<T: Occupancy>(
    map: &Map<T>,
    truth: &[bool],
    world: &World,
) -> Option<LineMeasures> {
    lines_of(map, truth, &world.scoring)
}

/// [`line_measures`] under the rule `scoring`.
fn lines_of<T: Occupancy>(map: &Map<T>, truth: &[bool], scoring: &Scoring) -> Option<LineMeasures> {
    let spec = map.spec;
    let truth_values = |i: usize| if truth[i] { 1.0f32 } else { 0.0 };
    // (idx_true, idx_map) per line, 1-based.
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    match scoring {
        Scoring::None => return None,
        Scoring::Strips { strips } => {
            for strip in strips {
                for line in strip_lines(&spec, strip) {
                    pairs.push((
                        first_max_index(line.iter().map(|&i| truth_values(i))),
                        first_max_index(line.iter().map(|&i| map.values[i].as_f32())),
                    ));
                }
            }
        }
        Scoring::Radial {
            centre,
            inner_radius,
            outer_radius,
            lines,
        } => {
            let steps = ((outer_radius - inner_radius) / spec.resolution).floor();
            if !(steps.is_finite() && steps >= 0.0) {
                return None;
            }
            let steps = steps as usize;
            for k in 0..*lines {
                let angle = std::f64::consts::TAU * k as f64 / *lines as f64;
                let (s, c) = angle.sin_cos();
                // The cell of sample `j` on this line, if on the grid
                // (samples off the grid count as 0).
                let cell = |j: usize| {
                    let r = inner_radius + j as f64 * spec.resolution;
                    let p = crate::Point2::new(centre.x + r * c, centre.y + r * s);
                    spec.cell_of(&p).map(|(col, row)| spec.index(col, row))
                };
                // Only the samples that can lie on the grid are read: an
                // outer radius of 1,000 km is 10^8 samples a line, all but
                // a few off the grid. Values are >= 0, so zeros off the
                // grid never move the first maximum.
                let on_grid = samples_on_grid(&spec, centre, (c, s), *inner_radius, steps);
                let first_max = |value: &dyn Fn(usize) -> f32| {
                    let (mut best, mut idx) = (0.0f32, 1);
                    for j in on_grid.clone() {
                        let v = cell(j).map_or(0.0, value);
                        if v > best {
                            (best, idx) = (v, j + 1);
                        }
                    }
                    idx
                };
                pairs.push((
                    first_max(&truth_values),
                    first_max(&|i| map.values[i].as_f32()),
                ));
            }
        }
    }
    if pairs.is_empty() {
        return None;
    }
    let n = pairs.len();
    let err = |&(t, m): &(usize, usize)| t.abs_diff(m) as f64;
    let total: f64 = pairs.iter().map(err).sum();
    let filled: Vec<&(usize, usize)> = pairs.iter().filter(|p| p.1 > 1).collect();
    let mae_filled_px = if filled.is_empty() {
        None
    } else {
        Some(filled.iter().map(|p| err(p)).sum::<f64>() / filled.len() as f64)
    };
    Some(LineMeasures {
        mae_px: total / n as f64,
        fill_pct: 100.0 * filled.len() as f64 / n as f64,
        lines: n,
        mae_filled_px,
    })
}

/// The samples `j` in `0..=steps` of the line `centre + (inner + j res) dir`
/// that can lie on the grid (its extent, one sample of margin each side).
fn samples_on_grid(
    spec: &GridSpec,
    centre: &crate::Point2,
    (c, s): (f64, f64),
    inner: f64,
    steps: usize,
) -> std::ops::Range<usize> {
    let e = spec.extent();
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for (p, d, min, max) in [
        (centre.x, c, e.min.x, e.max.x),
        (centre.y, s, e.min.y, e.max.y),
    ] {
        if d.abs() < 1e-12 {
            if p < min || p > max {
                return 0..0;
            }
        } else {
            let (t0, t1) = ((min - p) / d, (max - p) / d);
            lo = lo.max(t0.min(t1));
            hi = hi.min(t0.max(t1));
        }
    }
    // An empty or NaN clip reads nothing.
    if lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) {
        return 0..0;
    }
    let first = ((lo - inner) / spec.resolution).floor() - 1.0;
    let last = ((hi - inner) / spec.resolution).ceil() + 1.0;
    let first = first.clamp(0.0, steps as f64 + 1.0) as usize;
    let last = last.clamp(-1.0, steps as f64) + 1.0;
    first..(last as usize).max(first)
}

/// The lines of a strip, each as cell indices in index order (index 1
/// first): columns from the top down, or rows from the left rightwards.
pub fn strip_lines(spec: &GridSpec, strip: &Strip) -> Vec<Vec<usize>> {
    let r = &strip.region;
    let cols: Vec<usize> = (0..spec.width)
        .filter(|&c| {
            let x = spec.cell_centre(c, 0).x;
            x >= r.min.x && x <= r.max.x
        })
        .collect();
    let rows: Vec<usize> = (0..spec.height)
        .filter(|&row| {
            let y = spec.cell_centre(0, row).y;
            y >= r.min.y && y <= r.max.y
        })
        .collect();
    match strip.lines {
        StripLines::Columns => cols
            .iter()
            .map(|&c| rows.iter().rev().map(|&row| spec.index(c, row)).collect())
            .collect(),
        StripLines::Rows => rows
            .iter()
            .rev()
            .map(|&row| cols.iter().map(|&c| spec.index(c, row)).collect())
            .collect(),
    }
}

/// MATLAB's `[~, idx] = max(v)`: the 1-based index of the first maximum; 1
/// for an empty or all-equal sequence.
pub fn first_max_index(values: impl IntoIterator<Item = f32>) -> usize {
    let mut best = f32::NEG_INFINITY;
    let mut idx = 1;
    for (i, v) in values.into_iter().enumerate() {
        if v > best {
            best = v;
            idx = i + 1;
        }
    }
    idx
}

fn pct(num: usize, den: usize) -> f64 {
    if den == 0 {
        0.0
    } else {
        100.0 * num as f64 / den as f64
    }
}

/// 3x3 dilation of a row-major mask.
fn dilate3(mask: &[bool], width: usize, height: usize) -> Vec<bool> {
    let mut out = vec![false; mask.len()];
    for row in 0..height {
        for col in 0..width {
            if !mask[row * width + col] {
                continue;
            }
            for r in row.saturating_sub(1)..=(row + 1).min(height - 1) {
                for c in col.saturating_sub(1)..=(col + 1).min(width - 1) {
                    out[r * width + c] = true;
                }
            }
        }
    }
    out
}

/// Squared Euclidean distance, in cells, from every cell to the nearest set
/// cell of `mask` (row-major); `f64::INFINITY` everywhere when none is set.
/// Felzenszwalb and Huttenlocher's separable lower-envelope algorithm: a
/// pass along the columns, then one along the rows.
///
/// The column pass starts from a binary function (0 on set cells, "far"
/// elsewhere), whose one-dimensional transform is the squared distance to
/// the nearest set cell of the column: two sweeps find it, where the
/// lower envelope took ten times the work (this transform is most of the
/// scoring of a large map). The two give the same values on every column
/// with a set cell (the envelope's breakpoints between parabolas of value
/// 0 are exact half-integers); on a column without one, both are "far"
/// (1e20, plus the envelope's rounding), and far values never reach the
/// row pass's result: a parabola 1e20 above another is beaten on the
/// whole line, and a row of them alone is infinite. The tests compare the
/// two, bit for bit.
pub fn distance_transform(mask: &[bool], width: usize, height: usize) -> Vec<f64> {
    let columns = nearest_in_columns(mask, width, height);
    let mut grid = transpose_with(height, width, |i| columns[i]);
    drop(columns);
    envelope_lines(&mut grid, width, true);
    grid
}

/// What the distance transform treats as no set cell at all.
const FAR: f64 = 1e20;

/// The one-dimensional transform (`edt_1d`) of every line of `len` values
/// of `grid`, in place; with `last`, far values become infinite. Lines run
/// in parallel (the same arithmetic per line, so the same bits).
fn envelope_lines(grid: &mut [f64], len: usize, last: bool) {
    grid.par_chunks_mut(len.max(1)).for_each_init(
        || {
            (
                vec![0.0; len],
                vec![0.0; len],
                vec![0usize; len],
                vec![0.0; len + 1],
            )
        },
        |(f, d, v, z), line| {
            f.copy_from_slice(line);
            edt_1d(f, d, v, z);
            if last {
                for (out, &g) in line.iter_mut().zip(d.iter()) {
                    *out = if g >= FAR / 2.0 { f64::INFINITY } else { g };
                }
            } else {
                line.copy_from_slice(d);
            }
        },
    )
}

/// The column pass of [`distance_transform`], as rows of the transpose
/// (column `c` at `[c * height, (c + 1) * height)`): per cell, the squared
/// distance to the nearest set cell of its column, [`FAR`] in a column
/// without one. A sweep down and one up, over blocks of
/// [`TRANSPOSE_BLOCK`] columns so that the mask is read a run at a time.
fn nearest_in_columns(mask: &[bool], width: usize, height: usize) -> Vec<f64> {
    in_column_blocks(width, height, |col0, lines| {
        nearest_in_block(mask, width, height, col0, lines)
    })
}

/// One block of [`nearest_in_columns`]: the columns from `col0` on, as
/// the rows `lines` of the transpose. Kept out of rayon's consumer:
/// inlined there, its loops compiled worse (some 80 M instructions over
/// the two transforms of a 2750 x 2750 grid).
#[inline(never)]
fn nearest_in_block(mask: &[bool], width: usize, height: usize, col0: usize, lines: &mut [f64]) {
    let h = height.max(1);
    let cols = lines.len() / h;
    // The row of the last set cell met, as a float: infinitely far
    // before the first, so that the squares come out infinite.
    let mut seen = [f64::NEG_INFINITY; TRANSPOSE_BLOCK];
    // Down: the distance to the last set cell above (lower row).
    for row in 0..height {
        let cells = &mask[row * width + col0..][..cols];
        let at = row as f64;
        for ((line, &set), last) in lines.chunks_exact_mut(h).zip(cells).zip(&mut seen) {
            if set {
                *last = at;
            }
            line[row] = (at - *last) * (at - *last);
        }
    }
    // Up: the next set cell below, where nearer; far where neither.
    seen = [f64::INFINITY; TRANSPOSE_BLOCK];
    for row in (0..height).rev() {
        let cells = &mask[row * width + col0..][..cols];
        let at = row as f64;
        for ((line, &set), next) in lines.chunks_exact_mut(h).zip(cells).zip(&mut seen) {
            if set {
                *next = at;
            }
            let d = line[row].min((*next - at) * (*next - at));
            line[row] = if d == f64::INFINITY { FAR } else { d };
        }
    }
}

/// A `width` x `height` row-major array's transpose (`width` rows of
/// `height`), filled in parallel by `fill(first column, rows)` a block of
/// [`TRANSPOSE_BLOCK`] output rows at a time, so that the input can be
/// read a run of values at a time.
fn in_column_blocks(
    width: usize,
    height: usize,
    fill: impl Fn(usize, &mut [f64]) + Sync,
) -> Vec<f64> {
    let mut out = vec![0.0; width * height];
    out.par_chunks_mut(height.max(1) * TRANSPOSE_BLOCK)
        .enumerate()
        .for_each(|(block, lines)| fill(block * TRANSPOSE_BLOCK, lines));
    out
}

/// The transpose of a row-major `width` x `height` array whose value at
/// index `i` is `value(i)`: `height` rows of `width` values become `width`
/// rows of `height`. Blocks of [`TRANSPOSE_BLOCK`] output rows are filled
/// together, so that the input is read a run of values at a time.
fn transpose_with(width: usize, height: usize, value: impl Fn(usize) -> f64 + Sync) -> Vec<f64> {
    let h = height.max(1);
    in_column_blocks(width, height, |col0, lines| {
        for row in 0..height {
            for j in 0..lines.len() / h {
                lines[j * h + row] = value(row * width + col0 + j);
            }
        }
    })
}

/// Output rows filled together by [`in_column_blocks`].
const TRANSPOSE_BLOCK: usize = 16;

/// One-dimensional squared distance transform of sampled function `f`.
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let qf = q as f64;
        // z[0] is -inf, so the pops stop at k = 0.
        let mut s;
        loop {
            let pf = v[k] as f64;
            s = ((f[q] + qf * qf) - (f[v[k]] + pf * pf)) / (2.0 * qf - 2.0 * pf);
            if s <= z[k] {
                k -= 1;
            } else {
                break;
            }
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        let qf = q as f64;
        while z[k + 1] < qf {
            k += 1;
        }
        let p = v[k];
        let diff = qf - p as f64;
        *dq = diff * diff + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::geometry::Segment;
    use crate::{Aabb, BinaryMap, Point2};

    /// A 1 m box of 10 cm cells with one wall through the cell centres of
    /// row 5 (so its face raster is that row: 10 cells, 90 empty).
    fn one_wall() -> (World, GridSpec) {
        let world = World {
            name: "wall".into(),
            bounds: Aabb::new((0.0, 0.0), (1.0, 1.0)),
            segments: vec![Segment::new((0.0, 0.55), (1.0, 0.55))],
            solids: vec![],
            scoring: Scoring::None,
        };
        let spec = GridSpec::around(&world.bounds, 0.0, 0.1).unwrap();
        (world, spec)
    }

    /// The map whose occupied cells are `cells` moved by (dc, dr); cells
    /// moved off the grid are dropped.
    fn shifted(spec: GridSpec, cells: &[bool], dc: isize, dr: isize) -> BinaryMap {
        let mut out = vec![false; cells.len()];
        for row in 0..spec.height {
            for col in 0..spec.width {
                let (c, r) = (col as isize + dc, row as isize + dr);
                if cells[spec.index(col, row)]
                    && (0..spec.width as isize).contains(&c)
                    && (0..spec.height as isize).contains(&r)
                {
                    out[spec.index(c as usize, r as usize)] = true;
                }
            }
        }
        BinaryMap::from_bools(spec, &out).unwrap()
    }

    #[test]
    fn inside_by_columns_and_rows_is_the_bounds_test_cell_for_cell() {
        // Bounds inside, across and outside the grid, with edges on cell
        // centres (where `<=` matters) and between them.
        let spec = GridSpec::new(crate::Point2::new(-0.3, 0.2), 0.1, 17, 11).unwrap();
        let centre = |k: usize| spec.cell_centre(k, k);
        let (c2, c5, c9) = (centre(2), centre(5), centre(9));
        let edges = [-1.0, c2.x, -0.05, 0.0, c5.x, 0.3, c9.x, 1.3, 5.0];
        let mut mixed = 0;
        for &x0 in &edges {
            for &x1 in &edges {
                for (y0, y1) in [(c2.y, c9.y), (0.45, 1.15), (-1.0, 0.0), (c5.y, 5.0)] {
                    let bounds = Aabb::new((x0, y0), (x1, y1));
                    let inside = Inside::new(&bounds, &spec);
                    let mut n = 0;
                    for row in 0..spec.height {
                        for col in 0..spec.width {
                            let want = bounds.contains(&spec.cell_centre(col, row));
                            assert_eq!(inside.rows[row] && inside.cols[col], want);
                            n += usize::from(want);
                        }
                    }
                    mixed += usize::from(n > 0 && n < spec.len());
                }
            }
        }
        assert!(mixed > 50, "{mixed}");
    }

    #[test]
    fn the_nearest_face_by_blocks_is_the_transform_s() {
        // Grids of a part block, faces sparse, dense and alone (the
        // search then crosses the grid).
        let mut rng = crate::test_rng::Lcg(27);
        for (w, h, per_mille) in [
            (37, 21, 2),
            (50, 50, 50),
            (3, 70, 300),
            (100, 7, 0),
            (16, 33, 1),
        ] {
            let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, w, h).unwrap();
            let share = per_mille as f64 / 1000.0;
            let mut mask: Vec<bool> = (0..w * h).map(|_| rng.unit() < share).collect();
            mask[(rng.unit() * (w * h) as f64) as usize] = true;
            let blocks = FaceBlocks::new(&indices_of(&mask), &spec);
            let transform = distance_transform(&mask, w, h);
            for (i, &d2) in transform.iter().enumerate() {
                assert_eq!(
                    blocks.nearest_d2(i % w, i / w) as f64,
                    d2,
                    "{w} x {h}, cell {i}"
                );
            }
        }
    }

    #[test]
    fn journal_rates_of_hand_made_maps() {
        let (world, spec) = one_wall();
        let faces = world.face_raster(&spec);
        assert_eq!((spec.width, spec.height), (10, 10));
        assert_eq!(faces.iter().filter(|&&f| f).count(), 10);
        let score = |map: &BinaryMap| {
            let m = evaluate(map, &world);
            (m.full_correct_detection_pct, m.empty_correct_detection_pct)
        };
        // The truth itself: 100 / 100.
        assert_eq!(score(&shifted(spec, &faces, 0, 0)), (100.0, 100.0));
        // Nothing: no full cell found, every empty one kept.
        assert_eq!(score(&BinaryMap::empty(spec)), (0.0, 100.0));
        // One row off, across the wall: no full cell, and 10 of the 90
        // empty cells marked.
        let (full, empty) = score(&shifted(spec, &faces, 0, 1));
        assert_eq!(full, 0.0);
        assert!((empty - 100.0 * 80.0 / 90.0).abs() < 1e-12, "{empty}");
        // One column along the wall: 9 of the 10 full cells (the last
        // falls off the grid), no empty cell marked.
        assert_eq!(score(&shifted(spec, &faces, 1, 0)), (90.0, 100.0));
        // Everything occupied: every full cell, no empty one.
        assert_eq!(
            score(&BinaryMap::from_bools(spec, &vec![true; spec.len()]).unwrap()),
            (100.0, 0.0)
        );
        // The earlier measures forgive the one-row shift (3x3 slack); the
        // journal's do not.
        let m = evaluate(&shifted(spec, &faces, 0, 1), &world);
        assert_eq!(m.occupied_detection_pct, 100.0);
    }

    #[test]
    fn the_full_region_is_the_walls_surface_layer() {
        // A solid block filling rows 0-4: full is row 4 alone (rows 0-3 have
        // no free neighbour, the grid's edge is not free space), empty rows
        // 5-9 (50 cells).
        let (mut world, spec) = one_wall();
        world.segments = vec![Segment::new((0.0, 0.5), (1.0, 0.5))];
        world.solids = vec![Aabb::new((0.0, 0.0), (1.0, 0.5))];
        let truth = world.truth_raster(&spec);
        let row =
            |r: usize| -> Vec<bool> { (0..spec.len()).map(|i| i / spec.width == r).collect() };
        let rates = |occ: &[bool]| journal_rates(occ, &truth, &spec, &world);
        let all = |r: DetectionRates| (r.full_pct, r.empty_pct);
        assert_eq!(all(rates(&row(4))), (100.0, 100.0));
        assert_eq!(all(rates(&row(3))), (0.0, 100.0));
        assert_eq!(all(rates(&row(5))), (0.0, 80.0));
    }

    #[test]
    fn radial_samples_left_out_are_off_the_grid() {
        // Lines from centres on, near and far from a 40 x 30 grid, with
        // inner radii before and inside it: no sample outside
        // `samples_on_grid` falls on a cell.
        let spec = GridSpec::new(crate::Point2::new(-1.0, 2.0), 0.05, 40, 30).unwrap();
        let mut rng = crate::test_rng::Lcg(11);
        let mut next = || (rng.next_u64() >> 33) as f64 / (1u64 << 31) as f64;
        for _ in 0..400 {
            let far = [0.5, 3.0, 50.0][(next() * 3.0) as usize];
            let centre = crate::Point2::new(
                -1.0 + (next() - 0.3) * far * 4.0,
                2.0 + (next() - 0.3) * far * 3.0,
            );
            let (s, c) = (next() * std::f64::consts::TAU).sin_cos();
            let inner = next() * far;
            let steps = (next() * 3000.0) as usize;
            let kept = samples_on_grid(&spec, &centre, (c, s), inner, steps);
            for j in (0..=steps).filter(|j| !kept.contains(j)) {
                let r = inner + j as f64 * spec.resolution;
                let p = crate::Point2::new(centre.x + r * c, centre.y + r * s);
                assert!(
                    spec.cell_of(&p).is_none(),
                    "sample {j} of {steps} at {p:?} left out"
                );
            }
        }
    }

    #[test]
    fn first_max_follows_matlab() {
        assert_eq!(first_max_index([0.0, 0.0, 0.0]), 1);
        assert_eq!(first_max_index([0.0, 1.0, 1.0]), 2);
        assert_eq!(first_max_index([0.2, 0.5, 0.9, 0.1]), 3);
        assert_eq!(first_max_index(std::iter::empty()), 1);
    }

    /// [`distance_transform`] with the lower envelope on the columns too,
    /// as it was computed before the sweeps.
    fn distance_transform_by_envelopes(mask: &[bool], width: usize, height: usize) -> Vec<f64> {
        let mut columns = transpose_with(width, height, |i| if mask[i] { 0.0 } else { FAR });
        envelope_lines(&mut columns, height, false);
        let mut grid = transpose_with(height, width, |i| columns[i]);
        envelope_lines(&mut grid, width, true);
        grid
    }

    #[test]
    fn the_column_sweeps_give_the_envelopes_bits() {
        let mut rng = crate::test_rng::Lcg(17);
        // Sizes around the block of columns, densities from none to all,
        // and masks with empty columns and rows.
        for (w, h) in [
            (1, 1),
            (1, 40),
            (40, 1),
            (15, 16),
            (16, 17),
            (33, 50),
            (300, 7),
        ] {
            for density in [0, 1, 20, 200, 1000] {
                let mut mask: Vec<bool> = (0..w * h)
                    .map(|_| rng.unit() * 1000.0 < density as f64)
                    .collect();
                let want = distance_transform_by_envelopes(&mask, w, h);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&distance_transform(&mask, w, h)),
                    bits(&want),
                    "{w} x {h}"
                );
                // Every other column emptied.
                for (i, m) in mask.iter_mut().enumerate() {
                    *m &= i % w % 2 == 0;
                }
                let want = distance_transform_by_envelopes(&mask, w, h);
                assert_eq!(
                    bits(&distance_transform(&mask, w, h)),
                    bits(&want),
                    "{w} x {h}"
                );
            }
        }
    }

    #[test]
    fn distance_transform_matches_brute_force() {
        let (w, h) = (13, 9);
        let mut mask = vec![false; w * h];
        for &(c, r) in &[(0, 0), (5, 4), (12, 8), (7, 1)] {
            mask[r * w + c] = true;
        }
        let dt = distance_transform(&mask, w, h);
        for r in 0..h {
            for c in 0..w {
                let best = mask
                    .iter()
                    .enumerate()
                    .filter(|(_, &m)| m)
                    .map(|(i, _)| {
                        let (cc, rr) = ((i % w) as f64, (i / w) as f64);
                        (cc - c as f64).powi(2) + (rr - r as f64).powi(2)
                    })
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(dt[r * w + c], best, "cell ({c}, {r})");
            }
        }
        assert!(distance_transform(&[false; 6], 3, 2)
            .iter()
            .all(|d| d.is_infinite()));
    }

    #[test]
    fn distance_transform_matches_brute_force_across_transpose_blocks() {
        // Sizes that are not multiples of the transpose's block, sparse and
        // dense masks, and lines without any set cell.
        let mut rng = crate::test_rng::Lcg(5);
        for &(w, h, p) in &[(41, 37, 0.01), (17, 50, 0.2), (1, 33, 0.1), (35, 1, 0.1)] {
            let mask: Vec<bool> = (0..w * h).map(|_| rng.unit() < p).collect();
            let set: Vec<(f64, f64)> = (0..w * h)
                .filter(|&i| mask[i])
                .map(|i| ((i % w) as f64, (i / w) as f64))
                .collect();
            let dt = distance_transform(&mask, w, h);
            for r in 0..h {
                for c in 0..w {
                    let best = set
                        .iter()
                        .map(|&(cc, rr)| (cc - c as f64).powi(2) + (rr - r as f64).powi(2))
                        .fold(f64::INFINITY, f64::min);
                    assert_eq!(dt[r * w + c], best, "{w} x {h}: cell ({c}, {r})");
                }
            }
        }
    }
}
