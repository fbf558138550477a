//! Algebraic laws of the kinematics, checked on random poses of the default platform:
//! IK followed by FK is the identity, and the analytic Jacobians equal central finite
//! differences of the inverse kinematics (eq. 6).

use proptest::prelude::*;
use washout_kinematics::{FkOptions, Matrix3, Matrix6, Platform, Pose, Vector3, Vector6, LEGS};

fn platform() -> &'static Platform {
    use std::sync::OnceLock;
    static P: OnceLock<Platform> = OnceLock::new();
    P.get_or_init(Platform::default_ifv)
}

/// A pose drawn uniformly inside the per-axis pose limits of the default platform.
fn pose_in_limits() -> impl Strategy<Value = Pose> {
    let p = platform();
    let (lo, hi) = (p.pose_limits.min.to_array(), p.pose_limits.max.to_array());
    (
        lo[0]..hi[0],
        lo[1]..hi[1],
        lo[2]..hi[2],
        lo[3]..hi[3],
        lo[4]..hi[4],
        lo[5]..hi[5],
    )
        .prop_map(|(x, y, z, roll, pitch, yaw)| Pose {
            x,
            y,
            z,
            roll,
            pitch,
            yaw,
        })
}

/// A small perturbation: up to 5 mm per translation, up to 0.3 degrees per angle.
fn perturbation() -> impl Strategy<Value = [f64; 6]> {
    let mm = 5e-3;
    let deg = 0.3f64.to_radians();
    [-mm..mm, -mm..mm, -mm..mm, -deg..deg, -deg..deg, -deg..deg]
}

/// `exp(h [e_k]x)` by Rodrigues' formula: rotation by `h` rad about the fixed axis `e_k`.
fn axis_rotation(k: usize, h: f64) -> Matrix3<f64> {
    let mut e = Vector3::zeros();
    e[k] = 1.0;
    let kx = Matrix3::new(0.0, -e.z, e.y, e.z, 0.0, -e.x, -e.y, e.x, 0.0);
    Matrix3::identity() + kx * h.sin() + kx * kx * (1.0 - h.cos())
}

/// Displacements computed directly from a rotation matrix and an origin, without the Euler
/// angles: `v_i = |R a_i + p - b_i| - v0_i`.
fn displacements_rp(p: &Platform, r: &Matrix3<f64>, origin: &Vector3<f64>) -> Vector6<f64> {
    Vector6::from_fn(|i, _| (r * p.top[i] + origin - p.base[i]).norm() - p.v0[i])
}

/// Largest entry difference relative to the largest entry of the analytic matrix.
fn rel_err(analytic: &Matrix6<f64>, fd: &Matrix6<f64>) -> f64 {
    (analytic - fd).amax() / analytic.amax()
}

