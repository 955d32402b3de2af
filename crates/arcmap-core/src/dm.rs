//! DM: directional maximum, the thesis's own method (sections 3.5 and 4.1;
//! B. Barshan, IJRR 26(8), 2007).
//!
//! A direction of interest (DOI) is given; the arc map is scanned along it,
//! and each scan line keeps only its maximum cell ("if there exist more than
//! one pixel with the maximum value in the array, the algorithm selects the
//! one encountered first in the DOI"); the rest is blanked.
//!
//! # Cartesian mode (the rooms, `wall_foll_map`)
//! Echoes are split into four groups by the pair's bearing,
//! `floor(mod(b + 45, 360) / 90)` ([`direction_group`]): 0 looks along +x,
//! 1 along +y, 2 along -x, 3 along -y. Each group gets its own arc map (a
//! [`SubMaps`] entry, built outside the timed part as in the thesis, where
//! `tic` follows the `sonarPut5` calls). `maxdisp_dir(g, 0)` processes the
//! +-x groups and `maxdisp_dir(g, 90)` the +-y groups; the function itself
//! is missing from the appendix, so arcmap reads it from the prose:
//! - the +-x groups ([`Doi::Rows`]) are scanned per grid row, the +-y groups
//!   ([`Doi::Cols`]) per column. Only 0 or 90 reaches `maxdisp_dir`, so the
//!   sign of the direction never does: the scan always runs in MATLAB's
//!   index order on the displayed matrix, and ties go to the FIRST maximum
//!   that `max` returns: the leftmost cell of a row, the TOPMOST cell of a
//!   column on the picture (grid row 0 is the bottom, so the highest row
//!   index).
//! - a line without votes stays empty (MATLAB's `max` would return index 1
//!   with value 0; marking that cell would draw a frame around the map).
//! - the four results are summed and `sign`ed (`base_dm_f`, then
//!   `sign(base_dm_f)` when displayed and scored): a binary map.
//!
//! # Radial mode (example 2, the angular scanner)
//! The DOI is radial about the scanner's centre; the thesis converts the arc
//! map to polar coordinates and back (Table 3.1 notes its cost). arcmap
//! samples the grid along rays instead: all echoes in one map; `N =
//! ceil(2 pi R)` rays, `R` the distance in cells from the centre to the
//! farthest grid corner, so adjacent rays are at most one cell apart
//! anywhere in the grid; along a ray, samples one cell apart from the centre
//! outwards, each taking the cell that contains it (nearest cell). A ray
//! keeps its maximum sample (the first from the centre on ties) and marks
//! that cell; rays without votes mark nothing. Sub-maps given for the
//! Cartesian groups are summed (saturating) to the full arc map first.
//!
//! # Windows (floor scale)
//! One maximum per whole scan line keeps one wall per row (or column) and
//! group: enough in a room, where each line meets one wall facing each
//! way, but a floor of many rooms has many walls facing the same way along
//! one line, and all but the strongest vanish (issue 8 measured 32% of the
//! true faces on a 50 m floor). With [`DmParams::window`] set, each line is
//! cut into consecutive windows of that length, counted from where the scan
//! starts (the left of a row, the top of a column, as the whole-line scan
//! runs), and each window keeps its own first maximum.
//!
//! Choices: fixed windows rather than a sliding one, so each window keeps
//! exactly one cell as the whole line did (a sliding maximum keeps every
//! local peak of the clutter) and the cost stays one pass; the length is
//! the caller's, and the sensor's reach is the natural one: a group's arcs
//! pile up at the walls within range of its poses, so two walls facing the
//! same way further apart than the reach fall in different windows. A wall
//! cut by a window edge keeps a cell on each side. The thesis's rooms keep
//! the whole-line default, so their maps are unchanged; a log of a world
//! longer than twice the sensor's reach gets windows of one reach from
//! [`Params::for_scenario`](crate::process::Params::for_scenario) (92 % of
//! the true faces of the 50 m office floor at 2 cm and 10^6 echoes, 96 %
//! with 5 m windows, 34 % with whole lines).
//!
//! # Ties by the curvature of the arcs (chapter 5)
//! The thesis breaks ties by order and proposes, as future work, that
//! "multiple maxima along directional array can be handled according to the
//! general curvature of the arcs intersecting at each pixel" (chapter 5),
//! with no estimator. [`DmTies::Curvature`] reads it as follows. DM rests on
//! the sensor looking along the DOI, so that a surface across the scan line
//! returns its echo from the point where each arc is tangent to it: there
//! the arc's centre of curvature (its transducer) lies straight back along
//! the scan line, and the arc's normal is the scan direction. A cell where
//! arcs merely cross, in front of or beside the surface, sees them bend
//! about centres off the line. So among the cells that share a line's
//! maximum, each is scored by [`tie_alignment`]: the mean, over the arcs of
//! its sub-map through it, of `|cos|` of the angle between the arc's normal
//! at the cell (centre of curvature to cell centre) and the scan direction;
//! the highest score wins, order decides equal scores, and a line with one
//! maximum is untouched. Choices where the text is silent: the mean, not the
//! sum (the votes are equal by construction, so a sum would only add the
//! count again); an ellipse's centre stands in for its centre of curvature
//! (crosstalk arcs are near-circles at room ranges, 9 cm between foci); an
//! arc belongs to the sub-map of its mid-parameter's direction group; the
//! radial mode keeps the order rule. The cost is one more rasterisation of
//! the arcs, paid only when some line has a tie. Default: the thesis's
//! order ([`DmTies::Order`]).
//!
//! # Post-processing
//! Chapter 3: "applying the bridging and dilation operations twice": each
//! of `post_passes` is one `bwmorph(...,'bridge')` then one
//! `bwmorph(...,'dilate')` on the picture ([`crate::morphology`]). The rooms
//! (chapter 4) use none: `base_dm_f` is scored as is.
//!
//! Scan lines run in parallel with rayon (rows as row chunks, columns as
//! bands of columns scanned top to bottom); each line's result depends only
//! on its own cells, so the map does not depend on the thread count.

use crate::arc::ArcOptions;
use crate::echo::Echo;
use crate::geometry::Point2;
use crate::grid::{GridError, GridSpec};
use crate::map::BinaryMap;
use crate::morphology::BitImage;
use crate::votes::{ArcMapError, VoteGrid};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The direction group of a pair bearing (radians, counter-clockwise from
/// +x): `floor(mod(degrees(b) + 45, 360) / 90)`, i.e. 0 = +x, 1 = +y,
/// 2 = -x, 3 = -y, each group spanning [-45, 45) degrees about its axis.
/// MATLAB's unreachable `case 4` folds into 3; a non-finite bearing gives 0.
pub fn direction_group(bearing: f64) -> usize {
    let deg = bearing.to_degrees();
    let g = ((deg + 45.0).rem_euclid(360.0) / 90.0).floor();
    if g.is_finite() && g >= 0.0 {
        (g as usize).min(3)
    } else {
        0
    }
}

/// How a sub-map is scanned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Doi {
    /// Each grid row is a scan line (pairs looking along +-x).
    Rows,
    /// Each grid column is a scan line (pairs looking along +-y).
    Cols,
}

