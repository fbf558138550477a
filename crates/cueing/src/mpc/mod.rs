//! Model-predictive washout: one Clarabel QP per control tick.
//!
//! At every tick the controller predicts, over a horizon of a few seconds on a non-uniform grid
//! whose first step is the control tick, the platform's six degrees of freedom (double
//! integrators driven by their accelerations) and the driver's vestibular response (otoliths
//! and canals, [`model`]) to the *difference* between the motion felt in the cab (linearised,
//! gravity rotated by the tilt included, so tilt coordination emerges from the optimisation) and
//! the vehicle's motion. It minimises the perceived error plus washout, effort and smoothness
//! terms subject to hard limits ([`qp`]): leg strokes and piston speeds linearised with the
//! inverse-kinematics Jacobian about the previous plan (with a margin), the false-rotation-rate
//! (tilt-rate perception) limit, tilt-acceleration and acceleration boxes, per-axis pose limits
//! and a terminal rest condition (the platform is at rest, inside its limits, at the end of the
//! horizon, so it can always stop). The first planned move is the command.
//!
//! When Clarabel returns anything but `Solved`, runs over the per-tick budget, or the solution
//! fails the check by the true inverse kinematics, the controller follows the previous plan (it
//! ends at rest inside the limits) and then brakes to neutral, and reports
//! [`CueStatus::Fallback`].
use std::time::Instant;

use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverJSONReadWrite,
    SolverStatus, SupportedConeT,
};
use nalgebra::{DVector, Vector3};
use serde::{Deserialize, Serialize};
use washout_kinematics::{Platform, Pose};
use washout_lti::TransferFunction;

use crate::{
    CueInput, CueOutput, CueStatus, CueingAlgorithm, CueingError, FallbackReason, PlatformMotion,
    VehicleMotion,
};

pub mod model;
pub mod qp;

use model::{geometric_grid, reduce_tf, reference_vector, PredictionModel, Step};
use qp::Qp;

/// Cost weights of the MPC (TOML table `[mpc.weights]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcWeights {
    /// Perceived specific-force error x, y, z, per (m/s²)² s.
    pub perceived_f: [f64; 3],
    /// Perceived angular-velocity error roll, pitch, yaw, per (rad/s)² s.
    pub perceived_w: [f64; 3],
    /// Washout of the pose (x, y, z m; roll, pitch, yaw rad) towards neutral, per unit² s.
    pub position: [f64; 6],
    /// Washout of the pose rate, per unit² s.
    pub velocity: [f64; 6],
    /// Input effort (pose acceleration), per unit² s.
    pub effort: [f64; 6],
    /// Smoothness: squared change of the acceleration between steps over the mean step length.
    pub jerk: [f64; 6],
    /// Terminal pose penalty at the end of the horizon.
    pub terminal: [f64; 6],
    /// Discount time constant of the perceived-error terms, s (weight `h exp(-t/τ)`): the
    /// reference is held constant over the horizon, so near-term errors are trusted more.
    pub perceived_discount_s: f64,
}

impl Default for MpcWeights {
    fn default() -> Self {
        MpcWeights {
            perceived_f: [1.0, 1.0, 0.5],
            perceived_w: [2.0, 2.0, 2.0],
            position: [2.0, 2.0, 4.0, 0.5, 0.5, 2.0],
            velocity: [0.5, 0.5, 1.0, 0.5, 0.5, 0.5],
            effort: [0.005, 0.005, 0.005, 0.01, 0.01, 0.01],
            jerk: [1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4],
            terminal: [5.0, 5.0, 5.0, 1.0, 1.0, 5.0],
            perceived_discount_s: 0.5,
        }
    }
}

/// Clarabel settings used by the MPC (TOML table `[mpc.solver]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Sparse LDL backend: `qdldl` (default) or `faer`.
    pub linear_solver: String,
    /// Absolute and relative gap and feasibility tolerances.
    pub tolerance: f64,
    /// Iteration limit.
    pub max_iter: u32,
    /// Iterative refinement of the KKT solves.
    pub iterative_refinement: bool,
    /// Threads for the linear solver.
    pub threads: u32,
}

impl Default for SolverConfig {
    fn default() -> Self {
        SolverConfig {
            linear_solver: "qdldl".into(),
            tolerance: 1e-5,
            max_iter: 40,
            iterative_refinement: false,
            threads: 1,
        }
    }
}

