//! TBF: triangulation-based fusion of sonar readings (O. Wijk and H. I.
//! Christensen, "Triangulation-based fusion of sonar data with application
//! in robot pose tracking", IEEE Transactions on Robotics and Automation
//! 16(6):740-752, December 2000; one of the seven methods of B. Barshan,
//! IJRR 26(8), 2007).
//!
//! The paper groups "sonar measurements that are likely to have hit a mutual
//! object", as a voting scheme, into point landmarks (vertical edges: door
//! posts, table legs) with centimetre precision. Its abstract is all that
//! could be retrieved here; its numerical rules and parameters could not,
//! so the rules below follow its description and each parameter is a field
//! of [`TbfParams`] with a default chosen and justified here.
//!
//! # The rules
//! 1. **Readings.** Each echo becomes a range reading: a sensor position, a
//!    line of sight, a half-beamwidth and a range ([`Reading::from_echo`]).
//!    A monostatic echo: the transducer and half its path. A crosstalk echo:
//!    the pair's centre and the ellipse's semi-minor axis (its point on the
//!    line of sight, as [`crate::pm`] uses); the ellipse is then replaced by
//!    the circle of that radius about the centre, which for the thesis's pair
//!    (foci 9 cm apart) departs from it by `c^2 sin^2(phi) / (2 b)`, under
//!    0.1 mm inside the beam at 0.5 m. The paper's sonars are transceivers;
//!    this is our extension to crosstalk.
//! 2. **Hypotheses.** Every two readings from nearby sensor positions (more
//!    than 0 and at most [`TbfParams::max_baseline`] apart, readings of one
//!    pose from its two transducers included) are triangulated: their range
//!    circles are intersected (circle-circle intersection). An intersection
//!    is a point hypothesis when it lies inside both beams (within each
//!    reading's half-beamwidth of its line of sight) and the two circles
//!    cross there at [`TbfParams::min_crossing_angle`] or more (the angle
//!    between the two radii): near-tangent circles move their crossing by
//!    `range error / sin(angle / 2)` along the wall, so a millimetre of range
//!    noise becomes centimetres below a few degrees.
//! 3. **Votes.** A hypothesis is kept when at least
//!    [`TbfParams::min_confirmations`] *other* readings confirm it: it lies
//!    inside their beam and within [`TbfParams::range_tolerance`] of their
//!    range circle. A reading with no such partners leaves nothing.
//! 4. **The map** is the cells of the kept hypotheses, value 1, not dilated.
//!    A plane also gives TBF points: two readings of a wall at distance `d`
//!    from sensors `D` apart cross `D^2 / (8 d)` in front of it, under a
//!    centimetre for the baselines whose crossing is inside both beams.
//!
//! # Defaults
//! - `max_baseline` 0.5 m: the paper fuses the readings of a short stretch
//!   of the robot's recent motion; at the thesis's ranges (0.2-1 m) two
//!   sensors whose 12.5 degree beams both see one point are at most about
//!   0.45 m apart, so a longer baseline only adds pairs that fail rule 2.
//! - `min_crossing_angle` 10 degrees: ATM's transversality threshold
//!   ([`crate::atm::DEFAULT_MIN_CROSSING_ANGLE_DEG`]), for the same reason.
//! - `range_tolerance` 1 cm: one thesis cell, a few times the simulated
//!   range noise.
//! - `min_confirmations` 2: a kept point is then on at least four readings'
//!   arcs, as a cell kept by VT's indoor threshold of four votes.
//!
//! # Cost
//! Two uniform bucket grids. Partners are looked up by sensor position
//! (buckets of half [`TbfParams::max_baseline`]; the query reads the
//! buckets within the baseline of its sensor, from the reading after it on,
//! each list being in input order), then kept when their arcs' bounding
//! boxes overlap (padded by the range tolerance) and the baseline passes.
//! Confirmations are looked up among the readings whose boxes meet the
//! bucket of the hypothesis (buckets of half the mean box extent), and
//! counting stops at the threshold. Each entry of that grid carries its
//! reading's sensor and band of distances in `f32`, rounded outwards (16
//! bytes beside the index), so that an entry is ruled out without reading
//! the reading: on the 1.05 M-echo floor of `benches/scale.rs` 691 M
//! entries are read and 14 M (2 %) pass that test, where before each of the
//! 691 M read its reading for a box test that half passed (TBF's method
//! time there 4.2-5.3 s before, 3.6-4.2 s after, side by side; one
//! thread, 8.0-9.0 s and 6.5-8.0 s). The memory is 66 MB more there.
//! Both grids have at most 16 buckets a reading. Where the same places are
//! measured again and again, most of the readings whose boxes overlap come
//! from sensors too far apart to pair (on a 50 m floor at 1 M echoes, 4 %
//! of them passed): looking them up by box instead took TBF 11.6 s there,
//! by sensor 5.2 s. The work is linear in the readings for a bounded
//! density of readings per area; beyond that, [`TbfParams::max_partners`]
//! caps the partners of each
//! reading (an even subsample in input order), so that the pairs stay
//! linear in the readings. Pairs are formed in parallel over the first
//! reading and collected in reading order, so the points do not depend on
//! the thread count.
//!
//! Three shortcuts change no point (stop 24 of issue 8, on that floor,
//! where 488 M sensor-grid entries are read for 71 M pairs, whose 135 M
//! crossings give 5.8 M hypotheses, all but one confirmed):
//! - **Confirmations from the neighbours first.** The readings within
//!   4 places of the pair's two in input order (the same pose's other
//!   firings and the poses before and after) are tested first; they hold
//!   the confirmations of 98.8 % of the hypotheses there. Only where they
//!   are too few is the bucket counted, from zero. Both count the
//!   readings that pass the rule, so the answer is the same.
//! - **The sensor grid's entries carry what the partner search tests
//!   first**, the sensor, the range and the box in `f32` rounded
//!   outwards (40 bytes an entry), so that it reads them in order instead
//!   of each reading.
//!   They are kept side by side (`Sites`, one array a field) and tested
//!   eight at a time (in AVX where the CPU has it, the same decisions),
//!   and a reading whose buckets are its predecessor's (the same pose's
//!   other firings) starts each list where the predecessor's run started
//!   instead of searching it again.
//! - **The pair's crossing angle before its crossings**: the circles
//!   cross at the same angle at both points, whose cosine follows from the
//!   radii and the baseline (no square root). A pair clearly below the
//!   threshold (a millionth in the cosine) or whose circles miss is
//!   dropped; 5 in 6 of the crossings were. Where a reading's cap cannot
//!   bite (no more entries pass the box and baseline than
//!   [`TbfParams::max_partners`], every reading of that floor) this test
//!   is made in the sites' scan too, so that the search reads the
//!   readings of the 9.9 M pairs that may cross, not of all 71 M.
//!
//! TBF's method time there (`arcmap process -m tbf --resolution 0.02` of
//! the 1.05 M log, the report's `cpu_ms`), old and new binaries
//! alternately: 3.5-3.9 s before, 2.2-2.5 s after; the peak memory 25 MB
//! more. Stop 30 took it to 1.28-2.06 s (against 1.68-2.77 s, side by
//! side in a noisy hour), the same points, with the entries tested
//! eight at a time, each reading's box from the samples beside its arc's
//! turns (`box_samples`) and a set-up without copies; the run's peak
//! fell from about 720 MB to 470-490 MB. Stop 31's circles' test in the
//! scan: 0.91-0.98 s against 1.16-1.20 s (a quiet hour).
//!
//! ```
//! use arcmap_core::tbf::{self, Reading, TbfParams};
//! use arcmap_core::Point2;
//! // A post at (0, 1) seen from five sensors along y = 0, each aimed at it.
//! let post = Point2::new(0.0, 1.0);
//! let readings: Vec<Reading> = (0..5)
//!     .map(|k| {
//!         let at = Point2::new(-0.2 + 0.1 * k as f64, 0.0);
//!         let d = post - at;
//!         Reading { sensor: at, bearing: d.y.atan2(d.x), half_beamwidth: 0.218, range: d.norm() }
//!     })
//!     .collect();
//! let points = tbf::points(&readings, &TbfParams::default());
//! assert!(!points.is_empty());
//! assert!(points.iter().all(|p| (p - post).norm() < 1e-9));
//! ```

