//! The sensor: a Polaroid 6500 pair against line segments, with exact
//! specular geometry, Appendix A amplitudes, and simple thresholding of the
//! noisy received signal (`pulser`).
//!
//! Follows thesis chapter 2 (sections 2.1-2.3) and Appendix A, and the MATLAB
//! `sonarPut5`, `sonarPut5_d`, `pulser`, `isPerp2` and `doesSee`, with
//! these choices where they are vague or slip:
//!
//! - **Pair geometry.** Transducer a is at `centre + (sep/2)(-sin b, cos b)`,
//!   b at `centre - (sep/2)(-sin b, cos b)` (`sonarPut5`'s `x_son1`,
//!   `y_son1` with the pixel frame's y flipped), both looking along the pair
//!   bearing `b`. The code's `fix` to whole pixels is not copied.
//! - **Geometry is exact**, against segments, not pixel stepping. A
//!   monostatic echo (aa, bb) needs normal incidence: the foot of the
//!   perpendicular from the transducer to a segment's line lies on the
//!   segment, its direction is within `+-half_beamwidth` of the line of sight,
//!   and nothing occludes it ([`monostatic_reflection`]). A bistatic echo (ab,
//!   ba) needs equal angles of incidence and reflection: mirror the receiver
//!   across the segment's line; the line from the transmitter to the image
//!   meets the segment at the reflection point, which must lie on the segment
//!   and in the transmitter's beam; neither leg may be occluded
//!   ([`bistatic_reflection`]). Only the transmitter's beam is a hard limit
//!   (as in `sonarPut5`, whose rays come from the transmitter); the
//!   receiver's angle enters the amplitude. r_bb is measured from transducer
//!   b (the code's slip measures it from a).
//! - **Corners.** A concave right-angle corner is a retro-reflector: a ray
//!   into it returns after one reflection off each wall. The thesis discusses
//!   these corner echoes, but the sign slip in `isPerp2`/`doesSee` removes
//!   them from its simulations. Here they are modelled
//!   ([`corner_reflection`]): the path is the straight line from the
//!   transmitter to the receiver's image under both reflections (its point
//!   reflection through the vertex), so for a monostatic firing it is twice
//!   the distance to the vertex; both reflection points must lie on the walls,
//!   the first one in the transmitter's beam, and no leg may be occluded.
//!   Convex corners (edges) give no echo: diffraction is not modelled, and
//!   neither are higher-order reflections other than the corner's.
//! - **Rays.** The thesis decides "in the beam" with rays every `ray_step`;
//!   here the beam test is exact (`|theta| <= half_beamwidth`). Rays are used
//!   only by the planners' noise-free range, [`planner_range`].
//! - **Amplitude** (Appendix A, eq. 2.3-2.5): monostatic
//!   `A_max (r_min / r) exp(-theta^2 / (2 sigma_T^2))`, bistatic (and corner)
//!   `A_max (2 r_min / (r1 + r2)) exp(-(theta1^2 + theta2^2) / (2 sigma_T^2))`,
//!   `sigma_T = theta_0 / 2`. The monostatic formula has `theta^2` once, as
//!   printed (not `2 theta^2`, which the bistatic formula would give for
//!   `theta1 = theta2`). Ranges below r_min (the near field, where the formulas
//!   do not hold) are clamped to r_min.
//! - **Signal and thresholding.** Every candidate reflection of a firing
//!   contributes `A exp(-(t - t0 - t_d)^2 / (2 sigma^2)) sin(2 pi f0 (t - t0))`
//!   over `pulse_samples` samples after its true time of flight `t0`
//!   (overlapping echoes add), sampled at `t_n = n * sample_period`,
//!   `n = 1 ..= record_length / sample_period`, with white Gaussian noise of
//!   `noise_std`. The first sample above `threshold` is the detection, and the
//!   path is `c * t_n` (range `c t_n / 2` for monostatic firings). Because the
//!   exact `t0` is used (the code's `fix` to whole microseconds is not), there
//!   is no signal before the true time of flight, so the path is biased long
//!   by a few millimetres and never short, except through a false alarm.
//!   Ranges beyond the record are missed, as are echoes too weak to cross the
//!   threshold. Bistatic detections whose path is not longer than the
//!   transducer separation are discarded, as `sonarPut5` discards paths under
//!   9 cm (they cannot define an ellipse).
//! - **Speed without changing the distribution.** Noise-only samples cross
//!   the threshold independently with `p = P(N > threshold)`, so the index of
//!   the first noise-only crossing is geometric: it is drawn from one uniform
//!   by the inverse CDF, and noise is drawn only for the samples inside echo
//!   windows, in time order, until the first crossing.
//! - **Determinism.** Each firing has its own ChaCha8 stream: key from the
//!   seed, stream `4 * pose.id + firing index`. Results do not depend on the
//!   number of threads; [`fire_all`] runs poses in parallel with rayon and
//!   returns echoes in pose order, then firing order aa, ab, ba, bb.
//!
//! ```
//! use arcmap_core::{Firing, PairPose, Point2, SensorParams};
//! use arcmap_sim::{rooms::room, sonar};
//! let world = room(1);
//! let sensor = SensorParams::default();
//! // The pair 60 cm from the left wall, facing it.
//! let pose = PairPose { id: 0, position: Point2::new(0.63, 1.0), bearing: std::f64::consts::PI, time: 0.0 };
//! let echoes = sonar::fire_all(&world, &sensor, &[pose], 1);
//! assert_eq!(echoes.len(), 4);
//! let aa = echoes.iter().find(|e| e.firing == Firing::Aa).unwrap();
//! // Biased long by a few millimetres, never short.
//! assert!(aa.range() > 0.60 && aa.range() < 0.61);
//! ```

