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
//!   precision. Before that, each crossing is looked at by Newton's method
//!   on the curves' implicit forms in the plane (the sum of the distances
//!   to the foci, or to the centre, equal to its value on the curve:
//!   square roots and no trigonometry a step), and dropped when it is
//!   clearly below the angle (by a millionth) or outside a span (by
//!   `1e-6` rad, tested with a dot product against the span's middle
//!   direction, no arc tangent), far more than the two refinements of a
//!   crossing differ (`1e-12`): on the office floor below, 22 of its
//!   39 M refinements were of such crossings. A crossing whose stand-in
//!   circles cross well above the angle (by one and a half times the
//!   pair's margin) and lie well inside both spans (by 0.02 rad) skips
//!   the look: on the floor's 80 k echoes that is 0.70 M of its 1.16 M
//!   crossings, none of which the refinement then dropped, and the
//!   method took 4-6 % less time (1.5 % at 1.05 M); the crossings are
//!   the same either way, as every refined crossing is decided by the
//!   exact tests. The parametric refinement
//!   still gives the parameters of those kept, so the points keep their
//!   bits (the
//!   plane's own parameters differ by about `1e-12`, which moved a
//!   wall's point across a cell edge in the thesis's room 1). A crossing
//!   that the circles miss while the exact arcs have it is a near-tangent
//!   one (angle of order `sqrt(deviation / radius)`, a few degrees), which
//!   the transversality test would reject anyway.
//!   Every intersection is checked against both arcs' exact spans.
//! - **Transversality.** The crossing angle is the angle between the two
//!   tangent lines at the intersection, in `[0, 90]` degrees; kept when above
//!   `min_crossing_angle` (decided from the tangent of the threshold where
//!   that is more than a billionth away, the arc tangent only otherwise:
//!   the same decisions). The paper's numerical threshold could not be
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
//! - **No all-pairs scan: a persistent index.** [`AtmIndex`] lists each
//!   arc in the buckets of a fixed square lattice ([`BUCKET_EDGE`], anchored
//!   at the origin, not fitted to the data) that its bounding box covers,
//!   each entry with the arc's box (in `f32`, rounded outwards) and its
//!   stand-in circle, so that a query reads compact lists and touches an
//!   arc's prepared form only when both pass; the entries are kept eight
//!   side by side, field by field, and tested eight at a time (in AVX
//!   where the CPU has it, the same decisions as one by one), and each
//!   list also keeps the union of the boxes of every run of 32 entries,
//!   so a query skips a run that misses its box at one test (consecutive
//!   entries of a bucket mostly come from one pass of the robot). The
//!   candidates of arc `i` are the arcs `j < i` (input order) whose boxes
//!   overlap its box, found in
//!   those buckets, and whose stand-in circles can cross at the
//!   transversality angle (the test below); a pair is taken only in the
//!   bucket of its boxes' overlap's lower-left corner, and each bucket
//!   keeps four lists by where its arcs' corners are (its own column or
//!   not, its own row or not), so a query reads only the lists whose pairs
//!   it takes there: each pair is read once, with no per-thread list of
//!   the arcs seen. Its *partners*
//!   are the candidates with at least one transversal crossing with it.
//!   Each unordered pair is intersected once, when its later arc arrives,
//!   always with the earlier arc first (the same bits as before). The batch
//!   function inserts all arcs into an empty index, in parallel over the
//!   arcs, a block of arcs at a time, each block's crossings handed to
//!   their arcs (one thread, in order) while the next block is searched:
//!   one code path for batch and online, so the same echoes one by one or
//!   in batches of any size give the same points with any thread count.
//!   Each arc's crossing parameters are kept sorted and its point
//!   recomputed only when they change, so adding `k` arcs costs in
//!   proportion to `k` and their candidates, not to the arcs already there.
//!   Before any square root, the stand-in circles' crossing angle is
//!   bounded from their centres' distance and radii (`cos = (ra^2 + rb^2 -
//!   d^2) / 2 ra rb`, the same at both crossings), which rejects
//!   neighbouring poses' arcs (crossing at a few degrees) and circles that
//!   do not meet; the crossings left are tested with dot and cross products
//!   against both spans (exact for circles, with a margin of 0.1 rad for
//!   ellipses) before any trigonometry. Where an ellipse takes part, the
//!   angle test admits pairs a margin below the threshold: for each arc,
//!   bounds on how far its stand-in circle's tangent and position stray
//!   from it (from its curvature range over its length), and from those a
//!   bound on how far the pair's crossing angle can be from the circles',
//!   doubled, and never more than the 0.05 rad of earlier versions. On the
//!   crosstalk ellipses of a wall-following or office run (foci 9 cm
//!   apart) the margin is a few milliradians, and the Newton refinements
//!   of pairs that then cross below the threshold, three in five before,
//!   are mostly gone; a test checks the bound on pairs down to 20 cm, where
//!   it holds with a factor of 150 to spare.
//! - **Bounded work per arc.** Every crossing of every pair is needed for an
//!   exact median, and their number grows with the square of the arc
//!   density (the same poses measured ten times give a hundred times the
//!   crossings). [`AtmParams::max_partners`] `= Some(k)` keeps, for each arc,
//!   its `k` *highest-indexed* earlier partners, the most recent arcs
//!   before it that cross it: a property of the pair set and the input
//!   order, not of the arrival in batches. The search tests the
//!   candidates in descending index order (the bucket lists read from
//!   the top and merged through a heap of their next candidates) and
//!   stops at the `k`-th that crosses, having read the lists no further.
//!   An arc can still gain crossings from any number of later arcs that
//!   take it as a partner; with the most recent partners those are
//!   mostly the next `k` or so that cross it, so each arc's median comes
//!   from the readings on both sides of it in time, some `2 k`. (Until
//!   stop 21 of issue 8 the cap kept the *lowest*-indexed partners: a
//!   place's first arcs then took crossings from every later pass, and
//!   every query read its buckets from their oldest entries, 680 of them
//!   one by one on the office floor below against 364 now, for the same
//!   15.3 partners. On `arcmap process -m atm` of that floor's 1.05 M
//!   echoes the most recent partners took 27 % less time, 374 k occupied
//!   cells against 499 k, a mean cell error of 11.8 cm against 13.3 cm,
//!   96.0 % of the empty cells right against 94.0 % and 97.1 % of the
//!   faces against 96.8 %, but 90.1 % of the true full cells marked,
//!   cell for cell, against 92.4 %. Until issue 8 the cap counted
//!   candidates, the arcs whose boxes overlap: on the floor below most of
//!   them are neighbouring poses' arcs that do not cross transversally,
//!   so with a cap of 50 only 444 k of the 0.78 M arcs got a point.) On
//!   the thesis rooms the most partners an arc has before it is 105
//!   (`reproduce --seeds 2 --sensor exact`, all 48 ATM runs; the thesis
//!   sensor's pipeline runs the shared-cell variant), so `arcmap
//!   reproduce` asks for every pair (`None`), as the thesis does, and
//!   which partners a cap keeps does not touch its tables. The default
//!   [`DEFAULT_MAX_PARTNERS`] is 16: on the floor, 8 took 22 % less time
//!   with a mean cell error of 12.3 cm, 32 took 73 % more for 11.8 cm
//!   and 1.2 points more of the full cells.
//! - **Memory** is linear: per arc its prepared form (184 bytes), a 56-byte
//!   entry per bucket its box covers (and a sixteenth of a 16-byte run
//!   box), and its crossing parameters (at most `2 k` from its own
//!   partners, plus those of the later arcs that chose it, which dominate
//!   at large `k`); no per-thread array over all arcs.
//!   [`AtmIndex::heap_bytes`] counts it. An arc whose box covers more than
//!   1024 buckets goes to one list that every query scans, and itself
//!   scans all earlier arcs.
//! - **Cost, measured** on the office floor of `benches/scale.rs` (exact
//!   geometry; `ARCMAP_SCALE_ONLY_ATM=1 ARCMAP_SCALE_POSES=N
//!   ARCMAP_SCALE_ATM_CAP=k` with `--bench none` runs its set-up alone: one
//!   timed batch, the index's heap bytes, the arcs with a point and a hash
//!   of their bits, and the detection on the floor grid):
//!
//!   | arcs | cap | batch wall / CPU | the index | arcs with a point | detected |
//!   |---|---|---|---|---|---|
//!   | 80 k | 16 (default) | 0.54-0.57 s / 0.92-0.97 s | 50 MB | 79 208 of 79 527 | 80.3 % |
//!   | 80 k | 128 | 1.16-1.20 s / 2.07-2.09 s | 84 MB | 79 392 | 81.3 % |
//!   | 80 k | none | 0.98 s / 1.77 s | 87 MB | 79 392 | 81.4 % |
//!   | 1.05 M | 16 (default) | 8.3-9.7 s / 14.4-17.3 s | 697 MB | 1 041 582 of 1 052 815 | 97.1 % |
//!
//!   (2 cores, December 2026, a noisy machine: side by side, the lowest
//!   partners' binary took 12.4-13.7 s / 22.6-25.2 s for the 1.05 M batch
//!   and 0.58-0.63 s / 0.98-1.10 s at 80 k, 82.6 % of the faces there; "the
//!   index" is [`AtmIndex::heap_bytes`]. With no cap at all the 1.05 M
//!   batch needs 184 s and `arcmap process` 10 GB: 99.0 % of the faces,
//!   401 k occupied cells, a mean cell error of 10.9 cm. At 1.05 M and cap
//!   16 the batch took 72.4 s of CPU before the partners' search of stop
//!   17 and 24.7 s before the runs and the look in the plane of stop 19.)
//!
//!   Which partners a cap keeps is a trade-off the floor shows both ways.
//!   Against the map of every pair, the most recent 16 are nearer at
//!   10^6 echoes (7 % fewer occupied cells against 24 % more, a mean cell
//!   error 1.0 cm above against 2.5 cm) and further at the bench's
//!   default density of 80 k (9 % fewer cells against 1 % more, 0.9 cm
//!   above against 0.3 cm below, 81.4 % of the faces against 82.5 % and
//!   83.8 %, `process -m atm` of the floor's log); on the built-in
//!   floors with wall following and Voronoi tracing the two give the
//!   same measures to a few tenths. The most recent partners are kept
//!   for the time (a fifth to a quarter less), for each arc's crossings
//!   coming from both sides of it in time, and because on a real robot
//!   arcs measured minutes apart carry the odometry's drift between them
//!   while those of one pass do not.
//!
//!   Where a query's time goes at 1.05 M arcs and `k = 16`: of the
//!   earlier arcs in its buckets' lists it tests about 364 one by one (and
//!   skips about 930 more by 58 run tests); 44 pass the circle test and
//!   are intersected to find its 15.3 partners. What is left is spread
//!   out: the list scans, the look in the plane, the refinements and the
//!   crossings' parameters (sines, cosines and arc tangents, with glibc's
//!   rounding-mode save and restore about a quarter of them).
//!
//!   Linear at constant density: on the built-in
//!   floors with Voronoi tracing (`arcmap process -m atm --resolution
//!   0.05`), the method's CPU time per echo is 3.8, 3.1 and 3.8 µs on the
//!   50, 100 and 200 m floors (13.5 k, 41.7 k and 93 k echoes). Listing
//!   arcs only in the buckets their curves pass, not their boxes cover,
//!   was slower (a query meets the arcs along the same wall in every
//!   bucket it shares with them).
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
//! It is not incremental: every arc's raster meets every other's through
//! one shared vote count, so a new arc can move any point it shares a cell
//! with, and the batch is already linear (one raster per arc, one count per
//! cell). It is the reproduction path; the `Mapper` runs it over all arcs on
//! request and keeps no [`AtmIndex`] for it.
//!
//! The map ([`transversal_median`]) has the cells of the points; the thesis
//! dilates it with a 3x3 square after timing and before scoring
//! ([`dilate_for_scoring`]).

