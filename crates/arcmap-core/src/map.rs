//! Processed maps: one value per cell of a [`GridSpec`].

use crate::grid::GridSpec;

/// The output of a processor: one `f32` per cell, row-major, row 0 at the
/// bottom. Binary methods (VT, MP, DM, ATM) give 0 or 1; BU gives occupancy
/// probabilities in `[0, 1]`. A cell is occupied when its value is above 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    /// The layout.
    pub spec: GridSpec,
    /// Values, row-major, row 0 at the bottom.
    pub values: Vec<f32>,
}

impl Map {
    /// An all-empty map.
    pub fn empty(spec: GridSpec) -> Map {
        Map {
            spec,
            values: vec![0.0; spec.len()],
        }
    }

    /// A binary map from occupied flags.
    pub fn from_bools(spec: GridSpec, cells: &[bool]) -> Map {
        Map {
            spec,
            values: cells.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect(),
        }
    }

    /// Occupied flags (value above 0).
    pub fn occupied(&self) -> Vec<bool> {
        self.values.iter().map(|&v| v > 0.0).collect()
    }

    /// Number of occupied cells.
    pub fn count_occupied(&self) -> usize {
        self.values.iter().filter(|&&v| v > 0.0).count()
    }
}
