//! (in progress) The chapter 3 examples.
use crate::SimError;
use arcmap_core::{PairPose, Point2, SensorParams, World};

/// Centre of example 2's scanning circle.
pub const EXAMPLE2_CENTRE: Point2 = Point2::new(4.0, 3.0);

/// Example 1's world.
pub fn example1() -> World {
    todo!()
}

/// Example 2's world.
pub fn example2() -> World {
    todo!()
}

/// Example 1's three sweeping rows.
pub fn sweeping_rows(_world: &World, _sensor: &SensorParams) -> Result<Vec<PairPose>, SimError> {
    todo!()
}

/// Example 2's angular scanner.
pub fn angular_scanner(
    _world: &World,
    _sensor: &SensorParams,
    _centre: Point2,
) -> Result<Vec<PairPose>, SimError> {
    todo!()
}
