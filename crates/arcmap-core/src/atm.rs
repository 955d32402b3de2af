//! ATM: the arc-transversal median (Choset, Nagatani and Lazar, "The
//! arc-transversal median algorithm: a geometric approach to increasing
//! ultrasonic sensor azimuth accuracy", IEEE T-RA 19(3):513-521, 2003;
//! thesis section 3.4 and the MATLAB `wall_foll_map`).
//!
//! Each echo's arc is a uniform distribution of where the reflector may be.
//! The published algorithm 1) intersects each arc with the other arcs,
//! 2) keeps only the *transversal* intersections, where the arcs cross at an
//! angle above a threshold, and 3) takes the median of those intersections
//! along the arc as the arc's point of reflection: one point per echo.
//!
//! # The published variant ([`AtmVariant::Published`], the default)
//! - **Intersections, geometrically.** Two circular (monostatic) arcs are
//!   intersected analytically. Where an elliptical (bistatic) arc takes
//!   part, each arc is first replaced by the circle through its two ends and
//!   its mid-point (for the flat crosstalk ellipses, with `d >> 9 cm`, this
//!   circle is within a millimetre or so of the arc); the circles'
//!   intersections are then refined by Newton's method on the exact
//!   parametric curves (`point_at(t1) = point_at(t2)`, 2x2 solve) to machine
//!   precision. A crossing that the circles miss while the exact arcs have
//!   it is a near-tangent one (angle of order `sqrt(deviation / radius)`,
//!   a few degrees), which the transversality test would reject anyway.
//!   Every intersection is checked against both arcs' exact spans.
//! - **Transversality.** The crossing angle is the angle between the two
//!   tangent lines at the intersection, in `[0, 90]` degrees; kept when above
//!   `min_crossing_angle`. The paper's numerical threshold could not be
//!   retrieved here; the default, 10 degrees, is chosen so that arcs of
//!   neighbouring wall-following poses (1.4 cm apart at 20-50 cm, crossing at
//!   2-4 degrees, where a millimetre of range noise moves the crossing by
//!   centimetres) are rejected, while crossings of arcs from poses 5 cm or
//!   more apart (the azimuth information ATM is after) are kept.
//! - **The median.** Of the intersection parameters `t` along the arc (the
//!   azimuth of the reflector seen from the sensor); for an even count, the
//!   mean of the two middle ones (as MATLAB's `median`). The point is
//!   `point_at(median)`, which stays on the arc.
//! - **Arcs without transversal intersections** are dropped by default:
//!   ATM's premise is that a lone arc carries no azimuth information (this is
//!   also what the thesis's code does). [`IsolatedArcs::Midpoint`] uses the
//!   mid-point instead, as the thesis's text says.
//! - **No all-pairs scan.** Arcs are indexed in a uniform bucket grid of
//!   their bounding boxes (bucket edge: a third of the mean arc extent);
//!   each unordered pair whose boxes overlap is intersected once, in
//!   parallel over the first arc; the crossings are then distributed to both
//!   arcs in arc order, so the result does not depend on the thread count.
//!   Before any trigonometry, the stand-in circles' crossing is tested with
//!   dot and cross products against both spans and the threshold (exact for
//!   circles, with margins of 0.1 rad and 0.05 rad for ellipses), which
//!   rejects most pairs (neighbouring poses' arcs cross at a few degrees).
//! - **Bounded work per arc.** Every crossing of every pair is needed for an
//!   exact median, and their number grows with the square of the arc
//!   density (the same poses measured ten times give a hundred times the
//!   crossings). [`AtmParams::max_partners`] caps the partners intersected
//!   per arc with an even, deterministic subsample; the default (400)
//!   changes no point on room 1 with wall following (checked by the
//!   `atm_bu` bench), so thesis-sized maps stay exact.
//!
//! # The thesis's variant ([`AtmVariant::ThesisSharedCells`])
//! As `wall_foll_map` computes it: an arc's "intersections" are the cells of
//! its raster that other arcs' rasters also pass (counted once per other
//! arc, as the MATLAB loop over all arcs' pixels does; the printed condition
//! `(sc1==arc) || (sc2==pix)` is read as the OCR-damaged "another arc"), the
//! median is taken of the column and of the row indices separately, and
//! each is `fix`ed (truncated) to a cell index, on the picture's indices
//! (row 1 at the top, as MATLAB indexes the matrix). No transversality test.
//!
//! The map ([`transversal_median`]) has the cells of the points; the thesis
//! dilates it with a 3x3 square after timing and before scoring
//! ([`dilate_for_scoring`]).

