//! `washout convert-dbd`: one trip of the public Driver Behavior Dataset to a scenario
//! recording in the vehicle frame (method: `washout_scenario::dbd`).
//!
//! ```text
//! cargo run --release -- convert-dbd --data ../shared/data/driver-behavior-dataset \
//!     --trip 17 --out problems/drives/real-dbd-17.csv
//! ```
use std::path::PathBuf;

use washout_scenario::dbd::{self, Options};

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
