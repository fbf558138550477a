//! Fitting the MPC's reference prediction to recorded vehicle motion (`washout tune
//! --predictor`): per channel `[f_x, f_y, f_z − G, ω_roll, ω_pitch, ω_yaw]` the decay and trend
//! time constants of the closed form of [`washout_cueing::mpc::reference`]
//!
//! `y(t) = y(now) exp(−t/τ_decay) + ẏ τ_trend (1 − exp(−t/τ_trend))`
//!
//! that minimise the mean squared prediction error over the MPC's horizon on the given traces:
//! the conditional-mean predictor of a second-order (decay plus filtered trend) model of each
//! channel, identified from data. The error of tick k and grid step j compares the predictor's
//! step j with the actual reference at `t_k + step_time(j)` (nearest tick), weighted by the step
//! length `h_j` (a time integral over the horizon, as the MPC's cost is). Channels are
//! independent, so each is searched over its own grid.
//!
//! [`fit_linear`] fits the linear predictor of [`washout_cueing::mpc::linear`] (`washout tune
//! --predictor linear`) by ridge regression on the same error: per channel group the normal
//! equations of all (tick, step) pairs, each weighted by its trace's weight and `h_j`, with the
//! ridge `λ = ridge · trace(A) / n` (scale-free) on every coefficient.
use nalgebra::{DMatrix, DVector};
use washout_cueing::mpc::config::ReferenceModel;
use washout_cueing::mpc::linear::{
    LinearPrediction, LinearPredictorConfig, BASES, FEATURES, GROUPS, PER_CHANNEL,
};
use washout_cueing::mpc::reference::ReferencePredictor;
use washout_cueing::mpc::MpcConfig;
use washout_cueing::{CueInput, VehicleMotion};

use crate::closed_loop::vehicle_motions;
use washout_scenario::VehicleTrace;

/// Decay time constants searched, s (`inf` = hold).
pub const DECAY_GRID_S: [f64; 10] = [0.2, 0.3, 0.5, 0.8, 1.2, 2.0, 3.0, 5.0, 10.0, f64::INFINITY];
/// Trend time constants searched, s (0 = no trend).
pub const TREND_GRID_S: [f64; 6] = [0.0, 0.1, 0.2, 0.4, 0.8, 1.5];

/// The weighted mean squared prediction error per channel of `cfg`'s predictor on `traces`,
/// for the grid step lengths `h` (s; `MpcWashout::grid`).
pub fn prediction_error(traces: &[VehicleTrace], cfg: &MpcConfig, h: &[f64]) -> [f64; 6] {
    let per_step = prediction_error_per_step(traces, cfg, h);
    let total: f64 = h.iter().sum();
    std::array::from_fn(|c| {
        per_step
            .iter()
            .zip(h)
            .map(|(e, hj)| hj * e[c] * e[c])
            .sum::<f64>()
            / total
    })
}

/// The root-mean-square prediction error of each grid step j and channel of `cfg`'s
/// predictor on `traces` (the predictor's step j against the reference at `t_k +
/// step_time(j)`, over every tick whose whole horizon lies inside its trace).
pub fn prediction_error_per_step(
    traces: &[VehicleTrace],
    cfg: &MpcConfig,
    h: &[f64],
) -> Vec<[f64; 6]> {
    let mut sum = vec![[0.0; 6]; h.len()];
    let mut count = 0.0;
    let mut actual = DVector::zeros(6);
    for trace in traces {
        let motions = vehicle_motions(trace);
        let dt = trace.dt;
        let mut p = ReferencePredictor::new(cfg, dt, h);
        if let Some(first) = motions.first() {
            p.reset(first);
        }
        let offsets: Vec<usize> = (0..h.len())
            .map(|j| (p.step_time(j) / dt).round() as usize)
            .collect();
        for (k, now) in motions.iter().enumerate() {
            p.update(&CueInput {
                now: *now,
                dt,
                preview: &[],
            });
            let Some(last) = offsets.last() else { break };
            if k + last >= motions.len() {
                break;
            }
            for (j, y) in p.steps().iter().enumerate() {
                let m: &VehicleMotion = &motions[k + offsets[j]];
                washout_cueing::mpc::model::reference_vector(
                    &m.specific_force,
                    &m.angular_velocity,
                    &mut actual,
                );
                for c in 0..6 {
                    let e = y[c] - actual[c];
                    sum[j][c] += e * e;
                }
            }
            count += 1.0;
        }
    }
    sum.iter()
        .map(|s| s.map(|e| if count > 0.0 { (e / count).sqrt() } else { 0.0 }))
        .collect()
}

/// The reference vector of each of `trace`'s ticks.
fn references(trace: &VehicleTrace) -> Vec<[f64; 6]> {
    let mut v = DVector::zeros(6);
    vehicle_motions(trace)
        .iter()
        .map(|m| {
            washout_cueing::mpc::model::reference_vector(
                &m.specific_force,
                &m.angular_velocity,
                &mut v,
            );
            std::array::from_fn(|c| v[c])
        })
        .collect()
}

