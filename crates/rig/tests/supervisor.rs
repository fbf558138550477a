//! The safety supervisor: limits hold for any input, invalid input washes out smoothly.

use nalgebra::Vector6;
use washout_kinematics::{Platform, Pose};
use washout_rig::{braking_speed, RigError, Setpoint, Supervisor, SupervisorConfig};

const DT: f64 = 0.01;

/// Check one output against the previous: stroke, speed, acceleration, and that the reported
/// velocity is the actual finite difference.
fn check_limits(sup: &Supervisor, prev: &Setpoint, out: &Setpoint) {
    let (lo, hi, vm, am) = sup.limits();
    for i in 0..6 {
        let p = out.displacement[i];
        let v = out.velocity[i];
        assert!((lo..=hi).contains(&p), "leg {i}: {p} outside [{lo}, {hi}]");
        assert!(v.abs() <= vm * (1.0 + 1e-12), "leg {i}: speed {v} > {vm}");
        let dv = v - prev.velocity[i];
        assert!(
            dv.abs() <= am * DT * (1.0 + 1e-9),
            "leg {i}: accel {} > {am}",
            dv / DT
        );
        let fd = (p - prev.displacement[i]) / DT;
        assert!(
            (fd - v).abs() < 1e-9,
            "leg {i}: velocity {v} is not the difference {fd}"
        );
    }
}

#[test]
fn braking_speed_by_hand() {
    // A = 10, dt = 0.01: A dt² = 1e-3 m. With d = 6e-3 = (3+2+1) A dt² the largest speed is
    // 3 A dt = 0.3 m/s; with d = 1e-3 it is one step, 0.1 m/s; below one step d/dt applies.
    assert!((braking_speed(6e-3, 10.0, 0.01) - 0.3).abs() < 1e-12);
    assert!((braking_speed(1e-3, 10.0, 0.01) - 0.1).abs() < 1e-12);
    assert!((braking_speed(2e-4, 10.0, 0.01) - 0.02).abs() < 1e-12);
    assert_eq!(braking_speed(0.0, 10.0, 0.01), 0.0);
    assert_eq!(braking_speed(-1.0, 10.0, 0.01), 0.0);
    // Continuous limit sqrt(2 A d) for d >> A dt².
    let b = braking_speed(1.0, 10.0, 1e-5);
    assert!((b - 20f64.sqrt()).abs() < 1e-3, "{b}");
}

#[test]
fn step_beyond_the_stroke_stays_within_all_limits() {
    let p = Platform::default_ifv();
    let mut sup = Supervisor::new(&p, DT, SupervisorConfig::default()).unwrap();
    let (lo, hi, _, _) = sup.limits();
    let desired = Vector6::new(0.4, -0.4, 0.3, -0.3, 0.4, 0.0);
    let mut prev = sup.output();
    for _ in 0..300 {
        let out = sup.update(&desired);
        check_limits(&sup, &prev, &out.setpoint);
        prev = out.setpoint;
    }
    // Arrived and at rest, clamped to the margined stroke where the desired value lies beyond.
    let expect = Vector6::new(hi, lo, 0.3, -0.3, hi, 0.0);
    assert!(
        (prev.displacement - expect).amax() < 1e-12,
        "{:?}",
        prev.displacement
    );
    assert!(prev.velocity.amax() < 1e-12);
    let c = sup.counters();
    assert_eq!(c.ticks, 300);
    assert_eq!(c.stroke_clamped, 300);
    assert!(c.speed_clamped > 0 && c.accel_clamped > 0);
    assert_eq!(c.rejected_non_finite + c.rejected_out_of_range, 0);
}

#[test]
fn feasible_motion_passes_through_exactly() {
    // 0.1 m, 0.5 Hz sine: peak speed 0.314 m/s, peak acceleration 0.99 m/s², inside the limits.
    let p = Platform::default_ifv();
    let mut sup = Supervisor::new(&p, DT, SupervisorConfig::default()).unwrap();
    let w = std::f64::consts::PI;
    let mut prev = sup.output();
    for k in 1..=400 {
        let t = k as f64 * DT;
        let d = Vector6::from_fn(|i, _| 0.1 * (w * t + i as f64).sin() - 0.1 * (i as f64).sin());
        let out = sup.update(&d);
        check_limits(&sup, &prev, &out.setpoint);
        prev = out.setpoint;
        if t > 1.0 {
            assert!(out.flags.is_clear(), "t {t}: {:?}", out.flags);
            assert!((out.setpoint.displacement - d).amax() < 1e-12, "t {t}");
        }
    }
}