use crate::arc::Arc;
use crate::geometry::{Point2, Vector2};
use crate::grid::GridSpec;
use crate::map::{BinaryMap, Map, Occupancy};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Which ATM to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AtmVariant {
    /// Choset, Nagatani and Lazar's: geometric transversal intersections,
    /// median along the arc.
    Published,
    /// The thesis's code: shared raster cells, per-coordinate median.
    ThesisSharedCells,
}

/// What to do with arcs that have no (transversal) intersection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IsolatedArcs {
    /// Give them no point (the thesis's code, and ATM's premise).
    Drop,
    /// Use the arc's mid-point (the thesis's text: "center-of-line").
    Midpoint,
}

/// Parameters of ATM.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AtmParams {
    /// Which variant.
    pub variant: AtmVariant,
    /// Smallest crossing angle of a transversal intersection, radians
    /// (default 10 degrees; see the module docs). Ignored by
    /// [`AtmVariant::ThesisSharedCells`].
    pub min_crossing_angle: f64,
    /// What to do with arcs without intersections.
    pub isolated: IsolatedArcs,
    /// Most partner arcs intersected with each arc (over the arcs after it
    /// in input order whose boxes overlap its box); beyond that, an evenly
    /// strided deterministic subsample. `None`: all (exact, but the number
    /// of crossings, hence the cost, grows with the square of the arc
    /// density). Default [`DEFAULT_MAX_PARTNERS`]: not reached on room 1
    /// with wall following; bounds the pair work when echoes pile up.
    pub max_partners: Option<usize>,
}

impl Default for AtmParams {
    fn default() -> Self {
        AtmParams {
            variant: AtmVariant::Published,
            min_crossing_angle: DEFAULT_MIN_CROSSING_ANGLE_DEG.to_radians(),
            isolated: IsolatedArcs::Drop,
            max_partners: Some(DEFAULT_MAX_PARTNERS),
        }
    }
}

/// The default cap on partners per arc (see [`AtmParams::max_partners`]).
pub const DEFAULT_MAX_PARTNERS: usize = 400;

/// The default transversality threshold, degrees.
pub const DEFAULT_MIN_CROSSING_ANGLE_DEG: f64 = 10.0;

/// The reflection point of each arc (same order), `None` where the arc has
/// none (no intersection and [`IsolatedArcs::Drop`], or an invalid arc).
///
/// ```
/// use arcmap_core::{Arc, GridSpec, Point2};
/// use arcmap_core::atm::{reflection_points, AtmParams};
/// // Two unit circles about (0, 0) and (1.2, 0) cross at (0.6, 0.8).
/// let p = Point2::new(0.6, 0.8);
/// let arc = |c: Point2| {
///     let d = p - c;
///     let t = d.y.atan2(d.x);
///     Arc { centre: c, a: d.norm(), b: d.norm(), axis: 0.0, start: t - 0.2, end: t + 0.2 }
/// };
/// let arcs = [arc(Point2::new(0.0, 0.0)), arc(Point2::new(1.2, 0.0))];
/// let spec = GridSpec::new(Point2::new(-1.0, -1.0), 0.01, 300, 300).unwrap();
/// let pts = reflection_points(&arcs, &spec, &AtmParams::default());
/// assert!((pts[0].unwrap() - p).norm() < 1e-9);
/// ```
pub fn reflection_points(arcs: &[Arc], spec: &GridSpec, params: &AtmParams) -> Vec<Option<Point2>> {
    match params.variant {
        AtmVariant::Published => published(arcs, params),
        AtmVariant::ThesisSharedCells => thesis_shared_cells(arcs, spec, params),
    }
}

/// The ATM map: value 1 in the cell of each reflection point, undilated
/// (what the thesis times).
pub fn transversal_median(arcs: &[Arc], spec: &GridSpec, params: &AtmParams) -> BinaryMap {
    let mut map = BinaryMap::empty(*spec);
    for p in reflection_points(arcs, spec, params).into_iter().flatten() {
        if let Some((c, r)) = spec.cell_of(&p) {
            map.values[spec.index(c, r)] = 1;
        }
    }
    map
}

/// The ATM map as the thesis scores it: dilated with a 3x3 square
/// (`bwmorph(base_atm,'dilate')`, after timing). Cells become 1 where any
/// cell of their 3x3 neighbourhood is occupied.
pub fn dilate_for_scoring<T: Occupancy>(map: &Map<T>) -> BinaryMap {
    crate::morphology::dilate_map(map)
}

// ---------------------------------------------------------------------------
// The published variant.

