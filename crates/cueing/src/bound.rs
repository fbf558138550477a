//! A lower bound on the perceived specific-force error that any causal washout can reach on a
//! given vehicle motion within the platform's limits: the clairvoyant optimum of a relaxed
//! problem.
//!
//! For one axis at a time (`x`: surge and pitch, `y`: sway and roll, `z`: heave) the whole
//! recorded motion is solved as one quadratic programme with Clarabel: the platform's
//! translational and tilt acceleration at every tick are free, the future is known exactly
//! once the vehicle moves, and the
//! objective is the metric itself, `Σ_k e_k²`, the perceived specific-force error of
//! `washout run` (`psim_f - pref_f`: the otolith model applied to the felt-minus-vehicle force).
//! Its square root over `N` is a lower bound on the RMSE of every controller that
//! * keeps the platform inside the pose box of the axis (translation and tilt limits of the
//!   platform file),
//! * keeps the platform's tilt rate `q` inside the false-rotation interval of the metric,
//!   `[min(0, w) - r, max(0, w) + r]` with `w` the vehicle's rate about the same axis and `r` the
//!   threshold (`washout run`'s `max_false_rotation_rate_deg_s` stays within `r`), and its tilt
//!   acceleration inside the same kind of interval around the vehicle's angular acceleration,
//!   widened by `accel_limit` (so both an absolute tilt-acceleration limit and one relative to
//!   the vehicle's own acceleration satisfy it),
//! * starts at rest in neutral and stays there until the vehicle's motion first departs from rest
//!   (any time-invariant controller for which "neutral, at rest, no input" is an equilibrium, as
//!   for both algorithms here: before the input changes, nothing can be known of it).
//!
//! Everything else is relaxed, so the bound is optimistic: leg strokes, piston speed and
//! acceleration are not imposed (`washout bound` reports the stroke the optimal trajectories
//! would need), the translational acceleration is free, the axes are independent (no shared
//! rate budget between roll and pitch, no yaw), the reference is known over the whole run, and
//! the model is the small-angle linearisation of the felt force at the head,
//!
//! * `x`: `f = a_x + h θ̈ - g θ` (θ pitch),
//! * `y`: `f = a_y - h φ̈ + g φ` (φ roll),
//! * `z`: `f = a_z`,
//!
//! with `h` the head's height above the upper frame (its exact counterpart is
//! [`washout_perception::cab::felt_in_cab`]; the neglected terms are second order in the angles
//! and rates: 1.5 % of the tilt cue at 10°).
//!
//! Time is discretised on the control tick: the translational acceleration `a_k` and the tilt
//! acceleration `α_k` are held over `[t_k, t_{k+1})` (position, tilt and their rates are exact
//! double integrals), and the otolith model is the exact zero-order-hold discretisation that the
//! simulator steps, so a controller's own commands give the same error sequence up to the
//! command interpolation.
//!
//! The reported RMSE comes from the smaller of Clarabel's primal and dual objectives (the dual
//! objective is a lower bound of the QP's optimum up to the solver's feasibility tolerance).
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use washout_lti::{LtiError, TransferFunction};
use washout_perception::false_rotation_band;

/// The axis of a bound problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundAxis {
    /// Surge with pitch tilt.
    X,
    /// Sway with roll tilt.
    Y,
    /// Heave (no tilt).
    Z,
}

impl BoundAxis {
    /// The linearised felt specific force of the model on this axis, m/s²: translation
    /// acceleration `accel`, tilt acceleration `tilt_accel` (rad/s²) and tilt `tilt` (rad; pitch
    /// for `X`, roll for `Y`) with the head `head_height` above the upper frame.
    pub fn felt(self, accel: f64, tilt_accel: f64, tilt: f64, head_height: f64) -> f64 {
        let (sh, sg) = self.signs();
        accel + sh * head_height * tilt_accel + sg * washout_kinematics::G * tilt
    }

    /// Signs `(σ_h, σ_g)` of the head-offset and gravity terms: `f = a + σ_h h q̇ + σ_g g θ`.
    fn signs(self) -> (f64, f64) {
        match self {
            BoundAxis::X => (1.0, -1.0),
            BoundAxis::Y => (-1.0, 1.0),
            BoundAxis::Z => (0.0, 0.0),
        }
    }
}

