//! The MPC's prediction model: the platform's six degrees of freedom as double integrators driven
//! by their accelerations, the linearised specific force and angular velocity felt at the head,
//! and the vestibular models (otoliths and canals) acting on the *error* between felt and vehicle
//! motion, discretised exactly (zero-order hold) on a non-uniform prediction grid.
//!
//! Continuous model, state `X = [q (6), q' (6), x_v (n_v)]`, input `u = q''` (6), exogenous
//! vehicle reference `y_ref = [f_ref - (0,0,G); w_ref]` (6):
//!
//! ```text
//! y_sim = Cf [q; q'] + Df u          (linearised felt motion at the head, see `felt_matrices`)
//! x_v'  = Av x_v + Bv (y_sim - y_ref)
//! e     = Cv x_v + Dv (y_sim - y_ref) (perceived error: simulator minus vehicle)
//! ```
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use washout_kinematics::{skew, G};
use washout_lti::{StateSpace, TransferFunction};

use crate::CueingError;

/// Number of platform degrees of freedom (and of inputs).
pub const NQ: usize = 6;

/// Linearised felt motion at the head point `r` (in the upper frame), about neutral:
/// `f - (0,0,G) ≈ q''_xyz + α × r + (-G pitch, G roll, 0)`, `ω ≈ (roll', pitch', yaw')`, with
/// `α = (roll'', pitch'', yaw'')`. Returns `(Cf, Df)`: `y = Cf [q; q'] + Df u`.
pub fn felt_matrices(head: &Vector3<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut cf = DMatrix::zeros(6, 12);
    cf[(0, 4)] = -G; // tilt: nose up (negative pitch) is felt as forward specific force
    cf[(1, 3)] = G; // right side down (positive roll) is felt as leftward specific force
    for a in 0..3 {
        cf[(3 + a, 9 + a)] = 1.0;
    }
    let mut df = DMatrix::zeros(6, 6);
    for a in 0..3 {
        df[(a, a)] = 1.0;
    }
    // α × r = -r × α = -skew(r) α
    let m: Matrix3<f64> = -skew(head);
    for i in 0..3 {
        for j in 0..3 {
            df[(i, 3 + j)] = m[(i, j)];
        }
    }
    (cf, df)
}

/// Real roots of a polynomial (descending coefficients), or `None` when some root is complex.
fn real_roots(p: &[f64]) -> Option<Vec<f64>> {
    let n = p.len() - 1;
    if n == 0 {
        return Some(vec![]);
    }
    let mut c = DMatrix::zeros(n, n);
    for j in 0..n {
        c[(0, j)] = -p[j + 1] / p[0];
    }
    for i in 1..n {
        c[(i, i - 1)] = 1.0;
    }
    let ev = c.complex_eigenvalues();
    let mut out = Vec::with_capacity(n);
    for z in ev.iter() {
        if z.im.abs() > 1e-9 * (1.0 + z.re.abs()) {
            return None;
        }
        out.push(z.re);
    }
    Some(out)
}

fn poly_from_roots(gain: f64, roots: &[f64]) -> Vec<f64> {
    let mut p = vec![gain];
    for r in roots {
        let mut q = vec![0.0; p.len() + 1];
        for (i, c) in p.iter().enumerate() {
            q[i] += c;
            q[i + 1] -= c * r;
        }
        p = q;
    }
    p
}