/// An arc prepared for intersection: its bounding box and the circle that
/// stands in for it while looking for candidates.
#[derive(Debug, Clone, Copy)]
struct Prepared {
    arc: Arc,
    min: Point2,
    max: Point2,
    circle_centre: Point2,
    circle_radius: f64,
    exact_circle: bool,
    /// Unit direction from the circle's centre to the arc's mid-point, and
    /// the cosine of the arc's half-span about that centre (widened by a
    /// margin for ellipses): the cheap span test of the prefilter.
    mid_dir: Vector2,
    cos_half_span: f64,
    /// Sine and cosine of the major axis' direction.
    axis_sin: f64,
    axis_cos: f64,
}

fn prepare(arc: &Arc) -> Option<Prepared> {
    if !arc.is_well_formed() {
        return None;
    }
    // Bounding box from samples, padded by the largest sagitta between two
    // samples (radius of curvature at most a^2 / b).
    const SAMPLES: usize = 24;
    let span = (arc.end - arc.start).min(TAU);
    let dt = span / SAMPLES as f64;
    let mut min = arc.point_at(arc.start);
    let mut max = min;
    for k in 1..=SAMPLES {
        let p = arc.point_at(arc.start + dt * k as f64);
        min = Point2::new(min.x.min(p.x), min.y.min(p.y));
        max = Point2::new(max.x.max(p.x), max.y.max(p.y));
    }
    let rc = arc.a * arc.a / arc.b.min(arc.a);
    let pad = rc * (1.0 - (dt / 2.0).cos()) + 1e-9 * (1.0 + rc);
    let min = Point2::new(min.x - pad, min.y - pad);
    let max = Point2::new(max.x + pad, max.y + pad);
    let exact_circle = arc.is_circle();
    let (circle_centre, circle_radius) = if exact_circle {
        (arc.centre, arc.a)
    } else {
        let mid = (arc.start + arc.end) / 2.0;
        circumcircle(
            arc.point_at(arc.start),
            arc.point_at(mid),
            arc.point_at(arc.end),
        )
        .unwrap_or((arc.centre, (arc.a + arc.b) / 2.0))
    };
    let mid = arc.point_at((arc.start + arc.end) / 2.0);
    let to_mid = mid - circle_centre;
    let mid_dir = to_mid / to_mid.norm().max(1e-300);
    let half = if exact_circle {
        span / 2.0 + 1e-9
    } else {
        let e = arc.point_at(arc.start) - circle_centre;
        let f = arc.point_at(arc.end) - circle_centre;
        let h = |v: Vector2| {
            (mid_dir.x * v.y - mid_dir.y * v.x)
                .atan2(mid_dir.dot(&v))
                .abs()
        };
        h(e).max(h(f)) + SPAN_MARGIN
    };
    let cos_half_span = if half >= std::f64::consts::PI {
        -2.0
    } else {
        half.cos()
    };
    Some(Prepared {
        arc: *arc,
        min,
        max,
        circle_centre,
        circle_radius,
        exact_circle,
        mid_dir,
        cos_half_span,
        axis_sin: arc.axis.sin(),
        axis_cos: arc.axis.cos(),
    })
}

/// The circle through three points, `None` when they are (nearly) collinear.
fn circumcircle(p: Point2, q: Point2, r: Point2) -> Option<(Point2, f64)> {
    let b = q - p;
    let c = r - p;
    let d = 2.0 * (b.x * c.y - b.y * c.x);
    if d.abs() < 1e-15 {
        return None;
    }
    let b2 = b.norm_squared();
    let c2 = c.norm_squared();
    let ux = (c.y * b2 - b.y * c2) / d;
    let uy = (b.x * c2 - c.x * b2) / d;
    let centre = p + Vector2::new(ux, uy);
    Some((centre, Vector2::new(ux, uy).norm()))
}

/// The (up to two) intersections of two circles.
fn circle_circle(c1: Point2, r1: f64, c2: Point2, r2: f64) -> ([Point2; 2], usize) {
    let d = c2 - c1;
    let dist2 = d.norm_squared();
    let none = ([c1, c1], 0);
    if dist2 == 0.0 {
        return none;
    }
    let dist = dist2.sqrt();
    if dist > r1 + r2 || dist < (r1 - r2).abs() {
        return none;
    }
    let along = (r1 * r1 - r2 * r2 + dist2) / (2.0 * dist);
    let h2 = r1 * r1 - along * along;
    if h2 < 0.0 {
        return none;
    }
    let h = h2.sqrt();
    let u = d / dist;
    let base = c1 + u * along;
    let perp = Vector2::new(-u.y, u.x);
    if h == 0.0 {
        ([base, base], 1)
    } else {
        ([base + perp * h, base - perp * h], 2)
    }
}

/// The parameter of (the point of the arc's full curve nearest in angle to)
/// `p`.
fn parameter_of(arc: &Arc, p: &Point2) -> f64 {
    let (s, c) = arc.axis.sin_cos();
    let d = p - arc.centre;
    let x = c * d.x + s * d.y;
    let y = -s * d.x + c * d.y;
    arc.axis + (y / arc.b).atan2(x / arc.a)
}