impl Doi {
    /// The scan direction of a [`direction_group`]: rows for 0 and 2,
    /// columns for 1 and 3.
    pub fn of_group(group: usize) -> Doi {
        if group.is_multiple_of(2) {
            Doi::Rows
        } else {
            Doi::Cols
        }
    }
}

/// The arc maps DM works on: one vote grid per direction group, each with
/// its scan direction.
#[derive(Debug, Clone, PartialEq)]
pub struct SubMaps {
    /// The common layout.
    pub spec: GridSpec,
    /// The sub-maps, in group order for [`SubMaps::from_echoes`].
    pub grids: Vec<(Doi, VoteGrid)>,
}

impl SubMaps {
    /// The four Cartesian sub-maps of an echo set (groups 0..4 of
    /// [`direction_group`] of each echo's pair bearing), each built like
    /// [`VoteGrid::from_echoes`]. This is the untimed arc-map building step.
    pub fn from_echoes(
        spec: GridSpec,
        echoes: &[Echo],
        opts: &ArcOptions,
    ) -> Result<SubMaps, ArcMapError> {
        crate::votes::check_echoes(echoes)?;
        let mut groups: [Vec<Echo>; 4] = Default::default();
        for e in echoes {
            groups[direction_group(e.bearing)].push(*e);
        }
        let mut grids = Vec::with_capacity(4);
        for (g, group) in groups.iter().enumerate() {
            grids.push((Doi::of_group(g), VoteGrid::from_echoes(spec, group, opts)?));
        }
        Ok(SubMaps { spec, grids })
    }

    /// Adds one echo's arc to the sub-map of its direction group, as a
    /// robot's loop would (for sub-maps made by [`SubMaps::from_echoes`]:
    /// four, in group order). An echo without an arc is an error and adds
    /// nothing; a single sub-map takes every echo.
    pub fn add_echo(
        &mut self,
        echo: &Echo,
        opts: &ArcOptions,
    ) -> Result<(), crate::echo::EchoError> {
        let arc = crate::arc::Arc::from_echo(echo, opts)?;
        let k = if self.grids.len() == 4 {
            direction_group(echo.bearing)
        } else {
            0
        };
        if let Some((_, grid)) = self.grids.get_mut(k) {
            grid.add_arc(&arc);
        }
        Ok(())
    }

    /// One given arc map scanned along `doi` (e.g. a vote-grid PNG with
    /// `--doi rows|cols`).
    pub fn single(votes: VoteGrid, doi: Doi) -> SubMaps {
        SubMaps {
            spec: votes.spec,
            grids: vec![(doi, votes)],
        }
    }
}

/// The spread of an arc map: the direction along which its votes spread
/// most, and the scan direction perpendicular to it (see
/// [`spread_of`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Direction of the maximum spread, radians in `(-pi/2, pi/2]` from +x.
    pub axis: f64,
    /// The Cartesian scan direction nearest the perpendicular to `axis`:
    /// [`Doi::Cols`] (scan along y) when the spread is nearer x, else
    /// [`Doi::Rows`].
    pub doi: Doi,
}

/// DM without a given direction: the thesis's rule (chapter 5: the DOI is
/// "perpendicular to the direction along which the spread of the collected
/// data is maximum") as an estimator.
///
/// The data are the arc map's cells, each weighted by its votes; their
/// spread is the vote-weighted covariance of the cell centres (`S_xx`,
/// `S_yy`, `S_xy`), and its direction of maximum spread is the principal
/// axis, `axis = atan2(2 S_xy, S_xx - S_yy) / 2`. The DOI is perpendicular
/// to it. DM's kernel scans rows or columns, so the DOI is snapped to the
/// nearer of the two: columns when `|axis| <= 45` degrees (`S_xx >= S_yy`),
/// rows otherwise. Per map: call it on each sub-map of a layout (the four
/// direction groups, or the one map of example 1) to get one direction per
/// group ([`SubMaps::with_auto_doi`]). `None` for a map without votes.
///
/// ```
/// use arcmap_core::dm::{spread_of, Doi};
/// use arcmap_core::{GridSpec, Point2, VoteGrid};
/// // Votes along a horizontal line: spread along x, so scan along y.
/// let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 20, 20).unwrap();
/// let mut v = vec![0u16; 400];
/// for c in 2..18 { v[10 * 20 + c] = 3; }
/// let s = spread_of(&VoteGrid::from_votes(spec, v).unwrap()).unwrap();
/// assert_eq!(s.doi, Doi::Cols);
/// assert!(s.axis.abs() < 1e-9);
/// ```
pub fn spread_of(grid: &VoteGrid) -> Option<Spread> {
    let w = grid.spec.width;
    // Sums about the grid's own cell indices, in f64: exact enough for any
    // grid arcmap allocates (at most 2^28 cells of at most 65535 votes).
    let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (i, &v) in grid.votes.iter().enumerate() {
        if v == 0 {
            continue;
        }
        let (x, y, m) = ((i % w) as f64, (i / w) as f64, f64::from(v));
        n += m;
        sx += m * x;
        sy += m * y;
        sxx += m * x * x;
        syy += m * y * y;
        sxy += m * x * y;
    }
    if n == 0.0 {
        return None;
    }
    let (mx, my) = (sx / n, sy / n);
    let cxx = sxx / n - mx * mx;
    let cyy = syy / n - my * my;
    let cxy = sxy / n - mx * my;
    let mut axis = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    if axis <= -std::f64::consts::FRAC_PI_2 {
        axis += std::f64::consts::PI;
    }
    Some(Spread {
        axis,
        doi: if cxx >= cyy { Doi::Cols } else { Doi::Rows },
    })
}

impl SubMaps {
    /// The same sub-maps, each scanned along the direction [`spread_of`]
    /// finds for it (DM without a given direction, per direction group);
    /// a sub-map without votes keeps its direction.
    pub fn with_auto_doi(mut self) -> SubMaps {
        for (doi, grid) in &mut self.grids {
            if let Some(s) = spread_of(grid) {
                *doi = s.doi;
            }
        }
        self
    }
}

/// Where the scan lines run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DmMode {
    /// Rows and columns of each sub-map, by its [`Doi`] (the rooms, example 1).
    Cartesian,
    /// Rays from `centre` (world frame, metres) over the whole arc map
    /// (example 2's angular scanner).
    Radial {
        /// The scanner's centre.
        centre: Point2,
    },
}

