//! `washout tune --predictor`: the MPC's reference prediction fitted on the training scenarios
//! (`washout_sim::predictor_fit`), printed; the linear predictor's table `[mpc.predictor]`
//! written into `--out` (replacing the table there and keeping the rest of the file; a new file
//! is a config layered over the baseline), with its prediction error per grid step beside the
//! decay predictor's on the training and the validation scenarios.
//!
//! ```text
//! cargo run --release -- tune --predictor linear --out problems/configs/default.toml
//! ```
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use washout_sim::compare::stem;
use washout_sim::predictor_fit::{
    decay_and_linear, error_report, fit_decay_training, fit_training, horizon_grid,
    predictor_table, SetError,
};
use washout_sim::splice::splice_table;
use washout_sim::training::Sets;

use crate::run::AppError;

/// Which reference predictor `washout tune --predictor` fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PredictorKind {
    /// Decay and trend time constants per channel.
    Decay,
    /// The linear predictor of the channels' values and low-passes.
    Linear,
}

/// A time constant for a TOML value: `inf` for an infinite one.
pub fn fmt_tau(v: f64) -> String {
    if v.is_infinite() {
        "inf".into()
    } else {
        format!("{v:?}")
    }
}

fn stems(files: &[&PathBuf]) -> String {
    files.iter().map(|f| stem(f)).collect::<Vec<_>>().join(", ")
}

/// `washout tune --predictor`: the fitted decay-and-trend prediction per channel.
pub fn decay_main(sets: &Sets) -> Result<(), AppError> {
    eprintln!(
        "fitting the reference prediction on {} training scenarios: {}",
        sets.training.len(),
        stems(&sets.training_files.iter().collect::<Vec<_>>())
    );
    let fits = fit_decay_training(&sets.training)?;
    println!("channel   decay_s  trend_s  mse        mse_hold   change%");
    for (name, f) in ["f_x", "f_y", "f_z", "w_roll", "w_pitch", "w_yaw"]
        .iter()
        .zip(&fits)
    {
        println!(
            "{name:<8} {:>8} {:>8} {:<10.4e} {:<10.4e} {:+.1}",
            fmt_tau(f.decay_s),
            f.trend_s,
            f.error,
            f.hold_error,
            if f.hold_error > 0.0 {
                100.0 * (f.error - f.hold_error) / f.hold_error
            } else {
                0.0
            }
        );
    }
    let list = |v: Vec<String>| v.join(", ");
    println!("\n[mpc]");
    println!(
        "reference_decay_s = [{}]",
        list(fits.iter().map(|f| fmt_tau(f.decay_s)).collect())
    );
    println!(
        "reference_trend_s = [{}]",
        list(fits.iter().map(|f| format!("{:?}", f.trend_s)).collect())
    );
    Ok(())
}

/// `washout tune --predictor linear`.
pub fn linear_main(sets: &Sets, out: Option<&Path>) -> Result<(), AppError> {
    let training = &sets.training;
    let unweighted: Vec<&PathBuf> = training
        .iter()
        .zip(&sets.training_files)
        .filter(|(l, _)| l.prediction_weight == 0.0)
        .map(|(_, f)| f)
        .collect();
    eprintln!(
        "fitting the linear predictor on {} training scenarios ({} with weight 0: {})",
        training.len(),
        unweighted.len(),
        stems(&unweighted)
    );
    let fitted = fit_training(training)?;
    let grid = horizon_grid(training)?;
    let [decay, linear] = decay_and_linear(&training[0].config.mpc, &fitted);
    let report = format_report(&error_report(
        &grid,
        &decay,
        &linear,
        training,
        &sets.validation,
    ));
    print!("{report}");
    let table = predictor_table(&fitted, &report)?;
    match out {
        Some(path) => {
            let text = if path.exists() {
                let doc =
                    std::fs::read_to_string(path).map_err(|e| AppError::io("read", path, e))?;
                splice_table(&doc, "mpc.predictor", &table)
            } else {
                format!(
                    "# The MPC's linear reference predictor, layered over default.toml.\n\n\
                     [mpc]\nreference_model = \"linear\"\n\n{table}"
                )
            };
            washout_cueing::CueingConfig::from_toml_str(&text, &path.display().to_string())?;
            std::fs::write(path, &text).map_err(|e| AppError::io("write", path, e))?;
            println!("wrote {}", path.display());
        }
        None => print!("{table}"),
    }
    Ok(())
}

/// The prediction error report: per set and grid step the RMS error of f_x and f_y, the decay
/// predictor's against the linear one's.
fn format_report(sets: &[SetError]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "prediction error per step, RMS m/s² (decay predictor of reference_decay_s -> linear predictor)"
    );
    for set in sets {
        let _ = writeln!(s, "{} ({} scenarios):", set.set, set.scenarios);
        let _ = writeln!(s, "  step  t_s     f_x               f_y");
        for (j, e) in set.steps.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {j:>4}  {:<6.3}  {:.3} -> {:.3}    {:.3} -> {:.3}",
                e.t_s, e.before[0], e.after[0], e.before[1], e.after[1]
            );
        }
    }
    s
}
