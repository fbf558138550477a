//! The discretised vestibular model: three otolith and three canal channels.

use nalgebra::Vector3;
use washout_lti::DiscreteSiso;

use crate::{PerceptionError, VestibularConfig, VestibularParams};

/// Perceived motion at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Perceived {
    /// Perceived specific force (otolith outputs), m/s² (scaled by the otolith gain `K`).
    pub f: Vector3<f64>,
    /// Perceived angular velocity (canal outputs), rad/s.
    pub w: Vector3<f64>,
}

/// Vestibular model: per axis one otolith channel (specific force) and one canal channel
/// (angular velocity), each its continuous transfer function discretised exactly with a
/// zero-order hold ([`washout_lti::DiscreteSiso`]).
///
/// Inputs are in the head frame. Memory is allocated in [`VestibularModel::new`];
/// [`VestibularModel::step`] allocates nothing.
///
/// ```
/// use nalgebra::Vector3;
/// use washout_perception::{VestibularConfig, VestibularModel};
/// let mut m = VestibularModel::new(&VestibularConfig::default(), 0.01).unwrap();
/// let at_rest = Vector3::new(0.0, 0.0, 9.80665);
/// m.reset_steady(at_rest, Vector3::zeros()).unwrap();
/// let p = m.step(at_rest, Vector3::zeros());
/// assert!((p.f.z - 0.4 * 9.80665).abs() < 1e-9); // perceived at the DC gain K = 0.4
/// ```
#[derive(Debug, Clone)]
pub struct VestibularModel {
    params: VestibularParams,
    otolith: [DiscreteSiso; 3],
    canal: [DiscreteSiso; 3],
    dt: f64,
}

impl VestibularModel {
    /// Build from a configuration with sample time `dt` (s). The state starts at zero; use
    /// [`VestibularModel::reset_steady`] to start in a steady state (e.g. at rest under gravity).
    pub fn new(cfg: &VestibularConfig, dt: f64) -> Result<Self, PerceptionError> {
        Self::from_params(cfg.params()?, dt)
    }

    /// Build from validated parameters with sample time `dt` (s).
    pub fn from_params(params: VestibularParams, dt: f64) -> Result<Self, PerceptionError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PerceptionError::BadSampleTime(dt));
        }
        let d = |tf: washout_lti::TransferFunction| DiscreteSiso::new(&tf, dt);
        let otolith = [
            d(params.otolith_tf(0))?,
            d(params.otolith_tf(1))?,
            d(params.otolith_tf(2))?,
        ];
        let canal = [
            d(params.canal_tf(0))?,
            d(params.canal_tf(1))?,
            d(params.canal_tf(2))?,
        ];
        Ok(Self {
            params,
            otolith,
            canal,
            dt,
        })
    }

    /// The parameters and continuous transfer functions the model was built from.
    pub fn params(&self) -> &VestibularParams {
        &self.params
    }

    /// Sample time, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Perceived motion for the input `(f, w)` held over the coming sample, then advance the
    /// state by one sample. `f` is the specific force (m/s²) and `w` the angular velocity (rad/s),
    /// both in the head frame. No allocation.
    ///
    /// The output is `C x_k + D u_k`: for a step input applied from sample 0, output `k` equals
    /// the continuous step response at `t = k dt` exactly.
    ///
    /// A non-finite input makes the state non-finite until [`VestibularModel::reset`]; use
    /// [`VestibularModel::try_step`] to refuse such input instead.
    pub fn step(&mut self, f: Vector3<f64>, w: Vector3<f64>) -> Perceived {
        let mut out = Perceived::default();
        for i in 0..3 {
            out.f[i] = self.otolith[i].step(f[i]);
            out.w[i] = self.canal[i].step(w[i]);
        }
        out
    }

    /// As [`VestibularModel::step`], but a non-finite input is refused with
    /// [`PerceptionError::NonFiniteInput`] and leaves the state unchanged.
    pub fn try_step(
        &mut self,
        f: Vector3<f64>,
        w: Vector3<f64>,
    ) -> Result<Perceived, PerceptionError> {
        check_finite(&f, &w)?;
        Ok(self.step(f, w))
    }

    /// Perceived motion for the input `(f, w)` at the current state, without advancing.
    pub fn output(&self, f: Vector3<f64>, w: Vector3<f64>) -> Perceived {
        let mut out = Perceived::default();
        for i in 0..3 {
            out.f[i] = self.otolith[i].output(f[i]);
            out.w[i] = self.canal[i].output(w[i]);
        }
        out
    }

    /// Set every channel to its steady state for the constant input `(f, w)`: the output is then
    /// `(K f, 0)` (otolith DC gain `K`, canals blind to a sustained rate) and stays there while the
    /// input does. At rest, `f = (0, 0, G)` gives a perceived `z` of `K G`.
    pub fn reset_steady(
        &mut self,
        f: Vector3<f64>,
        w: Vector3<f64>,
    ) -> Result<(), PerceptionError> {
        check_finite(&f, &w)?;
        for i in 0..3 {
            self.otolith[i].set_steady_state(f[i])?;
            self.canal[i].set_steady_state(w[i])?;
        }
        Ok(())
    }

    /// Set every state to zero (as if all inputs had been zero forever).
    pub fn reset(&mut self) {
        for ch in self.otolith.iter_mut().chain(self.canal.iter_mut()) {
            ch.reset();
        }
    }
}

fn check_finite(f: &Vector3<f64>, w: &Vector3<f64>) -> Result<(), PerceptionError> {
    for (i, v) in f.iter().enumerate() {
        if !v.is_finite() {
            return Err(PerceptionError::NonFiniteInput {
                input: "f",
                axis: i,
                value: *v,
            });
        }
    }
    for (i, v) in w.iter().enumerate() {
        if !v.is_finite() {
            return Err(PerceptionError::NonFiniteInput {
                input: "w",
                axis: i,
                value: *v,
            });
        }
    }
    Ok(())
}
