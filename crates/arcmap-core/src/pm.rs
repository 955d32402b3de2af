//! PM: point marking along the line of sight (B. Barshan, "Directional
//! processing of ultrasonic arc maps and its comparison with existing
//! techniques", IJRR 26(8):797-820, 2007, where it is the naive baseline of
//! the seven methods compared).
//!
//! Each echo is taken to come from straight ahead: it marks the one cell at
//! the measured range on the pair's line of sight, and nothing else. The
//! arc's angular extent, the uncertainty every other method works on, is
//! ignored.
//!
//! # Choices
//! - **Monostatic echoes**: the point is `transmitter + range * (cos b, sin
//!   b)`, `b` the bearing and `range` half the path: the circle's point on
//!   the line of sight.
//! - **Crosstalk (bistatic) echoes**: the reflector lies on the ellipse
//!   with the two transducers as foci; the line of sight passes through the
//!   pair's centre (the foci's mid-point, the ellipse's centre). The point is
//!   where the ray from that centre along the bearing meets the ellipse:
//!   at distance `1 / sqrt((u_x / a)^2 + (u_y / b)^2)`, `(u_x, u_y)` the
//!   bearing's direction in the ellipse's axes. The line of sight of a pair
//!   is perpendicular to the foci axis, so this is the semi-minor axis point,
//!   `centre + b * (cos b, sin b)`; the general ray is used so that an echo
//!   built by hand with another bearing still gets a point on its ellipse.
//! - The point is computed from the echo's [`Arc`] (the bearing is the
//!   middle of its span, for circles and ellipses alike), so PM runs from
//!   the same arcs as ATM and accepts exactly the echoes that have one.
//! - The map is the cells of the points, **not dilated** (unlike ATM's,
//!   which the thesis dilates for scoring): one echo, one cell, as the
//!   journal describes the method. Points off the grid mark nothing.
//!
//! ```
//! use arcmap_core::{pm, Arc, ArcOptions, Echo, GridSpec, Point2};
//! // A sonar at the origin looking up (+y) with a range of 0.5 m.
//! let echo = Echo::monostatic(Point2::new(0.0, 0.0), std::f64::consts::FRAC_PI_2, 0.218, 0.5)?;
//! let arc = Arc::from_echo(&echo, &ArcOptions::default())?;
//! let p = pm::point(&arc).unwrap();
//! assert!((p - Point2::new(0.0, 0.5)).norm() < 1e-12);
//! let spec = GridSpec::new(Point2::new(-1.0, -1.0), 0.01, 200, 200)?;
//! assert_eq!(pm::mark(&[arc], &spec).count_occupied(), 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::arc::Arc;
use crate::geometry::{Point2, Vector2};
use crate::grid::GridSpec;
use crate::map::BinaryMap;

/// The line-of-sight point of one arc (see the module docs), or `None` for
/// an arc that is not well formed ([`Arc::is_well_formed`]).
pub fn point(arc: &Arc) -> Option<Point2> {
    if !arc.is_well_formed() {
        return None;
    }
    let bearing = (arc.start + arc.end) / 2.0;
    let dir = Vector2::new(bearing.cos(), bearing.sin());
    let distance = if arc.is_circle() {
        arc.a
    } else {
        // The bearing's direction in the ellipse's own axes.
        let (s, c) = arc.axis.sin_cos();
        let ux = c * dir.x + s * dir.y;
        let uy = -s * dir.x + c * dir.y;
        1.0 / ((ux / arc.a).powi(2) + (uy / arc.b).powi(2)).sqrt()
    };
    Some(arc.centre + dir * distance)
}

