//! A direct multi-step linear predictor of the MPC's reference (TOML table `[mpc.predictor]`).
//!
//! How long an acceleration lasts is written in how long it has lasted: a lateral acceleration
//! that has been steady for seconds is a corner and goes on, one that has just appeared may be a
//! lane change and reverse. The predictor sees that through low-passes of each channel. For
//! every channel `g` of the reference `y = [f_x, f_y, f_z − G, ω_roll, ω_pitch, ω_yaw]` its
//! features are the value now and its first-order low-passes over the time constants
//! `lowpass_s` (`l ← l + dt/(τ + dt) (y − l)`, started at rest):
//! `φ_g = [y_g, l_g(τ_1), l_g(τ_2), l_g(τ_3)]`.
//!
//! The prediction of channel `c` at time `t` ahead starts at the value now and departs from it
//! linearly in the features of its group, as a sum of exponentials in `t` (`basis_s`):
//!
//! `ŷ_c(t) = y_c + Σ_{g ∈ group(c)} Σ_i φ_{g,i} Σ_b W_c[g, i, b] (exp(−t / τ_b) − 1)`
//!
//! (the value now is known, so `ŷ_c(0) = y_c`; far ahead the prediction settles at `y_c − Σ W φ`,
//! a level the fit chooses: 0 for a transient, `y_c` for what lasts).
//!
//! with the weights `W_c` fitted by ridge regression on recorded drives
//! (`washout_sim::predictor::fit_linear`, `washout tune --predictor linear`). The groups are
//! the longitudinal channels `{f_x, f_z, ω_pitch}` and the lateral ones `{f_y, ω_roll, ω_yaw}`:
//! a mirrored drive (left for right) flips the lateral channels and keeps the longitudinal ones,
//! so a linear prediction of one group from the other would predict the mirrored drive wrongly;
//! within the lateral group the prediction can learn that `f_y` lasts while `ω_yaw` does (in a
//! turn `f_y ≈ v ω_yaw`). No constant term: a vehicle at rest is predicted at rest.
//!
//! The weights of each grid step are summed over the basis once ([`LinearPrediction::new`]), so
//! a tick costs 12 multiply–adds per channel and step, allocation-free.
use serde::{Deserialize, Serialize};

use crate::CueingError;

/// Number of low-passes per channel.
pub const LOWPASSES: usize = 3;
/// Features per channel: the value and its low-passes.
pub const PER_CHANNEL: usize = 1 + LOWPASSES;
/// Number of exponentials in time.
pub const BASES: usize = 4;
/// Features of one prediction: three channels of a group.
pub const FEATURES: usize = 3 * PER_CHANNEL;
/// The longitudinal and the lateral channel group (indices into the reference vector).
pub const GROUPS: [[usize; 3]; 2] = [[0, 2, 4], [1, 3, 5]];

/// The group holding channel `c`.
pub fn group_of(c: usize) -> &'static [usize; 3] {
    if c % 2 == 0 {
        &GROUPS[0]
    } else {
        &GROUPS[1]
    }
}

/// Weights of one channel: per feature (the group's channels in index order, each as `[now,
/// low-passes...]`) the coefficient of each time basis.
pub type ChannelWeights = [[f64; BASES]; FEATURES];

/// The linear predictor's time constants and fitted weights (TOML table `[mpc.predictor]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearPredictorConfig {
    /// Time constants of the features' low-passes, s.
    pub lowpass_s: [f64; LOWPASSES],
    /// Time constants of the prediction's exponentials in time, s.
    pub basis_s: [f64; BASES],
    /// Ridge regularisation used by the fit (recorded for reproduction; not used at run time).
    #[serde(default)]
    pub ridge: f64,
    /// Weights of the prediction of `f_x`.
    pub f_x: ChannelWeights,
    /// Of `f_y`.
    pub f_y: ChannelWeights,
    /// Of `f_z − G`.
    pub f_z: ChannelWeights,
    /// Of the roll rate.
    pub roll: ChannelWeights,
    /// Of the pitch rate.
    pub pitch: ChannelWeights,
    /// Of the yaw rate.
    pub yaw: ChannelWeights,
}

