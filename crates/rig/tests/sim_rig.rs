//! The simulated hydraulic rig against closed-form responses of its documented transfer function.

use nalgebra::{Complex, Vector6};
use washout_kinematics::Platform;
use washout_rig::{
    Actuator, Faults, HydraulicParams, RigError, RigState, Setpoint, SimRig, RAMP_PEAK_ACCEL,
    RAMP_PEAK_SPEED,
};

fn platform_with(hydraulics: &str) -> Platform {
    let mut p = Platform::default_ifv();
    p.hydraulics = Some(toml::from_str(hydraulics).unwrap());
    p
}

/// Unit-step response of `Kp ω / (s² + ω s + Kp ω)` delayed by `delay`:
/// `1 + (p2 e^{p1 τ} - p1 e^{p2 τ}) / (p1 - p2)`, `τ = t - delay`.
fn analytic_step(w: f64, kp: f64, delay: f64, t: f64) -> f64 {
    let tau = t - delay;
    if tau <= 0.0 {
        return 0.0;
    }
    let disc = Complex::new(w * w / 4.0 - kp * w, 0.0).sqrt();
    let p1 = Complex::new(-w / 2.0, 0.0) + disc;
    let p2 = Complex::new(-w / 2.0, 0.0) - disc;
    let y = Complex::new(1.0, 0.0) + (p2 * (p1 * tau).exp() - p1 * (p2 * tau).exp()) / (p1 - p2);
    y.re
}

fn step_case(hydraulics: &str) -> f64 {
    let p = platform_with(hydraulics);
    let mut rig = SimRig::new(&p).unwrap();
    let prm = *rig.params();
    rig.force_engaged();
    let step = Vector6::new(1e-3, -1e-3, 5e-4, 2e-3, -2e-3, 1.5e-3);
    rig.send(&Setpoint::hold(step)).unwrap();
    let dt = 0.01;
    let mut worst: f64 = 0.0;
    for k in 1..=100 {
        let fb = rig.poll(dt).unwrap();
        let t = k as f64 * dt;
        let y = analytic_step(
            prm.omega_v(),
            prm.position_gain_per_s,
            prm.transport_delay_s,
            t,
        );
        for i in 0..6 {
            worst = worst.max((fb.displacement[i] - step[i] * y).abs());
        }
    }
    worst
}

#[test]
fn small_step_matches_closed_form_overdamped() {
    // ω_v = 2π 40, Kp = 40: ζ = ½ sqrt(251.3/40) = 1.25; delay 4 ms = 8 substeps of 0.5 ms.
    let worst = step_case("valve_bandwidth_hz = 40.0\nposition_gain_per_s = 40.0\ntransport_delay_s = 0.004\nsim_step_s = 0.0005");
    println!("largest deviation from the closed form {worst:e} m");
    assert!(
        worst < 1e-11,
        "largest deviation from the closed form {worst:e} m"
    );
}

#[test]
fn small_step_matches_closed_form_underdamped() {
    // ω_v = 2π 5, Kp = 40: ζ = 0.44 (overshoot); delay 10 ms = 10 substeps of 1 ms.
    let worst = step_case("valve_bandwidth_hz = 5\nposition_gain_per_s = 40\ntransport_delay_s = 0.01\nsim_step_s = 0.001");
    println!("largest deviation from the closed form {worst:e} m");
    assert!(
        worst < 1e-11,
        "largest deviation from the closed form {worst:e} m"
    );
}

