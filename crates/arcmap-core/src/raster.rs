//! Arc rasterization: which cells of a grid an arc passes through.
//!
//! The thesis draws an arc (`sonarPut5`, Appendix C) by stepping the angle
//! in 1e-3 rad steps, rounding each point down to a pixel and adding a vote
//! whenever the pixel differs from the previous one. At its ranges (0.06 to
//! 5 m) a step moves 0.06 to 5 mm, well under a 1 cm cell, so the MATLAB arcs
//! are, up to a few missed corner cuts, the set of cells the curve passes
//! through. arcmap computes that set exactly instead of sampling it:
//!
//! 1. In cell units an arc is `x(s) = cx + Rx cos(s - phi_x)` and
//!    `y(s) = cy + Ry cos(s - phi_y)` with `s = t - axis` (a rotated ellipse
//!    is a pair of sinusoids in its parameter). The parameters where the arc
//!    crosses a grid line `x = i` or `y = j` are therefore closed-form:
//!    `s = phi +- acos((i - c) / R) + 2 pi k`. Only lines inside the arc's own
//!    bounding box and inside the grid (including its border lines) are
//!    solved, so the cost is proportional to the number of cells drawn.
//! 2. Each coordinate is monotone between its extrema (`s = phi + k pi`), so
//!    on each such piece the lines are met in order and their crossings come
//!    out sorted; the x and y crossings are then merged (no sort, no point
//!    evaluation per cell). Each crossing records the cell coordinate on its
//!    far side (`i` when crossing line `i` upwards, `i - 1` downwards), so
//!    the walk SETS the column or row at every crossing rather than
//!    stepping it: a rounding error in one crossing cannot make the walk
//!    drift by a cell for the rest of the arc. The merge needs the exact
//!    parameters (libm's `acos`) only where an x and a y crossing nearly
//!    coincide: it compares polynomial ones, within 2e-9 rad of them, and
//!    computes the exact pair where two lie within 1e-6 rad. The cells are
//!    those of the exact parameters, bit for bit; `acos` was a sixth of
//!    drawing a floor's arcs, and the merge's branch on which line comes
//!    next mispredicted a cell in seven (now branch-free selects). A
//!    piece's crossings are worked out four lines at a time (AVX where the
//!    CPU has it, the same operations, so the same bits).
//! 3. Consecutive cells therefore differ by one grid-line crossing: they are
//!    4-neighbours, or diagonal neighbours where the arc passes within
//!    rounding distance of a cell corner. The output is 4-connected (hence
//!    8-connected) with no gaps within the grid; parts outside the grid are
//!    simply absent (each in-grid run is connected). The tests compare it
//!    with a slower reference that sorts all crossings and locates the arc's
//!    point in every interval between them.
//! 4. A cell is listed once even if the arc leaves it and comes back (a curve
//!    dipping a hair into the neighbouring row, or a near-full circle): the
//!    first visit is kept. For arcs spanning at most 90 degrees whose radius
//!    of curvature is at least [`SHORT_REVISIT_RADIUS`] cells, a revisit can
//!    only return to one of the last few cells (the arc is monotone in x or y
//!    on each side of an extremum, and nearly straight within a cell), so a
//!    short look-back suffices; other arcs get an exact sort-based pass.
//!
//! A curve that only touches a grid line at an extremum (the line through
//! the extremum itself) does not cross it: lines are taken half-open on the
//! side the piece moves away from, so a touch adds no cell.
//!
//! Invalid arcs (non-finite values, a negative axis, `end < start`) draw
//! nothing. Spans longer than a full turn are cut to one turn.

use crate::arc::Arc;
use crate::grid::GridSpec;
use std::cell::RefCell;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Radius of curvature, in cells, from which the short look-back of step 4
/// in the module docs is enough to keep every cell unique.
pub const SHORT_REVISIT_RADIUS: f64 = 4.0;

/// How many of the most recent cells are compared against a new one.
const LOOK_BACK: usize = 8;

/// A grid-line crossing: the arc parameter, as [`fast_acos`] gives it
/// (within [`ACOS_ERROR`] of the exact value, plus the sum's rounding;
/// [`Sinusoid::exact`] gives that), and the column (or row) of the cell the
/// arc enters.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    s: f64,
    cell: i64,
}

/// The end of a list of crossings: a crossing at infinity (exactly).
const END: Crossing = Crossing {
    s: f64::INFINITY,
    cell: 0,
};

/// A stretch where one coordinate is monotone (see [`Sinusoid::crossings`]):
/// its crossings, from the `first`-th of the list on, are
/// `clamp(base + acos(+-u), a, b)`.
#[derive(Debug, Clone, Copy)]
struct Piece {
    base: f64,
    a: f64,
    b: f64,
    falling: bool,
    first: usize,
}

/// The pieces of one coordinate's crossings.
type Pieces = Vec<Piece>;

/// Largest difference between [`fast_acos`] and `f64::acos` on `[-1, 1]`
/// (`fast_acos_is_within_its_error_of_acos` checks it densely; the fit's
/// error is under 1e-9).
const ACOS_ERROR: f64 = 2e-9;

/// Two crossings whose fast parameters are further apart than this are in
/// the order of their exact ones, and not equal; closer ones are compared
/// by their exact parameters. Parameters stay below 100 pi (see
/// `CellCurve::of`), where the sums round by under 1e-13: the margin is
/// some 250 times the error of both.
const TIE: f64 = 1e-6;
const _: () = assert!(TIE > 2.0 * (ACOS_ERROR + 1e-13) * 100.0);

/// [`fast_acos`]'s `asin`: a degree-13 odd polynomial fitted on `[0, 1/2]`.
#[inline(always)]
fn asin_small(x: f64) -> f64 {
    let z = x * x;
    let p = 0.166_666_663_167_636_04
        + z * (0.075_000_987_627_261_28
            + z * (0.044_598_032_229_657_06
                + z * (0.031_116_156_438_679_553
                    + z * (0.017_077_859_370_531_946 + z * 0.033_805_748_310_770_66))));
    x + x * z * p
}

/// `acos` within [`ACOS_ERROR`], in under half libm's instructions (about
/// 25 against 55 a call): the order of crossings needs their exact
/// parameters only where two are nearly equal, which is rare, and `acos`
/// was the rasterizer's main cost.
/// `acos(u) = pi/2 - asin(u)` for `|u| <= 1/2`, else
/// `2 asin(sqrt((1 - |u|) / 2))` (from pi for `u < 0`), with `asin` a
/// degree-13 odd polynomial fitted on `[0, 1/2]` (Chebyshev nodes).
#[inline(always)]
fn fast_acos(u: f64) -> f64 {
    // Without branches, so that several lines' crossings are worked out
    // side by side (`Sinusoid::push_crossings`): both sides are worked out
    // and one taken (a square root of a negative number is a NaN left
    // unused); `1 - |u|` is `1 + u` for a negative `u`, bit for bit (a
    // difference is the sum with the negation).
    let small = u.abs() <= 0.5;
    let root = ((1.0 - u.abs()) * 0.5).sqrt();
    let p = asin_small(if small { u } else { root });
    let twice = 2.0 * p;
    let large = if u > 0.0 { twice } else { PI - twice };
    if small {
        FRAC_PI_2 - p
    } else {
        large
    }
}

