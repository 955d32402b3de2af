//! `arcmap process` (in progress).

/// Arguments of `arcmap process`.
#[derive(Debug, clap::Args)]
pub struct ProcessArgs {}

/// Runs `arcmap process`.
pub fn run(_args: ProcessArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