use crate::segment_index::SegmentIndex;
use crate::SimError;
use arcmap_core::geometry::wrap_angle;
use arcmap_core::{Echo, Firing, PairPose, Point2, Segment, SensorParams, Vector2, World};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

/// Relative tolerance on leg parameters for occlusion: a leg may touch other
/// segments at its own ends (e.g. a reflection point at a wall junction).
const LEG_EPS: f64 = 1e-9;
/// Tolerance for "lies on the segment" and for shared corner vertices, metres.
const ON_EPS: f64 = 1e-9;
/// Upper limit on `pulse_samples` (samples modelled per echo window).
pub const MAX_PULSE_SAMPLES: u32 = 1 << 20;
/// Upper limit on the number of rays per side of the beam in
/// [`planner_range`].
pub const MAX_RAYS_PER_SIDE: f64 = 1e5;

/// One candidate specular reflection of one firing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflection {
    /// Transmitter -> reflector(s) -> receiver path length, metres.
    pub path_length: f64,
    /// Peak amplitude of the echo (Appendix A), before the envelope.
    pub amplitude: f64,
    /// The (first) reflection point, metres.
    pub point: Point2,
    /// The second reflection point of a corner echo; equal to `point` for
    /// single reflections.
    pub second_point: Point2,
    /// Angle of the outgoing ray off the transmitter's line of sight, radians.
    pub transmit_angle: f64,
    /// Angle of the incoming ray off the receiver's line of sight, radians.
    pub receive_angle: f64,
}

/// A right-angle junction of two segments (a candidate corner reflector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// The shared vertex, metres.
    pub vertex: Point2,
    /// Indices of the two segments (the arms) in the world's segment list.
    pub arms: [usize; 2],
    /// Unit vectors along the arms, pointing away from the vertex.
    pub dirs: [Vector2; 2],
    /// Lengths of the arms, metres.
    pub lengths: [f64; 2],
}

/// Positions of transducers a and b of a pair centred at `centre` with line
/// of sight `bearing` (radians) and centre-to-centre `separation` (metres):
/// a is on the left of the line of sight, b on the right. The pair geometry
/// lives in core ([`arcmap_core::echo::pair_transducers`]) so that a robot
/// building echoes from raw readings uses the same.
pub fn transducers(centre: &Point2, bearing: f64, separation: f64) -> (Point2, Point2) {
    arcmap_core::echo::pair_transducers(centre, bearing, separation)
}

/// Appendix A's monostatic peak amplitude at range `range` (metres) and
/// angle `theta` off the line of sight (radians).
pub fn monostatic_amplitude(sensor: &SensorParams, range: f64, theta: f64) -> f64 {
    let sigma_t = sensor.half_beamwidth / 2.0;
    sensor.amplitude * sensor.r_min / range.max(sensor.r_min)
        * (-(theta * theta) / (2.0 * sigma_t * sigma_t)).exp()
}

/// Appendix A's bistatic peak amplitude for legs `r1`, `r2` (metres) and
/// angles `theta1`, `theta2` off the transmitter's and the receiver's line of
/// sight (radians).
pub fn bistatic_amplitude(
    sensor: &SensorParams,
    r1: f64,
    r2: f64,
    theta1: f64,
    theta2: f64,
) -> f64 {
    let sigma_t = sensor.half_beamwidth / 2.0;
    sensor.amplitude * 2.0 * sensor.r_min / (r1 + r2).max(2.0 * sensor.r_min)
        * (-(theta1 * theta1 + theta2 * theta2) / (2.0 * sigma_t * sigma_t)).exp()
}

fn cross(a: &Vector2, b: &Vector2) -> f64 {
    a.x * b.y - a.y * b.x
}

fn angle_off(v: &Vector2, bearing: f64) -> f64 {
    wrap_angle(v.y.atan2(v.x) - bearing)
}

/// Where occlusion tests look for blocking segments: all of them, or the
/// candidates a [`SegmentIndex`] finds along the leg. Both give the same
/// answers; the index only skips segments that cannot block.
#[derive(Debug, Clone, Copy)]
pub enum Lookup<'a> {
    /// Every segment of the world.
    All,
    /// The segments registered in the cells the leg crosses.
    Index(&'a SegmentIndex),
}

/// Whether the leg from `p` to `q` crosses any segment other than those
/// whose indices are in `skip`. Touching a segment at the leg's own ends does
/// not count; passing through another segment's end point does.
pub fn occluded(segments: &[Segment], p: &Point2, q: &Point2, skip: [usize; 2]) -> bool {
    occluded_in(segments, Lookup::All, p, q, skip)
}

