//! The paper's classical washout (Thöndel, Fig. 4), per axis:
//!
//! ```text
//!            ┌─ B(s) ─ k_t ─ 1/(s - λ)² ───────────────────────────── x, y, z (position)
//!  a = f - g ┤
//!            └─ A(s) ─ asin(clamp(k_φ a/G)) ─ rate/accel limiter ─┐
//!                                                                  + ─ roll, pitch
//!  ω ───────── k_r ─ HP(s)/s ─────────────────────────────────────┘   (yaw: this path alone)
//! ```
//!
//! * **Split.** The vehicle acceleration `a = f - (0, 0, G)` (specific force minus gravity, vehicle
//!   frame) is split by complementary filters `A(s) + B(s) = 1` at `split_hz` (0.5 Hz, the paper).
//!   First order by default: `A = wc/(s + wc)`, `B = s/(s + wc)`; second order optional
//!   ([`ClassicalConfig::split_order`]). The low-pass part is computed as `a - B(s) a`, so the two
//!   parts add up to the input exactly, tick by tick (exact ZOH discretisation is linear, hence
//!   `A_d + B_d = 1` too).
//! * **Translation** (x, y and heave z). `B(s) a` times the translation gain drives two integrators
//!   closed by the paper's state feedback `x'' = u - g1 x' - g2 x`, `g1 = -2 λ`, `g2 = λ²`, so
//!   `X/U = 1/(s - λ)²`: one double real pole, no overshoot. With `B(s)` in front the platform
//!   returns to neutral after a sustained acceleration. The whole chain of an axis is one
//!   state-space system discretised exactly (zero-order hold); position, velocity and acceleration
//!   are read from its states.
//! * **Tilt coordination** (x -> pitch, y -> roll; heave has none). `φ = asin(k_φ a_lf / G)` with
//!   the argument clamped to `±sin(max tilt)` (platform pose limits, or
//!   [`ClassicalConfig::max_tilt_deg`]); signs: forward `a_x > 0` -> `pitch = -asin(k_φ a_x / G)`
//!   (nose up), leftward `a_y > 0` -> `roll = +asin(k_φ a_y / G)`. The tilt then follows this target
//!   through a [`TiltLimiter`] (rate <= `tilt_rate_limit_deg_s`, acceleration <=
//!   `tilt_accel_limit_deg_s2`, no overshoot).
//! * **Rotation.** Each vehicle angular rate, times the rotation gain, goes through the
//!   second-order high-pass `HP(s) = s²/(s² + 2 ζ wn s + wn²)` and is integrated to an angle:
//!   angle/rate = `HP(s)/s = s/(s² + 2 ζ wn s + wn²)`. Angles add to the tilt (roll, pitch); yaw is
//!   this channel alone. The vehicle's body rates are used as Euler-angle rates (small angles).
//!
//! **Timing.** A tick's command is the continuous design sampled at the start of the tick with the
//! tick's input held over it: pose and rate from the states, acceleration including the direct
//! feed-through of the input (an input step changes the acceleration at once, not the pose).
//!
//! **Limits.** The classical washout keeps one limit itself: every command's body rates lie
//! inside the false-rotation band of the vehicle's rates, with the tilt-rate threshold
//! `tilt_rate_limit_deg_s` as the tolerated false rate, roll and pitch by their combined rate
//! (the two tilt limiters share one budget, `ClassicalWashout::step_tilt`). The tilt's rate
//! limit leaves room for the yaw coupling and the rotational channels
//! (`ClassicalWashout::limit_tilt_rates_in_body_axes`),
//! and a guard on the rotational channels clamps what is left, so that the channels' washout
//! never turns the platform against the vehicle faster than the threshold (the `band` module;
//! where it does not act, the command is the design bit for bit). It has no workspace limits other
//! than its tuning and the tilt clamp: the command may leave the platform's workspace for strong
//! inputs, and the safety supervisor downstream clamps it. Status is always
//! [`CueStatus::Nominal`].

mod band;
mod chain;
mod config;
mod tilt;

pub use config::ClassicalConfig;
pub use tilt::{TiltLimiter, TiltSample};

use nalgebra::{Vector3, Vector6};
use washout_kinematics::{Platform, Pose, G};
use washout_perception::false_rotation::false_rotation_excess;

use crate::{
    CueInput, CueOutput, CueStatus, CueingAlgorithm, CueingError, PlatformMotion, VehicleMotion,
};
use band::{clamp_body_rates, BandFollower};
use chain::{RotationAxis, RotationOut, TranslationAxis, TranslationOut};
use config::config_err;