impl LinearPredictorConfig {
    /// The default feature and basis time constants with every weight zero.
    pub fn zeros() -> LinearPredictorConfig {
        let z = [[0.0; BASES]; FEATURES];
        LinearPredictorConfig {
            lowpass_s: [0.3, 1.0, 3.0],
            basis_s: [0.3, 1.0, 3.0, 10.0],
            ridge: 0.0,
            f_x: z,
            f_y: z,
            f_z: z,
            roll: z,
            pitch: z,
            yaw: z,
        }
    }

    /// The weights of channel `c` (0..6).
    pub fn channel(&self, c: usize) -> &ChannelWeights {
        match c {
            0 => &self.f_x,
            1 => &self.f_y,
            2 => &self.f_z,
            3 => &self.roll,
            4 => &self.pitch,
            _ => &self.yaw,
        }
    }

    /// The weights of channel `c`, mutable.
    pub fn channel_mut(&mut self, c: usize) -> &mut ChannelWeights {
        match c {
            0 => &mut self.f_x,
            1 => &mut self.f_y,
            2 => &mut self.f_z,
            3 => &mut self.roll,
            4 => &mut self.pitch,
            _ => &mut self.yaw,
        }
    }

    /// The time basis `exp(−t/τ_b) − 1` at `t` s ahead.
    pub fn basis(&self, t: f64) -> [f64; BASES] {
        self.basis_s.map(|tau| (-t / tau).exp_m1())
    }

    /// Every time constant positive and finite, every weight finite.
    pub fn validate(&self) -> Result<(), CueingError> {
        let err = |field: &str, v: &dyn std::fmt::Debug, reason: &str| {
            super::invalid::cfg_err(&format!("predictor.{field}"), v, reason)
        };
        if self.lowpass_s.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(err(
                "lowpass_s",
                &self.lowpass_s,
                "time constants must be positive and finite",
            ));
        }
        if self.basis_s.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(err(
                "basis_s",
                &self.basis_s,
                "time constants must be positive and finite",
            ));
        }
        const NAMES: [&str; 6] = ["f_x", "f_y", "f_z", "roll", "pitch", "yaw"];
        for (c, name) in NAMES.iter().enumerate() {
            if self.channel(c).iter().flatten().any(|w| !w.is_finite()) {
                return Err(err(name, &"[...]", "every weight must be finite"));
            }
        }
        Ok(())
    }
}

/// The predictor's state and per-step weights (allocation-free after [`LinearPrediction::new`]).
#[derive(Debug, Clone)]
pub struct LinearPrediction {
    /// Low-pass gains `dt / (τ + dt)`.
    gains: [f64; LOWPASSES],
    /// Low-passed channels.
    lp: [[f64; LOWPASSES]; 6],
    /// Per step and channel the weights summed over the basis at the step's time.
    step_weights: Vec<[[f64; FEATURES]; 6]>,
}

impl LinearPrediction {
    /// For tick `dt` and the step times `t_k` (s ahead), at rest.
    pub fn new(cfg: &LinearPredictorConfig, dt: f64, step_times: &[f64]) -> LinearPrediction {
        let step_weights = step_times
            .iter()
            .map(|&t| {
                let b = cfg.basis(t);
                let mut m = [[0.0; FEATURES]; 6];
                for (c, row) in m.iter_mut().enumerate() {
                    for (f, w) in cfg.channel(c).iter().enumerate() {
                        row[f] = w.iter().zip(b.iter()).map(|(w, b)| w * b).sum();
                    }
                }
                m
            })
            .collect();
        LinearPrediction {
            gains: cfg.lowpass_s.map(|tau| dt / (tau + dt)),
            lp: [[0.0; LOWPASSES]; 6],
            step_weights,
        }
    }

    /// Restart with `y` as a steady input (every low-pass settled at it).
    pub fn reset(&mut self, y: &[f64; 6]) {
        for (lp, v) in self.lp.iter_mut().zip(y) {
            *lp = [*v; LOWPASSES];
        }
    }

    /// Advance the low-passes by one tick with the reference now.
    pub fn observe(&mut self, y: &[f64; 6]) {
        for (lp, v) in self.lp.iter_mut().zip(y) {
            for (l, g) in lp.iter_mut().zip(self.gains) {
                *l += g * (v - *l);
            }
        }
    }