use crate::echo::{Echo, EchoError};
#[cfg(target_arch = "x86_64")]
use crate::geometry::boxes_meet_avx;
use crate::geometry::{boxes_meet, circles_may_cross, f32_box, f32_down, f32_up, Point2, Vector2};
use crate::grid::GridSpec;
use crate::map::BinaryMap;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One range reading, as TBF sees an echo.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    /// Where the range is measured from, metres: the transducer
    /// (monostatic) or the pair's centre (crosstalk).
    pub sensor: Point2,
    /// Line of sight, radians counter-clockwise from +x.
    pub bearing: f64,
    /// Half-beamwidth, radians.
    pub half_beamwidth: f64,
    /// Range, metres.
    pub range: f64,
}

impl Reading {
    /// The reading of one echo (rule 1 of the module docs), or why it has
    /// none (an echo that fails [`Echo::validate`], or a crosstalk path not
    /// longer than the transducers' distance).
    pub fn from_echo(echo: &Echo) -> Result<Reading, EchoError> {
        echo.validate()?;
        let c = (echo.receiver - echo.transmitter).norm() / 2.0;
        if c > 0.0 && echo.path_length / 2.0 <= c {
            return Err(EchoError::ShorterThanSeparation {
                path: echo.path_length,
                separation: 2.0 * c,
            });
        }
        Ok(Reading::of_checked(echo))
    }

    /// The reading of an echo known to have one: one that passed
    /// [`Echo::validate`] and whose path is longer than the transducers'
    /// distance (as [`crate::Arc::from_echo`] checks).
    pub(crate) fn of_checked(echo: &Echo) -> Reading {
        let a = echo.path_length / 2.0;
        let focal = echo.receiver - echo.transmitter;
        let c = focal.norm() / 2.0;
        Reading {
            sensor: echo.transmitter + focal / 2.0,
            bearing: echo.bearing,
            half_beamwidth: echo.half_beamwidth,
            range: (a * a - c * c).sqrt(),
        }
    }

    /// Whether every field is finite and the range and half-beamwidth are
    /// positive (a reading built by hand may be anything).
    pub fn is_well_formed(&self) -> bool {
        [
            self.sensor.x,
            self.sensor.y,
            self.bearing,
            self.half_beamwidth,
            self.range,
        ]
        .iter()
        .all(|v| v.is_finite())
            && self.range > 0.0
            && self.half_beamwidth > 0.0
    }

    /// Whether `p` is inside the beam: within the half-beamwidth of the line
    /// of sight, seen from the sensor.
    fn sees(&self, dir: &Vector2, cos_half: f64, p: &Point2) -> bool {
        let v = p - self.sensor;
        let n = v.norm();
        n > 0.0 && v.dot(dir) >= cos_half * n * (1.0 - 1e-12)
    }
}

/// TBF's parameters (see the module docs for the defaults' reasons).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TbfParams {
    /// Longest distance between the two sensor positions of a triangulated
    /// pair, metres (default 0.5).
    pub max_baseline: f64,
    /// Smallest angle between the two range circles at a hypothesis,
    /// radians (default 10 degrees).
    pub min_crossing_angle: f64,
    /// Largest difference between a confirming reading's range and its
    /// distance to the hypothesis, metres (default 0.01).
    pub range_tolerance: f64,
    /// Other readings needed to keep a hypothesis (default 2).
    pub min_confirmations: usize,
    /// Most partners triangulated with each reading (over the readings
    /// after it in input order that pass the baseline test and whose
    /// boxes meet its box, see the module docs); beyond that,
    /// an evenly strided deterministic subsample of them in input order.
    /// `None`: all (the pairs, hence the cost, grow with the square of the
    /// reading density). Default [`DEFAULT_MAX_PARTNERS`].
    pub max_partners: Option<usize>,
}

/// The default [`TbfParams::max_baseline`], metres.
pub const DEFAULT_MAX_BASELINE: f64 = 0.5;
/// The default [`TbfParams::min_crossing_angle`], degrees.
pub const DEFAULT_MIN_CROSSING_ANGLE_DEG: f64 = 10.0;
/// The default [`TbfParams::range_tolerance`], metres.
pub const DEFAULT_RANGE_TOLERANCE: f64 = 0.01;
/// The default [`TbfParams::min_confirmations`].
pub const DEFAULT_MIN_CONFIRMATIONS: usize = 2;
/// The default [`TbfParams::max_partners`]: not reached on room 1 with
/// wall following (seed 0; checked by the `pm_tbf` bench), so it changes
/// nothing there; it bounds the work per reading when the same places are
/// measured over and over.
pub const DEFAULT_MAX_PARTNERS: usize = 200;

impl Default for TbfParams {
    fn default() -> Self {
        TbfParams {
            max_baseline: DEFAULT_MAX_BASELINE,
            min_crossing_angle: DEFAULT_MIN_CROSSING_ANGLE_DEG.to_radians(),
            range_tolerance: DEFAULT_RANGE_TOLERANCE,
            min_confirmations: DEFAULT_MIN_CONFIRMATIONS,
            max_partners: Some(DEFAULT_MAX_PARTNERS),
        }
    }
}

/// A reading ready for the index: its beam's direction and cosine, and the
/// bounding box of its arc padded by the range tolerance.
#[derive(Debug, Clone, Copy)]
struct Indexed {
    reading: Reading,
    dir: Vector2,
    cos_half: f64,
    min: Point2,
    max: Point2,
}

/// Samples of the arc a reading's box is built from, after the first.
const BOX_SAMPLES: usize = 16;

/// The cosines a reading's index needs of its half-beamwidth alone, kept
/// from one reading to the next (a log's readings share a beam).
#[derive(Debug, Clone, Copy)]
struct BeamCosines {
    half: f64,
    cos_half: f64,
    cos_half_step: f64,
}

impl BeamCosines {
    /// The cosines of `half` (already at most pi), worked out again only
    /// when it differs from the last one's.
    fn of(last: &mut Option<BeamCosines>, half: f64) -> BeamCosines {
        match *last {
            Some(c) if c.half.to_bits() == half.to_bits() => c,
            _ => {
                let dt = 2.0 * half / BOX_SAMPLES as f64;
                let c = BeamCosines {
                    half,
                    cos_half: half.cos(),
                    cos_half_step: (dt / 2.0).cos(),
                };
                *last = Some(c);
                c
            }
        }
    }
}

/// The reading's index entry: its beam and its arc's box, from
/// [`BOX_SAMPLES`]` + 1` samples of the arc padded by the largest sagitta
/// between two samples and by the tolerance (confirmations reach that
/// far). `last` carries the beam's cosines between calls.
fn index_reading(r: &Reading, tolerance: f64, last: &mut Option<BeamCosines>) -> Option<Indexed> {
    if !r.is_well_formed() {
        return None;
    }
    let half = r.half_beamwidth.min(std::f64::consts::PI);
    let cosines = BeamCosines::of(last, half);
    let dt = 2.0 * half / BOX_SAMPLES as f64;
    let t0 = r.bearing - half;
    let at = |k: usize| {
        let t = if k == 0 { t0 } else { t0 + dt * k as f64 };
        r.sensor + Vector2::new(t.cos(), t.sin()) * r.range
    };
    // Only the samples that can hold an extreme are worked out: the box is
    // the same as from all of them (see `box_samples`).
    let mut keep = box_samples(t0, dt).unwrap_or((1 << (BOX_SAMPLES + 1)) - 1);
    let mut min = at(0);
    let mut max = min;
    keep &= !1;
    while keep != 0 {
        let p = at(keep.trailing_zeros() as usize);
        keep &= keep - 1;
        min = Point2::new(min.x.min(p.x), min.y.min(p.y));
        max = Point2::new(max.x.max(p.x), max.y.max(p.y));
    }
    let pad = r.range * (1.0 - cosines.cos_half_step) + tolerance.abs() + 1e-9 * (1.0 + r.range);
    Some(Indexed {
        reading: *r,
        dir: Vector2::new(r.bearing.cos(), r.bearing.sin()),
        cos_half: cosines.cos_half,
        min: Point2::new(min.x - pad, min.y - pad),
        max: Point2::new(max.x + pad, max.y + pad),
    })
}