/// The crossings and pieces of both coordinates.
struct Buffers {
    xs: Vec<Crossing>,
    ys: Vec<Crossing>,
    x_pieces: Pieces,
    y_pieces: Pieces,
}

thread_local! {
    /// Reused crossing buffers (x and y), so drawing allocates nothing once
    /// warm (the vote grid draws thousands of arcs per map).
    static CROSSINGS: RefCell<Buffers> = const {
        RefCell::new(Buffers {
            xs: Vec::new(),
            ys: Vec::new(),
            x_pieces: Vec::new(),
            y_pieces: Vec::new(),
        })
    };
}

/// `floor` as an integer without a libm call (baseline x86-64 has no
/// rounding instruction); exact for |x| < 2^53, saturating beyond (the
/// cast saturates, and below `i64::MIN` nothing is taken off it), 0 for
/// NaN.
#[inline(always)]
pub(crate) fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t - (((t as f64) > x) & (t != i64::MIN)) as i64
}

/// `x.clamp(lo, hi)` for `lo <= hi`, without the check of the bounds:
/// the same comparisons in the same order, which vectorize.
#[inline(always)]
fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi {
        hi
    } else {
        x
    }
}

/// Lines whose crossings [`Sinusoid::push_crossings`] works out at a time.
const LINE_LANES: usize = 4;

/// The grid lines a piece of a sinusoid crosses, in the order it meets
/// them: `count` lines from `first`, upwards where the piece rises
/// (entering the cell above each line, at the parameter `acos(-u)` from
/// the piece's start) and downwards where it falls (entering the cell
/// below, at `acos(u)`).
struct Lines {
    first: i64,
    count: i64,
    rising: bool,
}

/// One coordinate of an arc as a sinusoid of its parameter: `c + r cos(s - phase)`.
#[derive(Debug, Clone, Copy)]
struct Sinusoid {
    c: f64,
    r: f64,
    phase: f64,
}

impl Sinusoid {
    fn new(c: f64, cos_coef: f64, sin_coef: f64) -> Sinusoid {
        Sinusoid {
            c,
            r: cos_coef.hypot(sin_coef),
            phase: sin_coef.atan2(cos_coef),
        }
    }

    #[inline(always)]
    fn value(&self, s: f64) -> f64 {
        self.c + self.r * (s - self.phase).cos()
    }

    /// Range of the coordinate over `[s0, s1]`: the ends and any extremum
    /// (`s = phase + k pi`) inside. Two extrema in a row are the sinusoid's
    /// whole range, so no more are looked at (with a NaN phase, from
    /// semi-axes too large for cells of this size, no `s` would pass the
    /// end and the search would not stop).
    fn range(&self, s0: f64, s1: f64) -> (f64, f64) {
        let (v0, v1) = (self.value(s0), self.value(s1));
        let (mut lo, mut hi) = (v0.min(v1), v0.max(v1));
        if self.r > 0.0 {
            let mut k = floor_i64((s0 - self.phase) / PI).saturating_add(1);
            for _ in 0..2 {
                let s = self.phase + k as f64 * PI;
                if s > s1 {
                    break;
                }
                // cos(k pi) = +-1: the extremum itself.
                let v = if k % 2 == 0 {
                    self.c + self.r
                } else {
                    self.c - self.r
                };
                lo = lo.min(v);
                hi = hi.max(v);
                k = k.saturating_add(1);
            }
        }
        (lo, hi)
    }

    /// Appends, in increasing parameter, every crossing over `[s0, s1]` of an
    /// integer line `0..=max_line`, with the cell coordinate entered, and
    /// their pieces to `pieces`. Their parameters are [`fast_acos`]'s; see
    /// [`Sinusoid::exact`].
    fn crossings(
        &self,
        s0: f64,
        s1: f64,
        max_line: i64,
        out: &mut Vec<Crossing>,
        pieces: &mut Pieces,
    ) {
        if self.r.is_nan() || self.r <= 0.0 {
            return;
        }
        let inv_r = 1.0 / self.r;
        // Piece k: s - phase in [k pi, (k + 1) pi]; even k: cos falls.
        let mut k = floor_i64((s0 - self.phase) / PI);
        let mut a = s0;
        loop {
            let base = self.phase + k as f64 * PI;
            let end = base + PI;
            let b = end.min(s1);
            let (va, vb) = (self.value(a), self.value(b));
            let falling = k.rem_euclid(2) == 0;
            pieces.push(Piece {
                base,
                a,
                b,
                falling,
                first: out.len(),
            });
            if falling {
                // Falling: lines in (vb, va], met from the top; entering i - 1.
                let hi = floor_i64(va).min(max_line);
                let lo = floor_i64(vb).saturating_add(1).max(0);
                let lines = Lines {
                    first: hi,
                    count: (hi + 1).saturating_sub(lo),
                    rising: false,
                };
                self.push_crossings(&lines, inv_r, (base, a, b), out);
            } else {
                // Rising: lines in (va, vb], met from the bottom; entering i.
                let lo = floor_i64(va).saturating_add(1).max(0);
                let hi = floor_i64(vb).min(max_line);
                let lines = Lines {
                    first: lo,
                    count: (hi + 1).saturating_sub(lo),
                    rising: true,
                };
                self.push_crossings(&lines, inv_r, (base, a, b), out);
            }
            if end >= s1 {
                break;
            }
            a = end;
            k += 1;
        }
    }

