//! The objective and the hard limits shared by the tuning searches ([`crate::tune`] of the
//! classical washout, [`crate::tune_mpc`] of the MPC) over the training set.
//!
//! **Feasible** means, on *every* scenario (closed loop of [`crate::closed_loop`], true inverse
//! kinematics):
//! * no tick with a leg outside its stroke (`stroke_violations == 0`) and at most
//!   [`STROKE_MARGIN`] of the stroke used (`max_stroke_fraction <= 0.95`),
//! * no tick outside a per-axis pose limit (`pose_limit_violations == 0`),
//! * false rotation at most the tilt-rate limit plus [`FALSE_RATE_TOLERANCE_DEG_S`]
//!   (`max_false_rotation_rate_deg_s <= 3.01` with the fixed 3 deg/s limit),
//! * piston speed within the platform's `max_speed`,
//! * every controller output finite.
//!
//! **Objective** among feasible candidates, m/s² (means over the scenarios `s`; perceived
//! specific force, simulator against vehicle, through the vestibular model of `[perception]`):
//!
//! ```text
//! J = J_xy + HEAVE_WEIGHT J_z + WRONG_WEIGHT J_wrong
//! J_xy    = mean_s (rmse_fx + rmse_fy) / 2
//! J_z     = mean_s rmse_fz
//! J_wrong = mean_s (wrong_peak_fx + wrong_peak_fy) / 2
//! ```
//!
//! * [`HEAVE_WEIGHT`] `= 0.5`: the heave error counts as much as each horizontal axis does in
//!   `J_xy`. The split frequency is shared by the three translational channels, so heave and the
//!   horizontal cues are traded against each other in one objective, not chosen one after the
//!   other.
//! * [`WRONG_WEIGHT`] `= 0.1`: a cue in the wrong direction (the simulator's perceived force
//!   opposite to the vehicle's, both beyond `[perception] error_threshold`,
//!   `Summary::wrong_peak_perceived_f`) is penalised by its peak, the strength of the false cue
//!   as felt: a wrong peak of 1 m/s² on both axes of every scenario costs as much as 0.1 m/s² of
//!   RMSE on both. The peak is one tick's value where the RMSE averages the whole run, hence
//!   the small weight, so that a setting that halves the worst false cues may cost a few per
//!   cent of RMSE. The peak rather than the time: the time grows with the length of a drive,
//!   and a short strong false cue is what is noticed. Heave is not in `J_wrong`: the sign of a
//!   heave cue is that of its deviation from the perceived gravity, and penalising it would
//!   again favour a still platform in z.
//!
//! Candidates whose objective lies within [`TIE_TOLERANCE`] (relative) of the best are ties.
use washout_cueing::{CueingConfig, CueingError, Mode};

use crate::closed_loop::{simulate, SimError, SimOptions};
use crate::load::Loaded;
use crate::metrics::Summary;
use crate::parallel::map_in_order;

/// Largest stroke fraction allowed (a 5 % margin to the limits).
pub const STROKE_MARGIN: f64 = 0.95;
/// False rotation allowed beyond the tilt-rate limit, deg/s (numerical slack).
pub const FALSE_RATE_TOLERANCE_DEG_S: f64 = 0.01;
/// Tilt-rate limit of the searches, deg/s (the false-rotation limit of the violation measure).
pub const TILT_RATE_LIMIT_DEG_S: f64 = 3.0;
/// Relative tolerance within which two objective values are a tie.
pub const TIE_TOLERANCE: f64 = 2e-3;
/// Weight of `J_z`, the heave RMSE, in the objective ([`Evaluation::j`]; module documentation).
pub const HEAVE_WEIGHT: f64 = 0.5;
/// Weight of `J_wrong`, the wrong-direction peak, in the objective ([`Evaluation::j`]; module
/// documentation).
pub const WRONG_WEIGHT: f64 = 0.1;