/// The samples `k` (bit `k`, angle `t0 + k dt`, `k` in `0..=BOX_SAMPLES`)
/// among which the arc's samples reach their least and greatest `x` and
/// `y`: the two ends and the samples beside each angle where `cos` or
/// `sin` turns (a multiple of pi/2), one more on either side for the
/// rounding. Between two turning angles a coordinate is monotonic in the
/// angle, and the rounding of `cos`, `sin`, the product by the range and
/// the sum with the sensor keep that order, so no other sample can beat
/// these. That needs samples whose values differ by far more than the
/// functions' error (an ulp): two samples a step or more from a turn
/// differ by at least `1 - cos(dt)`, about `dt^2 / 2`. `None` (all
/// samples) for steps under 1e-4 radians, where that is under 1e-8, and
/// for angles beyond 1000 radians, where the turning angles' rounding
/// grows.
fn box_samples(t0: f64, dt: f64) -> Option<u32> {
    use std::f64::consts::{FRAC_PI_2, TAU};
    if !(dt >= 1e-4 && t0.abs() <= 1e3) {
        return None;
    }
    let last = BOX_SAMPLES as i64;
    let t_end = t0 + dt * BOX_SAMPLES as f64;
    let mut keep = 1u32 | 1 << BOX_SAMPLES;
    for turn in 0..4 {
        let c = FRAC_PI_2 * f64::from(turn);
        // The turns `c + TAU m` within a step of the arc.
        let mut m = ((t0 - dt - c) / TAU).ceil();
        while c + TAU * m <= t_end + dt {
            let k = ((c + TAU * m - t0) / dt).floor() as i64;
            for k in (k - 1).max(0)..=(k + 2).min(last) {
                keep |= 1 << k;
            }
            m += 1.0;
        }
    }
    Some(keep)
}

/// Uniform bucket grid over rectangles (compressed rows): each bucket
/// lists, in ascending order, the indices of the rectangles that meet it.
struct Buckets {
    origin: Point2,
    size: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    /// The grid of the rectangles `rect(i)`, `i` below `n` (`None`s are
    /// left out), with buckets of edge `size`, or coarser where that would
    /// make more than 16 buckets a rectangle (memory and set-up stay
    /// linear); `None` when there are no rectangles.
    fn build(
        n: usize,
        rect: impl Fn(usize) -> Option<(Point2, Point2)> + Sync,
        size: f64,
    ) -> Option<Buckets> {
        let mut some = (0..n).filter_map(&rect);
        let (mut min, mut max) = some.next()?;
        let mut count = 1usize;
        for (lo, hi) in some {
            min = Point2::new(min.x.min(lo.x), min.y.min(lo.y));
            max = Point2::new(max.x.max(hi.x), max.y.max(hi.y));
            count += 1;
        }
        let (w, h) = ((max.x - min.x).max(1e-9), (max.y - min.y).max(1e-9));
        let mut size = size.min(w.max(h)).max(1e-6);
        let cap = (16 * count).max(16) as f64;
        while (w / size).ceil() * (h / size).ceil() > cap {
            size *= 1.25;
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
        // Each rectangle's buckets, worked out once for both passes, on
        // the pool (they were most of the set-up's time on one thread).
        let ranges: Vec<Option<[usize; 4]>> = (0..n)
            .into_par_iter()
            .map(|i| {
                rect(i).map(|(lo, hi)| {
                    let (x0, x1, y0, y1) = b.range(&lo, &hi);
                    [x0, x1, y0, y1]
                })
            })
            .collect();
        for &[x0, x1, y0, y1] in ranges.iter().flatten() {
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
        for (i, r) in ranges.iter().enumerate() {
            let Some([x0, x1, y0, y1]) = *r else { continue };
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

    /// The bucket of `v` along an axis from `o` with `n` buckets. The cast
    /// truncates, which is the floor at and above 0 (below it, and for a
    /// NaN, the bucket is 0 either way): no call to `floor`, which is not
    /// an instruction on x86-64's baseline.
    fn cell(&self, v: f64, o: f64, n: usize) -> usize {
        (((v - o) / self.size).max(0.0) as usize).min(n - 1)
    }

    fn range(&self, min: &Point2, max: &Point2) -> (usize, usize, usize, usize) {
        (
            self.cell(min.x, self.origin.x, self.nx),
            self.cell(max.x, self.origin.x, self.nx),
            self.cell(min.y, self.origin.y, self.ny),
            self.cell(max.y, self.origin.y, self.ny),
        )
    }

    /// Where bucket `(x, y)`'s readings are in `items`.
    fn span(&self, x: usize, y: usize) -> std::ops::Range<usize> {
        let k = y * self.nx + x;
        self.start[k] as usize..self.start[k + 1] as usize
    }
}

/// A reading as a confirmation looks at it first, in a bucket beside its
/// index: its sensor and the distances from it a confirmed point can lie
/// at, in `f32` rounded outwards, so that the test reads 16 bytes in
/// bucket order instead of the reading (a cache miss: on the 1.05 M-echo
/// floor 691 M entries were read for 362 M that passed the box test).
#[derive(Debug, Clone, Copy)]
struct Ring {
    x: f32,
    y: f32,
    lo: f32,
    hi: f32,
}

impl Ring {
    /// A ring every point passes.
    const ANY: Ring = Ring {
        x: 0.0,
        y: 0.0,
        lo: 0.0,
        hi: f32::INFINITY,
    };

    /// The ring of `c` for the tolerance `tol`: a point whose distance from
    /// the sensor is within `tol` of the range, as the confirmation
    /// computes it, is at a distance in `[lo, hi]` from the rounded
    /// sensor. The slack is the sensor's rounding (an upper bound of the
    /// distance it moved) and a billionth of the magnitudes, far above
    /// the rounding of either distance.
    fn of(c: &Indexed, tol: f64) -> Ring {
        let (s, range) = (c.reading.sensor, c.reading.range);
        let (x, y) = (s.x as f32, s.y as f32);
        if !(x.is_finite() && y.is_finite()) {
            return Ring::ANY;
        }
        let moved = (f64::from(x) - s.x).abs() + (f64::from(y) - s.y).abs();
        let slack = moved + 1e-9 * (1.0 + range + s.x.abs() + s.y.abs());
        Ring {
            x,
            y,
            lo: f32_down((range - tol - slack).max(0.0)),
            hi: f32_up(range + tol + slack),
        }
    }

    /// False only for a point the confirmation's distance test rejects.
    #[inline]
    fn may_hold(&self, p: &Point2) -> bool {
        let (dx, dy) = (p.x - f64::from(self.x), p.y - f64::from(self.y));
        let d2 = dx * dx + dy * dy;
        let (lo, hi) = (f64::from(self.lo), f64::from(self.hi));
        d2 >= lo * lo && d2 <= hi * hi
    }
}

/// Entries of the sensor grid a partner search tests at once: one AVX
/// register of `f32`s.
const SITE_LANES: usize = 8;

/// The sensor grid's entries as the partner search looks at them first,
/// side by side in the grid's order: each reading's sensor and range (the
/// baseline's and the circles' tests' own `f64`s) and its box rounded
/// outwards to `f32`, which meets another's so rounded wherever the exact
/// boxes meet. The search reads
/// them in bucket order, eight at a time, not the readings (a cache miss
/// each). [`SITE_LANES`] entries that pass nothing follow the last, so
/// that eight can be read from any entry.
struct Sites {
    min_x: Vec<f32>,
    min_y: Vec<f32>,
    max_x: Vec<f32>,
    max_y: Vec<f32>,
    x: Vec<f64>,
    y: Vec<f64>,
    /// The readings' ranges, for the circles' test ([`SiteQuery`]).
    range: Vec<f64>,
}

impl Sites {
    /// The sites of the readings `items` lists, in its order (a reading
    /// that is not well formed is in no list; its site, were it listed,
    /// would pass nothing: an empty box, a NaN sensor).
    fn of(items: &[u32], indexed: &[Option<Indexed>]) -> Sites {
        let none = (
            [
                f32::INFINITY,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::NEG_INFINITY,
            ],
            Point2::new(f64::NAN, f64::NAN),
            f64::NAN,
        );
        let site = |k: Option<&u32>| {
            k.and_then(|&k| indexed[k as usize].as_ref())
                .map_or(none, |c| {
                    (f32_box(&c.min, &c.max), c.reading.sensor, c.reading.range)
                })
        };
        let all: Vec<_> = (0..items.len() + SITE_LANES)
            .into_par_iter()
            .map(|e| site(items.get(e)))
            .collect();
        Sites {
            min_x: all.par_iter().map(|(b, ..)| b[0]).collect(),
            min_y: all.par_iter().map(|(b, ..)| b[1]).collect(),
            max_x: all.par_iter().map(|(b, ..)| b[2]).collect(),
            max_y: all.par_iter().map(|(b, ..)| b[3]).collect(),
            x: all.par_iter().map(|(_, s, _)| s.x).collect(),
            y: all.par_iter().map(|(_, s, _)| s.y).collect(),
            range: all.par_iter().map(|&(.., r)| r).collect(),
        }
    }

    /// The entries of `spans` (runs of entries, in order) that `q` passes
    /// ([`SiteQuery`]; with `CROSS`, also its circles' test), appended to
    /// `out` in order; returns how many pass without the circles' test.
    fn scan<const CROSS: bool>(
        &self,
        spans: &[std::ops::Range<usize>],
        q: &SiteQuery,
        out: &mut Vec<u32>,
    ) -> usize {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            return unsafe { self.scan_avx::<CROSS>(spans, q, out) };
        }
        scan_by(spans, out, |e| self.passing_plain::<CROSS>(e, q))
    }

    /// [`Sites::scan`] with AVX's test of eight entries at once, and the
    /// loop compiled for AVX around it, so that the test is inlined.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn scan_avx<const CROSS: bool>(
        &self,
        spans: &[std::ops::Range<usize>],
        q: &SiteQuery,
        out: &mut Vec<u32>,
    ) -> usize {
        // SAFETY: this function runs only where AVX is.
        scan_by(spans, out, |e| unsafe { self.passing_avx::<CROSS>(e, q) })
    }

    /// Of the eight entries from `at`, those that `q` passes and, of
    /// those, the ones [`Sites::scan`] keeps, as bits (entry `at + l` is
    /// bit `l`), entry by entry: what [`Sites::passing_avx`] must give,
    /// and what runs without AVX.
    fn passing_plain<const CROSS: bool>(&self, at: usize, q: &SiteQuery) -> (u32, u32) {
        (0..SITE_LANES).fold((0, 0), |(bits, kept), l| {
            let e = at + l;
            let b = [self.min_x[e], self.min_y[e], self.max_x[e], self.max_y[e]];
            let site = Point2::new(self.x[e], self.y[e]);
            let d2 = (site - q.sensor).norm_squared();
            let pass = boxes_meet(&b, &q.bounds) & (d2 > 0.0) & (d2 <= q.max2);
            let keep = pass
                && (!CROSS || circles_may_cross(q.sensor, q.range, site, self.range[e], q.cos_min));
            (bits | u32::from(pass) << l, kept | u32::from(keep) << l)
        })
    }

    /// [`Sites::passing_plain`] in AVX, eight boxes and four sensors to a
    /// register: the same IEEE operations in the same order (no fused
    /// multiply-add; ordered compares, false for a NaN as `<=` is), so the
    /// same decisions, which a test checks lane by lane.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn passing_avx<const CROSS: bool>(&self, at: usize, q: &SiteQuery) -> (u32, u32) {
        use std::arch::x86_64::*;
        assert!(at + SITE_LANES <= self.x.len());
        // SAFETY (every load): entries `at .. at + 8` exist in every
        // array, checked just above; unaligned loads read any address.
        let ps = |a: &[f32]| unsafe { _mm256_loadu_ps(a.as_ptr().add(at)) };
        let box_bits = boxes_meet_avx(
            [
                ps(&self.min_x),
                ps(&self.min_y),
                ps(&self.max_x),
                ps(&self.max_y),
            ],
            &q.bounds,
        );
        if box_bits == 0 {
            // Most groups of eight (readings looking elsewhere).
            return (0, 0);
        }
        let (sx, sy, m2, zero) = (
            _mm256_set1_pd(q.sensor.x),
            _mm256_set1_pd(q.sensor.y),
            _mm256_set1_pd(q.max2),
            _mm256_setzero_pd(),
        );
        // `circles_gap`'s terms of the query's circle.
        let (ra2, ra_twice, cos_min, sign) = (
            _mm256_set1_pd(q.range * q.range),
            _mm256_set1_pd(2.0 * q.range),
            _mm256_set1_pd(q.cos_min),
            _mm256_set1_pd(-0.0),
        );
        let near = |h: usize| {
            // SAFETY: entries `at + 4 h .. at + 4 h + 4`, of the eight.
            let pd = |a: &[f64]| unsafe { _mm256_loadu_pd(a.as_ptr().add(at + 4 * h)) };
            let dx = _mm256_sub_pd(pd(&self.x), sx);
            let dy = _mm256_sub_pd(pd(&self.y), sy);
            let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let pass = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(d2, zero),
                _mm256_cmp_pd::<_CMP_LE_OQ>(d2, m2),
            );
            let cross = if CROSS {
                // `|ra^2 + rb^2 - d^2| <= (2 ra) rb cos_min`, as
                // `circles_may_cross` (the sign of `s - site` squared away).
                let rb = pd(&self.range);
                let sum = _mm256_add_pd(ra2, _mm256_mul_pd(rb, rb));
                let gap = _mm256_andnot_pd(sign, _mm256_sub_pd(sum, d2));
                let limit = _mm256_mul_pd(_mm256_mul_pd(ra_twice, rb), cos_min);
                _mm256_and_pd(pass, _mm256_cmp_pd::<_CMP_LE_OQ>(gap, limit))
            } else {
                pass
            };
            (
                _mm256_movemask_pd(pass) as u32,
                _mm256_movemask_pd(cross) as u32,
            )
        };
        let ((p0, c0), (p1, c1)) = (near(0), near(1));
        (box_bits & (p0 | p1 << 4), box_bits & (c0 | c1 << 4))
    }
}

