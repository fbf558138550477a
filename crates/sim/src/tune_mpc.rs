//! A coordinate search of the MPC's main parameters on the training set (`washout tune --mode
//! mpc`), with the objective and the hard limits of [`crate::objective`]:
//! `J = J_xy + 0.5 J_z + 0.1 J_wrong`, the mean over the scenarios of the perceived
//! specific-force RMSE of x and y (`(rmse_fx + rmse_fy) / 2`), plus half the heave RMSE, plus a
//! tenth of the wrong-direction peak of x and y (`(wrong_peak_fx + wrong_peak_fy) / 2`), among
//! candidates that keep every scenario inside the stroke (5 % margin), the pose limits, the
//! 3 deg/s false rotation (+0.01) and the piston speed. The parameters, in sweep order, with
//! their grids:
//!
//! | parameter | grid |
//! | --- | --- |
//! | the prediction model: 1 = reduced (`reduced_vestibular`, fast poles cut at 20 rad/s), 2 = reduced without the fast-pole cut (`reduced_fast_pole_rad_s = inf`: the otoliths' 16 ms pole kept, only the slow adaptation pairs dropped), 0 = full order | 1, 2, 0 |
//! | `weights.perceived_f` x and y | 0.5, 1, 2, 4, 8 |
//! | `weights.position` x and y | 1, 2, 4 |
//! | `weights.perceived_discount_s` | 0.5, 1, 2 s |
//! | `horizon_s` | 2, 2.5, 3 s |
//! | `steps` | 4, 5 (6 and more miss the per-tick time target on the reference machine: docs/benchmarks.md; a faster rig computer may set more in its config) |
//! | `reference_decay_s` f_x | 0.8, 1.2, 2, 3, 5 s |
//! | `reference_decay_s` f_y | 0.2, 0.3, 0.5, 0.8, 1.2 s |
//! | `weights.perceived_f` z (heave) | 0.5, 1, 2, 4, 8 |
//! | `weights.position` z (heave washout) | 1, 2, 4 |
//!
//! The two decays are the reference prediction's decay of the longitudinal and lateral specific
//! force (with the linear predictor, `reference_model = "linear"`, they are not used and not
//! searched): `washout tune --predictor` fits them to the open-loop prediction error
//! ([`crate::predictor`]), which weighs every error alike; what the closed loop needs of
//! the prediction is judged here by `J` itself (its wrong-direction term included: a decay that
//! predicts a braking as lasting past the stop keeps cueing it after the vehicle stopped). The
//! heave weights are the z part of `J`.
//!
//! The grids are small: one candidate is a full MPC run over the training set, minutes on 2
//! cores. The search starts from the configuration given (the baseline's `[mpc]`, or a config
//! file's, e.g. a fitted reference prediction from `washout tune --predictor`). A candidate
//! replaces the current value only when it lowers `J` by more than [`TIE_TOLERANCE`]
//! (relative), so ties keep the starting point; no MPC run depends on the wall clock
//! (deterministic).
use washout_cueing::mpc::MpcConfig;
use washout_cueing::Mode;

use crate::load::Loaded;
use crate::objective::{
    evaluate_mode, Evaluation, TuneError, TIE_TOLERANCE, TILT_RATE_LIMIT_DEG_S,
};

/// One searched MPC parameter.
pub struct MpcParam {
    /// TOML key.
    pub name: &'static str,
    /// The values tried.
    pub grid: &'static [f64],
    get: fn(&MpcConfig) -> f64,
    set: fn(&mut MpcConfig, f64),
}

impl MpcParam {
    /// Whether the search tries this parameter from `c`: the decay constants are not used (so
    /// not searched) with the linear predictor.
    pub fn is_searched(&self, c: &MpcConfig) -> bool {
        !(c.linear_predictor().is_some() && self.name.starts_with("reference_decay_s"))
    }
}

