use nalgebra::DMatrix;

use crate::{DiscreteStateSpace, LtiError};

/// A continuous-time state-space model `x' = A x + B u`, `y = C x + D u`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// State matrix (n x n).
    pub a: DMatrix<f64>,
    /// Input matrix (n x m).
    pub b: DMatrix<f64>,
    /// Output matrix (p x n).
    pub c: DMatrix<f64>,
    /// Feed-through matrix (p x m).
    pub d: DMatrix<f64>,
}

impl StateSpace {
    /// Build and check dimensions and finiteness.
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
    ) -> Result<Self, LtiError> {
        let n = a.nrows();
        if a.ncols() != n || b.nrows() != n || c.ncols() != n || d.nrows() != c.nrows() {
            return Err(LtiError::Dimension(format!(
                "A {}x{}, B {}x{}, C {}x{}, D {}x{}",
                a.nrows(),
                a.ncols(),
                b.nrows(),
                b.ncols(),
                c.nrows(),
                c.ncols(),
                d.nrows(),
                d.ncols()
            )));
        }
        if d.ncols() != b.ncols() {
            return Err(LtiError::Dimension(format!(
                "D has {} columns but B has {}",
                d.ncols(),
                b.ncols()
            )));
        }
        if a.iter()
            .chain(b.iter())
            .chain(c.iter())
            .chain(d.iter())
            .any(|v| !v.is_finite())
        {
            return Err(LtiError::NonFinite("state-space matrices"));
        }
        Ok(Self { a, b, c, d })
    }

    /// Number of states.
    pub fn nstates(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs.
    pub fn ninputs(&self) -> usize {
        self.b.ncols()
    }

    /// Number of outputs.
    pub fn noutputs(&self) -> usize {
        self.c.nrows()
    }

    /// Exact zero-order-hold discretisation with sample time `dt`.
    ///
    /// `exp([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]` (Van Loan 1978); `C` and `D` are unchanged.
    pub fn discretize_zoh(&self, dt: f64) -> Result<DiscreteStateSpace, LtiError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(LtiError::BadSampleTime(dt));
        }
        let n = self.nstates();
        let m = self.ninputs();
        let mut aug = DMatrix::zeros(n + m, n + m);
        aug.view_mut((0, 0), (n, n)).copy_from(&(&self.a * dt));
        aug.view_mut((0, n), (n, m)).copy_from(&(&self.b * dt));
        let e = aug.exp();
        let ad = e.view((0, 0), (n, n)).into_owned();
        let bd = e.view((0, n), (n, m)).into_owned();
        Ok(DiscreteStateSpace {
            ad,
            bd,
            c: self.c.clone(),
            d: self.d.clone(),
            dt,
        })
    }
}
