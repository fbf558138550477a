//! Gravity in the vehicle frame from the INS's roll and pitch, and its removal from the
//! measured specific force.
//!
//! The INS's attitude is `R = Rz(yaw) Ry(pitch) Rx(roll)` (vehicle frame to a level frame,
//! both x forward, y left, z up), with the data set's signs: roll positive = left side up (a
//! right-handed turn about x forward), pitch positive = front down (a right-handed turn about
//! y left), the same as the project's (README.md, "Frames, units and signs"). An accelerometer
//! measures the specific force `f = R^T (a - g)`, `g = (0, 0, -G)`; at rest (`a = 0`) that is
//! `G R^T e_z`, the up direction in the vehicle frame:
//!
//! `u(roll, pitch) = R^T e_z = (-sin pitch, sin roll cos pitch, cos roll cos pitch)`
//!
//! (yaw drops out: `Rz^T e_z = e_z`). The vehicle's own acceleration in its own axes is
//! therefore `a_v = R^T a = f - G u`, zero at rest on any slope.

use washout_kinematics::G;

/// The specific force an accelerometer at rest reads in the vehicle frame, `G u(roll, pitch)`
/// (m/s^2; see the module docs): `(0, 0, G)` when level, `+G sin roll` in y with the left side
/// up, `-G sin pitch` in x with the front down.
pub fn rest_specific_force(roll: f64, pitch: f64) -> [f64; 3] {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    [-G * sp, G * sr * cp, G * cr * cp]
}

/// The vehicle's acceleration without gravity in its own axes, `f - G u(roll, pitch)` (m/s^2),
/// from the measured specific force `f` (m/s^2, gravity included) and the attitude (rad).
pub fn remove_gravity(f: [f64; 3], roll: f64, pitch: f64) -> [f64; 3] {
    let g = rest_specific_force(roll, pitch);
    [f[0] - g[0], f[1] - g[1], f[2] - g[2]]
}