/// What the partner search asks of the sites ([`Sites::scan`]): a box that
/// meets `bounds` (as [`boxes_meet`]), a sensor more than 0 and at most
/// `sqrt(max2)` from `sensor` (the squared distance as
/// `Vector2::norm_squared` works it out) and, where asked, a circle that
/// [`circles_may_cross`] the query's (`sensor`, `range`) at `cos_min`.
struct SiteQuery {
    bounds: [f32; 4],
    sensor: Point2,
    max2: f64,
    range: f64,
    cos_min: f64,
}

/// The loop of [`Sites::scan`] around a test of eight entries from a
/// given one (bits of the passing ones, and of those kept); the entries
/// past a span's end are tested too (the sites' padding is there for the
/// last) and left out. Returns how many passed.
#[inline(always)]
fn scan_by(
    spans: &[std::ops::Range<usize>],
    out: &mut Vec<u32>,
    passing: impl Fn(usize) -> (u32, u32),
) -> usize {
    let mut passed = 0;
    for span in spans {
        let mut e = span.start;
        while e < span.end {
            let (mut bits, mut kept) = passing(e);
            if span.end - e < SITE_LANES {
                let inside = (1 << (span.end - e)) - 1;
                bits &= inside;
                kept &= inside;
            }
            passed += bits.count_ones() as usize;
            while kept != 0 {
                out.push((e + kept.trailing_zeros() as usize) as u32);
                kept &= kept - 1;
            }
            e += SITE_LANES;
        }
    }
    passed
}

/// Whether the reading `c` confirms the point `p` (rule 3): `p` inside
/// its beam and within `tol` of its range circle. The box test first,
/// which every point the rule accepts passes (the box is the arc's padded
/// by `tol`) and which also makes the rule's readings exactly those
/// listed in the point's bucket: a bucket lists the readings whose boxes
/// meet it, and the point's cell lies between its box corners' cells.
#[inline]
fn confirms(c: &Indexed, p: &Point2, tol: f64) -> bool {
    if p.x < c.min.x || p.x > c.max.x || p.y < c.min.y || p.y > c.max.y {
        return false;
    }
    let r = &c.reading;
    ((p - r.sensor).norm() - r.range).abs() <= tol && r.sees(&c.dir, c.cos_half, p)
}

/// Readings whose confirmations [`points`] looks at first: those within
/// this many places of either reading of the pair, in input order.
const NEAR_IN_ORDER: usize = 4;

/// The readings within [`NEAR_IN_ORDER`] places of `i` or `j` (`i < j`,
/// both below `n`), each once, `i` and `j` left out.
fn near_in_order(i: usize, j: usize, n: usize) -> impl Iterator<Item = usize> {
    let w = NEAR_IN_ORDER;
    let first = i.saturating_sub(w)..(i + w + 1).min(n);
    // Where the two windows meet, the second starts after the first.
    let second = (j.saturating_sub(w)).max(first.end)..(j + w + 1).min(n);
    first.chain(second).filter(move |&k| k != i && k != j)
}

/// What a run of the partner search keeps from one reading to the next:
/// its lists, reused, and the points found.
#[derive(Default)]
struct Search {
    /// The reading's partners.
    partners: Vec<u32>,
    /// The buckets of the sensor grid the last reading looked in.
    window: Option<(usize, usize, usize, usize)>,
    /// The runs of the sensor grid's entries after the last reading, in
    /// those buckets.
    spans: Vec<std::ops::Range<usize>>,
    /// Those entries that pass [`Sites::scan`].
    passed: Vec<u32>,
    /// The points found, in reading order.
    points: Vec<Point2>,
}