    /// The features of channel `g` with the reference now `y`.
    pub fn features(&self, y: &[f64; 6], g: usize) -> [f64; PER_CHANNEL] {
        let mut f = [y[g]; PER_CHANNEL];
        f[1..].copy_from_slice(&self.lp[g]);
        f
    }

    /// The prediction of channel `c` at step `k` with the reference now `y`.
    pub fn predict(&self, y: &[f64; 6], k: usize, c: usize) -> f64 {
        let w = &self.step_weights[k][c];
        let mut s = y[c];
        for (i, &g) in group_of(c).iter().enumerate() {
            let f = self.features(y, g);
            for (j, x) in f.iter().enumerate() {
                s += w[i * PER_CHANNEL + j] * x;
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit weight on `exp(−t/τ_b) − 1` of channel `c`'s own value reproduces the closed-form
    /// decay `y exp(−t/τ_b)`; the other group's channels do not move the prediction, and zero
    /// weights hold the value now.
    #[test]
    fn an_own_value_weight_is_the_decay_predictor() {
        let mut cfg = LinearPredictorConfig::zeros();
        // f_y is the first channel of the lateral group: feature 0 is its value now.
        cfg.f_y[0] = [0.0, 1.0, 0.0, 0.0];
        let times = [0.0, 0.1, 0.5, 1.7];
        let p = LinearPrediction::new(&cfg, 0.01, &times);
        let y = [5.0, 2.0, -1.0, 0.1, 0.2, 0.3];
        for (k, t) in times.iter().enumerate() {
            let want = 2.0 * (-t / 1.0f64).exp();
            assert!((p.predict(&y, k, 1) - want).abs() < 1e-12, "{t}");
        }
        let mut longitudinal_only = y;
        longitudinal_only[1] = 0.0;
        longitudinal_only[3] = 0.0;
        longitudinal_only[5] = 0.0;
        assert_eq!(p.predict(&longitudinal_only, 3, 1), 0.0);
        assert_eq!(p.predict(&y, 3, 0), 5.0);
    }

    /// A value held long enough settles every low-pass at it; a value that has just jumped
    /// leaves them at the old value. Hand-worked "what has lasted lasts": f_y decays in 0.3 s
    /// (unit weight on its own value, basis 0) towards the level `10 ·` the yaw rate's slowest
    /// low-pass (a turn at 10 m/s: weight −10 on feature 11, the 3 s low-pass of yaw, basis 0),
    /// so a long turn's f_y is predicted to last and a sudden one to vanish.
    #[test]
    fn a_slow_lowpass_weight_predicts_persistence_from_duration() {
        let mut cfg = LinearPredictorConfig::zeros();
        cfg.f_y[0] = [1.0, 0.0, 0.0, 0.0];
        cfg.f_y[11] = [-10.0, 0.0, 0.0, 0.0];
        let dt = 0.01;
        let t = 1.5;
        let e = (-t / 0.3f64).exp();
        let mut p = LinearPrediction::new(&cfg, dt, &[t]);
        let turn = [0.0, 2.0, 0.0, 0.0, 0.0, 0.2];
        p.reset(&turn);
        // Settled: 2 e + 10 · 0.2 (1 − e) = 2.
        assert!((p.predict(&turn, 0, 1) - 2.0).abs() < 1e-12);
        p.reset(&[0.0; 6]);
        p.observe(&turn);
        // One tick in: the 3 s low-pass of yaw has moved by dt / (3 + dt) of the step.
        let l = 0.2 * dt / (3.0 + dt);
        let want = 2.0 * e + 10.0 * l * (1.0 - e);
        assert!((p.predict(&turn, 0, 1) - want).abs() < 1e-12);
        assert!(want < 0.05, "{want}");
    }

    #[test]
    fn invalid_time_constants_and_weights_are_refused() {
        let mut cfg = LinearPredictorConfig::zeros();
        assert!(cfg.validate().is_ok());
        cfg.lowpass_s[1] = f64::INFINITY;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("predictor.lowpass_s"), "{e}");
        let mut cfg = LinearPredictorConfig::zeros();
        cfg.basis_s[0] = 0.0;
        assert!(cfg.validate().is_err());
        let mut cfg = LinearPredictorConfig::zeros();
        cfg.pitch[3][2] = f64::NAN;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("predictor.pitch"), "{e}");
    }
}