/// [`occluded`], looking up candidate segments with `lookup`.
pub fn occluded_in(
    segments: &[Segment],
    lookup: Lookup<'_>,
    p: &Point2,
    q: &Point2,
    skip: [usize; 2],
) -> bool {
    let d = q - p;
    let dn = d.norm();
    if dn == 0.0 {
        return false;
    }
    let blocks = |i: usize| {
        if i == skip[0] || i == skip[1] {
            return false;
        }
        let s = &segments[i];
        let e = s.b - s.a;
        let denom = cross(&d, &e);
        if denom.abs() <= 1e-15 * dn * e.norm() {
            return false; // parallel: a grazing leg is not blocked
        }
        let w = s.a - p;
        let t = cross(&w, &e) / denom;
        let u = cross(&w, &d) / denom;
        t > LEG_EPS && t < 1.0 - LEG_EPS && (-ON_EPS..=1.0 + ON_EPS).contains(&u)
    };
    match lookup {
        Lookup::All => (0..segments.len()).any(blocks),
        Lookup::Index(index) => index.any_along(p, q, |i| blocks(i as usize)),
    }
}

/// The monostatic (normal-incidence) echo of the transducer at `transducer`,
/// looking along `bearing`, off segment `k`: the foot of the perpendicular
/// must lie on the segment, within the beam, unoccluded. Path = twice the
/// perpendicular distance.
pub fn monostatic_reflection(
    segments: &[Segment],
    k: usize,
    transducer: &Point2,
    bearing: f64,
    sensor: &SensorParams,
) -> Option<Reflection> {
    monostatic_in(segments, Lookup::All, k, transducer, bearing, sensor)
}

fn monostatic_in(
    segments: &[Segment],
    lookup: Lookup<'_>,
    k: usize,
    transducer: &Point2,
    bearing: f64,
    sensor: &SensorParams,
) -> Option<Reflection> {
    let s = segments.get(k)?;
    let e = s.b - s.a;
    let len2 = e.norm_squared();
    if len2 == 0.0 {
        return None;
    }
    let t = (transducer - s.a).dot(&e) / len2;
    if !(0.0..=1.0).contains(&t) {
        return None;
    }
    let foot = s.a + e * t;
    let v = foot - transducer;
    let r = v.norm();
    if r == 0.0 {
        return None;
    }
    let theta = angle_off(&v, bearing);
    if theta.abs() > sensor.half_beamwidth
        || occluded_in(segments, lookup, transducer, &foot, [k, k])
    {
        return None;
    }
    Some(Reflection {
        path_length: 2.0 * r,
        amplitude: monostatic_amplitude(sensor, r, theta),
        point: foot,
        second_point: foot,
        transmit_angle: theta,
        receive_angle: theta,
    })
}

/// The bistatic (specular) echo from `transmitter` to `receiver`, both
/// looking along `bearing`, off segment `k`, by the mirror construction: the
/// receiver is mirrored across the segment's line and the line from the
/// transmitter to the image meets the segment at the reflection point. Both
/// transducers must be strictly on the same side of the line; the point must
/// lie on the segment and in the transmitter's beam; neither leg may be
/// occluded.
pub fn bistatic_reflection(
    segments: &[Segment],
    k: usize,
    transmitter: &Point2,
    receiver: &Point2,
    bearing: f64,
    sensor: &SensorParams,
) -> Option<Reflection> {
    bistatic_in(
        segments,
        Lookup::All,
        k,
        transmitter,
        receiver,
        bearing,
        sensor,
    )
}

fn bistatic_in(
    segments: &[Segment],
    lookup: Lookup<'_>,
    k: usize,
    transmitter: &Point2,
    receiver: &Point2,
    bearing: f64,
    sensor: &SensorParams,
) -> Option<Reflection> {
    let s = segments.get(k)?;
    let e = s.b - s.a;
    let len = e.norm();
    if len == 0.0 {
        return None;
    }
    let u = e / len;
    let n = Vector2::new(-u.y, u.x);
    let dt = (transmitter - s.a).dot(&n);
    let dr = (receiver - s.a).dot(&n);
    if dt * dr <= 0.0 {
        return None;
    }
    let image = receiver - n * (2.0 * dr);
    let point = transmitter + (image - transmitter) * (dt / (dt + dr));
    let along = (point - s.a).dot(&u);
    if !(-ON_EPS..=len + ON_EPS).contains(&along) {
        return None;
    }
    let v1 = point - transmitter;
    let v2 = point - receiver;
    let theta1 = angle_off(&v1, bearing);
    if theta1.abs() > sensor.half_beamwidth {
        return None;
    }
    let theta2 = angle_off(&v2, bearing);
    if occluded_in(segments, lookup, transmitter, &point, [k, k])
        || occluded_in(segments, lookup, &point, receiver, [k, k])
    {
        return None;
    }
    let (r1, r2) = (v1.norm(), v2.norm());
    Some(Reflection {
        path_length: r1 + r2,
        amplitude: bistatic_amplitude(sensor, r1, r2, theta1, theta2),
        point,
        second_point: point,
        transmit_angle: theta1,
        receive_angle: theta2,
    })
}

