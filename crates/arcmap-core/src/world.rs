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

impl World {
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
            for s in &self.segments {
                // Walk the segment in quarter-cell steps and mark every cell
                // whose centre is within half a cell (Chebyshev) of it.
                let n = ((s.length() / (spec.resolution / 4.0)).ceil() as usize).max(1);
                for k in 0..=n {
                    let p = s.a + (s.b - s.a) * (k as f64 / n as f64);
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