/// The PM map: value 1 in the cell of each arc's line-of-sight point.
pub fn mark(arcs: &[Arc], spec: &GridSpec) -> BinaryMap {
    BinaryMap::of_points(*spec, arcs.iter().filter_map(point))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arc::ArcOptions;
    use crate::echo::{Echo, Firing};

    const BEAM: f64 = 0.218;

    fn spec() -> GridSpec {
        GridSpec::new(Point2::new(-2.0, -2.0), 0.01, 400, 400).unwrap()
    }

    fn cells_of(map: &BinaryMap) -> Vec<(usize, usize)> {
        let s = map.spec;
        (0..s.height)
            .flat_map(|r| (0..s.width).map(move |c| (c, r)))
            .filter(|&(c, r)| map.values[s.index(c, r)] == 1)
            .collect()
    }

    #[test]
    fn a_single_reading_marks_exactly_its_line_of_sight_cell() {
        // 30 degrees, range 0.734 m from (0.123, -0.456).
        let at = Point2::new(0.123, -0.456);
        let bearing = 30_f64.to_radians();
        let echo = Echo::monostatic(at, bearing, BEAM, 0.734).unwrap();
        let arc = Arc::from_echo(&echo, &ArcOptions::default()).unwrap();
        let expected = at + Vector2::new(bearing.cos(), bearing.sin()) * 0.734;
        let map = mark(&[arc], &spec());
        assert_eq!(cells_of(&map), vec![spec().cell_of(&expected).unwrap()]);
    }

    #[test]
    fn a_crosstalk_echo_marks_the_ellipse_on_the_line_of_sight() {
        // A pair at (0.3, 0.2) looking along -x, 9 cm between transducers,
        // a crosstalk path of 1.2 m: the point is the semi-minor axis point
        // sqrt(0.6^2 - 0.045^2) m ahead of the pair's centre.
        let centre = Point2::new(0.3, 0.2);
        let bearing = std::f64::consts::PI;
        let echo = Echo::from_pair(centre, bearing, 0.09, BEAM, Firing::Ab, 1.2).unwrap();
        let arc = Arc::from_echo(&echo, &ArcOptions::default()).unwrap();
        let b = (0.6_f64 * 0.6 - 0.045 * 0.045).sqrt();
        let p = point(&arc).unwrap();
        assert!((p - Point2::new(0.3 - b, 0.2)).norm() < 1e-9, "{p}");
        // On the ellipse: the two focal distances add up to the path.
        let path = (p - echo.transmitter).norm() + (p - echo.receiver).norm();
        assert!((path - 1.2).abs() < 1e-9);
        // And not the monostatic reading of the same path (0.6 m ahead),
        // which is 1.7 mm further: another cell at 1 mm cells.
        let fine = GridSpec::new(Point2::new(-1.0, -1.0), 0.001, 2000, 2000).unwrap();
        let cells = cells_of(&mark(&[arc], &fine));
        assert_eq!(cells, vec![fine.cell_of(&p).unwrap()]);
        assert_ne!(
            cells[0],
            fine.cell_of(&Point2::new(0.3 - 0.6, 0.2)).unwrap()
        );
    }

    #[test]
    fn an_ellipse_off_its_minor_axis_still_gets_a_point_on_it() {
        // A hand-made ellipse whose span is centred 40 degrees off the minor
        // axis: the point is on the ray from the centre along the span's
        // middle and on the ellipse.
        let arc = Arc {
            centre: Point2::new(0.0, 0.0),
            a: 0.8,
            b: 0.5,
            axis: 0.0,
            start: 50_f64.to_radians() - 0.1,
            end: 50_f64.to_radians() + 0.1,
        };
        let p = point(&arc).unwrap();
        assert!((p.y.atan2(p.x) - 50_f64.to_radians()).abs() < 1e-12);
        assert!(((p.x / 0.8).powi(2) + (p.y / 0.5).powi(2) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_arcs_and_points_off_the_grid_mark_nothing() {
        let mut arc = Arc {
            centre: Point2::new(0.0, 0.0),
            a: 5.0,
            b: 5.0,
            axis: 0.0,
            start: -0.1,
            end: 0.1,
        };
        assert_eq!(mark(&[arc], &spec()).count_occupied(), 0, "off the grid");
        arc.a = f64::NAN;
        assert_eq!(point(&arc), None);
        assert_eq!(mark(&[arc], &spec()).count_occupied(), 0);
    }
}
