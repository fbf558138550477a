//! Helpers shared by the integration tests: independent integration of a trace.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use washout_scenario::VehicleTrace;

/// `problems/scenarios`.
pub fn scenarios_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../problems/scenarios"
    ))
}

/// `problems/drives`.
pub fn drives_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../problems/drives"
    ))
}

/// Cumulative trapezoidal integral of `x` sampled every `dt`, starting at `x0`.
pub fn cumtrapz(x: &[f64], dt: f64, x0: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len());
    let mut acc = x0;
    for k in 0..x.len() {
        if k > 0 {
            acc += 0.5 * (x[k - 1] + x[k]) * dt;
        }
        out.push(acc);
    }
    out
}

/// One channel (`0..6` = ax ay az wx wy wz) of a trace.
pub fn channel(trace: &VehicleTrace, c: usize) -> Vec<f64> {
    (0..trace.len()).map(|k| trace.channels(k)[c]).collect()
}

/// Planar position and heading of a vehicle driving at speed `v[k]` with yaw rate `wz`:
/// `psi = int wz`, `x = int v cos psi`, `y = int v sin psi`.
pub fn planar(v: &[f64], wz: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let psi = cumtrapz(wz, dt, 0.0);
    let vx: Vec<f64> = (0..v.len()).map(|k| v[k] * psi[k].cos()).collect();
    let vy: Vec<f64> = (0..v.len()).map(|k| v[k] * psi[k].sin()).collect();
    (cumtrapz(&vx, dt, 0.0), cumtrapz(&vy, dt, 0.0), psi)
}

/// A unique temporary file path for this test process.
pub fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("washout-scenario-{}-{name}", std::process::id()))
}

/// The raw data set at `dir` (outside the repository) converted by `convert`, once per test
/// binary through `cell`; `None` when the folder is missing, which fails if the environment
/// variable `CI` is set.
pub fn convert_once<T: Sync + Send>(
    cell: &'static OnceLock<Option<Vec<T>>>,
    dir: &Path,
    convert: impl FnOnce(&Path) -> Vec<T>,
) -> Option<&'static [T]> {
    cell.get_or_init(|| {
        if !dir.is_dir() {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI is set and the data set is missing at {}",
                dir.display()
            );
            return None;
        }
        Some(convert(dir))
    })
    .as_deref()
}
