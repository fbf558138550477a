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

/// The MPC against the classical washout over one set of a comparison, per axis x, y, z.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SetRatios {
    /// Training or validation.
    pub set: ScenarioSet,
    /// Scenarios with both modes; per axis only those where the classical run's perceived-f
    /// RMSE is at least [`RATIO_FLOOR`] count.
    pub scenarios: usize,
    /// Geometric mean over the set's scenarios of MPC RMSE / classical RMSE (`NaN` when none
    /// counts).
    pub geometric_mean: [f64; 3],
    /// The scenario with the largest ratio and that ratio.
    pub worst: [Option<(String, f64)>; 3],
}

/// Classical perceived-f RMSE below this (m/s²) is no cue to compare with.
pub const RATIO_FLOOR: f64 = 1e-3;

/// Per set (training first) the MPC / classical perceived-f RMSE ratios of `rows`: the
/// geometric mean and the worst scenario per axis. Sets without both modes are left out.
pub fn set_ratios(rows: &[CompareRow]) -> Vec<SetRatios> {
    let (classical, mpc) = (Mode::Classical.to_string(), Mode::Mpc.to_string());
    let mut out = Vec::new();
    for set in [ScenarioSet::Training, ScenarioSet::Validation] {
        let pairs: Vec<(&str, &Summary, &Summary)> = rows
            .iter()
            .filter(|r| r.set == set && r.summary.mode == mpc)
            .filter_map(|m| {
                rows.iter()
                    .find(|c| c.file == m.file && c.summary.mode == classical)
                    .map(|c| (m.file.as_str(), &c.summary, &m.summary))
            })
            .collect();
        if pairs.is_empty() {
            continue;
        }
        let mut geometric_mean = [f64::NAN; 3];
        let mut worst: [Option<(String, f64)>; 3] = [None, None, None];
        for axis in 0..3 {
            let ratios: Vec<(&str, f64)> = pairs
                .iter()
                .filter(|(_, c, _)| c.rmse_perceived_f[axis] >= RATIO_FLOOR)
                .map(|(f, c, m)| (*f, m.rmse_perceived_f[axis] / c.rmse_perceived_f[axis]))
                .collect();
            if ratios.is_empty() {
                continue;
            }
            let log_mean = ratios.iter().map(|(_, r)| r.ln()).sum::<f64>() / ratios.len() as f64;
            geometric_mean[axis] = log_mean.exp();
            worst[axis] = ratios
                .iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(f, r)| (f.to_string(), *r));
        }
        out.push(SetRatios {
            set,
            scenarios: pairs.len(),
            geometric_mean,
            worst,
        });
    }
    out
}

#[cfg(test)]
mod ratio_tests {
    use super::*;

    fn row(file: &str, set: ScenarioSet, mode: Mode, f: [f64; 3]) -> CompareRow {
        CompareRow {
            file: file.into(),
            set,
            summary: Summary {
                mode: mode.to_string(),
                rmse_perceived_f: f,
                ..Summary::default()
            },
        }
    }

    /// Hand-worked: ratios 0.5 and 2 in x have the geometric mean 1; the worst is the second.
    /// A classical run without a cue in z (RMSE 0) leaves z out.
    #[test]
    fn geometric_mean_and_worst_by_hand() {
        use ScenarioSet::*;
        let rows = vec![
            row("a", Training, Mode::Classical, [1.0, 1.0, 0.0]),
            row("a", Training, Mode::Mpc, [0.5, 0.8, 0.3]),
            row("b", Training, Mode::Classical, [0.5, 2.0, 0.0]),
            row("b", Training, Mode::Mpc, [1.0, 0.4, 0.1]),
            row("c", Validation, Mode::Classical, [1.0, 1.0, 1.0]),
        ];
        let r = set_ratios(&rows);
        assert_eq!(r.len(), 1, "validation has no MPC run");
        assert_eq!(r[0].scenarios, 2);
        assert!((r[0].geometric_mean[0] - 1.0).abs() < 1e-12);
        assert!((r[0].geometric_mean[1] - (0.8f64 * 0.2).sqrt()).abs() < 1e-12);
        assert!(r[0].geometric_mean[2].is_nan());
        assert_eq!(r[0].worst[0], Some(("b".to_string(), 2.0)));
        assert_eq!(r[0].worst[1], Some(("a".to_string(), 0.8)));
        assert_eq!(r[0].worst[2], None);
    }
}
