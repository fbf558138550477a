//! Kinematics of a 6-6 Stewart platform as in Thöndel's paper (section 4): the pose
//! parameterisation, inverse kinematics (eq. 6), analytic Jacobians, forward kinematics by Newton
//! iteration and the workspace check.
//!
//! # Frames and conventions
//! * Fixed frame O1 at the centre of the lower frame's joint plane: x forward, y left, z up.
//! * Moving frame O2 at the centre of the upper frame's joint plane, parallel to O1 at neutral and
//!   `z0` above it.
//! * A [`Pose`] is `(x, y, z, roll, pitch, yaw)`: the offsets `(ΔX, ΔY, ΔZ)` of O2 from its neutral
//!   position (m) and the angles about the fixed X, Y, Z axes (rad), composed as
//!   `R = Rz(yaw) Ry(pitch) Rx(roll)`; a point of the upper frame maps to O1 as
//!   `x_O1 = R x_O2 + p`, `p = (ΔX, ΔY, z0 + ΔZ)` (the paper's eq. 1–2 with z up, see the README).
//! * Piston displacement of leg i: `v_i = |R a_i + p - b_i| - v0_i` (eq. 6), where `a_i` is the
//!   upper joint in O2, `b_i` the lower joint in O1 and `v0_i` the cylinder length at neutral.
#![deny(missing_docs)]

mod fk;
mod jacobian;
mod platform;
mod pose;
mod workspace;

pub use fk::{FkError, FkOptions, FkSolution};
pub use platform::{
    Compact, Platform, PlatformError, PoseLimits, DEFAULT_PLATFORM_TOML, MIN_STROKE, SINGULAR_RATIO,
};
pub use pose::{skew, Pose};
pub use workspace::{Violation, ViolationKind, WorkspaceReport};

pub use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};

/// Number of legs (cylinders) of the platform.
pub const LEGS: usize = 6;

/// Standard gravity, m/s^2.
pub const G: f64 = 9.80665;
