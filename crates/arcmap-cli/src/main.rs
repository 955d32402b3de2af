//! `arcmap`: simulate sonar echo logs, process them into maps, reproduce the
//! thesis's tables.
//!
//! Each subcommand lives in its own module; this file only parses the
//! command line and turns errors into one line on stderr and a non-zero exit.

mod charts;
mod import;
mod inspect;
mod output;
mod picture;
mod process;
mod reproduce;
mod sheet;
mod simulate;
mod text;

/// DM's rule for equal maxima, as `--dm-ties` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DmTiesChoice {
    /// The thesis's: the maximum met first in the scan order.
    Order,
    /// Chapter 5's proposal: by the curvature of the arcs through each
    /// tied cell (`arcmap_core::dm::tie_alignment`).
    Curvature,
}

impl DmTiesChoice {
    /// The processor's setting.
    pub fn ties(self) -> arcmap_core::dm::DmTies {
        match self {
            DmTiesChoice::Order => arcmap_core::dm::DmTies::Order,
            DmTiesChoice::Curvature => arcmap_core::dm::DmTies::Curvature,
        }
    }
}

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
    /// Worker threads for simulation and processing [default: one per core,
    /// or RAYON_NUM_THREADS]. Outputs are the same with any number.
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..), allow_negative_numbers = true)]
    threads: Option<u16>,
    /// Memory budget for grids, maps, the thesis sensor's world raster and
    /// decoded pictures: bytes, or with a suffix K, M, G, T (powers of
    /// 1024), e.g. 512M or 8G. A run whose estimate exceeds it is refused
    /// before anything is allocated, with the estimate in the error.
    #[arg(
        long,
        global = true,
        value_name = "SIZE",
        default_value = "4G",
        allow_negative_numbers = true
    )]
    max_memory: arcmap_core::budget::MemoryBudget,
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
    // Boxed: its many flags make it far larger than the other variants.
    Process(Box<process::ProcessArgs>),
    /// Run the thesis's experiments and print its tables beside arcmap's.
    Reproduce(reproduce::ReproduceArgs),
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => usage_error(err),
    };
    if let Some(n) = cli.threads {
        if let Err(err) = rayon::ThreadPoolBuilder::new()
            .num_threads(usize::from(n))
            .build_global()
        {
            eprintln!("arcmap: error: cannot start {n} threads: {err}");
            std::process::exit(1);
        }
    }
    // Set once, before any work: the allocating entry points of the
    // libraries check against it.
    cli.max_memory.install();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Import(args) => import::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Process(args) => process::run(*args),
        Command::Reproduce(args) => reproduce::run(args),
    };
    if let Err(err) = result {
        // A reader that stopped early (`arcmap simulate | head -c 100`) is
        // not an error of ours: end quietly, as ripgrep and coreutils do.
        if is_broken_pipe(&err) {
            std::process::exit(0);
        }
        // One line: the context chain joined with ": ", with any control
        // characters from input (names in a log, a world file) escaped.
        eprintln!("arcmap: error: {}", text::printable(&format!("{err:#}")));
        std::process::exit(1);
    }
}

/// Help and version go to standard output with exit 0; a bad command line
/// is one `arcmap: error: ...` line on stderr and exit 1, like every other
/// error (clap's own format is several lines and exit 2).
fn usage_error(err: clap::Error) -> ! {
    use clap::error::ErrorKind;
    match err.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = err.print();
            std::process::exit(0);
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // `arcmap` alone: the help is the useful answer, on stderr.
            let _ = err.print();
            std::process::exit(1);
        }
        _ => {
            // The message is the first paragraph (e.g. "the following
            // required arguments were not provided:" and the list), before
            // clap's usage and tips.
            let rendered = err.render().to_string();
            let message: Vec<&str> = rendered
                .lines()
                .map(str::trim)
                .skip_while(|l| l.is_empty())
                .take_while(|l| !l.is_empty() && !l.starts_with("Usage:"))
                .collect();
            let message = message.join(" ");
            let message = message.strip_prefix("error: ").unwrap_or(&message);
            eprintln!(
                "arcmap: error: {} (see `arcmap --help`)",
                text::printable(message)
            );
            std::process::exit(1);
        }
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
