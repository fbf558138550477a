//! Vehicle and simulator perception side by side.

use nalgebra::{Vector3, Vector6};
use washout_kinematics::{Pose, G};
use washout_perception::{PerceptionTracker, VestibularConfig};

#[test]
fn sustained_tilt_coordination_is_perceived_like_the_acceleration() {
    // Vehicle: sustained forward acceleration a, f = (a, 0, G). Simulator: cab at rest pitched
    // −asin(a/G), felt f = (a, 0, sqrt(G² − a²)). In steady state both otoliths output K f, so the
    // x error vanishes and the z error is K (sqrt(G² − a²) − G) (the tilt's known false cue).
    let a = 2.0;
    let k = 0.4;
    let dt = 0.01;
    let mut tr = PerceptionTracker::new(
        &VestibularConfig::default(),
        dt,
        Vector3::new(0.3, 0.1, 1.0),
    )
    .unwrap();
    let rest = Pose::NEUTRAL;
    tr.reset_steady(Vector3::new(0.0, 0.0, G), Vector3::zeros(), &rest)
        .unwrap();
    let first = tr.step(
        Vector3::new(0.0, 0.0, G),
        Vector3::zeros(),
        &rest,
        &Vector6::zeros(),
        &Vector6::zeros(),
    );
    assert!(first.f_error().norm() < 1e-9 && first.w_error().norm() < 1e-12);
    assert!((first.vehicle.f.z - k * G).abs() < 1e-9);

    let tilt = Pose {
        pitch: -(a / G).asin(),
        ..Pose::NEUTRAL
    };
    let f = Vector3::new(a, 0.0, G);
    let mut last = first;
    for _ in 0..8000 {
        last = tr.step(
            f,
            Vector3::zeros(),
            &tilt,
            &Vector6::zeros(),
            &Vector6::zeros(),
        );
    }
    assert!((last.felt.f - Vector3::new(a, 0.0, (G * G - a * a).sqrt())).norm() < 1e-12);
    let e = last.f_error();
    assert!(e.x.abs() < 1e-5 && e.y.abs() < 1e-12, "{e:?}");
    assert!(
        (e.z - k * ((G * G - a * a).sqrt() - G)).abs() < 1e-5,
        "{e:?}"
    );
}

#[test]
fn bad_head_or_dt_is_refused() {
    assert!(PerceptionTracker::new(
        &VestibularConfig::default(),
        0.01,
        Vector3::new(0.0, f64::NAN, 1.0)
    )
    .is_err());
    assert!(PerceptionTracker::new(&VestibularConfig::default(), -1.0, Vector3::zeros()).is_err());
}