/// Limits of one axis for the bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundLimits {
    /// Translation range `[min, max]`, m.
    pub position: [f64; 2],
    /// Tilt range `[min, max]`, rad (ignored for [`BoundAxis::Z`]).
    pub tilt: [f64; 2],
    /// False-rotation threshold `r`: the tilt rate stays in `[min(0, w) - r, max(0, w) + r]`
    /// with `w` the vehicle's rate, rad/s.
    pub rate_limit: f64,
    /// Tilt acceleration limit, rad/s², applied in the same interval form around the vehicle's
    /// angular acceleration (`None`: free).
    pub accel_limit: Option<f64>,
}

/// One axis of a recorded vehicle motion.
#[derive(Debug, Clone, Copy)]
pub struct BoundInput<'a> {
    /// Tick, s.
    pub dt: f64,
    /// The vehicle's specific force on this axis at every tick, m/s² (for `z` without the
    /// gravity at rest, i.e. `f_z - g`).
    pub reference: &'a [f64],
    /// The vehicle's angular velocity about the tilt axis at every tick, rad/s (roll rate for
    /// `y`, pitch rate for `x`; ignored for `z`).
    pub vehicle_rate: &'a [f64],
    /// The first tick at which the platform may move (the vehicle's first departure from rest).
    pub rest_until: usize,
    /// Height of the head above the upper frame, m.
    pub head_height: f64,
}

/// The bound and the optimal trajectory.
#[derive(Debug, Clone)]
pub struct BoundSolution {
    /// Lower bound on the perceived specific-force RMSE, m/s².
    pub rmse: f64,
    /// RMSE of the returned trajectory (the primal objective), m/s².
    pub rmse_primal: f64,
    /// Perceived error at every tick, m/s².
    pub perceived_error: Vec<f64>,
    /// Translation at every tick, m.
    pub position: Vec<f64>,
    /// Tilt at every tick, rad.
    pub tilt: Vec<f64>,
    /// Solver status.
    pub status: SolverStatus,
}

/// Why a bound could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum BoundError {
    /// The input is empty, of unequal lengths or not finite.
    #[error("bound input: {0}")]
    Input(String),
    /// A limit is not usable.
    #[error("bound limit `{field}` = {value}: {reason}")]
    Limit {
        /// Which limit.
        field: &'static str,
        /// Its value.
        value: String,
        /// Why.
        reason: &'static str,
    },
    /// The otolith model could not be discretised.
    #[error("otolith model: {0}")]
    Model(#[from] LtiError),
    /// Clarabel did not solve the problem.
    #[error("the bound QP was not solved: Clarabel status {0:?}")]
    Solver(SolverStatus),
}

fn check_limits(l: &BoundLimits, axis: BoundAxis) -> Result<(), BoundError> {
    let range = |field: &'static str, r: [f64; 2]| {
        if r[0].is_finite() && r[1].is_finite() && r[0] <= 0.0 && r[1] >= 0.0 && r[0] < r[1] {
            Ok(())
        } else {
            Err(BoundError::Limit {
                field,
                value: format!("{r:?}"),
                reason: "needs finite min <= 0 <= max with min < max",
            })
        }
    };
    range("position", l.position)?;
    if axis != BoundAxis::Z {
        range("tilt", l.tilt)?;
        if !(l.rate_limit.is_finite() && l.rate_limit > 0.0) {
            return Err(BoundError::Limit {
                field: "rate_limit",
                value: l.rate_limit.to_string(),
                reason: "must be positive and finite",
            });
        }
        if let Some(a) = l.accel_limit {
            if !(a.is_finite() && a > 0.0) {
                return Err(BoundError::Limit {
                    field: "accel_limit",
                    value: a.to_string(),
                    reason: "must be positive and finite",
                });
            }
        }
    }
    Ok(())
}

/// Triplets of a sparse matrix being assembled row by row.
#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn push(&mut self, terms: &[(usize, f64)], rhs: f64) {
        let r = self.b.len();
        for &(c, v) in terms {
            if v != 0.0 {
                self.i.push(r);
                self.j.push(c);
                self.v.push(v);
            }
        }
        self.b.push(rhs);
    }
    fn len(&self) -> usize {
        self.b.len()
    }
}

