//! `arcmap simulate`: run a planner in a world with the thesis's sensor (its
//! exact or its raster geometric model, `--sensor`) and
//! write the echo log (MCAP, see `docs/echo-log.md`).
//!
//! Where the log goes: `-o FILE` writes FILE atomically; `-o -` writes to
//! standard output; with no `-o`, standard output is used when it is a pipe
//! or a file, and when it is a terminal (where binary would garble the
//! screen) the log goes to `<world>-<planner>-seed<N>.mcap` in the current
//! folder, and a line on stderr says so.

use crate::output::{check_output_path, write_target, Target};
use anyhow::Context;
use std::io::IsTerminal;
use std::path::PathBuf;

/// Arguments of `arcmap simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// World: room1, room2, room3, example1, example2, the generated office
    /// floors office1x1, office2x2, office4x4 (50, 100, 200 m),
    /// room1-furniture (room 1 and 1,000 short segments), or a world file
    /// (JSON, the `World` of arcmap-core as serde writes it; any path that
    /// names an existing file or ends in `.json`).
    #[arg(long)]
    pub world: String,
    /// Planner: wf (wall following), vd (Voronoi tracing), rows, scanner.
    /// Default: the world's own (wf in the rooms, rows in example1, scanner
    /// in example2).
    #[arg(long)]
    pub planner: Option<String>,
    /// Seed of every random draw (noise); the same seed gives the same bytes.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub seed: u64,
    /// Output file, or `-` for standard output. Default: standard output if
    /// it is not a terminal, else <world>-<planner>-seed<N>.mcap here.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// The sensor's geometric model: exact (specular reflection off the
    /// world's segments) or thesis (the thesis's raster model, `sonarPut5`).
    #[arg(long, value_enum, default_value_t = crate::SensorChoice::Exact)]
    pub sensor: crate::SensorChoice,
    /// What to write: arcmap (the echo log) or ros2 (a ROS 2 bag of the
    /// monostatic readings as sensor_msgs/Range with TF, zstd chunks; see
    /// docs/ros2.md).
    #[arg(long, value_enum, default_value_t = Format::Arcmap)]
    pub format: Format,
}

/// The output format of `arcmap simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// The arcmap echo log (every echo, the scenario).
    Arcmap,
    /// A ROS 2 bag: the aa and bb readings as sensor_msgs/msg/Range, the
    /// pair's motion as TF.
    Ros2,
}

/// Runs `arcmap simulate`.
pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let world = if args.world.ends_with(".json") || std::path::Path::new(&args.world).is_file() {
        arcmap_sim::rooms::load_world(&args.world)?
    } else {
        arcmap_sim::world_by_name(&args.world)?
    };
    let planner = match &args.planner {
        Some(name) => arcmap_sim::planner_by_name(name, &world)?,
        None => arcmap_sim::default_planner(&world),
    };
    let (target, announce) = match &args.output {
        Some(p) => (Target::parse(p), false),
        None if std::io::stdout().is_terminal() => {
            let name = format!(
                "{}-{}-seed{}.mcap",
                crate::text::file_name_part(&world.name),
                planner.short_name(),
                args.seed
            );
            (Target::File(PathBuf::from(name)), true)
        }
        None => (Target::Stdout, false),
    };
    if let Target::File(path) = &target {
        check_output_path(path)?;
    }
    let sensor = args.sensor.params();
    let set = arcmap_sim::simulate(&world, &planner, &sensor, args.seed)
        .with_context(|| format!("cannot simulate world '{}'", world.name))?;
    match args.format {
        Format::Arcmap => write_target(&target, |w| {
            arcmap_core::echolog::write_echo_set_stream(&set, w)?;
            Ok(())
        })?,
        Format::Ros2 => {
            // zstd, as `ros2 bag record -s mcap` writes by default; the
            // bag is built whole in memory (a few bytes per reading).
            let bag = arcmap_ros2::export::simulated_bag(&set, true)
                .context("cannot write the ROS 2 bag")?;
            write_target(&target, |w| {
                w.write_all(&bag)?;
                Ok(())
            })?
        }
    }
    if announce {
        eprintln!(
            "arcmap: standard output is a terminal, so the log went to {} ({} poses, {} echoes)",
            target.describe(),
            set.scenario.poses.len(),
            set.echoes.len()
        );
    }
    Ok(())
}
