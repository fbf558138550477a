//! What the MPC commands when it cannot use its solution, and the check that makes every command
//! safe.
//!
//! # The safety argument
//!
//! The **emergency brake** [`emergency_input`] is a state feedback: every pose coordinate
//! decelerates at its full acceleration limit towards rest, stopping exactly
//! (`u = clamp(-v / dt, ±a)`), and body rates beyond 95 % of the false-rate limit's per-axis
//! share are set within it at once (the share is `r / √2` on roll and pitch, so that their
//! combined rate stays within `0.95 r`, and `r` on yaw: [`MotionLimits::axis_false_rate`]). Its trajectory from a state `x`, `B(x)`, is a function of `x` alone,
//! simulated tick by tick with the same one-tick update [`advance`] that produces the commands.
//! Call a state *safe* when every pose of `B(x)` is inside the stroke (true inverse kinematics)
//! and the pose limits until rest ([`brake_trajectory_inside`]; at rest it stays inside).
//!
//! A candidate move is accepted, nominal or fallback, only if its next state is safe. If the
//! state now is safe, the emergency brake's next state is the second point of `B(x)` and its own
//! brake trajectory is the rest of `B(x)` (same law, same numbers), so it is safe too: the
//! emergency brake is always available, and by induction from a safe start (neutral at rest)
//! every command stays inside the stroke and the pose limits whatever the input. Its combined
//! roll/pitch body rate and its yaw rate stay within about `0.95 r`, inside the false-rotation
//! band for any vehicle rate `w`.
//!
//! The other fallback candidates, the previous plan and the brake to neutral, are clamped in
//! body rates into the band ([`keep_body_rates_in_band`]) with the angular acceleration limits
//! widened by the vehicle's own angular acceleration (what the band's movement needs), and are
//! used when they keep the band and lead to a safe state; else the emergency brake. A reset
//! ([`crate::CueingAlgorithm::reset`]) into a state that is not safe is outside this argument.
use nalgebra::{DVector, Matrix3, Vector3};
use washout_kinematics::{Platform, Pose};
use washout_perception::{false_rotation_band, false_rotation_excess};

/// Natural frequency of the brake's pull back to neutral, rad/s.
pub const BRAKE_PULL_RAD_S: f64 = 0.6;
/// Gain of the brake's speed loop towards its target velocity, 1/s (time constant 0.1 s).
pub const BRAKE_SPEED_GAIN: f64 = 10.0;
/// The brake decelerates at the full limit on an axis once the braking distance at this
/// fraction of the acceleration limit reaches the limit the axis is moving towards.
pub const BRAKE_DISTANCE_FRACTION: f64 = 0.8;
/// Fraction of the false-rate limit that the brake's target angular rate may use.
pub const BRAKE_RATE_FRACTION: f64 = 0.8;
/// Fraction of the false-rate limit that a fallback move may use (the band's tolerance).
pub const FALLBACK_BAND_FRACTION: f64 = 0.95;

/// The limits the fallback works with, per pose coordinate (x, y, z m; roll, pitch, yaw rad).
#[derive(Debug, Clone, Copy)]
pub struct MotionLimits {
    /// Acceleration limit: translational, tilt, tilt, yaw.
    pub accel: [f64; 6],
    /// Pose box.
    pub pose_lo: [f64; 6],
    /// Pose box.
    pub pose_hi: [f64; 6],
    /// False-rotation tolerance per body axis, rad/s.
    pub false_rate: [f64; 3],
    /// Tilt (roll and pitch) acceleration limit beyond the vehicle's own, rad/s².
    pub tilt_accel: f64,
    /// Yaw acceleration limit beyond the vehicle's own, rad/s².
    pub yaw_accel: f64,
}

impl MotionLimits {
    /// The tolerated combined roll/pitch false rotation, rad/s: the smaller of the roll and
    /// pitch limits.
    pub fn tilt_false_rate(&self) -> f64 {
        self.false_rate[0].min(self.false_rate[1])
    }