/// How DM chooses among equal maxima of a scan line. See
/// [Ties](self#ties-by-the-curvature-of-the-arcs-chapter-5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DmTies {
    /// The thesis's rule: the maximum met first in the scan order.
    #[default]
    Order,
    /// Chapter 5's proposal: the maximum whose arcs are most nearly
    /// tangent to a surface across the scan line ([`tie_alignment`]);
    /// order among equal scores.
    Curvature,
}

impl DmTies {
    /// `order` or `curvature`.
    pub fn name(self) -> &'static str {
        match self {
            DmTies::Order => "order",
            DmTies::Curvature => "curvature",
        }
    }
}

/// DM parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DmParams {
    /// Scan lines.
    pub mode: DmMode,
    /// Number of (bridge, then dilate) passes after superposition: 0 in the
    /// rooms (chapter 4), 2 in chapter 3's examples.
    pub post_passes: u32,
    /// Cartesian mode at floor scale: take the maximum within windows of
    /// this many metres along each scan line instead of over the whole
    /// line. `None` (the default) is the thesis's whole-line maximum. See
    /// [Windows](self#windows-floor-scale).
    #[serde(default)]
    pub window: Option<f64>,
    /// Ties among a scan line's maxima: [`DmTies::Order`] (the thesis's,
    /// the default) or [`DmTies::Curvature`] (needs the arcs: see
    /// [`directional_maximum_with_arcs`]; Cartesian mode only).
    #[serde(default)]
    pub ties: DmTies,
}

impl Default for DmParams {
    /// The rooms of chapter 4: Cartesian, whole lines, no post-processing.
    fn default() -> Self {
        DmParams {
            mode: DmMode::Cartesian,
            post_passes: 0,
            window: None,
            ties: DmTies::Order,
        }
    }
}

/// Directional maximum: per scan line the first maximum cell of each
/// sub-map, superposed into a binary map, then the post passes.
///
/// ```
/// use arcmap_core::{dm, GridSpec, Point2, VoteGrid};
/// let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 4, 2).unwrap();
/// let votes = VoteGrid::from_votes(spec, vec![1, 3, 3, 0, 0, 0, 0, 0]).unwrap();
/// let sub = dm::SubMaps::single(votes, dm::Doi::Rows);
/// let map = dm::directional_maximum(&sub, &dm::DmParams::default())?;
/// // Row 0: the first of the two 3s; row 1 has no votes and stays empty.
/// assert_eq!(map.values(), [0, 1, 0, 0, 0, 0, 0, 0]);
/// # Ok::<(), arcmap_core::GridError>(())
/// ```
///
/// A sub-map on another layout than `sub.spec` is an error (it used to give
/// an empty map without a word).
pub fn directional_maximum(sub: &SubMaps, params: &DmParams) -> Result<BinaryMap, GridError> {
    check_layout(sub)?;
    let kept = kept_cells(sub, params)?;
    Ok(superpose(sub.spec, &kept, params.post_passes))
}

/// Every sub-map on the sub-maps' layout, or which is not.
fn check_layout(sub: &SubMaps) -> Result<(), GridError> {
    let spec = sub.spec;
    for (k, (_, g)) in sub.grids.iter().enumerate() {
        if g.spec != spec || g.votes.len() != spec.len() {
            return Err(GridError::Invalid(format!(
                "DM sub-map {k} is on a {} x {} grid, the sub-maps' layout is {} x {}",
                g.spec.width, g.spec.height, spec.width, spec.height
            )));
        }
    }
    Ok(())
}

/// [`directional_maximum`] with the arcs at hand, so that
/// [`DmTies::Curvature`] can break ties: each scan line whose maximum is
/// shared by several cells keeps the one with the highest
/// [`tie_alignment`] among the arcs of its sub-map (the first in scan order
/// among equal scores). With [`DmTies::Order`], in radial mode or without
/// arcs, it is [`directional_maximum`] exactly.
///
/// `arcs` are the arcs the sub-maps were built from; with four sub-maps
/// each arc counts in the sub-map of its [`direction_group`], taken from
/// its mid-parameter (the pair's line of sight: [`crate::arc::Arc`]'s span
/// is centred on it); with any other number, every arc counts in every
/// sub-map. `opts` are the options the arcs were drawn with (their clamp,
/// [`ArcOptions::thesis_clamp`], moves cells as in the sub-maps).
pub fn directional_maximum_with_arcs(
    sub: &SubMaps,
    params: &DmParams,
    arcs: &[crate::arc::Arc],
    opts: &ArcOptions,
) -> Result<BinaryMap, GridError> {
    if params.ties == DmTies::Order || arcs.is_empty() || params.mode != DmMode::Cartesian {
        return directional_maximum(sub, params);
    }
    check_layout(sub)?;
    let spec = sub.spec;
    let mut kept = kept_cells(sub, params)?;
    let window = window_cells(params, &spec);
    let four = sub.grids.len() == 4;
    kept.par_iter_mut()
        .zip(sub.grids.par_iter())
        .enumerate()
        .for_each(|(k, (cells, (doi, grid)))| {
            let mine: Vec<&crate::arc::Arc> = arcs
                .iter()
                .filter(|a| !four || direction_group(0.5 * (a.start + a.end)) == k)
                .collect();
            break_ties(cells, grid, *doi, window, &mine, opts);
        });
    Ok(superpose(spec, &kept, params.post_passes))
}

