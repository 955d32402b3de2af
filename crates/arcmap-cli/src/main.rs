//! `arcmap`: simulate sonar echo logs, process them into maps, reproduce the
//! thesis's tables.
//!
//! Each subcommand lives in its own module; this file only parses the
//! command line and turns errors into one line on stderr and a non-zero exit.

mod import;
mod inspect;
mod output;
mod picture;
mod process;
mod reproduce;
mod sheet;
mod simulate;

/// The sensor's geometric model, as `--sensor` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SensorChoice {
    /// Exact specular geometry against the world's segments.
    Exact,
    /// The thesis's raster model of `sonarPut5` (rays on a 1 cm raster,
    /// `isPerp2` / `doesSee`).
    Thesis,
}

impl SensorChoice {
    /// The thesis's sensor parameters with this geometric model.
    pub fn params(self) -> arcmap_core::SensorParams {
        let model = match self {
            SensorChoice::Exact => arcmap_core::SensorModel::Exact,
            SensorChoice::Thesis => {
                arcmap_core::SensorModel::Thesis(arcmap_core::RasterSensor::default())
            }
        };
        arcmap_core::SensorParams {
            model,
            ..Default::default()
        }
    }
}
mod thesis_tables;

use clap::{Parser, Subcommand};

/// Ultrasonic arc maps: simulate, process, score, reproduce.
#[derive(Debug, Parser)]
#[command(name = "arcmap", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a world and planner and write the echo log (MCAP).
    Simulate(simulate::SimulateArgs),
    /// Import a ROS 2 bag's sonar readings (sensor_msgs/Range + TF) as an
    /// echo log.
    Import(import::ImportArgs),
    /// Summarise an echo log.
    Inspect(inspect::InspectArgs),
    /// Process an echo log (or a vote-grid PNG) into maps and a JSON report.
    Process(process::ProcessArgs),
    /// Run the thesis's experiments and print its tables beside arcmap's.
    Reproduce(reproduce::ReproduceArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Import(args) => import::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Process(args) => process::run(args),
        Command::Reproduce(args) => reproduce::run(args),
    };
    if let Err(err) = result {
        // A reader that stopped early (`arcmap simulate | head -c 100`) is
        // not an error of ours: end quietly, as ripgrep and coreutils do.
        if is_broken_pipe(&err) {
            std::process::exit(0);
        }
        // One line: the context chain joined with ": ".
        eprintln!("arcmap: error: {err:#}");
        std::process::exit(1);
    }
}

/// Whether `err` was caused by writing to a pipe whose reader has gone.
fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            || cause
                .downcast_ref::<arcmap_core::echolog::EchoLogError>()
                .and_then(|e| match e {
                    arcmap_core::echolog::EchoLogError::Io(io) => Some(io.kind()),
                    _ => None,
                })
                == Some(std::io::ErrorKind::BrokenPipe)
    })
}