use crate::arc::Arc;
use crate::geometry::{
    boxes_meet, circles_gap, circles_may_cross, f32_box, f32_up, Point2, Vector2,
};
use crate::grid::GridSpec;
use crate::map::{BinaryMap, Map, Occupancy};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BinaryHeap, HashMap};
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
    /// Most partners of each arc: of the arcs before it in input order
    /// that have at least one transversal crossing with it, the `k`
    /// highest-indexed, the most recent (see the module docs); the search
    /// stops at the `k`-th. `None` or `Some(0)`: all (exact, but the
    /// number of crossings, hence the cost, grows with the square of the
    /// arc density; the thesis's, and `arcmap reproduce`'s). Default
    /// [`DEFAULT_MAX_PARTNERS`], which bounds the work and the crossings
    /// kept per arc wherever echoes pile up.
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
/// On the office floor of `benches/scale.rs` at 1.05 M arcs the 16 most
/// recent partners find 97.1 % of the true faces (every pair: 99.0 %, in
/// twenty times the time and eleven times the memory; 32 partners: 97.2
/// %, in 73 % more time). Fewer trade the cells' accuracy for time: 8
/// partners find 97.3 % in 70 % of the time, 4 partners 97.5 % in half,
/// with more cells marked and a mean cell error of 12.3 and 12.7 cm
/// against 11.8 cm (docs/large-worlds.md, stop 31). The thesis's rooms
/// have arcs with up to 105 partners, so their exact maps need `None`
/// (which `arcmap reproduce` sets).
pub const DEFAULT_MAX_PARTNERS: usize = 16;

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
    map_of(&reflection_points(arcs, spec, params), spec)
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
    circle: StandCircle,
    exact_circle: bool,
    /// Sine and cosine of the major axis' direction.
    axis_sin: f64,
    axis_cos: f64,
    /// From the centre to one focus (the other is opposite): the
    /// implicit form [`locate`] solves. Zero for a circle.
    focus: Vector2,
    /// How far the stand-in circle may stray from the arc, for the
    /// prefilter's angle margin ([`StandIn`]).
    stand_in: StandIn,
    /// The span as the look in the plane tests it ([`SpanScreen`]).
    screen: SpanScreen,
}

/// An arc's span as [`clearly_dropped`] tests it, without an arc tangent:
/// a point's parameter is `axis + atan2(y / b, x / a)` in the frame of the
/// axis, so it lies in the span when the vector `(x / a, y / b)` is within
/// the half-span of the span's middle direction `mid`. `cos_reach` is the
/// cosine of the half-span widened by [`SCREEN_SPAN`], or `-2` where that
/// reaches all around.
#[derive(Debug, Clone, Copy)]
struct SpanScreen {
    mid: Vector2,
    cos_reach: f64,
}

/// How far outside a span, radians, [`locate`]'s crossing must lie to be
/// dropped before the parametric refinement: far more than the two
/// refinements of a crossing differ (about `1e-12`), and than the rounding
/// of [`SpanScreen::clearly_outside`]'s cosine and products (under `1e-8`
/// rad even where the half-span is near zero).
const SCREEN_SPAN: f64 = 1e-6;

impl SpanScreen {
    fn of(arc: &Arc) -> SpanScreen {
        let half = (arc.end - arc.start) / 2.0 + SCREEN_SPAN;
        let (s, c) = ((arc.start + arc.end) / 2.0 - arc.axis).sin_cos();
        SpanScreen {
            mid: Vector2::new(c, s),
            cos_reach: if half >= std::f64::consts::PI {
                -2.0
            } else {
                half.cos()
            },
        }
    }

    /// Whether `x`'s parameter on `p` is clearly outside its span: its
    /// angle from the middle direction more than the widened half-span
    /// (`dot < |v| cos_reach`, squared with the signs kept apart). False
    /// at the centre or for values that are not finite.
    #[inline]
    fn clearly_outside(p: &Prepared, x: &Point2) -> bool {
        let (s, c) = (p.axis_sin, p.axis_cos);
        let d = x - p.arc.centre;
        let v = Vector2::new((c * d.x + s * d.y) / p.arc.a, (c * d.y - s * d.x) / p.arc.b);
        let SpanScreen { mid, cos_reach: k } = p.screen;
        let dot = v.dot(&mid);
        let (dot2, reach2) = (dot * dot, v.norm_squared() * k * k);
        if k >= 0.0 {
            dot < 0.0 || dot2 < reach2
        } else {
            k > -1.5 && dot < 0.0 && dot2 > reach2
        }
    }
}

/// The circle that stands in for an arc while looking for candidates,
/// with the arc's span about its centre: the unit direction from the
/// centre to the arc's mid-point, and the cosine of the arc's half-span
/// about that centre (widened by a margin for ellipses), the cheap span
/// test of the prefilter; and, for ellipses, the cosine of the half-span
/// narrowed by that margin, within which a crossing is well inside the
/// span (see [`SureKept`]).
#[derive(Debug, Clone, Copy)]
struct StandCircle {
    centre: Point2,
    radius: f64,
    mid_dir: Vector2,
    cos_half_span: f64,
    cos_inner_span: f64,
}

/// Bounds on how far an arc's stand-in circle strays from it, rounded up
/// to `f32` (the list entries carry the same values): `tangent`, the
/// largest angle between the two curves' tangents, radians; `offset`, the
/// largest distance between them, metres; and `inv_radius`, one over the
/// circle's radius. Zero deviation for an exact circle.
///
/// For an ellipse of semi-axes `p >= q` the curvature lies between `q /
/// p^2` and `p / q^2`; over an arc of length `L <= p * span` a circle
/// through its ends and mid-point (whose curvature is one of the arc's)
/// turns by at most `dk L` away from it (`dk` the curvature range) and
/// drifts by at most `dk L^2 / 2`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StandIn {
    tangent: f32,
    offset: f32,
    inv_radius: f32,
}

impl StandIn {
    fn of(arc: &Arc, span: f64, exact_circle: bool, radius: f64) -> StandIn {
        let (tangent, offset) = if exact_circle {
            (0.0, 0.0)
        } else {
            let (p, q) = (arc.a.max(arc.b), arc.a.min(arc.b));
            let dk = p / (q * q) - q / (p * p);
            let length = p * span;
            (dk * length, dk * length * length / 2.0)
        };
        StandIn {
            tangent: f32_up(tangent),
            offset: f32_up(offset),
            inv_radius: f32_up(1.0 / radius),
        }
    }

    /// A bound on how far the crossing angle of two arcs may be from their
    /// stand-in circles' (the angle between the radii where the circles
    /// cross), given that it is near `th.min_angle` (it is used to admit
    /// pairs near the threshold): each curve's tangent turns by at most
    /// its `tangent` away from its circle's, and the crossing moves along
    /// the curves by at most `(offset_a + offset_b) / sin(angle)`, turning
    /// each circle's tangent by that over its radius. Doubled for safety,
    /// at least `1e-9` (rounding), and at most [`ANGLE_MARGIN`] (the
    /// margin before these bounds, which `Threshold` keeps as its
    /// loosest).
    #[inline]
    fn margin(&self, other: &StandIn, th: &Threshold) -> f64 {
        let f = |v: f32| v as f64;
        let turn = f(self.tangent) + f(other.tangent);
        let drift = (f(self.offset) + f(other.offset)) * th.inv_sin_half;
        let m = 2.0 * (turn + drift * (f(self.inv_radius) + f(other.inv_radius)));
        m.clamp(1e-9, ANGLE_MARGIN)
    }
}