/// Model-order reduction of a vestibular transfer function for prediction over a horizon of a
/// few seconds: real poles faster than `fast` rad/s are replaced by their DC gain (a factor
/// `1/(s/|p| + 1)` becomes 1), and pole–zero pairs both slower than `slow` rad/s are cancelled
/// (a factor `(s - z)/(s - p)`, equal to 1 at high frequency, becomes 1). Systems with complex
/// roots are returned unchanged.
pub fn reduce_tf(tf: &TransferFunction, fast: f64, slow: f64) -> TransferFunction {
    let (Some(mut zeros), Some(mut poles)) = (real_roots(tf.num()), real_roots(tf.den())) else {
        return tf.clone();
    };
    let lead = tf.num()[0] / tf.den()[0];
    // Gain in zero-pole-gain form: G(s) = k Π(s - z) / Π(s - p).
    let mut k = lead;
    // Drop fast poles keeping the DC gain: 1/(s - p) -> 1/(-p).
    poles.retain(|p| {
        if p.abs() > fast {
            k /= -p;
            false
        } else {
            true
        }
    });
    // Cancel slow pole/zero pairs (HF gain of (s - z)/(s - p) is 1).
    loop {
        let zi = zeros.iter().position(|z| z.abs() < slow);
        let pi = poles.iter().position(|p| p.abs() < slow);
        match (zi, pi) {
            (Some(zi), Some(pi)) => {
                zeros.remove(zi);
                poles.remove(pi);
            }
            _ => break,
        }
    }
    let num = poly_from_roots(k, &zeros);
    let den = poly_from_roots(1.0, &poles);
    TransferFunction::new(num, den).unwrap_or_else(|_| tf.clone())
}

/// The six vestibular channels `[otolith x, y, z, canal roll, pitch, yaw]` as one block-diagonal
/// state-space model with 6 inputs and 6 outputs.
pub fn vestibular_block(tfs: &[TransferFunction; 6]) -> StateSpace {
    let parts: Vec<StateSpace> = tfs.iter().map(|t| t.to_state_space()).collect();
    let nv: usize = parts.iter().map(|p| p.nstates()).sum();
    let mut a = DMatrix::zeros(nv, nv);
    let mut b = DMatrix::zeros(nv, 6);
    let mut c = DMatrix::zeros(6, nv);
    let mut d = DMatrix::zeros(6, 6);
    let mut o = 0;
    for (ch, p) in parts.iter().enumerate() {
        let n = p.nstates();
        a.view_mut((o, o), (n, n)).copy_from(&p.a);
        b.view_mut((o, ch), (n, 1)).copy_from(&p.b);
        c.view_mut((ch, o), (1, n)).copy_from(&p.c);
        d[(ch, ch)] = p.d[(0, 0)];
        o += n;
    }
    StateSpace { a, b, c, d }
}

/// One exactly discretised prediction step of length `h`:
/// `X+ = ad X + bd u + ed y_ref`.
#[derive(Debug, Clone)]
pub struct Step {
    /// Step length, s.
    pub h: f64,
    /// State transition.
    pub ad: DMatrix<f64>,
    /// Input (acceleration) matrix.
    pub bd: DMatrix<f64>,
    /// Reference matrix.
    pub ed: DMatrix<f64>,
}

/// The continuous augmented model and its discretisations.
#[derive(Debug, Clone)]
pub struct PredictionModel {
    /// State dimension `12 + n_v`.
    pub nx: usize,
    /// Continuous `A`.
    pub a: DMatrix<f64>,
    /// Continuous `B` (acceleration input).
    pub b: DMatrix<f64>,
    /// Continuous `E` (reference input).
    pub e: DMatrix<f64>,
    /// Perceived-error output `e = ce X + de u + fe y_ref`.
    pub ce: DMatrix<f64>,
    /// Feed-through of the input to the perceived error.
    pub de: DMatrix<f64>,
    /// Feed-through of the reference to the perceived error.
    pub fe: DMatrix<f64>,
    /// Linearised felt motion `y = cf [q; q'] + df u`.
    pub cf: DMatrix<f64>,
    /// See `cf`.
    pub df: DMatrix<f64>,
}