/// Why an evaluation or a search failed.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// A closed-loop run of a candidate.
    #[error("{scenario}: {source}")]
    Run {
        /// The scenario's name.
        scenario: String,
        /// Cause.
        source: Box<SimError>,
    },
    /// Building a washout of a candidate, or a candidate's invalid value.
    #[error(transparent)]
    Cueing(#[from] CueingError),
    /// Encoding a tuned table as TOML.
    #[error("cannot encode the tuned table as TOML: {0}")]
    Toml(#[from] toml::ser::Error),
}

/// The figures of one candidate over the library.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The objective `J = J_xy + HEAVE_WEIGHT J_z + WRONG_WEIGHT J_wrong`, m/s² (module
    /// documentation); infinite when a term is not finite.
    pub j: f64,
    /// `J_xy`, mean of `(rmse_fx + rmse_fy) / 2`, m/s².
    pub j_xy: f64,
    /// `J_z`, mean of `rmse_fz`, m/s².
    pub j_z: f64,
    /// `J_wrong`, mean of `(wrong_peak_fx + wrong_peak_fy) / 2`, m/s².
    pub j_wrong: f64,
    /// Constraint violation measure, 0 when feasible: the sum over scenarios of
    /// `max(0, stroke_fraction - 0.95) + 0.01 (stroke + pose + non-finite ticks)
    /// + max(0, false_rate - 3.01)/3 + max(0, piston_speed/max_speed - 1)`.
    pub violation: f64,
    /// Per-scenario summaries.
    pub summaries: Vec<Summary>,
}

impl Evaluation {
    /// The objective's terms over `summaries` (one per scenario) with the violation measure
    /// `violation` (their sum of [`violation`]).
    pub fn new(summaries: Vec<Summary>, violation: f64) -> Evaluation {
        let n = summaries.len().max(1) as f64;
        let mean = |g: &dyn Fn(&Summary) -> f64| {
            let m = summaries.iter().map(g).sum::<f64>() / n;
            if m.is_finite() {
                m
            } else {
                f64::INFINITY
            }
        };
        let j_xy = mean(&|s| 0.5 * (s.rmse_perceived_f[0] + s.rmse_perceived_f[1]));
        let j_z = mean(&|s| s.rmse_perceived_f[2]);
        let j_wrong = mean(&|s| 0.5 * (s.wrong_peak_perceived_f[0] + s.wrong_peak_perceived_f[1]));
        Evaluation {
            j: j_xy + HEAVE_WEIGHT * j_z + WRONG_WEIGHT * j_wrong,
            j_xy,
            j_z,
            j_wrong,
            violation,
            summaries,
        }
    }

    /// Whether every constraint holds on every scenario.
    pub fn feasible(&self) -> bool {
        self.violation == 0.0
    }

    /// `feasible`, or the violation measure, for a log line.
    pub fn feasibility(&self) -> String {
        if self.feasible() {
            "feasible".into()
        } else {
            format!("violation {:.3}", self.violation)
        }
    }

    /// The objective's value and its terms, for a log line.
    pub fn terms(&self) -> String {
        format!(
            "J {:.4} (J_xy {:.4} J_z {:.4} J_wrong {:.4})",
            self.j, self.j_xy, self.j_z, self.j_wrong
        )
    }
}

/// The violation measure of one run (0 = inside every limit); see [`Evaluation::violation`].
pub fn violation(s: &Summary, max_speed: f64, tilt_rate_limit_deg_s: f64) -> f64 {
    let mut v = (s.max_stroke_fraction - STROKE_MARGIN).max(0.0);
    v += 0.01 * (s.stroke_violations + s.pose_limit_violations + s.non_finite_outputs) as f64;
    v += (s.max_false_rotation_rate_deg_s - tilt_rate_limit_deg_s - FALSE_RATE_TOLERANCE_DEG_S)
        .max(0.0)
        / 3.0;
    v += (s.max_piston_speed / max_speed - 1.0).max(0.0);
    if !s.max_stroke_fraction.is_finite() || !s.max_false_rotation_rate_deg_s.is_finite() {
        v += 1.0;
    }
    v
}