/// MPC parameters (TOML table `[mpc]`); every key optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Prediction horizon, s.
    pub horizon_s: f64,
    /// Number of prediction steps (geometric grid, first step = control tick).
    pub steps: usize,
    /// Use reduced-order vestibular models in the prediction (drop poles faster than 20 rad/s and
    /// adaptation pole–zero pairs slower than 0.05 rad/s, irrelevant over a 2 s horizon).
    pub reduced_vestibular: bool,
    /// Margin subtracted from both stroke ends for the linearised leg constraints, m.
    pub stroke_margin_m: f64,
    /// False rotation rate limit (platform rate beyond the vehicle's own), roll, pitch, yaw, deg/s.
    pub false_rate_limit_deg_s: [f64; 3],
    /// Tilt (roll and pitch) acceleration limit beyond the vehicle's own, deg/s².
    pub tilt_accel_limit_deg_s2: f64,
    /// Yaw acceleration limit beyond the vehicle's own, deg/s².
    pub yaw_accel_limit_deg_s2: f64,
    /// Translational acceleration limit per axis, m/s².
    pub linear_accel_limit: f64,
    /// Per-tick time budget for the solve, ms; over budget counts as a fallback.
    pub budget_ms: f64,
    /// Use the preview of the vehicle's future motion when the input carries one (an oracle).
    pub preview: bool,
    /// Prediction of the reference over the horizon, per channel `[f_x, f_y, f_z, ω_roll,
    /// ω_pitch, ω_yaw]`: the current value decays towards rest as `exp(-t / τ)` with this time
    /// constant, s; `inf` holds it constant. Default: hold every channel. Measured on the
    /// library: `[inf, 0.5, inf, 0.5, 0.5, 0.5]` (steering manoeuvres are transient, braking and
    /// accelerating sustained) lowers the lateral perceived-force RMSE by a further 8 %.
    pub reference_decay_s: [f64; 6],
    /// Trend term of the reference prediction, per channel, s (0: none): the reference's current
    /// rate of change `ẏ` (filtered over `reference_slope_filter_s`) is extrapolated as
    /// `ẏ τ (1 - exp(-t / τ))`, i.e. the current rise continues and fades within `τ`. The
    /// prediction is then `y(t) = y(now) exp(-t / τ_decay) + ẏ τ (1 - exp(-t / τ))`. Default: no
    /// trend (the reference is held, as the default asks); see
    /// `problems/configs/mpc-predict.toml` for a measured setting.
    pub reference_trend_s: [f64; 6],
    /// Time constant of the first-order filter on the reference's rate of change, s.
    pub reference_slope_filter_s: f64,
    /// The vestibular model inside the prediction (default Telban & Cardullo).
    pub vestibular: washout_perception::VestibularConfig,
    /// Cost weights.
    pub weights: MpcWeights,
    /// Solver settings.
    pub solver: SolverConfig,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            horizon_s: 2.0,
            steps: 6,
            reduced_vestibular: true,
            stroke_margin_m: 0.005,
            false_rate_limit_deg_s: [3.0, 3.0, 3.0],
            tilt_accel_limit_deg_s2: 5.0,
            yaw_accel_limit_deg_s2: 60.0,
            linear_accel_limit: 4.0,
            budget_ms: 4.0,
            preview: false,
            reference_decay_s: [f64::INFINITY; 6],
            reference_trend_s: [0.0; 6],
            reference_slope_filter_s: 0.05,
            vestibular: washout_perception::VestibularConfig::default(),
            weights: MpcWeights::default(),
            solver: SolverConfig::default(),
        }
    }
}

fn cfg_err(field: &str, value: impl std::fmt::Debug, reason: &str) -> CueingError {
    CueingError::Config {
        field: format!("mpc.{field}"),
        value: format!("{value:?}"),
        reason: reason.into(),
    }
}