#[test]
fn step_response_figures_default_params() {
    // Defaults: 40 Hz valve, Kp 40 1/s, 2 ms delay: overdamped pair p1,2 = -125.66 ± 75.75
    // (-49.9 and -201.4 1/s). The sim's 10/90/98 % crossing times must match the closed form's
    // to one substep.
    let p = Platform::default_ifv();
    let mut rig = SimRig::new(&p).unwrap();
    rig.force_engaged();
    let prm = *rig.params();
    let a = 1e-3;
    rig.send(&Setpoint::hold(Vector6::repeat(a))).unwrap();
    let h = prm.sim_step_s;
    let (mut t10, mut t90, mut t98, mut peak) = (None, None, None, 0.0f64);
    for k in 1..=2000 {
        let x = rig.poll(h).unwrap().displacement[0] / a;
        let t = k as f64 * h;
        peak = peak.max(x);
        if x >= 0.1 && t10.is_none() {
            t10 = Some(t);
        }
        if x >= 0.9 && t90.is_none() {
            t90 = Some(t);
        }
        if x >= 0.98 && t98.is_none() {
            t98 = Some(t);
        }
    }
    let (t10, t90, t98) = (t10.unwrap(), t90.unwrap(), t98.unwrap());
    // The same figures from the closed form, found by bisection.
    let w = prm.omega_v();
    let find = |level: f64| {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            if analytic_step(w, 40.0, 0.002, m) < level {
                lo = m
            } else {
                hi = m
            }
        }
        hi
    };
    println!(
        "default step: t10 {t10:.4} s, t90 {t90:.4} s, rise {:.4} s, 2% settle {t98:.4} s, peak {peak:.6}; closed form t10 {:.4} t90 {:.4} t98 {:.4}",
        t90 - t10,
        find(0.1),
        find(0.9),
        find(0.98)
    );
    for (sim, level) in [(t10, 0.1), (t90, 0.9), (t98, 0.98)] {
        assert!(
            (sim - find(level)).abs() <= h + 1e-9,
            "{level}: sim {sim} vs closed form {}",
            find(level)
        );
    }
    assert!(peak <= 1.0 + 1e-9, "overdamped: no overshoot, got {peak}");
}

#[test]
fn velocity_feed_forward_removes_ramp_lag() {
    // Ramp r = c t. Without feed-forward the steady lag is c T + c/Kp (type-1 loop); with the
    // exact feed-forward F = sR the error transfer is s²/D(s), so the lag is only the delay c T.
    let p = platform_with("position_gain_per_s = 20\ntransport_delay_s = 0.002");
    let c = 0.05;
    let dt = 0.001;
    for ff in [false, true] {
        let mut rig = SimRig::new(&p).unwrap();
        rig.force_engaged();
        let mut x = 0.0;
        for k in 0..1000 {
            let t = k as f64 * dt;
            let sp = Setpoint {
                displacement: Vector6::repeat(c * t),
                velocity: Vector6::repeat(if ff { c } else { 0.0 }),
            };
            rig.send(&sp).unwrap();
            x = rig.poll(dt).unwrap().displacement[0];
        }
        // At t = 1 s; the command staircase lags the ramp by dt/2 on average.
        let t = 1.0;
        let expected = c * (t - 0.002 - dt / 2.0) - if ff { 0.0 } else { c / 20.0 };
        assert!((x - expected).abs() < 3e-5, "ff={ff}: x {x} vs {expected}");
    }
}

#[test]
fn large_step_is_speed_limited() {
    let p = Platform::default_ifv();
    let mut rig = SimRig::new(&p).unwrap();
    rig.force_engaged();
    let target = Vector6::new(0.25, -0.25, 0.3, -0.3, 0.1, 0.0);
    rig.send(&Setpoint::hold(target)).unwrap();
    let dt = 0.001;
    let mut prev = rig.displacement();
    let mut fastest: f64 = 0.0;
    for _ in 0..1500 {
        let x = rig.poll(dt).unwrap().displacement;
        let speed = ((x - prev) / dt).amax();
        assert!(
            speed <= p.max_speed * (1.0 + 1e-9),
            "speed {speed} > {}",
            p.max_speed
        );
        fastest = fastest.max(speed);
        prev = x;
    }
    assert!(
        fastest > 0.999 * p.max_speed,
        "the large step should saturate, fastest {fastest}"
    );
    assert!(
        (rig.displacement() - target).amax() < 1e-4,
        "arrives: {:?}",
        rig.displacement()
    );
}

