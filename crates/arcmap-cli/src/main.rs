//! `arcmap`: simulate sonar echo logs, process them into maps, reproduce the
//! thesis's tables.
//!
//! Each subcommand lives in its own module; this file only parses the
//! command line and turns errors into one line on stderr and a non-zero exit.

mod inspect;
mod output;
mod picture;
mod process;
mod reproduce;
mod sheet;
mod simulate;
mod thesis_tables;

use clap::{Parser, Subcommand};

/// Ultrasonic arc maps: simulate, process, score, reproduce.
#[derive(Debug, Parser)]
#[command(name = "arcmap", version, about, long_about = None)]
struct Cli {
    /// Worker threads for simulation and processing [default: one per core,
    /// or RAYON_NUM_THREADS]. Outputs are the same with any number.
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a world and planner and write the echo log (MCAP).
    Simulate(simulate::SimulateArgs),
    /// Summarise an echo log.
    Inspect(inspect::InspectArgs),
    /// Process an echo log (or a vote-grid PNG) into maps and a JSON report.
    Process(process::ProcessArgs),
    /// Run the thesis's experiments and print its tables beside arcmap's.
    Reproduce(reproduce::ReproduceArgs),
}

fn main() {
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        if let Err(err) = rayon::ThreadPoolBuilder::new()
            .num_threads(usize::from(n))
            .build_global()
        {
            eprintln!("arcmap: error: cannot start {n} threads: {err}");
            std::process::exit(1);
        }
    }
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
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
