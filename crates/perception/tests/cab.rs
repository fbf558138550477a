//! Felt motion in the cab against hand-worked cases and against finite differences of the head
//! position and of the rotation matrix along a smooth six-axis trajectory.

use nalgebra::{Matrix3, Vector3, Vector6};
use washout_kinematics::{Pose, G};
use washout_perception::cab::{euler_rate_matrix_dot, felt_in_cab, head_motion};

const HEAD: Vector3<f64> = Vector3::new(0.4, -0.3, 1.1);

fn still(pose: Pose) -> Vector3<f64> {
    felt_in_cab(&HEAD, &pose, &Vector6::zeros(), &Vector6::zeros()).f
}

#[test]
fn at_rest_neutral_feels_gravity() {
    let felt = felt_in_cab(&HEAD, &Pose::NEUTRAL, &Vector6::zeros(), &Vector6::zeros());
    assert!((felt.f - Vector3::new(0.0, 0.0, G)).norm() < 1e-12);
    assert_eq!(felt.w, Vector3::zeros());
}

#[test]
fn roll_tilt_at_rest() {
    // Rx(φ) = [[1, 0, 0], [0, c, −s], [0, s, c]]; f_cab = Rxᵀ (0, 0, G) = G × (third row of Rx)
    // = (0, G sin φ, G cos φ). Positive roll lowers the right side (−y), so the felt force leans to
    // the left (+y): a sustained leftward acceleration is cued by +roll.
    for phi in [0.05f64, 0.2, -0.3] {
        let f = still(Pose {
            roll: phi,
            ..Pose::NEUTRAL
        });
        let expect = Vector3::new(0.0, G * phi.sin(), G * phi.cos());
        assert!((f - expect).norm() < 1e-12, "{phi}: {f:?}");
    }
    // Heading does not matter at rest: yaw first, then roll in the cab axes.
    let f = still(Pose {
        roll: 0.2,
        yaw: 1.0,
        ..Pose::NEUTRAL
    });
    assert!((f - Vector3::new(0.0, G * 0.2f64.sin(), G * 0.2f64.cos())).norm() < 1e-12);
}

#[test]
fn pitch_tilt_coordination_at_rest() {
    // Ry(θ) third row = (−sin θ, 0, cos θ): f_cab = (−G sin θ, 0, G cos θ). With θ = −asin(a/G)
    // (nose up): f_x = G sin(asin(a/G)) = a, f_z = sqrt(G² − a²).
    for a in [0.5, 2.0, -3.0] {
        let f = still(Pose {
            pitch: -(a / G).asin(),
            ..Pose::NEUTRAL
        });
        assert!((f.x - a).abs() < 1e-12 && f.y.abs() < 1e-12, "{a}: {f:?}");
        assert!((f.z - (G * G - a * a).sqrt()).abs() < 1e-12);
    }
}

#[test]
fn hand_worked_translation_and_rotation() {
    let zero = Vector6::zeros();
    // Pure surge acceleration a at neutral: f = (a, 0, G), whatever the head point.
    let acc = Vector6::new(1.5, 0.0, 0.0, 0.0, 0.0, 0.0);
    let f = felt_in_cab(&HEAD, &Pose::NEUTRAL, &zero, &acc).f;
    assert!((f - Vector3::new(1.5, 0.0, G)).norm() < 1e-12);
    // Heave up 2 m/s^2: f_z = G + 2.
    let acc = Vector6::new(0.0, 0.0, 2.0, 0.0, 0.0, 0.0);
    assert!(
        (felt_in_cab(&HEAD, &Pose::NEUTRAL, &zero, &acc).f - Vector3::new(0.0, 0.0, G + 2.0))
            .norm()
            < 1e-12
    );
    // Head 1 m ahead of the centre, yaw rate Ω: centripetal −Ω² r = (−Ω², 0, 0) (felt force
    // toward the centre, i.e. backward), felt yaw rate Ω.
    let r = Vector3::new(1.0, 0.0, 0.0);
    let om = 0.5;
    let vel = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, om);
    let felt = felt_in_cab(&r, &Pose::NEUTRAL, &vel, &zero);
    assert!(
        (felt.f - Vector3::new(-om * om, 0.0, G)).norm() < 1e-12,
        "{:?}",
        felt.f
    );
    assert!((felt.w - Vector3::new(0.0, 0.0, om)).norm() < 1e-12);
    // Same head, yaw acceleration α: tangential α ez × ex = α ey.
    let acc = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.8);
    let f = felt_in_cab(&r, &Pose::NEUTRAL, &zero, &acc).f;
    assert!((f - Vector3::new(0.0, 0.8, G)).norm() < 1e-12, "{f:?}");
    // Head 1 m above the centre, pitch acceleration α (nose down): α ey × ez = α ex, forward.
    let r = Vector3::new(0.0, 0.0, 1.0);
    let acc = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.8, 0.0);
    let f = felt_in_cab(&r, &Pose::NEUTRAL, &zero, &acc).f;
    assert!((f - Vector3::new(0.8, 0.0, G)).norm() < 1e-12, "{f:?}");
}