impl MpcConfig {
    /// Check every value; errors name the field, the value and the reason.
    pub fn validate(&self) -> Result<(), CueingError> {
        let pos = |f: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(cfg_err(f, v, "must be positive and finite"))
            }
        };
        pos("horizon_s", self.horizon_s)?;
        if self.steps == 0 || self.steps > 200 {
            return Err(cfg_err("steps", self.steps, "must be between 1 and 200"));
        }
        if !(self.stroke_margin_m.is_finite() && self.stroke_margin_m >= 0.0) {
            return Err(cfg_err(
                "stroke_margin_m",
                self.stroke_margin_m,
                "must be >= 0",
            ));
        }
        for v in self.false_rate_limit_deg_s {
            pos("false_rate_limit_deg_s", v)?;
        }
        pos("tilt_accel_limit_deg_s2", self.tilt_accel_limit_deg_s2)?;
        pos("yaw_accel_limit_deg_s2", self.yaw_accel_limit_deg_s2)?;
        pos("linear_accel_limit", self.linear_accel_limit)?;
        pos("budget_ms", self.budget_ms)?;
        for t in self.reference_decay_s {
            if t.is_nan() || t <= 0.0 {
                return Err(cfg_err(
                    "reference_decay_s",
                    self.reference_decay_s,
                    "time constants must be > 0 (inf: hold)",
                ));
            }
        }
        if self
            .reference_trend_s
            .iter()
            .any(|t| !(t.is_finite() && *t >= 0.0))
        {
            return Err(cfg_err(
                "reference_trend_s",
                self.reference_trend_s,
                "time constants must be finite and >= 0 (0: no trend)",
            ));
        }
        pos("reference_slope_filter_s", self.reference_slope_filter_s)?;
        if self.weights.perceived_discount_s.is_nan() || self.weights.perceived_discount_s <= 0.0 {
            return Err(cfg_err(
                "weights.perceived_discount_s",
                self.weights.perceived_discount_s,
                "must be positive (use a large value for no discount)",
            ));
        }
        let w = &self.weights;
        let all: Vec<(&str, &[f64])> = vec![
            ("weights.perceived_f", &w.perceived_f),
            ("weights.perceived_w", &w.perceived_w),
            ("weights.position", &w.position),
            ("weights.velocity", &w.velocity),
            ("weights.effort", &w.effort),
            ("weights.jerk", &w.jerk),
            ("weights.terminal", &w.terminal),
        ];
        for (name, vals) in all {
            if vals.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(cfg_err(name, vals, "weights must be finite and >= 0"));
            }
        }
        if w.effort.iter().any(|v| *v <= 0.0) {
            return Err(cfg_err(
                "weights.effort",
                w.effort,
                "must be > 0 (keeps the QP strictly convex)",
            ));
        }
        match self.solver.linear_solver.as_str() {
            "qdldl" | "faer" => {}
            _ => {
                return Err(cfg_err(
                    "solver.linear_solver",
                    &self.solver.linear_solver,
                    "expected `qdldl` or `faer`",
                ))
            }
        }
        if !(self.solver.tolerance.is_finite()
            && self.solver.tolerance > 0.0
            && self.solver.tolerance < 1.0)
        {
            return Err(cfg_err(
                "solver.tolerance",
                self.solver.tolerance,
                "must lie in (0, 1)",
            ));
        }
        if self.solver.max_iter == 0 {
            return Err(cfg_err(
                "solver.max_iter",
                self.solver.max_iter,
                "must be at least 1",
            ));
        }
        if self.solver.threads == 0 {
            return Err(cfg_err(
                "solver.threads",
                self.solver.threads,
                "must be at least 1",
            ));
        }
        Ok(())
    }
}

/// Counters of the MPC.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MpcStats {
    /// QPs solved (any status).
    pub solves: u64,
    /// Ticks that fell back.
    pub fallbacks: u64,
    /// Status of the last solve.
    pub last_status: Option<SolverStatus>,
    /// Iterations of the last solve.
    pub last_iterations: u32,
    /// Wall time of the last solve, s.
    pub last_solve_s: f64,
}

/// The MPC washout.
pub struct MpcWashout {
    cfg: MpcConfig,
    platform: Platform,
    dt: f64,
    qp: Qp,
    solver: DefaultSolver<f64>,
    tick: Step,
    /// Node times from now, s (t_1 .. t_N).
    node_t: Vec<f64>,
    /// Current model state X_0.
    x0: DVector<f64>,
    x_tmp: DVector<f64>,
    x_check: DVector<f64>,
    u_prev: [f64; 6],
    /// The last accepted plan: node poses (t = 0 first), inputs per step.
    plan_q: Vec<[f64; 6]>,
    plan_u: Vec<[f64; 6]>,
    plan_valid: bool,
    /// Ticks since the plan was made (0: made this tick).
    plan_age: usize,
    y: Vec<DVector<f64>>,
    y_now: DVector<f64>,
    /// The reference of the previous tick and its filtered rate of change (trend prediction).
    y_last: [f64; 6],
    slope: [f64; 6],
    /// Angular-velocity reference of the first step at the last tick.
    w_prev: Vector3<f64>,
    /// Angular acceleration of the reference per prediction step.
    alpha: Vec<Vector3<f64>>,
    stats: MpcStats,
}