    /// Appends the crossings of `lines` in a piece from `base` over `[a,
    /// b]`: for line `l`, the parameter `base + fast_acos(u)` clamped to
    /// the piece (`u = (l - c) / r`, negated where the piece rises), and
    /// the cell entered. Four lines at a time, in AVX where the CPU has it,
    /// with the same IEEE operations in the same order as one at a time
    /// (AVX has no fused multiply-add), so the same bits (tested): the
    /// crossings were two fifths of drawing a floor's arcs.
    #[inline]
    fn push_crossings(
        &self,
        lines: &Lines,
        inv_r: f64,
        piece: (f64, f64, f64),
        out: &mut Vec<Crossing>,
    ) {
        if lines.count <= 0 {
            return;
        }
        // `clamp` below without its check of the bounds, which hold.
        assert!(piece.1 <= piece.2, "a piece ends before it starts");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            unsafe { self.push_crossings_avx(lines, inv_r, piece, out) };
            return;
        }
        self.push_crossings_plain(lines, inv_r, piece, out);
    }

    /// [`Sinusoid::push_crossings_plain`] compiled for AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn push_crossings_avx(
        &self,
        lines: &Lines,
        inv_r: f64,
        piece: (f64, f64, f64),
        out: &mut Vec<Crossing>,
    ) {
        self.push_crossings_plain(lines, inv_r, piece, out);
    }

    /// [`Sinusoid::push_crossings`], [`LINE_LANES`] lines a step.
    #[inline(always)]
    fn push_crossings_plain(
        &self,
        lines: &Lines,
        inv_r: f64,
        (base, a, b): (f64, f64, f64),
        out: &mut Vec<Crossing>,
    ) {
        let Lines {
            first,
            count,
            rising,
        } = *lines;
        out.reserve(count as usize);
        let (step, entered, sign) = if rising { (1, 0, -1.0) } else { (-1, -1, 1.0) };
        let mut done = 0;
        while done < count {
            let line0 = first + step * done;
            let mut s = [0.0f64; LINE_LANES];
            for (k, s) in s.iter_mut().enumerate() {
                // The line as `f64` exactly (lines lie far below 2^53).
                let line = line0 as f64 + step as f64 * k as f64;
                let u = clamp((line - self.c) * inv_r, -1.0, 1.0);
                // Negated by a product with -1, which is exact.
                *s = clamp(base + fast_acos(u * sign), a, b);
            }
            let n = (count - done).min(LINE_LANES as i64);
            for (k, &s) in s.iter().enumerate().take(n as usize) {
                out.push(Crossing {
                    s,
                    cell: line0 + step * k as i64 + entered,
                });
            }
            done += LINE_LANES as i64;
        }
    }

    /// The exact parameter of `crossings[k]` (of [`Sinusoid::crossings`],
    /// with `pieces`, and [`END`] last): libm's `acos` of its line, the
    /// value the rasterizer has always ordered crossings by.
    #[inline(never)]
    fn exact(&self, crossings: &[Crossing], pieces: &[Piece], k: usize) -> f64 {
        if k + 1 == crossings.len() {
            return END.s;
        }
        let p = pieces[pieces.partition_point(|p| p.first <= k) - 1];
        let line = crossings[k].cell + i64::from(p.falling);
        let inv_r = 1.0 / self.r;
        let u = ((line as f64 - self.c) * inv_r).clamp(-1.0, 1.0);
        let acos = if p.falling { u.acos() } else { (-u).acos() };
        (p.base + acos).clamp(p.a, p.b)
    }
}

/// An arc in cell units: x and y as sinusoids of `s = t - axis` over
/// `[s0, s1]` (see `Arc::point_at`), spans longer than a full turn cut to
/// one.
struct CellCurve {
    sx: Sinusoid,
    sy: Sinusoid,
    s0: f64,
    s1: f64,
}

impl CellCurve {
    fn of(arc: &Arc, spec: &GridSpec) -> CellCurve {
        let inv_res = 1.0 / spec.resolution;
        let (su, cu) = arc.axis.sin_cos();
        let (big_a, big_b) = (arc.a * inv_res, arc.b * inv_res);
        let mut s0 = arc.start - arc.axis;
        // Crossings are found by stepping whole turns from s0; far from zero
        // a turn is below an f64's resolution and the steps would never end.
        // Angles within a few turns are left bit for bit as they are.
        if s0.abs() > 64.0 * std::f64::consts::PI {
            s0 = s0.rem_euclid(TAU);
        }
        CellCurve {
            sx: Sinusoid::new(
                (arc.centre.x - spec.origin.x) * inv_res,
                big_a * cu,
                -big_b * su,
            ),
            sy: Sinusoid::new(
                (arc.centre.y - spec.origin.y) * inv_res,
                big_a * su,
                big_b * cu,
            ),
            s0,
            s1: s0 + (arc.end - arc.start).min(TAU),
        }
    }
}

/// The cells an arc adds to a list that may hold others before them, each
/// once among the last [`LOOK_BACK`] (see the module docs, step 4).
struct NewCells {
    width: u64,
    height: u64,
    first_new: usize,
    /// The low 32 bits of the last `LOOK_BACK` cells listed (`u32::MAX`
    /// where fewer): compared all at once, with the list itself asked only
    /// on a match, which is rare and may come from the truncation.
    recent: [u32; LOOK_BACK],
    listed: usize,
}

impl NewCells {
    fn new(spec: &GridSpec, first_new: usize) -> NewCells {
        NewCells {
            width: spec.width as u64,
            height: spec.height as u64,
            first_new,
            recent: [u32::MAX; LOOK_BACK],
            listed: 0,
        }
    }

    /// Lists cell (`col`, `row`) unless it is off the grid or among the
    /// last few listed.
    #[inline(always)]
    fn push(&mut self, col: i64, row: i64, out: &mut Vec<usize>) {
        // Negative coordinates wrap to huge ones: one test a side.
        if col as u64 >= self.width || row as u64 >= self.height {
            return;
        }
        let idx = (row as u64 * self.width + col as u64) as usize;
        let low = idx as u32;
        if self.recent.iter().fold(false, |seen, &c| seen | (c == low))
            && out[self.first_new.max(out.len().saturating_sub(LOOK_BACK))..].contains(&idx)
        {
            return;
        }
        self.recent[self.listed % LOOK_BACK] = low;
        self.listed += 1;
        out.push(idx);
    }
}

/// Appends to `out` the row-major index of every cell of `spec` that `arc`
/// passes through, in order along the arc (increasing parameter), each
/// exactly once. Cells are 4- or diagonally adjacent in sequence (no gaps)
/// except where the arc leaves the grid and comes back; the parts outside
/// the grid are left out. See the module docs for the method.
///
/// ```
/// use arcmap_core::{raster::rasterize_arc, Arc, GridSpec, Point2};
/// let spec = GridSpec::new(Point2::new(-1.0, -1.0), 0.01, 200, 200).unwrap();
/// // A quarter circle of radius 0.5 m about the grid centre.
/// let arc = Arc { centre: Point2::new(0.0, 0.0), a: 0.5, b: 0.5, axis: 0.0,
///                 start: 0.0, end: std::f64::consts::FRAC_PI_2 };
/// let mut cells = Vec::new();
/// rasterize_arc(&arc, &spec, &mut cells);
/// // A 4-connected quarter circle crosses about 2 r (1 + 1) / res lines.
/// assert!(cells.len() > 95 && cells.len() < 105);
/// ```
pub fn rasterize_arc(arc: &Arc, spec: &GridSpec, out: &mut Vec<usize>) {
    rasterize_arc_tied(arc, spec, out, TIE);
}

