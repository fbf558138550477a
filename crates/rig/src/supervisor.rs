//! [`Supervisor`]: the safety layer that always sits between the cueing algorithm and the rig.
//!
//! Each tick it takes the desired piston displacements (or a pose, converted with the true
//! inverse kinematics of eq. 6, or an "input stale" call) and outputs a [`Setpoint`] that
//! respects, per leg,
//!
//! * the stroke `lo = stroke_min + margin <= v <= hi = stroke_max - margin`;
//! * the speed limit `|v'| <= V = speed_fraction · max_speed`;
//! * the acceleration limit `|v'_k - v'_{k-1}| <= A dt`, `A = accel_fraction · max_accel`;
//! * braking-distance soft limits near the ends: moving towards an end at distance `d`, the speed
//!   must allow a stop within `d` at deceleration `A`: `v' <= min(V, b(d))` with the exact
//!   discrete-time braking speed `b(d)` of [`braking_speed`] (`b(d) <= d/dt`, → `sqrt(2 A d)` as
//!   `dt → 0`): the reference's `v <= min(V, sqrt(2 A d), d/Ts)` made exact for a sampled loop.
//!
//! # Algorithm (per leg, output state `p`, `v'`)
//!
//! 1. Target `r`: the desired value clamped to `[lo, hi]` (counted as `stroke` when clamped).
//!    Invalid input — any non-finite value, or a value more than `reject_beyond_m` outside the
//!    stroke — is rejected as a whole (counted) and the output **holds**: the target becomes the
//!    current output, which the legs brake to within the limits (never a jump towards neutral,
//!    a swing the occupant would feel). [`Supervisor::stale`] (no input at all) washes to neutral
//!    at the limits.
//! 2. Target speed `r' = clamp((r - r_prev)/dt, ±V)` (0 when washing to neutral), remaining
//!    error `e = r - p - r' dt`, wanted speed `w = r' + sign(e) b(|e|)`: a feasible
//!    input (reachable within the limits) is passed through exactly, a jump is approached with a
//!    braking profile instead of overshooting.
//! 3. `w` is limited by acceleration (`accel`), then speed (`speed`), then the braking-distance
//!    limits of both ends (`braking`; these win over the acceleration limit, but along a braking
//!    profile they never need more than `A`).
//! 4. `p += v' dt`; the output setpoint is `(p, v')`.
//!
//! Legs are limited independently, so a clamped output need not be the IK of a pose on the
//! commanded path; it is always a displacement set inside the stroke. Nothing allocates.

use nalgebra::Vector6;
use washout_kinematics::{Platform, Pose, LEGS};

use crate::{RigError, Setpoint};

/// Settings of a [`Supervisor`]; every field has a default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorConfig {
    /// Distance kept from each stroke end, m. Default 0.005. Must leave a positive range on both
    /// sides of neutral.
    pub stroke_margin_m: f64,
    /// Fraction of the platform's `max_speed` allowed. Default 0.95. In (0, 1].
    pub speed_fraction: f64,
    /// Fraction of the platform's `max_accel` allowed. Default 0.95. In (0, 1].
    pub accel_fraction: f64,
    /// Desired displacements more than this beyond the stroke are rejected as invalid input
    /// (wash to neutral) rather than clamped, m. Default 0.1. At least 0.
    pub reject_beyond_m: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            stroke_margin_m: 0.005,
            speed_fraction: 0.95,
            accel_fraction: 0.95,
            reject_beyond_m: 0.1,
        }
    }
}

/// Which limits acted in one tick (any leg).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClampFlags {
    /// The desired value was outside the (margined) stroke and was clamped.
    pub stroke: bool,
    /// The speed limit acted.
    pub speed: bool,
    /// The acceleration limit acted.
    pub accel: bool,
    /// A braking-distance limit near a stroke end acted.
    pub braking: bool,
    /// The input was rejected (non-finite or far out of range): holding the output.
    pub rejected: bool,
    /// The input was stale: washing to neutral.
    pub stale: bool,
}

impl ClampFlags {
    /// True when the desired input was passed through unchanged.
    pub fn is_clear(&self) -> bool {
        *self == ClampFlags::default()
    }
}