impl MpcWashout {
    /// Build the controller for tick `dt` on `platform`.
    pub fn new(cfg: &MpcConfig, platform: &Platform, dt: f64) -> Result<Self, CueingError> {
        cfg.validate()?;
        if !(dt.is_finite() && dt > 0.0 && dt < 1.0) {
            return Err(CueingError::Config {
                field: "rate".into(),
                value: format!("dt = {dt} s"),
                reason: "tick must lie in (0, 1) s".into(),
            });
        }
        let params = cfg.vestibular.params().map_err(|e| CueingError::Config {
            field: "mpc.vestibular".into(),
            value: format!("{:?}", cfg.vestibular.model),
            reason: e.to_string(),
        })?;
        let mut tfs: [TransferFunction; 6] = std::array::from_fn(|i| {
            if i < 3 {
                params.otolith_tf(i)
            } else {
                params.canal_tf(i - 3)
            }
        });
        if cfg.reduced_vestibular {
            for tf in tfs.iter_mut() {
                *tf = reduce_tf(tf, 20.0, 0.05);
            }
        }
        let model = PredictionModel::new(&platform.head, &tfs);
        let grid = geometric_grid(dt, cfg.horizon_s, cfg.steps)?;
        let steps = grid
            .iter()
            .map(|h| model.discretize(*h))
            .collect::<Result<Vec<_>, _>>()?;
        let tick = model.discretize(dt)?;

        let j0 = platform.jacobian_pose(&Pose::NEUTRAL);
        let qp = Qp::new(&model, steps, &cfg.weights, &j0);
        let mut node_t = Vec::with_capacity(qp.n_steps);
        let mut acc = 0.0;
        for st in &qp.steps {
            acc += st.h;
            node_t.push(acc);
        }
        let settings = solver_settings(cfg)?;
        let cones = [
            SupportedConeT::ZeroConeT(qp.n_eq),
            SupportedConeT::NonnegativeConeT(qp.n_ineq),
        ];
        let solver = DefaultSolver::new(&qp.p, &qp.q, &qp.a, &qp.b, &cones, settings)
            .map_err(|e| CueingError::Setup(format!("Clarabel setup: {e}")))?;
        let nx = qp.nx;
        let n_steps = qp.n_steps;
        let mut me = MpcWashout {
            cfg: cfg.clone(),
            platform: platform.clone(),
            dt,
            qp,
            solver,
            tick,
            node_t,
            x0: DVector::zeros(nx),
            x_tmp: DVector::zeros(nx),
            x_check: DVector::zeros(nx),
            u_prev: [0.0; 6],
            plan_q: vec![[0.0; 6]; n_steps + 1],
            plan_u: vec![[0.0; 6]; n_steps],
            plan_valid: false,
            plan_age: 0,
            y: vec![DVector::zeros(6); n_steps],
            y_now: DVector::zeros(6),
            y_last: [0.0; 6],
            slope: [0.0; 6],
            w_prev: Vector3::zeros(),
            alpha: vec![Vector3::zeros(); n_steps],
            stats: MpcStats::default(),
        };
        me.reset(&PlatformMotion::neutral(), &VehicleMotion::at_rest())?;
        Ok(me)
    }

    /// Counters (solves, fallbacks, last status, iterations and solve time).
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// Change the per-tick time budget (ms) while running.
    pub fn set_budget_ms(&mut self, ms: f64) -> Result<(), CueingError> {
        if !(ms.is_finite() && ms > 0.0) {
            return Err(cfg_err("budget_ms", ms, "must be positive and finite"));
        }
        self.cfg.budget_ms = ms;
        Ok(())
    }

    /// The QP's size: (variables, constraint rows).
    pub fn qp_size(&self) -> (usize, usize) {
        (self.qp.n, self.qp.n_eq + self.qp.n_ineq)
    }

    /// The reference predicted at the last tick for each prediction step, channels `[f_x, f_y,
    /// f_z - g, ω_roll, ω_pitch, ω_yaw]` (SI units; allocates: for tests and diagnostics).
    pub fn predicted_reference(&self) -> Vec<[f64; 6]> {
        self.y
            .iter()
            .map(|y| std::array::from_fn(|c| y[c]))
            .collect()
    }

    /// Prediction grid step lengths, s.
    pub fn grid(&self) -> Vec<f64> {
        self.qp.steps.iter().map(|s| s.h).collect()
    }

    /// Write the QP of the last tick in Clarabel's own JSON format (its `save_to_file`).
    pub fn export_qp(&self, path: &std::path::Path) -> std::io::Result<()> {
        let mut f = std::fs::File::create(path)?;
        self.solver.save_to_file(&mut f)
    }

    /// Linearisation pose of node j (1-based): the last plan at the node's time, or the current
    /// pose when there is none.
    fn linearisation_pose(&self, j: usize) -> Pose {
        let q0 = Pose::from_vector(&self.x0.fixed_rows::<6>(0).into_owned());
        if !self.plan_valid {
            return q0;
        }
        // Plan node times relative to when it was made: 0, t_1, ..., t_N.
        let t = self.node_t[j - 1] + (self.plan_age as f64 + 1.0) * self.dt;
        let n = self.qp.n_steps;
        if t >= self.node_t[n - 1] {
            return Pose::from_array(self.plan_q[n]);
        }
        let mut lo_t = 0.0;
        for k in 0..n {
            let hi_t = self.node_t[k];
            if t <= hi_t {
                let s = (t - lo_t) / (hi_t - lo_t);
                let a = self.plan_q[k];
                let b = self.plan_q[k + 1];
                return Pose::from_array(std::array::from_fn(|c| a[c] + s * (b[c] - a[c])));
            }
            lo_t = hi_t;
        }
        q0
    }

