//! What the MPC commands when it cannot use its solution: the brake towards neutral and the
//! clamp that keeps a fallback move's rates inside the false-rotation band.
use nalgebra::{DVector, Vector3};
use washout_perception::false_rotation_band;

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
            let r = BRAKE_RATE_FRACTION * lim.false_rate[c - 3];
            target_v = target_v.clamp(-r, r);
        }
        let u = (target_v - v) * BRAKE_SPEED_GAIN;
        u.clamp(-lim.accel[c], lim.accel[c])
    })
}

/// Clamp the angular accelerations of a fallback move `u` from the state `x` so that the next
/// rates stay inside the false-rotation band (tolerance [`FALLBACK_BAND_FRACTION`] of the limit)
/// around the vehicle's current rate `w_vehicle` where one tick of `dt` can reach it, or move
/// towards it as fast as the acceleration limits (widened by the reference's own angular
/// acceleration `alpha0`) allow.
pub fn keep_rates_in_band(
    u: &mut [f64; 6],
    x: &DVector<f64>,
    w_vehicle: &Vector3<f64>,
    alpha0: &Vector3<f64>,
    lim: &MotionLimits,
    dt: f64,
) {
    for a in 0..3 {
        let c = 3 + a;
        let w0 = x[6 + c];
        let (lo, hi) =
            false_rotation_band(w_vehicle[a], FALLBACK_BAND_FRACTION * lim.false_rate[a]);
        let al = if a < 2 { lim.tilt_accel } else { lim.yaw_accel } + alpha0[a].abs();
        let (umin, umax) = ((lo - w0) / dt, (hi - w0) / dt);
        let (umin, umax) = (umin.max(-al).min(al), umax.min(al).max(-al));
        u[c] = u[c].clamp(umin.min(umax), umax.max(umin));
    }
}
