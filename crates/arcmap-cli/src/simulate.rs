//! `arcmap simulate` (in progress).

/// Arguments of `arcmap simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {}

/// Runs `arcmap simulate`.
pub fn run(_args: SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
