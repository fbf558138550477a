use nalgebra::{Matrix6, Vector3};

use crate::{Platform, Pose, LEGS};

impl Platform {
    /// Jacobian of the piston displacements with respect to the upper frame's twist.
    ///
    /// `v' = J_twist(pose) * [p'; ω]`, where `p' = (ΔX', ΔY', ΔZ')` is the velocity of O2's
    /// origin and `ω` the angular velocity of the upper frame, both in the fixed frame O1.
    /// Row i is `[u_iᵀ, ((R a_i) × u_i)ᵀ]` with `u_i` the unit leg vector.
    pub fn jacobian_twist(&self, pose: &Pose) -> Matrix6<f64> {
        let r = pose.rotation();
        let p = pose.origin(self.z0);
        let mut j = Matrix6::zeros();
        for i in 0..LEGS {
            let ra = r * self.top[i];
            let l: Vector3<f64> = ra + p - self.base[i];
            let u = l / l.norm();
            let m = ra.cross(&u);
            for k in 0..3 {
                j[(i, k)] = u[k];
                j[(i, 3 + k)] = m[k];
            }
        }
        j
    }

    /// Jacobian of the piston displacements (eq. 6) with respect to the pose coordinates:
    /// `J_pose[i][k] = ∂v_i / ∂pose_k`, pose = `(x, y, z, roll, pitch, yaw)` as in [`Pose`].
    ///
    /// Equal to `J_twist * diag(I, E)` with `E` from [`Pose::euler_rate_matrix`], since
    /// `ω = E * (roll', pitch', yaw')`.
    pub fn jacobian_pose(&self, pose: &Pose) -> Matrix6<f64> {
        let jt = self.jacobian_twist(pose);
        let e = pose.euler_rate_matrix();
        let mut j = jt;
        let rot = jt.fixed_view::<6, 3>(0, 3) * e;
        j.fixed_view_mut::<6, 3>(0, 3).copy_from(&rot);
        j
    }
}
