//! The workspace check names the legs and axes a pose breaks, with value, limit and excess.
//! Expected displacements come from the hand formula for a pure yaw of the generated layout
//! (see `hand_worked.rs`): with the upper plane `h` above the lower one and a yaw `ψ`, the even
//! legs (0-based) are `sqrt(rb² + rt² − 2 rb rt cos(38° + ψ) + h²) − v0` long, the odd legs the
//! same with `38° − ψ`.

use washout_kinematics::{Platform, Pose, ViolationKind, LEGS};

const V0_FILE: f64 = 1.362_392_542_03;

fn hand_displacement(angle_deg: f64, h: f64) -> f64 {
    (1.3f64 * 1.3 + 0.95 * 0.95 - 2.0 * 1.3 * 0.95 * angle_deg.to_radians().cos() + h * h).sqrt()
        - V0_FILE
}

#[test]
fn legs_below_the_stroke_are_reported_with_value_limit_and_excess() {
    let p = Platform::default_ifv();
    // Heave -0.25 m and yaw +25°: both at their axis limits, so only the stroke is broken.
    let pose = Pose {
        z: -0.25,
        yaw: 25f64.to_radians(),
        ..Pose::NEUTRAL
    };
    let odd = hand_displacement(38.0 - 25.0, 1.1 - 0.25); // -0.40934 m < -0.33 m
    let even = hand_displacement(38.0 + 25.0, 1.1 - 0.25); // +0.11870 m, inside
    assert!(odd < p.stroke_min && even > p.stroke_min && even < p.stroke_max);

    let report = p.check_workspace(&pose);
    assert!(!report.is_ok());
    let legs: Vec<_> = report.leg_violations().collect();
    assert_eq!(legs.len(), 3, "{report}");
    assert_eq!(
        report.violations().count(),
        3,
        "no axis limit is broken: {report}"
    );
    for (v, want_leg) in legs.iter().zip([1, 3, 5]) {
        assert_eq!(v.kind, ViolationKind::Leg(want_leg));
        assert!((v.value - odd).abs() < 1e-12, "{}", v.value);
        assert_eq!(v.limit, p.stroke_min);
        assert!((v.excess - (p.stroke_min - odd)).abs() < 1e-12);
        assert!(v.excess > 0.079 && v.excess < 0.080);
    }
    for i in 0..LEGS {
        let want = if i % 2 == 0 { even } else { odd };
        assert!((report.displacements[i] - want).abs() < 1e-12);
    }
    // Leg numbers in messages are 1-based: legs 2, 4, 6.
    let msg = report.to_string();
    assert!(
        msg.contains(
            "leg 2 displacement -0.4093 m is below the stroke limit -0.3300 m by 0.0793 m"
        ),
        "{msg}"
    );
    assert!(
        msg.contains("leg 4 ") && msg.contains("leg 6 ") && !msg.contains("leg 1 "),
        "{msg}"
    );
    assert_eq!(legs[0].to_string(), msg.split("; ").next().unwrap());
}

#[test]
fn legs_above_the_stroke_and_axes_beyond_their_limits_are_both_reported() {
    let p = Platform::default_ifv();
    // Yaw 35° (limit 25°): the even legs open to 73° and pass the stroke maximum.
    let pose = Pose {
        yaw: 35f64.to_radians(),
        ..Pose::NEUTRAL
    };
    let even = hand_displacement(73.0, 1.1); // +0.39270 m > 0.33 m
    let odd = hand_displacement(3.0, 1.1); // -0.20659 m, inside
    assert!(even > p.stroke_max && odd > p.stroke_min);

    let report = p.check_workspace(&pose);
    let all: Vec<_> = report.violations().collect();
    assert_eq!(all.len(), 4, "{report}");
    for (v, leg) in all.iter().zip([0, 2, 4]) {
        assert_eq!(v.kind, ViolationKind::Leg(leg));
        assert!((v.value - even).abs() < 1e-12);
        assert_eq!(v.limit, 0.33);
        assert!((v.excess - (even - 0.33)).abs() < 1e-12);
    }
    let yaw = all[3];
    assert_eq!(yaw.kind, ViolationKind::Axis(5));
    assert!((yaw.limit - 25f64.to_radians()).abs() < 1e-15);
    assert!((yaw.excess - 10f64.to_radians()).abs() < 1e-12);
    let msg = report.to_string();
    assert!(
        msg.contains("leg 1 displacement 0.3927 m is above the stroke limit 0.3300 m by 0.0627 m"),
        "{msg}"
    );
    assert!(
        msg.contains("yaw 35.000 deg is above its limit 25.000 deg by 10.000 deg"),
        "{msg}"
    );
}

#[test]
fn translation_limits_are_reported_in_metres() {
    let p = Platform::default_ifv();
    let report = p.check_workspace(&Pose {
        x: -0.32,
        ..Pose::NEUTRAL
    });
    let v: Vec<_> = report.violations().collect();
    assert_eq!(v.len(), 1, "{report}");
    assert_eq!(v[0].kind, ViolationKind::Axis(0));
    assert_eq!(v[0].limit, -0.3);
    assert!((v[0].excess - 0.02).abs() < 1e-15);
    assert_eq!(
        report.to_string(),
        "x -0.3200 m is below its limit -0.3000 m by 0.0200 m"
    );
}

#[test]
fn inside_poses_pass_and_nan_poses_fail() {
    let p = Platform::default_ifv();
    let ok = p.check_workspace(&Pose {
        z: -0.25,
        yaw: 10f64.to_radians(),
        ..Pose::NEUTRAL
    });
    assert!(ok.is_ok(), "{ok}");
    assert_eq!(ok.to_string(), "inside the workspace");
    let bad = p.check_workspace(&Pose {
        roll: f64::NAN,
        ..Pose::NEUTRAL
    });
    assert!(!bad.is_ok());
    assert_eq!(bad.leg_violations().count(), LEGS);
    assert!(bad.to_string().contains("roll NaN"), "{bad}");
}

#[test]
fn stroke_fraction_is_measured_against_the_limit_on_its_side() {
    let p = Platform::default_ifv();
    assert_eq!(p.stroke_fraction(0.0), 0.0);
    assert!((p.stroke_fraction(0.165) - 0.5).abs() < 1e-15);
    assert!((p.stroke_fraction(-0.33) - 1.0).abs() < 1e-15);
    assert!((p.stroke_fraction(-0.0825) - 0.25).abs() < 1e-15);
}