/// Internal signals of the last tick, for logging and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ClassicalDiagnostics {
    /// Vehicle acceleration `a = f - (0, 0, G)` of the tick, m/s^2.
    pub accel: Vector3<f64>,
    /// Low-frequency part `A(s) a`, m/s^2.
    pub a_lf: Vector3<f64>,
    /// High-frequency part `B(s) a` (before the translation gain), m/s^2.
    pub a_hf: Vector3<f64>,
    /// Tilt target after the clamp, `[roll, pitch]`, rad.
    pub tilt_target: [f64; 2],
    /// Tilt part of the command `[roll, pitch]`: angle (rad), rate (rad/s), acceleration (rad/s^2).
    pub tilt: [TiltSample; 2],
    /// Rotational-channel part of the command `[roll, pitch, yaw]`: angle, rad.
    pub rotation_angle: Vector3<f64>,
    /// Rotational-channel rate, rad/s.
    pub rotation_rate: Vector3<f64>,
    /// Per rotational channel: its command is not the design this tick (the false-rotation
    /// guard clamped its rate, or it is catching up with the design).
    pub rotation_guarded: [bool; 3],
    /// Per body axis: the false-rotation guard clamped the command's body rate this tick.
    pub rotation_clamped: [bool; 3],
}

/// The paper's classical washout; see the [module documentation](self) for the design.
///
/// ```
/// use washout_cueing::{classical::{ClassicalConfig, ClassicalWashout}, CueInput, CueingAlgorithm,
///     VehicleMotion};
/// use washout_kinematics::{Platform, Vector3};
/// let platform = Platform::default_ifv();
/// let mut cw = ClassicalWashout::new(&ClassicalConfig::default(), &platform, 0.01).unwrap();
/// let braking = VehicleMotion::from_acceleration(Vector3::new(-2.0, 0.0, 0.0), Vector3::zeros());
/// for _ in 0..300 {
///     let out = cw.step(&CueInput { now: braking, dt: 0.01, preview: &[] }).unwrap();
///     assert!(out.command.pose.pitch >= 0.0); // braking: nose down
/// }
/// ```
#[derive(Debug, Clone)]
pub struct ClassicalWashout {
    dt: f64,
    translation: [TranslationAxis; 3],
    rotation: [RotationAxis; 3],
    /// The rotational channels' commands, inside the false-rotation band.
    guard: [BandFollower; 3],
    tilt: [TiltLimiter; 2],
    tilt_gain: f64,
    /// Allowed range of `sin(roll)`, from the roll limits.
    roll_sin: (f64, f64),
    /// Allowed range of `sin(pitch)`, from the pitch limits.
    pitch_sin: (f64, f64),
    /// The configured tilt-rate limit, rad/s.
    tilt_rate: f64,
    diag: ClassicalDiagnostics,
}