/// The right-angle junctions of `segments`: pairs of segments that share an
/// end point (within 1e-9 m) and are perpendicular there. Whether a junction
/// acts as a concave corner depends on the observer (see
/// [`corner_reflection`]). Ordered by the first arm, then the second, then
/// which ends meet (a-a, a-b, b-a, b-b).
///
/// End points are hashed to cells a micrometre wide and only end points in
/// neighbouring cells are compared, so the cost grows with the number of
/// segments, not its square (a world of 1,000 furniture segments took
/// seconds with the pairwise comparison).
pub fn right_angle_corners(segments: &[Segment]) -> Vec<Corner> {
    const CELL: f64 = 1e-6; // much wider than ON_EPS: a match is in a neighbouring cell
    let key = |p: &Point2| ((p.x / CELL).floor() as i64, (p.y / CELL).floor() as i64);
    // End point `2 i + e` is segment i's a (e = 0) or b (e = 1). Non-finite
    // end points never make a corner (their directions are NaN), so they
    // are left out.
    let end = |k: usize| {
        let s = &segments[k / 2];
        if k.is_multiple_of(2) {
            (s.a, s.b)
        } else {
            (s.b, s.a)
        }
    };
    let mut cells: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for k in 0..2 * segments.len() {
        let (v, _) = end(k);
        if v.x.is_finite() && v.y.is_finite() {
            cells.entry(key(&v)).or_default().push(k);
        }
    }
    let mut pairs = Vec::new();
    for (&(cx, cy), here) in &cells {
        for dx in -1..=1 {
            for dy in -1..=1 {
                let Some(there) = cells.get(&(cx.saturating_add(dx), cy.saturating_add(dy))) else {
                    continue;
                };
                for &ki in here {
                    pairs.extend(
                        there
                            .iter()
                            .filter(|&&kj| kj / 2 > ki / 2)
                            .map(|&kj| (ki, kj)),
                    );
                }
            }
        }
    }
    // The pairwise loops' order: by segments (i, j), then ends of i, then of
    // j; end point numbers sort that way. Saturated keys may meet twice.
    pairs.sort_unstable_by_key(|&(ki, kj)| (ki / 2, kj / 2, ki % 2, kj % 2));
    pairs.dedup();
    let mut out = Vec::new();
    for (ki, kj) in pairs {
        let ((vi, oi), (vj, oj)) = (end(ki), end(kj));
        if (vi - vj).norm() > ON_EPS {
            continue;
        }
        let (li, lj) = ((oi - vi).norm(), (oj - vj).norm());
        if li == 0.0 || lj == 0.0 {
            continue;
        }
        let (di, dj) = ((oi - vi) / li, (oj - vj) / lj);
        if di.dot(&dj).abs() < 1e-9 {
            out.push(Corner {
                vertex: vi,
                arms: [ki / 2, kj / 2],
                dirs: [di, dj],
                lengths: [li, lj],
            });
        }
    }
    out
}

/// The corner (retro-reflector) echo of a right-angle corner: one reflection
/// off each arm. Transmitter and receiver must both lie strictly inside the
/// corner's wedge (where it is concave). Unfolding both reflections, the path
/// is the straight line from the transmitter to the receiver's point
/// reflection through the vertex; the reflection points are where that line
/// crosses the arms' lines (folded back), and must lie on the arms. The first
/// point must be in the transmitter's beam; no leg may be occluded by other
/// segments. For a monostatic firing both points are the vertex and the path
/// is twice the distance to it.
pub fn corner_reflection(
    segments: &[Segment],
    corner: &Corner,
    transmitter: &Point2,
    receiver: &Point2,
    bearing: f64,
    sensor: &SensorParams,
) -> Option<Reflection> {
    corner_in(
        segments,
        Lookup::All,
        corner,
        transmitter,
        receiver,
        bearing,
        sensor,
    )
}