/// A smooth trajectory in all six coordinates: `q_i = c_i + A_i sin(ω_i t + φ_i)`, with its
/// exact first and second derivatives.
struct Trajectory;

const C: [f64; 6] = [0.02, -0.01, 0.03, 0.05, -0.1, 0.2];
const A: [f64; 6] = [0.2, 0.15, 0.1, 0.25, 0.3, 0.4];
const W: [f64; 6] = [1.1, 1.9, 2.3, 1.3, 0.9, 1.7];
const PH: [f64; 6] = [0.0, 0.3, 0.7, 0.2, 1.0, 0.5];

impl Trajectory {
    fn q(t: f64) -> Vector6<f64> {
        Vector6::from_fn(|i, _| C[i] + A[i] * (W[i] * t + PH[i]).sin())
    }
    fn dq(t: f64) -> Vector6<f64> {
        Vector6::from_fn(|i, _| A[i] * W[i] * (W[i] * t + PH[i]).cos())
    }
    fn ddq(t: f64) -> Vector6<f64> {
        Vector6::from_fn(|i, _| -A[i] * W[i] * W[i] * (W[i] * t + PH[i]).sin())
    }
    fn pose(t: f64) -> Pose {
        Pose::from_vector(&Self::q(t))
    }
    /// Head position relative to O2's neutral origin: offset + R r (the constant z0 drops out of
    /// every derivative).
    fn head(t: f64) -> Vector3<f64> {
        let p = Self::pose(t);
        p.offset() + p.rotation() * HEAD
    }
}

const H: f64 = 1e-2;

/// Five-point first derivative, error O(h⁴): (−f(t+2h) + 8f(t+h) − 8f(t−h) + f(t−2h)) / (12h).
fn d1<T>(f: impl Fn(f64) -> T, t: f64) -> T
where
    T: std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<f64, Output = T>,
{
    (f(t - 2.0 * H) - f(t + 2.0 * H) + (f(t + H) - f(t - H)) * 8.0) * (1.0 / (12.0 * H))
}

/// Five-point second derivative, error O(h⁴):
/// (−f(t+2h) + 16f(t+h) − 30f(t) + 16f(t−h) − f(t−2h)) / (12h²).
fn d2<T>(f: impl Fn(f64) -> T, t: f64) -> T
where
    T: std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<f64, Output = T>,
{
    ((f(t + H) + f(t - H)) * 16.0 - f(t + 2.0 * H) - f(t - 2.0 * H) - f(t) * 30.0)
        * (1.0 / (12.0 * H * H))
}

/// The vector of a skew-symmetric matrix's skew part: vee((M − Mᵀ)/2).
fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

fn close(a: &Vector3<f64>, b: &Vector3<f64>, what: &str, t: f64) {
    let err = (a - b).norm();
    assert!(
        err <= 1e-6 * b.norm().max(1.0),
        "{what} at t = {t}: {a:?} vs {b:?} (err {err:e})"
    );
}

