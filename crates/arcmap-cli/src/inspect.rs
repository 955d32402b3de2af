//! `arcmap inspect` (in progress).

/// Arguments of `arcmap inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {}

/// Runs `arcmap inspect`.
pub fn run(_args: InspectArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