    /// The share of the false-rate limit that one body axis may use on its own: on roll and
    /// pitch `tilt_false_rate / √2` (both at their share make the combined limit), on yaw its
    /// limit.
    pub fn axis_false_rate(&self, axis: usize) -> f64 {
        if axis < 2 {
            self.tilt_false_rate() * std::f64::consts::FRAC_1_SQRT_2
        } else {
            self.false_rate[2]
        }
    }
}

/// Braking input towards neutral from the state `x` (pose, pose rate first): a pull back to
/// neutral (ω [`BRAKE_PULL_RAD_S`], angles within the false-rate limit) through a speed loop,
/// overridden by full deceleration on any axis whose braking distance reaches the limit it is
/// moving towards.
pub fn brake_input(x: &DVector<f64>, lim: &MotionLimits) -> [f64; 6] {
    std::array::from_fn(|c| {
        let (q, v) = (x[c], x[6 + c]);
        let d = if v > 0.0 {
            lim.pose_hi[c] - q
        } else {
            q - lim.pose_lo[c]
        };
        if v * v >= 2.0 * BRAKE_DISTANCE_FRACTION * lim.accel[c] * d.max(0.0) && v != 0.0 {
            return -v.signum() * lim.accel[c];
        }
        let mut target_v = -BRAKE_PULL_RAD_S * q;
        if c >= 3 {
            let r = BRAKE_RATE_FRACTION * lim.axis_false_rate(c - 3);
            target_v = target_v.clamp(-r, r);
        }
        let u = (target_v - v) * BRAKE_SPEED_GAIN;
        u.clamp(-lim.accel[c], lim.accel[c])
    })
}

/// The emergency brake, a state feedback: every coordinate decelerates at its full limit
/// towards rest and stops exactly at the end of the tick that reaches it; and where a body rate
/// after that braked tick (at the pose after it) exceeds [`FALLBACK_BAND_FRACTION`] of the
/// false-rate limit, it is set to that fraction in this tick (the band
/// always contains `±r`, so the command is in the band whatever the vehicle does). That angular
/// step may exceed the tilt- and yaw-acceleration limits, which are perception limits, not the
/// platform's: the supervisor downstream limits the pistons.
pub fn emergency_input(q: &[f64; 6], v: &[f64; 6], lim: &MotionLimits, dt: f64) -> [f64; 6] {
    let mut u: [f64; 6] = std::array::from_fn(|c| (-v[c] / dt).clamp(-lim.accel[c], lim.accel[c]));
    let (q1, v1) = advance(q, v, &u, dt);
    let eb: Matrix3<f64> = Pose::from_array(q1).body_rate_matrix();
    let va = Vector3::new(v[3], v[4], v[5]);
    // The body rates after the braked tick.
    let wb = eb * Vector3::new(v1[3], v1[4], v1[5]);
    let r: [f64; 3] = std::array::from_fn(|a| FALLBACK_BAND_FRACTION * lim.axis_false_rate(a));
    // The 1e-6 keeps a rate set to the bound on the last tick from being set again by rounding.
    if (0..3).all(|a| wb[a].abs() <= r[a] * (1.0 + 1e-6)) {
        return u;
    }
    let Some(eb_inv) = eb.try_inverse() else {
        return u;
    };
    let target = Vector3::new(
        wb[0].clamp(-r[0], r[0]),
        wb[1].clamp(-r[1], r[1]),
        wb[2].clamp(-r[2], r[2]),
    );
    let rates = eb_inv * target;
    for a in 0..3 {
        u[3 + a] = (rates[a] - va[a]) / dt;
    }
    u
}

/// One tick of the pose as a double integrator with the acceleration `u` held: returns the pose
/// and rate after `dt` from pose `q` and rate `v` (exact for the prediction model's pose part).
pub fn advance(q: &[f64; 6], v: &[f64; 6], u: &[f64; 6], dt: f64) -> ([f64; 6], [f64; 6]) {
    let half = 0.5 * dt * dt;
    (
        std::array::from_fn(|c| q[c] + v[c] * dt + u[c] * half),
        std::array::from_fn(|c| v[c] + u[c] * dt),
    )
}