    fn fill_references(&mut self, input: &CueInput<'_>) {
        reference_vector(
            &input.now.specific_force,
            &input.now.angular_velocity,
            &mut self.y_now,
        );
        let use_preview = self.cfg.preview && !input.preview.is_empty();
        let gain = self.dt / (self.cfg.reference_slope_filter_s + self.dt);
        for c in 0..6 {
            let rate = (self.y_now[c] - self.y_last[c]) / self.dt;
            self.slope[c] += gain * (rate - self.slope[c]);
            self.y_last[c] = self.y_now[c];
        }
        let mut t0 = 0.0;
        for k in 0..self.qp.n_steps {
            let h = self.qp.steps[k].h;
            if use_preview {
                // The command (node 1) is emitted now and judged against the vehicle's motion
                // now, so node times are shifted back by one tick: step k is referenced at its
                // mid time minus dt; `preview[i]` is the vehicle i + 1 ticks ahead.
                let tau = t0 + 0.5 * h - self.dt;
                if tau < 0.5 * self.dt {
                    self.y[k].copy_from(&self.y_now);
                } else {
                    let idx = ((tau / self.dt).round() as usize).saturating_sub(1);
                    let m = input.preview[idx.min(input.preview.len() - 1)];
                    reference_vector(&m.specific_force, &m.angular_velocity, &mut self.y[k]);
                }
            } else {
                // Predicted reference: y_c(t) = y_c(now) exp(-t / τ_c) + trend, t from the
                // emitted command (node 1), so the first step keeps the current value.
                let t = (t0 + 0.5 * h - self.dt).max(0.0);
                for c in 0..6 {
                    self.y[k][c] = self.y_now[c] * (-t / self.cfg.reference_decay_s[c]).exp();
                    let tt = self.cfg.reference_trend_s[c];
                    if tt > 0.0 {
                        self.y[k][c] += self.slope[c] * tt * (1.0 - (-t / tt).exp());
                    }
                }
            }
            t0 += h;
        }
    }

    fn update_constraints(&mut self) {
        let p = &self.platform;
        let m = self.cfg.stroke_margin_m;
        let (vmin, vmax) = (p.stroke_min + m, p.stroke_max - m);
        let smax = p.max_speed;
        let qmin = p.pose_limits.min.to_array();
        let qmax = p.pose_limits.max.to_array();
        let thr = self.cfg.false_rate_limit_deg_s.map(f64::to_radians);
        for j in 1..=self.qp.n_steps {
            let qbar = self.linearisation_pose(j);
            let jac = p.jacobian_pose(&qbar);
            let eb = qbar.body_rate_matrix();
            let vbar = p.displacements(&qbar);
            let jq = jac * qbar.to_vector();
            self.qp.set_node_linearisation(j, &jac, &eb);
            let r = self.qp.node_row(j);
            let b = &mut self.qp.b;
            for leg in 0..6 {
                b[r + leg] = vmax - vbar[leg] + jq[leg];
                b[r + 6 + leg] = -(vmin - vbar[leg] + jq[leg]);
                b[r + 12 + leg] = smax;
                b[r + 18 + leg] = smax;
            }
            for c in 0..6 {
                // A small margin keeps solver tolerance from touching the true limit.
                let mg = if c < 3 {
                    1e-3
                } else {
                    1e-3f64.to_radians() * 50.0
                };
                b[r + 24 + c] = qmax[c] - mg;
                b[r + 30 + c] = -(qmin[c] + mg);
            }
            let y = &self.y[j - 1];
            for a in 0..3 {
                let w = y[3 + a];
                b[r + 36 + a] = w.max(0.0) + thr[a];
                b[r + 39 + a] = -(w.min(0.0) - thr[a]);
            }
        }
        let tilt = self.cfg.tilt_accel_limit_deg_s2.to_radians();
        let yaw = self.cfg.yaw_accel_limit_deg_s2.to_radians();
        let lin = self.cfg.linear_accel_limit;
        for k in 0..self.qp.n_steps {
            let r = self.qp.input_row(k);
            let b = &mut self.qp.b;
            for c in 0..3 {
                b[r + c] = lin;
                b[r + 6 + c] = lin;
            }
            for a in 0..2 {
                let al = self.alpha[k][a];
                b[r + 3 + a] = al.max(0.0) + tilt;
                b[r + 9 + a] = -(al.min(0.0) - tilt);
            }
            let az = self.alpha[k][2];
            b[r + 5] = az.max(0.0) + yaw;
            b[r + 11] = -(az.min(0.0) - yaw);
        }
    }

