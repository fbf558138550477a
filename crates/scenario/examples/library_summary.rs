//! Prints, for every scenario of `problems/scenarios` (or the directory given as the first
//! argument), its length and the extreme values of each channel.
//!
//! `cargo run -p washout-scenario --example library_summary [dir]`

use std::path::PathBuf;

use washout_scenario::{library, Scenario, ScenarioError, CHANNELS};

fn main() -> Result<(), ScenarioError> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../problems/scenarios"
            ))
        });
    for path in library(&dir)? {
        let scenario = Scenario::from_file(&path)?;
        let trace = scenario.sample()?;
        println!(
            "{} ({}): {} samples, {:.2} s",
            path.file_name().unwrap_or_default().to_string_lossy(),
            scenario.name,
            trace.len(),
            trace.duration()
        );
        for (c, name) in CHANNELS.iter().enumerate() {
            let (mut lo, mut hi, mut sq) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
            for k in 0..trace.len() {
                let v = trace.channels(k)[c];
                lo = lo.min(v);
                hi = hi.max(v);
                sq += v * v;
            }
            let rms = (sq / trace.len() as f64).sqrt();
            println!("    {name}: min {lo:9.4}  max {hi:9.4}  rms {rms:8.4}");
        }
    }
    Ok(())
}