#[test]
fn engage_ramp_is_smooth_and_reaches_neutral() {
    let p = platform_with("engage_time_s = 1.5");
    let mut rig = SimRig::new(&p).unwrap();
    assert_eq!(rig.state(), RigState::Parked);
    assert!((rig.displacement() - Vector6::repeat(p.stroke_min)).amax() < 1e-12);
    rig.engage().unwrap();
    let dt = 0.005;
    let (mut xs, mut engaged_at) = (vec![rig.displacement()[0]], None);
    for k in 1..=500 {
        rig.send(&Setpoint::NEUTRAL).unwrap();
        let fb = rig.poll(dt).unwrap();
        xs.push(fb.displacement[0]);
        if fb.state == RigState::Engaged && engaged_at.is_none() {
            engaged_at = Some(k as f64 * dt);
        }
    }
    let t_e = engaged_at.expect("engaged");
    assert!((1.5..1.8).contains(&t_e), "engaged at {t_e} s");
    assert!(rig.displacement().amax() < 1e-4);
    // Quintic ramp over D = 0.33 m in 1.5 s: peak speed 1.875 D/T = 0.4125 m/s, peak
    // acceleration 5.774 D/T² = 0.847 m/s². The servo follows with a small lag.
    let d = -p.stroke_min;
    let (mut vmax, mut amax) = (0.0f64, 0.0f64);
    for k in 1..xs.len() {
        let v = (xs[k] - xs[k - 1]) / dt;
        assert!(
            v >= -1e-3,
            "monotonic rise up to the servo's settling: {v} m/s at step {k}"
        );
        vmax = vmax.max(v);
        if k >= 2 {
            amax = amax.max(((xs[k] - 2.0 * xs[k - 1] + xs[k - 2]) / (dt * dt)).abs());
        }
    }
    // The feed-forward zero (s + Kp) lets the servo overshoot neutral slightly at the ramp's end.
    let overshoot = xs.iter().cloned().fold(f64::MIN, f64::max);
    println!("engage: peak speed {vmax:.4} m/s, peak accel {amax:.4} m/s^2, overshoot {overshoot:.2e} m, engaged at {t_e} s");
    assert!(overshoot < 2e-4, "overshoot of neutral {overshoot} m");
    let v_ramp = RAMP_PEAK_SPEED * d / 1.5;
    let a_ramp = RAMP_PEAK_ACCEL * d / (1.5 * 1.5);
    assert!(
        vmax <= v_ramp * 1.01 && vmax >= v_ramp * 0.97,
        "peak speed {vmax} vs ramp {v_ramp}"
    );
    assert!(
        amax <= a_ramp * 1.3,
        "peak acceleration {amax} vs ramp {a_ramp}"
    );
}