/// `t` moved by whole turns into the arc's span, if it lies there (with a
/// rounding tolerance).
fn in_span(arc: &Arc, t: f64) -> Option<f64> {
    const TOL: f64 = 1e-12;
    let u = arc.start + (t - arc.start).rem_euclid(TAU);
    if u <= arc.end + TOL {
        return Some(u.min(arc.end));
    }
    if u - TAU >= arc.start - TOL {
        return Some(arc.start);
    }
    None
}

/// Point and tangent of a prepared arc at `t`, with one `sin_cos`.
#[inline]
fn eval(p: &Prepared, t: f64) -> (Point2, Vector2) {
    let (s, c) = (t - p.arc.axis).sin_cos();
    let (su, cu) = (p.axis_sin, p.axis_cos);
    let (x, y) = (p.arc.a * c, p.arc.b * s);
    let (tx, ty) = (-p.arc.a * s, p.arc.b * c);
    (
        p.arc.centre + Vector2::new(cu * x - su * y, su * x + cu * y),
        Vector2::new(cu * tx - su * ty, su * tx + cu * ty),
    )
}

/// Newton's method on `A(t1) = B(t2)` from `(t1, t2)`; the solution and the
/// two tangents there.
fn refine(
    a: &Prepared,
    b: &Prepared,
    mut t1: f64,
    mut t2: f64,
) -> Option<(f64, f64, Vector2, Vector2)> {
    let scale = a.arc.a.max(b.arc.a);
    for _ in 0..12 {
        let (pa, j1) = eval(a, t1);
        let (pb, tb) = eval(b, t2);
        let f = pa - pb;
        if f.norm() <= 1e-12 * (1.0 + scale) {
            return Some((t1, t2, j1, tb));
        }
        let j2 = -tb;
        let det = j1.x * j2.y - j1.y * j2.x;
        if det.abs() < 1e-14 * (1.0 + scale * scale) {
            return None;
        }
        // Solve [j1 j2] (d1, d2) = -f.
        t1 += (-f.x * j2.y + f.y * j2.x) / det;
        t2 += (-j1.x * f.y + j1.y * f.x) / det;
    }
    None
}

/// Span margin of the prefilter for arcs that are not exact circles,
/// radians: far more than a stand-in circle's crossing can move.
const SPAN_MARGIN: f64 = 0.1;
/// Angle margin of the prefilter for pairs with an ellipse, radians.
const ANGLE_MARGIN: f64 = 0.05;

/// Cheap test on the stand-in circles' crossing `p`: could it be a
/// transversal crossing within both spans? Exact for two circles (up to
/// rounding; the exact tests follow), conservative with margins otherwise.
fn may_cross(a: &Prepared, b: &Prepared, p: &Point2, tan_min: f64) -> bool {
    let u = p - a.circle_centre;
    let v = p - b.circle_centre;
    if u.dot(&a.mid_dir) < a.cos_half_span * a.circle_radius
        || v.dot(&b.mid_dir) < b.cos_half_span * b.circle_radius
    {
        return false;
    }
    // The tangents are normal to the radii: their angle is the radii's.
    let cross = (u.x * v.y - u.y * v.x).abs();
    let dot = u.dot(&v).abs();
    cross >= tan_min * dot
}

/// The transversal intersections of two prepared arcs, as parameter pairs.
fn transversal_crossings(a: &Prepared, b: &Prepared, min_angle: f64, out: &mut Vec<(f64, f64)>) {
    crossings_with(a, b, min_angle, true, out)
}

fn crossings_with(
    a: &Prepared,
    b: &Prepared,
    min_angle: f64,
    prefilter: bool,
    out: &mut Vec<(f64, f64)>,
) {
    let (pts, n) = circle_circle(
        a.circle_centre,
        a.circle_radius,
        b.circle_centre,
        b.circle_radius,
    );
    let exact = a.exact_circle && b.exact_circle;
    let pre_angle = if exact {
        min_angle - 1e-9
    } else {
        min_angle - ANGLE_MARGIN
    };
    let tan_min = if pre_angle > 0.0 {
        pre_angle.tan()
    } else {
        0.0
    };
    for p in &pts[..n] {
        if prefilter && !may_cross(a, b, p, tan_min) {
            continue;
        }
        let (t1, t2, angle) = if exact {
            let u = p - a.circle_centre;
            let v = p - b.circle_centre;
            let angle = (u.x * v.y - u.y * v.x).abs().atan2(u.dot(&v).abs());
            (parameter_of(&a.arc, p), parameter_of(&b.arc, p), angle)
        } else {
            match refine(a, b, parameter_of(&a.arc, p), parameter_of(&b.arc, p)) {
                Some((t1, t2, u, v)) => {
                    let angle = (u.x * v.y - u.y * v.x).abs().atan2(u.dot(&v).abs());
                    (t1, t2, angle)
                }
                None => continue,
            }
        };
        if angle <= min_angle {
            continue;
        }
        let (Some(t1), Some(t2)) = (in_span(&a.arc, t1), in_span(&b.arc, t2)) else {
            continue;
        };
        out.push((t1, t2));
    }
}