const H: f64 = 1e-5;

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 10_000,
        // Samples outside the stroke are rejected: only about 15 % of the per-axis limit box
        // lies inside the stroke, so ~55 000 draws are rejected for 10 000 accepted cases.
        max_global_rejects: 1_000_000,
        ..ProptestConfig::default()
    })]

    /// FK(IK(pose)) == pose to 1e-9 m / 1e-9 rad for poses inside the workspace, Newton started
    /// a few mm / a few tenths of a degree away.
    #[test]
    fn ik_then_fk_is_identity(pose in pose_in_limits(), d in perturbation()) {
        let p = platform();
        prop_assume!(p.check_workspace(&pose).is_ok());
        let v = p.displacements(&pose);
        let q = pose.to_array();
        let guess = Pose::from_array(std::array::from_fn(|k| q[k] + d[k]));
        let sol = p.forward_kinematics(&v, &guess, &FkOptions::default())
            .map_err(|e| TestCaseError::fail(format!("{e} for {pose:?}")))?;
        let got = sol.pose.to_array();
        for k in 0..6 {
            prop_assert!((got[k] - q[k]).abs() <= 1e-9,
                "axis {k}: got {} want {} (error {:e}) after {} iterations",
                got[k], q[k], got[k] - q[k], sol.iterations);
        }
        prop_assert!(sol.residual <= 1e-12);
        prop_assert!(sol.iterations <= 6, "warm start took {} iterations", sol.iterations);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2_000, max_global_rejects: 1_000_000, ..ProptestConfig::default() })]

    /// `jacobian_pose` column k equals `(v(q + h e_k) - v(q - h e_k)) / 2h`.
    #[test]
    fn jacobian_pose_matches_central_differences(pose in pose_in_limits()) {
        let p = platform();
        let q = pose.to_vector();
        let mut fd = Matrix6::zeros();
        for k in 0..6 {
            let mut dq = Vector6::zeros();
            dq[k] = H;
            let plus = p.displacements(&Pose::from_vector(&(q + dq)));
            let minus = p.displacements(&Pose::from_vector(&(q - dq)));
            fd.set_column(k, &((plus - minus) / (2.0 * H)));
        }
        let j = p.jacobian_pose(&pose);
        let e = rel_err(&j, &fd);
        prop_assert!(e <= 1e-6, "relative error {e:e}\nanalytic {j}\nfd {fd}");
    }

    /// `jacobian_twist`: translation columns by moving O2 by `±h e_k`, rotation columns by
    /// turning the upper frame by `exp(±h [e_k]x)` about the fixed axis (applied on the left of R).
    #[test]
    fn jacobian_twist_matches_central_differences(pose in pose_in_limits()) {
        let p = platform();
        let r = pose.rotation();
        let o = pose.origin(p.z0);
        let mut fd = Matrix6::zeros();
        for k in 0..3 {
            let mut dp = Vector3::zeros();
            dp[k] = H;
            let col = (displacements_rp(p, &r, &(o + dp)) - displacements_rp(p, &r, &(o - dp))) / (2.0 * H);
            fd.set_column(k, &col);
            let rp = axis_rotation(k, H) * r;
            let rm = axis_rotation(k, -H) * r;
            let col = (displacements_rp(p, &rp, &o) - displacements_rp(p, &rm, &o)) / (2.0 * H);
            fd.set_column(3 + k, &col);
        }
        let j = p.jacobian_twist(&pose);
        let e = rel_err(&j, &fd);
        prop_assert!(e <= 1e-6, "relative error {e:e}\nanalytic {j}\nfd {fd}");
    }

    /// `euler_rate_matrix` E: `[ω]x = R' Rᵀ` with `R'` the central difference of `R` along
    /// each angle; `body_rate_matrix` = `Rᵀ E`.
    #[test]
    fn euler_rate_matrices_match_central_differences(pose in pose_in_limits()) {
        let q = pose.to_vector();
        let r = pose.rotation();
        let mut e_fd = Matrix3::zeros();
        for k in 0..3 {
            let mut dq = Vector6::zeros();
            dq[3 + k] = H;
            let rdot = (Pose::from_vector(&(q + dq)).rotation() - Pose::from_vector(&(q - dq)).rotation()) / (2.0 * H);
            let w = rdot * r.transpose();
            // vee of the (numerically) skew matrix
            e_fd.set_column(k, &Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]));
        }
        let e = pose.euler_rate_matrix();
        prop_assert!((e - e_fd).amax() <= 1e-8, "E {e}\nfd {e_fd}");
        let eb = pose.body_rate_matrix();
        prop_assert!((eb - r.transpose() * e_fd).amax() <= 1e-8, "E_b {eb}");
    }

    /// Mirror symmetry about the x–z plane: the pose `(x, -y, z, -roll, pitch, -yaw)` gives leg
    /// `5 - i` the displacement of leg `i` (generated legs 1..6 pair as 1–6, 2–5, 3–4).
    #[test]
    fn mirror_pose_swaps_mirror_legs(pose in pose_in_limits()) {
        let p = platform();
        let m = Pose { y: -pose.y, roll: -pose.roll, yaw: -pose.yaw, ..pose };
        let (d, dm) = (p.displacements(&pose), p.displacements(&m));
        for i in 0..LEGS {
            prop_assert!((d[i] - dm[LEGS - 1 - i]).abs() <= 1e-12, "leg {i}: {} vs {}", d[i], dm[LEGS - 1 - i]);
        }
    }
}