    fn solve(&mut self) -> Result<(), FallbackReason> {
        let t = Instant::now();
        let ok = self.solver.update_A(&self.qp.a.nzval).is_ok()
            && self.solver.update_b(&self.qp.b).is_ok()
            && self.solver.update_q(&self.qp.q).is_ok();
        if !ok {
            return Err(FallbackReason::SolverStatus);
        }
        self.solver.solve();
        let elapsed = t.elapsed().as_secs_f64();
        let sol = &self.solver.solution;
        self.stats.solves += 1;
        self.stats.last_status = Some(sol.status);
        self.stats.last_iterations = sol.iterations;
        self.stats.last_solve_s = elapsed;
        if sol.status != SolverStatus::Solved {
            return Err(FallbackReason::SolverStatus);
        }
        if elapsed * 1e3 > self.cfg.budget_ms {
            return Err(FallbackReason::OverBudget);
        }
        if sol.x.iter().any(|v| !v.is_finite()) {
            return Err(FallbackReason::BadSolution);
        }
        Ok(())
    }

    /// Propagate X_0 by one tick with input `u`.
    fn propagate(&mut self, u: &[f64; 6]) {
        let st = &self.tick;
        self.x_tmp.gemv(1.0, &st.ad, &self.x0, 0.0);
        for c in 0..6 {
            self.x_tmp.axpy(u[c], &st.bd.column(c), 1.0);
            self.x_tmp.axpy(self.y_now[c], &st.ed.column(c), 1.0);
        }
        std::mem::swap(&mut self.x0, &mut self.x_tmp);
    }

    /// True when the pose of `x` lies inside the stroke (true IK) and pose limits.
    fn inside_limits(&self, x: &DVector<f64>) -> bool {
        let pose = Pose::from_vector(&x.fixed_rows::<6>(0).into_owned());
        if !(pose.is_finite() && self.platform.check_workspace(&pose).is_ok()) {
            return false;
        }
        // Stoppable: on every pose axis the braking distance at the axis's acceleration limit
        // fits before the limit it is moving towards.
        let lim = self.accel_limits();
        let lo = self.platform.pose_limits.min.to_array();
        let hi = self.platform.pose_limits.max.to_array();
        (0..6).all(|c| {
            let (q, v) = (x[c], x[6 + c]);
            let d = if v > 0.0 { hi[c] - q } else { q - lo[c] };
            v * v <= 2.0 * lim[c] * d.max(0.0) + 1e-12
        })
    }

    /// Acceleration limits per pose coordinate: translational, tilt, yaw.
    fn accel_limits(&self) -> [f64; 6] {
        let tilt = self.cfg.tilt_accel_limit_deg_s2.to_radians();
        let yaw = self.cfg.yaw_accel_limit_deg_s2.to_radians();
        let l = self.cfg.linear_accel_limit;
        [l, l, l, tilt, tilt, yaw]
    }

    /// Braking input towards neutral: a pull back to neutral (ω 0.6 rad/s, angles within the
    /// false-rate limit) through a speed loop, overridden by full deceleration on any axis whose
    /// braking distance reaches the limit it is moving towards.
    fn brake_input(&self) -> [f64; 6] {
        let wn: f64 = 0.6;
        let lim = self.accel_limits();
        let lo = self.platform.pose_limits.min.to_array();
        let hi = self.platform.pose_limits.max.to_array();
        let thr = self.cfg.false_rate_limit_deg_s.map(f64::to_radians);
        std::array::from_fn(|c| {
            let (q, v) = (self.x0[c], self.x0[6 + c]);
            let d = if v > 0.0 { hi[c] - q } else { q - lo[c] };
            if v * v >= 2.0 * 0.8 * lim[c] * d.max(0.0) && v != 0.0 {
                return -v.signum() * lim[c];
            }
            let mut target_v = -wn * q;
            if c >= 3 {
                target_v = target_v.clamp(-0.8 * thr[c - 3], 0.8 * thr[c - 3]);
            }
            // Speed loop towards the target velocity (time constant 0.1 s).
            let u = (target_v - v) * 10.0;
            u.clamp(-lim[c], lim[c])
        })
    }
}

