//! (in progress) Voronoi tracing, section 4.2.
use crate::SimError;
use arcmap_core::{PairPose, SensorParams, World};

/// Voronoi tracing parameters.
#[derive(Debug, Clone, Default)]
pub struct VoronoiParams {}

/// Plans Voronoi-tracing poses.
pub fn plan(
    _world: &World,
    _sensor: &SensorParams,
    _params: &VoronoiParams,
) -> Result<Vec<PairPose>, SimError> {
    todo!()
}