#[test]
fn nan_input_holds_the_output_and_brakes_to_a_stop() {
    let p = Platform::default_ifv();
    let mut sup = Supervisor::new(&p, DT, SupervisorConfig::default()).unwrap();
    let pose = Pose {
        x: 0.1,
        z: 0.1,
        pitch: 0.1,
        ..Pose::NEUTRAL
    };
    for _ in 0..200 {
        let _ = sup.update_pose(&pose);
    }
    let held = sup.output();
    assert!((held.displacement - p.displacements(&pose)).amax() < 1e-12);
    let mut prev = held;
    let bad = Vector6::new(0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0);
    // At rest: a rejected input holds the output exactly (no move towards neutral).
    for _ in 0..300 {
        let out = sup.update(&bad);
        assert!(out.flags.rejected);
        check_limits(&sup, &prev, &out.setpoint);
        assert_eq!(out.setpoint.displacement, held.displacement);
        prev = out.setpoint;
    }
    assert_eq!(sup.counters().rejected_non_finite, 300);
    // Moving at speed: the legs brake to a stop within the limits, each leg monotone in its
    // direction of motion, and stay there.
    for k in 1..=20 {
        prev = sup
            .update(&(held.displacement + Vector6::repeat(0.004 * k as f64)))
            .setpoint;
    }
    assert!(prev.velocity[0] > 0.2, "{}", prev.velocity[0]);
    for k in 0..300 {
        let out = sup.update(&bad);
        check_limits(&sup, &prev, &out.setpoint);
        for i in 0..6 {
            let (a, b) = (prev.displacement[i], out.setpoint.displacement[i]);
            assert!(b >= a - 1e-15, "tick {k} leg {i}: {a} -> {b} moved back");
        }
        prev = out.setpoint;
    }
    assert!(prev.velocity.amax() < 1e-12);
    let stopped = prev.displacement;
    // Non-finite pose and far-out-of-range input are rejected the same way: held.
    let _ = sup.update_pose(&Pose {
        yaw: f64::INFINITY,
        ..Pose::NEUTRAL
    });
    assert_eq!(sup.counters().rejected_non_finite, 601);
    let far = sup.update(&Vector6::repeat(5.0));
    assert!(far.flags.rejected && (far.setpoint.displacement - stopped).amax() < 1e-12);
    assert_eq!(sup.counters().rejected_out_of_range, 1);
    let s = sup.stale();
    assert!(s.flags.stale);
    assert_eq!(sup.counters().stale_ticks, 1);
}

#[test]
fn stale_input_washes_out_within_limits() {
    let p = Platform::default_ifv();
    let mut sup = Supervisor::new(&p, DT, SupervisorConfig::default()).unwrap();
    // Moving fast when the input goes stale.
    let mut prev = sup.output();
    for k in 0..30 {
        let out = sup.update(&Vector6::repeat(0.005 * k as f64));
        prev = out.setpoint;
    }
    assert!(prev.velocity[0] > 0.4);
    for _ in 0..300 {
        let out = sup.stale();
        check_limits(&sup, &prev, &out.setpoint);
        prev = out.setpoint;
    }
    assert!(prev.displacement.amax() < 1e-12);
}

#[test]
fn approaching_the_end_at_full_speed_stops_within_the_stroke() {
    let p = Platform::default_ifv();
    let mut sup = Supervisor::new(&p, DT, SupervisorConfig::default()).unwrap();
    let (lo, hi, vm, am) = sup.limits();
    sup.reset(&Vector6::repeat(lo));
    // Desired: a ramp at full speed that runs past the upper end (clamped there).
    let mut prev = sup.output();
    let mut braking_started = None;
    for k in 1..=200 {
        let d = Vector6::repeat((lo + vm * k as f64 * DT).min(hi + 0.05));
        let out = sup.update(&d);
        check_limits(&sup, &prev, &out.setpoint);
        if out.flags.braking && braking_started.is_none() {
            braking_started = Some(hi - prev.displacement[0]);
            assert!(
                (prev.velocity[0] - vm).abs() < 1e-9,
                "at full speed when braking starts"
            );
        }
        prev = out.setpoint;
    }
    // Stopping distance from V at A: V²/(2A) (0.0171 m here), to within one tick of travel.
    let d = braking_started.expect("the braking limit acted");
    let expect = vm * vm / (2.0 * am);
    assert!(
        (d - expect).abs() <= vm * DT,
        "braking began {d} m before the end, expected {expect}"
    );
    assert!((prev.displacement[0] - hi).abs() < 1e-12 && prev.velocity[0].abs() < 1e-12);
    assert!(sup.counters().braking_clamped > 0);
}

#[test]
fn config_is_validated() {
    let p = Platform::default_ifv();
    let e = |c: SupervisorConfig, dt: f64| Supervisor::new(&p, dt, c).unwrap_err();
    let d = SupervisorConfig::default();
    assert!(matches!(e(d, 0.0), RigError::Config { ref key, .. } if key == "supervisor.dt"));
    assert!(matches!(e(d, f64::NAN), RigError::Config { .. }));
    let m = e(
        SupervisorConfig {
            stroke_margin_m: 0.4,
            ..d
        },
        DT,
    )
    .to_string();
    assert!(
        m.contains("stroke_margin_m") && m.contains("0.4") && m.contains("0.33"),
        "{m}"
    );
    let m = e(
        SupervisorConfig {
            speed_fraction: 1.5,
            ..d
        },
        DT,
    )
    .to_string();
    assert!(m.contains("speed_fraction") && m.contains("1.5"), "{m}");
    assert!(e(
        SupervisorConfig {
            accel_fraction: 0.0,
            ..d
        },
        DT
    )
    .to_string()
    .contains("accel_fraction"));
    assert!(e(
        SupervisorConfig {
            reject_beyond_m: -1.0,
            ..d
        },
        DT
    )
    .to_string()
    .contains("reject_beyond_m"));
}