/// The searched parameters in sweep order (module documentation).
pub fn mpc_params() -> Vec<MpcParam> {
    vec![
        MpcParam {
            name: "prediction model",
            grid: &[1.0, 2.0, 0.0],
            get: |c| match (
                c.reduced_vestibular,
                c.reduced_fast_pole_rad_s.is_infinite(),
            ) {
                (false, _) => 0.0,
                (true, false) => 1.0,
                (true, true) => 2.0,
            },
            set: |c, v| {
                c.reduced_vestibular = v != 0.0;
                c.reduced_fast_pole_rad_s = if v == 2.0 { f64::INFINITY } else { 20.0 };
            },
        },
        MpcParam {
            name: "weights.perceived_f[0..2]",
            grid: &[0.5, 1.0, 2.0, 4.0, 8.0],
            get: |c| c.weights.perceived_f[0],
            set: |c, v| c.weights.perceived_f[..2].fill(v),
        },
        MpcParam {
            name: "weights.position[0..2]",
            grid: &[1.0, 2.0, 4.0],
            get: |c| c.weights.position[0],
            set: |c, v| c.weights.position[..2].fill(v),
        },
        MpcParam {
            name: "weights.perceived_discount_s",
            grid: &[0.5, 1.0, 2.0],
            get: |c| c.weights.perceived_discount_s,
            set: |c, v| c.weights.perceived_discount_s = v,
        },
        MpcParam {
            name: "horizon_s",
            grid: &[2.0, 2.5, 3.0],
            get: |c| c.horizon_s,
            set: |c, v| c.horizon_s = v,
        },
        MpcParam {
            name: "steps",
            grid: &[4.0, 5.0],
            get: |c| c.steps as f64,
            set: |c, v| c.steps = v as usize,
        },
        MpcParam {
            name: "reference_decay_s[0]",
            grid: &[0.8, 1.2, 2.0, 3.0, 5.0],
            get: |c| c.reference_decay_s[0],
            set: |c, v| c.reference_decay_s[0] = v,
        },
        MpcParam {
            name: "reference_decay_s[1]",
            grid: &[0.2, 0.3, 0.5, 0.8, 1.2],
            get: |c| c.reference_decay_s[1],
            set: |c, v| c.reference_decay_s[1] = v,
        },
        MpcParam {
            name: "weights.perceived_f[2]",
            grid: &[0.5, 1.0, 2.0, 4.0, 8.0],
            get: |c| c.weights.perceived_f[2],
            set: |c, v| c.weights.perceived_f[2] = v,
        },
        MpcParam {
            name: "weights.position[2]",
            grid: &[1.0, 2.0, 4.0],
            get: |c| c.weights.position[2],
            set: |c, v| c.weights.position[2] = v,
        },
    ]
}

/// The outcome of [`search_mpc`].
pub struct MpcTuneResult {
    /// The tuned `[mpc]` table.
    pub config: MpcConfig,
    /// Its evaluation.
    pub evaluation: Evaluation,
    /// Candidates evaluated.
    pub evaluations: usize,
}

/// The coordinate search of the module documentation from `start`.
pub fn search_mpc(
    scenarios: &[Loaded],
    start: &MpcConfig,
    jobs: usize,
    max_sweeps: usize,
    mut progress: impl FnMut(&str),
) -> Result<MpcTuneResult, TuneError> {
    let eval = |c: &MpcConfig| {
        evaluate_mode(
            scenarios,
            Mode::Mpc,
            TILT_RATE_LIMIT_DEG_S,
            jobs,
            &|config| config.mpc = c.clone(),
        )
    };
    let mut current = start.clone();
    let mut best = eval(&current)?;
    let mut evaluations = 1;
    progress(&format!("start {} {}", best.terms(), best.feasibility()));
    for sweep in 1..=max_sweeps.max(1) {
        let mut changed = false;
        for p in mpc_params() {
            if !p.is_searched(&current) {
                continue;
            }
            let now = (p.get)(&current);
            for &v in p.grid.iter().filter(|v| **v != now) {
                let mut c = current.clone();
                (p.set)(&mut c, v);
                c.validate()?;
                let e = eval(&c)?;
                evaluations += 1;
                let better =
                    e.feasible() && (!best.feasible() || e.j < best.j * (1.0 - TIE_TOLERANCE));
                progress(&format!(
                    "sweep {sweep} {:<30} {:>6} {} {}{}",
                    p.name,
                    v,
                    e.terms(),
                    e.feasibility(),
                    if better { "  <- better" } else { "" }
                ));
                if better {
                    current = c;
                    best = e;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    Ok(MpcTuneResult {
        config: current,
        evaluation: best,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::{load, MotionSource};
    use std::path::Path;

    /// On a short step the search returns a feasible configuration no worse than its start, and
    /// it changes a value only for a real improvement.
    #[test]
    fn search_only_accepts_feasible_improvements() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/scenarios");
        let mut l = load(
            &MotionSource::scenario(&dir.join("accel-step.toml")),
            None,
            None,
        )
        .unwrap();
        l.trace.t.truncate(150);
        l.trace.accel.truncate(150);
        l.trace.omega.truncate(150);
        let start = l.config.mpc.clone();
        let scenarios = [l];
        let start_eval = evaluate_mode(&scenarios, Mode::Mpc, TILT_RATE_LIMIT_DEG_S, 1, &|c| {
            c.mpc = start.clone()
        })
        .unwrap();
        let mut lines = Vec::new();
        let res = search_mpc(&scenarios, &start, 1, 1, |s| lines.push(s.to_string())).unwrap();
        assert!(res.evaluation.feasible());
        assert!(res.evaluation.j <= start_eval.j);
        if res.config != start {
            assert!(res.evaluation.j < start_eval.j * (1.0 - TIE_TOLERANCE));
        }
        // One start line plus one per candidate value other than the current one.
        let candidates: usize = mpc_params()
            .iter()
            .filter(|p| p.is_searched(&start))
            .map(|p| p.grid.len() - 1)
            .sum();
        assert_eq!(res.evaluations, 1 + candidates);
        assert_eq!(lines.len(), 1 + candidates);
    }
}
