//! (in progress) Arc rasterization.
use crate::arc::Arc;
use crate::grid::GridSpec;

/// Appends to `out` the index of every cell of `spec` that `arc` passes
/// through, each exactly once, 8-connected, clipped at the grid edge.
pub fn rasterize_arc(_arc: &Arc, _spec: &GridSpec, _out: &mut Vec<usize>) {
    todo!()
}
