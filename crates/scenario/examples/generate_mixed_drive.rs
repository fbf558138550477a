//! Regenerates `problems/drives/mixed-drive.csv` from its synthetic source
//! `problems/drives/mixed-drive.source.toml` (50 Hz, 4 decimals).
//!
//! `cargo run -p washout-scenario --example generate_mixed_drive`

use std::path::Path;

use washout_scenario::{write_csv_with, Scenario, ScenarioError};

fn main() -> Result<(), ScenarioError> {
    let drives = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/drives");
    let source = drives.join("mixed-drive.source.toml");
    let out = drives.join("mixed-drive.csv");
    let trace = Scenario::from_file(&source)?.sample()?;
    write_csv_with(
        &out,
        &trace,
        Some(4),
        &[
            "Mixed IFV drive, 220 s at 50 Hz, generated from mixed-drive.source.toml by",
            "cargo run -p washout-scenario --example generate_mixed_drive (do not edit by hand).",
            "Vehicle frame x forward, y left, z up; a without gravity m/s^2, w rad/s.",
        ],
    )?;
    println!("wrote {} ({} samples)", out.display(), trace.len());
    Ok(())
}