/// Solve the clairvoyant bound problem of one axis with the otolith model `otolith` (the
/// configured perception model's otolith transfer function for this axis).
pub fn solve_bound(
    axis: BoundAxis,
    input: &BoundInput<'_>,
    limits: &BoundLimits,
    otolith: &TransferFunction,
) -> Result<BoundSolution, BoundError> {
    check_input(input)?;
    check_limits(limits, axis)?;
    let dss = otolith.to_state_space().discretize_zoh(input.dt)?;
    let n = input.reference.len();
    let lay = Layout::new(n, dss.ad.nrows());
    let mut rows = equality_rows(axis, input, &lay, &dss);
    let n_eq = rows.len();
    inequality_rows(axis, input, limits, &lay, &mut rows);
    let m = rows.len();
    let a = CscMatrix::new_from_triplets(m, lay.nv, rows.i, rows.j, rows.v);
    let diag: Vec<usize> = (lay.ie..lay.ie + n).collect();
    let p = CscMatrix::new_from_triplets(lay.nv, lay.nv, diag.clone(), diag, vec![1.0; n]);
    let q = vec![0.0; lay.nv];
    let cones = [
        SupportedConeT::ZeroConeT(n_eq),
        SupportedConeT::NonnegativeConeT(m - n_eq),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(std::env::var("BOUND_VERBOSE").is_ok())
        .max_iter(300)
        .build()
        .map_err(|e| BoundError::Input(format!("solver settings: {e:?}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &rows.b, &cones, settings)
        .map_err(|e| BoundError::Input(format!("solver setup: {e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return Err(BoundError::Solver(sol.status));
    }
    let nf = n as f64;
    let objective = sol.obj_val.min(sol.obj_val_dual).max(0.0);
    let x = &sol.x;
    let perceived_error = x[lay.ie..lay.ie + n].to_vec();
    let rmse_primal = (perceived_error.iter().map(|e| e * e).sum::<f64>() / nf).sqrt();
    Ok(BoundSolution {
        rmse: (2.0 * objective / nf).sqrt(),
        rmse_primal,
        perceived_error,
        position: x[lay.ip..lay.ip + n].to_vec(),
        tilt: x[lay.it..lay.it + n].to_vec(),
        status: sol.status,
    })
}

fn check_input(input: &BoundInput<'_>) -> Result<(), BoundError> {
    let n = input.reference.len();
    if n == 0 {
        return Err(BoundError::Input("no samples".into()));
    }
    if input.vehicle_rate.len() != n {
        return Err(BoundError::Input(format!(
            "{} reference samples but {} vehicle rates",
            n,
            input.vehicle_rate.len()
        )));
    }
    if !(input.dt.is_finite() && input.dt > 0.0) {
        return Err(BoundError::Input(format!("tick {} s", input.dt)));
    }
    if let Some(k) =
        (0..n).find(|&k| !input.reference[k].is_finite() || !input.vehicle_rate[k].is_finite())
    {
        return Err(BoundError::Input(format!("non-finite sample at tick {k}")));
    }
    if !input.head_height.is_finite() {
        return Err(BoundError::Input(format!(
            "head height {}",
            input.head_height
        )));
    }
    Ok(())
}

/// Variables: a (n), α (n), p (n+1), v (n+1), θ (n+1), q (n+1), w (ns (n+1)), e (n):
/// translational and tilt acceleration held over each tick, position, velocity, tilt, tilt
/// rate at the ticks, otolith states, perceived error. The fields are the first columns.
struct Layout {
    ia: usize,
    il: usize,
    ip: usize,
    iv: usize,
    it: usize,
    iq: usize,
    iw: usize,
    ie: usize,
    /// Number of variables.
    nv: usize,
    /// Otolith states.
    ns: usize,
}

impl Layout {
    fn new(n: usize, ns: usize) -> Layout {
        let ip = 2 * n;
        let iv = ip + n + 1;
        let it = iv + n + 1;
        let iq = it + n + 1;
        let iw = iq + n + 1;
        let ie = iw + ns * (n + 1);
        Layout {
            ia: 0,
            il: n,
            ip,
            iv,
            it,
            iq,
            iw,
            ie,
            nv: ie + n,
            ns,
        }
    }
}

/// The equalities: start at rest, exact double integrals over each tick, the otolith model
/// driven by the felt-minus-vehicle force and its output, rest before the vehicle moves.
fn equality_rows(
    axis: BoundAxis,
    input: &BoundInput<'_>,
    lay: &Layout,
    dss: &washout_lti::DiscreteStateSpace,
) -> Rows {
    let Layout {
        ia,
        il,
        ip,
        iv,
        it,
        iq,
        iw,
        ie,
        ns,
        ..
    } = *lay;
    let (n, dt) = (input.reference.len(), input.dt);
    let (sh, sg) = axis.signs();
    let (h, g) = (input.head_height, washout_kinematics::G);
    let mut eq = Rows::default();
    for start in [ip, iv, it, iq] {
        eq.push(&[(start, 1.0)], 0.0);
    }
    for j in 0..ns {
        eq.push(&[(iw + j, 1.0)], 0.0);
    }
    let mut terms: Vec<(usize, f64)> = Vec::with_capacity(8 + ns);
    let half = 0.5 * dt * dt;
    for k in 0..n {
        eq.push(&[(iv + k + 1, 1.0), (iv + k, -1.0), (ia + k, -dt)], 0.0);
        eq.push(
            &[
                (ip + k + 1, 1.0),
                (ip + k, -1.0),
                (iv + k, -dt),
                (ia + k, -half),
            ],
            0.0,
        );
        eq.push(&[(iq + k + 1, 1.0), (iq + k, -1.0), (il + k, -dt)], 0.0);
        eq.push(
            &[
                (it + k + 1, 1.0),
                (it + k, -1.0),
                (iq + k, -dt),
                (il + k, -half),
            ],
            0.0,
        );
        // Felt force f_k = a_k + σ_h h α_k + σ_g g θ_k.
        let felt = [(ia + k, 1.0), (il + k, sh * h), (it + k, sg * g)];
        let fref = input.reference[k];
        // w_{k+1} = Ad w_k + Bd (f_k - fref_k).
        for r in 0..ns {
            terms.clear();
            terms.push((iw + (k + 1) * ns + r, 1.0));
            for c in 0..ns {
                terms.push((iw + k * ns + c, -dss.ad[(r, c)]));
            }
            let bd = dss.bd[(r, 0)];
            for &(c, v) in &felt {
                terms.push((c, -bd * v));
            }
            eq.push(&terms, -bd * fref);
        }
        // e_k = C w_k + D (f_k - fref_k) (the output before the state advances).
        terms.clear();
        terms.push((ie + k, 1.0));
        for c in 0..ns {
            terms.push((iw + k * ns + c, -dss.c[(0, c)]));
        }
        let d = dss.d[(0, 0)];
        for &(c, v) in &felt {
            terms.push((c, -d * v));
        }
        eq.push(&terms, -d * fref);
        if k < input.rest_until {
            eq.push(&[(ia + k, 1.0)], 0.0);
        }
        if k < input.rest_until || axis == BoundAxis::Z {
            eq.push(&[(il + k, 1.0)], 0.0);
        }
    }
    eq
}

/// The inequalities `A x <= b`, appended: position box, and for a tilted axis the tilt box, the
/// false-rotation band on the tilt rate and the acceleration interval.
fn inequality_rows(
    axis: BoundAxis,
    input: &BoundInput<'_>,
    limits: &BoundLimits,
    lay: &Layout,
    ineq: &mut Rows,
) {
    let (n, dt) = (input.reference.len(), input.dt);
    let Layout { il, ip, it, iq, .. } = *lay;
    for k in 1..=n {
        ineq.push(&[(ip + k, 1.0)], limits.position[1]);
        ineq.push(&[(ip + k, -1.0)], -limits.position[0]);
    }
    if axis == BoundAxis::Z {
        return;
    }
    let w = input.vehicle_rate;
    for k in 1..=n {
        ineq.push(&[(it + k, 1.0)], limits.tilt[1]);
        ineq.push(&[(it + k, -1.0)], -limits.tilt[0]);
    }
    for k in 0..n {
        // The false-rotation band of the metric: [min(0, w) - r, max(0, w) + r].
        let (lo, hi) = false_rotation_band(w[k], limits.rate_limit);
        ineq.push(&[(iq + k, 1.0)], hi);
        ineq.push(&[(iq + k, -1.0)], -lo);
        if let Some(acc) = limits.accel_limit {
            // The same interval on the tilt acceleration around the vehicle's own (its
            // backward and forward differences: both conventions of a controller fit).
            let back = (w[k] - if k > 0 { w[k - 1] } else { 0.0 }) / dt;
            let fwd = if k + 1 < n {
                (w[k + 1] - w[k]) / dt
            } else {
                0.0
            };
            let hi = back.max(fwd).max(0.0) + acc;
            let lo = back.min(fwd).min(0.0) - acc;
            ineq.push(&[(il + k, 1.0)], hi);
            ineq.push(&[(il + k, -1.0)], -lo);
        }
    }
}