const TIMES: [f64; 6] = [0.0, 0.7, 1.9, 3.3, 5.1, 8.4];

#[test]
fn head_motion_matches_finite_differences() {
    for t in TIMES {
        let (pose, vel, acc) = (Trajectory::pose(t), Trajectory::dq(t), Trajectory::ddq(t));
        let m = head_motion(&HEAD, &pose, &vel, &acc);
        close(&m.position, &Trajectory::head(t), "position", t);
        close(&m.velocity, &d1(Trajectory::head, t), "velocity", t);
        close(&m.acceleration, &d2(Trajectory::head, t), "acceleration", t);
        // ω from the rotation matrix alone: skew(ω) = Ṙ Rᵀ.
        let r = pose.rotation();
        let rdot = d1(|s| Trajectory::pose(s).rotation(), t);
        close(
            &m.angular_velocity,
            &vee(&(rdot * r.transpose())),
            "omega",
            t,
        );
        // α as the derivative of ω(t) = E(t) q̇(t) (E from the kinematics crate).
        let omega_of = |s: f64| {
            let dq = Trajectory::dq(s);
            Trajectory::pose(s).euler_rate_matrix() * Vector3::new(dq[3], dq[4], dq[5])
        };
        close(&m.angular_acceleration, &d1(omega_of, t), "alpha", t);
        // Ė against the derivative of E(t).
        let rates = Vector3::new(vel[3], vel[4], vel[5]);
        let edot = euler_rate_matrix_dot(&pose, &rates);
        let edot_fd = d1(|s| Trajectory::pose(s).euler_rate_matrix(), t);
        assert!(
            (edot - edot_fd).norm() < 1e-7,
            "Ė at t = {t}: {edot} vs {edot_fd}"
        );
    }
}

#[test]
fn felt_motion_matches_finite_differences() {
    for t in TIMES {
        let (pose, vel, acc) = (Trajectory::pose(t), Trajectory::dq(t), Trajectory::ddq(t));
        let felt = felt_in_cab(&HEAD, &pose, &vel, &acc);
        let r = pose.rotation();
        // f_cab = Rᵀ (ḧ − g), ḧ from differencing h(t) = offset(t) + R(t) r twice.
        let f_fd = r.transpose() * (d2(Trajectory::head, t) + Vector3::new(0.0, 0.0, G));
        close(&felt.f, &f_fd, "f_cab", t);
        // ω_cab from skew(ω_cab) = Rᵀ Ṙ.
        let rdot = d1(|s| Trajectory::pose(s).rotation(), t);
        close(&felt.w, &vee(&(r.transpose() * rdot)), "w_cab", t);
        // And ω_cab = Rᵀ ω.
        let m = head_motion(&HEAD, &pose, &vel, &acc);
        close(
            &felt.w,
            &(r.transpose() * m.angular_velocity),
            "w_cab = R^T w",
            t,
        );
    }
}

#[test]
fn rotating_head_offset_matters() {
    // With the trajectory above the felt force at the head differs from that at O2's origin by
    // the rotational terms; check the difference is α × (R r) + ω × (ω × (R r)) seen in the cab.
    for t in TIMES {
        let (pose, vel, acc) = (Trajectory::pose(t), Trajectory::dq(t), Trajectory::ddq(t));
        let at_head = felt_in_cab(&HEAD, &pose, &vel, &acc).f;
        let at_origin = felt_in_cab(&Vector3::zeros(), &pose, &vel, &acc).f;
        let r = pose.rotation();
        let origin_fd = |s: f64| Trajectory::pose(s).offset();
        let head_fd = d2(Trajectory::head, t) - d2(origin_fd, t);
        close(
            &(at_head - at_origin),
            &(r.transpose() * head_fd),
            "head - origin",
            t,
        );
        assert!(
            (at_head - at_origin).norm() > 1e-2,
            "the trajectory must exercise rotation"
        );
    }
}