/// [`rasterize_arc`], with crossings whose fast parameters lie within `tie`
/// of each other compared exactly (`f64::INFINITY`: every one, the
/// rasterizer before [`fast_acos`], which the tests compare against).
#[inline(always)]
fn rasterize_arc_tied(arc: &Arc, spec: &GridSpec, out: &mut Vec<usize>, tie: f64) {
    if !arc.is_well_formed() {
        return;
    }
    let CellCurve { sx, sy, s0, s1 } = CellCurve::of(arc, spec);
    let (xlo, xhi) = sx.range(s0, s1);
    let (ylo, yhi) = sy.range(s0, s1);
    let (w, h) = (spec.width as f64, spec.height as f64);
    if xhi < 0.0 || ylo > h || yhi < 0.0 || xlo > w {
        return; // entirely outside the grid
    }
    if ![xlo, xhi, ylo, yhi, s0, s1].iter().all(|v| v.is_finite()) {
        // Beyond what an f64 counts in cells of this size, or a start so
        // far from the axis that their difference overflows.
        return;
    }

    let first_new = out.len();
    CROSSINGS.with(|buf| {
        let Buffers {
            xs,
            ys,
            x_pieces,
            y_pieces,
        } = &mut *buf.borrow_mut();
        xs.clear();
        ys.clear();
        x_pieces.clear();
        y_pieces.clear();
        sx.crossings(s0, s1, spec.width as i64, xs, x_pieces);
        sy.crossings(s0, s1, spec.height as i64, ys, y_pieces);

        // The start cell, from the same sinusoids the crossings come from.
        let mut col = floor_i64(sx.value(s0));
        let mut row = floor_i64(sy.value(s0));
        let mut cells = NewCells::new(spec, first_new);
        cells.push(col, row, out);
        // Each list ends in a crossing at infinity, so the heads always
        // exist: the earlier head is the next crossing, and the walk ends
        // when both are at infinity (the arc's own are finite).
        xs.push(END);
        ys.push(END);
        // Exactly as by the exact parameters: fast ones decide where they
        // are further apart than `tie` (an infinite one is further from
        // any finite one; two infinite ones differ by NaN, so are exact).
        let x_exact = |k: usize| sx.exact(xs, x_pieces, k);
        let y_exact = |k: usize| sy.exact(ys, y_pieces, k);
        let (mut i, mut j) = (0, 0);
        loop {
            let (x, y) = (xs[i].s, ys[j].s);
            let x_first = if (x - y).abs() > tie {
                x < y
            } else {
                x_exact(i) <= y_exact(j)
            };
            if x_first && x == f64::INFINITY {
                break;
            }
            // The step without branches: which line comes next is as good
            // as random.
            let (x_cell, y_cell) = (xs[i].cell, ys[j].cell);
            col = std::hint::select_unpredictable(x_first, x_cell, col);
            row = std::hint::select_unpredictable(x_first, row, y_cell);
            // The step's parameter where the fast ones decided; where they
            // did not, the other head lies within `tie` of it, so `same`
            // below compares exactly.
            let s = x.min(y);
            let (at_x, at_y) = (i, j);
            i += usize::from(x_first);
            j += usize::from(!x_first);
            // Crossings at the same parameter (through a grid corner) are
            // one step: the side cells are only touched at a point.
            let same = if (xs[i].s - s).abs() > tie && (ys[j].s - s).abs() > tie {
                false
            } else {
                let s = if x_first {
                    x_exact(at_x)
                } else {
                    y_exact(at_y)
                };
                x_exact(i).min(y_exact(j)) == s
            };
            if !same {
                cells.push(col, row, out);
            }
        }
    });

    let inv_res = 1.0 / spec.resolution;
    let (big_a, big_b) = (arc.a * inv_res, arc.b * inv_res);
    let (rmax, rmin) = (big_a.max(big_b), big_a.min(big_b));
    let min_curvature_radius = if rmax > 0.0 { rmin * rmin / rmax } else { 0.0 };
    if s1 - s0 > PI / 2.0 || min_curvature_radius < SHORT_REVISIT_RADIUS {
        dedup_keep_first(out, first_new);
    }
}

/// Removes later repeats of any index in `out[from..]`, keeping the first
/// occurrence and the order.
fn dedup_keep_first(out: &mut Vec<usize>, from: usize) {
    let tail = &out[from..];
    if tail.len() < 2 {
        return;
    }
    let mut order: Vec<(usize, usize)> = tail.iter().enumerate().map(|(i, &c)| (c, i)).collect();
    order.sort_unstable();
    let mut keep = vec![true; tail.len()];
    for pair in order.windows(2) {
        if pair[0].0 == pair[1].0 {
            keep[pair[1].1] = false; // sorted by (cell, position): pair[0] came first
        }
    }
    let mut i = 0;
    out.retain(|_| {
        let k = i < from || keep[i - from];
        i += 1;
        k
    });
}