/// Buckets along a mean arc's extent: smaller buckets scan fewer far-off
/// arcs per arc but list each arc in more buckets.
const BUCKETS_PER_EXTENT: f64 = 3.0;

/// Uniform bucket grid over the arcs' bounding boxes (compressed rows).
struct Buckets {
    origin: Point2,
    size: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    fn build(arcs: &[Option<Prepared>]) -> Option<Buckets> {
        let boxes: Vec<&Prepared> = arcs.iter().flatten().collect();
        if boxes.is_empty() {
            return None;
        }
        let mut min = boxes[0].min;
        let mut max = boxes[0].max;
        let mut extent = 0.0;
        for b in &boxes {
            min = Point2::new(min.x.min(b.min.x), min.y.min(b.min.y));
            max = Point2::new(max.x.max(b.max.x), max.y.max(b.max.y));
            extent += (b.max.x - b.min.x).max(b.max.y - b.min.y);
        }
        let w = (max.x - min.x).max(1e-9);
        let h = (max.y - min.y).max(1e-9);
        let mut size = (extent / boxes.len() as f64 / BUCKETS_PER_EXTENT).max(1e-6);
        // At most a few buckets per arc: memory and set-up stay linear.
        let cap = (16 * boxes.len()).max(16) as f64;
        if (w / size).ceil() * (h / size).ceil() > cap {
            size = (w * h / cap).sqrt().max(size.min(w.max(h)));
            while (w / size).ceil() * (h / size).ceil() > cap {
                size *= 1.25;
            }
        }
        let nx = ((w / size).ceil() as usize).max(1);
        let ny = ((h / size).ceil() as usize).max(1);
        let mut b = Buckets {
            origin: min,
            size,
            nx,
            ny,
            start: vec![0; nx * ny + 1],
            items: Vec::new(),
        };
        for p in arcs.iter().flatten() {
            let (x0, x1, y0, y1) = b.range(p);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    b.start[y * nx + x + 1] += 1;
                }
            }
        }
        for k in 0..nx * ny {
            b.start[k + 1] += b.start[k];
        }
        b.items = vec![0; b.start[nx * ny] as usize];
        let mut fill = b.start.clone();
        for (i, p) in arcs.iter().enumerate() {
            let Some(p) = p else { continue };
            let (x0, x1, y0, y1) = b.range(p);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let k = y * nx + x;
                    b.items[fill[k] as usize] = i as u32;
                    fill[k] += 1;
                }
            }
        }
        Some(b)
    }

    fn range(&self, p: &Prepared) -> (usize, usize, usize, usize) {
        let cell =
            |v: f64, o: f64, n: usize| (((v - o) / self.size).floor().max(0.0) as usize).min(n - 1);
        (
            cell(p.min.x, self.origin.x, self.nx),
            cell(p.max.x, self.origin.x, self.nx),
            cell(p.min.y, self.origin.y, self.ny),
            cell(p.max.y, self.origin.y, self.ny),
        )
    }
}

fn boxes_overlap(a: &Prepared, b: &Prepared) -> bool {
    a.min.x <= b.max.x && b.min.x <= a.max.x && a.min.y <= b.max.y && b.min.y <= a.max.y
}