fn corner_in(
    segments: &[Segment],
    lookup: Lookup<'_>,
    corner: &Corner,
    transmitter: &Point2,
    receiver: &Point2,
    bearing: f64,
    sensor: &SensorParams,
) -> Option<Reflection> {
    let v = corner.vertex;
    let [da, db] = corner.dirs;
    // Coordinates in the corner's (arm A, arm B) frame.
    let (ta, tb) = ((transmitter - v).dot(&da), (transmitter - v).dot(&db));
    let (ra, rb) = ((receiver - v).dot(&da), (receiver - v).dot(&db));
    if ta <= 0.0 || tb <= 0.0 || ra <= 0.0 || rb <= 0.0 {
        return None;
    }
    let image = Point2::new(2.0 * v.x - receiver.x, 2.0 * v.y - receiver.y);
    let dir = image - transmitter;
    // Parameters where the unfolded line crosses arm A's line (b = 0) and arm
    // B's line (a = 0).
    let lam_a = tb / (tb + rb);
    let lam_b = ta / (ta + ra);
    let xa = transmitter + dir * lam_a;
    let xb = transmitter + dir * lam_b;
    // The arm met first is reflected in; the second crossing is folded back
    // across the first arm's line.
    let (q1, q2) = if lam_a <= lam_b {
        let qb = v - db * (xb - v).dot(&db);
        (xa, qb)
    } else {
        let qa = v - da * (xa - v).dot(&da);
        (xb, qa)
    };
    let (first_arm, second_arm) = if lam_a <= lam_b { (0, 1) } else { (1, 0) };
    let on_arm = |q: &Point2, arm: usize| {
        let s = (q - v).dot(&corner.dirs[arm]);
        (-ON_EPS..=corner.lengths[arm] + ON_EPS).contains(&s)
    };
    if !on_arm(&q1, first_arm) || !on_arm(&q2, second_arm) {
        return None;
    }
    let v1 = q1 - transmitter;
    if v1.norm() == 0.0 {
        return None;
    }
    let theta1 = angle_off(&v1, bearing);
    if theta1.abs() > sensor.half_beamwidth {
        return None;
    }
    let v2 = q2 - receiver;
    let theta2 = angle_off(&v2, bearing);
    let skip = corner.arms;
    if occluded_in(segments, lookup, transmitter, &q1, skip)
        || occluded_in(segments, lookup, &q1, &q2, skip)
        || occluded_in(segments, lookup, &q2, receiver, skip)
    {
        return None;
    }
    let path = dir.norm();
    let amplitude = if transmitter == receiver {
        monostatic_amplitude(sensor, path / 2.0, theta1)
    } else {
        bistatic_amplitude(sensor, path / 2.0, path / 2.0, theta1, theta2)
    };
    Some(Reflection {
        path_length: path,
        amplitude,
        point: q1,
        second_point: q2,
        transmit_angle: theta1,
        receive_angle: theta2,
    })
}

/// Every candidate reflection of one firing, written into `out` (cleared
/// first): specular reflections off each segment (monostatic when
/// `transmitter == receiver`, else bistatic) and corner echoes.
pub fn reflections(
    segments: &[Segment],
    corners: &[Corner],
    transmitter: &Point2,
    receiver: &Point2,
    bearing: f64,
    sensor: &SensorParams,
    out: &mut Vec<Reflection>,
) {
    out.clear();
    let mono = transmitter == receiver;
    for k in 0..segments.len() {
        let r = if mono {
            monostatic_reflection(segments, k, transmitter, bearing, sensor)
        } else {
            bistatic_reflection(segments, k, transmitter, receiver, bearing, sensor)
        };
        out.extend(r);
    }
    for c in corners {
        out.extend(corner_reflection(
            segments,
            c,
            transmitter,
            receiver,
            bearing,
            sensor,
        ));
    }
}

/// The complementary error function, erfc(x), with fractional error below
/// 1.2e-7 everywhere (Chebyshev fit, Numerical Recipes' `erfcc`).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let ans = t * poly.exp();
    if x >= 0.0 {
        ans
    } else {
        2.0 - ans
    }
}

/// Probability that one noise-only sample exceeds the threshold,
/// `P(N(0, noise_std^2) > threshold)`.
pub fn false_alarm_probability(sensor: &SensorParams) -> f64 {
    if sensor.noise_std == 0.0 {
        return if sensor.threshold < 0.0 { 1.0 } else { 0.0 };
    }
    0.5 * erfc(sensor.threshold / (sensor.noise_std * std::f64::consts::SQRT_2))
}

/// The noise-free received signal of one echo of peak `amplitude` and true
/// time of flight `t0`, at time `t` (seconds); zero outside its window
/// `(t0, t0 + pulse_samples * sample_period]`.
pub fn echo_signal(sensor: &SensorParams, amplitude: f64, t0: f64, t: f64) -> f64 {
    let tau = t - t0;
    let window = sensor.pulse_samples as f64 * sensor.sample_period;
    if tau <= 0.0 || tau > window {
        return 0.0;
    }
    let x = tau - sensor.envelope_delay;
    let s2 = sensor.envelope_sigma * sensor.envelope_sigma;
    amplitude
        * (-(x * x) / (2.0 * s2)).exp()
        * (std::f64::consts::TAU * sensor.frequency * tau).sin()
}

