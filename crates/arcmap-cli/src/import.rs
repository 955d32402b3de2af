//! `arcmap import`: a ROS 2 bag's `sensor_msgs/msg/Range` readings, placed
//! with TF or odometry, as an arcmap echo log (see `docs/ros2.md`).
//!
//! The log's scenario names the bag, the topics, the fixed frame and the
//! counts (in its world's name, as the world is empty); the counts also go
//! to stderr, one line.

use crate::output::{check_output_path, write_target, Target};
use anyhow::Context;
use std::path::PathBuf;

/// Arguments of `arcmap import`.
#[derive(Debug, clap::Args)]
pub struct ImportArgs {
    /// The ROS 2 bag (MCAP, plain or zstd/lz4 chunks), or `-` for standard
    /// input.
    #[arg(value_name = "BAG|-")]
    pub bag: PathBuf,
    /// The echo log to write, or `-` for standard output.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: PathBuf,
    /// A sensor_msgs/msg/Range topic to read (repeat for more). Default:
    /// every Range topic of the bag.
    #[arg(long = "range-topic", value_name = "TOPIC")]
    pub range_topics: Vec<String>,
    /// The frame the echoes are placed in. Default: odom if TF names it,
    /// else map.
    #[arg(long, value_name = "FRAME")]
    pub fixed_frame: Option<String>,
}

/// Runs `arcmap import`.
pub fn run(args: ImportArgs) -> anyhow::Result<()> {
    let target = Target::parse(&args.output);
    if let Target::File(path) = &target {
        check_output_path(path)?;
    }
    let options = arcmap_ros2::ImportOptions {
        range_topics: args.range_topics,
        fixed_frame: args.fixed_frame,
    };
    let context = || format!("cannot import '{}'", args.bag.display());
    let import = if args.bag.as_os_str() == "-" {
        arcmap_ros2::import(std::io::stdin().lock(), "standard input", &options)
    } else {
        arcmap_ros2::import_file(&args.bag, &options)
    }
    .with_context(context)?;
    write_target(&target, |w| {
        arcmap_core::echolog::write_echo_set_stream(&import.set, w)?;
        Ok(())
    })?;
    eprintln!("arcmap: imported {}: {}", import.provenance, import.counts);
    Ok(())
}
