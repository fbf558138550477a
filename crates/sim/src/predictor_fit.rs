//! The MPC's reference prediction fitted on a training set (`washout tune --predictor`): the
//! decay form per channel ([`fit_decay_training`], method [`crate::predictor::fit`]) or the
//! linear predictor ([`fit_training`], method [`crate::predictor::fit_linear`], each scenario
//! weighted by its `prediction_weight`), for the horizon grid of the first scenario's `[mpc]`;
//! the prediction error per grid step of both predictors on the protocol's sets
//! ([`error_report`]), and the fitted predictor as a `[mpc.predictor]` table
//! ([`predictor_table`]).
use std::fmt::Write as _;

use washout_cueing::mpc::config::ReferenceModel;
use washout_cueing::mpc::linear::LinearPredictorConfig;
use washout_cueing::mpc::reference::ReferencePredictor;
use washout_cueing::mpc::{MpcConfig, MpcWashout};
use washout_cueing::CueingError;
use washout_scenario::VehicleTrace;

use crate::load::Loaded;
use crate::predictor::{fit, fit_linear, prediction_error_per_step, ChannelFit, FitError};

/// Ridge of the linear fit, relative to the mean diagonal of the normal equations.
pub const RIDGE: f64 = 1e-3;
/// Every this many ticks one sample of the linear fit (100 Hz drives: 50 Hz).
pub const STRIDE: usize = 2;

/// Why a predictor could not be fitted or written.
#[derive(Debug, thiserror::Error)]
pub enum PredictorFitError {
    /// No training scenario was given.
    #[error("no training scenario to fit the prediction on")]
    NoTraining,
    /// The first scenario's `[mpc]` does not build (its horizon grid is needed).
    #[error(transparent)]
    Cueing(#[from] CueingError),
    /// The linear fit itself.
    #[error("fitting the linear predictor: {0}")]
    Fit(#[from] FitError),
    /// Encoding the predictor as TOML.
    #[error("cannot encode the predictor as TOML: {0}")]
    Toml(#[from] toml::ser::Error),
}

/// The step lengths of the MPC's prediction grid (s) for the first scenario's `[mpc]`, its
/// platform and tick.
pub fn horizon_grid(training: &[Loaded]) -> Result<Vec<f64>, PredictorFitError> {
    let first = training.first().ok_or(PredictorFitError::NoTraining)?;
    Ok(MpcWashout::new(&first.config.mpc, &first.platform, first.trace.dt)?.grid())
}

/// The decay and trend constants of every channel fitted to the training scenarios' vehicle
/// motion, from the first scenario's `[mpc]`.
pub fn fit_decay_training(training: &[Loaded]) -> Result<[ChannelFit; 6], PredictorFitError> {
    let grid = horizon_grid(training)?;
    let traces: Vec<VehicleTrace> = training.iter().map(|l| l.trace.clone()).collect();
    Ok(fit(&traces, &training[0].config.mpc, &grid))
}

/// The linear predictor fitted on `training` (each scenario weighted by its
/// `prediction_weight`) for the grid of the first scenario's `[mpc]`, with [`RIDGE`] and
/// [`STRIDE`].
pub fn fit_training(training: &[Loaded]) -> Result<LinearPredictorConfig, PredictorFitError> {
    let grid = horizon_grid(training)?;
    let weighted: Vec<(&VehicleTrace, f64)> = training
        .iter()
        .map(|l| (&l.trace, l.prediction_weight))
        .collect();
    Ok(fit_linear(
        &weighted,
        &training[0].config.mpc,
        &grid,
        &LinearPredictorConfig::zeros(),
        RIDGE,
        STRIDE,
    )?)
}

/// `base` predicting with the decay form, and with the linear predictor `fitted`.
pub fn decay_and_linear(base: &MpcConfig, fitted: &LinearPredictorConfig) -> [MpcConfig; 2] {
    [
        MpcConfig {
            reference_model: ReferenceModel::Decay,
            ..base.clone()
        },
        MpcConfig {
            reference_model: ReferenceModel::Linear,
            predictor: Some(fitted.clone()),
            ..base.clone()
        },
    ]
}

/// The RMS prediction error of `f_x` and `f_y` at one grid step, m/s².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepError {
    /// The step's time ahead, s.
    pub t_s: f64,
    /// The first predictor's error, `[f_x, f_y]`.
    pub before: [f64; 2],
    /// The second predictor's error, `[f_x, f_y]`.
    pub after: [f64; 2],
}

/// The prediction errors of one set of scenarios, per grid step.
#[derive(Debug, Clone, PartialEq)]
pub struct SetError {
    /// Which set: `training`, `validation`, or `validation, prediction_weight 0
    /// (high-passed)`.
    pub set: &'static str,
    /// Scenarios in it.
    pub scenarios: usize,
    /// Per grid step.
    pub steps: Vec<StepError>,
}

/// Per set (the training and the validation scenarios with a positive `prediction_weight`, and
/// the validation scenarios with weight 0) and grid step `grid` (step lengths, s): the RMS
/// prediction error of `f_x` and `f_y` of `before`'s predictor and of `after`'s. Empty sets are
/// left out.
pub fn error_report(
    grid: &[f64],
    before: &MpcConfig,
    after: &MpcConfig,
    training: &[Loaded],
    validation: &[Loaded],
) -> Vec<SetError> {
    let pick = |set: &[Loaded], weighted: bool| -> Vec<VehicleTrace> {
        set.iter()
            .filter(|l| (l.prediction_weight > 0.0) == weighted)
            .map(|l| l.trace.clone())
            .collect()
    };
    let sets = [
        ("training", pick(training, true)),
        ("validation", pick(validation, true)),
        (
            "validation, prediction_weight 0 (high-passed)",
            pick(validation, false),
        ),
    ];
    sets.into_iter()
        .filter(|(_, traces)| !traces.is_empty())
        .map(|(set, traces)| {
            let b = prediction_error_per_step(&traces, before, grid);
            let a = prediction_error_per_step(&traces, after, grid);
            let p = ReferencePredictor::new(before, traces[0].dt, grid);
            let steps = b
                .iter()
                .zip(&a)
                .enumerate()
                .map(|(j, (b, a))| StepError {
                    t_s: p.step_time(j),
                    before: [b[0], b[1]],
                    after: [a[0], a[1]],
                })
                .collect();
            SetError {
                set,
                scenarios: traces.len(),
                steps,
            }
        })
        .collect()
}

/// The fitted predictor's table `[mpc.predictor]`, with the command that generates it and the
/// lines of `comment` as comments under its header.
pub fn predictor_table(
    fitted: &LinearPredictorConfig,
    comment: &str,
) -> Result<String, PredictorFitError> {
    #[derive(serde::Serialize)]
    struct Mpc<'a> {
        predictor: &'a LinearPredictorConfig,
    }
    #[derive(serde::Serialize)]
    struct Doc<'a> {
        mpc: Mpc<'a>,
    }
    let table = toml::to_string(&Doc {
        mpc: Mpc { predictor: fitted },
    })?;
    // The document's only table: its header `[mpc.predictor]`, then its keys.
    let (header, body) = table.split_once('\n').unwrap_or((&table, ""));
    let mut text = format!(
        "{header}\n\
         # The MPC's linear reference predictor (crates/cueing/src/mpc/linear.rs). Generated by\n\
         #     cargo run --release -- tune --predictor linear --out <this file>\n\
         # (ridge fit on the training scenarios, each weighted by its `prediction_weight`).\n",
    );
    for line in comment.lines() {
        let _ = writeln!(text, "# {line}");
    }
    text.push_str(body);
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::training::repository_sets;

