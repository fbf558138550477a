//! Forward kinematics returns a typed error, never a bogus pose, when it cannot solve; and it
//! solves cold starts, warm-started trajectories and wrapped angles.

use std::f64::consts::PI;

use washout_kinematics::{FkError, FkOptions, Platform, Pose, Vector6};

fn far_pose() -> Pose {
    Pose::from_array([0.2, -0.15, 0.1, 0.15, -0.2, 0.3])
}

fn assert_pose_close(got: &Pose, want: &Pose, tol: f64) {
    let (g, w) = (got.to_array(), want.to_array());
    for k in 0..6 {
        assert!((g[k] - w[k]).abs() <= tol, "axis {k}: {} vs {}", g[k], w[k]);
    }
}

#[test]
fn iteration_limit_gives_no_convergence_not_a_pose() {
    let p = Platform::default_ifv();
    let target = far_pose();
    let v = p.displacements(&target);
    let one = FkOptions {
        max_iterations: 1,
        ..FkOptions::default()
    };
    let e = p.forward_kinematics(&v, &Pose::NEUTRAL, &one).unwrap_err();
    match e {
        FkError::NoConvergence {
            iterations,
            residual,
            tolerance,
        } => {
            assert_eq!(iterations, 1);
            assert_eq!(tolerance, 1e-12);
            assert!(
                residual > 1e-6,
                "one Newton step from neutral cannot be exact: {residual}"
            );
        }
        other => panic!("expected NoConvergence, got {other:?}"),
    }
    let msg = e.to_string();
    assert!(
        msg.contains("did not converge in 1 iterations") && msg.contains("tolerance 1.0e-12 m"),
        "{msg}"
    );
    // Zero steps: only the guess is tested.
    let zero = FkOptions {
        max_iterations: 0,
        ..FkOptions::default()
    };
    assert!(matches!(
        p.forward_kinematics(&v, &Pose::NEUTRAL, &zero),
        Err(FkError::NoConvergence { iterations: 0, .. })
    ));
    // The same problem converges with the default limit, from the same cold start.
    let sol = p
        .forward_kinematics(&v, &Pose::NEUTRAL, &FkOptions::default())
        .expect("cold start");
    assert_pose_close(&sol.pose, &target, 1e-9);
    assert!(sol.iterations > 1 && sol.residual <= 1e-12);
}

#[test]
fn unreachable_displacements_are_an_error() {
    let p = Platform::default_ifv();
    // All legs 0.062 m long: legs 2 and 3 share a lower pair 0.45 m wide but their upper joints
    // are 2·0.95·sin 48° = 1.41 m apart > 0.062 + 0.45 + 0.062, so no pose fits.
    let short = Vector6::repeat(-1.3);
    let e = p
        .forward_kinematics(&short, &Pose::NEUTRAL, &FkOptions::default())
        .unwrap_err();
    assert!(
        matches!(e, FkError::NoConvergence { .. } | FkError::Singular { .. }),
        "{e:?}"
    );
    // Negative cylinder lengths (v < -v0) cannot be matched by any norm.
    let negative = Vector6::repeat(-2.0);
    let e = p
        .forward_kinematics(&negative, &Pose::NEUTRAL, &FkOptions::default())
        .unwrap_err();
    match e {
        FkError::NoConvergence { residual, .. } | FkError::Singular { residual, .. } => {
            assert!(
                residual >= 2.0 - 1.3624 - 1e-9,
                "residual {residual} below the bound |v0 + v|"
            )
        }
        other => panic!("{other:?}"),
    }
    // One leg alone 1 m longer than the others' neutral length: unreachable as well.
    let mut lopsided = Vector6::zeros();
    lopsided[0] = 3.0;
    assert!(p
        .forward_kinematics(&lopsided, &Pose::NEUTRAL, &FkOptions::default())
        .is_err());
}

#[test]
fn non_finite_input_is_rejected() {
    let p = Platform::default_ifv();
    let mut v = Vector6::zeros();
    v[3] = f64::NAN;
    assert_eq!(
        p.forward_kinematics(&v, &Pose::NEUTRAL, &FkOptions::default()),
        Err(FkError::NonFinite)
    );
    let guess = Pose {
        pitch: f64::INFINITY,
        ..Pose::NEUTRAL
    };
    let r = p.forward_kinematics(&Vector6::zeros(), &guess, &FkOptions::default());
    assert_eq!(r, Err(FkError::NonFinite));
}

#[test]
fn mirror_solution_below_the_base_is_an_error() {
    let p = Platform::default_ifv();
    // Reflecting the upper joints through the lower plane keeps every leg length: the pose
    // z = -2 z0 solves the neutral displacements exactly but is not a platform pose.
    let v = p.displacements(&Pose::NEUTRAL);
    let guess = Pose {
        z: -2.0 * p.z0 + 0.01,
        x: 0.01,
        ..Pose::NEUTRAL
    };
    let e = p
        .forward_kinematics(&v, &guess, &FkOptions::default())
        .unwrap_err();
    match e {
        FkError::BelowBase { height } => assert!((height + p.z0).abs() < 1e-9, "{height}"),
        other => panic!("expected BelowBase, got {other:?}"),
    }
    assert!(e.to_string().contains("height -1.1000 m"), "{e}");
}

#[test]
fn wrapped_angles_come_back_canonical() {
    let p = Platform::default_ifv();
    let target = Pose {
        yaw: 0.1,
        roll: -0.05,
        ..Pose::NEUTRAL
    };
    let v = p.displacements(&target);
    let guess = Pose {
        yaw: 0.1 + 2.0 * PI,
        roll: -0.05 - 2.0 * PI,
        ..Pose::NEUTRAL
    };
    let sol = p
        .forward_kinematics(&v, &guess, &FkOptions::default())
        .expect("wrapped guess");
    assert_pose_close(&sol.pose, &target, 1e-9);
}

#[test]
fn warm_start_along_a_trajectory_takes_few_steps() {
    let p = Platform::default_ifv();
    let dt = 0.01;
    let at = |t: f64| {
        Pose::from_array([
            0.2 * (0.7 * t).sin(),
            0.15 * (1.1 * t).sin(),
            0.1 * (0.5 * t).cos() - 0.1,
            0.2 * (0.9 * t).sin(),
            0.2 * (0.6 * t).cos() - 0.2,
            0.3 * (0.4 * t).sin(),
        ])
    };
    let mut prev = at(0.0);
    for n in 1..1000 {
        let want = at(n as f64 * dt);
        let sol = p
            .forward_kinematics(&p.displacements(&want), &prev, &FkOptions::default())
            .expect("tick");
        assert_pose_close(&sol.pose, &want, 1e-9);
        assert!(
            sol.iterations <= 3,
            "tick {n}: {} iterations",
            sol.iterations
        );
        prev = sol.pose;
    }
}