/// The transversal intersection parameters of every arc, found with the
/// bucket index (each unordered pair once).
fn crossing_parameters(
    prepared: &[Option<Prepared>],
    min_angle: f64,
    max_partners: Option<usize>,
) -> Vec<Vec<f64>> {
    let n = prepared.len();
    let mut per_arc: Vec<Vec<f64>> = vec![Vec::new(); n];
    let Some(buckets) = Buckets::build(prepared) else {
        return per_arc;
    };
    // (j, t_i, t_j) for j > i, per i.
    let found: Vec<Vec<(u32, f64, f64)>> = (0..n)
        .into_par_iter()
        .map_init(
            // Candidates, crossings of one pair, and a per-thread stamp per
            // arc (the last i that listed it) to list each candidate once.
            || {
                (
                    Vec::<u32>::new(),
                    Vec::<(f64, f64)>::new(),
                    vec![u32::MAX; n],
                )
            },
            |(cands, pairs, stamp), i| {
                let mut out = Vec::new();
                let Some(a) = &prepared[i] else { return out };
                cands.clear();
                let (x0, x1, y0, y1) = buckets.range(a);
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let k = y * buckets.nx + x;
                        let items = &buckets.items
                            [buckets.start[k] as usize..buckets.start[k + 1] as usize];
                        for &j in items {
                            let ju = j as usize;
                            if ju <= i || stamp[ju] == i as u32 {
                                continue;
                            }
                            stamp[ju] = i as u32;
                            if let Some(b) = &prepared[ju] {
                                if boxes_overlap(a, b) {
                                    cands.push(j);
                                }
                            }
                        }
                    }
                }
                // Bounded work per arc: an even, deterministic subsample of
                // the partners when there are too many.
                let stride = match max_partners {
                    Some(k) if k > 0 && cands.len() > k => cands.len().div_ceil(k),
                    _ => 1,
                };
                for &j in cands.iter().step_by(stride) {
                    let Some(b) = &prepared[j as usize] else {
                        continue;
                    };
                    pairs.clear();
                    transversal_crossings(a, b, min_angle, pairs);
                    out.extend(pairs.iter().map(|&(t1, t2)| (j, t1, t2)));
                }
                out
            },
        )
        .collect();
    for (i, list) in found.into_iter().enumerate() {
        for (j, ti, tj) in list {
            per_arc[i].push(ti);
            per_arc[j as usize].push(tj);
        }
    }
    per_arc
}