/// Tick counters of a [`Supervisor`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SupervisorCounters {
    /// Ticks processed.
    pub ticks: u64,
    /// Ticks with a stroke clamp.
    pub stroke_clamped: u64,
    /// Ticks with the speed limit active.
    pub speed_clamped: u64,
    /// Ticks with the acceleration limit active.
    pub accel_clamped: u64,
    /// Ticks with a braking-distance limit active.
    pub braking_clamped: u64,
    /// Inputs rejected for a NaN or infinite value.
    pub rejected_non_finite: u64,
    /// Inputs rejected for a value more than `reject_beyond_m` outside the stroke.
    pub rejected_out_of_range: u64,
    /// Ticks declared stale by the caller.
    pub stale_ticks: u64,
}

/// The output of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub struct Supervised {
    /// The setpoint to send.
    pub setpoint: Setpoint,
    /// Which limits acted (count or log them).
    pub flags: ClampFlags,
}

/// The safety supervisor (see the module documentation).
#[derive(Debug, Clone)]
pub struct Supervisor {
    platform: Platform,
    dt: f64,
    lo: f64,
    hi: f64,
    v_max: f64,
    a_max: f64,
    reject_lo: f64,
    reject_hi: f64,
    p: Vector6<f64>,
    v: Vector6<f64>,
    r_prev: Vector6<f64>,
    counters: SupervisorCounters,
    flags: ClampFlags,
}

/// Largest speed `v` (applied over the next tick) from which braking at deceleration `a` in
/// ticks of `dt` stops within the distance `d` (this tick's travel included), 0 for `d <= 0`.
///
/// Braking from `v` the speeds are `v, v - a dt, …, v - m a dt` (`m = floor(v / (a dt))`), then 0,
/// covering `S(v) = dt ((m+1) v - a dt m(m+1)/2)`; `S` is increasing and piecewise linear, and
/// `braking_speed = S⁻¹(d) = (d/dt + a dt m(m+1)/2) / (m+1)` with
/// `m = floor(sqrt(1/4 + 2 d / (a dt²)) - 1/2)`. It equals `d/dt` below one step
/// (`d <= a dt²`) and tends to `sqrt(2 a d)` as `dt → 0`. The bound is consistent with the
/// acceleration limit: after a tick at `v <= S⁻¹(d)` the bound is at least `v - a dt`.
pub fn braking_speed(d: f64, a: f64, dt: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    let m = ((0.25 + 2.0 * d / (a * dt * dt)).sqrt() - 0.5)
        .floor()
        .max(0.0);
    (d / dt + a * dt * m * (m + 1.0) / 2.0) / (m + 1.0)
}

