//! (in progress) Wall following, Appendix B.
use crate::SimError;
use arcmap_core::{PairPose, SensorParams, World};

/// Wall-following parameters.
#[derive(Debug, Clone, Default)]
pub struct WallFollowParams {}

/// Plans wall-following poses.
pub fn plan(
    _world: &World,
    _sensor: &SensorParams,
    _params: &WallFollowParams,
) -> Result<Vec<PairPose>, SimError> {
    todo!()
}