/// The kept TBF points, in reading order (pairs `(i, j)`, `i < j`, by `i`
/// then in the order the sensor grid lists `j`): every hypothesis of two
/// nearby readings inside both beams, crossing at the threshold angle or
/// more and confirmed by enough other readings (see the module docs).
/// Readings that are not well formed take no part.
pub fn points(readings: &[Reading], params: &TbfParams) -> Vec<Point2> {
    points_in_runs(readings, params).concat()
}

/// [`points`] as runs of readings give them, in order (joined only where
/// a caller needs one list: on the 1.05 M-echo floor the join took a
/// twentieth of a second on one thread).
fn points_in_runs(readings: &[Reading], params: &TbfParams) -> Vec<Vec<Point2>> {
    let tol = params.range_tolerance.abs();
    let indexed: Vec<Option<Indexed>> = readings
        .par_iter()
        .map_init(|| None, |last, r| index_reading(r, tol, last))
        .collect();
    let n = indexed.len();
    let extent = indexed
        .iter()
        .flatten()
        .map(|r| (r.max.x - r.min.x).max(r.max.y - r.min.y))
        .sum::<f64>();
    // Confirmations look up the readings whose boxes hold a hypothesis:
    // buckets of half the mean box.
    let count = indexed.iter().flatten().count().max(1);
    let boxes = |i: usize| indexed[i].map(|r| (r.min, r.max));
    let Some(buckets) = Buckets::build(n, boxes, extent / count as f64 / 2.0) else {
        return Vec::new();
    };
    // Beside each entry, what rules most of them out without reading the
    // reading (half of them pass the box test, a few the ring): worked
    // out once a reading, then copied to its entries.
    let ring_of: Vec<Ring> = indexed
        .par_iter()
        .map(|c| c.as_ref().map_or(Ring::ANY, |c| Ring::of(c, tol)))
        .collect();
    let rings: Vec<Ring> = buckets
        .items
        .par_iter()
        .map(|&k| ring_of[k as usize])
        .collect();
    drop(ring_of);
    // Partners are looked up by sensor position: all of them are within
    // `max_baseline`, and where the same places are measured again and
    // again most readings whose boxes overlap are from sensors farther
    // than that (a 29-pose-a-side floor: 4 % of the box candidates passed).
    let max_baseline = params.max_baseline;
    if max_baseline.is_nan() || max_baseline <= 0.0 {
        return Vec::new();
    }
    let sensors = |i: usize| indexed[i].map(|r| (r.reading.sensor, r.reading.sensor));
    let Some(near) = Buckets::build(n, sensors, max_baseline / 2.0) else {
        return Vec::new();
    };
    let sites = Sites::of(&near.items, &indexed);
    let tan_min = params.min_crossing_angle.max(0.0).tan();
    // Two circles cross at the same angle at both points, the angle
    // between the radii there, whose cosine is `(ra^2 + rb^2 - d^2) / (2
    // ra rb)`. A pair whose cosine is a millionth above the threshold's
    // (a few microradians below it in angle, a thousand times what the
    // rounding of the crossing points moves the radii), or that does not
    // cross, is dropped before the crossings are worked out: on the
    // 1.05 M-echo floor, 5 in 6 of the crossings. Only between the
    // angles where that bound is the test's.
    let cos_pre = if (1e-6..std::f64::consts::FRAC_PI_2 - 1e-6).contains(&params.min_crossing_angle)
    {
        params.min_crossing_angle.cos() + 1e-6
    } else {
        f64::INFINITY
    };
    let max_baseline2 = params.max_baseline * params.max_baseline;
    let confirmed = |p: &Point2, i: usize, j: usize| -> bool {
        let need = params.min_confirmations;
        if need == 0 {
            return true;
        }
        // First the readings next to the pair's in input order, the
        // neighbouring firings and poses (on the 1.05 M-echo floor they
        // hold the confirmations of 98.8 % of the hypotheses), then, if
        // they are not enough, the bucket from scratch. The same readings
        // are counted either way: a reading confirms by the rule alone,
        // and one that does is listed in the bucket of the point (its
        // box holds the point, see `confirms`).
        let mut count = 0;
        for k in near_in_order(i, j, n) {
            if indexed[k].as_ref().is_some_and(|c| confirms(c, p, tol)) {
                count += 1;
                if count >= need {
                    return true;
                }
            }
        }
        let x = buckets.cell(p.x, buckets.origin.x, buckets.nx);
        let y = buckets.cell(p.y, buckets.origin.y, buckets.ny);
        let mut count = 0;
        let at = buckets.span(x, y);
        for (&k, ring) in buckets.items[at.clone()].iter().zip(&rings[at]) {
            let k = k as usize;
            if k == i || k == j || !ring.may_hold(p) {
                continue;
            }
            if indexed[k].as_ref().is_some_and(|c| confirms(c, p, tol)) {
                count += 1;
                if count >= need {
                    return true;
                }
            }
        }
        false
    };
    // Each split of the readings appends to one list (a list per reading
    // was a million allocations, and joining them a tenth of a second on
    // one thread on the 1.05 M-echo floor); the splits are in order.
    let found: Vec<Vec<Point2>> = (0..n)
        .into_par_iter()
        .fold(Search::default, |mut search, i| {
            let Search {
                partners,
                window,
                spans,
                passed,
                points: out,
            } = &mut search;
            let Some(a) = &indexed[i] else {
                return search;
            };
            partners.clear();
            let reach = Vector2::new(max_baseline, max_baseline);
            let s = a.reading.sensor;
            let (x0, x1, y0, y1) = near.range(&(s - reach), &(s + reach));
            // Each reading is listed once, and the pairs are taken
            // from their first reading: those after `i`.
            if *window == Some((x0, x1, y0, y1)) {
                // The last reading's buckets (the same pose's other
                // firings, mostly): its runs start at or before this
                // one's, a step at most (the lists hold no readings
                // between the two but this one).
                for span in spans.iter_mut() {
                    while span.start < span.end && near.items[span.start] as usize <= i {
                        span.start += 1;
                    }
                }
            } else {
                spans.clear();
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let at = near.span(x, y);
                        let list = &near.items[at.clone()];
                        spans.push(at.start + list.partition_point(|&j| j as usize <= i)..at.end);
                    }
                }
                *window = Some((x0, x1, y0, y1));
            }
            let ra = &a.reading;
            let q = SiteQuery {
                bounds: f32_box(&a.min, &a.max),
                sensor: s,
                max2: max_baseline2,
                range: ra.range,
                cos_min: cos_pre,
            };
            // The partners whose circles may cross, in `partners`. First
            // the entries that pass the circles' test too, from the
            // sites: no more than the cap pass without it (every reading
            // on the 1.05 M-echo floor), so every partner is taken, and
            // only the readings of the pairs that may cross are read, one
            // in seven of the partners there.
            passed.clear();
            let passing = sites.scan::<true>(spans, &q, passed);
            let meets = |b: &Indexed| {
                a.min.x <= b.max.x && b.min.x <= a.max.x && a.min.y <= b.max.y && b.min.y <= a.max.y
            };
            // A reading whose cap may bite takes its stride over every
            // partner, as without the circles' test: scanned again so.
            let cap = params.max_partners.filter(|&k| k > 0 && passing > k);
            if cap.is_some() {
                passed.clear();
                sites.scan::<false>(spans, &q, passed);
            }
            for &e in passed.iter() {
                let j = near.items[e as usize];
                if indexed[j as usize].as_ref().is_some_and(meets) {
                    partners.push(j);
                }
            }
            if let Some(k) = cap {
                // Bounded work per reading: an even, deterministic
                // subsample of the partners, in input order, when there
                // are too many.
                let stride = if partners.len() > k {
                    partners.sort_unstable();
                    partners.len().div_ceil(k)
                } else {
                    1
                };
                let mut at = 0;
                partners.retain(|&j| {
                    let on_stride = at % stride == 0;
                    at += 1;
                    on_stride && {
                        let rb = &indexed[j as usize].as_ref().expect("a partner").reading;
                        circles_may_cross(ra.sensor, ra.range, rb.sensor, rb.range, cos_pre)
                    }
                });
            }
            for &j in partners.iter() {
                let ju = j as usize;
                let Some(b) = &indexed[ju] else { continue };
                let rb = &b.reading;
                let (pts, m) =
                    crate::geometry::circle_intersections(ra.sensor, ra.range, rb.sensor, rb.range);
                for p in &pts[..m] {
                    let (u, v) = (p - ra.sensor, p - rb.sensor);
                    let cross = (u.x * v.y - u.y * v.x).abs();
                    // The angle between the radii, folded into [0, 90]
                    // degrees like ATM's.
                    if cross < tan_min * u.dot(&v).abs() {
                        continue;
                    }
                    if ra.sees(&a.dir, a.cos_half, p)
                        && rb.sees(&b.dir, b.cos_half, p)
                        && confirmed(p, i, ju)
                    {
                        out.push(*p);
                    }
                }
            }
            search
        })
        .map(|search| search.points)
        .collect();
    found
}

