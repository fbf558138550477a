//! The in-process simulated hydraulic rig.
//!
//! # Model (per cylinder)
//!
//! ```text
//!  r(t), f(t)            r_d = r(t-T), f_d = f(t-T)        u = Kp (r_d - x) + f_d
//!  ───────────► e^{-sT} ───────────────────────────► (+) ──► valve  ω_v/(s+ω_v) ──► q ──► sat(±V) ──► 1/s ──► x
//!  command, ff          transport delay (ring buffer)  ▲                     spool / flow            piston
//!                                                      └──────── -Kp x ─────────────────────────────────┘
//! ```
//!
//! * `x` piston displacement (m), `q` valve flow expressed as piston speed (m/s);
//! * `q' = ω_v (u - q)` with `ω_v = 2π valve_bandwidth_hz`, and `|q| <= V = max_speed` (the spool
//!   at its stop: flow saturation); `x' = q`;
//! * `u = Kp (r_d - x) + f_d`: proportional position loop (`Kp = position_gain_per_s`) plus the
//!   setpoint's velocity feed-forward `f`.
//!
//! In the linear region (no saturation) the closed loop from command to displacement is
//!
//! ```text
//!  X(s) = e^{-sT} ω_v (Kp R(s) + F(s)) / (s² + ω_v s + Kp ω_v)
//! ```
//!
//! so with zero feed-forward `X/R = e^{-sT} Kp ω_v / (s² + ω_v s + Kp ω_v)` (unit DC gain, natural
//! frequency `ω_n = sqrt(Kp ω_v)`, damping `ζ = ½ sqrt(ω_v / Kp)`), and with the exact feed-forward
//! `F = sR`: `X/R = e^{-sT} ω_v (s + Kp) / (s² + ω_v s + Kp ω_v)`.
//! With poles `p1,2 = -ω_v/2 ± sqrt(ω_v²/4 - Kp ω_v)` the unit-step response (zero feed-forward) is
//! `y(t) = 1 + (p2 e^{p1 τ} - p1 e^{p2 τ}) / (p1 - p2)`, `τ = t - T >= 0` (0 before).
//!
//! # Discretisation
//!
//! The state `(x, q)` advances in fixed substeps `h = sim_step_s` with the exact zero-order-hold
//! discretisation `z+ = A_d z + B_d (r_d, f_d)`, `A_d = e^{A h}`, `B_d = ∫0^h e^{A s} ds B`
//! (Van Loan: one 4x4 matrix exponential at construction). The delay is a ring buffer of
//! `round(T/h)` substeps. Saturation is handled per substep: when `|q| = V` and the drive pushes
//! further out the piston moves at exactly `V` (exact); when the linear step would leave the
//! band, `q` is clipped to `±V` and the substep's travel to `V h` (first order in `h` only while
//! entering saturation). The pistons stop hard at the stroke ends. `poll(dt)` runs
//! `floor((dt + carry)/h)` substeps and carries the remainder, so any `dt` is accepted.
//!
//! # Lifecycle
//!
//! Parked (command = park position) → `engage()` → Engaging: the command follows a minimum-jerk
//! ramp `r = r0 + (0 - r0) s(t/T_e)`, `s(τ) = 10τ³ - 15τ⁴ + 6τ⁵` (zero speed and acceleration at both
//! ends, peak speed `1.875 |r0| / T_e`), with its derivative as feed-forward; Engaged once the ramp
//! has ended and every cylinder is within 1 mm of neutral. Engaged: the command is the latest
//! setpoint. `park()` (or a fault) ramps from the current command to the park position over
//! `max(T_e, 1.875 D / V, sqrt(5.774 D / A))` (`D` the largest distance), so the ramp never asks
//! for more than the speed and acceleration limits; Parking becomes Parked within 1 mm of park.
//! A fault (range error on a setpoint, [`SimRig::trip`]) latches and ramps to park; `reset()`
//! clears it.

use nalgebra::{Matrix2, Matrix4, Vector2, Vector6};
use washout_kinematics::{FkOptions, Platform, Pose, LEGS};