/// Why [`fit_linear`] found no predictor.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// No trace with a positive weight is longer than the horizon.
    #[error("no training trace with a positive weight is longer than the prediction horizon")]
    NoData,
    /// The regularised normal equations are not positive definite.
    #[error("the normal equations of the {0} channel group are singular (raise the ridge)")]
    Singular(&'static str),
}

/// The linear predictor (time constants of `shape`, weights fitted) that minimises the
/// weighted squared prediction error over the steps `h` of `base`'s grid on `traces` (each with
/// its weight; 0 leaves a trace out), plus the ridge, sampling every `stride`-th tick.
pub fn fit_linear(
    traces: &[(&VehicleTrace, f64)],
    base: &MpcConfig,
    h: &[f64],
    shape: &LinearPredictorConfig,
    ridge: f64,
    stride: usize,
) -> Result<LinearPredictorConfig, FitError> {
    const N: usize = FEATURES * BASES;
    let mut a = [DMatrix::<f64>::zeros(N, N), DMatrix::<f64>::zeros(N, N)];
    let mut b = vec![DVector::<f64>::zeros(N); 6];
    let mut x = DVector::<f64>::zeros(N);
    let mut used = false;
    for &(trace, weight) in traces {
        if weight <= 0.0 || trace.t.is_empty() {
            continue;
        }
        let dt = trace.dt;
        let times: Vec<f64> = {
            let p = ReferencePredictor::new(base, dt, h);
            (0..h.len()).map(|j| p.step_time(j)).collect()
        };
        let offsets: Vec<usize> = times.iter().map(|t| (t / dt).round() as usize).collect();
        let bases: Vec<[f64; BASES]> = times.iter().map(|&t| shape.basis(t)).collect();
        let refs = references(trace);
        let mut lin = LinearPrediction::new(shape, dt, &[]);
        lin.reset(&refs[0]);
        let last = offsets.last().copied().unwrap_or(0);
        for k in 0..refs.len() {
            lin.observe(&refs[k]);
            if k + last >= refs.len() {
                break;
            }
            if k % stride.max(1) != 0 {
                continue;
            }
            used = true;
            for (grp, chans) in GROUPS.iter().enumerate() {
                let mut phi = [0.0; FEATURES];
                for (i, &g) in chans.iter().enumerate() {
                    phi[i * PER_CHANNEL..(i + 1) * PER_CHANNEL]
                        .copy_from_slice(&lin.features(&refs[k], g));
                }
                for (j, basis) in bases.iter().enumerate() {
                    let w = weight * h[j];
                    for (f, p) in phi.iter().enumerate() {
                        for (bi, bv) in basis.iter().enumerate() {
                            x[f * BASES + bi] = p * bv;
                        }
                    }
                    a[grp].syger(w, &x, &x, 1.0);
                    for &c in chans {
                        b[c].axpy(w * (refs[k + offsets[j]][c] - refs[k][c]), &x, 1.0);
                    }
                }
            }
        }
    }
    if !used {
        return Err(FitError::NoData);
    }
    let mut out = shape.clone();
    out.ridge = ridge;
    for (grp, name) in [(0, "longitudinal"), (1, "lateral")] {
        let mut m = a[grp].clone();
        m.fill_upper_triangle_with_lower_triangle();
        let lambda = ridge * m.trace() / N as f64;
        for i in 0..N {
            m[(i, i)] += lambda.max(1e-12);
        }
        let chol = m.cholesky().ok_or(FitError::Singular(name))?;
        for &c in &GROUPS[grp] {
            let sol = chol.solve(&b[c]);
            let w = out.channel_mut(c);
            for f in 0..FEATURES {
                for bi in 0..BASES {
                    w[f][bi] = sol[f * BASES + bi];
                }
            }
        }
    }
    Ok(out)
}

/// The fitted prediction keys of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelFit {
    /// `reference_decay_s`, s.
    pub decay_s: f64,
    /// `reference_trend_s`, s.
    pub trend_s: f64,
    /// Weighted mean squared prediction error with these constants.
    pub error: f64,
    /// The same error when holding the reference (decay `inf`, no trend).
    pub hold_error: f64,
}

