//! `washout run` (placeholder).

/// Arguments of `washout run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {}

/// Run one scenario.
pub fn main(_args: RunArgs) -> Result<(), Box<dyn std::error::Error>> {
    Err("not built yet".into())
}