/// How well the arcs through the cell centred at `p` fit a surface across
/// the scan direction `doi` at `p`: the mean over `centres` (the arcs'
/// centres of curvature: a circle's centre, the transducer; an ellipse's
/// centre, the mid-point of its foci, which is within 4.5 cm of either
/// focus for the thesis's pair) of `|n . u|`, where `n` is the unit vector
/// from the centre to `p` (the arc's normal at `p`, exact for a circle) and
/// `u` the scan direction (x for [`Doi::Rows`], y for [`Doi::Cols`]). 1
/// when every arc meets `p` at its point nearest the sensor along the scan
/// line (tangent to a surface across it), near 0 when they pass along the
/// line; 0 without arcs.
pub fn tie_alignment(p: Point2, doi: Doi, centres: &[Point2]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for c in centres {
        let d = p - *c;
        let len = d.norm();
        if len > 0.0 && len.is_finite() {
            let along = match doi {
                Doi::Rows => d.x,
                Doi::Cols => d.y,
            };
            sum += (along / len).abs();
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// The cells of the scan line (or window) that holds `cell`, in scan
/// order: a row from the left, a column from the top of the picture.
fn line_of(cell: usize, spec: &GridSpec, doi: Doi, window: Option<usize>) -> Vec<usize> {
    let (w, h) = (spec.width, spec.height);
    let (col, row) = (cell % w, cell / w);
    match doi {
        Doi::Rows => {
            let (lo, hi) = match window {
                Some(win) => ((col / win) * win, ((col / win) * win + win).min(w)),
                None => (0, w),
            };
            (lo..hi).map(|c| row * w + c).collect()
        }
        Doi::Cols => {
            let (lo, hi) = match window {
                Some(win) => {
                    let top = h - ((h - 1 - row) / win) * win;
                    (top.saturating_sub(win), top)
                }
                None => (0, h),
            };
            (lo..hi).rev().map(|r| r * w + col).collect()
        }
    }
}

/// Replaces each kept cell of `kept` that shares its line's maximum with
/// the tied cell of highest [`tie_alignment`] (the first on equal scores).
fn break_ties(
    kept: &mut [u32],
    grid: &VoteGrid,
    doi: Doi,
    window: Option<usize>,
    arcs: &[&crate::arc::Arc],
    opts: &ArcOptions,
) {
    let spec = grid.spec;
    // The tied cells of every line that has more than one.
    let mut lines: Vec<(usize, Vec<usize>)> = Vec::new();
    for (k, &c) in kept.iter().enumerate() {
        if c == EMPTY_LINE {
            continue;
        }
        let top = grid.votes[c as usize];
        let tied: Vec<usize> = line_of(c as usize, &spec, doi, window)
            .into_iter()
            .filter(|&i| grid.votes[i] == top)
            .collect();
        if tied.len() > 1 {
            lines.push((k, tied));
        }
    }
    if lines.is_empty() {
        return;
    }
    // The centres of the arcs through each tied cell, from one more
    // rasterisation of this sub-map's arcs.
    let mut slot: std::collections::HashMap<usize, Vec<Point2>> = lines
        .iter()
        .flat_map(|(_, t)| t.iter().map(|&i| (i, Vec::new())))
        .collect();
    let mut cells = Vec::new();
    for a in arcs {
        cells.clear();
        crate::raster::rasterize_arc_with(a, &spec, opts, &mut cells);
        for i in &cells {
            if let Some(v) = slot.get_mut(i) {
                v.push(a.centre);
            }
        }
    }
    for (k, tied) in lines {
        let mut best = (f64::NEG_INFINITY, tied[0]);
        for &i in &tied {
            let centre = spec.cell_centre(i % spec.width, i / spec.width);
            let score = tie_alignment(centre, doi, &slot[&i]);
            if score > best.0 {
                best = (score, i);
            }
        }
        kept[k] = best.1 as u32;
    }
}

/// The scan-line width of [`DmParams::window`] in cells, if any.
fn window_cells(params: &DmParams, spec: &GridSpec) -> Option<usize> {
    params
        .window
        .map(|m| (m / spec.resolution).ceil())
        .filter(|w| w.is_finite() && *w >= 1.0)
        .map(|w| (w as usize).max(1))
}

/// Per sub-map, the first maximum of each scan line (the thesis's order).
fn kept_cells(sub: &SubMaps, params: &DmParams) -> Result<Vec<Vec<u32>>, GridError> {
    let spec = sub.spec;
    Ok(match params.mode {
        // All sub-maps in one parallel region (each also splits its lines
        // into tasks); marks are then set in sub-map order.
        DmMode::Cartesian => sub
            .grids
            .par_iter()
            .map(|(doi, grid)| match (doi, window_cells(params, &spec)) {
                (Doi::Rows, None) => row_maxima(grid),
                (Doi::Cols, None) => col_maxima(grid),
                (Doi::Rows, Some(w)) => windowed_row_maxima(grid, w),
                (Doi::Cols, Some(w)) => windowed_col_maxima(grid, w),
            })
            .collect(),
        DmMode::Radial { centre } => match sub.grids.as_slice() {
            [(_, only)] => vec![radial_maxima(only, &centre)],
            grids => {
                let mut total = VoteGrid::new(spec)?;
                for (_, g) in grids {
                    for (t, &v) in total.votes.iter_mut().zip(&g.votes) {
                        *t = t.saturating_add(v);
                    }
                }
                vec![radial_maxima(&total, &centre)]
            }
        },
    })
}

/// The kept cells of every sub-map superposed into a binary map, then the
/// post passes.
fn superpose(spec: GridSpec, kept: &[Vec<u32>], post_passes: u32) -> BinaryMap {
    if post_passes == 0 {
        let mut map = BinaryMap::empty(spec);
        for cells in kept {
            for &c in cells {
                if c != EMPTY_LINE {
                    map.values[c as usize] = 1;
                }
            }
        }
        return map;
    }
    // Post passes on the picture, built straight from the kept cells (no
    // intermediate map to read back).
    let mut img = BitImage::new(spec.width, spec.height);
    for cells in kept {
        for &c in cells {
            if c != EMPTY_LINE {
                let (col, row) = (c as usize % spec.width, c as usize / spec.width);
                img.set(spec.height - 1 - row, col, true);
            }
        }
    }
    // Bridging and dilation are idempotent once nothing changes (a full or
    // an empty picture), so a huge pass count costs no more than needed.
    for _ in 0..post_passes {
        let next = img.bridge().dilate();
        if next == img {
            break;
        }
        img = next;
    }
    img.to_map(spec)
}

/// What [`row_maxima`], [`col_maxima`] and [`radial_maxima`] return for a
/// scan line with no votes: it keeps no cell.
pub const EMPTY_LINE: u32 = u32::MAX;

/// Cells per chunk of the sparse scans: chunks without votes (most of an
/// arc map) are skipped after one vectorised test.
const CHUNK: usize = 128;

/// Cells per parallel task of the scans, at least: below this a task costs
/// more to hand to another thread than to scan (about 100 us on this
/// machine's 2 cores). The room grid's sub-maps (610 000 cells) make two
/// tasks each.
const CELLS_PER_TASK: usize = 1 << 18;

/// Columns per parallel task of [`col_maxima`].
const BAND: usize = 256;

/// The first maximum of a scan line in index order, or `None` for a line
/// without votes. Per chunk, a vectorised maximum; only a chunk whose
/// maximum beats the best so far is searched for its first position, so
/// the earlier cell wins every tie.
fn first_max(line: &[u16]) -> Option<usize> {
    let mut best = 0u16;
    let mut arg = 0usize;
    for (k, chunk) in line.chunks(CHUNK).enumerate() {
        if chunk.iter().fold(0u16, |a, &v| a | v) == 0 {
            continue; // no votes (a cheaper test than the maximum)
        }
        let m = chunk.iter().copied().fold(0u16, u16::max);
        if m > best {
            best = m;
            arg = k * CHUNK + chunk.iter().position(|&v| v == m).unwrap_or(0);
        }
    }
    (best > 0).then_some(arg)
}

/// Per grid row, the index of its first (leftmost) maximum, or [`EMPTY_LINE`]
/// for a row without votes.
pub fn row_maxima(grid: &VoteGrid) -> Vec<u32> {
    let w = grid.spec.width;
    if w == 0 {
        return Vec::new();
    }
    let rows_per_task = CELLS_PER_TASK.div_ceil(w).max(1);
    grid.votes
        .par_chunks(w * rows_per_task)
        .enumerate()
        .flat_map_iter(|(t, rows)| {
            rows.chunks(w)
                .enumerate()
                .map(move |(i, row)| match first_max(row) {
                    Some(c) => ((t * rows_per_task + i) * w + c) as u32,
                    None => EMPTY_LINE,
                })
        })
        .collect()
}

/// Per grid column, the index of its first maximum from the TOP of the
/// picture (highest row index first), or [`EMPTY_LINE`] for a column without
/// votes.
pub fn col_maxima(grid: &VoteGrid) -> Vec<u32> {
    col_maxima_in(grid, 0..grid.spec.height)
}

/// Per grid row, the first (leftmost) maximum of each window of `window`
/// cells from the left; windows without votes keep nothing.
pub fn windowed_row_maxima(grid: &VoteGrid, window: usize) -> Vec<u32> {
    let w = grid.spec.width;
    let window = window.max(1);
    if w == 0 {
        return Vec::new();
    }
    grid.votes
        .par_chunks(w)
        .enumerate()
        .flat_map_iter(|(r, row)| {
            row.chunks(window).enumerate().filter_map(move |(k, part)| {
                first_max(part).map(|c| (r * w + k * window + c) as u32)
            })
        })
        .collect()
}

/// Per grid column, the first maximum from the top of each window of
/// `window` rows counted from the top of the picture; windows without
/// votes keep nothing.
pub fn windowed_col_maxima(grid: &VoteGrid, window: usize) -> Vec<u32> {
    let h = grid.spec.height;
    let window = window.max(1);
    let windows = h.div_ceil(window);
    (0..windows)
        .into_par_iter()
        .flat_map_iter(|k| {
            let top = h - k * window;
            col_maxima_in(grid, top.saturating_sub(window)..top)
                .into_iter()
                .filter(|&c| c != EMPTY_LINE)
        })
        .collect()
}

/// [`col_maxima`] over the rows `rows` only.
fn col_maxima_in(grid: &VoteGrid, rows: std::ops::Range<usize>) -> Vec<u32> {
    let (w, h) = (grid.spec.width, rows.len());
    // Bands of columns: each task keeps a running maximum and its row for
    // its columns and walks the rows from the top down, so every access is
    // along a row; strict `>` keeps the first (topmost) maximum, and chunks
    // without votes are skipped.
    let mut out = vec![EMPTY_LINE; w];
    let bands_per_task = CELLS_PER_TASK.div_ceil(BAND * h.max(1)).max(1);
    out.par_chunks_mut(BAND)
        .with_min_len(bands_per_task)
        .enumerate()
        .for_each(|(b, dst)| {
            let c0 = b * BAND;
            let n = dst.len();
            let mut best = [0u16; BAND];
            let mut arg = [0u32; BAND];
            for r in rows.clone().rev() {
                let row = &grid.votes[r * w + c0..r * w + c0 + n];
                for (k, chunk) in row.chunks(CHUNK).enumerate() {
                    if chunk.iter().fold(0u16, |a, &v| a | v) == 0 {
                        continue;
                    }
                    let best = &mut best[k * CHUNK..k * CHUNK + chunk.len()];
                    let arg = &mut arg[k * CHUNK..k * CHUNK + chunk.len()];
                    for ((&v, b), a) in chunk.iter().zip(best.iter_mut()).zip(arg.iter_mut()) {
                        if v > *b {
                            *b = v;
                            *a = r as u32;
                        }
                    }
                }
            }
            for (i, o) in dst.iter_mut().enumerate() {
                if best[i] > 0 {
                    *o = (arg[i] as usize * w + c0 + i) as u32;
                }
            }
        });
    out
}

/// Per ray from `centre` that can meet the grid, the cell of its first
/// maximum, or [`EMPTY_LINE`] for a ray without votes (see the module docs
/// for the sampling). Rays outside the angle the grid spans from a centre
/// beyond it are not cast: from a centre 1,000 km away (a scanner centre
/// in a log) there are 10^8 rays and all but a few thousand miss the grid.
pub fn radial_maxima(grid: &VoteGrid, centre: &Point2) -> Vec<u32> {
    let spec = grid.spec;
    let (w, h) = (spec.width as f64, spec.height as f64);
    let cx = (centre.x - spec.origin.x) / spec.resolution;
    let cy = (centre.y - spec.origin.y) / spec.resolution;
    if !(cx.is_finite() && cy.is_finite()) {
        return Vec::new();
    }
    let reach = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
        .iter()
        .map(|&(x, y)| (x - cx).hypot(y - cy))
        .fold(0.0, f64::max);
    let rays = ((std::f64::consts::TAU * reach).ceil() as usize).max(4);
    let steps = reach.ceil() as usize;
    // Which 16 x 16 blocks hold any vote: a sample in an empty block is
    // skipped without touching the votes (arc maps are mostly empty).
    const BLOCK: usize = 16;
    let bw = spec.width.div_ceil(BLOCK);
    let mut occupied = vec![false; bw * spec.height.div_ceil(BLOCK)];
    for (r, row) in grid.votes.chunks(spec.width).enumerate() {
        for (k, chunk) in row.chunks(BLOCK).enumerate() {
            if chunk.iter().fold(0u16, |a, &v| a | v) != 0 {
                occupied[(r / BLOCK) * bw + k] = true;
            }
        }
    }
    (ray_range(cx, cy, w, h, rays))
        .into_par_iter()
        .with_min_len(64)
        .map(|k| k % rays)
        .map(|k| {
            let (s, c) = (std::f64::consts::TAU * k as f64 / rays as f64).sin_cos();
            // The samples i = 0..=steps inside the grid: clip the ray's
            // parameter to the box, then walk in 32.32 fixed point (no
            // float-to-integer conversion per sample).
            let (mut lo, mut hi) = (0.0f64, steps as f64);
            for (p, d, size) in [(cx, c, w), (cy, s, h)] {
                if d.abs() < 1e-12 {
                    if p < 0.0 || p >= size {
                        hi = -1.0;
                    }
                } else {
                    let (t0, t1) = ((0.0 - p) / d, (size - p) / d);
                    lo = lo.max(t0.min(t1));
                    hi = hi.min(t0.max(t1));
                }
            }
            let mut best = 0u16;
            let mut cell = EMPTY_LINE;
            if hi < lo {
                return cell;
            }
            const ONE: f64 = (1u64 << 32) as f64;
            let first = lo.ceil().max(0.0) as i64;
            let last = hi.floor().min(steps as f64) as i64;
            let mut fx = ((cx + c * first as f64) * ONE) as i64;
            let mut fy = ((cy + s * first as f64) * ONE) as i64;
            let (dx, dy) = ((c * ONE) as i64, (s * ONE) as i64);
            for _ in first..=last {
                let (col, row) = (fx >> 32, fy >> 32);
                fx += dx;
                fy += dy;
                // Guard the box edges against rounding of the clip.
                if col < 0 || row < 0 || col >= spec.width as i64 || row >= spec.height as i64 {
                    continue;
                }
                let (col, row) = (col as usize, row as usize);
                if !occupied[(row / BLOCK) * bw + col / BLOCK] {
                    continue;
                }
                let idx = row * spec.width + col;
                let v = grid.votes[idx];
                if v > best {
                    best = v;
                    cell = idx as u32;
                }
            }
            cell
        })
        .collect()
}

/// The rays `k` (of `rays`, at angles `TAU k / rays`; counted on past
/// `rays` for a range that wraps) that can meet the box `[0, w] x [0, h]`
/// from `(cx, cy)`: all of them from inside or near the box, else those
/// within the angle its corners span, with two rays of margin for rounding.
fn ray_range(cx: f64, cy: f64, w: f64, h: f64, rays: usize) -> std::ops::Range<usize> {
    use std::f64::consts::TAU;
    let near = cx > -1.0 && cy > -1.0 && cx < w + 1.0 && cy < h + 1.0;
    if near {
        return 0..rays;
    }
    // Angles of the corners about the direction to the box's middle (the
    // box, convex and outside, spans less than half a turn about it).
    let mid = (h / 2.0 - cy).atan2(w / 2.0 - cx);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for (x, y) in [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)] {
        let mut a = (y - cy).atan2(x - cx) - mid;
        a -= TAU * (a / TAU).round();
        lo = lo.min(a);
        hi = hi.max(a);
    }
    let per_ray = TAU / rays as f64;
    let start = ((mid + lo) / per_ray).floor() as i64 - 2;
    let count = (((hi - lo) / per_ray).ceil() as usize + 5).min(rays);
    let start = start.rem_euclid(rays as i64) as usize;
    start..start + count
}

#[cfg(test)]
mod tie_tests {
    use super::*;
    use crate::arc::Arc;

    /// A circular arc of `radius` about `centre`, spanning the beam
    /// (+-12.5 degrees) about `bearing`.
    fn arc(centre: Point2, radius: f64, bearing: f64) -> Arc {
        let half = 12.5f64.to_radians();
        Arc {
            centre,
            a: radius,
            b: radius,
            axis: 0.0,
            start: bearing - half,
            end: bearing + half,
        }
    }

    /// Row 5 of a 30 x 10 grid (1 cm cells) with two equal maxima: A at
    /// column 5, met obliquely by an arc from 40 degrees off the row, and B
    /// at column 20, met by an arc looking straight along the row.
    fn two_maxima() -> (SubMaps, Vec<Arc>, usize, usize) {
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 30, 10).unwrap();
        let (a, b) = (spec.index(5, 5), spec.index(20, 5));
        let mut votes = vec![0u16; spec.len()];
        votes[a] = 2;
        votes[b] = 2;
        votes[spec.index(12, 5)] = 1;
        let grid = VoteGrid::from_votes(spec, votes).unwrap();
        let pa = spec.cell_centre(5, 5);
        let pb = spec.cell_centre(20, 5);
        let oblique = 40f64.to_radians();
        let r = 0.08;
        let arcs = vec![
            arc(
                Point2::new(pa.x - r * oblique.cos(), pa.y - r * oblique.sin()),
                r,
                oblique,
            ),
            arc(Point2::new(pb.x - 0.1, pb.y), 0.1, 0.0),
        ];
        (SubMaps::single(grid, Doi::Rows), arcs, a, b)
    }

    #[test]
    fn curvature_picks_the_cell_its_arcs_are_tangent_at() {
        let (sub, arcs, a, b) = two_maxima();
        let opts = ArcOptions::default();
        let order = DmParams::default();
        let curvature = DmParams {
            ties: DmTies::Curvature,
            ..order
        };
        let by_order = directional_maximum_with_arcs(&sub, &order, &arcs, &opts).unwrap();
        let by_curv = directional_maximum_with_arcs(&sub, &curvature, &arcs, &opts).unwrap();
        // Order: the first maximum met, A; curvature: B, where the arc's
        // centre lies straight back along the row.
        assert_eq!(by_order.values[a], 1);
        assert_eq!(by_order.values[b], 0);
        assert_eq!(by_curv.values[a], 0);
        assert_eq!(by_curv.values[b], 1);
        assert_eq!(by_curv.values.iter().filter(|&&v| v > 0).count(), 1);
        // Without arcs, or with the order rule, it is DM exactly.
        assert_eq!(
            directional_maximum_with_arcs(&sub, &curvature, &[], &opts).unwrap(),
            directional_maximum(&sub, &order).unwrap()
        );
        assert_eq!(by_order, directional_maximum(&sub, &order).unwrap());
    }

    #[test]
    fn alignment_is_the_mean_cosine_to_the_scan_direction() {
        let p = Point2::new(1.0, 1.0);
        assert_eq!(tie_alignment(p, Doi::Rows, &[Point2::new(0.0, 1.0)]), 1.0);
        assert!(tie_alignment(p, Doi::Cols, &[Point2::new(0.0, 1.0)]).abs() < 1e-12);
        let both = tie_alignment(
            p,
            Doi::Rows,
            &[Point2::new(0.0, 1.0), Point2::new(1.0, 0.0)],
        );
        assert!((both - 0.5).abs() < 1e-12);
        assert_eq!(tie_alignment(p, Doi::Rows, &[]), 0.0);
        assert_eq!(tie_alignment(p, Doi::Rows, &[p]), 0.0);
    }

    #[test]
    fn an_arcs_mid_parameter_is_its_pairs_line_of_sight() {
        let opts = ArcOptions::default();
        for deg in [0.0f64, 30.0, 44.0, 46.0, 100.0, 181.0, 260.0, 300.0] {
            let b = deg.to_radians();
            let e = crate::Echo::monostatic(Point2::new(1.0, 1.0), b, 0.218, 0.7).unwrap();
            let a = Arc::from_echo(&e, &opts).unwrap();
            assert_eq!(
                direction_group(0.5 * (a.start + a.end)),
                direction_group(b),
                "{deg}"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(w: usize, h: usize) -> GridSpec {
        GridSpec::new(Point2::new(0.0, 0.0), 0.01, w, h).unwrap()
    }

    use crate::test_rng::Lcg;

    #[test]
    fn windows_are_whole_lines_when_long_enough_and_each_keeps_its_first_maximum() {
        for (w, h, seed) in [(37, 23, 1), (300, 5, 2), (4, 290, 3)] {
            let g = random_grid(w, h, seed);
            let kept = |v: Vec<u32>| {
                v.into_iter()
                    .filter(|&c| c != EMPTY_LINE)
                    .collect::<Vec<_>>()
            };
            assert_eq!(windowed_row_maxima(&g, w), kept(row_maxima(&g)));
            let mut whole = kept(col_maxima(&g));
            whole.sort_unstable();
            let mut windowed = windowed_col_maxima(&g, h + 7);
            windowed.sort_unstable();
            assert_eq!(windowed, whole);
            // Windows of 5: each is the first maximum of its own cells.
            for c in windowed_row_maxima(&g, 5) {
                let (col, row) = (c as usize % w, c as usize / w);
                let start = col / 5 * 5;
                let part = &g.votes[row * w + start..row * w + (start + 5).min(w)];
                let m = *part.iter().max().unwrap();
                assert_eq!(part.iter().position(|&v| v == m), Some(col - start));
            }
            for c in windowed_col_maxima(&g, 5) {
                let (col, row) = (c as usize % w, c as usize / w);
                // Windows of rows counted from the top.
                let k = (h - 1 - row) / 5;
                let (lo, hi) = ((h - k * 5).saturating_sub(5), h - k * 5);
                let col_votes: Vec<u16> = (lo..hi).rev().map(|r| g.votes[r * w + col]).collect();
                let m = *col_votes.iter().max().unwrap();
                assert_eq!(col_votes.iter().position(|&v| v == m), Some(hi - 1 - row));
            }
        }
    }

    fn random_grid(w: usize, h: usize, seed: u64) -> VoteGrid {
        let mut rng = Lcg(seed);
        let votes = (0..w * h)
            .map(|_| {
                let x = (rng.next_u64() >> 33) % 10;
                if x < 6 {
                    0
                } else {
                    (x - 5) as u16
                }
            })
            .collect();
        VoteGrid::from_votes(spec(w, h), votes).unwrap()
    }

    #[test]
    fn direction_groups() {
        let d = |deg: f64| direction_group(deg.to_radians());
        assert_eq!(d(0.0), 0);
        assert_eq!(d(44.9), 0);
        assert_eq!(d(45.0), 1);
        assert_eq!(d(90.0), 1);
        assert_eq!(d(135.0), 2);
        assert_eq!(d(180.0), 2);
        assert_eq!(d(-180.0), 2);
        assert_eq!(d(225.0), 3);
        assert_eq!(d(-90.0), 3);
        assert_eq!(d(-45.0), 0);
        assert_eq!(d(-45.1), 3);
        assert_eq!(d(314.9), 3);
        assert_eq!(d(360.0 + 91.0), 1);
        assert_eq!(direction_group(f64::NAN), 0);
        assert_eq!(Doi::of_group(0), Doi::Rows);
        assert_eq!(Doi::of_group(3), Doi::Cols);
    }

    #[test]
    fn at_most_one_cell_per_line_and_ties_as_documented() {
        for (w, h, doi) in [
            (37, 23, Doi::Rows),
            (37, 23, Doi::Cols),
            (300, 150, Doi::Rows),
            (300, 150, Doi::Cols),
        ] {
            let g = random_grid(w, h, 5 + w as u64);
            let map = directional_maximum(&SubMaps::single(g.clone(), doi), &DmParams::default())
                .unwrap();
            match doi {
                Doi::Rows => {
                    for r in 0..h {
                        let row = &g.votes[r * w..(r + 1) * w];
                        let kept: Vec<usize> =
                            (0..w).filter(|&c| map.values[r * w + c] > 0).collect();
                        let max = *row.iter().max().unwrap();
                        if max == 0 {
                            assert!(kept.is_empty());
                        } else {
                            let first = row.iter().position(|&v| v == max).unwrap();
                            assert_eq!(kept, vec![first], "row {r}");
                        }
                    }
                }
                Doi::Cols => {
                    for c in 0..w {
                        let col: Vec<u16> = (0..h).map(|r| g.votes[r * w + c]).collect();
                        let kept: Vec<usize> =
                            (0..h).filter(|&r| map.values[r * w + c] > 0).collect();
                        let max = *col.iter().max().unwrap();
                        if max == 0 {
                            assert!(kept.is_empty());
                        } else {
                            // Topmost on the picture: the highest row index.
                            let top = (0..h).rev().find(|&r| col[r] == max).unwrap();
                            assert_eq!(kept, vec![top], "col {c}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn known_small_case_with_empty_lines_and_superposition() {
        // 4 x 3 grid, rows listed bottom (row 0) first.
        let rows = VoteGrid::from_votes(
            spec(4, 3),
            vec![
                2, 5, 5, 1, // row 0: tie at cols 1, 2 -> col 1
                0, 0, 0, 0, // row 1: empty
                0, 0, 0, 7, // row 2: col 3
            ],
        )
        .unwrap();
        let cols = VoteGrid::from_votes(
            spec(4, 3),
            vec![
                4, 0, 1, 0, // row 0
                4, 0, 0, 0, // row 1
                1, 0, 1, 0, // row 2 (top)
            ],
        )
        .unwrap();
        // Col 0: tie 4 at rows 0, 1 -> row 1 (topmost); col 1 empty; col 2:
        // tie 1 at rows 0, 2 -> row 2; col 3 empty.
        let sub = SubMaps {
            spec: spec(4, 3),
            grids: vec![(Doi::Rows, rows), (Doi::Cols, cols)],
        };
        let map = directional_maximum(&sub, &DmParams::default()).unwrap();
        #[rustfmt::skip]
        let expect = vec![
            0, 1, 0, 0,
            1, 0, 0, 0,
            0, 0, 1, 1,
        ];
        assert_eq!(map.values, expect);
    }

    #[test]
    fn parallel_equals_one_thread() {
        let sub = SubMaps {
            spec: spec(700, 300),
            grids: (0..4)
                .map(|g| (Doi::of_group(g), random_grid(700, 300, 10 + g as u64)))
                .collect(),
        };
        let radial = DmParams {
            mode: DmMode::Radial {
                centre: Point2::new(3.0, 1.2),
            },
            post_passes: 2,
            window: None,
            ties: DmTies::Order,
        };
        let run = |n: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| {
                    (
                        directional_maximum(&sub, &DmParams::default()).unwrap(),
                        directional_maximum(&sub, &radial).unwrap(),
                    )
                })
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(4));
    }

    #[test]
    fn rays_left_out_miss_the_grid() {
        // From centres around and far beyond a 30 x 20 box, every ray
        // outside `ray_range` misses it (slab test, as `radial_maxima`
        // clips its rays).
        let (w, h) = (30.0, 20.0);
        let mut rng = Lcg(7);
        for _ in 0..300 {
            let scale = [1.0, 10.0, 1e3, 1e6][((rng.next_u64() >> 33) % 4) as usize];
            let u = |r: &mut Lcg| ((r.next_u64() >> 33) % 2001) as f64 / 1000.0 - 1.0;
            let (cx, cy) = (
                15.0 + u(&mut rng) * 40.0 * scale,
                10.0 + u(&mut rng) * 40.0 * scale,
            );
            let reach = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
                .iter()
                .map(|&(x, y): &(f64, f64)| (x - cx).hypot(y - cy))
                .fold(0.0, f64::max);
            let rays = ((std::f64::consts::TAU * reach).ceil() as usize).max(4);
            let range = ray_range(cx, cy, w, h, rays);
            let inside: std::collections::HashSet<usize> =
                range.clone().map(|k| k % rays).collect();
            assert!(range.len() <= rays);
            // Sample the rays left out (all of them when there are few).
            let stride = (rays / 5000).max(1);
            for k in (0..rays).step_by(stride).filter(|k| !inside.contains(k)) {
                let (s, c) = (std::f64::consts::TAU * k as f64 / rays as f64).sin_cos();
                let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
                for (p, d, size) in [(cx, c, w), (cy, s, h)] {
                    if d.abs() < 1e-12 {
                        if p < -1e-6 || p > size + 1e-6 {
                            hi = -1.0;
                        }
                    } else {
                        let (t0, t1) = ((-1e-6 - p) / d, (size + 1e-6 - p) / d);
                        lo = lo.max(t0.min(t1));
                        hi = hi.min(t0.max(t1));
                    }
                }
                assert!(hi < lo, "ray {k} of {rays} from ({cx}, {cy}) meets the box");
            }
        }
    }

    #[test]
    fn radial_keeps_one_cell_per_ray_first_from_centre() {
        // Two rings of equal votes about the centre: every ray meets the
        // inner ring first, so only inner-ring cells are kept.
        let s = spec(101, 101);
        let mut g = VoteGrid::new(s).unwrap();
        for r in 0..101 {
            for c in 0..101 {
                let d = ((c as f64 + 0.5 - 50.5).powi(2) + (r as f64 + 0.5 - 50.5).powi(2)).sqrt();
                if (20.0..21.5).contains(&d) || (35.0..36.5).contains(&d) {
                    g.votes[r * 101 + c] = 3;
                }
            }
        }
        let centre = Point2::new(0.505, 0.505);
        let kept = radial_maxima(&g, &centre);
        let map = directional_maximum(
            &SubMaps::single(g.clone(), Doi::Rows),
            &DmParams {
                mode: DmMode::Radial { centre },
                post_passes: 0,
                window: None,
                ties: DmTies::Order,
            },
        )
        .unwrap();
        assert!(
            kept.iter().all(|&c| c != EMPTY_LINE),
            "every ray crosses the rings"
        );
        let mut inner = 0;
        for (i, &v) in map.values.iter().enumerate() {
            if v > 0 {
                let (c, r) = (i % 101, i / 101);
                let d = ((c as f64 + 0.5 - 50.5).powi(2) + (r as f64 + 0.5 - 50.5).powi(2)).sqrt();
                assert!(d < 22.0, "outer-ring cell kept at distance {d}");
                inner += 1;
            }
        }
        // Rays are dense enough to reach most inner-ring cells.
        let ring = g.votes.iter().filter(|&&v| v > 0).count();
        assert!(inner * 3 > ring / 2, "{inner} of {ring}");
        // An empty grid keeps nothing.
        let empty = VoteGrid::new(s).unwrap();
        assert!(radial_maxima(&empty, &centre)
            .iter()
            .all(|&c| c == EMPTY_LINE));
    }

    #[test]
    fn post_passes_bridge_then_dilate() {
        // Two kept cells with a one-cell gap: bridging joins them, dilation
        // thickens to a 3-row band.
        let g = VoteGrid::from_votes(
            spec(7, 5),
            vec![
                0, 0, 0, 0, 0, 0, 0, //
                0, 0, 0, 0, 0, 0, 0, //
                0, 0, 0, 0, 0, 0, 0, //
                0, 0, 0, 0, 0, 0, 0, //
                0, 0, 0, 0, 0, 0, 0,
            ],
        )
        .unwrap();
        let mut rows = g.clone();
        rows.votes[2 * 7 + 2] = 1;
        let mut cols = g;
        cols.votes[2 * 7 + 4] = 1;
        let sub = SubMaps {
            spec: spec(7, 5),
            grids: vec![(Doi::Rows, rows), (Doi::Cols, cols)],
        };
        let map = directional_maximum(
            &sub,
            &DmParams {
                mode: DmMode::Cartesian,
                post_passes: 1,
                window: None,
                ties: DmTies::Order,
            },
        )
        .unwrap();

        // Any number of passes ends once the picture stops changing (here
        // full after a few): a count from a flag is no loop bound.
        let passes = |n: u32| {
            directional_maximum(
                &sub,
                &DmParams {
                    mode: DmMode::Cartesian,
                    post_passes: n,
                    window: None,
                    ties: DmTies::Order,
                },
            )
            .unwrap()
        };
        let saturated = passes(20);
        assert!(saturated.values.iter().all(|&v| v == 1));
        assert_eq!(passes(u32::MAX), saturated);

        // Sub-maps on different grids: an error, not an empty map.
        let other = VoteGrid::new(spec(5, 4)).unwrap();
        let mut mixed = sub.clone();
        mixed.grids.push((Doi::Rows, other));
        assert!(matches!(
            directional_maximum(&mixed, &DmParams::default()),
            Err(GridError::Invalid(_))
        ));
        let occupied: Vec<(usize, usize)> = (0..35)
            .filter(|&i| map.values[i] > 0)
            .map(|i| (i % 7, i / 7))
            .collect();
        let expect: Vec<(usize, usize)> =
            (1..4).flat_map(|r| (1..6).map(move |c| (c, r))).collect();
        let mut occ = occupied.clone();
        occ.sort_by_key(|&(c, r)| (r, c));
        assert_eq!(occ, expect);
    }

    #[test]
    fn sub_maps_group_echoes_by_bearing() {
        use crate::echo::Firing;
        let mk = |bearing: f64| Echo {
            time: 0.0,
            pair_id: 0,
            firing: Firing::Aa,
            transmitter: Point2::new(1.0, 1.0),
            receiver: Point2::new(1.0, 1.0),
            pair_position: Point2::new(1.0, 1.0),
            bearing,
            half_beamwidth: 0.2,
            path_length: 1.0,
        };
        let echoes: Vec<Echo> = [0.0, 1.6, 1.5, 3.1, -1.5].iter().map(|&b| mk(b)).collect();
        let sub = SubMaps::from_echoes(spec(200, 200), &echoes, &ArcOptions::default()).unwrap();
        let max: Vec<u16> = sub.grids.iter().map(|(_, g)| g.max_vote()).collect();
        assert_eq!(max, vec![1, 2, 1, 1]);
        let dois: Vec<Doi> = sub.grids.iter().map(|(d, _)| *d).collect();
        assert_eq!(dois, vec![Doi::Rows, Doi::Cols, Doi::Rows, Doi::Cols]);
    }
}