fn prepare(arc: &Arc) -> Option<Prepared> {
    if !arc.is_well_formed() {
        return None;
    }
    // Bounding box from samples, padded by the largest sagitta between two
    // samples (radius of curvature at most a^2 / b).
    const SAMPLES: usize = 24;
    // The samples' sines and cosines by rotation, from one `sin_cos` of
    // the start and one of the step: their rounding (about `1e-15` over
    // the 24 steps) is far inside the box's padding.
    let span = (arc.end - arc.start).min(TAU);
    let dt = span / SAMPLES as f64;
    let (axis_sin, axis_cos) = arc.axis.sin_cos();
    let (step_sin, step_cos) = dt.sin_cos();
    let (mut s, mut c) = (arc.start - arc.axis).sin_cos();
    let mut min = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut max = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for _ in 0..=SAMPLES {
        let (x, y) = (arc.a * c, arc.b * s);
        let p = arc.centre + Vector2::new(axis_cos * x - axis_sin * y, axis_sin * x + axis_cos * y);
        min = Point2::new(min.x.min(p.x), min.y.min(p.y));
        max = Point2::new(max.x.max(p.x), max.y.max(p.y));
        (s, c) = (s * step_cos + c * step_sin, c * step_cos - s * step_sin);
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
    let (half, inner) = if exact_circle {
        // Paired with an ellipse, the crossing moves along the circle.
        (span / 2.0 + 1e-9, span / 2.0 - SURE_SPAN_MARGIN)
    } else {
        let e = arc.point_at(arc.start) - circle_centre;
        let f = arc.point_at(arc.end) - circle_centre;
        let h = |v: Vector2| {
            (mid_dir.x * v.y - mid_dir.y * v.x)
                .atan2(mid_dir.dot(&v))
                .abs()
        };
        let half = h(e).max(h(f));
        (half + SPAN_MARGIN, half - SURE_SPAN_MARGIN)
    };
    let cos_of = |half: f64| {
        if half >= std::f64::consts::PI {
            -2.0
        } else {
            half.cos()
        }
    };
    let cos_half_span = cos_of(half);
    // No span is well inside a negative half-span (nor NaN's).
    let cos_inner_span = if inner > 0.0 { cos_of(inner) } else { 2.0 };
    // The foci lie on the larger axis, `sqrt(p^2 - q^2)` either side.
    let (major, minor) = (arc.a.max(arc.b), arc.a.min(arc.b));
    let (ux, uy) = if arc.a >= arc.b {
        (axis_cos, axis_sin)
    } else {
        (-axis_sin, axis_cos)
    };
    let c = (major * major - minor * minor).sqrt();
    let focus = Vector2::new(ux * c, uy * c);
    Some(Prepared {
        arc: *arc,
        min,
        max,
        circle: StandCircle {
            centre: circle_centre,
            radius: circle_radius,
            mid_dir,
            cos_half_span,
            cos_inner_span,
        },
        exact_circle,
        axis_sin,
        axis_cos,
        focus,
        stand_in: StandIn::of(arc, span, exact_circle, circle_radius),
        screen: SpanScreen::of(arc),
    })
}

impl Prepared {
    /// The box as (min x, min y, max x, max y).
    fn bounds(&self) -> [f64; 4] {
        [self.min.x, self.min.y, self.max.x, self.max.y]
    }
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

/// The parameter of (the point of the arc's full curve nearest in angle to)
/// `p`, with the axis' sine and cosine worked out once in [`prepare`] (the
/// same values as `axis.sin_cos()`).
fn parameter_of(arc: &Prepared, p: &Point2) -> f64 {
    let (s, c) = (arc.axis_sin, arc.axis_cos);
    let a = &arc.arc;
    let d = p - a.centre;
    let x = c * d.x + s * d.y;
    let y = -s * d.x + c * d.y;
    a.axis + (y / a.b).atan2(x / a.a)
}

/// `t` moved by whole turns into the arc's span, if it lies there (with a
/// rounding tolerance).
fn in_span(arc: &Arc, t: f64) -> Option<f64> {
    in_span_within(arc, t, 1e-12)
}

/// [`in_span`] with a tolerance of `tol` radians.
#[inline]
fn in_span_within(arc: &Arc, t: f64, tol: f64) -> Option<f64> {
    let u = arc.start + (t - arc.start).rem_euclid(TAU);
    if u <= arc.end + tol {
        return Some(u.min(arc.end));
    }
    if u - TAU >= arc.start - tol {
        return Some(arc.start);
    }
    None
}

/// The arc's curve in implicit form at `x`: the sum of the distances to
/// the foci less its value on the curve (for a circle, the distance to the
/// centre less the radius), and its gradient, normal to the curve. No
/// trigonometry: a refinement step costs a few square roots.
#[inline]
fn implicit(p: &Prepared, x: Point2) -> (f64, Vector2) {
    let d = x - p.arc.centre;
    if p.exact_circle {
        let n = d.norm();
        return (n - p.arc.a, d / n);
    }
    let (u, v) = (d + p.focus, d - p.focus);
    let (nu, nv) = (u.norm(), v.norm());
    (nu + nv - 2.0 * p.arc.a.max(p.arc.b), u / nu + v / nv)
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
/// two tangents there. The crossings' parameters, hence the points, come
/// from here (two sines and cosines a step).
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

/// Newton's method on the two curves' implicit forms from `x` (the
/// stand-in circles' crossing), in the plane: the crossing of the exact
/// curves and their normals there, `None` where it does not converge in
/// 12 steps or the curves are (numerically) tangent. A look at the
/// crossing at a few square roots a step, no trigonometry: [`crossings_with`]
/// drops the crossings it shows to be clearly below the angle or outside
/// a span before the parametric [`refine`], which gives the parameters.
fn locate(a: &Prepared, b: &Prepared, mut x: Point2) -> Option<(Point2, Vector2, Vector2)> {
    let tol = 1e-12 * (1.0 + a.arc.a.max(b.arc.a));
    for _ in 0..12 {
        let (fa, ga) = implicit(a, x);
        let (fb, gb) = implicit(b, x);
        if fa.abs() <= tol && fb.abs() <= tol {
            return Some((x, ga, gb));
        }
        let det = ga.x * gb.y - ga.y * gb.x;
        if det.is_nan() || det.abs() < 1e-14 {
            return None;
        }
        // Solve (ga . d, gb . d) = (-fa, -fb).
        x += Vector2::new((fb * ga.y - fa * gb.y) / det, (fa * gb.x - fb * ga.x) / det);
    }
    None
}

/// Whether the crossing near `p` of `a` and `b` is clearly not kept: found
/// by [`locate`] in the plane, and there clearly below the angle or outside
/// a span. `false` where `locate` finds nothing (the refinement decides).
#[inline]
fn clearly_dropped(a: &Prepared, b: &Prepared, p: Point2, th: &Threshold) -> bool {
    let Some((x, u, v)) = locate(a, b, p) else {
        return false;
    };
    let out = |q: &Prepared| SpanScreen::clearly_outside(q, &x);
    th.clearly_below(&u, &v) || out(a) || out(b)
}

/// Span margin of the prefilter for arcs that are not exact circles,
/// radians: far more than a stand-in circle's crossing can move.
const SPAN_MARGIN: f64 = 0.1;
/// How far inside both spans a stand-in crossing is taken to be kept
/// ([`SureKept`]), radians about the circles' centres: ten times how far
/// the crossings of the office floor's crosstalk ellipses (20 degrees
/// either side, foci 9 cm apart) move from their stand-ins'.
const SURE_SPAN_MARGIN: f64 = 0.02;
/// Angle margin of the prefilter for pairs with an ellipse, radians.
const ANGLE_MARGIN: f64 = 0.05;

/// Whether a stand-in crossing is taken to be kept: its circles cross one
/// and a half times the pair's angle margin above the threshold
/// ([`Threshold::tan_sure`]), and it lies [`SURE_SPAN_MARGIN`] or more
/// inside both spans about the circles' centres, far beyond where the
/// exact crossing can be (a few millimetres and
/// milliradians away on the office floor's crosstalk ellipses). Such a
/// crossing goes to the parametric refinement without the look in the
/// plane ([`clearly_dropped`]), which would only confirm it: nearly all
/// of them are kept. Only the work changes: every crossing refined is
/// still decided by the exact tests, as [`crossings_with`] without the
/// look decides all of them (the same crossings, tested).
type SureKept = bool;

/// Cheap test on the stand-in circles' crossing `p`: could it be a
/// transversal crossing within both spans? Exact for two circles (up to
/// rounding; the exact tests follow), conservative with margins otherwise.
/// `Some` where it could, with whether it is taken to be kept
/// ([`SureKept`], at angles with a tangent of `tan_sure` or more).
#[inline]
fn may_cross(
    a: &StandCircle,
    b: &StandCircle,
    p: &Point2,
    tan_min: f64,
    tan_sure: f64,
) -> Option<SureKept> {
    let u = p - a.centre;
    let v = p - b.centre;
    let (along_a, along_b) = (u.dot(&a.mid_dir), v.dot(&b.mid_dir));
    if along_a < a.cos_half_span * a.radius || along_b < b.cos_half_span * b.radius {
        return None;
    }
    // The tangents are normal to the radii: their angle is the radii's.
    let (cross, dot) = cross_dot(&u, &v);
    if cross < tan_min * dot {
        return None;
    }
    Some(
        cross >= tan_sure * dot
            && along_a >= a.cos_inner_span * a.radius
            && along_b >= b.cos_inner_span * b.radius,
    )
}

/// The transversality threshold and the prefilter's bounds, worked out
/// once. A pair passes the prefilter when its stand-in circles' crossing
/// angle is above `min_angle - m`, `m` the pair's [`StandIn::margin`]:
/// the cosine bound `cos(min - m) <= cos min + m sin min` and the tangent
/// bound `tan(min - m) >= tan min - m sec^2 min` (tangent is convex) let
/// through every pair the margin admits and need no trigonometry per
/// pair; neither is looser than the bounds at `min_angle - ANGLE_MARGIN`
/// (`cos_loose`, `tan_loose`).
#[derive(Debug, Clone, Copy)]
struct Threshold {
    min_angle: f64,
    cos_min: f64,
    sin_min: f64,
    tan_min: f64,
    sec2_min: f64,
    /// `1 / sin(min_angle / 2)`: the stand-in margins assume a crossing at
    /// half the threshold or more (below, the margin is at its cap).
    inv_sin_half: f64,
    cos_loose: f64,
    tan_loose: f64,
    /// `cos_limit(ANGLE_MARGIN)`, the largest of all pairs' limits.
    cos_widest: f64,
    /// Whether [`Threshold::transversal`] may decide from `tan_min` alone
    /// away from the threshold (not at or near 0 or 90 degrees, where the
    /// tangent is no use).
    tan_decides: bool,
}

impl Threshold {
    fn new(min_angle: f64) -> Threshold {
        let loose = min_angle - ANGLE_MARGIN;
        let mut th = Threshold {
            min_angle,
            cos_min: min_angle.cos(),
            sin_min: min_angle.sin(),
            tan_min: min_angle.tan(),
            sec2_min: 1.0 + min_angle.tan().powi(2),
            inv_sin_half: 1.0 / (min_angle / 2.0).sin(),
            // No bound from the angle at or below 0 (the circles' crossing
            // test is then the only one).
            cos_loose: if loose > 0.0 {
                loose.cos()
            } else {
                f64::INFINITY
            },
            tan_loose: if loose > 0.0 { loose.tan() } else { 0.0 },
            tan_decides: (1e-6..std::f64::consts::FRAC_PI_2 - 1e-6).contains(&min_angle),
            cos_widest: 0.0,
        };
        th.cos_widest = th.cos_limit(ANGLE_MARGIN);
        th
    }

    /// Whether curves with normals (or tangents) `u` and `v` cross at an
    /// angle a millionth (relative) or more below the threshold, which no
    /// difference between two refinements of the same crossing reaches.
    #[inline]
    fn clearly_below(&self, u: &Vector2, v: &Vector2) -> bool {
        let (cross, dot) = cross_dot(u, v);
        self.tan_decides && cross < self.tan_min * dot * (1.0 - 1e-6)
    }

    /// Whether curves with normals (or tangents) `u` and `v` at a crossing
    /// cross at more than `min_angle`: `atan2(|u x v|, |u . v|) >
    /// min_angle`, the angle between the lines in `[0, 90]` degrees. Where
    /// the cross product is more than a billionth away from `tan_min`
    /// times the dot product the comparison of the two says the same (the
    /// arc tangent is accurate to an ulp) and no arc tangent is taken;
    /// only crossings within that of the threshold take one.
    #[inline]
    fn transversal(&self, u: &Vector2, v: &Vector2) -> bool {
        let (cross, dot) = cross_dot(u, v);
        if self.tan_decides {
            let bound = self.tan_min * dot;
            if cross > bound * (1.0 + 1e-9) {
                return true;
            }
            if cross < bound * (1.0 - 1e-9) {
                return false;
            }
        }
        cross.atan2(dot) > self.min_angle
    }

    /// The tangent of the circles' crossing angle above which a pair with
    /// margin `m` is taken to be kept ([`SureKept`]): about `tan(min +
    /// 1.5 m)`, infinite where the tangent cannot decide.
    #[inline]
    fn tan_sure(&self, m: f64) -> f64 {
        if !self.tan_decides {
            return f64::INFINITY;
        }
        self.tan_min + 1.5 * m * self.sec2_min
    }

    /// The largest cosine of the circles' crossing angle a pair with
    /// margin `m` may have.
    #[inline]
    fn cos_limit(&self, m: f64) -> f64 {
        if self.min_angle <= 0.0 {
            return f64::INFINITY;
        }
        (self.cos_min + m * self.sin_min).min(self.cos_loose)
    }

    /// The smallest tangent of the circles' crossing angle a pair with
    /// margin `m` may have.
    #[inline]
    fn tan_limit(&self, m: f64) -> f64 {
        if self.min_angle <= 0.0 {
            return 0.0;
        }
        (self.tan_min - m * self.sec2_min).max(self.tan_loose)
    }
}

/// `|u x v|` and `|u . v|`: the sine and cosine of the angle between the
/// lines along `u` and `v`, in `[0, 90]` degrees, times `|u| |v|`.
#[inline]
fn cross_dot(u: &Vector2, v: &Vector2) -> (f64, f64) {
    ((u.x * v.y - u.y * v.x).abs(), u.dot(v).abs())
}

/// The stand-in circles' crossings that may be transversal crossings of
/// the arcs within both spans, given the pair's stand-in `margin`. The
/// circles cross (if at all) at the same angle at both points, the angle
/// between the radii there: below the prefilter's angle (or with no
/// crossing), no square root is taken; then each crossing is tested
/// against both spans and the angle ([`may_cross`]).
#[inline]
fn prefiltered_crossings(
    a: &StandCircle,
    b: &StandCircle,
    margin: f64,
    th: &Threshold,
) -> ([(Point2, SureKept); 2], usize) {
    let mut kept = [(a.centre, false); 2];
    if !circles_may_cross(a.centre, a.radius, b.centre, b.radius, th.cos_limit(margin)) {
        return (kept, 0);
    }
    let (pts, n) = crate::geometry::circle_intersections(a.centre, a.radius, b.centre, b.radius);
    let tan_min = th.tan_limit(margin);
    let mut k = 0;
    for p in &pts[..n] {
        if let Some(sure) = may_cross(a, b, p, tan_min, th.tan_sure(margin)) {
            kept[k] = (*p, sure);
            k += 1;
        }
    }
    (kept, k)
}

/// The transversal intersections of two prepared arcs, as parameter pairs.
fn transversal_crossings(a: &Prepared, b: &Prepared, th: &Threshold, out: &mut Vec<(f64, f64)>) {
    crossings_with(a, b, th, true, true, out)
}

/// [`transversal_crossings`], with the prefilter on the stand-in circles
/// and the look in the plane ([`locate`]) each left out when false (for
/// tests: neither changes the crossings). With both, the look is left
/// out for the crossings taken to be kept ([`SureKept`]).
fn crossings_with(
    a: &Prepared,
    b: &Prepared,
    th: &Threshold,
    prefilter: bool,
    screen: bool,
    out: &mut Vec<(f64, f64)>,
) {
    let exact = a.exact_circle && b.exact_circle;
    let (pts, n) = if prefilter {
        prefiltered_crossings(&a.circle, &b.circle, a.stand_in.margin(&b.stand_in, th), th)
    } else {
        let (ca, cb) = (&a.circle, &b.circle);
        let (pts, n) =
            crate::geometry::circle_intersections(ca.centre, ca.radius, cb.centre, cb.radius);
        (pts.map(|p| (p, false)), n)
    };
    for (p, sure) in &pts[..n] {
        let (t1, t2) = if exact {
            // The radii there, whose angle is the tangents'.
            if !th.transversal(&(p - a.circle.centre), &(p - b.circle.centre)) {
                continue;
            }
            (parameter_of(a, p), parameter_of(b, p))
        } else {
            if screen && !sure && clearly_dropped(a, b, *p, th) {
                continue;
            }
            match refine(a, b, parameter_of(a, p), parameter_of(b, p)) {
                Some((t1, t2, u, v)) if th.transversal(&u, &v) => (t1, t2),
                _ => continue,
            }
        };
        let (Some(t1), Some(t2)) = (in_span(&a.arc, t1), in_span(&b.arc, t2)) else {
            continue;
        };
        out.push((t1, t2));
    }
}

/// Edge of the index's square buckets, metres. A fixed lattice anchored at
/// the world origin, not fitted to the data (the old batch index took a
/// third of the mean arc extent), so that the buckets, hence each arc's
/// partners, are the same whatever arrived first. The partners found do
/// not depend on the edge at all: it decides how many entries each arc
/// adds (one per bucket its box covers) and how many a query reads (a
/// pair is read once, in one bucket, but a bucket also holds arcs whose
/// boxes miss the query's). On the office floor of `benches/scale.rs`
/// (arcs up to 8 m away, 3 m long), 0.32 M arcs, the whole index took
/// 214 MB with 2 m buckets and 257 MB with 1 m ones, in the same time;
/// 0.5 m took more memory and no less time, 0.25 m 10 % more time. At
/// 1.05 M arcs (stop 27, five rounds side by side), 4 m took 671 MB
/// against 730 MB for 2 m (3 m 686 MB, 6 m 651 MB) and 6.8-8.5 s against
/// 7.0-8.1 s, within the noise; 6 m and 8 m were slower, and at 80 k arcs
/// 8 m missed the first-level cache 15 % more often.
pub const BUCKET_EDGE: f64 = 4.0;

/// An arc whose box covers more buckets than this is listed once, in a list
/// every query scans, and scans all earlier arcs itself: the index's memory
/// stays linear whatever the arcs' size.
const MAX_BUCKETS_PER_ARC: i64 = 1024;

/// Arcs whose crossings are found between two distributions: bounds the
/// crossings in flight during a large batch (two blocks', as one block's
/// are handed to their arcs while the next is searched).
const BLOCK: usize = 4096;

/// Up to this many arcs in a batch, crossings are inserted into their
/// sorted lists one by one (a binary search and a move); beyond, pushed and
/// each changed list sorted once. Both give the same sorted lists.
const SMALL_BATCH: usize = 64;

/// New arcs searched by one task of a batch: their crossings go to one
/// buffer (one allocation per run of arcs, not per arc).
const QUERY_RUN: usize = 32;

/// A list's next candidate in the search's heap: the candidate's index
/// above the list's place among the query's lists, so that the largest
/// head is the highest index, as the pair `(index, list)` orders. One
/// word: a pair's halves were stored apart and loaded as one word by the
/// heap's sift, a store the load cannot take its value from, and perf put
/// a twentieth of the search on that load.
type Head = u64;

fn head(index: u32, list: u32) -> Head {
    (u64::from(index) << 32) | u64::from(list)
}

/// What one task finds for its run of new arcs: `(j, t_j, t_i)` for each
/// partner `j` of each arc `i`, arc after arc, and each arc's count of
/// them.
type RunCrossings = (Vec<(u32, f64, f64)>, Vec<u32>);

/// The published ATM, incrementally: arcs are inserted as they arrive, each
/// new arc is intersected with its partners among the arcs already there
/// (found through a fixed lattice of buckets over the arcs' bounding boxes),
/// and the reflection point of every arc whose crossings changed is
/// recomputed at once, so that [`AtmIndex::points`] is always current.
///
/// The partners of arc `i` are the arcs `j < i` (in insertion order) that
/// have at least one transversal crossing with it; with
/// [`AtmParams::max_partners`] `= Some(k)`, the `k` highest-indexed of
/// them, the most recent (see the [module docs](self)).
/// Inserting arcs one by one or in batches of any size, with any number of
/// threads, gives the same crossings and bit-identical points as
/// [`reflection_points`] on all of them. [`AtmVariant::ThesisSharedCells`]
/// is not incremental: the index always computes the published variant.
///
/// ```
/// use arcmap_core::{Arc, Point2};
/// use arcmap_core::atm::{AtmIndex, AtmParams};
/// let p = Point2::new(0.6, 0.8);
/// let arc = |c: Point2| {
///     let d = p - c;
///     let t = d.y.atan2(d.x);
///     Arc { centre: c, a: d.norm(), b: d.norm(), axis: 0.0, start: t - 0.2, end: t + 0.2 }
/// };
/// let mut index = AtmIndex::new(&AtmParams::default());
/// index.insert(&arc(Point2::new(0.0, 0.0)));
/// assert_eq!(index.points(), &[None]); // a lone arc has no point
/// index.insert(&arc(Point2::new(1.2, 0.0)));
/// assert!((index.points()[0].unwrap() - p).norm() < 1e-9);
/// ```
#[derive(Debug, Clone)]
pub struct AtmIndex {
    threshold: Threshold,
    /// Cap on partners per arc; `usize::MAX` for none.
    cap: usize,
    isolated: IsolatedArcs,
    /// Per arc, `None` where it is not well formed (no point, no partner).
    arcs: Vec<Option<Prepared>>,
    /// Bucket (column, row) -> the arcs whose box covers it, ascending,
    /// with their boxes, so that a query's box tests read one compact list.
    buckets: HashMap<Bucket, Lists>,
    /// Arcs covering too many buckets, ascending.
    oversized: List,
    /// Per arc, its transversal crossing parameters, sorted by `total_cmp`.
    crossings: Vec<Vec<f64>>,
    /// Per arc, its reflection point (kept current).
    points: Vec<Option<Point2>>,
}

/// A bucket's (column, row) on the lattice.
type Bucket = (i32, i32);

/// An arc in a bucket list: its stand-in circle (for the cheap
/// crossing-angle test, in the same `f64`s as [`Prepared`]), its box as
/// (min x, min y, max x, max y) rounded outwards to `f32` (a box test on
/// these lets through every pair whose exact boxes overlap, and a few
/// more, which the crossing test then rejects: it only saves work), its
/// index, and whether it is an exact circle. A query reads these alone
/// until a pair passes both tests: the arcs' prepared forms, scattered in
/// memory, are read for the few candidates left.
#[derive(Debug, Clone, Copy)]
struct Entry {
    centre: Point2,
    radius: f64,
    bounds: [f32; 4],
    index: u32,
    stand_in: StandIn,
}

impl Entry {
    fn new(index: u32, p: &Prepared) -> Entry {
        Entry {
            centre: p.circle.centre,
            radius: p.circle.radius,
            bounds: f32_box(&p.min, &p.max),
            index,
            stand_in: p.stand_in,
        }
    }

    /// Whether this (earlier) arc and the query `q` may cross
    /// transversally: their boxes overlap, and their stand-in circles pass
    /// [`circles_may_cross`] (the first of [`prefiltered_crossings`]'
    /// tests, on the same values). The span tests need the circles'
    /// crossings and more bytes an entry: measured slower here. Lists test
    /// eight entries at a time ([`Chunk::may_pair`]).
    #[inline]
    fn may_pair(&self, q: &Entry, th: &Threshold) -> bool {
        // The box test and the loosest circle test (most pairs fail one,
        // with no margin worked out) without a branch between them: each
        // alone passes too often to be predicted, both together seldom.
        let boxes = boxes_meet(&self.bounds, &q.bounds);
        let (gap, scale) = circles_gap(self.centre, self.radius, q.centre, q.radius);
        if !(boxes & (gap <= scale * th.cos_widest)) {
            return false;
        }
        gap <= scale * th.cos_limit(self.stand_in.margin(&q.stand_in, th))
    }
}

/// A bucket's entries, split by where each arc's box has its lower-left
/// corner's bucket: `[left of and below this one, left of it, below it,
/// this one]` ([`Lists::slot`]). A pair is taken in the bucket of its
/// boxes' overlap's lower-left corner, whose column is the larger of the
/// two corners' columns (and likewise the row), so in a bucket right of
/// the query's corner only arcs whose corner is in this column can pair
/// with it, and so on: a query reads only the lists whose pairs it takes
/// there, each pair once, with no list of the arcs seen.
#[derive(Debug, Clone, Default)]
struct Lists([List; 4]);

/// Entries of a list per run box ([`List::runs`]).
const RUN: usize = 32;

/// Entries a [`Chunk`] holds: one AVX register of `f32`s.
const LANES: usize = 8;
const _: () = assert!(RUN.is_multiple_of(LANES));

/// [`LANES`] consecutive entries of a [`List`] side by side, all that
/// [`Entry::may_pair`] reads of them, so that a query tests eight entries
/// with a few vector operations instead of one at a time.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
struct Chunk {
    min_x: [f32; LANES],
    min_y: [f32; LANES],
    max_x: [f32; LANES],
    max_y: [f32; LANES],
    tangent: [f32; LANES],
    offset: [f32; LANES],
    inv_radius: [f32; LANES],
    cx: [f64; LANES],
    cy: [f64; LANES],
    radius: [f64; LANES],
}

impl Chunk {
    /// Unused lanes never pass: an empty box (min above max) meets none.
    const EMPTY: Chunk = Chunk {
        min_x: [f32::INFINITY; LANES],
        min_y: [f32::INFINITY; LANES],
        max_x: [f32::NEG_INFINITY; LANES],
        max_y: [f32::NEG_INFINITY; LANES],
        tangent: [0.0; LANES],
        offset: [0.0; LANES],
        inv_radius: [0.0; LANES],
        cx: [0.0; LANES],
        cy: [0.0; LANES],
        radius: [0.0; LANES],
    };

    fn set(&mut self, l: usize, e: &Entry) {
        [self.min_x[l], self.min_y[l], self.max_x[l], self.max_y[l]] = e.bounds;
        (self.cx[l], self.cy[l], self.radius[l]) = (e.centre.x, e.centre.y, e.radius);
        let StandIn {
            tangent,
            offset,
            inv_radius,
        } = e.stand_in;
        (self.tangent[l], self.offset[l], self.inv_radius[l]) = (tangent, offset, inv_radius);
    }

    /// Lane `l`'s entry, with index `index`.
    fn entry(&self, l: usize, index: u32) -> Entry {
        Entry {
            centre: Point2::new(self.cx[l], self.cy[l]),
            radius: self.radius[l],
            bounds: [self.min_x[l], self.min_y[l], self.max_x[l], self.max_y[l]],
            index,
            stand_in: StandIn {
                tangent: self.tangent[l],
                offset: self.offset[l],
                inv_radius: self.inv_radius[l],
            },
        }
    }

    /// The lanes whose entries pass [`Entry::may_pair`] with the query
    /// `q`, as bits (lane `l` is bit `l`; an unused lane's is clear).
    #[inline]
    fn may_pair(&self, q: &Entry, th: &Threshold) -> u32 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            return unsafe { self.may_pair_avx(q, th) };
        }
        self.may_pair_plain(q, th)
    }

    /// [`Entry::may_pair`] lane by lane: what [`Chunk::may_pair_avx`]
    /// must give, and what runs without AVX.
    fn may_pair_plain(&self, q: &Entry, th: &Threshold) -> u32 {
        (0..LANES).fold(0, |mask, l| {
            mask | u32::from(self.entry(l, 0).may_pair(q, th)) << l
        })
    }

    /// [`Entry::may_pair`] in AVX, eight boxes and four circles to a
    /// register: the same IEEE operations in the same order (no fused
    /// multiply-add; ordered compares, false for a NaN as `<=` is; `min`
    /// and `max` with the operands placed so that a NaN goes where
    /// `f64::clamp` and `f64::min` send it), so the same decisions, which
    /// a test checks lane by lane.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn may_pair_avx(&self, q: &Entry, th: &Threshold) -> u32 {
        use std::arch::x86_64::*;
        // SAFETY (every load): the arrays hold LANES = 8 values, read as
        // one register of f32s or two of f64s; unaligned loads read any
        // address.
        let ps = |a: &[f32; LANES]| unsafe { _mm256_loadu_ps(a.as_ptr()) };
        let box_bits = crate::geometry::boxes_meet_avx(
            [
                ps(&self.min_x),
                ps(&self.min_y),
                ps(&self.max_x),
                ps(&self.max_y),
            ],
            &q.bounds,
        );
        if box_bits == 0 {
            // Most chunks (a pass of the robot elsewhere): no more work.
            return 0;
        }
        let set = _mm256_set1_pd;
        let (qx, qy, qr) = (set(q.centre.x), set(q.centre.y), set(q.radius));
        let qr2 = _mm256_mul_pd(qr, qr);
        let f = |v: f32| v as f64;
        let (q_tangent, q_offset, q_inv_r) = (
            set(f(q.stand_in.tangent)),
            set(f(q.stand_in.offset)),
            set(f(q.stand_in.inv_radius)),
        );
        let sign = set(-0.0);
        let half = |h: usize| {
            // SAFETY: lanes 4 h .. 4 h + 4 of eight.
            let pd = |a: &[f64; LANES]| unsafe { _mm256_loadu_pd(a.as_ptr().add(4 * h)) };
            let cvt =
                |a: &[f32; LANES]| unsafe { _mm256_cvtps_pd(_mm_loadu_ps(a.as_ptr().add(4 * h))) };
            // `circles_gap(centre, radius, q.centre, q.radius)`.
            let dx = _mm256_sub_pd(pd(&self.cx), qx);
            let dy = _mm256_sub_pd(pd(&self.cy), qy);
            let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let r = pd(&self.radius);
            let gap = _mm256_andnot_pd(
                sign,
                _mm256_sub_pd(_mm256_add_pd(_mm256_mul_pd(r, r), qr2), d2),
            );
            let scale = _mm256_mul_pd(_mm256_mul_pd(set(2.0), r), qr);
            let loosest =
                _mm256_cmp_pd::<_CMP_LE_OQ>(gap, _mm256_mul_pd(scale, set(th.cos_widest)));
            // `StandIn::margin`, then `Threshold::cos_limit`.
            let turn = _mm256_add_pd(cvt(&self.tangent), q_tangent);
            let drift = _mm256_mul_pd(
                _mm256_add_pd(cvt(&self.offset), q_offset),
                set(th.inv_sin_half),
            );
            let m = _mm256_mul_pd(
                set(2.0),
                _mm256_add_pd(
                    turn,
                    _mm256_mul_pd(drift, _mm256_add_pd(cvt(&self.inv_radius), q_inv_r)),
                ),
            );
            let m = _mm256_min_pd(set(ANGLE_MARGIN), _mm256_max_pd(set(1e-9), m));
            let limit = if th.min_angle <= 0.0 {
                set(f64::INFINITY)
            } else {
                _mm256_min_pd(
                    _mm256_add_pd(set(th.cos_min), _mm256_mul_pd(m, set(th.sin_min))),
                    set(th.cos_loose),
                )
            };
            let own = _mm256_cmp_pd::<_CMP_LE_OQ>(gap, _mm256_mul_pd(scale, limit));
            _mm256_movemask_pd(_mm256_and_pd(loosest, own)) as u32
        };
        box_bits & (half(0) | half(1) << 4)
    }
}