impl PredictionModel {
    /// Assemble the augmented model for head point `head` and vestibular channels `tfs`.
    pub fn new(head: &Vector3<f64>, tfs: &[TransferFunction; 6]) -> PredictionModel {
        let (cf, df) = felt_matrices(head);
        let v = vestibular_block(tfs);
        let nv = v.nstates();
        let nx = 12 + nv;
        let mut a = DMatrix::zeros(nx, nx);
        for i in 0..6 {
            a[(i, 6 + i)] = 1.0;
        }
        a.view_mut((12, 0), (nv, 12)).copy_from(&(&v.b * &cf));
        a.view_mut((12, 12), (nv, nv)).copy_from(&v.a);
        let mut b = DMatrix::zeros(nx, 6);
        for i in 0..6 {
            b[(6 + i, i)] = 1.0;
        }
        b.view_mut((12, 0), (nv, 6)).copy_from(&(&v.b * &df));
        let mut e = DMatrix::zeros(nx, 6);
        e.view_mut((12, 0), (nv, 6)).copy_from(&(-&v.b));
        let mut ce = DMatrix::zeros(6, nx);
        ce.view_mut((0, 0), (6, 12)).copy_from(&(&v.d * &cf));
        ce.view_mut((0, 12), (6, nv)).copy_from(&v.c);
        let de = &v.d * &df;
        let fe = -&v.d;
        PredictionModel {
            nx,
            a,
            b,
            e,
            ce,
            de,
            fe,
            cf,
            df,
        }
    }

    /// Exact zero-order-hold discretisation over a step of `h` seconds (Van Loan).
    pub fn discretize(&self, h: f64) -> Result<Step, CueingError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(CueingError::Setup(format!(
                "prediction step {h} s is not positive"
            )));
        }
        let nx = self.nx;
        let mut m = DMatrix::zeros(nx + 12, nx + 12);
        m.view_mut((0, 0), (nx, nx)).copy_from(&(&self.a * h));
        m.view_mut((0, nx), (nx, 6)).copy_from(&(&self.b * h));
        m.view_mut((0, nx + 6), (nx, 6)).copy_from(&(&self.e * h));
        let x = m.exp();
        if x.iter().any(|v| !v.is_finite()) {
            return Err(CueingError::Setup(format!(
                "prediction model discretisation at h = {h} s is not finite"
            )));
        }
        Ok(Step {
            h,
            ad: x.view((0, 0), (nx, nx)).into_owned(),
            bd: x.view((0, nx), (nx, 6)).into_owned(),
            ed: x.view((0, nx + 6), (nx, 6)).into_owned(),
        })
    }
}

/// Non-uniform prediction grid: `n` steps `h_k = dt r^k` (k = 0..n) whose sum is `horizon`; the
/// first step is the control tick, so the first planned move is the command.
pub fn geometric_grid(dt: f64, horizon: f64, n: usize) -> Result<Vec<f64>, CueingError> {
    if n == 0 || !(horizon.is_finite() && horizon > 0.0) {
        return Err(CueingError::Config {
            field: "mpc.steps / mpc.horizon_s".into(),
            value: format!("{n} / {horizon}"),
            reason: "need at least one step and a positive horizon".into(),
        });
    }
    if horizon < dt * n as f64 * (1.0 - 1e-9) {
        return Err(CueingError::Config {
            field: "mpc.horizon_s".into(),
            value: format!("{horizon}"),
            reason: format!("shorter than {n} steps of the control tick {dt} s"),
        });
    }
    let sum = |r: f64| -> f64 { (0..n).map(|k| dt * r.powi(k as i32)).sum() };
    let (mut lo, mut hi) = (1.0, 2.0);
    while sum(hi) < horizon {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sum(mid) < horizon {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let r = 0.5 * (lo + hi);
    Ok((0..n).map(|k| dt * r.powi(k as i32)).collect())
}

/// `y_ref` of the prediction model from the vehicle's specific force and angular velocity.
pub fn reference_vector(f: &Vector3<f64>, w: &Vector3<f64>, out: &mut DVector<f64>) {
    out[0] = f.x;
    out[1] = f.y;
    out[2] = f.z - G;
    out[3] = w.x;
    out[4] = w.y;
    out[5] = w.z;
}