/// The decay and trend constants of every channel minimising [`prediction_error`] over
/// [`DECAY_GRID_S`] × [`TREND_GRID_S`], starting from `base` (its other keys kept, a linear
/// predictor left out). Ties (within 0.1 %) go to the simpler model: longer decay, no or shorter
/// trend.
pub fn fit(traces: &[VehicleTrace], base: &MpcConfig, h: &[f64]) -> [ChannelFit; 6] {
    let mut best: [Option<(f64, f64, f64)>; 6] = [None; 6];
    let mut hold = [0.0; 6];
    // Simplest first: trend 0, decay from inf down, so a later candidate must beat it clearly.
    for trend in TREND_GRID_S {
        for decay in DECAY_GRID_S.iter().rev().copied() {
            let mut cfg = base.clone();
            cfg.reference_decay_s = [decay; 6];
            cfg.reference_trend_s = [trend; 6];
            cfg.preview = false;
            cfg.reference_model = ReferenceModel::Decay;
            let e = prediction_error(traces, &cfg, h);
            for c in 0..6 {
                if decay.is_infinite() && trend == 0.0 {
                    hold[c] = e[c];
                }
                if best[c].is_none_or(|(be, _, _)| e[c] < be * (1.0 - 1e-3)) {
                    best[c] = Some((e[c], decay, trend));
                }
            }
        }
    }
    std::array::from_fn(|c| {
        let (error, decay_s, trend_s) = best[c].unwrap_or((0.0, f64::INFINITY, 0.0));
        ChannelFit {
            decay_s,
            trend_s,
            error,
            hold_error: hold[c],
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exponentially decaying pulse train: the fitted decay of that channel is the pulse's own
    /// time constant, and holding predicts worse.
    #[test]
    fn fit_recovers_the_decay_of_decaying_pulses() {
        let dt = 0.01;
        let tau = 0.8;
        let n = 6000;
        let mut trace = VehicleTrace::zeros(dt, n);
        for k in 0..n {
            let since = (k % 800) as f64 * dt; // a new pulse every 8 s
            trace.accel[k][1] = 2.0 * (-since / tau).exp();
        }
        let h = [dt, 0.05, 0.15, 0.3, 0.6, 0.89];
        let fits = fit(&[trace], &MpcConfig::default(), &h);
        let y = fits[1];
        assert_eq!(y.decay_s, tau, "{y:?}");
        assert_eq!(y.trend_s, 0.0, "{y:?}");
        assert!(y.error < 0.7 * y.hold_error, "{y:?}"); // the jumps themselves are unpredictable
                                                        // A channel that never moves: hold is exact and is kept.
        assert_eq!(fits[0].decay_s, f64::INFINITY);
        assert_eq!(fits[0].error, 0.0);
    }

    /// Decaying lateral pulses with the time constant of one of the basis functions (1 s): the
    /// decay predictor with that time constant lies in the linear predictor's class, so the
    /// fitted linear predictor predicts at least as well (the jumps themselves are
    /// unpredictable), clearly better than holding; the longitudinal channels, which never move,
    /// are predicted at rest exactly.
    #[test]
    fn the_linear_fit_is_at_least_the_best_decay_in_its_class() {
        let dt = 0.01;
        let n = 8000;
        let mut trace = VehicleTrace::zeros(dt, n);
        for k in 0..n {
            let since = (k % 700) as f64 * dt;
            let sign = if (k / 700) % 2 == 0 { 1.0 } else { -1.0 };
            trace.accel[k][1] = 2.0 * sign * (-since / 1.0).exp();
            trace.omega[k][2] = 0.2 * sign * (-since / 1.0).exp();
        }
        let h = [dt, 0.05, 0.15, 0.3, 0.6, 0.89];
        let base = MpcConfig::default();
        let shape = LinearPredictorConfig::zeros();
        assert!(shape.basis_s.contains(&1.0));
        // The decay predictor with τ = 1 s is the weight 1 on (exp(−t/1) − 1) of the value now.
        let fitted = fit_linear(&[(&trace, 1.0)], &base, &h, &shape, 1e-9, 1).unwrap();
        let with = |p: Option<LinearPredictorConfig>, decay: f64| {
            let cfg = MpcConfig {
                reference_model: if p.is_some() {
                    ReferenceModel::Linear
                } else {
                    ReferenceModel::Decay
                },
                predictor: p,
                reference_decay_s: [decay; 6],
                ..base.clone()
            };
            prediction_error(std::slice::from_ref(&trace), &cfg, &h)
        };
        let linear = with(Some(fitted.clone()), f64::INFINITY);
        let decay = with(None, 1.0);
        let hold = with(None, f64::INFINITY);
        assert!(linear[1] <= decay[1] * (1.0 + 1e-6), "{linear:?} {decay:?}");
        assert!(linear[5] <= decay[5] * (1.0 + 1e-6), "{linear:?} {decay:?}");
        assert!(linear[1] < 0.7 * hold[1], "{linear:?} {hold:?}");
        assert_eq!([linear[0], linear[2], linear[4]], [0.0; 3]);
        // The ridge is recorded for reproduction.
        assert_eq!(fitted.ridge, 1e-9);
    }

    #[test]
    fn a_fit_without_data_is_an_error() {
        let trace = VehicleTrace::zeros(0.01, 50);
        let h = [0.01, 0.2, 0.79];
        let shape = LinearPredictorConfig::zeros();
        let base = MpcConfig::default();
        assert_eq!(
            fit_linear(&[(&trace, 1.0)], &base, &h, &shape, 1e-3, 1),
            Err(FitError::NoData)
        );
        assert_eq!(
            fit_linear(&[(&trace, 0.0)], &base, &h, &shape, 1e-3, 1),
            Err(FitError::NoData)
        );
    }
}
