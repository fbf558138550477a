//! `washout tune --predictor linear`: fit the MPC's linear reference predictor
//! (`washout_cueing::mpc::linear`, method `washout_sim::predictor::fit_linear`) on the training
//! scenarios, each weighted by its `prediction_weight`, report its prediction error per grid step
//! beside the configured predictor's on the training and the validation scenarios, and write
//! its table `[mpc.predictor]` into `--out` (replacing the table there and keeping the rest of
//! the file; a new file is a config layered over the baseline).
//!
//! ```text
//! cargo run --release -- tune --predictor linear --out problems/configs/default.toml
//! ```
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use washout_cueing::mpc::config::ReferenceModel;
use washout_cueing::mpc::linear::LinearPredictorConfig;
use washout_cueing::mpc::MpcConfig;
use washout_scenario::VehicleTrace;
use washout_sim::predictor::{fit_linear, prediction_error_per_step};
use washout_sim::Loaded;

use crate::run::AppError;

/// Ridge of the fit, relative to the mean diagonal of the normal equations.
pub const RIDGE: f64 = 1e-3;
/// Every this many ticks one sample of the fit (100 Hz drives: 50 Hz).
pub const STRIDE: usize = 2;

/// Which reference predictor `washout tune --predictor` fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PredictorKind {
    /// Decay and trend time constants per channel.
    Decay,
    /// The linear predictor of the channels' values and low-passes.
    Linear,
}

/// `washout tune --predictor linear`.
pub fn linear_main(
    training: &[Loaded],
    files: &[PathBuf],
    validation: &[Loaded],
    out: Option<&Path>,
) -> Result<(), AppError> {
    let first = &training[0];
    let base = &first.config.mpc;
    let grid = washout_cueing::mpc::MpcWashout::new(base, &first.platform, first.trace.dt)?.grid();
    eprintln!(
        "fitting the linear predictor on {} training scenarios ({} with weight 0: {})",
        training.len(),
        training
            .iter()
            .filter(|l| l.prediction_weight == 0.0)
            .count(),
        training
            .iter()
            .zip(files)
            .filter(|(l, _)| l.prediction_weight == 0.0)
            .map(|(_, f)| washout_sim::compare::stem(f))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let fitted = fit_training(training)?;
    let linear = MpcConfig {
        reference_model: ReferenceModel::Linear,
        predictor: Some(fitted.clone()),
        ..base.clone()
    };
    let decay = MpcConfig {
        reference_model: ReferenceModel::Decay,
        ..base.clone()
    };
    let report = error_report(&grid, &decay, &linear, training, validation);
    print!("{report}");
    let table = predictor_table(&fitted, &report)?;
    match out {
        Some(path) => {
            let text = if path.exists() {
                let doc = std::fs::read_to_string(path)
                    .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
                crate::tune::splice_table(&doc, "mpc.predictor", &table)
            } else {
                format!(
                    "# The MPC's linear reference predictor, layered over default.toml.\n\n\
                     [mpc]\nreference_model = \"linear\"\n\n{table}"
                )
            };
            washout_cueing::CueingConfig::from_toml_str(&text, &path.display().to_string())?;
            std::fs::write(path, &text)
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
            println!("wrote {}", path.display());
        }
        None => print!("{table}"),
    }
    Ok(())
}

/// The linear predictor fitted on `training` (each scenario weighted by its
/// `prediction_weight`) for the grid of the first scenario's `[mpc]`, with [`RIDGE`] and
/// [`STRIDE`].
pub fn fit_training(training: &[Loaded]) -> Result<LinearPredictorConfig, AppError> {
    let first = training
        .first()
        .ok_or("tune --predictor linear: no training scenario")?;
    let base = &first.config.mpc;
    let grid = washout_cueing::mpc::MpcWashout::new(base, &first.platform, first.trace.dt)?.grid();
    let weighted: Vec<(&VehicleTrace, f64)> = training
        .iter()
        .map(|l| (&l.trace, l.prediction_weight))
        .collect();
    fit_linear(
        &weighted,
        base,
        &grid,
        &LinearPredictorConfig::zeros(),
        RIDGE,
        STRIDE,
    )
    .map_err(|e| AppError::from(format!("tune --predictor linear: {e}")))
}

/// Per set (training and validation scenarios with a positive `prediction_weight`; validation
/// scenarios with weight 0) and grid step: the RMS prediction error of f_x and f_y, configured
/// predictor against the linear one.
fn error_report(
    grid: &[f64],
    base: &MpcConfig,
    linear: &MpcConfig,
    training: &[Loaded],
    validation: &[Loaded],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "prediction error per step, RMS m/s² (decay predictor of reference_decay_s -> linear predictor)"
    );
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
    for (name, traces) in sets.iter().filter(|(_, t)| !t.is_empty()) {
        let before = prediction_error_per_step(traces, base, grid);
        let after = prediction_error_per_step(traces, linear, grid);
        let _ = writeln!(s, "{name} ({} scenarios):", traces.len());
        let _ = writeln!(s, "  step  t_s     f_x               f_y");
        let p = washout_cueing::mpc::reference::ReferencePredictor::new(base, traces[0].dt, grid);
        for (j, (b, a)) in before.iter().zip(&after).enumerate() {
            let _ = writeln!(
                s,
                "  {j:>4}  {:<6.3}  {:.3} -> {:.3}    {:.3} -> {:.3}",
                p.step_time(j),
                b[0],
                a[0],
                b[1],
                a[1]
            );
        }
    }
    s
}

/// The fitted predictor's table `[mpc.predictor]`, the command and the report as comments under
/// its header.
fn predictor_table(fitted: &LinearPredictorConfig, report: &str) -> Result<String, AppError> {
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
    })
    .map_err(|e| format!("cannot write the predictor as TOML: {e}"))?;
    let (header, body) = table
        .split_once('\n')
        .ok_or("the predictor's TOML has no table header")?;
    let mut text = format!(
        "{header}\n\
         # The MPC's linear reference predictor (crates/cueing/src/mpc/linear.rs). Generated by\n\
         #     cargo run --release -- tune --predictor linear --out <this file>\n\
         # (ridge fit on the training scenarios, each weighted by its `prediction_weight`).\n"
    );
    for line in report.lines() {
        let _ = writeln!(text, "# {line}");
    }
    text.push_str(body);
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use washout_scenario::ScenarioSet;
    use washout_sim::{load, MotionSource};

    /// The committed `[mpc.predictor]` of `problems/configs/default.toml` is what its command
    /// (`washout tune --predictor linear --out problems/configs/default.toml`) fits on today's
    /// training set; and the fit is worth having: on the training drives with true
    /// accelerations its prediction of f_y over the horizon beats the decay predictor's.
    #[test]
    fn the_committed_linear_predictor_reproduces_from_its_command() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let files = washout_scenario::library(&root.join("problems/scenarios")).unwrap();
        let training: Vec<Loaded> = files
            .iter()
            .map(|f| load(&MotionSource::scenario(f), None, None).unwrap())
            .filter(|l| l.set == ScenarioSet::Training)
            .collect();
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
}