/// Simple thresholding of the noisy received signal of one firing whose
/// candidate echoes are `reflections` (any order): returns the path length
/// `c * t_n` of the first sample `n` above the threshold, or `None` when no
/// sample of the record crosses it. Noise-only samples are handled by one
/// geometric draw (see the module doc); noise is drawn for echo-window
/// samples in time order only until the first crossing.
pub fn thresholded_path<R: Rng + ?Sized>(
    reflections: &[Reflection],
    sensor: &SensorParams,
    rng: &mut R,
) -> Option<f64> {
    let dt = sensor.sample_period;
    let total = (sensor.record_length / dt).round();
    let c = sensor.speed_of_sound;
    let p = false_alarm_probability(sensor);
    // Index (0-based) of the first crossing among noise-only samples.
    let u: f64 = rng.random();
    let mut remaining = if p <= 0.0 {
        f64::INFINITY
    } else if p >= 1.0 {
        0.0
    } else {
        ((1.0 - u).ln() / (-p).ln_1p()).floor()
    };
    // Echo windows [first, last] sample indices, sorted by start.
    let window = sensor.pulse_samples as f64 * dt;
    let mut windows: Vec<(f64, f64, f64, f64)> = reflections
        .iter()
        .map(|r| {
            let t0 = r.path_length / c;
            let first = (t0 / dt).floor() + 1.0;
            let last = ((t0 + window) / dt).floor().min(total);
            (first, last, t0, r.amplitude)
        })
        .filter(|w| w.0 <= w.1)
        .collect();
    windows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cursor = 1.0; // next sample not yet accounted for
    let mut i = 0;
    while i < windows.len() {
        // The cluster of overlapping windows starting at i.
        let start = windows[i].0.max(cursor);
        let mut end = windows[i].1;
        let mut j = i + 1;
        while j < windows.len() && windows[j].0 <= end {
            end = end.max(windows[j].1);
            j += 1;
        }
        let gap = start - cursor;
        if remaining < gap {
            return Some(c * (cursor + remaining) * dt);
        }
        remaining -= gap;
        let mut n = start;
        while n <= end {
            let t = n * dt;
            let signal: f64 = windows[i..j]
                .iter()
                .filter(|w| w.0 <= n && n <= w.1)
                .map(|w| echo_signal(sensor, w.3, w.2, t))
                .sum();
            let noise: f64 = rng.sample(StandardNormal);
            if signal + sensor.noise_std * noise > sensor.threshold {
                return Some(c * t);
            }
            n += 1.0;
        }
        cursor = end + 1.0;
        i = j;
    }
    let gap = total + 1.0 - cursor;
    if remaining < gap {
        return Some(c * (cursor + remaining) * dt);
    }
    None
}

/// The RNG of one firing: ChaCha8 keyed by `seed`, on stream
/// `4 * pose_id + firing index`, so every firing's draws are independent of
/// every other's and of the thread that computes them.
pub fn firing_rng(seed: u64, pose_id: u32, firing: Firing) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((pose_id as u64) << 2) | firing.index() as u64);
    rng
}

/// Fires one transducer of the pair at `pose` and registers the first echo
/// (if any) at the receiver of `firing`. `corners` should be
/// [`right_angle_corners`] of `segments`; `scratch` is reused between calls.
pub fn fire(
    segments: &[Segment],
    corners: &[Corner],
    pose: &PairPose,
    firing: Firing,
    sensor: &SensorParams,
    seed: u64,
    scratch: &mut Vec<Reflection>,
) -> Option<Echo> {
    let (tx, rx) = firing_transducers(pose, firing, sensor);
    reflections(segments, corners, &tx, &rx, pose.bearing, sensor, scratch);
    first_echo(scratch, pose, firing, &tx, &rx, sensor, seed)
}

/// Transmitter and receiver of `firing` for the pair at `pose`.
fn firing_transducers(pose: &PairPose, firing: Firing, sensor: &SensorParams) -> (Point2, Point2) {
    let (a, b) = transducers(&pose.position, pose.bearing, sensor.separation);
    match firing {
        Firing::Aa => (a, a),
        Firing::Ab => (a, b),
        Firing::Ba => (b, a),
        Firing::Bb => (b, b),
    }
}

/// The registered first echo of a firing whose candidate reflections are
/// `candidates`, if any sample crosses the threshold.
fn first_echo(
    candidates: &[Reflection],
    pose: &PairPose,
    firing: Firing,
    tx: &Point2,
    rx: &Point2,
    sensor: &SensorParams,
    seed: u64,
) -> Option<Echo> {
    let mut rng = firing_rng(seed, pose.id, firing);
    let path = thresholded_path(candidates, sensor, &mut rng)?;
    if path <= (rx - tx).norm() {
        return None;
    }
    Some(Echo {
        time: pose.time + firing.index() as f64 * sensor.firing_interval,
        pair_id: pose.id,
        firing,
        transmitter: *tx,
        receiver: *rx,
        pair_position: pose.position,
        bearing: pose.bearing,
        half_beamwidth: sensor.half_beamwidth,
        path_length: path,
    })
}

/// A world's segments prepared for the sensor and the planners: a
/// [`SegmentIndex`] over them, their right-angle corners, and the corners
/// each segment is an arm of. Firing through a scene looks only at the
/// segments whose cells meet the box of the beam's reach and, for
/// occlusion, those along each leg; it gives exactly the echoes of
/// [`fire`] over all segments (same reflections in the same order, so the
/// same bytes), in time that grows with the walls near the pair rather than
/// with the world.
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    segments: &'a [Segment],
    corners: Vec<Corner>,
    index: SegmentIndex,
    corners_of: Vec<Vec<u32>>,
}

/// Reusable buffers of [`Scene::fire`].
#[derive(Debug, Default)]
pub struct Scratch {
    reflections: Vec<Reflection>,
    segments: Vec<u32>,
    corners: Vec<u32>,
}

