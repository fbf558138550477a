//! The sampled vehicle motion that drives a cueing run.

use std::path::Path;

use crate::error::ScenarioError;

/// Plausibility limit on each acceleration component, m/s^2 (about 5 g: beyond any ground
/// vehicle manoeuvre and beyond what a motion base could cue; larger values are data errors).
pub const MAX_ACCEL: f64 = 50.0;

/// Plausibility limit on each angular-velocity component, rad/s (about 570 deg/s).
pub const MAX_OMEGA: f64 = 10.0;

/// Most samples a trace may have at its tick rate (10^7, about 100 h at 100 Hz or 17 min at
/// 10 kHz; 560 MB of samples). Longer motions are refused before anything is allocated.
pub const MAX_TICKS: usize = 10_000_000;

/// A number for a message: plain when short, exponent form for extremes (`1e300`).
pub(crate) fn compact(x: f64) -> String {
    let a = x.abs();
    if a.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Channel names in CSV order after `t`.
pub const CHANNELS: [&str; 6] = ["ax", "ay", "az", "wx", "wy", "wz"];

/// Vehicle motion sampled uniformly at the tick rate.
///
/// Vehicle frame: x forward, y left, z up. `accel[k]` is the vehicle's acceleration WITHOUT
/// gravity (m/s^2, zero at rest or at constant velocity on a level road), `omega[k]` its angular
/// velocity (rad/s: x roll rate, y pitch rate, z yaw rate), both at `t[k] = k * dt`.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleTrace {
    /// Tick length, s (`1 / rate_hz`).
    pub dt: f64,
    /// Sample times, s: `t[k] = k * dt`, starting at 0.
    pub t: Vec<f64>,
    /// Acceleration without gravity, m/s^2, vehicle frame.
    pub accel: Vec<[f64; 3]>,
    /// Angular velocity, rad/s, vehicle frame.
    pub omega: Vec<[f64; 3]>,
}

impl VehicleTrace {
    /// A trace of `n` samples at rest (all zero) with tick `dt`.
    pub fn zeros(dt: f64, n: usize) -> Self {
        VehicleTrace {
            dt,
            t: (0..n).map(|k| k as f64 * dt).collect(),
            accel: vec![[0.0; 3]; n],
            omega: vec![[0.0; 3]; n],
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when the trace has no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Time of the last sample, s (0 for an empty trace).
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// Sample `k` as the six channels `[ax, ay, az, wx, wy, wz]`.
    ///
    /// # Panics
    /// When `k >= self.len()` (indexing).
    pub fn channels(&self, k: usize) -> [f64; 6] {
        let a = self.accel[k];
        let w = self.omega[k];
        [a[0], a[1], a[2], w[0], w[1], w[2]]
    }

    /// Keeps only the first `n` samples (no-op when `n >= len`).
    pub fn truncate(&mut self, n: usize) {
        self.t.truncate(n);
        self.accel.truncate(n);
        self.omega.truncate(n);
    }

    /// Checks every value is finite and within [`MAX_ACCEL`] / [`MAX_OMEGA`]; `path` names the
    /// source in the error.
    pub fn check_limits(&self, path: &Path) -> Result<(), ScenarioError> {
        for k in 0..self.len() {
            for (i, v) in self.channels(k).into_iter().enumerate() {
                let (limit, unit) = if i < 3 {
                    (MAX_ACCEL, "m/s^2")
                } else {
                    (MAX_OMEGA, "rad/s")
                };
                if !v.is_finite() || v.abs() > limit {
                    return Err(ScenarioError::TraceOutOfRange {
                        path: path.to_path_buf(),
                        t: self.t[k],
                        channel: CHANNELS[i],
                        value: v,
                        limit,
                        unit,
                    });
                }
            }
        }
        Ok(())
    }
}
