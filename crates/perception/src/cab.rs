//! Motion felt in the cab: the specific force and angular velocity at the driver's head, from the
//! platform trajectory with the full nonlinear kinematics (no small-angle or linear model).
//!
//! With the pose `q = (x, y, z, φ, θ, ψ)` (roll φ, pitch θ, yaw ψ), `R = Rz(ψ) Ry(θ) Rx(φ)` and
//! the head point `r` given in the upper frame O2:
//!
//! * head position in O1: `h = p + R r`, `p = (x, y, z0 + z)`;
//! * angular velocity in O1: `ω = E(θ, ψ) (φ', θ', ψ')` with [`Pose::euler_rate_matrix`]
//!   `E = [[cψ cθ, −sψ, 0], [sψ cθ, cψ, 0], [−sθ, 0, 1]]`;
//! * angular acceleration: `α = E (φ'', θ'', ψ'') + Ė (φ', θ', ψ')` with `Ė` from
//!   [`euler_rate_matrix_dot`];
//! * head velocity: `h' = p' + ω × (R r)`; head acceleration:
//!   `h'' = p'' + α × (R r) + ω × (ω × (R r))`;
//! * felt specific force in the cab frame: `f_cab = Rᵀ (h'' − g)`, `g = (0, 0, −G)`;
//! * felt angular velocity in the cab frame: `ω_cab = Rᵀ ω = E_b (φ', θ', ψ')`
//!   ([`Pose::body_rate_matrix`]).
//!
//! All functions here work on fixed-size nalgebra types and allocate nothing.

use nalgebra::{Matrix3, Vector3, Vector6};
use washout_kinematics::{Pose, G};

/// Specific force and angular velocity felt at the head, in the cab (upper-frame) axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Felt {
    /// Specific force `f_cab = Rᵀ (h'' − g)`, m/s² (`(0, 0, G)` at rest in the neutral pose).
    pub f: Vector3<f64>,
    /// Angular velocity `ω_cab = Rᵀ ω`, rad/s.
    pub w: Vector3<f64>,
}

/// Kinematics of the head point, in the fixed frame O1.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeadMotion {
    /// Head position relative to O2's neutral position `(0, 0, z0)`: `h − (0, 0, z0) =
    /// (x, y, z) + R r`, m.
    pub position: Vector3<f64>,
    /// Head velocity `h' = p' + ω × (R r)`, m/s.
    pub velocity: Vector3<f64>,
    /// Head acceleration (without gravity) `h'' = p'' + α × (R r) + ω × (ω × (R r))`, m/s².
    pub acceleration: Vector3<f64>,
    /// Angular velocity of the cab `ω = E (φ', θ', ψ')`, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Angular acceleration of the cab `α = E (φ'', θ'', ψ'') + Ė (φ', θ', ψ')`, rad/s².
    pub angular_acceleration: Vector3<f64>,
}

/// Time derivative of [`Pose::euler_rate_matrix`] along a trajectory with Euler-angle rates
/// `rates = (φ', θ', ψ')`:
///
/// ```text
/// Ė = [[−sψ cθ ψ' − cψ sθ θ',  −cψ ψ', 0],
///      [ cψ cθ ψ' − sψ sθ θ',  −sψ ψ', 0],
///      [−cθ θ',                 0,      0]]
/// ```
pub fn euler_rate_matrix_dot(pose: &Pose, rates: &Vector3<f64>) -> Matrix3<f64> {
    let (sp, cp) = pose.pitch.sin_cos();
    let (sy, cy) = pose.yaw.sin_cos();
    let (dp, dy) = (rates.y, rates.z);
    Matrix3::new(
        -sy * cp * dy - cy * sp * dp,
        -cy * dy,
        0.0,
        cy * cp * dy - sy * sp * dp,
        -sy * dy,
        0.0,
        -cp * dp,
        0.0,
        0.0,
    )
}

/// Position, velocity and acceleration of the head point `head` (in O2) and the cab's angular
/// velocity and acceleration, all in O1, for the pose `pose`, its time derivative `vel`
/// `(x', y', z', φ', θ', ψ')` and its second derivative `acc`.
pub fn head_motion(
    head: &Vector3<f64>,
    pose: &Pose,
    vel: &Vector6<f64>,
    acc: &Vector6<f64>,
) -> HeadMotion {
    let rot = pose.rotation();
    let rates = Vector3::new(vel[3], vel[4], vel[5]);
    let angle_acc = Vector3::new(acc[3], acc[4], acc[5]);
    let e = pose.euler_rate_matrix();
    let omega = e * rates;
    let alpha = e * angle_acc + euler_rate_matrix_dot(pose, &rates) * rates;
    let rr = rot * head;
    HeadMotion {
        position: pose.offset() + rr,
        velocity: Vector3::new(vel[0], vel[1], vel[2]) + omega.cross(&rr),
        acceleration: Vector3::new(acc[0], acc[1], acc[2])
            + alpha.cross(&rr)
            + omega.cross(&omega.cross(&rr)),
        angular_velocity: omega,
        angular_acceleration: alpha,
    }
}

/// The specific force and angular velocity felt at the head point `head` (in O2, e.g.
/// `Platform::head`), in the cab axes, for the pose `pose`, its time derivative `vel`
/// `(x', y', z', φ', θ', ψ')` and its second derivative `acc`:
/// `f_cab = Rᵀ (h'' − g)` with `g = (0, 0, −G)`, `ω_cab = E_b (φ', θ', ψ')`.
///
/// At rest in a roll tilt φ: `f_cab = (0, G sin φ, G cos φ)`; in a pitch tilt θ:
/// `f_cab = (−G sin θ, 0, G cos θ)`.
///
/// ```
/// use nalgebra::{Vector3, Vector6};
/// use washout_kinematics::{Pose, G};
/// use washout_perception::cab::felt_in_cab;
/// // Tilt coordination: pitch -asin(a/G) (nose up) at rest is felt as a forward force a.
/// let a = 2.0;
/// let pose = Pose { pitch: -(a / G).asin(), ..Pose::NEUTRAL };
/// let felt = felt_in_cab(&Vector3::new(0.2, 0.0, 1.0), &pose, &Vector6::zeros(), &Vector6::zeros());
/// assert!((felt.f.x - a).abs() < 1e-12);
/// ```
pub fn felt_in_cab(
    head: &Vector3<f64>,
    pose: &Pose,
    vel: &Vector6<f64>,
    acc: &Vector6<f64>,
) -> Felt {
    let m = head_motion(head, pose, vel, acc);
    let rot = pose.rotation();
    let rates = Vector3::new(vel[3], vel[4], vel[5]);
    let specific = m.acceleration + Vector3::new(0.0, 0.0, G);
    Felt {
        f: rot.transpose() * specific,
        w: pose.body_rate_matrix() * rates,
    }
}