    /// The committed `[mpc.predictor]` of `problems/configs/default.toml` is what its command
    /// (`washout tune --predictor linear --out problems/configs/default.toml`) fits on today's
    /// training set.
    #[test]
    fn the_committed_linear_predictor_reproduces_from_its_command() {
        let training = repository_sets().training;
        let committed = washout_cueing::CueingConfig::baseline()
            .mpc
            .predictor
            .expect("default.toml has [mpc.predictor]");
        let fitted = fit_training(&training).unwrap();
        for c in 0..6 {
            for (a, b) in fitted
                .channel(c)
                .iter()
                .flatten()
                .zip(committed.channel(c).iter().flatten())
            {
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                    "channel {c}: fitted {a} committed {b}: rerun the command"
                );
            }
        }
        assert_eq!(fitted.lowpass_s, committed.lowpass_s);
        assert_eq!(fitted.basis_s, committed.basis_s);
    }

    /// The report's figures are the per-step errors of each predictor on each set, and the
    /// table it is written into parses back to the fitted predictor.
    #[test]
    fn the_report_and_the_table_of_a_fit() {
        let sets = repository_sets();
        // Two real drives, every channel excited, and the phone trip of weight 0.
        let pick = |loaded: Vec<Loaded>, files: &[std::path::PathBuf], stems: &[&str]| {
            loaded
                .into_iter()
                .zip(files)
                .filter(|(_, f)| stems.contains(&crate::compare::stem(f).as_str()))
                .map(|(l, _)| l)
                .collect::<Vec<Loaded>>()
        };
        let training = pick(
            sets.training,
            &sets.training_files,
            &[
                "kitti-2011_09_26_drive_0022",
                "kitti-2011_09_26_drive_0036",
                "real-dbd-17",
            ],
        );
        let validation = pick(
            sets.validation,
            &sets.validation_files,
            &["kitti-2011_09_26_drive_0117"],
        );
        assert_eq!((training.len(), validation.len()), (3, 1));
        let fitted = fit_training(&training).unwrap();
        let grid = horizon_grid(&training).unwrap();
        let [decay, linear] = decay_and_linear(&training[0].config.mpc, &fitted);
        let report = error_report(&grid, &decay, &linear, &training, &validation);
        let weighted: Vec<VehicleTrace> = training
            .iter()
            .filter(|l| l.prediction_weight > 0.0)
            .map(|l| l.trace.clone())
            .collect();
        let first = &report[0];
        assert_eq!(first.set, "training");
        assert_eq!(first.scenarios, weighted.len());
        assert_eq!(first.steps.len(), grid.len());
        let expected = prediction_error_per_step(&weighted, &linear, &grid);
        for (s, e) in first.steps.iter().zip(&expected) {
            assert_eq!(s.after, [e[0], e[1]]);
        }
        assert!(first.steps.windows(2).all(|w| w[0].t_s < w[1].t_s));
        assert_eq!(report.iter().map(|s| s.scenarios).sum::<usize>(), {
            let w0 = training
                .iter()
                .filter(|l| l.prediction_weight == 0.0)
                .count();
            training.len() + validation.len() - w0
        });
        let table = predictor_table(&fitted, "a comment\nsecond line").unwrap();
        assert!(table.starts_with("[mpc.predictor]\n"));
        assert!(table.contains("# a comment\n# second line\n"));
        let doc = format!("[mpc]\nreference_model = \"linear\"\n\n{table}");
        let cfg = washout_cueing::CueingConfig::from_toml_str(&doc, "table").unwrap();
        assert_eq!(cfg.mpc.predictor, Some(fitted));
    }
}
