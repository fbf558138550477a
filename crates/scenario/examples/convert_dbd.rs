//! Regenerates the committed real drives `problems/drives/real-dbd-{17,20,21}.csv` from the
//! Driver Behavior Dataset (same converter as `washout convert-dbd`, without building the
//! application).
//!
//! `cargo run --release -p washout-scenario --example convert_dbd [-- DATA_DIR]`
//! (default `../shared/data/driver-behavior-dataset` beside the repository).

use std::path::PathBuf;

use washout_scenario::dbd::{self, Options};

fn main() -> Result<(), dbd::DbdError> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let data = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("../shared/data/driver-behavior-dataset"));
    for trip in ["17", "20", "21"] {
        let out = root.join(format!("problems/drives/real-dbd-{trip}.csv"));
        let c = dbd::write_drive(&data.join(trip), &out, &Options::default())?;
        println!("wrote {} ({} samples)", out.display(), c.trace.len());
    }
    Ok(())
}
