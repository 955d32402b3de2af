//! (in progress) Sensor physics.
use crate::SimError;
use arcmap_core::{Echo, PairPose, SensorParams, World};

/// Checks sensor parameters.
pub fn validate(_sensor: &SensorParams) -> Result<(), SimError> {
    Ok(())
}

/// Fires the pair at every pose.
pub fn fire_all(
    _world: &World,
    _sensor: &SensorParams,
    _poses: &[PairPose],
    _seed: u64,
) -> Vec<Echo> {
    todo!()
}
