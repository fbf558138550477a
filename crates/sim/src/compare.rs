//! Cueing modes over a scenario library: one [`simulate`] run per (scenario, mode), on a few
//! threads, results in scenario-major, mode-minor order.
use std::path::{Path, PathBuf};

use washout_cueing::Mode;
use washout_scenario::ScenarioSet;

use crate::closed_loop::{simulate, SimError, SimOptions};
use crate::load::{load, LoadError, MotionSource};
use crate::metrics::Summary;
use crate::parallel::map_in_order;
use crate::record::TickRecord;

/// One run of a comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CompareRow {
    /// Short label: the scenario file's stem.
    pub file: String,
    /// Training or validation.
    pub set: ScenarioSet,
    /// The run's summary.
    #[serde(flatten)]
    pub summary: Summary,
}

/// Why a comparison run failed: the scenario file, the mode and the cause.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// Loading the scenario, platform or config.
    #[error("{}", crate::in_file(file, source))]
    Load {
        /// The scenario file.
        file: PathBuf,
        /// Cause.
        source: Box<LoadError>,
    },
    /// The run itself.
    #[error("{} ({mode}): {source}", file.display())]
    Run {
        /// The scenario file.
        file: PathBuf,
        /// The mode.
        mode: Mode,
        /// Cause.
        source: Box<SimError>,
    },
}

/// What every run of a comparison shares.
#[derive(Debug, Clone, Default)]
pub struct CompareSetup<'a> {
    /// Platform file for every run (default: each scenario's, else the embedded IFV base).
    pub platform: Option<&'a Path>,
    /// Controller configuration for every run (default: each scenario's, else the baseline).
    pub config: Option<&'a Path>,
    /// Runs at once (1 = sequential: undisturbed compute times).
    pub jobs: usize,
    /// Give the MPC the oracle preview (`mpc.preview = true`).
    pub preview: bool,
    /// Give the MPC a host's preview through the preview channel.
    pub host_preview: Option<crate::closed_loop::HostPreview>,
}

/// The short label of a scenario file: its stem.
pub fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// Run every scenario in every mode; results scenario-major, mode-minor. `done` is called after
/// each run with its (scenario, mode) (for a progress bar).
pub fn compare_runs(
    files: &[PathBuf],
    modes: &[Mode],
    setup: &CompareSetup<'_>,
    done: &(dyn Fn(&Path, Mode) + Sync),
) -> Result<Vec<CompareRow>, CompareError> {
    let runs = runs(files, modes, setup, false, done)?;
    Ok(runs.into_iter().map(|(row, _)| row).collect())
}

/// [`compare_runs`], each run with its time series (for plots; memory grows with the library).
pub fn compare_runs_with_rows(
    files: &[PathBuf],
    modes: &[Mode],
    setup: &CompareSetup<'_>,
    done: &(dyn Fn(&Path, Mode) + Sync),
) -> Result<Vec<(CompareRow, Vec<TickRecord>)>, CompareError> {
    runs(files, modes, setup, true, done)
}

fn runs(
    files: &[PathBuf],
    modes: &[Mode],
    setup: &CompareSetup<'_>,
    keep_rows: bool,
    done: &(dyn Fn(&Path, Mode) + Sync),
) -> Result<Vec<(CompareRow, Vec<TickRecord>)>, CompareError> {
    let work: Vec<(usize, usize)> = (0..files.len())
        .flat_map(|s| (0..modes.len()).map(move |m| (s, m)))
        .collect();
    let one = |&(s, m): &(usize, usize)| -> Result<(CompareRow, Vec<TickRecord>), CompareError> {
        let (file, mode) = (&files[s], modes[m]);
        let mut l = load(&MotionSource::scenario(file), setup.platform, setup.config).map_err(
            |source| CompareError::Load {
                file: file.clone(),
                source: Box::new(source),
            },
        )?;
        if setup.preview {
            l.config.mpc.preview = true;
        }
        let opts = SimOptions {
            preview: setup.preview,
            keep_rows,
            host_preview: setup.host_preview.clone(),
            ..SimOptions::default()
        };
        let res =
            simulate(&l.name, &l.trace, &l.platform, &l.config, mode, &opts).map_err(|source| {
                CompareError::Run {
                    file: file.clone(),
                    mode,
                    source: Box::new(source),
                }
            })?;
        let row = CompareRow {
            file: stem(file),
            set: l.set,
            summary: res.summary,
        };
        Ok((row, res.rows))
    };
    let finished = |i: usize| {
        let (s, m) = work[i];
        done(&files[s], modes[m]);
    };
    map_in_order(&work, setup.jobs, one, &finished)
        .into_iter()
        .collect()
}