/// One list of entries, ascending by index, held as [`Chunk`]s and each
/// entry's index, with the union of the boxes of each run of [`RUN`]
/// consecutive entries: a query skips a run whose union misses its box.
/// Consecutive entries of a bucket mostly come from the same pass of the
/// robot and have much the same boxes, while most entries a query reads
/// miss its box (four in five on the office floor), so the runs skip
/// most of them at one test each.
#[derive(Debug, Clone, Default)]
struct List {
    chunks: Vec<Chunk>,
    index: Vec<u32>,
    runs: Vec<[f32; 4]>,
}

impl List {
    /// Bytes an entry takes in a list (its share of a chunk and its
    /// index), for [`index_bytes`].
    const ENTRY_BYTES: usize = std::mem::size_of::<Chunk>() / LANES + std::mem::size_of::<u32>();

    fn len(&self) -> usize {
        self.index.len()
    }

    fn push(&mut self, e: Entry) {
        let k = self.len();
        if k.is_multiple_of(RUN) {
            self.runs.push(e.bounds);
        } else if let Some(b) = self.runs.last_mut() {
            *b = [
                b[0].min(e.bounds[0]),
                b[1].min(e.bounds[1]),
                b[2].max(e.bounds[2]),
                b[3].max(e.bounds[3]),
            ];
        }
        if k.is_multiple_of(LANES) {
            self.chunks.push(Chunk::EMPTY);
        }
        if let Some(c) = self.chunks.last_mut() {
            c.set(k % LANES, &e);
        }
        self.index.push(e.index);
    }

