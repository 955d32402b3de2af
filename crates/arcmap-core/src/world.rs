//! Worlds: reflecting line segments, the true walls for scoring, and how a
//! map of the world is scored.

use crate::geometry::{Aabb, Point2, Segment};
use crate::grid::GridSpec;
use serde::{Deserialize, Serialize};

/// A 2-D world in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct World {
    /// Name, e.g. `room1`.
    pub name: String,
    /// The extent of the world proper (a room's outer walls); grids are laid
    /// out around it.
    pub bounds: Aabb,
    /// Reflecting surfaces. Sound reflects off either side of a segment, and a
    /// segment occludes what lies behind it.
    pub segments: Vec<Segment>,
    /// Solid wall blocks, for the true-wall raster that maps are scored
    /// against (the thesis's 3 cm walls). Empty for worlds of thin surfaces.
    pub solids: Vec<Aabb>,
    /// How maps of this world are scored.
    pub scoring: Scoring,
}

/// Which way the lines of a strip run, and which cell of a line is index 1.
///
/// `room_suc` takes, per line, the index of the first maximum counted from
/// the top of the picture (vertical lines) or from its left (horizontal
/// lines).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StripLines {
    /// Each column of the strip is a line, indexed from its top (highest y)
    /// downwards.
    Columns,
    /// Each row of the strip is a line, indexed from its left (lowest x)
    /// rightwards.
    Rows,
}

/// A rectangular strip of the map cut out for scoring, as `room_suc` does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Strip {
    /// The strip: cells whose centres lie inside belong to it.
    pub region: Aabb,
    /// How it is cut into lines.
    pub lines: StripLines,
}

/// How maps of a world are scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Scoring {
    /// The `room_suc` measures over these strips, in the order `room_suc`
    /// concatenates them.
    Strips {
        /// The strips.
        strips: Vec<Strip>,
    },
    /// Per radial line about a centre (the angular scanner of example 2).
    Radial {
        /// Centre of the radial lines, metres.
        centre: Point2,
        /// Lines start this far from the centre, metres.
        inner_radius: f64,
        /// and end this far, metres.
        outer_radius: f64,
        /// Number of lines, evenly spaced over the full circle.
        lines: u32,
    },
    /// No thesis measure is defined; only the tolerance measures apply.
    None,
}

/// The most lines a radial scoring may have (one per 0.0036 degree).
pub const MAX_RADIAL_LINES: u32 = 100_000;

/// The most scoring strips a world may have (the rooms have four); each is
/// scanned over its cells for every map scored.
pub const MAX_STRIPS: usize = 1_000;

/// The most segments, and the most solids, a world may have. Every firing
/// and every scored map looks at them; a floor of a large building has a
/// few thousand.
pub const MAX_WORLD_ITEMS: usize = 200_000;

