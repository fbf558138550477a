//! Regenerates the committed KITTI drives `problems/drives/kitti-<drive>.csv` from the raw OXTS
//! data (same converter as `washout convert-kitti`, without building the application).
//!
//! `cargo run --release -p washout-scenario --example convert_kitti [-- DATA_DIR]`
//! (default `../shared/data/kitti-oxts` beside the repository).

use std::path::PathBuf;

use washout_scenario::kitti::{self, Options, DRIVES};

fn main() -> Result<(), kitti::KittiError> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let data = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("../shared/data/kitti-oxts"));
    for drive in DRIVES {
        let out = root.join(format!("problems/drives/kitti-{drive}.csv"));
        let c = kitti::write_drive(&data.join(drive), &out, &Options::default())?;
        let d = &c.diagnostics;
        println!(
            "wrote {} ({} samples, {:.1} s; {} filled frames dropped, {} gaps)",
            out.display(),
            c.trace.len(),
            c.trace.duration(),
            d.filled,
            d.gaps.len()
        );
    }
    Ok(())
}
