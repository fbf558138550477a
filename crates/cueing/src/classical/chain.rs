//! The linear channels of the classical washout as multi-output state-space systems, discretised
//! exactly (zero-order hold) and stepped without allocating.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use washout_lti::{LtiError, StateSpace, TransferFunction};

/// A discretised single-input, multi-output system `x+ = Ad x + Bd u`, `y = C x + D u`.
///
/// [`Discrete::step`] returns the outputs at the start of the tick (state now, input now) and then
/// advances the state by one tick with the input held: the outputs are the continuous system's
/// response sampled at the tick instants, exactly, for a piecewise-constant input.
#[derive(Debug, Clone)]
pub(crate) struct Discrete {
    ad: DMatrix<f64>,
    bd: DVector<f64>,
    c: DMatrix<f64>,
    d: DVector<f64>,
    x: DVector<f64>,
    next: DVector<f64>,
    y: DVector<f64>,
}

impl Discrete {
    fn new(ss: &StateSpace, dt: f64) -> Result<Self, LtiError> {
        let dss = ss.discretize_zoh(dt)?;
        let n = ss.nstates();
        Ok(Self {
            bd: dss.bd.column(0).into_owned(),
            d: dss.d.column(0).into_owned(),
            ad: dss.ad,
            c: dss.c,
            x: DVector::zeros(n),
            next: DVector::zeros(n),
            y: DVector::zeros(ss.noutputs()),
        })
    }

    /// Outputs for input `u` at the current state, then advance. No allocation.
    fn step(&mut self, u: f64) -> &DVector<f64> {
        self.y.gemv(1.0, &self.c, &self.x, 0.0);
        self.y.axpy(u, &self.d, 1.0);
        self.next.gemv(1.0, &self.ad, &self.x, 0.0);
        self.next.axpy(u, &self.bd, 1.0);
        std::mem::swap(&mut self.x, &mut self.next);
        &self.y
    }
}

/// Outputs of one translational axis at a tick.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TranslationOut {
    /// Platform offset, m.
    pub pos: f64,
    /// Its rate, m/s.
    pub vel: f64,
    /// Its acceleration, m/s^2.
    pub acc: f64,
    /// High-pass part of the input acceleration `B(s) a` (before the gain), m/s^2.
    pub a_hf: f64,
}

/// One translational axis: `a -> B(s) -> k -> double integrator with state feedback`.
///
/// States `[z (split high-pass, n_B), x, v]`:
/// `z' = A_B z + B_B a`, `x' = v`, `v' = k (C_B z + D_B a) - g1 v - g2 x` with `g1 = -2 lambda`,
/// `g2 = lambda^2`, so `X(s)/A(s) = k B(s)/(s - lambda)^2`.
/// Outputs `[x, v, v', a_hf = C_B z + D_B a]`.
#[derive(Debug, Clone)]
pub(crate) struct TranslationAxis {
    sys: Discrete,
    nb: usize,
    /// Steady state of the split filter per unit input: `z_ss = -A_B^-1 B_B`.
    z_ss_per_unit: DVector<f64>,
    /// Scratch for resets (allocated once).
    x0: Vec<f64>,
}

impl TranslationAxis {
    pub(crate) fn new(
        high_pass: &TransferFunction,
        gain: f64,
        lambda: f64,
        dt: f64,
    ) -> Result<Self, LtiError> {
        let hp = high_pass.to_state_space();
        let nb = hp.nstates();
        let n = nb + 2;
        let g1 = -2.0 * lambda;
        let g2 = lambda * lambda;
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, 1);
        a.view_mut((0, 0), (nb, nb)).copy_from(&hp.a);
        b.view_mut((0, 0), (nb, 1)).copy_from(&hp.b);
        a[(nb, nb + 1)] = 1.0;
        for j in 0..nb {
            a[(nb + 1, j)] = gain * hp.c[(0, j)];
        }
        a[(nb + 1, nb)] = -g2;
        a[(nb + 1, nb + 1)] = -g1;
        b[(nb + 1, 0)] = gain * hp.d[(0, 0)];
        let mut c = DMatrix::zeros(4, n);
        let mut d = DMatrix::zeros(4, 1);
        c[(0, nb)] = 1.0;
        c[(1, nb + 1)] = 1.0;
        c.row_mut(2).copy_from(&a.row(nb + 1));
        d[(2, 0)] = b[(nb + 1, 0)];
        for j in 0..nb {
            c[(3, j)] = hp.c[(0, j)];
        }
        d[(3, 0)] = hp.d[(0, 0)];
        let ss = StateSpace::new(a, b, c, d)?;
        let z_ss_per_unit = if nb == 0 {
            DVector::zeros(0)
        } else {
            hp.a.clone()
                .lu()
                .solve(&(-&hp.b.column(0)))
                .ok_or(LtiError::NoSteadyState)?
        };
        Ok(Self {
            sys: Discrete::new(&ss, dt)?,
            nb,
            z_ss_per_unit,
            x0: vec![0.0; n],
        })
    }

    pub(crate) fn step(&mut self, a: f64) -> TranslationOut {
        let y = self.sys.step(a);
        TranslationOut {
            pos: y[0],
            vel: y[1],
            acc: y[2],
            a_hf: y[3],
        }
    }

    /// Split filter at its steady state for the constant input `a` (so `a_hf = B(0) a = 0`),
    /// platform offset `pos` and rate `vel`. The acceleration is not matched: the next output is
    /// the feedback's restoring acceleration `-g1 vel - g2 pos`.
    pub(crate) fn reset(&mut self, pos: f64, vel: f64, a: f64) {
        for j in 0..self.nb {
            self.x0[j] = self.z_ss_per_unit[j] * a;
        }
        self.x0[self.nb] = pos;
        self.x0[self.nb + 1] = vel;
        self.sys.x.copy_from_slice(&self.x0);
    }
}