fn solver_settings(cfg: &MpcConfig) -> Result<DefaultSettings<f64>, CueingError> {
    let s = &cfg.solver;
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(s.tolerance)
        .tol_gap_rel(s.tolerance)
        .tol_feas(s.tolerance)
        .max_iter(s.max_iter)
        .iterative_refinement_enable(s.iterative_refinement)
        .direct_solve_method(s.linear_solver.clone())
        .max_threads(s.threads)
        // No Clarabel time limit: its solve time is the sum of all its top-level timers, which
        // include setup and the data-update timers accumulated over every tick (upstream issue
        // 233), so any finite limit is eventually exceeded on every solve of a long run (MaxTime
        // forever after ~50 s of cumulative updates). The budget is enforced with a wall clock
        // around the solve instead.
        .time_limit(f64::INFINITY)
        .build()
        .map_err(|e| CueingError::Setup(format!("Clarabel settings: {e}")))
}

impl CueingAlgorithm for MpcWashout {
    fn name(&self) -> &'static str {
        "mpc"
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    fn export_problem(&self, path: &std::path::Path) -> std::io::Result<bool> {
        self.export_qp(path).map(|()| true)
    }

    fn reset(
        &mut self,
        state: &PlatformMotion,
        vehicle: &VehicleMotion,
    ) -> Result<(), CueingError> {
        crate::check_start(state, vehicle)?;
        let report = self.platform.check_workspace(&state.pose);
        if !report.is_ok() {
            return Err(CueingError::BadStart(report.to_string()));
        }
        self.x0.fill(0.0);
        for c in 0..6 {
            self.x0[c] = state.pose.to_array()[c];
            self.x0[6 + c] = state.velocity[c];
            self.u_prev[c] = state.acceleration[c];
        }
        self.plan_valid = false;
        self.plan_age = 0;
        self.w_prev = vehicle.angular_velocity;
        self.alpha.iter_mut().for_each(|a| *a = Vector3::zeros());
        reference_vector(
            &vehicle.specific_force,
            &vehicle.angular_velocity,
            &mut self.y_now,
        );
        for c in 0..6 {
            self.y_last[c] = self.y_now[c];
        }
        self.slope = [0.0; 6];
        Ok(())
    }

    fn step(&mut self, input: &CueInput<'_>) -> Result<CueOutput, CueingError> {
        input.validate(self.dt)?;
        self.fill_references(input);
        // The reference's angular acceleration per step, unfiltered: the rate band at node k+1
        // moves by this much from node k, so allowing the platform this much beyond the tilt- and
        // yaw-acceleration limits is exactly what keeps the band reachable (the QP feasible)
        // when the vehicle's own rate changes. Step 0 starts from the reference of the last tick.
        let w0 = Vector3::new(self.y[0][3], self.y[0][4], self.y[0][5]);
        self.alpha[0] = (w0 - self.w_prev) / self.dt;
        for k in 1..self.qp.n_steps {
            let (a, b) = (&self.y[k - 1], &self.y[k]);
            let dw = Vector3::new(b[3] - a[3], b[4] - a[4], b[5] - a[5]);
            self.alpha[k] = dw / self.qp.steps[k].h;
        }
        self.w_prev = w0;

        self.update_constraints();
        self.qp.set_dynamics_rhs(&self.x0, &self.y);
        self.qp.set_linear_cost(&self.y, &self.u_prev);

        let mut status = CueStatus::Nominal;
        let u0: [f64; 6] = match self.solve() {
            Ok(()) => {
                let uc = self.qp.u_col(0);
                let u: [f64; 6] = std::array::from_fn(|c| self.solver.solution.x[uc + c]);
                // Check the command by the true inverse kinematics before accepting.
                self.x_check.copy_from(&self.x0);
                self.propagate(&u);
                let good = self.inside_limits(&self.x0);
                std::mem::swap(&mut self.x0, &mut self.x_check);
                if good {
                    let x = &self.solver.solution.x;
                    // Store the plan: node poses from X_0 and the solution.
                    for c in 0..6 {
                        self.plan_q[0][c] = self.x0[c];
                    }
                    for kk in 0..self.qp.n_steps {
                        let xc = self.qp.x_col(kk + 1);
                        let uc = self.qp.u_col(kk);
                        self.plan_q[kk + 1].copy_from_slice(&x[xc..xc + 6]);
                        self.plan_u[kk].copy_from_slice(&x[uc..uc + 6]);
                    }
                    self.plan_valid = true;
                    self.plan_age = 0;
                    u
                } else {
                    status = CueStatus::Fallback(FallbackReason::BadSolution);
                    self.fallback_input()
                }
            }
            Err(reason) => {
                status = CueStatus::Fallback(reason);
                self.fallback_input()
            }
        };
        let mut u0 = u0;
        if matches!(status, CueStatus::Fallback(_)) {
            self.stats.fallbacks += 1;
            self.keep_rates_in_band(&mut u0, &input.now.angular_velocity);
            // Last guard: a fallback move that would leave the limits is replaced by the brake.
            self.x_check.copy_from(&self.x0);
            self.propagate(&u0);
            let good = self.inside_limits(&self.x0);
            std::mem::swap(&mut self.x0, &mut self.x_check);
            if !good {
                self.plan_valid = false;
                u0 = self.brake_input();
                self.keep_rates_in_band(&mut u0, &input.now.angular_velocity);
            }
        }
        self.propagate(&u0);
        self.u_prev = u0;
        let pose = Pose::from_vector(&self.x0.fixed_rows::<6>(0).into_owned());
        let velocity = self.x0.fixed_rows::<6>(6).into_owned();
        let acceleration = nalgebra::Vector6::from(u0);
        Ok(CueOutput {
            command: PlatformMotion {
                pose,
                velocity,
                acceleration,
            },
            status,
        })
    }
}