#[test]
fn park_fault_and_reset_cycle() {
    let p = platform_with("engage_time_s = 1.0\npark_displacement = -0.3");
    let mut rig = SimRig::new(&p).unwrap();
    rig.force_engaged();
    rig.send(&Setpoint::hold(Vector6::repeat(0.1))).unwrap();
    rig.poll(0.5).unwrap();
    // Out-of-range command: typed error, CMD_RANGE_ERR latched, ramp to park.
    let bad = Setpoint::hold(Vector6::new(0.0, 0.5, 0.0, 0.0, 0.0, 0.0));
    match rig.send(&bad) {
        Err(RigError::CommandRange {
            leg: 2, value, max, ..
        }) => {
            assert_eq!(value, 0.5);
            assert_eq!(max, p.stroke_max);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(rig.state(), RigState::Fault);
    assert!(rig.faults().contains(Faults::CMD_RANGE_ERR));
    assert!(rig.engage().is_err());
    rig.poll(3.0).unwrap();
    assert!((rig.displacement() - Vector6::repeat(-0.3)).amax() < 1e-3);
    rig.reset().unwrap();
    assert_eq!(rig.state(), RigState::Parked);
    assert!(rig.faults().is_empty());
    // Engage, then park back.
    rig.engage().unwrap();
    rig.poll(1.5).unwrap();
    assert_eq!(rig.state(), RigState::Engaged);
    rig.park().unwrap();
    assert_eq!(rig.state(), RigState::Parking);
    rig.poll(2.0).unwrap();
    assert_eq!(rig.state(), RigState::Parked);
    assert!(rig.reset().is_err());
    // NaN setpoint: typed error, no fault.
    let nan = Setpoint::hold(Vector6::repeat(f64::NAN));
    assert!(matches!(
        rig.send(&nan),
        Err(RigError::NonFiniteSetpoint { leg: 1, .. })
    ));
    assert_eq!(rig.state(), RigState::Parked);
    assert!(matches!(rig.poll(-1.0), Err(RigError::BadTimeStep { .. })));
    assert!(matches!(
        rig.poll(f64::NAN),
        Err(RigError::BadTimeStep { .. })
    ));
}

#[test]
fn pose_from_forward_kinematics() {
    let p = Platform::default_ifv();
    let mut rig = SimRig::new(&p).unwrap();
    rig.force_engaged();
    let pose = washout_kinematics::Pose {
        x: 0.05,
        y: -0.03,
        z: 0.04,
        roll: 0.05,
        pitch: -0.04,
        yaw: 0.02,
    };
    rig.send(&Setpoint::hold(p.displacements(&pose))).unwrap();
    let fb = rig.poll(2.0).unwrap();
    let got = fb.pose.expect("fk converged");
    assert!(
        (got.to_vector() - pose.to_vector()).amax() < 1e-6,
        "{got:?}"
    );
    // Parked: the pose is the heave-down pose with every leg at stroke_min.
    let parked = SimRig::new(&p).unwrap().feedback().pose.unwrap();
    assert!((p.displacements(&parked) - Vector6::repeat(p.stroke_min)).amax() < 1e-9);
}

#[test]
fn hydraulics_table_is_validated() {
    let p = Platform::default_ifv();
    let d = HydraulicParams::from_platform(&p).unwrap();
    assert_eq!(d, HydraulicParams::defaults(&p));
    assert_eq!(d.park_displacement, p.stroke_min);
    let err = |s: &str| SimRig::new(&platform_with(s)).unwrap_err().to_string();
    let e = err("valve_bandwith_hz = 30");
    assert!(
        e.contains("hydraulics.valve_bandwith_hz") && e.contains("unknown key"),
        "{e}"
    );
    let e = err("valve_bandwidth_hz = -3");
    assert!(
        e.contains("hydraulics.valve_bandwidth_hz") && e.contains("-3") && e.contains("(0, 1000]"),
        "{e}"
    );
    let e = err("position_gain_per_s = \"fast\"");
    assert!(
        e.contains("position_gain_per_s") && e.contains("must be a number"),
        "{e}"
    );
    let e = err("transport_delay_s = 0.5");
    assert!(
        e.contains("transport_delay_s") && e.contains("0.5") && e.contains("0.1"),
        "{e}"
    );
    let e = err("park_displacement = 0.4");
    assert!(
        e.contains("park_displacement") && e.contains("0.4") && e.contains("0.33"),
        "{e}"
    );
    // 0.33 m in 0.5 s peaks at 1.2375 m/s > 0.6 m/s.
    let e = err("engage_time_s = 0.5");
    assert!(
        e.contains("engage_time_s") && e.contains("1.238") && e.contains("max_speed"),
        "{e}"
    );
    assert!(err("sim_step_s = 0").contains("sim_step_s"));
    // Integers are numbers.
    let ok = HydraulicParams::from_platform(&platform_with(
        "valve_bandwidth_hz = 25\nengage_time_s = 3",
    ))
    .unwrap();
    assert_eq!(ok.valve_bandwidth_hz, 25.0);
    assert_eq!(ok.engage_time_s, 3.0);
}