impl World {
    /// Checks what a world file or a log may say about a world, so that no
    /// later loop depends on an absurd number: bounds finite with positive
    /// size; every coordinate and radius finite and within
    /// [`crate::echo::MAX_COORDINATE`] of the origin; segments of positive
    /// length; solids and strips finite boxes (not inverted); at most
    /// [`MAX_WORLD_ITEMS`] segments and solids and [`MAX_RADIAL_LINES`]
    /// radial lines. Returns the first problem, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        let max = crate::echo::MAX_COORDINATE;
        let ok = |v: f64| v.is_finite() && v.abs() <= max;
        let point = |p: &Point2| ok(p.x) && ok(p.y);
        let sane_box =
            |b: &Aabb| point(&b.min) && point(&b.max) && b.width() >= 0.0 && b.height() >= 0.0;
        if !sane_box(&self.bounds) || self.bounds.width() <= 0.0 || self.bounds.height() <= 0.0 {
            return Err(format!(
                "bounds must be finite, within {max} m of the origin, with positive width and height"
            ));
        }
        if self.segments.len() > MAX_WORLD_ITEMS || self.solids.len() > MAX_WORLD_ITEMS {
            return Err(format!(
                "{} segments and {} solids: at most {MAX_WORLD_ITEMS} of each",
                self.segments.len(),
                self.solids.len()
            ));
        }
        for (i, s) in self.segments.iter().enumerate() {
            if !(point(&s.a) && point(&s.b)) {
                return Err(format!(
                    "segment {i} has an end that is not finite or beyond {max} m"
                ));
            }
            if s.length() == 0.0 {
                return Err(format!("segment {i} has zero length"));
            }
        }
        for (i, b) in self.solids.iter().enumerate() {
            if !sane_box(b) {
                return Err(format!("solid {i} is not a finite box within {max} m"));
            }
        }
        match &self.scoring {
            Scoring::Strips { strips } => {
                if strips.len() > MAX_STRIPS {
                    return Err(format!(
                        "{} scoring strips: at most {MAX_STRIPS}",
                        strips.len()
                    ));
                }
                for (i, strip) in strips.iter().enumerate() {
                    if !sane_box(&strip.region) {
                        return Err(format!(
                            "scoring strip {i} is not a finite box within {max} m"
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
                if !(point(centre) && ok(*inner_radius) && ok(*outer_radius))
                    || *inner_radius < 0.0
                    || outer_radius < inner_radius
                {
                    return Err("radial scoring needs a finite centre and 0 <= inner_radius <= outer_radius".into());
                }
                if *lines == 0 || *lines > MAX_RADIAL_LINES {
                    return Err(format!(
                        "radial scoring has {lines} lines: 1 to {MAX_RADIAL_LINES}"
                    ));
                }
            }
            Scoring::None => {}
        }
        Ok(())
    }

    /// The true-wall raster on `spec`: a cell is wall if its centre lies in a
    /// solid block or a reflecting segment passes within half a cell of its
    /// centre (so thin surfaces give a line one cell wide).
    pub fn truth_raster(&self, spec: &GridSpec) -> Vec<bool> {
        let mut cells = vec![false; spec.len()];
        for b in &self.solids {
            let (c0, r0) = spec.clamped_cell(&b.min);
            let (c1, r1) = spec.clamped_cell(&b.max);
            for row in r0..=r1 {
                for col in c0..=c1 {
                    if b.contains(&spec.cell_centre(col, row)) {
                        cells[spec.index(col, row)] = true;
                    }
                }
            }
        }
        if self.solids.is_empty() {
            // A little slack: faces on cell boundaries (all of draw_room4's)
            // put the sample exactly half a cell from the centre, and
            // rounding must not drop them.
            let half = spec.resolution / 2.0 * (1.0 + 1e-9);
            let extent = spec.extent();
            for s in &self.segments {
                // Only the part on the grid can mark a cell: a segment a
                // million times the grid's size costs no more than one across
                // it.
                let Some((a, b)) = clip_segment(s, &extent, spec.resolution) else {
                    continue;
                };
                // Walk the segment in quarter-cell steps and mark every cell
                // whose centre is within half a cell (Chebyshev) of it.
                let n = (((b - a).norm() / (spec.resolution / 4.0)).ceil() as usize).max(1);
                for k in 0..=n {
                    let p = a + (b - a) * (k as f64 / n as f64);
                    if let Some((col, row)) = spec.cell_of(&p) {
                        let c = spec.cell_centre(col, row);
                        if (c.x - p.x).abs() <= half && (c.y - p.y).abs() <= half {
                            cells[spec.index(col, row)] = true;
                        }
                    }
                }
            }
        }
        cells
    }

    /// The raster of the reflecting faces only (segments one cell wide),
    /// whatever the solids: an alternative truth for scoring.
    pub fn face_raster(&self, spec: &GridSpec) -> Vec<bool> {
        World {
            solids: Vec::new(),
            ..self.clone()
        }
        .truth_raster(spec)
    }
}

/// The part of `s` inside `extent` grown by one cell on every side (so that
/// cells whose centres lie within half a cell of it are still reached), by
/// Liang and Barsky's clipping; `None` when none of it is.
fn clip_segment(s: &Segment, extent: &Aabb, margin: f64) -> Option<(Point2, Point2)> {
    let d = s.b - s.a;
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-d.x, s.a.x - (extent.min.x - margin)),
        (d.x, (extent.max.x + margin) - s.a.x),
        (-d.y, s.a.y - (extent.min.y - margin)),
        (d.y, (extent.max.y + margin) - s.a.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    // An end inside stays bit for bit the segment's own, so whole segments
    // are walked exactly as before clipping existed.
    let start = if t0 == 0.0 { s.a } else { s.a + d * t0 };
    let end = if t1 == 1.0 { s.b } else { s.a + d * t1 };
    (t0 <= t1).then_some((start, end))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_far_longer_than_the_grid_is_walked_only_on_it() {
        // 1,800 km of wall across a 1 m grid: the raster marks its row, and
        // walks 1 m of it (not 1.8e6 m in quarter cells).
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 100, 100).unwrap();
        let world = World {
            name: "long".into(),
            bounds: Aabb::new((0.0, 0.0), (1.0, 1.0)),
            segments: vec![Segment::new((-9e5, 0.505), (9e5, 0.505))],
            solids: vec![],
            scoring: Scoring::None,
        };
        assert!(world.validate().is_ok());
        let raster = world.truth_raster(&spec);
        let marked: Vec<usize> = (0..raster.len()).filter(|&i| raster[i]).collect();
        assert_eq!(marked.len(), 100);
        assert!(marked.iter().all(|&i| i / 100 == 50));
    }

    #[test]
    fn validation_names_what_is_wrong() {
        let ok = World {
            name: "ok".into(),
            bounds: Aabb::new((0.0, 0.0), (1.0, 1.0)),
            segments: vec![Segment::new((0.0, 0.0), (1.0, 0.0))],
            solids: vec![Aabb::new((0.0, 0.0), (0.1, 0.1))],
            scoring: Scoring::None,
        };
        assert!(ok.validate().is_ok());
        let mut inverted = ok.clone();
        inverted.solids[0] = Aabb::new((0.2, 0.2), (0.1, 0.1));
        assert!(inverted.validate().unwrap_err().contains("solid 0"));
        let mut far = ok.clone();
        far.segments[0].b = Point2::new(2e6, 0.0);
        assert!(far.validate().unwrap_err().contains("segment 0"));
        let mut many = ok.clone();
        many.segments = vec![ok.segments[0]; MAX_WORLD_ITEMS + 1];
        assert!(many.validate().unwrap_err().contains("segments"));
        let mut zero = ok;
        zero.scoring = Scoring::Radial {
            centre: Point2::new(0.5, 0.5),
            inner_radius: 0.0,
            outer_radius: 0.4,
            lines: 0,
        };
        assert!(zero.validate().unwrap_err().contains("lines"));
    }
}
