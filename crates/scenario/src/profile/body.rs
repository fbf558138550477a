//! Body attitude on the suspension: a second-order model that turns a steady-state attitude
//! command into an attitude rate.
//!
//! `phi'' = omega_n^2 (u - phi) - 2 zeta omega_n phi'`, `omega_n = 2 pi natural_hz`, starting at
//! rest (`phi = phi' = 0`), with the command `u` linear between ticks, integrated by classical
//! Runge-Kutta (4th order) at the tick. Used for braking dive / acceleration squat
//! (`u = -gain a_x`, positive pitch = nose down) and cornering roll (`u = +gain a_y`, the body
//! rolls out of the turn: a left turn lowers the right side, positive roll). The small angles
//! are not fed back into the vehicle-frame accelerations.

use std::f64::consts::PI;

use super::in_range;
use crate::error::ParamError;

/// Validated model parameters.
pub(crate) struct BodyModel {
    omega_n: f64,
    zeta: f64,
}

impl BodyModel {
    pub(crate) fn new(field: &str, natural_hz: f64, damping: f64) -> Result<Self, ParamError> {
        in_range(&format!("{field}_natural_hz"), natural_hz, 0.1, 20.0)?;
        in_range(&format!("{field}_damping"), damping, 0.05, 5.0)?;
        Ok(BodyModel {
            omega_n: 2.0 * PI * natural_hz,
            zeta: damping,
        })
    }

    /// Attitude rate at each tick for the command `u` sampled at the ticks.
    pub(crate) fn rates(&self, u: &[f64], dt: f64) -> Vec<f64> {
        let (w, z) = (self.omega_n, self.zeta);
        let f = |x: [f64; 2], u: f64| [x[1], w * w * (u - x[0]) - 2.0 * z * w * x[1]];
        let mut x = [0.0, 0.0];
        let mut out = Vec::with_capacity(u.len());
        for k in 0..u.len() {
            out.push(x[1]);
            if k + 1 == u.len() {
                break;
            }
            let (u0, u1) = (u[k], u[k + 1]);
            let um = 0.5 * (u0 + u1);
            let k1 = f(x, u0);
            let k2 = f([x[0] + 0.5 * dt * k1[0], x[1] + 0.5 * dt * k1[1]], um);
            let k3 = f([x[0] + 0.5 * dt * k2[0], x[1] + 0.5 * dt * k2[1]], um);
            let k4 = f([x[0] + dt * k3[0], x[1] + dt * k3[1]], u1);
            for i in 0..2 {
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        out
    }
}

pub(crate) fn default_natural_hz() -> f64 {
    1.5
}

pub(crate) fn default_damping() -> f64 {
    0.5
}