impl<'a> Scene<'a> {
    /// Prepares `segments` (the index and the corners, once).
    pub fn new(segments: &'a [Segment]) -> Scene<'a> {
        let corners = right_angle_corners(segments);
        let mut corners_of = vec![Vec::new(); segments.len()];
        for (i, c) in corners.iter().enumerate() {
            for arm in c.arms {
                corners_of[arm].push(i as u32);
            }
        }
        Scene {
            segments,
            corners,
            index: SegmentIndex::new(segments),
            corners_of,
        }
    }

    /// The right-angle corners of the scene's segments.
    pub fn corners(&self) -> &[Corner] {
        &self.corners
    }

    /// Every candidate reflection of one firing whose path can be recorded
    /// (at most `c * (record_length + 2 sample_period)`), in the order of
    /// [`reflections`]: segments first, then corners, each by index.
    pub fn reflections(
        &self,
        transmitter: &Point2,
        receiver: &Point2,
        bearing: f64,
        sensor: &SensorParams,
        scratch: &mut Scratch,
    ) {
        let Scratch {
            reflections: out,
            segments: near,
            corners: near_corners,
        } = scratch;
        out.clear();
        // A recorded path is at most this long, and its (first) reflection
        // point lies in the transmitter's beam within that distance.
        let reach = sensor.speed_of_sound
            * (sensor.record_length + 2.0 * sensor.sample_period)
            * (1.0 + 1e-9);
        let (lo, hi) = sector_box(transmitter, bearing, sensor.half_beamwidth, reach);
        self.index.in_box(&lo, &hi, near);
        let lookup = Lookup::Index(&self.index);
        let mono = transmitter == receiver;
        for &k in near.iter() {
            let k = k as usize;
            let r = if mono {
                monostatic_in(self.segments, lookup, k, transmitter, bearing, sensor)
            } else {
                bistatic_in(
                    self.segments,
                    lookup,
                    k,
                    transmitter,
                    receiver,
                    bearing,
                    sensor,
                )
            };
            out.extend(r);
        }
        near_corners.clear();
        for &k in near.iter() {
            near_corners.extend_from_slice(&self.corners_of[k as usize]);
        }
        near_corners.sort_unstable();
        near_corners.dedup();
        for &c in near_corners.iter() {
            out.extend(corner_in(
                self.segments,
                lookup,
                &self.corners[c as usize],
                transmitter,
                receiver,
                bearing,
                sensor,
            ));
        }
    }

    /// [`fire`] through the index.
    pub fn fire(
        &self,
        pose: &PairPose,
        firing: Firing,
        sensor: &SensorParams,
        seed: u64,
        scratch: &mut Scratch,
    ) -> Option<Echo> {
        let (tx, rx) = firing_transducers(pose, firing, sensor);
        self.reflections(&tx, &rx, pose.bearing, sensor, scratch);
        first_echo(&scratch.reflections, pose, firing, &tx, &rx, sensor, seed)
    }

    /// [`ray_hit`] within `reach`: the distance to the first segment the ray
    /// meets, if it is at most `reach` metres away.
    pub fn ray_hit(&self, origin: &Point2, angle: f64, reach: f64) -> Option<f64> {
        let d = Vector2::new(angle.cos(), angle.sin());
        let end = origin + d * reach;
        let mut best: Option<f64> = None;
        self.index.any_along(origin, &end, |i| {
            if let Some(t) = ray_segment(&self.segments[i as usize], origin, &d) {
                if best.is_none_or(|b| t < b) {
                    best = Some(t);
                }
            }
            false
        });
        best.filter(|&t| t <= reach)
    }

    /// [`planner_range`] through the index.
    pub fn planner_range(
        &self,
        position: &Point2,
        bearing: f64,
        sensor: &SensorParams,
    ) -> Option<f64> {
        let reach = sensor.reach();
        let per_side = rays_per_side(sensor);
        (-per_side..=per_side)
            .filter_map(|k| self.ray_hit(position, bearing + k as f64 * sensor.ray_step, reach))
            .min_by(f64::total_cmp)
    }
}

/// The bounding box of the sector from `apex` over `bearing +- half_angle`
/// out to `radius`.
fn sector_box(apex: &Point2, bearing: f64, half_angle: f64, radius: f64) -> (Point2, Point2) {
    let mut lo = *apex;
    let mut hi = *apex;
    let mut add = |a: f64| {
        let p = apex + Vector2::new(a.cos(), a.sin()) * radius;
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    };
    add(bearing - half_angle);
    add(bearing + half_angle);
    // The axis directions inside the sector reach its extremes.
    for q in 0..4 {
        let axis = q as f64 * std::f64::consts::FRAC_PI_2;
        if wrap_angle(axis - bearing).abs() <= half_angle {
            add(axis);
        }
    }
    (lo, hi)
}

/// Fires the pair (aa, ab, ba, bb) at every pose of `poses` in `world`, in
/// parallel over poses, and returns the registered echoes in pose order and
/// then firing order. Call [`validate`] on `sensor` first.
pub fn fire_all(world: &World, sensor: &SensorParams, poses: &[PairPose], seed: u64) -> Vec<Echo> {
    let scene = Scene::new(&world.segments);
    let per_pose: Vec<Vec<Echo>> = poses
        .par_iter()
        .map_init(Scratch::default, |scratch, pose| {
            Firing::ALL
                .iter()
                .filter_map(|&f| scene.fire(pose, f, sensor, seed, scratch))
                .collect()
        })
        .collect();
    per_pose.concat()
}

/// Distance from `origin` along the ray at `angle` (radians) to the first
/// segment it meets, if any.
pub fn ray_hit(segments: &[Segment], origin: &Point2, angle: f64) -> Option<f64> {
    let d = Vector2::new(angle.cos(), angle.sin());
    let mut best: Option<f64> = None;
    for s in segments {
        if let Some(t) = ray_segment(s, origin, &d) {
            if best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        }
    }
    best
}

/// Where the ray `origin + t d` (t > 0) meets segment `s`, if it does.
fn ray_segment(s: &Segment, origin: &Point2, d: &Vector2) -> Option<f64> {
    let e = s.b - s.a;
    let denom = cross(d, &e);
    if denom.abs() <= 1e-15 * e.norm() {
        return None;
    }
    let w = s.a - origin;
    let t = cross(&w, &e) / denom;
    let u = cross(&w, d) / denom;
    (t > 0.0 && (-ON_EPS..=1.0 + ON_EPS).contains(&u)).then_some(t)
}

/// Rays on each side of the line of sight in [`planner_range`].
fn rays_per_side(sensor: &SensorParams) -> i64 {
    (sensor.half_beamwidth / sensor.ray_step + 1e-9)
        .floor()
        .min(MAX_RAYS_PER_SIDE) as i64
}

/// The range the planners use (the thesis's missing `sonarPut_d`): the
/// nearest first hit of the beam's rays, cast from `position` every
/// `ray_step` over `bearing +- half_beamwidth`, with no normal-incidence test
/// and no noise; `None` when no ray meets a segment within the record's
/// reach (`c * record_length / 2`). THESIS-NOTES explains why this is the
/// most plausible reading: with the normal-incidence test the wall follower
/// loses the wall at notch ends and walks into walls.
pub fn planner_range(
    world: &World,
    position: &Point2,
    bearing: f64,
    sensor: &SensorParams,
) -> Option<f64> {
    let per_side = rays_per_side(sensor);
    let reach = sensor.reach();
    (-per_side..=per_side)
        .filter_map(|k| {
            ray_hit(
                &world.segments,
                position,
                bearing + k as f64 * sensor.ray_step,
            )
        })
        .filter(|&r| r <= reach)
        .min_by(f64::total_cmp)
}

/// Checks sensor parameters: every number finite; separation, half-beamwidth
/// (below 90 degrees), frequency, speed of sound, r_min, aperture, ray step,
/// sample period, record length, envelope sigma, amplitude and threshold
/// positive; noise_std, envelope_delay and firing_interval non-negative (zero
/// is meaningful: a noise-free sensor, an envelope peaking at once,
/// simultaneous time stamps); `1 <= pulse_samples <= MAX_PULSE_SAMPLES`.
pub fn validate(sensor: &SensorParams) -> Result<(), SimError> {
    let positive = [
        ("separation", sensor.separation),
        ("half_beamwidth", sensor.half_beamwidth),
        ("frequency", sensor.frequency),
        ("speed_of_sound", sensor.speed_of_sound),
        ("r_min", sensor.r_min),
        ("aperture_radius", sensor.aperture_radius),
        ("ray_step", sensor.ray_step),
        ("sample_period", sensor.sample_period),
        ("record_length", sensor.record_length),
        ("envelope_sigma", sensor.envelope_sigma),
        ("amplitude", sensor.amplitude),
        ("threshold", sensor.threshold),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(SimError::InvalidSensor(format!(
                "{name} must be a positive finite number, got {v:?}"
            )));
        }
    }
    let non_negative = [
        ("noise_std", sensor.noise_std),
        ("envelope_delay", sensor.envelope_delay),
        ("firing_interval", sensor.firing_interval),
    ];
    for (name, v) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            return Err(SimError::InvalidSensor(format!(
                "{name} must be a non-negative finite number, got {v:?}"
            )));
        }
    }
    if sensor.half_beamwidth >= std::f64::consts::FRAC_PI_2 {
        return Err(SimError::InvalidSensor(format!(
            "half_beamwidth must be below pi/2 radians, got {:?}",
            sensor.half_beamwidth
        )));
    }
    if sensor.pulse_samples == 0 || sensor.pulse_samples > MAX_PULSE_SAMPLES {
        return Err(SimError::InvalidSensor(format!(
            "pulse_samples must lie in 1..={MAX_PULSE_SAMPLES}, got {}",
            sensor.pulse_samples
        )));
    }
    if !(sensor.record_length / sensor.sample_period).is_finite() {
        return Err(SimError::InvalidSensor(
            "record_length / sample_period is not finite".into(),
        ));
    }
    Ok(())
}
