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
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Process(args) => process::run(args),
        Command::Reproduce(args) => reproduce::run(args),
    };
    if let Err(err) = result {
        // One line: the context chain joined with ": ".
        eprintln!("arcmap: error: {err:#}");
        std::process::exit(1);
    }
}