/// [`rasterize_arc`], then `opts`'s drawing clamp
/// ([`crate::arc::ArcOptions::thesis_clamp`]) on the cells it added: moved
/// cells that meet others already listed are listed once.
pub fn rasterize_arc_with(
    arc: &Arc,
    spec: &GridSpec,
    opts: &crate::arc::ArcOptions,
    out: &mut Vec<usize>,
) {
    let start = out.len();
    rasterize_arc(arc, spec, out);
    let Some(corner) = opts.thesis_clamp else {
        return;
    };
    // The last column left of corner.x and the first row above corner.y
    // (the room's own outer pixels, not the ones beyond its edge).
    let half = spec.resolution / 2.0;
    let inner = crate::geometry::Point2::new(corner.x - half, corner.y + half);
    let (max_col, min_row) = spec.clamped_cell(&inner);
    let mut moved = false;
    for cell in &mut out[start..] {
        let (col, row) = (*cell % spec.width, *cell / spec.width);
        if col > max_col || row < min_row {
            *cell = spec.index(col.min(max_col), row.max(min_row));
            moved = true;
        }
    }
    if moved {
        out[start..].sort_unstable();
        let mut tail = out.split_off(start);
        tail.dedup();
        out.extend(tail);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point2;
    use std::collections::HashSet;

    fn spec(w: usize, h: usize) -> GridSpec {
        GridSpec::new(Point2::new(0.0, 0.0), 0.01, w, h).unwrap()
    }

    fn cells_of(arc: &Arc, spec: &GridSpec) -> Vec<(i64, i64)> {
        let mut out = Vec::new();
        rasterize_arc(arc, spec, &mut out);
        out.iter()
            .map(|&i| ((i % spec.width) as i64, (i / spec.width) as i64))
            .collect()
    }

    fn on_border(c: (i64, i64), spec: &GridSpec) -> bool {
        c.0 == 0 || c.1 == 0 || c.0 == spec.width as i64 - 1 || c.1 == spec.height as i64 - 1
    }

    /// The reference method: all crossings (both roots of every line in
    /// the arc's box, shifted into the span), sorted, and the cell of the
    /// arc's point in the middle of every interval between them.
    fn reference_cells(arc: &Arc, spec: &GridSpec) -> Vec<usize> {
        let CellCurve { sx, sy, s0, s1 } = CellCurve::of(arc, spec);
        let mut ts = Vec::new();
        for (sn, max) in [(sx, spec.width as i64), (sy, spec.height as i64)] {
            let (lo, hi) = sn.range(s0, s1);
            for line in (lo.max(0.0).ceil() as i64)..=(hi.min(max as f64).floor() as i64) {
                let u = (line as f64 - sn.c) / sn.r;
                if !(-1.0..=1.0).contains(&u) {
                    continue;
                }
                for root in [sn.phase + u.acos(), sn.phase - u.acos()] {
                    let mut t = root + ((s0 - root) / TAU).ceil() * TAU;
                    while t <= s1 {
                        ts.push(t);
                        t += TAU;
                    }
                }
            }
        }
        ts.push(s1);
        ts.sort_by(f64::total_cmp);
        let mut out: Vec<usize> = Vec::new();
        let mut prev = s0;
        for &t in &ts {
            if t <= prev {
                continue;
            }
            let m = 0.5 * (prev + t);
            prev = t;
            let (x, y) = (sx.value(m), sy.value(m));
            if let Some((c, r)) = spec.cell_of(&Point2::new(
                spec.origin.x + x * spec.resolution,
                spec.origin.y + y * spec.resolution,
            )) {
                let idx = r * spec.width + c;
                if !out.contains(&idx) {
                    out.push(idx);
                }
            }
        }
        out
    }

    #[test]
    fn the_thesis_clamp_moves_cells_past_the_corner_onto_the_last_column_and_row() {
        // A 100 x 100 grid of 1 cm; the "room" ends at x = 0.6 and starts at
        // y = 0.3. A quarter circle about (0.45, 0.45) of radius 0.3 from
        // -90 to 0 degrees leaves the room to the right and below.
        let g = spec(100, 100);
        let arc = Arc {
            centre: Point2::new(0.45, 0.45),
            a: 0.3,
            b: 0.3,
            axis: 0.0,
            start: -std::f64::consts::FRAC_PI_2,
            end: 0.0,
        };
        let mut plain = Vec::new();
        rasterize_arc(&arc, &g, &mut plain);
        let opts = crate::arc::ArcOptions {
            thesis_clamp: Some(Point2::new(0.6, 0.3)),
            ..Default::default()
        };
        let mut clamped = Vec::new();
        rasterize_arc_with(&arc, &g, &opts, &mut clamped);
        let cells: HashSet<(usize, usize)> = clamped.iter().map(|&i| (i % 100, i / 100)).collect();
        // Once per cell, and nothing right of column 59 or below row 30.
        assert_eq!(cells.len(), clamped.len());
        assert!(cells.iter().all(|&(c, r)| c <= 59 && r >= 30), "{cells:?}");
        // Every plain cell inside the room is kept; the rest land on the
        // room's last column or bottom row.
        for &i in &plain {
            let (c, r) = (i % 100, i / 100);
            let want = (c.min(59), r.max(30));
            assert!(cells.contains(&want), "({c}, {r}) -> {want:?} missing");
        }
        assert!(cells.iter().any(|&(c, _)| c == 59));
        assert!(cells.iter().any(|&(_, r)| r == 30));
        // Without a clamp the two rasterizations agree.
        let mut unclamped = Vec::new();
        rasterize_arc_with(&arc, &g, &crate::arc::ArcOptions::default(), &mut unclamped);
        assert_eq!(unclamped, plain);
    }

    #[test]
    fn far_away_angles_end_and_match_their_reduced_turn() {
        // An arc built by hand with angles no f64 can step a turn from: the
        // rasterizer reduces them and ends.
        let g = spec(200, 200);
        let arc = |start: f64| Arc {
            centre: Point2::new(1.0, 1.0),
            a: 0.5,
            b: 0.5,
            axis: 0.0,
            start,
            end: start + 0.4,
        };
        let mut far = Vec::new();
        rasterize_arc(&arc(1e300), &g, &mut far);
        let mut big = Vec::new();
        rasterize_arc(&arc(1e9), &g, &mut big);
        assert!(!big.is_empty());
        // A billion radians is still a 0.4 rad arc of radius 0.5 m: about
        // as many cells as the same arc near zero.
        let mut near = Vec::new();
        rasterize_arc(&arc(-1.0), &g, &mut near);
        assert!(
            big.len().abs_diff(near.len()) <= 2,
            "{} vs {}",
            big.len(),
            near.len()
        );
    }

    #[test]
    fn arcs_whose_coordinates_no_cell_index_holds_give_cells_of_the_grid_without_overflow() {
        // Arcs built by hand, finite and well formed but tens of orders of
        // magnitude larger than any grid: their coordinates in cells lie
        // beyond i64 (floor of -1e22 once overflowed, a panic in debug
        // builds, and lines 2^63 up gave a count from a wrapped bound).
        let g = spec(200, 200);
        let mut cells = Vec::new();
        for (cx, cy, r, start, end) in [
            (-1e20, 0.0, 1e20, -0.001, 0.001),
            (1e20, 0.0, 1e20, 3.1405, 3.1425),
            (0.0, -1e20, 1e20, 1.5698, 1.5718),
            (0.0, 0.0, 1e20, 0.0, 0.001),
            (-1e20, 1e20, 1e20, 0.001, 6.2),
            (1.0, 1.0, 1e300, -1.0, 1.0),
            (-1e300, 1e300, 0.5, 0.0, 6.2),
        ] {
            let arc = Arc {
                centre: Point2::new(cx, cy),
                a: r,
                b: r,
                axis: 0.0,
                start,
                end,
            };
            cells.clear();
            rasterize_arc(&arc, &g, &mut cells);
            let mut seen = cells.clone();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen.len(), cells.len(), "{arc:?}: a cell twice");
            assert!(cells.iter().all(|&c| c < g.len()), "{arc:?}");
        }
        for x in [-1e22, -9.3e18, f64::MIN, -f64::MAX / 3.0] {
            assert_eq!(floor_i64(x), i64::MIN, "{x}");
        }
        for x in [1e22, 9.3e18, f64::MAX] {
            assert_eq!(floor_i64(x), i64::MAX, "{x}");
        }
        assert_eq!(floor_i64(f64::NAN), 0);
        assert_eq!(floor_i64(-0.5), -1);
        assert_eq!(floor_i64(-2.0), -2);
    }

    #[test]
    fn arcs_too_large_for_an_f64_count_of_cells_give_no_cells_and_end() {
        // Finite and well formed, but their semi-axes or parameters in
        // cells overflow: a NaN phase (an infinite semi-axis times a zero
        // sine) or a NaN start (the start less an axis, both near f64::MAX)
        // made the search for the span's extrema loop for ever.
        let arc = |cx: f64, r: f64, axis: f64, start: f64, end: f64| Arc {
            centre: Point2::new(cx, 0.5),
            a: r,
            b: r,
            axis,
            start,
            end,
        };
        let mut cells = Vec::new();
        for (arc, g) in [
            (arc(0.5, f64::MAX, 0.0, -0.1, 0.1), spec(100, 100)),
            (arc(0.5, 1e300, 0.0, 0.0, 1.0), spec(100, 100)),
            (
                arc(0.5, 0.4, f64::MAX, -f64::MAX, -f64::MAX / 2.0),
                spec(100, 100),
            ),
            (
                arc(0.5, 1e10, 0.0, -0.1, 0.1),
                GridSpec::new(Point2::new(0.0, 0.0), 1e-300, 100, 100).unwrap(),
            ),
        ] {
            cells.clear();
            rasterize_arc(&arc, &g, &mut cells);
            assert!(cells.is_empty(), "{arc:?}: {cells:?}");
        }
        // The same walk for an arc an f64 can count: two extrema are the
        // whole range, whatever the span.
        let s = Sinusoid::new(10.0, 3.0, 4.0);
        for (s0, s1) in [
            (0.0, 0.1),
            (0.0, 3.0),
            (-1.0, 6.0),
            (0.0, 1e6),
            (-50.0, 50.0),
        ] {
            let (lo, hi) = s.range(s0, s1);
            let samples = (0..=20_000).map(|k| s.value(s0 + (s1 - s0) * k as f64 / 20_000.0));
            let (slo, shi) = samples.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            assert!(
                lo <= slo && hi >= shi,
                "{s0}..{s1}: {lo}..{hi} against {slo}..{shi}"
            );
            if s1 - s0 >= TAU {
                assert_eq!((lo, hi), (s.c - s.r, s.c + s.r), "{s0}..{s1}");
            } else {
                assert!(slo - lo < 1e-6 && hi - shi < 1e-6, "{s0}..{s1}");
            }
        }
    }

    #[test]
    fn cells_whose_indices_share_their_low_bits_are_both_listed() {
        // A grid built by hand 2^32 columns wide: the cell above (c, 0) has
        // an index 2^32 higher, the same low 32 bits the look-back compares.
        let wide = GridSpec {
            width: 1 << 32,
            ..spec(1, 40)
        };
        let narrow = spec(100, 40);
        // A near-vertical piece of a large circle: column 10, rows 0 to 29.
        let arc = Arc {
            centre: Point2::new(-49.894, 0.15),
            a: 50.0,
            b: 50.0,
            axis: 0.0,
            start: -0.003,
            end: 0.003,
        };
        let (mut got, mut want) = (Vec::new(), Vec::new());
        rasterize_arc(&arc, &wide, &mut got);
        rasterize_arc(&arc, &narrow, &mut want);
        let cells = |v: &[usize], w: usize| v.iter().map(|&i| (i % w, i / w)).collect::<Vec<_>>();
        assert!(want.len() >= 30, "{want:?}");
        assert_eq!(cells(&got, wide.width), cells(&want, narrow.width));
    }

    #[test]
    fn equals_the_reference_method() {
        let g = spec(1000, 800);
        let mut rng = Lcg(99);
        let mut differ = 0;
        let n = 3000;
        for k in 0..n {
            let a = 0.04 + rng.unit() * 4.0;
            let b = if k % 2 == 0 {
                a
            } else {
                (a * a - 0.045f64.powi(2)).max(1e-4).sqrt()
            };
            let start = rng.unit() * 20.0 - 10.0;
            let arc = Arc {
                centre: Point2::new(rng.unit() * 12.0 - 1.0, rng.unit() * 10.0 - 1.0),
                a,
                b,
                axis: rng.unit() * 7.0 - 3.5,
                start,
                end: start + rng.unit() * 0.8,
            };
            let mut got = cells_of(&arc, &g);
            let mut want: Vec<(i64, i64)> = reference_cells(&arc, &g)
                .iter()
                .map(|&i| ((i % g.width) as i64, (i / g.width) as i64))
                .collect();
            got.sort();
            want.sort();
            if got != want {
                differ += 1;
            }
        }
        // Only arcs passing within rounding distance of a grid corner (or a
        // tangent line) may differ, by the choice of one side cell.
        assert!(differ * 200 < n, "{differ} of {n} arcs differ");
    }

    /// No repeats, and consecutive cells are 8-neighbours unless both lie on
    /// the grid border (the arc left the grid between them).
    fn check_path(cells: &[(i64, i64)], spec: &GridSpec) {
        let set: HashSet<_> = cells.iter().collect();
        assert_eq!(set.len(), cells.len(), "repeated cell");
        for w in cells.windows(2) {
            assert!(
                adjacent(w[0], w[1]) || (on_border(w[0], spec) && on_border(w[1], spec)),
                "gap between {:?} and {:?}",
                w[0],
                w[1]
            );
        }
    }

    /// The weaker property of arcs that revisit cells (a thin ellipse whose
    /// two sides share cells, a near-full turn): no repeats, and every cell
    /// touches an earlier one unless it is a border cell where the arc
    /// re-enters the grid.
    fn check_connected_unique(cells: &[(i64, i64)], spec: &GridSpec) {
        let set: HashSet<_> = cells.iter().collect();
        assert_eq!(set.len(), cells.len(), "repeated cell");
        for (i, &c) in cells.iter().enumerate().skip(1) {
            assert!(
                cells[..i].iter().any(|&e| adjacent(e, c)) || on_border(c, spec),
                "cell {c:?} touches no earlier cell"
            );
        }
    }

    /// A random arc: semi-major axis from 2 cm to `2 cm + size`, a circle
    /// with probability `circles` (else an ellipse down to a twentieth as
    /// wide), starting anywhere in `[-starts / 2, starts / 2]` rad, centred
    /// in `[-margin, w - margin] x [-margin, h - margin]` for `(w, h,
    /// margin)`, over up to 7 rad one time in five, else up to 0.8 rad.
    fn random_arc(
        rng: &mut crate::test_rng::Lcg,
        size: f64,
        circles: f64,
        starts: f64,
        (w, h, margin): (f64, f64, f64),
    ) -> Arc {
        let a = 0.02 + rng.unit() * size;
        let b = if rng.unit() < circles {
            a
        } else {
            a * (0.05 + 0.95 * rng.unit())
        };
        let start = rng.unit() * starts - starts / 2.0;
        Arc {
            centre: Point2::new(rng.unit() * w - margin, rng.unit() * h - margin),
            a,
            b,
            axis: rng.unit() * 7.0 - 3.5,
            start,
            end: start + rng.unit() * if rng.unit() < 0.2 { 7.0 } else { 0.8 },
        }
    }

    fn adjacent(p: (i64, i64), q: (i64, i64)) -> bool {
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0)
    }

    use crate::test_rng::Lcg;

    #[test]
    fn an_arc_dipping_over_a_line_lists_its_cells_once() {
        // A circle whose top rises a hair above a grid line within one
        // column crosses that line up and straight back down: the walk
        // returns to the cell it left, after a dozen cells, which the
        // look-back must catch (no other test meets such a dip: with the
        // look-back left out they all pass). Radius 8 cells, spans under
        // 90 degrees: the short look-back's arcs.
        let g = spec(60, 60);
        let mut dips = 0;
        for k in 0..40 {
            let over = 1e-4 * (1 + k % 10) as f64; // cells above line 30
            let r = 0.08;
            let centre = Point2::new(
                0.2 + 0.0025 * (k / 10) as f64 + 0.005,
                0.30 + over * 0.01 - r,
            );
            let top = std::f64::consts::FRAC_PI_2;
            let arc = Arc {
                centre,
                a: r,
                b: r,
                axis: 0.0,
                start: top - 1.0,
                end: top + 0.4,
            };
            let cells = cells_of(&arc, &g);
            // No repeat, no gap.
            check_path(&cells, &g);
            // The cell above the line, after the look-back's worth of
            // cells; a dip where it is entered from the cell below.
            let peak = cells
                .iter()
                .position(|c| c.1 == 30)
                .expect("the dip's cell");
            assert!(peak >= 8, "{peak} cells before the turn");
            dips += usize::from(cells[peak - 1].0 == cells[peak].0);
        }
        assert!(dips > 20, "{dips}");
    }

    #[test]
    fn random_arcs_are_connected_unique_and_on_the_curve() {
        let g = spec(300, 240);
        let mut rng = Lcg(7);
        for k in 0..3000 {
            let arc = random_arc(&mut rng, 2.0, 0.4, 20.0, (4.0, 3.4, 0.5));
            let (a, b) = (arc.a, arc.b);
            let cells = cells_of(&arc, &g);
            check_connected_unique(&cells, &g);
            // Every listed cell is within rounding distance of the curve
            // (checked on a subset: dense sampling is slow).
            if k % 6 == 0 {
                let span = (arc.end - arc.start).min(TAU);
                let n = ((span * a.max(b) / 0.0005).ceil() as usize).max(8);
                let samples: Vec<Point2> = (0..=n)
                    .map(|i| arc.point_at(arc.start + span * i as f64 / n as f64))
                    .collect();
                for &(c, r) in &cells {
                    let p = g.cell_centre(c as usize, r as usize);
                    let best = samples
                        .iter()
                        .map(|q| (q - p).norm())
                        .fold(f64::INFINITY, f64::min);
                    assert!(best <= 0.01 * 0.7072 + 0.0005, "cell off curve");
                }
            }
        }
    }

    #[test]
    fn thesis_like_arcs_are_paths() {
        // Circles of 5.7 cm to 5 m over +-12.5 degrees and crosstalk
        // ellipses (foci 9 cm apart) over +-20 degrees, at 1 cm cells:
        // consecutive cells touch, none repeats.
        let g = spec(1000, 800);
        let mut rng = Lcg(3);
        for k in 0..4000 {
            let bearing = rng.unit() * 20.0 - 10.0;
            let centre = Point2::new(rng.unit() * 12.0 - 1.0, rng.unit() * 10.0 - 1.0);
            let arc = if k % 2 == 0 {
                let r = 0.057 + rng.unit() * 4.95;
                let h = 12.5_f64.to_radians();
                Arc {
                    centre,
                    a: r,
                    b: r,
                    axis: 0.0,
                    start: bearing - h,
                    end: bearing + h,
                }
            } else {
                let a = 0.0455 + rng.unit() * 4.95;
                let h = 20_f64.to_radians();
                Arc {
                    centre,
                    a,
                    b: (a * a - 0.045 * 0.045).sqrt(),
                    axis: bearing - std::f64::consts::FRAC_PI_2,
                    start: bearing - h,
                    end: bearing + h,
                }
            };
            check_path(&cells_of(&arc, &g), &g);
        }
    }

    #[test]
    fn dense_sampling_finds_no_cell_the_raster_misses() {
        let g = spec(400, 400);
        let mut rng = Lcg(11);
        for _ in 0..300 {
            let a = 0.05 + rng.unit() * 1.5;
            let start = rng.unit() * TAU;
            let arc = Arc {
                centre: Point2::new(2.0, 2.0),
                a,
                b: a * (0.3 + 0.7 * rng.unit()),
                axis: rng.unit() * TAU,
                start,
                end: start + 0.7,
            };
            let cells: HashSet<_> = cells_of(&arc, &g).into_iter().collect();
            let n = 20000;
            for k in 0..=n {
                let t = arc.start + (arc.end - arc.start) * k as f64 / n as f64;
                let p = arc.point_at(t);
                // Points well inside a cell (not near a line) must be listed.
                let fx = p.x / 0.01;
                let fy = p.y / 0.01;
                let margin = 1e-6;
                if (fx - fx.round()).abs() > margin && (fy - fy.round()).abs() > margin {
                    if let Some((c, r)) = g.cell_of(&p) {
                        assert!(cells.contains(&(c as i64, r as i64)), "missed a cell");
                    }
                }
            }
        }
    }

    #[test]
    fn axis_aligned_circle_matches_known_cells() {
        // Radius 30 cells about a cell corner, ends just inside the first
        // and last cells: 29 vertical and 29 horizontal lines are crossed
        // and the arc passes exactly through the grid corners (44, 38) and
        // (38, 44) (an 18-24-30 triangle), where it steps diagonally: 57.
        let g = spec(100, 100);
        let arc = Arc {
            centre: Point2::new(0.2, 0.2),
            a: 0.3,
            b: 0.3,
            axis: 0.0,
            start: 0.001,
            end: PI / 2.0 - 0.001,
        };
        let cells = cells_of(&arc, &g);
        assert_eq!(cells.len(), 57);
        assert_eq!(cells[0], (49, 20));
        assert_eq!(*cells.last().unwrap(), (20, 49));
    }

    #[test]
    fn rotated_ellipse_is_drawn_rotated() {
        // Major axis along +y: the parameter t = pi/2 (along the axis) lies
        // a = 0.4949 m above the centre, t = 0 lies b = 0.2 m to the right.
        let g = spec(200, 200);
        let arc = Arc {
            centre: Point2::new(1.0, 1.0),
            a: 0.4949,
            b: 0.2,
            axis: PI / 2.0,
            start: PI / 2.0 - 0.05,
            end: PI / 2.0 + 0.05,
        };
        let cells = cells_of(&arc, &g);
        assert!(
            cells.iter().all(|&(_, r)| r == 149 || r == 148),
            "{cells:?}"
        );
        let arc2 = Arc {
            start: -0.05,
            end: 0.05,
            ..arc
        };
        let cells2 = cells_of(&arc2, &g);
        assert!(cells2.iter().all(|&(c, _)| c == 120 || c == 119));
    }

    #[test]
    fn clipped_at_grid_edge_and_outside_draws_nothing() {
        let g = spec(50, 50);
        let arc = Arc {
            centre: Point2::new(0.25, 0.25),
            a: 0.4,
            b: 0.4,
            axis: 0.0,
            start: 0.0,
            end: TAU,
        };
        assert!(cells_of(&arc, &g).is_empty(), "circle around the grid");
        let arc = Arc {
            a: 0.3,
            b: 0.3,
            ..arc
        };
        let cells = cells_of(&arc, &g);
        assert!(!cells.is_empty());
        assert!(cells
            .iter()
            .all(|&(c, r)| (0..50).contains(&c) && (0..50).contains(&r)));
        check_connected_unique(&cells, &g);
        let far = Arc {
            centre: Point2::new(10.0, 10.0),
            ..arc
        };
        assert!(cells_of(&far, &g).is_empty());
    }

    #[test]
    fn full_circle_lists_each_cell_once() {
        let g = spec(100, 100);
        for r in [0.005, 0.013, 0.05, 0.31] {
            let arc = Arc {
                centre: Point2::new(0.503, 0.497),
                a: r,
                b: r,
                axis: 0.3,
                start: 0.0,
                end: 3.0 * TAU,
            };
            let cells = cells_of(&arc, &g);
            check_connected_unique(&cells, &g);
            if r >= 0.05 {
                check_path(&cells, &g);
            }
        }
    }

    #[test]
    fn fast_acos_is_within_its_error_of_acos() {
        let at = |u: f64| {
            let err = (fast_acos(u) - u.acos()).abs();
            assert!(err <= ACOS_ERROR, "fast_acos({u:e}) is {err:e} off");
        };
        // Densely over [-1, 1], both sides of the branch at 1/2, and up to
        // the ends, where acos has its square-root corner.
        let n = 2_000_000;
        for k in 0..=n {
            at(-1.0 + 2.0 * k as f64 / n as f64);
        }
        for k in 1..=52 {
            let near = 2f64.powi(-k);
            for u in [1.0 - near, -1.0 + near, 0.5 - near, 0.5 + near] {
                at(u);
                at(-u);
            }
        }
    }

    #[test]
    fn the_branch_free_acos_and_the_lanes_give_the_branches_bits() {
        // `fast_acos` as it was written with branches, one line at a time.
        let branchy = |u: f64| {
            let asin = asin_small;
            if u.abs() <= 0.5 {
                FRAC_PI_2 - asin(u)
            } else if u > 0.0 {
                2.0 * asin(((1.0 - u) * 0.5).sqrt())
            } else {
                PI - 2.0 * asin(((1.0 + u) * 0.5).sqrt())
            }
        };
        let mut us: Vec<f64> = (0..=200_000).map(|k| -1.0 + k as f64 / 100_000.0).collect();
        for k in 1..=52 {
            let near = 2f64.powi(-k);
            us.extend([
                1.0 - near,
                -1.0 + near,
                0.5 - near,
                0.5 + near,
                -0.5 + near,
                -0.5 - near,
            ]);
        }
        us.extend([0.0, -0.0, 0.5, -0.5, 1.0, -1.0]);
        for &u in &us {
            assert_eq!(fast_acos(u).to_bits(), branchy(u).to_bits(), "u = {u:e}");
        }
        // Whole pieces of lines, falling and rising, over pieces clamping
        // some crossings: the lanes (AVX where the CPU has it, and plain)
        // give the crossings of the loop one line at a time.
        let mut rng = crate::test_rng::Lcg(7);
        for _ in 0..2000 {
            let sine = Sinusoid {
                c: 200.0 * rng.unit() - 50.0,
                r: 0.1 + 80.0 * rng.unit(),
                phase: 6.0 * rng.unit() - 3.0,
            };
            let inv_r = 1.0 / sine.r;
            let base = 10.0 * rng.unit() - 5.0;
            let a = base + 0.5 * rng.unit();
            let b = a + 3.0 * rng.unit();
            let rising = rng.unit() < 0.5;
            let count = (rng.unit() * 13.0) as i64;
            let first = (sine.c + (2.0 * rng.unit() - 1.0) * sine.r) as i64;
            let (step, entered) = if rising { (1, 0) } else { (-1, -1) };
            let lines = Lines {
                first,
                count,
                rising,
            };
            let mut want = Vec::new();
            for k in 0..count {
                let line = first + step * k;
                let u = ((line as f64 - sine.c) * inv_r).clamp(-1.0, 1.0);
                let u = if rising { -u } else { u };
                want.push((((base + branchy(u)).clamp(a, b)).to_bits(), line + entered));
            }
            let bits = |c: &[Crossing]| {
                c.iter()
                    .map(|c| (c.s.to_bits(), c.cell))
                    .collect::<Vec<_>>()
            };
            let (mut fast, mut plain) = (Vec::new(), Vec::new());
            sine.push_crossings(&lines, inv_r, (base, a, b), &mut fast);
            sine.push_crossings_plain(&lines, inv_r, (base, a, b), &mut plain);
            assert_eq!(bits(&fast), want);
            assert_eq!(bits(&plain), want);
        }
    }

    #[test]
    fn the_fast_parameters_give_the_exact_walks_cells() {
        let check = |arc: &Arc, g: &GridSpec| {
            let (mut fast, mut exact) = (Vec::new(), Vec::new());
            rasterize_arc_tied(arc, g, &mut fast, TIE);
            rasterize_arc_tied(arc, g, &mut exact, f64::INFINITY);
            assert_eq!(fast, exact, "{arc:?}");
        };
        // Through grid corners, where an x and a y crossing share their
        // parameter or nearly: circles about lattice points with
        // Pythagorean radii (on 1 m cells, so the corners are exact), whole
        // and in parts beginning on a corner or a line.
        let unit = GridSpec::new(Point2::new(0.0, 0.0), 1.0, 300, 300).unwrap();
        for r in [5.0, 10.0, 13.0, 25.0, 65.0, 85.0] {
            for (cx, cy) in [(150.0, 150.0), (150.5, 150.0), (100.0, 90.0)] {
                let corner = 4f64.atan2(3.0);
                for (start, span) in [(0.0, TAU), (-FRAC_PI_2, PI), (corner, 1.0), (0.3, 0.7)] {
                    for (b, axis) in [(r, 0.0), (0.6 * r, 0.0), (0.6 * r, FRAC_PI_2)] {
                        let arc = Arc {
                            centre: Point2::new(cx, cy),
                            a: r,
                            b,
                            axis,
                            start,
                            end: start + span,
                        };
                        check(&arc, &unit);
                    }
                }
            }
        }
        // Arcs of every kind, on 1 cm cells.
        let g = spec(1000, 800);
        let mut rng = crate::test_rng::Lcg(41);
        for _ in 0..4000 {
            let arc = random_arc(&mut rng, 4.0, 0.5, 40.0, (12.0, 10.0, 1.0));
            check(&arc, &g);
        }
    }

    #[test]
    fn invalid_arcs_draw_nothing() {
        let g = spec(10, 10);
        let ok = Arc {
            centre: Point2::new(0.05, 0.05),
            a: 0.03,
            b: 0.03,
            axis: 0.0,
            start: 0.0,
            end: 1.0,
        };
        for bad in [
            Arc { a: f64::NAN, ..ok },
            Arc { end: -1.0, ..ok },
            Arc { b: -0.1, ..ok },
            Arc {
                start: f64::NEG_INFINITY,
                ..ok
            },
        ] {
            assert!(cells_of(&bad, &g).is_empty());
        }
        assert!(!cells_of(&ok, &g).is_empty());
    }

    #[test]
    fn appends_after_existing_content() {
        let g = spec(100, 100);
        let arc = Arc {
            centre: Point2::new(0.5, 0.5),
            a: 0.2,
            b: 0.2,
            axis: 0.0,
            start: 0.0,
            end: 1.0,
        };
        let mut a = Vec::new();
        rasterize_arc(&arc, &g, &mut a);
        let mut b = a.clone();
        rasterize_arc(&arc, &g, &mut b);
        assert_eq!(b.len(), 2 * a.len());
        assert_eq!(&b[a.len()..], &a[..]);
    }
}