impl MpcWashout {
    /// Clamp the angular accelerations of a fallback move so that the next rates stay inside the
    /// false-rate band around the vehicle's current rate where one tick can reach it, or move
    /// towards it as fast as the acceleration limits allow.
    fn keep_rates_in_band(&self, u: &mut [f64; 6], w_vehicle: &Vector3<f64>) {
        let thr = self.cfg.false_rate_limit_deg_s.map(f64::to_radians);
        let tilt = self.cfg.tilt_accel_limit_deg_s2.to_radians();
        let yaw = self.cfg.yaw_accel_limit_deg_s2.to_radians();
        for a in 0..3 {
            let c = 3 + a;
            let w0 = self.x0[6 + c];
            let lo = w_vehicle[a].min(0.0) - 0.95 * thr[a];
            let hi = w_vehicle[a].max(0.0) + 0.95 * thr[a];
            let lim = if a < 2 { tilt } else { yaw } + self.alpha[0][a].abs();
            let (umin, umax) = ((lo - w0) / self.dt, (hi - w0) / self.dt);
            let (umin, umax) = (umin.max(-lim).min(lim), umax.min(lim).max(-lim));
            u[c] = u[c].clamp(umin.min(umax), umax.max(umin));
        }
    }

    /// The input of a fallback tick: the previous plan's input at its elapsed time, or, once the
    /// plan is used up (it ends at rest), a brake towards neutral.
    fn fallback_input(&mut self) -> [f64; 6] {
        if self.plan_valid {
            self.plan_age += 1;
            let t = self.plan_age as f64 * self.dt;
            let n = self.qp.n_steps;
            if t < self.node_t[n - 1] - 1e-12 {
                let k = self
                    .node_t
                    .iter()
                    .position(|nt| t < *nt - 1e-12)
                    .unwrap_or(n - 1);
                return self.plan_u[k];
            }
            self.plan_valid = false;
        }
        self.brake_input()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_sums_to_horizon_and_starts_at_tick() {
        let g = geometric_grid(0.01, 2.0, 10).unwrap();
        assert!((g.iter().sum::<f64>() - 2.0).abs() < 1e-9);
        assert!((g[0] - 0.01).abs() < 1e-15);
        assert!(g.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn reduction_drops_fast_pole_and_slow_pair() {
        // Telban & Cardullo, written out by hand: otolith 0.4 (10 s + 1)/((5 s + 1)(0.016 s + 1)),
        // canal 5.73·80 s²/((5.73 s + 1)(80 s + 1)).
        let oto = TransferFunction::new(vec![4.0, 0.4], vec![5.0 * 0.016, 5.016, 1.0]).unwrap();
        let (tl, ta) = (5.73, 80.0);
        let canal =
            TransferFunction::new(vec![tl * ta, 0.0, 0.0], vec![tl * ta, tl + ta, 1.0]).unwrap();
        let oto = reduce_tf(&oto, 20.0, 0.05);
        // K (τa s + 1)/(τL s + 1): DC 0.4, HF 0.8.
        assert_eq!(oto.order(), 1);
        assert!((oto.dc_gain() - 0.4).abs() < 1e-9);
        assert!((oto.freq_response(1e6).re - 0.8).abs() < 1e-4);
        let canal = reduce_tf(&canal, 20.0, 0.05);
        // τL s/(τL s + 1)
        assert_eq!(canal.order(), 1);
        let w = 0.3;
        let expect = nalgebra::Complex::new(0.0, 5.73 * w) / nalgebra::Complex::new(1.0, 5.73 * w);
        assert!((canal.freq_response(w) - expect).norm() < 1e-9);
    }
}