impl ClassicalWashout {
    /// Build for `platform` at tick `dt` (s). Validates the config (errors name the field, e.g.
    /// `classical.lambda[0]`); `dt` must be positive and finite, and the split below the Nyquist
    /// frequency `1/(2 dt)`.
    pub fn new(cfg: &ClassicalConfig, platform: &Platform, dt: f64) -> Result<Self, CueingError> {
        cfg.validate()?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(config_err(
                "dt",
                dt,
                "tick length must be a positive finite number of seconds",
            ));
        }
        if cfg.split_hz >= 0.5 / dt {
            return Err(config_err(
                "split_hz",
                cfg.split_hz,
                &format!(
                    "must be below the Nyquist frequency {} Hz of the tick {dt} s",
                    0.5 / dt
                ),
            ));
        }
        let (_, high_pass) = cfg.split_filters()?;
        let lti = |field: String, v: f64| {
            move |e: washout_lti::LtiError| config_err(&field, v, &e.to_string())
        };
        let mk_t = |i: usize| {
            TranslationAxis::new(&high_pass, cfg.translation_gain[i], cfg.lambda[i], dt)
                .map_err(lti(format!("lambda[{i}]"), cfg.lambda[i]))
        };
        let mk_r = |i: usize| {
            RotationAxis::new(&cfg.rotation_angle_filter(i)?, cfg.rotation_gain[i], dt)
                .map_err(lti(format!("rotation_hp_wn[{i}]"), cfg.rotation_hp_wn[i]))
        };
        let d2r = std::f64::consts::PI / 180.0;
        let rate = cfg.tilt_rate_limit_deg_s * d2r;
        let acc = cfg.tilt_accel_limit_deg_s2 * d2r;
        let mk_tilt = || {
            TiltLimiter::new(rate, acc, dt).ok_or_else(|| {
                config_err(
                    "tilt_rate_limit_deg_s",
                    cfg.tilt_rate_limit_deg_s,
                    "limiter rejected",
                )
            })
        };
        let cap = cfg.max_tilt_deg.map_or(f64::INFINITY, |m| m * d2r);
        let lim = &platform.pose_limits;
        let sin_range = |lo: f64, hi: f64| {
            // Pose limits lie inside (-90, 90) degrees (checked by the platform loader).
            let lo = lo.max(-cap).clamp(-std::f64::consts::FRAC_PI_2, 0.0);
            let hi = hi.min(cap).clamp(0.0, std::f64::consts::FRAC_PI_2);
            (lo.sin(), hi.sin())
        };
        let mut s = Self {
            dt,
            translation: [mk_t(0)?, mk_t(1)?, mk_t(2)?],
            rotation: [mk_r(0)?, mk_r(1)?, mk_r(2)?],
            guard: std::array::from_fn(|_| BandFollower::new(dt, rate)),
            tilt: [mk_tilt()?, mk_tilt()?],
            tilt_gain: cfg.tilt_gain,
            roll_sin: sin_range(lim.min.roll, lim.max.roll),
            pitch_sin: sin_range(lim.min.pitch, lim.max.pitch),
            tilt_rate: rate,
            diag: ClassicalDiagnostics::default(),
        };
        s.reset(&PlatformMotion::neutral(), &VehicleMotion::at_rest())?;
        Ok(s)
    }

    /// Internal signals of the last [`step`](CueingAlgorithm::step).
    pub fn diagnostics(&self) -> &ClassicalDiagnostics {
        &self.diag
    }

    /// Tilt targets `[roll, pitch]` (rad) for the low-frequency acceleration `a_lf`:
    /// `roll = asin(clamp(k a_y / G))`, `pitch = -asin(clamp(k a_x / G))`.
    fn tilt_targets(&self, a_lf: &Vector3<f64>) -> [f64; 2] {
        let k = self.tilt_gain / G;
        let roll = (k * a_lf.y).clamp(self.roll_sin.0, self.roll_sin.1).asin();
        // pitch = -asin(arg), pitch in [min, max]  <=>  arg in [-sin(max), -sin(min)].
        let pitch = -(k * a_lf.x)
            .clamp(-self.pitch_sin.1, -self.pitch_sin.0)
            .asin();
        [roll, pitch]
    }
}

impl ClassicalWashout {
    /// The tilt rates are Euler-angle rates; the body rates the driver feels are
    /// `w_x = roll' - sin(pitch) yaw'` and `w_y = cos(roll) pitch' + sin(roll) cos(pitch) yaw'`
    /// ([`Pose::body_rate_matrix`]), where roll' and pitch' are the tilt's rate plus the
    /// rotational channel's. Two shares are taken off each tilt-rate limit (at least half the
    /// limit is kept), so the body rates of a tilt at its limit stay within the false-rotation
    /// band of the tilt-rate threshold: the yaw rate's coupling, and the part of the rotational
    /// channel's rate outside the interval between 0 and the vehicle's rate `w` about that axis
    /// (its false rotation, [`false_rotation_excess`]; after a switch from the MPC it holds the
    /// rate beyond the tilt limit, with a rotation gain the washout's return). The limiter
    /// decides the next tick's rate now, so the shares are those of the next command, predicted
    /// from this tick's angles, rates and accelerations (`r`: the rotational channels' output).
    /// Without yaw and rotation the limits are the configured ones.
    ///
    /// Returns the budget of the two tilt rates together (their combined magnitude, rad/s):
    /// the limit less the magnitudes of the coupling and false-rotation vectors, at least half
    /// the limit; [`ClassicalWashout::step_tilt`] keeps the combined tilt rate within it, so a
    /// surge and a sway cue together tilt at the threshold about the diagonal, not faster.
    fn limit_tilt_rates_in_body_axes(&mut self, r: &[RotationOut; 3], w: &Vector3<f64>) -> f64 {
        let dt = self.dt;
        let next_rate = |o: &RotationOut| o.rate + o.acc * dt;
        let roll = self.tilt[0].angle() + r[0].angle + (self.tilt[0].rate() + r[0].rate) * dt;
        let pitch = self.tilt[1].angle() + r[1].angle + (self.tilt[1].rate() + r[1].rate) * dt;
        let yaw_rate = next_rate(&r[2]);
        let coupling = [
            (pitch.sin() * yaw_rate).abs(),
            (roll.sin() * pitch.cos() * yaw_rate).abs(),
        ];
        let mut false_rotation = [0.0; 2];
        for i in 0..2 {
            false_rotation[i] = false_rotation_excess(next_rate(&r[i]), w[i]);
            self.tilt[i].set_rate_max(self.tilt_rate - coupling[i] - false_rotation[i]);
        }
        let combined = self.tilt_rate
            - coupling[0].hypot(coupling[1])
            - false_rotation[0].hypot(false_rotation[1]);
        combined.max(0.5 * self.tilt_rate)
    }

