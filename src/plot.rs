//! Plots of a run (placeholder until implemented).
use std::path::Path;

use washout_kinematics::Platform;

use crate::sim::Row;

/// Write the plots of a run into `out`.
pub fn write_plots(
    _out: &Path,
    _rows: &[Row],
    _platform: &Platform,
) -> Result<(), crate::run::AppError> {
    Ok(())
}