use crate::params::{HydraulicParams, RAMP_PEAK_ACCEL, RAMP_PEAK_SPEED};
use crate::{Actuator, Faults, Feedback, RigError, RigState, Setpoint};

/// Within this distance of the ramp's goal (m) a ramp counts as arrived (Engaging → Engaged,
/// Parking → Parked).
pub const ARRIVAL_TOLERANCE: f64 = 1e-3;

/// Largest `dt` accepted by [`SimRig::poll`], s.
pub const MAX_POLL_DT: f64 = 60.0;

/// Minimum-jerk ramp between two displacement vectors.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ramp {
    from: Vector6<f64>,
    to: Vector6<f64>,
    t: f64,
    duration: f64,
}

impl Ramp {
    fn hold(at: Vector6<f64>) -> Ramp {
        Ramp {
            from: at,
            to: at,
            t: 0.0,
            duration: 0.0,
        }
    }

    fn done(&self) -> bool {
        self.t >= self.duration
    }

    /// Command and its derivative at the ramp's current time.
    fn eval(&self) -> (Vector6<f64>, Vector6<f64>) {
        if self.done() {
            return (self.to, Vector6::zeros());
        }
        let tau = (self.t / self.duration).clamp(0.0, 1.0);
        let s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
        let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / self.duration;
        let d = self.to - self.from;
        (self.from + d * s, d * ds)
    }
}

/// Simulated hydraulic motion base (see the module documentation for the model).
#[derive(Debug, Clone)]
pub struct SimRig {
    platform: Platform,
    params: HydraulicParams,
    h: f64,
    kp: f64,
    ad: Matrix2<f64>,
    bd: Matrix2<f64>,
    x: Vector6<f64>,
    q: Vector6<f64>,
    /// Ring buffer of past commands `(r, f)`, length `round(T/h)`; `head` is the oldest entry.
    delay: Vec<(Vector6<f64>, Vector6<f64>)>,
    head: usize,
    state: RigState,
    faults: Faults,
    setpoint: Setpoint,
    ramp: Ramp,
    /// The command (before the delay) of the last substep.
    command: Setpoint,
    carry: f64,
    time: f64,
    pose: Option<Pose>,
    guess: Pose,
    fk: FkOptions,
}

impl SimRig {
    /// A rig for `platform` with the parameters of its `[hydraulics]` table, parked.
    pub fn new(platform: &Platform) -> Result<SimRig, RigError> {
        SimRig::with_params(platform, HydraulicParams::from_platform(platform)?)
    }

    /// A rig with explicit parameters (validated), parked.
    pub fn with_params(platform: &Platform, params: HydraulicParams) -> Result<SimRig, RigError> {
        params.validate(platform)?;
        let h = params.sim_step_s;
        let w = params.omega_v();
        let kp = params.position_gain_per_s;
        // Van Loan: exp([[A, B], [0, 0]] h) = [[A_d, B_d], [0, I]].
        let mut m = Matrix4::zeros();
        m[(0, 1)] = 1.0;
        m[(1, 0)] = -w * kp;
        m[(1, 1)] = -w;
        m[(1, 2)] = w * kp;
        m[(1, 3)] = w;
        let e = (m * h).exp();
        let ad = e.fixed_view::<2, 2>(0, 0).into_owned();
        let bd = e.fixed_view::<2, 2>(0, 2).into_owned();
        if !ad.iter().chain(bd.iter()).all(|v| v.is_finite()) {
            return Err(RigError::config(
                "hydraulics",
                "valve_bandwidth_hz, position_gain_per_s",
                "discretisation is not finite",
            ));
        }
        let park = Vector6::repeat(params.park_displacement);
        let n = params.delay_steps();
        let mut rig = SimRig {
            platform: platform.clone(),
            params,
            h,
            kp,
            ad,
            bd,
            x: park,
            q: Vector6::zeros(),
            delay: vec![(park, Vector6::zeros()); n],
            head: 0,
            state: RigState::Parked,
            faults: Faults::NONE,
            setpoint: Setpoint::hold(park),
            ramp: Ramp::hold(park),
            command: Setpoint::hold(park),
            carry: 0.0,
            time: 0.0,
            pose: None,
            guess: Pose::NEUTRAL,
            fk: FkOptions {
                max_iterations: 30,
                tolerance: 1e-10,
            },
        };
        rig.update_pose();
        Ok(rig)
    }