impl Supervisor {
    /// A supervisor for `platform` at tick `dt` (s), output at neutral and at rest.
    pub fn new(
        platform: &Platform,
        dt: f64,
        config: SupervisorConfig,
    ) -> Result<Supervisor, RigError> {
        if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
            return Err(RigError::config(
                "supervisor.dt",
                dt,
                "must lie in (0, 1] s",
            ));
        }
        let c = config;
        let m = c.stroke_margin_m;
        let half = (-platform.stroke_min).min(platform.stroke_max);
        if !(m.is_finite() && m >= 0.0 && m < half) {
            return Err(RigError::config(
                "supervisor.stroke_margin_m",
                m,
                format!("must lie in [0, {half}) m (the shorter side of the stroke)"),
            ));
        }
        for (key, f) in [
            ("supervisor.speed_fraction", c.speed_fraction),
            ("supervisor.accel_fraction", c.accel_fraction),
        ] {
            if !(f.is_finite() && f > 0.0 && f <= 1.0) {
                return Err(RigError::config(key, f, "must lie in (0, 1]"));
            }
        }
        if !(c.reject_beyond_m.is_finite() && c.reject_beyond_m >= 0.0) {
            return Err(RigError::config(
                "supervisor.reject_beyond_m",
                c.reject_beyond_m,
                "must be finite and >= 0 m",
            ));
        }
        Ok(Supervisor {
            platform: platform.clone(),
            dt,
            lo: platform.stroke_min + m,
            hi: platform.stroke_max - m,
            v_max: c.speed_fraction * platform.max_speed,
            a_max: c.accel_fraction * platform.max_accel,
            reject_lo: platform.stroke_min - c.reject_beyond_m,
            reject_hi: platform.stroke_max + c.reject_beyond_m,
            p: Vector6::zeros(),
            v: Vector6::zeros(),
            r_prev: Vector6::zeros(),
            counters: SupervisorCounters::default(),
            flags: ClampFlags::default(),
        })
    }

    /// Tick length, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The enforced limits: `(lo, hi, V, A)` in m, m, m/s, m/s².
    pub fn limits(&self) -> (f64, f64, f64, f64) {
        (self.lo, self.hi, self.v_max, self.a_max)
    }

    /// The latest output.
    pub fn output(&self) -> Setpoint {
        Setpoint {
            displacement: self.p,
            velocity: self.v,
        }
    }

    /// Counters since construction.
    pub fn counters(&self) -> SupervisorCounters {
        self.counters
    }

    /// Flags of the latest tick.
    pub fn last_flags(&self) -> ClampFlags {
        self.flags
    }

    /// Restart the output at rest at `at` (clamped into the stroke; non-finite values become 0),
    /// e.g. neutral after an engage or the measured displacements after a resume.
    pub fn reset(&mut self, at: &Vector6<f64>) {
        for i in 0..LEGS {
            let x = if at[i].is_finite() {
                at[i].clamp(self.lo, self.hi)
            } else {
                0.0
            };
            self.p[i] = x;
            self.r_prev[i] = x;
        }
        self.v = Vector6::zeros();
    }

    /// One tick with desired displacements `v` (eq. 6), m.
    pub fn update(&mut self, desired: &Vector6<f64>) -> Supervised {
        let mut flags = ClampFlags::default();
        if desired.iter().any(|x| !x.is_finite()) {
            self.counters.rejected_non_finite += 1;
            flags.rejected = true;
        } else if desired
            .iter()
            .any(|x| *x < self.reject_lo || *x > self.reject_hi)
        {
            self.counters.rejected_out_of_range += 1;
            flags.rejected = true;
        }
        if flags.rejected {
            let here = self.p;
            return self.track(&here, true, flags);
        }
        let mut target = *desired;
        for x in target.iter_mut() {
            if *x < self.lo || *x > self.hi {
                flags.stroke = true;
                *x = x.clamp(self.lo, self.hi);
            }
        }
        self.track(&target, false, flags)
    }

    /// One tick with a desired pose: displacements by the true inverse kinematics (eq. 6), then
    /// [`update`](Supervisor::update). A non-finite pose is rejected.
    pub fn update_pose(&mut self, pose: &Pose) -> Supervised {
        if !pose.is_finite() {
            self.counters.rejected_non_finite += 1;
            let here = self.p;
            return self.track(
                &here,
                true,
                ClampFlags {
                    rejected: true,
                    ..ClampFlags::default()
                },
            );
        }
        let d = self.platform.displacements(pose);
        self.update(&d)
    }

    /// One tick without valid input (no vehicle data for too long): wash to neutral.
    pub fn stale(&mut self) -> Supervised {
        self.counters.stale_ticks += 1;
        self.wash(ClampFlags {
            stale: true,
            ..ClampFlags::default()
        })
    }

    fn wash(&mut self, flags: ClampFlags) -> Supervised {
        self.track(&Vector6::zeros(), true, flags)
    }

    fn track(
        &mut self,
        target: &Vector6<f64>,
        hold_target: bool,
        mut flags: ClampFlags,
    ) -> Supervised {
        let (dt, vm, am) = (self.dt, self.v_max, self.a_max);
        for i in 0..LEGS {
            let (p, v, r) = (self.p[i], self.v[i], target[i]);
            let rd = if hold_target {
                0.0
            } else {
                ((r - self.r_prev[i]) / dt).clamp(-vm, vm)
            };
            let e = r - p - rd * dt;
            let mut w = rd + e.signum() * braking_speed(e.abs(), am, dt);
            if (w - v).abs() > am * dt {
                w = v + (w - v).signum() * am * dt;
                flags.accel = true;
            }
            if w.abs() > vm {
                w = w.clamp(-vm, vm);
                flags.speed = true;
            }
            let up = braking_speed(self.hi - p, am, dt);
            let down = braking_speed(p - self.lo, am, dt);
            if w > up {
                w = up;
                flags.braking = true;
            } else if w < -down {
                w = -down;
                flags.braking = true;
            }
            // Guard against rounding at the very end of the stroke.
            let np = (p + w * dt).clamp(self.lo, self.hi);
            self.v[i] = (np - p) / dt;
            self.p[i] = np;
            self.r_prev[i] = r;
        }
        let c = &mut self.counters;
        c.ticks += 1;
        c.stroke_clamped += flags.stroke as u64;
        c.speed_clamped += flags.speed as u64;
        c.accel_clamped += flags.accel as u64;
        c.braking_clamped += flags.braking as u64;
        self.flags = flags;
        Supervised {
            setpoint: self.output(),
            flags,
        }
    }
}
