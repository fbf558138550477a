//! `washout convert-dbd` and `washout convert-kitti`: one real drive of a public data set to a
//! scenario recording in the vehicle frame (methods: `washout_scenario::dbd`,
//! `washout_scenario::kitti`).
//!
//! ```text
//! cargo run --release -- convert-dbd --data ../shared/data/driver-behavior-dataset \
//!     --trip 17 --out problems/drives/real-dbd-17.csv
//! cargo run --release -- convert-kitti --data ../shared/data/kitti-oxts \
//!     --drive 2011_09_26_drive_0022 --out problems/drives/kitti-2011_09_26_drive_0022.csv
//! ```
use std::path::PathBuf;

use washout_scenario::dbd::{self, Options};
use washout_scenario::kitti;

/// Arguments of `washout convert-dbd`.
#[derive(Debug, Clone, clap::Args)]
pub struct ConvertArgs {
    /// The data set's folder (holding one folder per trip).
    #[arg(long, default_value = "../shared/data/driver-behavior-dataset")]
    pub data: PathBuf,
    /// Trip folder name (17, 20 or 21 in the public snapshot).
    #[arg(long)]
    pub trip: String,
    /// Output CSV (`t,ax,ay,az,wx,wy,wz`).
    #[arg(long)]
    pub out: PathBuf,
    /// Output rate, Hz.
    #[arg(long, default_value_t = Options::default().rate_hz)]
    pub rate_hz: f64,
    /// Cut-off of the zero-phase low-pass, Hz.
    #[arg(long, default_value_t = Options::default().cutoff_hz)]
    pub cutoff_hz: f64,
}

/// `washout convert-dbd`.
pub fn main(args: ConvertArgs) -> Result<(), crate::error::AppError> {
    let options = Options {
        rate_hz: args.rate_hz,
        cutoff_hz: args.cutoff_hz,
        ..Options::default()
    };
    let c = dbd::write_drive(&args.data.join(&args.trip), &args.out, &options)?;
    let d = &c.diagnostics;
    println!(
        "wrote {} ({} samples, {:.1} s): yaw-rate bias {:.5} rad/s, heading at t=0 {:.1} deg, local correction rms {:.1} deg (max {:.1})",
        args.out.display(),
        c.trace.len(),
        c.trace.duration(),
        d.yaw_rate_bias,
        d.heading_offset.to_degrees(),
        d.correction_rms.to_degrees(),
        d.correction_max.to_degrees()
    );
    Ok(())
}

/// Arguments of `washout convert-kitti`.
#[derive(Debug, Clone, clap::Args)]
pub struct KittiArgs {
    /// The data set's folder (holding one folder per drive).
    #[arg(long, default_value = "../shared/data/kitti-oxts")]
    pub data: PathBuf,
    /// Drive folder name, e.g. 2011_09_26_drive_0022.
    #[arg(long)]
    pub drive: String,
    /// Output CSV (`t,ax,ay,az,wx,wy,wz`).
    #[arg(long)]
    pub out: PathBuf,
    /// Output rate, Hz.
    #[arg(long, default_value_t = kitti::Options::default().rate_hz)]
    pub rate_hz: f64,
    /// Cut-off of the zero-phase low-pass, Hz.
    #[arg(long, default_value_t = kitti::Options::default().cutoff_hz)]
    pub cutoff_hz: f64,
    /// Longest gap between measured frames bridged by interpolation, s.
    #[arg(long, default_value_t = kitti::Options::default().max_gap_s)]
    pub max_gap_s: f64,
}

/// `washout convert-kitti`.
pub fn main_kitti(args: KittiArgs) -> Result<(), crate::error::AppError> {
    let options = kitti::Options {
        rate_hz: args.rate_hz,
        cutoff_hz: args.cutoff_hz,
        max_gap_s: args.max_gap_s,
    };
    let c = kitti::write_drive(&args.data.join(&args.drive), &args.out, &options)?;
    let d = &c.diagnostics;
    let longest = d.gaps.iter().map(|g| g.length_s).fold(0.0, f64::max);
    println!(
        "wrote {} ({} samples, {:.1} s): {} frames, {} filled in by the data set and dropped, {} gaps bridged (longest {longest:.2} s)",
        args.out.display(),
        c.trace.len(),
        c.trace.duration(),
        d.frames,
        d.filled,
        d.gaps.len(),
    );
    Ok(())
}