    /// One tick of both tilt limiters towards `target`, their rates scaled together so that the
    /// combined tilt rate stays within `budget` (rad/s); with one axis at rest this is each
    /// limiter's own step. Each rate stays within one tick of its acceleration limit
    /// (`w ± h`): the scaled rates are clamped into that box and, where that clamp raised the
    /// magnitude again, moved back along the segment from the current rates `w` (inside both
    /// the box and the budget) to the budget. A current rate already beyond the budget (the
    /// budget shrank with the yaw coupling) is brought to it at once: the rate limit wins over
    /// the acceleration limit, as in [`TiltLimiter::set_rate_max`].
    fn step_tilt(&mut self, target: &[f64; 2], budget: f64) -> [TiltSample; 2] {
        let u = [
            self.tilt[0].next_rate(target[0]),
            self.tilt[1].next_rate(target[1]),
        ];
        let m = u[0].hypot(u[1]);
        if m <= budget {
            return [self.tilt[0].advance(u[0]), self.tilt[1].advance(u[1])];
        }
        let w = [self.tilt[0].rate(), self.tilt[1].rate()];
        let h = [self.tilt[0].rate_step(), self.tilt[1].rate_step()];
        let s = budget / m;
        let mut v: [f64; 2] = std::array::from_fn(|i| (s * u[i]).clamp(w[i] - h[i], w[i] + h[i]));
        let wn = w[0].hypot(w[1]);
        if wn >= budget {
            v = [w[0] * budget / wn, w[1] * budget / wn];
        } else if v[0].hypot(v[1]) > budget {
            // Largest t in [0, 1] with |w + t (v - w)| = budget (|w| < budget).
            let d = [v[0] - w[0], v[1] - w[1]];
            let a = d[0] * d[0] + d[1] * d[1];
            let b = 2.0 * (w[0] * d[0] + w[1] * d[1]);
            let c = wn * wn - budget * budget;
            let t = ((-b + (b * b - 4.0 * a * c).max(0.0).sqrt()) / (2.0 * a)).clamp(0.0, 1.0);
            v = [w[0] + t * d[0], w[1] + t * d[1]];
        }
        [self.tilt[0].advance(v[0]), self.tilt[1].advance(v[1])]
    }
}

impl ClassicalWashout {
    /// The rotational channels' commands for the designs `d` of this tick, so that the body
    /// rates of the command (tilt included) stay inside the false-rotation band of the vehicle's
    /// rates `w`, with the tilt-rate threshold as the tolerated false rate ([`band`]).
    fn guard_rotation(
        &mut self,
        d: &[RotationOut; 3],
        tilt: &[TiltSample; 2],
        w: &Vector3<f64>,
    ) -> [RotationOut; 3] {
        let roll = tilt[0].angle + self.guard[0].angle(&d[0]);
        let pitch = tilt[1].angle + self.guard[1].angle(&d[1]);
        let q: [f64; 3] = std::array::from_fn(|i| self.guard[i].wanted_rate(&d[i]));
        let wanted = [tilt[0].rate + q[0], tilt[1].rate + q[1], q[2]];
        let wv = [w[0], w[1], w[2]];
        let (e, clamped) = clamp_body_rates(roll, pitch, wanted, &wv, self.tilt_rate);
        let q = if clamped.iter().any(|&c| c) {
            [e[0] - tilt[0].rate, e[1] - tilt[1].rate, e[2]]
        } else {
            q
        };
        self.diag.rotation_clamped = clamped;
        std::array::from_fn(|i| self.guard[i].commit(&d[i], q[i], clamped.iter().any(|&c| c)))
    }
}

fn accel_of(v: &VehicleMotion) -> Vector3<f64> {
    v.specific_force - Vector3::new(0.0, 0.0, G)
}

