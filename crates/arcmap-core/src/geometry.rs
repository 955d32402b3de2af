//! Plain 2-D geometry in the world frame (metres; x right, y up).

use serde::{Deserialize, Serialize};

/// A point in the world frame, metres.
pub type Point2 = nalgebra::Point2<f64>;
/// A displacement in the world frame, metres.
pub type Vector2 = nalgebra::Vector2<f64>;

/// A straight line segment from `a` to `b`: a reflecting surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// One end, metres.
    pub a: Point2,
    /// The other end, metres.
    pub b: Point2,
}

impl Segment {
    /// A segment between two points given as `(x, y)` in metres.
    pub fn new(a: (f64, f64), b: (f64, f64)) -> Self {
        Segment {
            a: Point2::new(a.0, a.1),
            b: Point2::new(b.0, b.1),
        }
    }

    /// Length in metres.
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }

    /// The point of the segment nearest to `p`.
    pub fn closest_point(&self, p: &Point2) -> Point2 {
        let d = self.b - self.a;
        let len2 = d.norm_squared();
        if len2 == 0.0 {
            return self.a;
        }
        let t = ((p - self.a).dot(&d) / len2).clamp(0.0, 1.0);
        self.a + d * t
    }

    /// Distance in metres from `p` to the segment.
    pub fn distance_to(&self, p: &Point2) -> f64 {
        (p - self.closest_point(p)).norm()
    }
}

/// An axis-aligned box, metres. Used for world bounds and solid wall blocks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Lower-left corner.
    pub min: Point2,
    /// Upper-right corner.
    pub max: Point2,
}

impl Aabb {
    /// A box from its lower-left and upper-right corners, `(x, y)` in metres.
    pub fn new(min: (f64, f64), max: (f64, f64)) -> Self {
        Aabb {
            min: Point2::new(min.0, min.1),
            max: Point2::new(max.0, max.1),
        }
    }

    /// Width (x extent), metres.
    pub fn width(&self) -> f64 {
        self.max.x - self.min.x
    }

    /// Height (y extent), metres.
    pub fn height(&self) -> f64 {
        self.max.y - self.min.y
    }

    /// Whether `p` lies inside or on the box.
    pub fn contains(&self, p: &Point2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
}

/// The (up to two) intersections of the circles about `c1` of radius `r1`
/// and about `c2` of radius `r2`, and how many there are: none for
/// concentric circles, circles apart or one inside the other (also where
/// rounding puts the tangent point just off both), one where they touch.
pub fn circle_intersections(c1: Point2, r1: f64, c2: Point2, r2: f64) -> ([Point2; 2], usize) {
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

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

/// Whether circles about `ca` and `cb` of radii `ra` and `rb` cross (if at
/// all) at an angle whose cosine is at most `cos_min`: they cross at the
/// same angle at both points, the angle between the radii there, whose
/// cosine is `(ra^2 + rb^2 - d^2) / (2 ra rb)`. No square root; `|cos| >
/// 1` is no crossing (ATM's stand-in circles, TBF's range circles).
#[inline]
pub(crate) fn circles_may_cross(ca: Point2, ra: f64, cb: Point2, rb: f64, cos_min: f64) -> bool {
    let (gap, scale) = circles_gap(ca, ra, cb, rb);
    gap <= scale * cos_min
}

/// `|ra^2 + rb^2 - d^2|` and `2 ra rb` of two circles: they cross at an
/// angle whose cosine is at most `c` when the first is at most `c` times
/// the second ([`circles_may_cross`]).
#[inline]
pub(crate) fn circles_gap(ca: Point2, ra: f64, cb: Point2, rb: f64) -> (f64, f64) {
    let d2 = (ca - cb).norm_squared();
    ((ra * ra + rb * rb - d2).abs(), 2.0 * ra * rb)
}

/// The box from `min` to `max` as (min x, min y, max x, max y) in `f32`,
/// rounded outwards: it meets another box so rounded wherever the exact
/// boxes meet (ATM's and TBF's list entries).
pub(crate) fn f32_box(min: &Point2, max: &Point2) -> [f32; 4] {
    [
        f32_down(min.x),
        f32_down(min.y),
        f32_up(max.x),
        f32_up(max.y),
    ]
}

/// Whether two boxes (min x, min y, max x, max y) overlap; all four
/// comparisons, no branch (most list entries fail one test or another, too
/// unpredictably for a branch each).
#[inline]
pub(crate) fn boxes_meet(a: &[f32; 4], b: &[f32; 4]) -> bool {
    (a[0] <= b[2]) & (b[0] <= a[2]) & (a[1] <= b[3]) & (b[1] <= a[3])
}

/// [`boxes_meet`] of eight boxes at once, their bounds a register each,
/// against `q`: bit `l` for lane `l` (ordered compares, false for a NaN
/// as `<=` is). ATM's and TBF's list scans.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub(crate) fn boxes_meet_avx(
    [min_x, min_y, max_x, max_y]: [std::arch::x86_64::__m256; 4],
    q: &[f32; 4],
) -> u32 {
    use std::arch::x86_64::*;
    let [qx0, qy0, qx1, qy1] = q.map(|v| _mm256_set1_ps(v));
    let boxes = _mm256_and_ps(
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LE_OQ>(min_x, qx1),
            _mm256_cmp_ps::<_CMP_LE_OQ>(qx0, max_x),
        ),
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LE_OQ>(min_y, qy1),
            _mm256_cmp_ps::<_CMP_LE_OQ>(qy0, max_y),
        ),
    );
    _mm256_movemask_ps(boxes) as u32
}

/// `v` as the nearest `f32` at or above it: for bounds kept in `f32` that
/// must not shrink (ATM's and TBF's list entries).
pub(crate) fn f32_up(v: f64) -> f32 {
    let f = v as f32;
    if (f as f64) < v {
        f.next_up()
    } else {
        f
    }
}

/// `v` as the nearest `f32` at or below it (see [`f32_up`]).
pub(crate) fn f32_down(v: f64) -> f32 {
    -f32_up(-v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        for k in -20..20 {
            let a = k as f64 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert!(
                ((a - w) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((a - w) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }

    #[test]
    fn closest_point_clamps_to_ends() {
        let s = Segment::new((0.0, 0.0), (1.0, 0.0));
        assert_eq!(
            s.closest_point(&Point2::new(2.0, 1.0)),
            Point2::new(1.0, 0.0)
        );
        assert!((s.distance_to(&Point2::new(0.5, 0.3)) - 0.3).abs() < 1e-12);
    }
}