/// MATLAB's `median` of a non-empty slice (sorted in place).
fn median(values: &mut [f64]) -> f64 {
    values.sort_unstable_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

fn published(arcs: &[Arc], params: &AtmParams) -> Vec<Option<Point2>> {
    let prepared: Vec<Option<Prepared>> = arcs.par_iter().map(prepare).collect();
    let mut per_arc =
        crossing_parameters(&prepared, params.min_crossing_angle, params.max_partners);
    per_arc
        .par_iter_mut()
        .zip(arcs.par_iter().zip(prepared.par_iter()))
        .map(|(ts, (arc, prep))| {
            prep.as_ref()?;
            if ts.is_empty() {
                return match params.isolated {
                    IsolatedArcs::Drop => None,
                    IsolatedArcs::Midpoint => Some(arc.midpoint()),
                };
            }
            Some(arc.point_at(median(ts)))
        })
        .collect()
}

// ---------------------------------------------------------------------------
// The thesis's variant.

fn thesis_shared_cells(arcs: &[Arc], spec: &GridSpec, params: &AtmParams) -> Vec<Option<Point2>> {
    let rasters: Vec<Vec<usize>> = arcs
        .par_iter()
        .map(|arc| {
            let mut cells = Vec::new();
            if arc.is_well_formed() {
                crate::raster::rasterize_arc(arc, spec, &mut cells);
            }
            cells
        })
        .collect();
    let mut votes = vec![0u32; spec.len()];
    for cells in &rasters {
        for &c in cells {
            if let Some(v) = votes.get_mut(c) {
                *v += 1;
            }
        }
    }
    let w = spec.width;
    let top = spec.height - 1;
    rasters
        .par_iter()
        .zip(arcs.par_iter())
        .map(|(cells, arc)| {
            // (column, picture row, multiplicity = other arcs sharing it).
            let mut cols: Vec<(usize, u32)> = Vec::new();
            let mut rows: Vec<(usize, u32)> = Vec::new();
            for &c in cells {
                let Some(&v) = votes.get(c) else { continue };
                if v >= 2 {
                    cols.push((c % w, v - 1));
                    rows.push((top - c / w, v - 1));
                }
            }
            if cols.is_empty() {
                return match params.isolated {
                    IsolatedArcs::Drop => None,
                    IsolatedArcs::Midpoint if arc.is_well_formed() => Some(arc.midpoint()),
                    IsolatedArcs::Midpoint => None,
                };
            }
            // fix(): the medians are non-negative, so truncation is floor.
            let col = weighted_median(&mut cols).floor() as usize;
            let prow = weighted_median(&mut rows).floor() as usize;
            Some(spec.cell_centre(col.min(w - 1), top - prow.min(top)))
        })
        .collect()
}

/// MATLAB's `median` of a multiset given as (value, multiplicity).
fn weighted_median(items: &mut [(usize, u32)]) -> f64 {
    items.sort_unstable();
    let total: u64 = items.iter().map(|&(_, m)| m as u64).sum();
    // 0-based ranks of the middle element(s).
    let (lo, hi) = if total % 2 == 1 {
        (total / 2, total / 2)
    } else {
        (total / 2 - 1, total / 2)
    };
    let at = |rank: u64| {
        let mut seen = 0u64;
        for &(v, m) in items.iter() {
            seen += m as u64;
            if rank < seen {
                return v;
            }
        }
        items[items.len() - 1].0
    };
    (at(lo) as f64 + at(hi) as f64) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> GridSpec {
        GridSpec::new(Point2::new(-2.0, -2.0), 0.01, 400, 400).unwrap()
    }

    /// A circular arc about `c` through `p`, spanning +-`half` about it.
    fn through(c: (f64, f64), p: (f64, f64), half: f64) -> Arc {
        let c = Point2::new(c.0, c.1);
        let d = Point2::new(p.0, p.1) - c;
        let t = d.y.atan2(d.x);
        Arc {
            centre: c,
            a: d.norm(),
            b: d.norm(),
            axis: 0.0,
            start: t - half,
            end: t + half,
        }
    }

    #[test]
    fn two_crossing_arcs_meet_at_the_crossing() {
        let p = (0.37, 0.91);
        let arcs = [through((0.0, 0.0), p, 0.2), through((1.1, -0.2), p, 0.2)];
        let pts = reflection_points(&arcs, &spec(), &AtmParams::default());
        for q in &pts {
            assert!((q.unwrap() - Point2::new(p.0, p.1)).norm() < 1e-9, "{q:?}");
        }
        let map = transversal_median(&arcs, &spec(), &AtmParams::default());
        assert_eq!(map.count_occupied(), 1);
        assert_eq!(dilate_for_scoring(&map).count_occupied(), 9);
    }

    #[test]
    fn tangent_arcs_have_no_transversal_crossing() {
        // Externally tangent unit circles touching at (1, 0).
        let arcs = [
            through((0.0, 0.0), (1.0, 0.0), 0.2),
            through((2.0, 0.0), (1.0, 0.0), 0.2),
        ];
        let pts = reflection_points(&arcs, &spec(), &AtmParams::default());
        assert_eq!(pts, vec![None, None]);
        let mid = AtmParams {
            isolated: IsolatedArcs::Midpoint,
            ..AtmParams::default()
        };
        let pts = reflection_points(&arcs, &spec(), &mid);
        assert!((pts[0].unwrap() - Point2::new(1.0, 0.0)).norm() < 1e-12);
        // Crossing at about 5.7 degrees: below the 10-degree default.
        let shallow = [
            through((0.0, 0.0), (0.0, 1.0), 0.2),
            through((0.1, 0.0), (0.05, 0.99875), 0.2),
        ];
        assert_eq!(
            reflection_points(&shallow, &spec(), &AtmParams::default()),
            vec![None, None]
        );
        let loose = AtmParams {
            min_crossing_angle: 1f64.to_radians(),
            ..AtmParams::default()
        };
        assert!(reflection_points(&shallow, &spec(), &loose)[0].is_some());
    }

    #[test]
    fn arcs_tangent_to_a_wall_put_the_central_point_on_it() {
        // Monostatic echoes from a row of positions parallel to the wall
        // y = 1, each looking straight at it: every circle is tangent to the
        // wall below its sensor. The family is symmetric about x = 0, so the
        // central arc's crossings come in mirror pairs about its line of
        // sight and their median is exactly the tangent point.
        let half = 25f64.to_radians();
        let arcs: Vec<Arc> = (-3..=3)
            .map(|k| {
                let x = 0.1 * k as f64;
                through((x, 0.0), (x, 1.0), half)
            })
            .collect();
        let pts = reflection_points(&arcs, &spec(), &AtmParams::default());
        let centre = pts[3].expect("central arc has crossings");
        assert!((centre - Point2::new(0.0, 1.0)).norm() < 1e-9, "{centre:?}");
        // The others lie within the sagitta s^2 / 8r of the wall.
        for p in pts.iter().flatten() {
            assert!(p.y <= 1.0 + 1e-12 && p.y > 1.0 - 0.6 * 0.6 / 8.0, "{p:?}");
        }
    }

    #[test]
    fn ellipse_crossings_are_exact() {
        // A crosstalk ellipse (foci 9 cm apart) and a circle.
        let c = 0.045f64;
        let a = 1.0f64;
        let ellipse = Arc {
            centre: Point2::new(0.0, 0.0),
            a,
            b: (a * a - c * c).sqrt(),
            axis: 0.0,
            start: 90f64.to_radians() - 0.35,
            end: 90f64.to_radians() + 0.35,
        };
        let q = ellipse.point_at(1.7);
        let circle = through((0.8, 0.1), (q.x, q.y), 0.2);
        let pts = reflection_points(&[ellipse, circle], &spec(), &AtmParams::default());
        assert!((pts[0].unwrap() - q).norm() < 1e-9);
        assert!((pts[1].unwrap() - q).norm() < 1e-9);
    }

    fn scatter(n: usize) -> Vec<Arc> {
        // Deterministic pseudo-random arcs (an LCG), circles and ellipses.
        let mut s = 12345u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|k| {
                let centre = Point2::new(next() * 2.0 - 1.0, next() * 2.0 - 1.0);
                let a = 0.2 + next() * 0.8;
                let t = next() * TAU;
                let half = if k % 2 == 0 { 0.22 } else { 0.35 };
                let b = if k % 2 == 0 {
                    a
                } else {
                    (a * a - 0.045f64.powi(2)).sqrt()
                };
                Arc {
                    centre,
                    a,
                    b,
                    axis: next() * TAU,
                    start: t - half,
                    end: t + half,
                }
            })
            .collect()
    }

    #[test]
    fn bucket_index_finds_what_all_pairs_finds() {
        let arcs = scatter(300);
        let prepared: Vec<Option<Prepared>> = arcs.iter().map(prepare).collect();
        let min = 10f64.to_radians();
        let mut fast = crossing_parameters(&prepared, min, None);
        let mut slow: Vec<Vec<f64>> = vec![Vec::new(); arcs.len()];
        let mut pairs = Vec::new();
        for i in 0..arcs.len() {
            for j in i + 1..arcs.len() {
                pairs.clear();
                let (a, b) = (prepared[i].unwrap(), prepared[j].unwrap());
                transversal_crossings(&a, &b, min, &mut pairs);
                for &(ti, tj) in &pairs {
                    slow[i].push(ti);
                    slow[j].push(tj);
                }
            }
        }
        let total: usize = slow.iter().map(Vec::len).sum();
        assert!(total > 100, "{total}");
        for (f, s) in fast.iter_mut().zip(slow.iter_mut()) {
            f.sort_by(f64::total_cmp);
            s.sort_by(f64::total_cmp);
            assert_eq!(f, s);
        }
    }

    #[test]
    fn prefilter_drops_no_crossing() {
        let arcs = scatter(400);
        let prepared: Vec<Prepared> = arcs.iter().filter_map(prepare).collect();
        let (mut with, mut without) = (Vec::new(), Vec::new());
        let mut kept = 0;
        for min_deg in [0.0f64, 3.0, 10.0, 30.0] {
            let min = min_deg.to_radians();
            for i in 0..prepared.len() {
                for j in i + 1..prepared.len() {
                    with.clear();
                    without.clear();
                    crossings_with(&prepared[i], &prepared[j], min, true, &mut with);
                    crossings_with(&prepared[i], &prepared[j], min, false, &mut without);
                    assert_eq!(with, without, "arcs {i} {j}");
                    kept += with.len();
                }
            }
        }
        assert!(kept > 200, "{kept}");
    }

    #[test]
    fn one_and_two_threads_agree() {
        let arcs = scatter(500);
        for (variant, max_partners) in [
            (AtmVariant::Published, Some(DEFAULT_MAX_PARTNERS)),
            (AtmVariant::Published, Some(3)),
            (AtmVariant::ThesisSharedCells, None),
        ] {
            let params = AtmParams {
                variant,
                max_partners,
                ..AtmParams::default()
            };
            let run = |n: usize| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap()
                    .install(|| reflection_points(&arcs, &spec(), &params))
            };
            let one = run(1);
            assert!(one.iter().flatten().count() > 50);
            assert_eq!(one, run(2));
        }
    }

    #[test]
    fn thesis_variant_takes_shared_cells() {
        let p = (0.37, 0.91);
        let arcs = [through((0.0, 0.0), p, 0.2), through((1.1, -0.2), p, 0.2)];
        let params = AtmParams {
            variant: AtmVariant::ThesisSharedCells,
            ..AtmParams::default()
        };
        let pts = reflection_points(&arcs, &spec(), &params);
        for q in &pts {
            let q = q.expect("shared cells");
            assert!((q - Point2::new(p.0, p.1)).norm() < 0.03, "{q:?}");
        }
        // A lone arc shares nothing.
        assert_eq!(reflection_points(&arcs[..1], &spec(), &params), vec![None]);
    }

    #[test]
    fn weighted_median_is_matlabs() {
        assert_eq!(weighted_median(&mut [(3, 1), (1, 1), (2, 1)]), 2.0);
        assert_eq!(weighted_median(&mut [(1, 1), (4, 1)]), 2.5);
        assert_eq!(weighted_median(&mut [(1, 3), (9, 1)]), 1.0);
        assert_eq!(weighted_median(&mut [(1, 2), (9, 2)]), 5.0);
    }
}
