//! `mbot bench latency`: placeholder until written.
use clap::Args;

#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// Seconds per measured configuration.
    #[arg(long, default_value_t = 2.0)]
    pub seconds: f64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct PeerArgs {}

pub fn run(_args: &LatencyArgs) -> anyhow::Result<()> {
    anyhow::bail!("not written yet")
}

pub fn peer(_args: &PeerArgs) -> anyhow::Result<()> {
    anyhow::bail!("not written yet")
}
