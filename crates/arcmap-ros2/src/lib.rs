//! ROS 2 bags in: `sensor_msgs/msg/Range` readings, placed with TF (or
//! odometry), as arcmap echo sets.
//!
//! A ROS 2 bag (`ros2 bag record -s mcap`) is an MCAP file, usually with
//! zstd or lz4 chunks, of CDR-encoded messages with `ros2msg` schemas.
//! [`import_file`] reads every `sensor_msgs/msg/Range` topic (or those
//! chosen), the transforms of `/tf` and `/tf_static` (or, without dynamic
//! TF, `nav_msgs/msg/Odometry` plus the static transforms), and makes each
//! valid reading a monostatic echo at the sensor's pose at the reading's
//! `header.stamp`:
//!
//! - transmitter = receiver = the origin of the sensor's frame, projected
//!   onto the plane of the fixed frame (`odom` by default, else `map`);
//! - bearing = the yaw of the sensor frame's x axis;
//! - half-beamwidth = `field_of_view / 2`; path length = 2 x `range`;
//! - firing `aa`, one [`arcmap_core::PairPose`] per echo.
//!
//! The echoes are built from [`arcmap_core::Echo`]'s public fields; a later
//! change may switch to an `Echo::monostatic` constructor once arcmap-core
//! has one.
//!
//! REP-117's readings (+inf no return, -inf too close, NaN invalid, outside
//! `[min_range, max_range]` a miss), non-ultrasound readings, readings with
//! an unusable field of view and readings outside the TF time span are not
//! echoes; each is counted in [`ImportCounts`]. The rules are in
//! `docs/ros2.md`.
//!
//! Maps go out as `nav_msgs/msg/OccupancyGrid` and Nav2 YAML + PGM, and
//! readings as Range + TF bags ([`export`]).
//!
//! CDR is read by a small hand-written reader ([`cdr`]) for these three
//! fixed messages; it checks every length before it allocates.
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let path = std::env::temp_dir().join("arcmap-ros2-doc-missing.mcap");
//! use arcmap_ros2::{import_file, ImportOptions};
//! match import_file(&path, &ImportOptions::default()) {
//!     Ok(import) => eprintln!("{} echoes; {}", import.set.echoes.len(), import.counts),
//!     Err(e) => eprintln!("cannot import: {e}"),
//! }
//! # Ok(())
//! # }
//! ```

#![warn(missing_docs)]

pub mod cdr;
pub mod export;
pub mod import;
pub mod msgs;
pub mod tf;

pub use import::{
    import, import_file, Import, ImportCounts, ImportError, ImportOptions, PoseSource, Provenance,
};
