//! Arcs: where an echo says the reflector may lie.
//!
//! A monostatic echo puts the reflector on a circle about the transducer, of
//! radius half the path; a bistatic one on an ellipse with the two
//! transducers as foci and semi-major axis half the path (thesis section
//! 2.3, Figure 2.2). Only the part of the curve within the beam is kept.

use crate::echo::{Echo, EchoError};
use crate::geometry::{Point2, Vector2};
use serde::{Deserialize, Serialize};

/// How echoes are turned into arcs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ArcOptions {
    /// Half of the angular span of elliptical (bistatic) arcs about the
    /// bearing, radians. `sonarPut5` draws them over +-20 degrees
    /// (`be_son-pi/9 : be_son+pi/9`) while circular arcs span the
    /// half-beamwidth; the default follows the code, which made the thesis's
    /// maps. `None`: use the echo's half-beamwidth.
    pub bistatic_half_span: Option<f64>,
    /// `sonarPut5`'s drawing clamp, for reproducing the thesis's arc maps.
    /// It plots each arc point at `median([X+250, x, 1])`,
    /// `median([Y+250, y, 1])` in a picture padded to `X+500 x Y+500`, so
    /// the upper bounds stop at the room's last column and bottom row, not
    /// at the picture's: a point right of the room lands on the room's
    /// rightmost column, a point below it on the room's bottom row (the left
    /// and top clamps are the picture's own edges). `Some(c)` copies that:
    /// cells right of the last column left of `c.x` are moved onto it,
    /// cells below the first row above `c.y` onto that row, and each arc still
    /// votes once per cell; `c` is the world's lower-right corner (max x,
    /// min y). Corner arcs that pass just outside a room's right or bottom
    /// wall then vote on the wall's outer pixels, inside `room_suc`'s right
    /// and bottom strips, which is how the thesis's maps fill those strips'
    /// corner lines. It applies to the vote grids (VT, MP, DM); ATM's
    /// shared-cell variant rasterizes its arcs unclamped, since the
    /// thesis's `sonarATM2` is missing and unclamped arcs give its ATM
    /// tables. `None` (the default): arcs where they are.
    pub thesis_clamp: Option<crate::geometry::Point2>,
}

impl Default for ArcOptions {
    fn default() -> Self {
        ArcOptions {
            bistatic_half_span: Some(20_f64.to_radians()),
            thesis_clamp: None,
        }
    }
}

/// A circular or elliptical arc in the world frame.
///
/// Points are `centre + a cos(t - axis) u + b sin(t - axis) v` for the
/// parameter `t` in `[start, end]`, where `u` is the unit vector at angle
/// `axis` (the major axis, from the transmitter towards the receiver) and `v`
/// is `u` turned +90 degrees. For a circle `a == b` and `t` is the polar
/// angle about the centre. `t` is measured like a bearing, so the span is
/// centred on the pair's line of sight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Arc {
    /// Centre of the circle, or of the ellipse (mid-point of the foci).
    pub centre: Point2,
    /// Semi-major axis (radius of a circle), metres.
    pub a: f64,
    /// Semi-minor axis (radius of a circle), metres.
    pub b: f64,
    /// Direction of the major axis, radians from +x.
    pub axis: f64,
    /// First parameter value, radians.
    pub start: f64,
    /// Last parameter value, radians (`end >= start`).
    pub end: f64,
}

impl Arc {
    /// The arc of one echo, or why it has none: an echo that fails
    /// [`Echo::validate`], which includes a bistatic path not longer than
    /// the transducer separation (the thesis draws elliptical arcs only when
    /// the path exceeds 9 cm).
    pub fn from_echo(echo: &Echo, options: &ArcOptions) -> Result<Arc, EchoError> {
        echo.validate()?;
        let a = echo.path_length / 2.0;
        let focal = echo.receiver - echo.transmitter;
        let c = focal.norm() / 2.0;
        if c == 0.0 {
            return Ok(Arc {
                centre: echo.transmitter,
                a,
                b: a,
                axis: 0.0,
                start: echo.bearing - echo.half_beamwidth,
                end: echo.bearing + echo.half_beamwidth,
            });
        }
        if a <= c {
            return Err(EchoError::ShorterThanSeparation {
                path: echo.path_length,
                separation: 2.0 * c,
            });
        }
        let half = options.bistatic_half_span.unwrap_or(echo.half_beamwidth);
        Ok(Arc {
            centre: echo.transmitter + focal / 2.0,
            a,
            b: (a * a - c * c).sqrt(),
            axis: focal.y.atan2(focal.x),
            start: echo.bearing - half,
            end: echo.bearing + half,
        })
    }

    /// Whether every field is finite, both semi-axes are positive and the
    /// span is not reversed: the arcs the rasterizer and ATM accept (an
    /// [`Arc`] built by hand may be anything).
    pub fn is_well_formed(&self) -> bool {
        let nums = [
            self.centre.x,
            self.centre.y,
            self.a,
            self.b,
            self.axis,
            self.start,
            self.end,
        ];
        nums.iter().all(|v| v.is_finite()) && self.a > 0.0 && self.b > 0.0 && self.end >= self.start
    }

    /// Whether the arc is circular.
    pub fn is_circle(&self) -> bool {
        self.a == self.b
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn point_at(&self, t: f64) -> Point2 {
        let (su, cu) = self.axis.sin_cos();
        let (s, c) = (t - self.axis).sin_cos();
        let x = self.a * c;
        let y = self.b * s;
        self.centre + Vector2::new(cu * x - su * y, su * x + cu * y)
    }

    /// The (unnormalised) tangent `d point / d t` at parameter `t`.
    #[inline]
    pub fn tangent_at(&self, t: f64) -> Vector2 {
        let (su, cu) = self.axis.sin_cos();
        let (s, c) = (t - self.axis).sin_cos();
        let x = -self.a * s;
        let y = self.b * c;
        Vector2::new(cu * x - su * y, su * x + cu * y)
    }

    /// The mid-point of the arc (the "center-of-line" point of section 3.4).
    pub fn midpoint(&self) -> Point2 {
        self.point_at((self.start + self.end) / 2.0)
    }
}
