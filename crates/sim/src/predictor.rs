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
use nalgebra::DVector;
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
    let mut sum = [0.0; 6];
    let mut weight = 0.0;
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
                    sum[c] += h[j] * e * e;
                }
                weight += h[j];
            }
        }
    }
    sum.map(|s| if weight > 0.0 { s / weight } else { 0.0 })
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
/// [`DECAY_GRID_S`] × [`TREND_GRID_S`], starting from `base` (its other keys kept). Ties (within
/// 0.1 %) go to the simpler model: longer decay, no or shorter trend.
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
}