/// The readings of the echoes that have one, in order (see
/// [`Reading::from_echo`]).
pub fn readings_of(echoes: &[Echo]) -> Vec<Reading> {
    echoes
        .iter()
        .filter_map(|e| Reading::from_echo(e).ok())
        .collect()
}

/// The TBF map: value 1 in the cell of each kept point.
pub fn map(readings: &[Reading], spec: &GridSpec, params: &TbfParams) -> BinaryMap {
    BinaryMap::of_points(
        *spec,
        points_in_runs(readings, params).into_iter().flatten(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::Firing;

    const BEAM: f64 = 0.218;

    /// A reading from `at` of the point `target`, aimed `off` radians away
    /// from it, with the range off by `noise` metres.
    fn reading_of(at: Point2, target: Point2, off: f64, noise: f64) -> Reading {
        let d = target - at;
        Reading {
            sensor: at,
            bearing: d.y.atan2(d.x) + off,
            half_beamwidth: BEAM,
            range: d.norm() + noise,
        }
    }

    fn exact(min_confirmations: usize) -> TbfParams {
        TbfParams {
            min_confirmations,
            ..TbfParams::default()
        }
    }

    /// The rules of the module docs, pair by pair and reading by reading,
    /// without an index: what [`points`] must find, in some order.
    fn brute_force(readings: &[Reading], params: &TbfParams) -> Vec<Point2> {
        let tol = params.range_tolerance.abs();
        let ix: Vec<Option<Indexed>> = readings
            .iter()
            .map(|r| index_reading(r, tol, &mut None))
            .collect();
        let tan_min = params.min_crossing_angle.tan();
        let mut out = Vec::new();
        for (i, a) in ix.iter().enumerate() {
            let Some(a) = a else { continue };
            // The partners: after `i`, boxes that meet, the baseline.
            let partners: Vec<usize> = (i + 1..ix.len())
                .filter(|&j| {
                    ix[j].as_ref().is_some_and(|b| {
                        let baseline2 = (b.reading.sensor - a.reading.sensor).norm_squared();
                        baseline2 > 0.0
                            && baseline2 <= params.max_baseline.powi(2)
                            && a.min.x <= b.max.x
                            && b.min.x <= a.max.x
                            && a.min.y <= b.max.y
                            && b.min.y <= a.max.y
                    })
                })
                .collect();
            let stride = match params.max_partners {
                Some(k) if k > 0 && partners.len() > k => partners.len().div_ceil(k),
                _ => 1,
            };
            for j in partners.into_iter().step_by(stride) {
                let b = ix[j].as_ref().unwrap();
                let (ra, rb) = (&a.reading, &b.reading);
                let (pts, m) =
                    crate::geometry::circle_intersections(ra.sensor, ra.range, rb.sensor, rb.range);
                for p in &pts[..m] {
                    let (u, v) = (p - ra.sensor, p - rb.sensor);
                    if (u.x * v.y - u.y * v.x).abs() < tan_min * u.dot(&v).abs()
                        || !ra.sees(&a.dir, a.cos_half, p)
                        || !rb.sees(&b.dir, b.cos_half, p)
                    {
                        continue;
                    }
                    let confirming = ix
                        .iter()
                        .enumerate()
                        .filter(|&(k, c)| {
                            k != i
                                && k != j
                                && c.as_ref().is_some_and(|c| {
                                    ((p - c.reading.sensor).norm() - c.reading.range).abs() <= tol
                                        && c.reading.sees(&c.dir, c.cos_half, p)
                                })
                        })
                        .count();
                    if confirming >= params.min_confirmations {
                        out.push(*p);
                    }
                }
            }
        }
        out
    }

    fn sorted_bits(points: &[Point2]) -> Vec<(u64, u64)> {
        let mut bits: Vec<_> = points
            .iter()
            .map(|p| (p.x.to_bits(), p.y.to_bits()))
            .collect();
        bits.sort_unstable();
        bits
    }

    #[test]
    fn a_ring_rules_out_only_points_the_distance_test_rejects() {
        // Sensors near and far from the origin (their f32 rounding from
        // micrometres to millimetres), points near both edges of the band.
        let mut rng = crate::test_rng::Lcg(41);
        let tol = DEFAULT_RANGE_TOLERANCE;
        let (mut inside, mut ruled_out) = (0, 0);
        for k in 0..4000 {
            let far = [1.0, 1e3, 1e5][k % 3];
            let sensor = Point2::new(far * (rng.unit() - 0.5), far * (rng.unit() - 0.5));
            let r = Reading {
                sensor,
                bearing: rng.unit() * 6.0,
                half_beamwidth: 0.2,
                range: 0.1 + 5.0 * rng.unit(),
            };
            let c = index_reading(&r, tol, &mut None).unwrap();
            let ring = Ring::of(&c, tol);
            for _ in 0..50 {
                let a = rng.unit() * std::f64::consts::TAU;
                // Within a micrometre of either edge, or anywhere nearby.
                let edge = if rng.unit() < 0.5 { tol } else { -tol };
                let d = match k % 2 {
                    0 => r.range + edge + 1e-6 * (rng.unit() - 0.5),
                    _ => r.range + 4.0 * tol * (rng.unit() - 0.5),
                };
                let p = sensor + Vector2::new(a.cos(), a.sin()) * d;
                let accepted = ((p - r.sensor).norm() - r.range).abs() <= tol;
                inside += usize::from(accepted);
                if !ring.may_hold(&p) {
                    assert!(!accepted, "reading {k}: {p:?} ruled out, at {d} m");
                    ruled_out += 1;
                }
            }
        }
        // Both kinds were met: the ring does rule points out.
        assert!(
            inside > 50_000 && ruled_out > 30_000,
            "{inside} {ruled_out}"
        );
    }

    #[test]
    fn the_indexed_search_finds_exactly_the_points_of_the_rules_pair_by_pair() {
        // Sensors scattered over 3 m x 3 m, a quarter of them aimed at one
        // of four posts (so there are points to confirm), the rest at
        // random; ranges noisy by up to 1 cm. Several baselines, so the
        // sensor grid's buckets are both smaller and larger than the boxes.
        let mut rng = crate::test_rng::Lcg(0x2545_f491_4f6c_dd1d);
        let mut next = move || rng.unit();
        let posts = [
            Point2::new(0.5, 0.5),
            Point2::new(2.5, 0.7),
            Point2::new(1.5, 2.5),
            Point2::new(1.4, 1.6),
        ];
        let readings: Vec<Reading> = (0..600)
            .map(|k| {
                let at = Point2::new(3.0 * next(), 3.0 * next());
                if k % 4 == 0 {
                    let post = posts[k / 4 % posts.len()];
                    reading_of(at, post, (next() - 0.5) * 0.3, (next() - 0.5) * 0.02)
                } else {
                    Reading {
                        sensor: at,
                        bearing: std::f64::consts::TAU * next(),
                        half_beamwidth: BEAM,
                        range: 0.1 + 1.5 * next(),
                    }
                }
            })
            .collect();
        let runs = [
            (0.5, 2, None),
            (0.25, 1, None),
            (2.0, 2, None),
            (5.0, 0, None),
            // Caps that bite (the partners' set and order decide which
            // are triangulated).
            (0.5, 1, Some(2)),
            (2.0, 1, Some(7)),
        ];
        for (max_baseline, min_confirmations, max_partners) in runs {
            let params = TbfParams {
                max_baseline,
                min_confirmations,
                max_partners,
                ..TbfParams::default()
            };
            let want = brute_force(&readings, &params);
            assert!(!want.is_empty(), "no points at all for {params:?}");
            if max_partners.is_some() {
                let all = TbfParams {
                    max_partners: None,
                    ..params
                };
                assert!(
                    brute_force(&readings, &all).len() > want.len(),
                    "{params:?}"
                );
            }
            assert_eq!(
                sorted_bits(&points(&readings, &params)),
                sorted_bits(&want),
                "{params:?}"
            );
        }
    }

    #[test]
    fn two_readings_of_one_point_from_two_poses_triangulate_to_it_within_a_cell() {
        // An edge at (0.437, 0.912), seen from two poses 0.2 m apart, each
        // beam aimed 5 degrees off it and each range 2 mm long.
        let edge = Point2::new(0.437, 0.912);
        let a = reading_of(Point2::new(0.3, 0.1), edge, 0.09, 0.002);
        let b = reading_of(Point2::new(0.5, 0.1), edge, -0.09, 0.002);
        let pts = points(&[a, b], &exact(0));
        assert_eq!(pts.len(), 1, "{pts:?}");
        assert!((pts[0] - edge).norm() < 0.01, "{:?}", pts[0]);
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 100, 100).unwrap();
        let m = map(&[a, b], &spec, &exact(0));
        assert_eq!(m.count_occupied(), 1);
        let (c, r) = spec.cell_of(&pts[0]).unwrap();
        let (ce, re) = spec.cell_of(&edge).unwrap();
        assert!(c.abs_diff(ce) <= 1 && r.abs_diff(re) <= 1);
    }

    #[test]
    fn a_reading_with_no_confirming_partner_leaves_no_point() {
        let edge = Point2::new(0.0, 1.0);
        let a = reading_of(Point2::new(-0.1, 0.0), edge, 0.0, 0.0);
        let b = reading_of(Point2::new(0.1, 0.0), edge, 0.0, 0.0);
        // A lone reading: nothing to triangulate with, whatever the votes.
        assert!(points(&[a], &exact(0)).is_empty());
        // Two readings triangulate, but the default needs two more.
        assert_eq!(points(&[a, b], &exact(0)).len(), 1);
        assert!(points(&[a, b], &TbfParams::default()).is_empty());
        // One confirming reading is one too few; a second one keeps it.
        let c = reading_of(Point2::new(0.0, 0.0), edge, 0.0, 0.004);
        assert!(points(&[a, b, c], &TbfParams::default()).is_empty());
        let d = reading_of(Point2::new(0.15, 0.02), edge, 0.1, -0.003);
        let kept = points(&[a, b, c, d], &TbfParams::default());
        assert!(!kept.is_empty());
        // Pairs with the noisy confirmers triangulate too, a few mm off.
        assert!(kept.iter().all(|p| (p - edge).norm() < 0.02), "{kept:?}");
        // A reading beyond the range tolerance does not confirm.
        let far = reading_of(Point2::new(0.15, 0.02), edge, 0.1, 0.02);
        assert!(points(&[a, b, c, far], &TbfParams::default()).is_empty());
    }

    #[test]
    fn intersections_outside_a_beam_or_too_far_apart_are_not_hypotheses() {
        let edge = Point2::new(0.0, 1.0);
        let a = reading_of(Point2::new(-0.1, 0.0), edge, 0.0, 0.0);
        // b's beam points 20 degrees away: the crossing is outside it.
        let b = reading_of(Point2::new(0.1, 0.0), edge, 0.35, 0.0);
        assert!(points(&[a, b], &exact(0)).is_empty());
        // Sensors 0.6 m apart: beyond the default baseline.
        let a = reading_of(Point2::new(-0.3, 0.0), edge, 0.0, 0.0);
        let b = reading_of(Point2::new(0.3, 0.0), edge, 0.0, 0.0);
        assert!(points(&[a, b], &exact(0)).is_empty());
        let wide = TbfParams {
            max_baseline: 1.0,
            ..exact(0)
        };
        assert_eq!(points(&[a, b], &wide).len(), 1);
        // Near-tangent circles (2 cm apart at 1 m: about 1 degree).
        let a = reading_of(Point2::new(-0.01, 0.0), edge, 0.0, 0.0);
        let b = reading_of(Point2::new(0.01, 0.0), edge, 0.0, 0.0);
        assert!(points(&[a, b], &exact(0)).is_empty());
    }

    #[test]
    fn crosstalk_readings_measure_from_the_pair_centre_to_the_ellipse() {
        let centre = Point2::new(1.0, 2.0);
        let e = Echo::from_pair(centre, 0.0, 0.09, BEAM, Firing::Ba, 1.0).unwrap();
        let r = Reading::from_echo(&e).unwrap();
        assert!((r.sensor - centre).norm() < 1e-12);
        assert!((r.range - (0.25_f64 - 0.045 * 0.045).sqrt()).abs() < 1e-12);
        let mono = Echo::monostatic(centre, 0.0, BEAM, 0.5).unwrap();
        assert_eq!(Reading::from_echo(&mono).unwrap().range, 0.5);
        let mut bad = e;
        bad.path_length = 0.05;
        assert!(Reading::from_echo(&bad).is_err());
        assert_eq!(readings_of(&[e, bad, mono]).len(), 2);
    }

    #[test]
    fn the_readings_near_in_order_are_each_reading_within_reach_of_the_pair_once() {
        let mut rng = crate::test_rng::Lcg(7);
        for _ in 0..2000 {
            let n = 1 + (rng.unit() * 40.0) as usize;
            let i = (rng.unit() * n as f64) as usize % n;
            let j = (i + (rng.unit() * 12.0) as usize).min(n - 1);
            if j == i {
                continue;
            }
            let got: Vec<usize> = near_in_order(i, j, n).collect();
            let want: Vec<usize> = (0..n)
                .filter(|&k| k != i && k != j)
                .filter(|&k| k.abs_diff(i) <= NEAR_IN_ORDER || k.abs_diff(j) <= NEAR_IN_ORDER)
                .collect();
            assert_eq!(got, want, "i {i} j {j} n {n}");
        }
    }

    #[test]
    fn readings_in_a_robots_order_give_the_rules_points_whoever_confirms_them() {
        // Two passes along a wall at y = 1 with a post at (0.9, 0.55) in
        // front of it, three sensors a pose aimed left, ahead and right,
        // readings in the order they are taken, ranges noisy by up to
        // 1 cm: the neighbours in order confirm most hypotheses, the
        // bucket the rest. Angles down to where the pairs' prefilter is
        // off, and confirmations from those a window holds to more.
        let mut rng = crate::test_rng::Lcg(23);
        let post = Point2::new(0.9, 0.55);
        let mut readings = Vec::new();
        for pass in 0..2 {
            for k in 0..90 {
                let at = Point2::new(0.02 * k as f64 + 0.007 * pass as f64, 0.1 * pass as f64);
                for aim in [-0.4_f64, 0.0, 0.4] {
                    let bearing = std::f64::consts::FRAC_PI_2 + aim;
                    let to_post = post - at;
                    let range = if (to_post.y.atan2(to_post.x) - bearing).abs() < BEAM {
                        to_post.norm()
                    } else {
                        (1.0 - at.y) / bearing.sin().max(0.5)
                    };
                    readings.push(Reading {
                        sensor: at,
                        bearing,
                        half_beamwidth: BEAM,
                        range: range + 0.02 * (rng.unit() - 0.5),
                    });
                }
            }
        }
        for (angle_deg, min_confirmations) in
            [(10.0, 2), (10.0, 1), (3.0, 5), (30.0, 12), (1e-7, 2)]
        {
            let params = TbfParams {
                min_crossing_angle: f64::to_radians(angle_deg),
                min_confirmations,
                max_partners: None,
                ..TbfParams::default()
            };
            let want = brute_force(&readings, &params);
            assert!(want.len() > 50, "{} points for {params:?}", want.len());
            assert_eq!(
                sorted_bits(&points(&readings, &params)),
                sorted_bits(&want),
                "{params:?}"
            );
        }
    }

    /// The box of all the arc's samples, as `index_reading` once built
    /// it: the reference for the samples it now picks.
    fn box_of_all_samples(r: &Reading) -> (Point2, Point2) {
        let half = r.half_beamwidth.min(std::f64::consts::PI);
        let dt = 2.0 * half / BOX_SAMPLES as f64;
        let at = |t: f64| r.sensor + Vector2::new(t.cos(), t.sin()) * r.range;
        let mut min = at(r.bearing - half);
        let mut max = min;
        for k in 1..=BOX_SAMPLES {
            let p = at(r.bearing - half + dt * k as f64);
            min = Point2::new(min.x.min(p.x), min.y.min(p.y));
            max = Point2::new(max.x.max(p.x), max.y.max(p.y));
        }
        (min, max)
    }

    #[test]
    fn the_box_from_the_samples_beside_the_turns_is_the_box_from_all_samples() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let mut rng = crate::test_rng::Lcg(8);
        let (mut fast, mut cases) = (0, 0);
        let mut check = |r: Reading| {
            let tol = DEFAULT_RANGE_TOLERANCE;
            let c = index_reading(&r, tol, &mut None).unwrap();
            let (min, max) = box_of_all_samples(&r);
            let half = r.half_beamwidth.min(PI);
            let pad =
                r.range * (1.0 - (half / BOX_SAMPLES as f64).cos()) + tol + 1e-9 * (1.0 + r.range);
            let want = [min.x - pad, min.y - pad, max.x + pad, max.y + pad];
            let got = [c.min.x, c.min.y, c.max.x, c.max.y];
            assert_eq!(want.map(f64::to_bits), got.map(f64::to_bits), "{r:?}");
            assert_eq!(c.cos_half.to_bits(), half.cos().to_bits());
            cases += 1;
            fast += usize::from(box_samples(r.bearing - half, 2.0 * half / 16.0).is_some());
        };
        for k in 0..200_000 {
            let half = match k % 4 {
                0 => 0.218,
                1 => 1e-4 * (1.0 + 40.0 * rng.unit()),
                _ => 3.5 * rng.unit() + 1e-6,
            };
            let dt = 2.0 * half.min(PI) / BOX_SAMPLES as f64;
            let bearing = match k % 5 {
                // A turn on an end, on a sample, or a hair beside one.
                0 => FRAC_PI_2 * (k % 16) as f64 - 4.0 * PI + half,
                1 => FRAC_PI_2 * (k % 16) as f64 - 4.0 * PI + half - dt * (k % 17) as f64,
                2 => {
                    let off = (rng.unit() - 0.5) * 1e-12;
                    FRAC_PI_2 * (k % 16) as f64 - 4.0 * PI + half - dt * (k % 17) as f64 + off
                }
                3 => (rng.unit() - 0.5) * 2e3,
                _ => (rng.unit() - 0.5) * 40.0,
            };
            let far = [1.0, 1e3][k % 2];
            check(Reading {
                sensor: Point2::new(far * (rng.unit() - 0.5), far * (rng.unit() - 0.5)),
                bearing,
                half_beamwidth: half,
                range: [1e-3, 0.5, 8.0, 1e3][k % 4] * (0.5 + rng.unit()),
            });
        }
        // Nearly all of them take the short way.
        assert!(fast * 10 > cases * 8, "{fast} of {cases}");
    }

    #[test]
    fn the_sites_scan_in_avx_keeps_the_entries_the_plain_test_keeps() {
        // Readings around a query, some not well formed (never listed, but
        // their sites must pass nothing), baselines on the threshold, boxes
        // touching the query's.
        let mut rng = crate::test_rng::Lcg(77);
        let mut readings: Vec<Reading> = (0..3000)
            .map(|_| Reading {
                sensor: Point2::new(rng.unit() - 0.5, rng.unit() - 0.5),
                bearing: rng.unit() * std::f64::consts::TAU,
                half_beamwidth: BEAM,
                range: 0.05 + rng.unit(),
            })
            .collect();
        readings[5].range = f64::NAN;
        readings[6].half_beamwidth = -1.0;
        let tol = DEFAULT_RANGE_TOLERANCE;
        let indexed: Vec<Option<Indexed>> = readings
            .iter()
            .map(|r| index_reading(r, tol, &mut None))
            .collect();
        let items: Vec<u32> = (0..readings.len() as u32).collect();
        let sites = Sites::of(&items, &indexed);
        let (mut passed, mut kept, mut tested, mut on_edge) = (0, 0, 0, 0);
        for (q, a) in indexed.iter().enumerate().take(200) {
            let Some(a) = a else { continue };
            let mut query = SiteQuery {
                bounds: f32_box(&a.min, &a.max),
                sensor: a.reading.sensor,
                max2: 0.16,
                range: a.reading.range,
                cos_min: 10f64.to_radians().cos() + 1e-6,
            };
            let e = 100 + q;
            let site = Point2::new(sites.x[e], sites.y[e]);
            match q % 4 {
                // A baseline exactly at the threshold, a box edge exactly
                // on another's.
                0 => {
                    query.max2 = (site - query.sensor).norm_squared();
                    query.bounds[0] = sites.max_x[e];
                }
                // A pair's crossing cosine as the threshold: its test
                // on the edge, either way by a rounding.
                1 => {
                    // Of an entry that passes the rest.
                    let e = (0..items.len())
                        .find(|&e| sites.passing_plain::<false>(e, &query).0 & 1 == 1)
                        .expect("an entry near the query");
                    let site = Point2::new(sites.x[e], sites.y[e]);
                    let (gap, scale) = crate::geometry::circles_gap(
                        query.sensor,
                        query.range,
                        site,
                        sites.range[e],
                    );
                    query.cos_min = gap / scale;
                    on_edge += usize::from(gap == scale * query.cos_min);
                }
                2 => query.cos_min = f64::INFINITY,
                _ => {}
            }
            for at in 0..items.len() {
                let plain = sites.passing_plain::<true>(at, &query);
                let all = sites.passing_plain::<false>(at, &query);
                assert_eq!(all.0, plain.0);
                assert_eq!(all.1, all.0, "without the circles, all that pass are kept");
                assert_eq!(plain.1 & !plain.0, 0, "only entries that pass are kept");
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx") {
                    // SAFETY: the CPU has AVX, checked just above.
                    let avx = unsafe { sites.passing_avx::<true>(at, &query) };
                    assert_eq!(avx, plain, "query {q}, entries from {at}");
                    // SAFETY: as above.
                    let avx = unsafe { sites.passing_avx::<false>(at, &query) };
                    assert_eq!(avx, all, "query {q}, entries from {at}");
                }
                passed += plain.0 & 1;
                kept += plain.1 & 1;
                tested += 1;
            }
            // The scan over runs keeps what the lanes keep, in order, and
            // counts what passes.
            let spans = [0..7, 9..9, 20..300, 2990..3000];
            let entries = || spans.iter().flat_map(|r| r.clone());
            let mut got = Vec::new();
            let count = sites.scan::<true>(&spans, &query, &mut got);
            let want: Vec<u32> = entries()
                .filter(|&e| sites.passing_plain::<true>(e, &query).1 & 1 == 1)
                .map(|e| e as u32)
                .collect();
            assert_eq!(got, want, "query {q}");
            let want = entries()
                .filter(|&e| sites.passing_plain::<true>(e, &query).0 & 1 == 1)
                .count();
            assert_eq!(count, want, "query {q}");
            got.clear();
            assert_eq!(sites.scan::<false>(&spans, &query, &mut got), count);
            assert_eq!(got.len(), count);
        }
        assert!(
            kept > 0 && kept < passed && passed < tested / 4,
            "{kept} kept, {passed} passed of {tested}"
        );
        assert!(
            on_edge > 10,
            "{on_edge} thresholds exactly on a pair's cosine"
        );
        for e in [5, 6] {
            let query = SiteQuery {
                bounds: [-9.0, -9.0, 9.0, 9.0],
                sensor: Point2::new(0.0, 0.0),
                max2: 9.0,
                range: 1.0,
                cos_min: f64::INFINITY,
            };
            assert_eq!(sites.passing_plain::<false>(e, &query).0 & 1, 0);
        }
    }

    #[test]
    fn a_wall_seen_by_a_row_of_poses_gives_points_on_it_the_same_with_one_and_two_threads() {
        // Poses every 2 cm along y = 0 looking up at a wall at y = 0.6.
        let readings: Vec<Reading> = (0..60)
            .map(|k| Reading {
                sensor: Point2::new(0.02 * k as f64, 0.0),
                bearing: std::f64::consts::FRAC_PI_2,
                half_beamwidth: BEAM,
                range: 0.6 + 0.001 * ((k * 7) % 3) as f64,
            })
            .collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| points(&readings, &TbfParams::default()))
        };
        let one = run(1);
        assert!(one.len() > 20, "{}", one.len());
        assert!(one.iter().all(|p| (p.y - 0.6).abs() < 0.015), "{one:?}");
        assert_eq!(one, run(2));
        let mut bad = readings.clone();
        bad[3].range = f64::NAN;
        bad[4].half_beamwidth = -1.0;
        let _ = points(&bad, &TbfParams::default());
        assert!(points(&[], &TbfParams::default()).is_empty());
    }
}