    fn heap_bytes(&self) -> u64 {
        (self.chunks.capacity() * std::mem::size_of::<Chunk>()
            + self.index.capacity() * std::mem::size_of::<u32>()
            + self.runs.capacity() * std::mem::size_of::<[f32; 4]>()) as u64
    }

    /// Whether more than a fifth or so of its room is empty (lists grow
    /// by doubling).
    fn has_slack(&self) -> bool {
        let n = self.len();
        self.index.capacity() > n + n / 4 + 4
    }

    fn shrink_to_fit(&mut self) {
        self.chunks.shrink_to_fit();
        self.index.shrink_to_fit();
        self.runs.shrink_to_fit();
    }

    /// The entries before arc `i`, to be read from the last (the most
    /// recent) down.
    fn before(&self, i: usize) -> Scan<'_> {
        let end = self.index.partition_point(|&j| (j as usize) < i);
        Scan {
            list: self,
            at: end,
            end,
            passed: 0,
        }
    }
}

/// A query's place in a [`List`]: the entries below `at` are unread but
/// for those of `passed`, the lanes of the chunk starting at `at` that
/// passed [`Chunk::may_pair`] and are still to be given out.
#[derive(Debug, Clone, Copy)]
struct Scan<'a> {
    list: &'a List,
    at: usize,
    end: usize,
    passed: u32,
}

impl Scan<'_> {
    /// The index of the next entry down that passes [`Entry::may_pair`]
    /// with `query`. A run's box is looked at on entering the run from
    /// above (the first, partly read run's too: its box covers later
    /// arcs as well, which only lets more through); a chunk's entries are
    /// tested all at once.
    #[inline]
    fn next(&mut self, query: &Entry, th: &Threshold) -> Option<u32> {
        loop {
            if self.passed != 0 {
                // The highest lane first: descending index order.
                let l = 31 - self.passed.leading_zeros();
                self.passed &= !(1 << l);
                return Some(self.list.index[self.at + l as usize]);
            }
            if self.at == 0 {
                return None;
            }
            let k = self.at - 1;
            if (self.at.is_multiple_of(RUN) || self.at == self.end)
                && !boxes_meet(&self.list.runs[k / RUN], &query.bounds)
            {
                self.at = k / RUN * RUN;
                continue;
            }
            let start = k / LANES * LANES;
            let lanes = (1u32 << (self.at - start)) - 1;
            self.passed = self.list.chunks[k / LANES].may_pair(query, th) & lanes;
            self.at = start;
        }
    }
}

impl Lists {
    /// The list of an arc whose box's corner is bucket `corner`, in
    /// bucket `at`.
    fn slot(corner: Bucket, at: Bucket) -> usize {
        2 * usize::from(corner.0 == at.0) + usize::from(corner.1 == at.1)
    }
}

/// The bucket range of a box, `None` when it covers too many buckets (or
/// lies beyond the `i32` lattice, a billion kilometres out).
fn bucket_range(b: &[f64; 4]) -> Option<(i32, i32, i32, i32)> {
    let k = |v: f64| (v / BUCKET_EDGE).floor();
    let (x0, y0, x1, y1) = (k(b[0]), k(b[1]), k(b[2]), k(b[3]));
    let limit = MAX_BUCKETS_PER_ARC as f64;
    let lattice = |v: f64| (i32::MIN as f64..=i32::MAX as f64).contains(&v);
    if !(x1 - x0 < limit
        && y1 - y0 < limit
        && (x1 - x0 + 1.0) * (y1 - y0 + 1.0) <= limit
        && [x0, y0, x1, y1].into_iter().all(lattice))
    {
        // Also where a bound is not finite (comparisons with NaN fail).
        return None;
    }
    Some((x0 as i32, y0 as i32, x1 as i32, y1 as i32))
}

/// A lower bound on the bytes an [`AtmIndex`] of `arcs` takes before any
/// crossing is found: each arc's prepared form and lists, and its entry
/// in every bucket its box covers (at most 1,024; beyond, one list).
/// The crossings come on top, at most `2 max_partners` parameters an arc.
/// For the memory budget (`--max-memory`), checked before the index is
/// built: arcs with wide beams and long ranges cover many buckets.
pub fn index_bytes(arcs: &[Arc]) -> u64 {
    let per_arc = (std::mem::size_of::<Option<Prepared>>()
        + std::mem::size_of::<Vec<f64>>()
        + std::mem::size_of::<Option<Point2>>()) as u64;
    arcs.par_iter()
        .map(|arc| {
            let buckets = prepare(arc).map_or(0, |p| match bucket_range(&p.bounds()) {
                Some((x0, y0, x1, y1)) => ((x1 - x0 + 1) * (y1 - y0 + 1)) as u64,
                None => 1,
            });
            per_arc + List::ENTRY_BYTES as u64 * buckets
        })
        .sum()
}

