use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Platform pose: offsets of the upper frame from neutral (m) and its angles (rad) about the fixed
/// X (roll), Y (pitch) and Z (yaw) axes, composed as `R = Rz(yaw) Ry(pitch) Rx(roll)`.
///
/// Signs (fixed frame x forward, y left, z up): positive roll lowers the right side, positive
/// pitch lowers the nose, positive yaw turns the nose to the left.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Surge offset ΔX, m.
    pub x: f64,
    /// Sway offset ΔY, m.
    pub y: f64,
    /// Heave offset ΔZ, m.
    pub z: f64,
    /// Roll angle about the fixed X axis, rad.
    pub roll: f64,
    /// Pitch angle about the fixed Y axis, rad.
    pub pitch: f64,
    /// Yaw angle about the fixed Z axis, rad.
    pub yaw: f64,
}

/// The cross-product matrix: `skew(a) * b == a.cross(&b)`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

impl Pose {
    /// The neutral pose (all zero).
    pub const NEUTRAL: Pose = Pose {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        roll: 0.0,
        pitch: 0.0,
        yaw: 0.0,
    };

    /// Pose from `[x, y, z, roll, pitch, yaw]`.
    pub fn from_vector(v: &Vector6<f64>) -> Pose {
        Pose {
            x: v[0],
            y: v[1],
            z: v[2],
            roll: v[3],
            pitch: v[4],
            yaw: v[5],
        }
    }

    /// `[x, y, z, roll, pitch, yaw]`.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(self.x, self.y, self.z, self.roll, self.pitch, self.yaw)
    }

    /// Pose from a 6-element array `[x, y, z, roll, pitch, yaw]`.
    pub fn from_array(a: [f64; 6]) -> Pose {
        Pose::from_vector(&Vector6::from(a))
    }

    /// `[x, y, z, roll, pitch, yaw]` as an array.
    pub fn to_array(&self) -> [f64; 6] {
        [self.x, self.y, self.z, self.roll, self.pitch, self.yaw]
    }

    /// True when all six numbers are finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// Offsets `(ΔX, ΔY, ΔZ)` from neutral, m.
    pub fn offset(&self) -> Vector3<f64> {
        Vector3::new(self.x, self.y, self.z)
    }

    /// Angles `(roll, pitch, yaw)`, rad.
    pub fn angles(&self) -> Vector3<f64> {
        Vector3::new(self.roll, self.pitch, self.yaw)
    }

    /// Rotation matrix `R = Rz(yaw) Ry(pitch) Rx(roll)` (upper frame to fixed frame).
    pub fn rotation(&self) -> Matrix3<f64> {
        Rotation3::from_euler_angles(self.roll, self.pitch, self.yaw).into_inner()
    }

    /// Position of O2's origin in O1: `p = (ΔX, ΔY, z0 + ΔZ)`.
    pub fn origin(&self, z0: f64) -> Vector3<f64> {
        Vector3::new(self.x, self.y, z0 + self.z)
    }

    /// Homogeneous transform `T = [[R, p], [0, 1]]` of the paper's eq. 3–4 (O2 to O1).
    pub fn transform(&self, z0: f64) -> Matrix4<f64> {
        let mut t = Matrix4::identity();
        t.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation());
        t.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.origin(z0));
        t
    }

    /// `E` such that the upper frame's angular velocity in the fixed frame is
    /// `ω = E(roll, pitch, yaw) * (roll', pitch', yaw')`.
    pub fn euler_rate_matrix(&self) -> Matrix3<f64> {
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        Matrix3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0)
    }

    /// `E_b` such that the angular velocity in the upper (cab) frame is
    /// `ω_b = E_b * (roll', pitch', yaw') = R^T ω`.
    pub fn body_rate_matrix(&self) -> Matrix3<f64> {
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Matrix3::new(1.0, 0.0, -sp, 0.0, cr, sr * cp, 0.0, -sr, cr * cp)
    }
}