/// Ticks of a brake trajectory before it must be at rest (10 s).
pub const BRAKE_HORIZON_S: f64 = 10.0;
/// A rate below this (m/s, rad/s) is rest for the brake trajectory.
pub const REST_RATE: f64 = 1e-9;

/// True when the pose `q` (and every pose of the emergency brake [`emergency_input`] from `q` at
/// rate `v`, tick by tick until rest) is inside
/// the stroke (true inverse kinematics) and the pose limits; false if the brake is not at rest
/// within [`BRAKE_HORIZON_S`].
pub fn brake_trajectory_inside(
    platform: &Platform,
    q: &[f64; 6],
    v: &[f64; 6],
    lim: &MotionLimits,
    dt: f64,
) -> bool {
    let (mut q, mut v) = (*q, *v);
    let ticks = (BRAKE_HORIZON_S / dt).ceil() as usize;
    for _ in 0..ticks {
        let pose = Pose::from_array(q);
        if !(pose.is_finite() && platform.check_workspace(&pose).is_ok()) {
            return false;
        }
        if v.iter().all(|r| r.abs() < REST_RATE) {
            return true;
        }
        let u = emergency_input(&q, &v, lim, dt);
        (q, v) = advance(&q, &v, &u, dt);
    }
    false
}

/// Clamp the angular part of a fallback move `u` from pose `q`, rate `v` so that the body rates
/// after the tick (at the pose after it, as the metric measures them) lie in the false-rotation
/// band (tolerance [`FALLBACK_BAND_FRACTION`] of the limit) around the vehicle's rate
/// `w_vehicle`, within one tick's reach at the angular acceleration limits widened by the
/// vehicle's own `alpha0`; where the band is out of reach, as close to it as that reach allows.
pub fn keep_body_rates_in_band(
    u: &mut [f64; 6],
    q: &[f64; 6],
    v: &[f64; 6],
    w_vehicle: &Vector3<f64>,
    alpha0: &Vector3<f64>,
    lim: &MotionLimits,
    dt: f64,
) {
    let (q1, _) = advance(q, v, u, dt);
    let eb: Matrix3<f64> = Pose::from_array(q1).body_rate_matrix();
    let Some(eb_inv) = eb.try_inverse() else {
        return;
    };
    let va = Vector3::new(v[3], v[4], v[5]);
    let free = eb * va;
    let wanted = eb * (va + Vector3::new(u[3], u[4], u[5]) * dt);
    let mut target = Vector3::zeros();
    for a in 0..3 {
        let (lo, hi) = false_rotation_band(
            w_vehicle[a],
            FALLBACK_BAND_FRACTION * lim.axis_false_rate(a),
        );
        let reach = (if a < 2 { lim.tilt_accel } else { lim.yaw_accel } + alpha0[a].abs()) * dt;
        let (rlo, rhi) = (free[a] - reach, free[a] + reach);
        let (lo, hi) = (lo.max(rlo), hi.min(rhi));
        target[a] = if lo <= hi {
            wanted[a].clamp(lo, hi)
        } else if rhi < lo {
            rhi
        } else {
            rlo
        };
    }
    let rates = eb_inv * target;
    for a in 0..3 {
        u[3 + a] = (rates[a] - va[a]) / dt;
    }
}

/// True when the body rates of pose `q` at Euler rates `v` lie in the false-rotation band of
/// the vehicle's rates: the combined roll/pitch false rotation at most `tilt_r`
/// (`washout_perception::false_rotation_rate`), the yaw one at most `yaw_r`.
pub fn body_rates_in_band(
    q: &[f64; 6],
    v: &[f64; 6],
    w_vehicle: &Vector3<f64>,
    tilt_r: f64,
    yaw_r: f64,
) -> bool {
    let wb = Pose::from_array(*q).body_rate_matrix() * Vector3::new(v[3], v[4], v[5]);
    let e: [f64; 3] = std::array::from_fn(|a| false_rotation_excess(wb[a], w_vehicle[a]));
    e[0].hypot(e[1]) <= tilt_r && e[2] <= yaw_r
}