/// A sorted list's median, as MATLAB's `median` (mean of the two middle
/// values for an even count).
fn sorted_median(values: &[f64]) -> f64 {
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

/// The point of an arc given its sorted crossing parameters.
fn point_of(arc: &Option<Prepared>, ts: &[f64], isolated: IsolatedArcs) -> Option<Point2> {
    let p = arc.as_ref()?;
    if ts.is_empty() {
        return match isolated {
            IsolatedArcs::Drop => None,
            IsolatedArcs::Midpoint => Some(p.arc.midpoint()),
        };
    }
    Some(p.arc.point_at(sorted_median(ts)))
}

impl AtmIndex {
    /// An empty index with `params`' threshold, partner cap and treatment
    /// of isolated arcs (its `variant` is ignored: see the type's docs).
    pub fn new(params: &AtmParams) -> AtmIndex {
        AtmIndex {
            threshold: Threshold::new(params.min_crossing_angle),
            // Some(0) meant "no cap" before the index, and still does.
            cap: match params.max_partners {
                Some(k) if k > 0 => k,
                _ => usize::MAX,
            },
            isolated: params.isolated,
            arcs: Vec::new(),
            buckets: HashMap::new(),
            oversized: List::default(),
            crossings: Vec::new(),
            points: Vec::new(),
        }
    }

    /// The bytes this index holds on the heap (capacities, not lengths):
    /// the arcs' prepared forms, the bucket lists and their table, the
    /// crossing parameters and the points. Not counted: the allocator's
    /// own overhead per allocation.
    pub fn heap_bytes(&self) -> u64 {
        use std::mem::size_of;
        let vec = |cap: usize, item: usize| (cap * item) as u64;
        let lists: u64 = self
            .buckets
            .values()
            .flat_map(|l| l.0.iter())
            .map(List::heap_bytes)
            .sum();
        let table = vec(self.buckets.capacity(), size_of::<(Bucket, Lists)>() + 1);
        let crossings: u64 = self
            .crossings
            .iter()
            .map(|ts| vec(ts.capacity(), size_of::<f64>()))
            .sum();
        vec(self.arcs.capacity(), size_of::<Option<Prepared>>())
            + lists
            + table
            + self.oversized.heap_bytes()
            + vec(self.crossings.capacity(), size_of::<Vec<f64>>())
            + crossings
            + vec(self.points.capacity(), size_of::<Option<Point2>>())
    }

    /// Number of arcs inserted.
    pub fn len(&self) -> usize {
        self.arcs.len()
    }

    /// Whether no arc was inserted.
    pub fn is_empty(&self) -> bool {
        self.arcs.is_empty()
    }

    /// The reflection point of each arc, in insertion order (`None` as in
    /// [`reflection_points`]).
    pub fn points(&self) -> &[Option<Point2>] {
        &self.points
    }

    /// The map of the points on `spec`, undilated (as
    /// [`transversal_median`]).
    pub fn map(&self, spec: &GridSpec) -> BinaryMap {
        map_of(&self.points, spec)
    }

    /// Inserts one arc: see [`AtmIndex::insert_batch`].
    pub fn insert(&mut self, arc: &Arc) {
        self.insert_batch(std::slice::from_ref(arc))
    }

    /// Inserts arcs in order: each is intersected with its partners among
    /// all arcs before it (those already in the index and those before it
    /// in `arcs`), in parallel over the new arcs; the points of the new
    /// arcs and of every arc that gained a crossing are recomputed. Costs
    /// in proportion to the new arcs and their partners' crossings, not to
    /// the index's size. An arc that is not well formed gets no point and
    /// is nobody's partner.
    ///
    /// Arcs are indexed with `u32`: the index holds at most 2^32 - 1.
    pub fn insert_batch(&mut self, arcs: &[Arc]) {
        let base = self.arcs.len();
        let end = base + arcs.len();
        let prepared: Vec<Option<Prepared>> = arcs.par_iter().map(prepare).collect();
        self.list(base, &prepared);
        self.arcs.extend(prepared);
        self.crossings.resize_with(end, Vec::new);
        self.points.resize(end, None);

        let small = arcs.len() <= SMALL_BATCH;
        // Old arcs that gained a crossing (the new ones are all recomputed).
        let mut touched: Vec<u32> = Vec::new();
        // The crossings are handed out while the next block is searched:
        // the hand-out runs on one thread, and the search reads only the
        // arcs and the buckets.
        let mut crossings = std::mem::take(&mut self.crossings);
        let this = &*self;
        let search = |block: usize| -> Vec<RunCrossings> {
            let block_end = (block + BLOCK).min(end);
            // Per run of QUERY_RUN new arcs, (j, t_j, t_i) for each partner
            // j < i of each arc i, and each arc's count of them: one
            // allocation a run, not one an arc.
            (block..block_end)
                .into_par_iter()
                .step_by(QUERY_RUN)
                .map_init(
                    || (BinaryHeap::new(), Vec::new(), Vec::new()),
                    |(heads, pairs, lists), first| {
                        let queries = first..(first + QUERY_RUN).min(block_end);
                        let mut out = Vec::new();
                        let mut counts = Vec::with_capacity(queries.len());
                        for i in queries {
                            let before = out.len();
                            if let Some(b) = &this.arcs[i] {
                                this.crossings_found(i, b, heads, pairs, lists, &mut out);
                            }
                            counts.push((out.len() - before) as u32);
                        }
                        (out, counts)
                    },
                )
                .collect()
        };
        // Block after block, in order: the same lists whatever the
        // overlap.
        let hand_out = |block: usize,
                        found: Vec<RunCrossings>,
                        crossings: &mut Vec<Vec<f64>>,
                        touched: &mut Vec<u32>| {
            let per_arc = found.iter().flat_map(|(out, counts)| {
                let mut rest = out.as_slice();
                counts.iter().map(move |&n| {
                    let (list, tail) = rest.split_at(n as usize);
                    rest = tail;
                    list
                })
            });
            for (i, list) in (block..).zip(per_arc) {
                // A new arc's own crossings are all here: room for them
                // and no more (at 10^6 arcs, the doubling's slack was a
                // fifth of the index).
                crossings[i].reserve_exact(list.len());
                for &(j, tj, ti) in list {
                    let ju = j as usize;
                    if ju < base {
                        touched.push(j);
                    }
                    for (k, t) in [(ju, tj), (i, ti)] {
                        let ts = &mut crossings[k];
                        if small {
                            let at = ts.partition_point(|x| x.total_cmp(&t).is_lt());
                            ts.insert(at, t);
                        } else {
                            ts.push(t);
                        }
                    }
                }
            }
        };
        let mut searched: Option<(usize, Vec<RunCrossings>)> = None;
        for block in (base..end).step_by(BLOCK) {
            let found = match searched.take() {
                None => search(block),
                Some((before, found)) => {
                    let ((), next) = rayon::join(
                        || hand_out(before, found, &mut crossings, &mut touched),
                        || search(block),
                    );
                    next
                }
            };
            searched = Some((block, found));
        }
        if let Some((block, found)) = searched {
            hand_out(block, found, &mut crossings, &mut touched);
        }
        self.crossings = crossings;
        if !small {
            // Lists grow by doubling: after a large batch, a third of their
            // room was empty.
            self.buckets
                .par_iter_mut()
                .flat_map(|(_, l)| l.0.par_iter_mut())
                .filter(|v| v.has_slack())
                .for_each(List::shrink_to_fit);
        }
        touched.sort_unstable();
        touched.dedup();
        let isolated = self.isolated;
        let refresh = |ts: &mut Vec<f64>, point: &mut Option<Point2>, arc: &Option<Prepared>| {
            if !small {
                ts.sort_unstable_by(f64::total_cmp);
                // The early arcs of a place take crossings from many later
                // ones, grown by doubling.
                if ts.capacity() > ts.len() + ts.len() / 4 + 4 {
                    ts.shrink_to_fit();
                }
            }
            *point = point_of(arc, ts, isolated);
        };
        for &j in &touched {
            let j = j as usize;
            refresh(&mut self.crossings[j], &mut self.points[j], &self.arcs[j]);
        }
        self.crossings[base..]
            .par_iter_mut()
            .zip(self.points[base..].par_iter_mut())
            .zip(self.arcs[base..].par_iter())
            .for_each(|((ts, point), arc)| refresh(ts, point, arc));
    }

    /// Lists the new arcs (`prepared`, from arc `base` on) in the buckets
    /// their boxes cover, each list in ascending order. A large batch is
    /// listed in parallel by bucket row (each thread reads every new arc
    /// and lists it in its own rows): at 10^6 arcs, listing them took
    /// 0.4 s on one thread, mostly the first touch of the lists' pages.
    fn list(&mut self, base: usize, prepared: &[Option<Prepared>]) {
        // An arc that is not well formed is in no list.
        let arcs = || {
            prepared
                .iter()
                .enumerate()
                .filter_map(|(k, p)| p.as_ref().map(|p| ((base + k) as u32, p)))
        };
        // The rows `keep` takes of each arc's buckets, in `buckets`.
        let list_rows = |buckets: &mut HashMap<Bucket, Lists>, keep: &dyn Fn(i32) -> bool| {
            for (k, p) in arcs() {
                let Some((x0, y0, x1, y1)) = bucket_range(&p.bounds()) else {
                    continue;
                };
                let entry = Entry::new(k, p);
                for y in (y0..=y1).filter(|&y| keep(y)) {
                    for x in x0..=x1 {
                        let slot = Lists::slot((x0, y0), (x, y));
                        buckets.entry((x, y)).or_default().0[slot].push(entry);
                    }
                }
            }
        };
        let list_oversized = |oversized: &mut List| {
            for (k, p) in arcs() {
                if bucket_range(&p.bounds()).is_none() {
                    oversized.push(Entry::new(k, p));
                }
            }
        };
        let parts = if prepared.len() >= BLOCK {
            rayon::current_num_threads().clamp(1, 64)
        } else {
            1
        };
        if parts == 1 {
            list_rows(&mut self.buckets, &|_| true);
            list_oversized(&mut self.oversized);
            return;
        }
        let part = |y: i32| y.rem_euclid(parts as i32) as usize;
        let mut maps: Vec<HashMap<Bucket, Lists>> = vec![HashMap::new(); parts];
        for (b, lists) in std::mem::take(&mut self.buckets) {
            maps[part(b.1)].insert(b, lists);
        }
        let oversized = &mut self.oversized;
        rayon::join(
            || {
                maps.par_iter_mut()
                    .enumerate()
                    .for_each(|(t, buckets)| list_rows(buckets, &|y| part(y) == t))
            },
            || list_oversized(oversized),
        );
        self.buckets = maps.into_iter().flatten().collect();
    }

    /// The crossings of arc `i` (well formed, `b`) with its partners,
    /// appended to `out` as `(j, t_j, t_i)`: the arcs `j < i` with at
    /// least one transversal crossing with it, at most `cap` of them, the
    /// highest-indexed. The candidates are the arcs in the buckets its box
    /// covers (each pair read once, in the bucket of its boxes' overlap's
    /// corner: see [`Lists`]) and in the oversized list that pass
    /// [`Entry::may_pair`]; they are tested in descending index order, the
    /// lists (each ascending, read from the top) merged through a heap of
    /// their next candidates, and the search stops at the `cap`-th arc that
    /// crosses: it reads the lists down to that arc, not all the arcs in
    /// the buckets.
    fn crossings_found<'a>(
        &'a self,
        i: usize,
        b: &Prepared,
        heads: &mut BinaryHeap<Head>,
        pairs: &mut Vec<(f64, f64)>,
        lists: &mut Vec<Scan<'a>>,
        out: &mut Vec<(u32, f64, f64)>,
    ) {
        let query = Entry::new(i as u32, b);
        let Some((x0, y0, x1, y1)) = bucket_range(&b.bounds()) else {
            // Rare (an arc many metres long): every earlier arc, once.
            let mut all = List::default();
            for (j, a) in self.arcs[..i].iter().enumerate() {
                if let Some(a) = a {
                    all.push(Entry::new(j as u32, a));
                }
            }
            return self.partners_in(&query, b, &mut [all.before(i)], heads, pairs, out);
        };
        lists.clear();
        for y in y0..=y1 {
            for x in x0..=x1 {
                let Some(Lists(slots)) = self.buckets.get(&(x, y)) else {
                    continue;
                };
                // Right of the query's corner, only arcs whose corner is in
                // this column pair with it here; above it, only those whose
                // corner is in this row.
                for (slot, list) in slots.iter().enumerate() {
                    if (x == x0 || slot & 2 != 0) && (y == y0 || slot & 1 != 0) {
                        lists.push(list.before(i));
                    }
                }
            }
        }
        lists.push(self.oversized.before(i));
        self.partners_in(&query, b, lists, heads, pairs, out);
    }

    /// The search of [`AtmIndex::crossings_found`] over the lists of its
    /// query (`query`, prepared as `b`): each list's next candidate, merged
    /// in descending index order (a pair is in one list only), read no
    /// further than the `cap`-th partner. Appends to `out`.
    fn partners_in(
        &self,
        query: &Entry,
        b: &Prepared,
        lists: &mut [Scan<'_>],
        heads: &mut BinaryHeap<Head>,
        pairs: &mut Vec<(f64, f64)>,
        out: &mut Vec<(u32, f64, f64)>,
    ) {
        let th = &self.threshold;
        heads.clear();
        for (k, list) in lists.iter_mut().enumerate() {
            if let Some(j) = list.next(query, th) {
                heads.push(head(j, k as u32));
            }
        }
        let mut found = 0;
        while let Some(top) = heads.pop() {
            let (j, k) = ((top >> 32) as u32, top as u32);
            if let Some(n) = lists[k as usize].next(query, th) {
                heads.push(head(n, k));
            }
            let Some(a) = &self.arcs[j as usize] else {
                continue;
            };
            pairs.clear();
            // The lower index first, as the crossings were always
            // computed: the same bits either way.
            transversal_crossings(a, b, th, pairs);
            if pairs.is_empty() {
                continue;
            }
            out.extend(pairs.iter().map(|&(tj, ti)| (j, tj, ti)));
            found += 1;
            if found == self.cap {
                return;
            }
        }
    }

    /// Arc `i`'s crossing parameters, sorted.
    #[cfg(test)]
    fn crossings_of(&self, i: usize) -> &[f64] {
        &self.crossings[i]
    }
}

/// The cells of the points on `spec`.
fn map_of(points: &[Option<Point2>], spec: &GridSpec) -> BinaryMap {
    let mut map = BinaryMap::empty(*spec);
    for p in points.iter().flatten() {
        if let Some((c, r)) = spec.cell_of(p) {
            map.values[spec.index(c, r)] = 1;
        }
    }
    map
}

fn published(arcs: &[Arc], params: &AtmParams) -> Vec<Option<Point2>> {
    let mut index = AtmIndex::new(params);
    index.insert_batch(arcs);
    index.points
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
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn a_chunk_tests_its_entries_as_each_entry_alone_does() {
        // Lists test eight entries at once (in AVX where the CPU has it):
        // the same decisions as `Entry::may_pair` one by one, for every
        // lane of partly filled chunks too, at thresholds from 0 (no bound
        // from the angle) to 60 degrees. The scatter's arcs cross at every
        // angle, so many pairs fall on either side of the loose and the
        // pair's own limits.
        let arcs = scatter(400);
        let entries: Vec<Entry> = arcs
            .iter()
            .enumerate()
            .filter_map(|(k, a)| prepare(a).map(|p| Entry::new(k as u32, &p)))
            .collect();
        let (mut passed, mut failed) = (0, 0);
        for deg in [0.0, 3.0, 10.0, 25.0, 60.0] {
            let th = Threshold::new(f64::to_radians(deg));
            for len in [1, 7, 8, 13, 64] {
                let mut list = List::default();
                for e in &entries[..len] {
                    list.push(*e);
                }
                for q in entries.iter().step_by(3) {
                    for (c, chunk) in list.chunks.iter().enumerate() {
                        let mask = chunk.may_pair(q, &th);
                        assert_eq!(mask, chunk.may_pair_plain(q, &th));
                        for l in 0..LANES {
                            let k = c * LANES + l;
                            let want = k < len && entries[k].may_pair(q, &th);
                            assert_eq!(mask >> l & 1 == 1, want, "{deg} {len} {k}");
                            passed += usize::from(want);
                            failed += usize::from(k < len && !want);
                        }
                    }
                }
            }
        }
        assert!(passed > 1000 && failed > 1000, "{passed} {failed}");
    }

    #[test]
    fn a_scan_gives_the_entries_that_may_pair_in_descending_order() {
        // Through runs skipped at one test and chunks tested at once: the
        // entries below `i` that pass `Entry::may_pair`, highest first.
        let arcs = scatter(300);
        let th = Threshold::new(10f64.to_radians());
        let mut list = List::default();
        let prepared: Vec<Option<Prepared>> = arcs.iter().map(prepare).collect();
        for (k, p) in prepared.iter().enumerate() {
            if let Some(p) = p {
                list.push(Entry::new(k as u32, p));
            }
        }
        for (i, q) in prepared.iter().enumerate().step_by(7) {
            let Some(q) = q else { continue };
            let query = Entry::new(i as u32, q);
            let mut scan = list.before(i);
            let got: Vec<u32> = std::iter::from_fn(|| scan.next(&query, &th)).collect();
            let want: Vec<u32> = (0..i)
                .rev()
                .filter_map(|j| prepared[j].as_ref().map(|p| Entry::new(j as u32, p)))
                .filter(|e| e.may_pair(&query, &th))
                .map(|e| e.index)
                .collect();
            assert_eq!(got, want, "{i}");
        }
    }

    #[test]
    fn the_index_estimate_counts_the_buckets_an_arc_covers() {
        let arc = |half_beam: f64, range: f64| {
            let echo =
                crate::Echo::monostatic(Point2::new(0.3, 0.3), 0.7, half_beam, range).unwrap();
            Arc::from_echo(&echo, &crate::arc::ArcOptions::default()).unwrap()
        };
        let narrow = index_bytes(&[arc(0.2, 0.4)]);
        let wide = index_bytes(&[arc(1.5, 7.0)]);
        // One entry per bucket of the lattice that the box covers: the
        // wide arc's box (about 14 x 10 m) covers several, the narrow
        // one's (under a metre, at the lattice's corner) one.
        let buckets = |arc: &Arc| {
            let (x0, y0, x1, y1) = bucket_range(&prepare(arc).unwrap().bounds()).unwrap();
            ((x1 - x0 + 1) * (y1 - y0 + 1)) as u64
        };
        let (n, w) = (buckets(&arc(0.2, 0.4)), buckets(&arc(1.5, 7.0)));
        assert_eq!(n, 1);
        assert!(w >= 9, "{w}");
        let entry = List::ENTRY_BYTES as u64;
        assert_eq!(wide - narrow, (w - n) * entry, "{narrow} {wide}");
        let many = vec![arc(1.5, 7.0); 1000];
        assert_eq!(index_bytes(&many), 1000 * wide);
        let budget = crate::budget::MemoryBudget::new(999 * wide);
        assert!(budget.check(|| "ATM".into(), index_bytes(&many)).is_err());
    }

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
        let mut rng = crate::test_rng::Lcg(12345);
        let mut next = || rng.unit();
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

    /// `scatter(n)` and two arcs hundreds of metres long through the same
    /// square (the index's oversized list), one early and one late.
    fn scatter_with_long_arcs(n: usize) -> Vec<Arc> {
        let mut arcs = scatter(n);
        let long = |x: f64| Arc {
            centre: Point2::new(x, -300.0),
            a: 300.3,
            b: 300.3,
            axis: 0.0,
            start: std::f64::consts::FRAC_PI_2 - 0.35,
            end: std::f64::consts::FRAC_PI_2 + 0.35,
        };
        arcs.insert(3, long(0.1));
        arcs.push(long(-0.2));
        arcs
    }

    /// Every arc's crossings by brute force over the pairs the cap allows:
    /// for arc `i`, the `cap` highest-indexed earlier arcs with at least one
    /// transversal crossing with it (all earlier arcs tested, from the
    /// last down, no boxes).
    fn brute_crossings(arcs: &[Arc], min: f64, cap: usize) -> Vec<Vec<f64>> {
        let prepared: Vec<Option<Prepared>> = arcs.iter().map(prepare).collect();
        let threshold = Threshold::new(min);
        let mut out: Vec<Vec<f64>> = vec![Vec::new(); arcs.len()];
        let mut pairs = Vec::new();
        for i in 0..arcs.len() {
            let Some(b) = &prepared[i] else { continue };
            let mut partners = 0;
            for j in (0..i).rev() {
                let Some(a) = &prepared[j] else { continue };
                if partners == cap {
                    break;
                }
                pairs.clear();
                transversal_crossings(a, b, &threshold, &mut pairs);
                partners += usize::from(!pairs.is_empty());
                for &(tj, ti) in &pairs {
                    out[j].push(tj);
                    out[i].push(ti);
                }
            }
        }
        for ts in &mut out {
            ts.sort_by(f64::total_cmp);
        }
        out
    }

    fn crossings_of_index(index: &AtmIndex) -> Vec<Vec<f64>> {
        (0..index.len())
            .map(|i| index.crossings_of(i).to_vec())
            .collect()
    }

    #[test]
    fn the_index_finds_what_all_pairs_finds_online_and_in_batches() {
        let arcs = scatter_with_long_arcs(300);
        for cap in [None, Some(5)] {
            let params = AtmParams {
                max_partners: cap,
                ..AtmParams::default()
            };
            let slow = brute_crossings(&arcs, params.min_crossing_angle, cap.unwrap_or(usize::MAX));
            let total: usize = slow.iter().map(Vec::len).sum();
            assert!(total > 100, "{total}");
            // The long arcs cross many others.
            // The long arcs (the oversized list) cross many others.
            if cap.is_none() {
                assert!(slow[3].len() > 5 && slow[arcs.len() - 1].len() > 5);
            }
            let mut batch = AtmIndex::new(&params);
            batch.insert_batch(&arcs);
            assert_eq!(crossings_of_index(&batch), slow, "batch, cap {cap:?}");
            let mut online = AtmIndex::new(&params);
            for a in &arcs {
                online.insert(a);
            }
            assert_eq!(crossings_of_index(&online), slow, "online, cap {cap:?}");
            assert_eq!(online.points(), batch.points());
            // Bursts of uneven sizes, both sides of SMALL_BATCH.
            let mut bursts = AtmIndex::new(&params);
            let mut at = 0;
            for size in [1, 70, 2, 150].into_iter().cycle() {
                let next = (at + size).min(arcs.len());
                bursts.insert_batch(&arcs[at..next]);
                at = next;
                if at == arcs.len() {
                    break;
                }
            }
            assert_eq!(crossings_of_index(&bursts), slow, "bursts, cap {cap:?}");
            assert_eq!(bursts.points(), batch.points());
        }
    }

    #[test]
    fn the_cap_takes_the_highest_indexed_partners() {
        let arcs = scatter(300);
        let all = brute_crossings(&arcs, 10f64.to_radians(), usize::MAX);
        let capped = brute_crossings(&arcs, 10f64.to_radians(), 3);
        // The cap must bind here, else this test shows nothing.
        assert_ne!(all, capped);
        let params = AtmParams {
            max_partners: Some(3),
            ..AtmParams::default()
        };
        let mut index = AtmIndex::new(&params);
        index.insert_batch(&arcs);
        assert_eq!(crossings_of_index(&index), capped);
    }

    #[test]
    fn the_cap_counts_partners_that_cross_not_candidates() {
        // Arc 0 across arcs 1, 2 and 3 of a wall-following family (centres
        // 1 or 2 cm apart, crossing at well under a degree): with a cap of
        // 1, arc 3's partner is arc 0, the highest-indexed that crosses
        // it, not arc 2 or 1, whose boxes overlap its box but which do not.
        let family = |x: f64| through((x, 0.0), (x, 1.0), 0.2);
        let q = family(0.0).point_at(FRAC_PI_2 + 0.1);
        let arcs = [
            through((-0.9, 0.3), (q.x, q.y), 0.2),
            family(0.0),
            family(0.01),
            family(0.03),
        ];
        let params = AtmParams {
            max_partners: Some(1),
            ..AtmParams::default()
        };
        let mut index = AtmIndex::new(&params);
        index.insert_batch(&arcs);
        assert_eq!(
            crossings_of_index(&index),
            brute_crossings(&arcs, params.min_crossing_angle, 1)
        );
        // Each of the family crosses arc 0 once and nothing else.
        for i in 1..4 {
            assert_eq!(index.crossings_of(i).len(), 1, "arc {i}");
        }
        assert_eq!(index.crossings_of(0).len(), 3);
        assert!((index.points()[3].unwrap() - q).norm() < 0.01);
    }

    #[test]
    fn an_arc_far_away_changes_no_point() {
        let arcs = scatter(200);
        let mut index = AtmIndex::new(&AtmParams::default());
        index.insert_batch(&arcs);
        let before = index.points().to_vec();
        assert!(before.iter().flatten().count() > 50);
        // Two arcs crossing each other 10 m away from the others.
        let p = (10.37, 10.91);
        index.insert(&through((10.0, 10.0), p, 0.2));
        index.insert(&through((11.1, 9.8), p, 0.2));
        assert_eq!(&index.points()[..arcs.len()], before.as_slice());
        let q = index.points()[arcs.len()].expect("the far pair crosses");
        assert!((q - Point2::new(p.0, p.1)).norm() < 1e-9);
    }

    #[test]
    fn a_new_crossing_updates_the_old_arcs_point() {
        // Arc 0 crosses arc 1 at p; arc 2 crosses arc 0 elsewhere: arc 0's
        // point moves to the median of its two crossings' parameters.
        let p = (0.37, 0.91);
        let a0 = through((0.0, 0.0), p, 0.3);
        let mut index = AtmIndex::new(&AtmParams::default());
        index.insert(&a0);
        index.insert(&through((1.1, -0.2), p, 0.2));
        let first = index.points()[0].unwrap();
        let q = a0.point_at(a0.start + 0.1);
        index.insert(&through((-0.9, 0.3), (q.x, q.y), 0.2));
        let moved = index.points()[0].unwrap();
        assert!((first - Point2::new(p.0, p.1)).norm() < 1e-9);
        assert!((moved - first).norm() > 1e-3);
        assert_eq!(
            index.points(),
            reflection_points(
                &[
                    a0,
                    through((1.1, -0.2), p, 0.2),
                    through((-0.9, 0.3), (q.x, q.y), 0.2)
                ],
                &spec(),
                &AtmParams::default()
            )
        );
    }

    #[test]
    fn prefilter_drops_no_crossing() {
        let arcs = scatter(400);
        let prepared: Vec<Prepared> = arcs.iter().filter_map(prepare).collect();
        let (mut with, mut without) = (Vec::new(), Vec::new());
        let mut kept = 0;
        // Crossings with an ellipse that skip the look in the plane
        // ([`SureKept`]) and that take it.
        let (mut sure, mut looked) = (0, 0);
        for min_deg in [0.0f64, 3.0, 10.0, 30.0] {
            let min = Threshold::new(min_deg.to_radians());
            for i in 0..prepared.len() {
                for j in i + 1..prepared.len() {
                    let (a, b) = (&prepared[i], &prepared[j]);
                    with.clear();
                    without.clear();
                    crossings_with(a, b, &min, true, true, &mut with);
                    crossings_with(a, b, &min, false, true, &mut without);
                    assert_eq!(with, without, "arcs {i} {j}");
                    kept += with.len();
                    if !(a.exact_circle && b.exact_circle) {
                        let margin = a.stand_in.margin(&b.stand_in, &min);
                        let (pts, n) = prefiltered_crossings(&a.circle, &b.circle, margin, &min);
                        for &(_, s) in &pts[..n] {
                            (sure, looked) = (sure + usize::from(s), looked + usize::from(!s));
                        }
                    }
                }
            }
        }
        assert!(kept > 200, "{kept}");
        assert!(sure > 50 && looked > 50, "{sure} sure, {looked} looked at");
    }

    /// The look in the plane drops only crossings the parametric
    /// refinement would drop: the crossings are the same bits with and
    /// without it, and it does drop some (below the angle, or outside a
    /// span).
    #[test]
    fn the_look_in_the_plane_drops_no_crossing() {
        let arcs = scatter(400);
        let prepared: Vec<Prepared> = arcs.iter().filter_map(prepare).collect();
        let (mut with, mut without) = (Vec::new(), Vec::new());
        let (mut kept, mut dropped) = (0, 0);
        for min_deg in [0.0f64, 3.0, 10.0, 30.0] {
            let th = Threshold::new(min_deg.to_radians());
            for i in 0..prepared.len() {
                for j in i + 1..prepared.len() {
                    let (a, b) = (&prepared[i], &prepared[j]);
                    with.clear();
                    without.clear();
                    crossings_with(a, b, &th, false, true, &mut with);
                    crossings_with(a, b, &th, false, false, &mut without);
                    assert_eq!(with, without, "arcs {i} {j} at {min_deg} degrees");
                    kept += with.len();
                    if a.exact_circle && b.exact_circle {
                        continue;
                    }
                    let (c, r) = (
                        (a.circle.centre, a.circle.radius),
                        (b.circle.centre, b.circle.radius),
                    );
                    let (pts, n) = crate::geometry::circle_intersections(c.0, c.1, r.0, r.1);
                    for p in &pts[..n] {
                        dropped += usize::from(clearly_dropped(a, b, *p, &th));
                    }
                }
            }
        }
        assert!(kept > 200, "{kept}");
        assert!(dropped > 1000, "{dropped}");
    }

    #[test]
    fn the_span_screen_says_outside_only_where_the_parameter_is() {
        // Circles and ellipses, half-spans from a microradian to all
        // around, points at every angle and near both ends (within a few
        // screens' margins), nearer and farther than the curve.
        let mut rng = crate::test_rng::Lcg(5);
        let mut outside = 0;
        for k in 0..3000 {
            let a = 0.2 + 3.0 * rng.unit();
            let b = if k % 2 == 0 {
                a
            } else {
                a * (0.5 + rng.unit())
            };
            let half = [1e-6, 0.01, 0.3, 1.6, 3.0, 3.2][k % 6] * (0.5 + rng.unit());
            let start = 20.0 * (rng.unit() - 0.5);
            let arc = Arc {
                centre: Point2::new(10.0 * rng.unit(), -5.0 * rng.unit()),
                a,
                b,
                axis: 7.0 * (rng.unit() - 0.5),
                start,
                end: start + 2.0 * half,
            };
            let Some(p) = prepare(&arc) else { continue };
            for n in 0..40 {
                let t = match n % 4 {
                    0 => 20.0 * (rng.unit() - 0.5),
                    1 => arc.start - 5.0 * SCREEN_SPAN * rng.unit(),
                    2 => arc.end + 5.0 * SCREEN_SPAN * rng.unit(),
                    _ => arc.end + 1e-3 * rng.unit(),
                };
                let x = arc.centre + (arc.point_at(t) - arc.centre) * (0.3 + 1.4 * rng.unit());
                let param = parameter_of(&p, &x);
                if SpanScreen::clearly_outside(&p, &x) {
                    outside += 1;
                    assert!(
                        in_span_within(&arc, param, SCREEN_SPAN / 2.0).is_none(),
                        "arc {k}: {x:?} at {param}, span {} to {}",
                        arc.start,
                        arc.end
                    );
                } else if 2.0 * half + 4.0 * SCREEN_SPAN < TAU {
                    // What is kept is within the margin, and a bit more.
                    assert!(
                        in_span_within(&arc, param, 2.0 * SCREEN_SPAN).is_some(),
                        "arc {k}: {x:?} at {param} kept, span {} to {}",
                        arc.start,
                        arc.end
                    );
                }
            }
        }
        assert!(outside > 20_000, "{outside}");
    }

    /// The stand-in margins hold with their factor of two to spare: where
    /// two arcs (one or both an ellipse, down to 20 cm where crosstalk
    /// ellipses are the least round) really cross, the angle there is
    /// within half the pair's margin of their circles' crossing angle.
    #[test]
    fn stand_in_margins_bound_the_crossing_angle() {
        let arcs = scatter(1500);
        let prepared: Vec<Prepared> = arcs.iter().filter_map(prepare).collect();
        let th = Threshold::new(10f64.to_radians());
        let (mut checked, mut worst) = (0, 0.0f64);
        for i in 0..prepared.len() {
            for j in i + 1..prepared.len() {
                let (a, b) = (&prepared[i], &prepared[j]);
                if a.exact_circle && b.exact_circle {
                    continue;
                }
                let (pts, n) = crate::geometry::circle_intersections(
                    a.circle.centre,
                    a.circle.radius,
                    b.circle.centre,
                    b.circle.radius,
                );
                for p in &pts[..n] {
                    let (u, v) = (p - a.circle.centre, p - b.circle.centre);
                    let circles = {
                        let (cross, dot) = cross_dot(&u, &v);
                        cross.atan2(dot)
                    };
                    // The margin is only used near the threshold.
                    if circles < th.min_angle / 2.0 {
                        continue;
                    }
                    let t = (parameter_of(a, p), parameter_of(b, p));
                    let Some((t1, t2, u, v)) = refine(a, b, t.0, t.1) else {
                        continue;
                    };
                    if in_span(&a.arc, t1).is_none() || in_span(&b.arc, t2).is_none() {
                        continue;
                    }
                    let curves = {
                        let (cross, dot) = cross_dot(&u, &v);
                        cross.atan2(dot)
                    };
                    let margin = a.stand_in.margin(&b.stand_in, &th);
                    if margin < ANGLE_MARGIN {
                        worst = worst.max((curves - circles).abs() / margin);
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 400, "{checked}");
        assert!(worst <= 0.5, "{worst}");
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
    fn a_large_batch_gives_the_points_of_small_ones() {
        // Past `BLOCK` arcs a batch is listed in parallel by bucket row and
        // each block's crossings are handed out while the next block is
        // searched; batches under `BLOCK` take the plain paths. Arcs over
        // a 40 m square (ten bucket rows), three and a bit blocks: the
        // same points whichever way, with one thread or two.
        let mut rng = crate::test_rng::Lcg(777);
        let mut next = || rng.unit();
        let arcs: Vec<Arc> = (0..3 * BLOCK + 123)
            .map(|k| {
                let (a, t) = (0.5 + next() * 2.5, next() * TAU);
                Arc {
                    centre: Point2::new(next() * 40.0 - 20.0, next() * 40.0 - 20.0),
                    a,
                    b: if k % 3 == 0 { a * 0.999 } else { a },
                    axis: next() * TAU,
                    start: t - 0.3,
                    end: t + 0.3,
                }
            })
            .collect();
        let run = |threads: usize, batch: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let mut index = AtmIndex::new(&AtmParams::default());
                    for part in arcs.chunks(batch) {
                        index.insert_batch(part);
                    }
                    let rows: std::collections::BTreeSet<i32> =
                        index.buckets.keys().map(|b| b.1).collect();
                    (index.points().to_vec(), rows.len())
                })
        };
        let (whole, rows) = run(2, arcs.len());
        assert!(rows >= 10, "{rows}");
        assert!(whole.iter().flatten().count() > arcs.len() / 2);
        assert_eq!(whole, run(1, arcs.len()).0);
        assert_eq!(whole, run(2, BLOCK - 1).0);
        assert_eq!(whole, run(1, 1000).0);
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
