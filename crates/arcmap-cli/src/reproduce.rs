//! `arcmap reproduce` (in progress).

/// Arguments of `arcmap reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {}

/// Runs `arcmap reproduce`.
pub fn run(_args: ReproduceArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