impl CueingAlgorithm for ClassicalWashout {
    fn name(&self) -> &'static str {
        "classical"
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    /// Bumpless restart. What is matched, so that the next command continues from `state`:
    /// * translation (x, y, z): the split filters sit at their steady state for the current
    ///   vehicle acceleration (high-pass output zero), the double integrator at the platform's
    ///   offset and rate; pose and velocity are continued exactly, the acceleration restarts at
    ///   the feedback's restoring value `-g1 v - g2 x`;
    /// * roll and pitch: the tilt limiter starts at the platform's angle with its rate clamped to
    ///   the tilt-rate limit; any rate beyond the limit is given to the rotational channel, which
    ///   starts at angle zero with that rate;
    /// * yaw: the rotational channel starts at the platform's yaw angle and rate.
    ///
    /// Angular accelerations follow from the channels' dynamics and are not matched. The start
    /// state must be finite; it may lie outside the pose limits (the washout brings it back).
    fn reset(
        &mut self,
        state: &PlatformMotion,
        vehicle: &VehicleMotion,
    ) -> Result<(), CueingError> {
        crate::check_start(state, vehicle)?;
        let a = accel_of(vehicle);
        let p = state.pose.to_vector();
        let v = &state.velocity;
        for i in 0..3 {
            self.translation[i].reset(p[i], v[i], a[i]);
        }
        let w = &vehicle.angular_velocity;
        for i in 0..2 {
            self.tilt[i].reset(p[3 + i], v[3 + i]);
            let excess = v[3 + i] - self.tilt[i].rate();
            self.rotation[i].reset(0.0, excess, w[i]);
            self.guard[i].reset(0.0, excess);
        }
        self.rotation[2].reset(p[5], v[5], w[2]);
        self.guard[2].reset(p[5], v[5]);
        self.diag = ClassicalDiagnostics::default();
        Ok(())
    }

    /// One tick; allocation-free. Errors on a tick length other than [`dt`](Self::dt) (relative
    /// tolerance 1e-9) and on non-finite input; the status is always nominal.
    fn step(&mut self, input: &CueInput<'_>) -> Result<CueOutput, CueingError> {
        input.validate(self.dt)?;
        let a = accel_of(&input.now);
        let mut t = [TranslationOut::default(); 3];
        for (i, out) in t.iter_mut().enumerate() {
            *out = self.translation[i].step(a[i]);
        }
        let a_hf = Vector3::new(t[0].a_hf, t[1].a_hf, t[2].a_hf);
        let a_lf = a - a_hf;
        let target = self.tilt_targets(&a_lf);
        let w = &input.now.angular_velocity;
        let mut r = [RotationOut::default(); 3];
        for (i, out) in r.iter_mut().enumerate() {
            *out = self.rotation[i].step(w[i]);
        }
        let budget = self.limit_tilt_rates_in_body_axes(&r, w);
        let tilt = self.step_tilt(&target, budget);
        let design = r;
        let r = self.guard_rotation(&design, &tilt, w);
        let pose = Pose {
            x: t[0].pos,
            y: t[1].pos,
            z: t[2].pos,
            roll: tilt[0].angle + r[0].angle,
            pitch: tilt[1].angle + r[1].angle,
            yaw: r[2].angle,
        };
        let velocity = Vector6::new(
            t[0].vel,
            t[1].vel,
            t[2].vel,
            tilt[0].rate + r[0].rate,
            tilt[1].rate + r[1].rate,
            r[2].rate,
        );
        let acceleration = Vector6::new(
            t[0].acc,
            t[1].acc,
            t[2].acc,
            tilt[0].accel + r[0].acc,
            tilt[1].accel + r[1].acc,
            r[2].acc,
        );
        let rotation_clamped = self.diag.rotation_clamped;
        self.diag = ClassicalDiagnostics {
            accel: a,
            a_lf,
            a_hf,
            tilt_target: target,
            tilt,
            rotation_angle: Vector3::new(r[0].angle, r[1].angle, r[2].angle),
            rotation_rate: Vector3::new(r[0].rate, r[1].rate, r[2].rate),
            rotation_guarded: std::array::from_fn(|i| {
                (r[i].angle, r[i].rate) != (design[i].angle, design[i].rate)
            }),
            rotation_clamped,
        };
        Ok(CueOutput {
            command: PlatformMotion {
                pose,
                velocity,
                acceleration,
            },
            status: CueStatus::Nominal,
        })
    }
}