/// Evaluate `mode` on every loaded scenario, each scenario's configuration changed by
/// `configure`; the false-rotation limit of the violation measure is `tilt_rate_limit_deg_s`.
pub fn evaluate_mode(
    scenarios: &[Loaded],
    mode: Mode,
    tilt_rate_limit_deg_s: f64,
    jobs: usize,
    configure: &(dyn Fn(&mut CueingConfig) + Sync),
) -> Result<Evaluation, TuneError> {
    let run = |l: &Loaded| -> Result<Summary, TuneError> {
        let mut config = l.config.clone();
        configure(&mut config);
        simulate(
            &l.name,
            &l.trace,
            &l.platform,
            &config,
            mode,
            &SimOptions::default(),
        )
        .map(|r| r.summary)
        .map_err(|source| TuneError::Run {
            scenario: l.name.clone(),
            source: Box::new(source),
        })
    };
    let results: Vec<Result<Summary, TuneError>> = map_in_order(scenarios, jobs, run, &|_| {});
    let summaries = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let viol = summaries
        .iter()
        .zip(scenarios)
        .map(|(s, l)| violation(s, l.platform.max_speed, tilt_rate_limit_deg_s))
        .sum::<f64>();
    Ok(Evaluation::new(summaries, viol))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `J` of two scenarios worked by hand: the means of the horizontal RMSE, of the heave RMSE
    /// and of the horizontal wrong-direction peaks (heave's peak is not a term).
    #[test]
    fn objective_hand_worked() {
        let s1 = Summary {
            rmse_perceived_f: [0.4, 0.2, 0.1],
            wrong_peak_perceived_f: [1.0, 0.0, 3.0],
            ..Summary::default()
        };
        let s2 = Summary {
            rmse_perceived_f: [0.6, 0.4, 0.5],
            wrong_peak_perceived_f: [0.0, 2.0, 0.0],
            ..Summary::default()
        };
        let e = Evaluation::new(vec![s1.clone(), s2], 0.0);
        // J_xy = (0.3 + 0.5) / 2, J_z = (0.1 + 0.5) / 2, J_wrong = (0.5 + 1.0) / 2.
        assert!((e.j_xy - 0.4).abs() < 1e-12);
        assert!((e.j_z - 0.3).abs() < 1e-12);
        assert!((e.j_wrong - 0.75).abs() < 1e-12);
        assert!((e.j - (0.4 + HEAVE_WEIGHT * 0.3 + WRONG_WEIGHT * 0.75)).abs() < 1e-12);
        assert!(
            (e.j - 0.625).abs() < 1e-12,
            "the documented weights 0.5 and 0.1"
        );
        assert!(e.feasible());
        let bad = Summary {
            rmse_perceived_f: [f64::NAN, 0.0, 0.0],
            ..Summary::default()
        };
        let e = Evaluation::new(vec![s1, bad], 0.3);
        assert_eq!(e.j, f64::INFINITY);
        assert!(!e.feasible());
    }

    /// Each limit of the violation measure, worked by hand: a run inside every limit scores 0,
    /// each excess adds its documented term.
    #[test]
    fn violation_hand_worked() {
        let inside = Summary {
            max_stroke_fraction: STROKE_MARGIN,
            max_false_rotation_rate_deg_s: 3.0 + FALSE_RATE_TOLERANCE_DEG_S,
            max_piston_speed: 0.5,
            ..Summary::default()
        };
        assert_eq!(violation(&inside, 0.5, 3.0), 0.0);
        let outside = Summary {
            max_stroke_fraction: 1.05,
            stroke_violations: 3,
            pose_limit_violations: 1,
            max_false_rotation_rate_deg_s: 4.01,
            max_piston_speed: 0.6,
            ..Summary::default()
        };
        // 0.1 (stroke) + 0.04 (4 ticks) + 1/3 (false rotation) + 0.2 (speed).
        let v = violation(&outside, 0.5, 3.0);
        assert!((v - (0.1 + 0.04 + 1.0 / 3.0 + 0.2)).abs() < 1e-12, "{v}");
        let nan = Summary {
            max_stroke_fraction: f64::NAN,
            ..inside
        };
        assert!(violation(&nan, 0.5, 3.0) >= 1.0);
    }
}