/// Outputs of one rotational axis at a tick.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct RotationOut {
    /// Angle, rad.
    pub angle: f64,
    /// Its rate, rad/s.
    pub rate: f64,
    /// Its acceleration, rad/s^2 (without the impulses of a stepped input).
    pub acc: f64,
}

/// One rotational axis: `w -> k -> HP(s)/s -> angle` with
/// `HP(s)/s = s/(s^2 + 2 zeta wn s + wn^2)`, realised without an integrator (every initial state
/// decays to zero). With the realisation `(A, B k, C, 0)` the outputs are
/// `angle = C q`, `rate = C A q + C B k w`, `acc = C A^2 q + C A B k w`.
#[derive(Debug, Clone)]
pub(crate) struct RotationAxis {
    sys: Discrete,
    /// `[C; C A]^-1`, to place the state for a given angle and rate.
    obs_inv: Matrix2<f64>,
    /// `C B k`: direct feed-through of the input to the rate.
    cbk: f64,
}

impl RotationAxis {
    pub(crate) fn new(angle_tf: &TransferFunction, gain: f64, dt: f64) -> Result<Self, LtiError> {
        let r = angle_tf.to_state_space();
        if r.nstates() != 2 || r.d[(0, 0)] != 0.0 {
            return Err(LtiError::Dimension(
                "rotational channel must be strictly proper of order 2".into(),
            ));
        }
        let ca = &r.c * &r.a;
        let ca2 = &ca * &r.a;
        let bk = &r.b * gain;
        let mut c = DMatrix::zeros(3, 2);
        c.row_mut(0).copy_from(&r.c.row(0));
        c.row_mut(1).copy_from(&ca.row(0));
        c.row_mut(2).copy_from(&ca2.row(0));
        let mut d = DMatrix::zeros(3, 1);
        d[(1, 0)] = (&r.c * &bk)[(0, 0)];
        d[(2, 0)] = (&ca * &bk)[(0, 0)];
        let obs = Matrix2::new(r.c[(0, 0)], r.c[(0, 1)], ca[(0, 0)], ca[(0, 1)]);
        let obs_inv = obs.try_inverse().ok_or(LtiError::NoSteadyState)?;
        let cbk = d[(1, 0)];
        let ss = StateSpace::new(r.a.clone(), bk, c, d)?;
        Ok(Self {
            sys: Discrete::new(&ss, dt)?,
            obs_inv,
            cbk,
        })
    }

    pub(crate) fn step(&mut self, w: f64) -> RotationOut {
        let y = self.sys.step(w);
        RotationOut {
            angle: y[0],
            rate: y[1],
            acc: y[2],
        }
    }

    /// Place the state so that the next output has angle `angle` and rate `rate` for the input
    /// `w` (the acceleration follows from the channel's dynamics).
    pub(crate) fn reset(&mut self, angle: f64, rate: f64, w: f64) {
        let q = self.obs_inv * Vector2::new(angle, rate - self.cbk * w);
        self.sys.x[0] = q[0];
        self.sys.x[1] = q[1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With a unit "high-pass" (`B = 1`) the chain is the paper's `1/(s - lambda)^2` alone; its
    /// step response is `(1 - (1 - lambda t) e^(lambda t)) / lambda^2` (no overshoot).
    #[test]
    fn double_integrator_with_feedback_matches_closed_form() {
        let dt = 0.01;
        for &lambda in &[-std::f64::consts::PI, -1.0, -5.0] {
            let mut ax =
                TranslationAxis::new(&TransferFunction::gain(1.0), 1.0, lambda, dt).unwrap();
            let mut prev = -1.0;
            for k in 0..2000 {
                let t = k as f64 * dt;
                let o = ax.step(1.0);
                let expect = (1.0 - (1.0 - lambda * t) * (lambda * t).exp()) / (lambda * lambda);
                let vel = t * (lambda * t).exp(); // d/dt of the closed form
                let acc = (1.0 + lambda * t) * (lambda * t).exp();
                assert!(
                    (o.pos - expect).abs() < 1e-12,
                    "lambda {lambda} t {t}: {} vs {expect}",
                    o.pos
                );
                assert!((o.vel - vel).abs() < 1e-12);
                assert!((o.acc - acc).abs() < 1e-12);
                assert!(o.pos >= prev, "monotone step response");
                assert!(o.pos <= 1.0 / (lambda * lambda) + 1e-12, "no overshoot");
                prev = o.pos;
            }
        }
    }

    /// The rotational channel `s/(s + 1)^2` from a unit rate step gives the angle `t e^-t`.
    #[test]
    fn rotation_channel_matches_closed_form_and_resets() {
        let dt = 0.01;
        let tf = TransferFunction::new(vec![1.0, 0.0], vec![1.0, 2.0, 1.0]).unwrap();
        let mut r = RotationAxis::new(&tf, 0.5, dt).unwrap();
        for k in 0..1000 {
            let t = k as f64 * dt;
            let o = r.step(1.0);
            assert!((o.angle - 0.5 * t * (-t).exp()).abs() < 1e-12);
            assert!((o.rate - 0.5 * (1.0 - t) * (-t).exp()).abs() < 1e-12);
            assert!((o.acc - 0.5 * (t - 2.0) * (-t).exp()).abs() < 1e-12);
        }
        r.reset(0.2, -0.1, 0.3);
        let o = r.step(0.3);
        assert!((o.angle - 0.2).abs() < 1e-14 && (o.rate + 0.1).abs() < 1e-14);
    }
}