    /// Put the rig at neutral, at rest and engaged at once (delay line filled with neutral), as if
    /// an engage had completed long ago. For offline runs and tests.
    pub fn force_engaged(&mut self) {
        self.x = Vector6::zeros();
        self.q = Vector6::zeros();
        for slot in self.delay.iter_mut() {
            *slot = (Vector6::zeros(), Vector6::zeros());
        }
        self.state = RigState::Engaged;
        self.faults = Faults::NONE;
        self.setpoint = Setpoint::NEUTRAL;
        self.command = Setpoint::NEUTRAL;
        self.ramp = Ramp::hold(Vector6::zeros());
        self.update_pose();
    }

    /// Latch `faults` and ramp to park (as a real base does on a fault).
    pub fn trip(&mut self, faults: Faults) {
        self.faults = self.faults.with(faults);
        if self.state != RigState::Fault {
            if !matches!(self.state, RigState::Parking | RigState::Parked) {
                self.start_ramp(self.command.displacement, self.park_vector());
            }
            self.state = RigState::Fault;
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &HydraulicParams {
        &self.params
    }

    /// The platform simulated.
    pub fn platform(&self) -> &Platform {
        &self.platform
    }

    /// Current piston displacements, m.
    pub fn displacement(&self) -> Vector6<f64> {
        self.x
    }

    /// Current piston speeds (valve flow state), m/s.
    pub fn velocity(&self) -> Vector6<f64> {
        self.q
    }

    /// Latched faults.
    pub fn faults(&self) -> Faults {
        self.faults
    }

    /// Simulated time since construction, s (whole substeps).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The realised transport delay `round(T/h) h`, s.
    pub fn delay_s(&self) -> f64 {
        self.delay.len() as f64 * self.h
    }

    /// The feedback as of now (no time advance).
    pub fn feedback(&self) -> Feedback {
        Feedback {
            state: self.state,
            displacement: self.x,
            pose: self.pose,
            faults: self.faults,
            fresh: true,
        }
    }

    fn park_vector(&self) -> Vector6<f64> {
        Vector6::repeat(self.params.park_displacement)
    }

    /// Ramp from `from` to `to`, no faster than the engage time and the speed/accel limits allow.
    fn start_ramp(&mut self, from: Vector6<f64>, to: Vector6<f64>) {
        let d = (to - from).amax();
        let duration = self
            .params
            .engage_time_s
            .max(RAMP_PEAK_SPEED * d / self.platform.max_speed)
            .max((RAMP_PEAK_ACCEL * d / self.platform.max_accel).sqrt());
        self.ramp = Ramp {
            from,
            to,
            t: 0.0,
            duration,
        };
    }

    fn substep(&mut self) {
        // 1. The command of this substep.
        let (r, f) = match self.state {
            RigState::Engaged => (self.setpoint.displacement, self.setpoint.velocity),
            _ => {
                let (r, f) = self.ramp.eval();
                self.ramp.t += self.h;
                (r, f)
            }
        };
        self.command = Setpoint {
            displacement: r,
            velocity: f,
        };
        // 2. Transport delay.
        let (rd, fd) = if self.delay.is_empty() {
            (r, f)
        } else {
            let out = self.delay[self.head];
            self.delay[self.head] = (r, f);
            self.head = (self.head + 1) % self.delay.len();
            out
        };
        // 3. Servo valve, flow saturation, piston.
        let vmax = self.platform.max_speed;
        let vh = vmax * self.h;
        for i in 0..LEGS {
            let (x, q) = (self.x[i], self.q[i]);
            let u = self.kp * (rd[i] - x) + fd[i];
            let (nx, nq) = if q.abs() >= vmax && (u - q) * q.signum() >= 0.0 {
                (x + q * self.h, q)
            } else {
                let z = self.ad * Vector2::new(x, q) + self.bd * Vector2::new(rd[i], fd[i]);
                (x + (z[0] - x).clamp(-vh, vh), z[1].clamp(-vmax, vmax))
            };
            let (lo, hi) = (self.platform.stroke_min, self.platform.stroke_max);
            self.x[i] = nx.clamp(lo, hi);
            self.q[i] = if (nx >= hi && nq > 0.0) || (nx <= lo && nq < 0.0) {
                0.0
            } else {
                nq
            };
        }
        self.time += self.h;
        // 4. Lifecycle.
        let near = |a: &Vector6<f64>, b: &Vector6<f64>| (a - b).amax() < ARRIVAL_TOLERANCE;
        match self.state {
            RigState::Engaging if self.ramp.done() && near(&self.x, &Vector6::zeros()) => {
                self.state = RigState::Engaged;
                self.setpoint = Setpoint::NEUTRAL;
            }
            RigState::Parking if self.ramp.done() && near(&self.x, &self.park_vector()) => {
                self.state = RigState::Parked;
            }
            _ => {}
        }
    }

    fn update_pose(&mut self) {
        match self
            .platform
            .forward_kinematics(&self.x, &self.guess, &self.fk)
        {
            Ok(sol) => {
                self.pose = Some(sol.pose);
                self.guess = sol.pose;
            }
            Err(_) => {
                self.pose = None;
            }
        }
    }
}

impl Actuator for SimRig {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn engage(&mut self) -> Result<(), RigError> {
        match self.state {
            RigState::Engaging | RigState::Engaged => Ok(()),
            RigState::Parked => {
                self.start_ramp(self.command.displacement, Vector6::zeros());
                self.state = RigState::Engaging;
                Ok(())
            }
            state => Err(RigError::InvalidTransition {
                request: "engage",
                state,
            }),
        }
    }

    fn park(&mut self) -> Result<(), RigError> {
        if matches!(self.state, RigState::Engaging | RigState::Engaged) {
            self.start_ramp(self.command.displacement, self.park_vector());
            self.state = RigState::Parking;
        }
        Ok(())
    }

    fn reset(&mut self) -> Result<(), RigError> {
        if self.state != RigState::Fault {
            return Err(RigError::InvalidTransition {
                request: "reset",
                state: self.state,
            });
        }
        self.faults = Faults::NONE;
        self.state = if self.ramp.done() && (self.x - self.park_vector()).amax() < ARRIVAL_TOLERANCE
        {
            RigState::Parked
        } else {
            RigState::Parking
        };
        Ok(())
    }

    fn send(&mut self, setpoint: &Setpoint) -> Result<(), RigError> {
        setpoint.check_finite()?;
        if let Err(e) = setpoint.check_range(self.platform.stroke_min, self.platform.stroke_max) {
            if self.state == RigState::Engaged {
                self.trip(Faults::CMD_RANGE_ERR);
            }
            return Err(e);
        }
        if self.state == RigState::Engaged {
            self.setpoint = *setpoint;
        }
        Ok(())
    }

    fn poll(&mut self, dt: f64) -> Result<Feedback, RigError> {
        if !(dt.is_finite() && (0.0..=MAX_POLL_DT).contains(&dt)) {
            return Err(RigError::BadTimeStep {
                dt,
                max: MAX_POLL_DT,
            });
        }
        let total = self.carry + dt;
        // The small epsilon keeps dt = k h from losing a substep to rounding.
        let n = ((total / self.h) + 1e-9).floor();
        self.carry = (total - n * self.h).max(0.0);
        for _ in 0..n as u64 {
            self.substep();
        }
        self.update_pose();
        Ok(self.feedback())
    }

    fn state(&self) -> RigState {
        self.state
    }
}
