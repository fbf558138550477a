//! The classical washout against analytic expectations: closed-form step and frequency responses
//! of the split, the translational chain and the rotational channel; the tilt limiter's rate and
//! acceleration bounds; sign conventions; derivative consistency; bumpless reset; config errors.

use std::f64::consts::PI;

use washout_cueing::classical::{ClassicalConfig, ClassicalWashout, TiltLimiter};
use washout_cueing::{
    CueInput, CueOutput, CueStatus, CueingAlgorithm, CueingConfig, CueingError, PlatformMotion,
    VehicleMotion,
};
use washout_kinematics::{Platform, Pose, Vector3, Vector6, G};

const DT: f64 = 0.01;
const DEG: f64 = PI / 180.0;

fn washout(cfg: &ClassicalConfig) -> ClassicalWashout {
    ClassicalWashout::new(cfg, &Platform::default_ifv(), DT).unwrap()
}

fn vehicle(a: [f64; 3], w: [f64; 3]) -> VehicleMotion {
    VehicleMotion::from_acceleration(Vector3::from(a), Vector3::from(w))
}

fn tick(cw: &mut ClassicalWashout, v: VehicleMotion) -> CueOutput {
    let out = cw
        .step(&CueInput {
            now: v,
            dt: DT,
            preview: &[],
        })
        .unwrap();
    assert_eq!(out.status, CueStatus::Nominal);
    out
}

/// Small deterministic generator (xorshift64*), uniform in [-1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Amplitude and phase of the sinusoid at `w` in `y` (samples at k DT, an integer number of
/// periods): `y ≈ amp sin(w t + phase)`.
fn fit(y: &[f64], t0: f64, w: f64) -> (f64, f64) {
    let n = y.len() as f64;
    let (mut s, mut c) = (0.0, 0.0);
    for (k, v) in y.iter().enumerate() {
        let t = t0 + k as f64 * DT;
        s += v * (w * t).sin();
        c += v * (w * t).cos();
    }
    let (s, c) = (2.0 * s / n, 2.0 * c / n);
    (s.hypot(c), c.atan2(s))
}

// ---------------------------------------------------------------- split filters

#[test]
fn first_order_split_step_matches_closed_form() {
    let mut cw = washout(&ClassicalConfig::default());
    let wc = 2.0 * PI * 0.5;
    for k in 0..500 {
        let t = k as f64 * DT;
        tick(&mut cw, vehicle([1.0, -2.0, 0.5], [0.0; 3]));
        let d = cw.diagnostics();
        // B = s/(s + wc): step response e^(-wc t); A = wc/(s + wc): 1 - e^(-wc t).
        let hp = (-wc * t).exp();
        for (i, amp) in [1.0, -2.0, 0.5].into_iter().enumerate() {
            assert!((d.a_hf[i] - amp * hp).abs() < 1e-12, "t {t} axis {i}");
            assert!(
                (d.a_lf[i] - amp * (1.0 - hp)).abs() < 1e-12,
                "t {t} axis {i}"
            );
        }
    }
}

#[test]
fn second_order_split_step_matches_closed_form() {
    let cfg = ClassicalConfig {
        split_order: 2,
        split_zeta: 1.0,
        ..Default::default()
    };
    let mut cw = washout(&cfg);
    let wc = 2.0 * PI * 0.5;
    for k in 0..500 {
        let t = k as f64 * DT;
        tick(&mut cw, vehicle([1.0, 0.0, 0.0], [0.0; 3]));
        let d = cw.diagnostics();
        // B = s^2/(s + wc)^2: step response (1 - wc t) e^(-wc t).
        let hp = (1.0 - wc * t) * (-wc * t).exp();
        assert!((d.a_hf.x - hp).abs() < 1e-12, "t {t}: {} vs {hp}", d.a_hf.x);
        assert!((d.a_lf.x - (1.0 - hp)).abs() < 1e-12);
    }
}

#[test]
fn split_parts_add_up_to_the_input_for_random_inputs() {
    for order in [1, 2] {
        let cfg = ClassicalConfig {
            split_order: order,
            split_zeta: 0.7,
            ..Default::default()
        };
        let mut cw = washout(&cfg);
        let mut rng = Rng(7);
        for _ in 0..3000 {
            let a = [5.0 * rng.next(), 5.0 * rng.next(), 5.0 * rng.next()];
            tick(&mut cw, vehicle(a, [0.0; 3]));
            let d = cw.diagnostics();
            for (i, ai) in a.iter().enumerate() {
                assert!((d.a_lf[i] + d.a_hf[i] - ai).abs() < 1e-12);
                assert!((d.accel[i] - ai).abs() < 1e-12);
            }
        }
    }
}

/// Drive the split with a sinusoid and fit amplitude and phase. The exact ZOH discretisation of
/// `A = wc/(s + wc)` is `A_d(z) = (1 - p)/(z - p)`, `p = e^(-wc dt)` (hand-derived), and
/// `B_d = 1 - A_d`; both are close to the continuous `A(jw)`, `B(jw)` (at the crossover
/// `|A| = |B| = 1/sqrt 2`, phases -45 and +45 degrees), up to the half-tick hold delay.
#[test]
fn first_order_split_frequency_response() {
    let wc = 2.0 * PI * 0.5;
    let p = (-wc * DT).exp();
    for f_hz in [0.1, 0.5, 2.0] {
        let w = 2.0 * PI * f_hz;
        let mut cw = washout(&ClassicalConfig::default());
        let period = (1.0 / (f_hz * DT)).round() as usize;
        let settle = 10 * period.max(200);
        let (mut lf, mut hf) = (Vec::new(), Vec::new());
        for k in 0..settle + 4 * period {
            let t = k as f64 * DT;
            tick(&mut cw, vehicle([(w * t).sin(), 0.0, 0.0], [0.0; 3]));
            if k >= settle {
                lf.push(cw.diagnostics().a_lf.x);
                hf.push(cw.diagnostics().a_hf.x);
            }
        }
        let t0 = settle as f64 * DT;
        let (amp_a, ph_a) = fit(&lf, t0, w);
        let (amp_b, ph_b) = fit(&hf, t0, w);
        // Discrete expectation.
        let z = num_complex(w * DT);
        let ad = div(((1.0 - p), 0.0), (z.0 - p, z.1));
        let bd = (1.0 - ad.0, -ad.1);
        assert!((amp_a - ad.0.hypot(ad.1)).abs() < 1e-9, "f {f_hz}");
        assert!((ph_a - ad.1.atan2(ad.0)).abs() < 1e-9, "f {f_hz}");
        assert!((amp_b - bd.0.hypot(bd.1)).abs() < 1e-9, "f {f_hz}");
        assert!((ph_b - bd.1.atan2(bd.0)).abs() < 1e-9, "f {f_hz}");
        // Continuous expectation: |A| = wc / sqrt(w^2 + wc^2), arg A = -atan(w/wc).
        let amp_a_c = wc / (w * w + wc * wc).sqrt();
        assert!(
            (amp_a - amp_a_c).abs() < 2e-3,
            "f {f_hz}: |A| {amp_a} vs {amp_a_c}"
        );
        let hold = 0.5 * w * DT; // phase lag of the zero-order hold
        let ph_a_c = -(w / wc).atan();
        assert!((ph_a - (ph_a_c - hold)).abs() < 2e-3, "f {f_hz}");
        // B = 1 - A, with the hold's half-tick delay on A: B_ref = 1 - A(jw) e^(-jw dt/2).
        let a_del = (
            amp_a_c * (ph_a_c - hold).cos(),
            amp_a_c * (ph_a_c - hold).sin(),
        );
        let b_ref = (1.0 - a_del.0, -a_del.1);
        let amp_b_c = b_ref.0.hypot(b_ref.1);
        assert!(
            (amp_b - amp_b_c).abs() < 2e-3,
            "f {f_hz}: |B| {amp_b} vs {amp_b_c}"
        );
        assert!((ph_b - b_ref.1.atan2(b_ref.0)).abs() < 1e-2, "f {f_hz}");
        // Without the hold correction B is the continuous w/sqrt(w^2 + wc^2), to within the
        // hold's effect |A| w dt/2 <= w dt/2 (B_d = 1 - A_d, and A_d lags A by half a tick).
        let amp_b_cont = w / (w * w + wc * wc).sqrt();
        let tol = hold + 1e-3;
        assert!(
            (amp_b - amp_b_cont).abs() < tol,
            "f {f_hz}: |B| {amp_b} vs {amp_b_cont}"
        );
        if f_hz == 0.5 {
            let r = std::f64::consts::FRAC_1_SQRT_2;
            assert!((amp_a - r).abs() < 1e-3 && (amp_b - r).abs() < tol);
        }
    }
}

fn num_complex(theta: f64) -> (f64, f64) {
    (theta.cos(), theta.sin())
}

fn div(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}

// ---------------------------------------------------------------- translational chain

/// With the first-order high-pass in front, `X(s) = k / ((s + wc)(s + p)^2) * 1` for a unit step
/// (p = -lambda), whose inverse transform is
/// `k [ (e^(-wc t) - e^(-p t)) / (p - wc)^2 + t e^(-p t) / (wc - p) ]`; it returns to neutral.
#[test]
fn translation_step_matches_closed_form_and_returns_to_neutral() {
    let (k, lambda) = (0.8, -2.0);
    let cfg = ClassicalConfig {
        translation_gain: [k, k, k],
        lambda: [lambda; 3],
        ..Default::default()
    };
    let mut cw = washout(&cfg);
    let wc = PI;
    let p = -lambda;
    let mut peak: f64 = 0.0;
    for step in 0..2500 {
        let t = step as f64 * DT;
        let out = tick(&mut cw, vehicle([0.0, 0.0, 1.0], [0.0; 3]));
        let x = k
            * (((-wc * t).exp() - (-p * t).exp()) / (p - wc).powi(2)
                + t * (-p * t).exp() / (wc - p));
        assert!(
            (out.command.pose.z - x).abs() < 1e-12,
            "t {t}: {} vs {x}",
            out.command.pose.z
        );
        peak = peak.max(out.command.pose.z);
        if t >= 20.0 {
            assert!(
                out.command.pose.z.abs() < 1e-3,
                "t {t}: {} not back",
                out.command.pose.z
            );
        }
        // Heave has no tilt, and nothing leaks into the other axes.
        let pose = out.command.pose;
        assert_eq!([pose.x, pose.y, pose.roll, pose.pitch, pose.yaw], [0.0; 5]);
    }
    assert!(peak > 0.01, "a real onset cue, peak {peak}");
}

#[test]
fn sustained_forward_and_lateral_steps_return_to_neutral() {
    let mut cw = washout(&ClassicalConfig::default());
    let mut out = tick(&mut cw, vehicle([1.0, 1.0, 0.0], [0.0; 3]));
    for _ in 0..2000 {
        out = tick(&mut cw, vehicle([1.0, 1.0, 0.0], [0.0; 3]));
    }
    let p = out.command.pose;
    assert!(p.x.abs() < 1e-3 && p.y.abs() < 1e-3, "{p:?}");
    assert!(out.command.velocity.fixed_rows::<3>(0).norm() < 1e-3);
}

#[test]
fn at_rest_input_gives_exactly_neutral() {
    let mut cw = washout(&ClassicalConfig::default());
    for _ in 0..100 {
        let out = tick(&mut cw, VehicleMotion::at_rest());
        assert_eq!(out.command, PlatformMotion::neutral());
    }
}

// ---------------------------------------------------------------- tilt coordination

/// Trapezoidal rate profile to a fixed angle `theta` at rate `r` and acceleration `a`:
/// `T = theta/r + r/a` (when `theta >= r^2/a`).
fn trapezoid_time(theta: f64, r: f64, a: f64) -> f64 {
    theta / r + r / a
}

#[test]
fn tilt_limiter_alone_reaches_target_in_trapezoid_time() {
    let (r, a) = (3.0 * DEG, 5.0 * DEG);
    for (accel, ref_time_rate_only) in [(1.0, 1.95), (3.0, 5.9)] {
        let theta = (accel / G).asin();
        // REFERENCES: 1 m/s^2 -> 5.85 deg in 1.95 s, 3 m/s^2 -> 17.8 deg in 5.9 s at 3 deg/s.
        assert!((theta / r - ref_time_rate_only).abs() < 0.05);
        let expect = trapezoid_time(theta, r, a);
        let mut lim = TiltLimiter::new(r, a, DT).unwrap();
        let mut reached = None;
        for k in 0..2000 {
            lim.step(theta);
            if reached.is_none() && (lim.angle() - theta).abs() < 1e-9 {
                reached = Some((k + 1) as f64 * DT);
            }
            assert!(lim.angle() <= theta + 1e-12, "overshoot");
        }
        let got = reached.expect("target reached");
        assert!(
            (got - expect).abs() <= 2.0 * DT,
            "{accel} m/s^2: {got} s vs {expect} s"
        );
    }
}

#[test]
fn sustained_forward_acceleration_tilts_nose_up_to_asin() {
    let mut cw = washout(&ClassicalConfig::default());
    let target = -(1.0 / G).asin(); // -5.85 deg
    let mut reached = None;
    for k in 0..1000 {
        let out = tick(&mut cw, vehicle([1.0, 0.0, 0.0], [0.0; 3]));
        let pitch = out.command.pose.pitch;
        assert!(
            pitch <= 0.0,
            "forward acceleration must pitch the nose up (negative)"
        );
        assert!(pitch >= target - 1e-12, "no overshoot beyond asin(a/G)");
        if reached.is_none() && (pitch - target).abs() < 0.01 * DEG {
            reached = Some(k as f64 * DT);
        }
    }
    // The target itself rises with the 0.5 Hz low-pass, which stays ahead of the limited tilt:
    // expect the trapezoid time 5.85/3 + 3/5 = 2.55 s, less the last 0.01 deg of braking
    // (sqrt(2 * 0.01 / 5) = 0.06 s), plus a little lag.
    let t = reached.expect("tilt reaches asin(a/G)");
    let trap = trapezoid_time((1.0 / G).asin(), 3.0 * DEG, 5.0 * DEG);
    assert!(
        t >= trap - 0.1 && t < trap + 0.3,
        "reached at {t} s, trapezoid {trap} s"
    );
}

#[test]
fn sustained_leftward_acceleration_rolls_positive() {
    let mut cw = washout(&ClassicalConfig::default());
    let mut out = tick(&mut cw, vehicle([0.0, 2.0, 0.0], [0.0; 3]));
    for _ in 0..1500 {
        out = tick(&mut cw, vehicle([0.0, 2.0, 0.0], [0.0; 3]));
        assert!(out.command.pose.roll >= 0.0);
    }
    assert!((out.command.pose.roll - (2.0 / G).asin()).abs() < 1e-9);
    assert!(out.command.pose.pitch.abs() < 1e-15);
}

#[test]
fn tilt_is_clamped_to_platform_limits_and_max_tilt() {
    // asin(8/G) = 54.7 deg: beyond the default platform's +-22 deg pitch limit.
    let mut cw = washout(&ClassicalConfig::default());
    let mut out = tick(&mut cw, vehicle([8.0, -8.0, 0.0], [0.0; 3]));
    for _ in 0..2000 {
        out = tick(&mut cw, vehicle([8.0, -8.0, 0.0], [0.0; 3]));
    }
    assert!((out.command.pose.pitch + 22.0 * DEG).abs() < 1e-9);
    assert!((out.command.pose.roll + 22.0 * DEG).abs() < 1e-9);
    let cfg = ClassicalConfig {
        max_tilt_deg: Some(10.0),
        ..Default::default()
    };
    let mut cw = washout(&cfg);
    for _ in 0..1000 {
        out = tick(&mut cw, vehicle([8.0, 0.5, 0.0], [0.0; 3]));
    }
    assert!((out.command.pose.pitch + 10.0 * DEG).abs() < 1e-9);
    assert!((out.command.pose.roll - (0.5 / G).asin()).abs() < 1e-9);
}

/// Steps, ramps, sinusoids and random holds: the tilt rate (finite difference of the commanded
/// pitch and roll, no rotational input) never exceeds 3 deg/s, the tilt acceleration never
/// exceeds 5 deg/s^2.
#[test]
fn tilt_rate_and_acceleration_never_exceed_limits() {
    let (rmax, amax) = (3.0 * DEG, 5.0 * DEG);
    let mut rng = Rng(12345);
    let mut inputs: Vec<[f64; 2]> = Vec::new();
    for k in 0..1500 {
        inputs.push(if k < 300 { [4.0, -4.0] } else { [-4.0, 4.0] }); // steps
    }
    for k in 0..1500 {
        let t = k as f64 * DT;
        inputs.push([0.01 * k as f64 - 5.0, 3.0 * (0.7 * t).sin()]); // ramp, sine
    }
    let (mut ax, mut ay, mut hold) = (0.0, 0.0, 0);
    for _ in 0..20000 {
        if hold == 0 {
            ax = 6.0 * rng.next();
            ay = 6.0 * rng.next();
            hold = (1.0 + 100.0 * (rng.next() + 1.0)) as usize;
        }
        hold -= 1;
        inputs.push([ax, ay]);
    }
    let mut cw = washout(&ClassicalConfig::default());
    let mut prev: Option<CueOutput> = None;
    let mut seen_max: f64 = 0.0;
    for a in inputs {
        let out = tick(&mut cw, vehicle([a[0], a[1], 0.0], [0.0; 3]));
        let c = &out.command;
        assert!(c.velocity[3].abs() <= rmax && c.velocity[4].abs() <= rmax);
        assert!(c.acceleration[3].abs() <= amax * (1.0 + 1e-12));
        assert!(c.acceleration[4].abs() <= amax * (1.0 + 1e-12));
        if let Some(p) = prev {
            for (now, before) in [
                (c.pose.roll, p.command.pose.roll),
                (c.pose.pitch, p.command.pose.pitch),
            ] {
                let rate = (now - before) / DT;
                assert!(rate.abs() <= rmax + 1e-12, "tilt rate {} deg/s", rate / DEG);
                seen_max = seen_max.max(rate.abs());
            }
            for j in 3..5 {
                let acc = (c.velocity[j] - p.command.velocity[j]) / DT;
                assert!(
                    acc.abs() <= amax * (1.0 + 1e-9),
                    "tilt accel {} deg/s^2",
                    acc / DEG
                );
            }
        }
        prev = Some(out);
    }
    assert!(
        seen_max > 0.99 * rmax,
        "the limit is actually reached: {}",
        seen_max / DEG
    );
}

// ---------------------------------------------------------------- rotational channel

/// With wn = 1, zeta = 1 the channel is `k s/(s + 1)^2`: a rate step w gives the angle
/// `k w t e^-t` (positive onset, peak k w / e at t = 1 s, then back to zero).
#[test]
fn yaw_rate_step_gives_positive_onset_that_washes_out() {
    let mut cw = washout(&ClassicalConfig::default());
    let (k, w) = (0.6, 0.2);
    for step in 0..3000 {
        let t = step as f64 * DT;
        let out = tick(&mut cw, vehicle([0.0; 3], [0.0, 0.0, w]));
        let expect = k * w * t * (-t).exp();
        assert!((out.command.pose.yaw - expect).abs() < 1e-12, "t {t}");
        assert!(out.command.pose.yaw >= 0.0);
        if (t - 1.0).abs() < 1e-9 {
            assert!((out.command.pose.yaw - k * w / std::f64::consts::E).abs() < 1e-12);
        }
    }
    let out = tick(&mut cw, vehicle([0.0; 3], [0.0, 0.0, w]));
    assert!(out.command.pose.yaw.abs() < 1e-9);
}

#[test]
fn roll_and_pitch_rates_add_to_tilt_with_vehicle_sign() {
    let mut cw = washout(&ClassicalConfig::default());
    for _ in 0..50 {
        let out = tick(&mut cw, vehicle([0.0; 3], [0.1, -0.1, 0.0]));
        let d = cw.diagnostics();
        assert!(out.command.pose.roll >= 0.0 && out.command.pose.pitch <= 0.0);
        assert!((out.command.pose.roll - d.tilt[0].angle - d.rotation_angle.x).abs() < 1e-15);
    }
}

// ---------------------------------------------------------------- consistency

/// Smooth inputs in all six channels: the commanded velocity and acceleration are the
/// derivatives of the commanded pose, to discretisation accuracy.
///
/// The command is the continuous design sampled at the start of each tick with the tick's input
/// held. Where the design has a direct feed-through of the input, the sampled value jumps when the
/// input changes, by the feed-through gain times the input change (known from the transfer
/// functions' high-frequency gains): the rotational rate by `k_r Δw` (`HP(∞) = 1`), the
/// translational acceleration by `k_t Δa` (`B(∞) = 1`). With these jumps removed, the trapezoid of
/// the sampled derivative matches the increment to O(dt^3) per tick; the tilt part is piecewise
/// quadratic and matches exactly, its acceleration piecewise constant (checked one-sided).
#[test]
fn velocity_and_acceleration_are_derivatives_of_the_pose() {
    let cfg = ClassicalConfig::default();
    let mut cw = washout(&cfg);
    let input = |t: f64| {
        vehicle(
            [
                2.0 * (0.8 * t).sin(),
                1.5 * (1.1 * t).cos() - 1.5,
                1.0 * (2.0 * t).sin(),
            ],
            // Rates small enough that the paper's rotational channels (gain 0.6) stay inside
            // the false-rotation band on most ticks beside tilts at their rate limit.
            [
                0.02 * (0.9 * t).sin(),
                0.01 * (1.3 * t).sin(),
                0.03 * (0.5 * t).sin(),
            ],
        )
    };
    let n = 3000;
    let vin: Vec<VehicleMotion> = (0..n).map(|k| input(k as f64 * DT)).collect();
    let mut guarded = vec![false; n];
    let outs: Vec<PlatformMotion> = vin
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let c = tick(&mut cw, *v).command;
            guarded[k] = cw.diagnostics().rotation_clamped.iter().any(|&g| g);
            c
        })
        .collect();
    // The tilts run at their rate limit beside the rotational channels, so the false-rotation
    // guard clamps a few ticks (its own test below), where the rate's slope is unknown ahead;
    // the derivatives are checked on the others (the design's, and the guard's catching up).
    let trimmed = guarded.iter().filter(|&&g| g).count();
    assert!(trimmed < n / 5, "{trimmed} clamped ticks");
    let (mut ev, mut ea) = ([0.0_f64; 6], [0.0_f64; 6]);
    for k in 0..n - 1 {
        if guarded[k] || guarded[k + 1] {
            continue;
        }
        let (o0, o1) = (&outs[k], &outs[k + 1]);
        let (p0, p1) = (o0.pose.to_vector(), o1.pose.to_vector());
        let da = vin[k + 1].specific_force - vin[k].specific_force;
        let dw = vin[k + 1].angular_velocity - vin[k].angular_velocity;
        for j in 0..6 {
            let (vel_jump, acc_jump) = if j < 3 {
                (0.0, cfg.translation_gain[j] * da[j])
            } else {
                (cfg.rotation_gain[j - 3] * dw[j - 3], 0.0)
            };
            let fd = (p1[j] - p0[j]) / DT;
            let trap = 0.5 * (o0.velocity[j] + o1.velocity[j] - vel_jump);
            ev[j] = ev[j].max((fd - trap).abs());
            let fda = (o1.velocity[j] - vel_jump - o0.velocity[j]) / DT;
            let expect = if j < 3 {
                0.5 * (o0.acceleration[j] + o1.acceleration[j] - acc_jump)
            } else {
                o0.acceleration[j]
            };
            ea[j] = ea[j].max((fda - expect).abs());
        }
    }
    // Bounds: trapezoid error dt^2/12 times the third derivative (a few units here); the
    // one-sided acceleration check of the rotation axes errs by dt/2 |jerk| (~0.2 rad/s^3).
    for j in 0..6 {
        assert!(
            ev[j] < 5e-5,
            "axis {j}: velocity vs finite difference {}",
            ev[j]
        );
        let bound = if j < 3 { 1e-3 } else { 5e-3 };
        assert!(
            ea[j] < bound,
            "axis {j}: acceleration vs finite difference {}",
            ea[j]
        );
    }
}

// ---------------------------------------------------------------- reset

#[test]
fn reset_is_bumpless() {
    let start = PlatformMotion {
        pose: Pose {
            x: 0.05,
            y: -0.03,
            z: 0.02,
            roll: 0.04,
            pitch: -0.06,
            yaw: 0.1,
        },
        // Roll rate 0.1 rad/s is beyond the 3 deg/s tilt limit: the excess goes to the
        // rotational channel. The body rates lie inside the false-rotation band of `v` (as the
        // MPC leaves them), roll and pitch combined: w_x = 0.1 + sin(0.06) 0.03 = 0.1018 (0.0518
        // beyond the vehicle's 0.05), w_y = cos(0.04) (-0.005) + sin(0.04) cos(0.06) 0.03 =
        // -0.0038, hypot(0.0518, 0.0038) = 0.0519 <= 3 deg/s = 0.0524.
        velocity: Vector6::new(0.1, -0.05, 0.02, 0.1, -0.005, 0.03),
        acceleration: Vector6::new(0.5, 0.0, -0.2, 0.0, 0.1, 0.0),
    };
    let v = vehicle([1.0, -0.5, 0.3], [0.05, 0.0, -0.1]);
    let mut cw = washout(&ClassicalConfig::default());
    for _ in 0..123 {
        tick(&mut cw, vehicle([3.0, 3.0, 3.0], [0.3; 3])); // some unrelated history
    }
    cw.reset(&start, &v).unwrap();
    let first = tick(&mut cw, v).command;
    let p0 = start.pose.to_vector();
    let p1 = first.pose.to_vector();
    for j in 0..6 {
        assert!(
            (p1[j] - p0[j]).abs() < 1e-12,
            "pose {j}: {} vs {}",
            p1[j],
            p0[j]
        );
        assert!(
            (first.velocity[j] - start.velocity[j]).abs() < 1e-12,
            "velocity {j}"
        );
    }
    let second = tick(&mut cw, v).command;
    let p2 = second.pose.to_vector();
    for j in 0..6 {
        // One tick of motion from the start: p + v dt + O(acc dt^2).
        let pred = p0[j] + start.velocity[j] * DT;
        assert!(
            (p2[j] - pred).abs() < 10.0 * DT * DT,
            "axis {j}: {} vs {pred}",
            p2[j]
        );
    }
    // Tilt rate stays within its limit after the reset.
    assert!(cw.diagnostics().tilt[0].rate.abs() <= 3.0 * DEG);
}

#[test]
fn reset_rejects_non_finite_state() {
    let mut cw = washout(&ClassicalConfig::default());
    let mut bad = PlatformMotion::neutral();
    bad.velocity[2] = f64::NAN;
    assert!(matches!(
        cw.reset(&bad, &VehicleMotion::at_rest()),
        Err(CueingError::BadStart(_))
    ));
    let bad_v = vehicle([f64::INFINITY, 0.0, 0.0], [0.0; 3]);
    assert!(matches!(
        cw.reset(&PlatformMotion::neutral(), &bad_v),
        Err(CueingError::NonFiniteInput(_))
    ));
}

// ---------------------------------------------------------------- step errors

#[test]
fn step_rejects_wrong_tick_and_non_finite_input() {
    let mut cw = washout(&ClassicalConfig::default());
    let err = cw
        .step(&CueInput {
            now: VehicleMotion::at_rest(),
            dt: 0.02,
            preview: &[],
        })
        .unwrap_err();
    assert_eq!(
        err,
        CueingError::TickMismatch {
            expected: DT,
            got: 0.02
        }
    );
    let nan = vehicle([0.0, f64::NAN, 0.0], [0.0; 3]);
    let err = cw
        .step(&CueInput {
            now: nan,
            dt: DT,
            preview: &[],
        })
        .unwrap_err();
    assert!(matches!(err, CueingError::NonFiniteInput(_)));
    assert_eq!(cw.name(), "classical");
    assert_eq!(cw.dt(), DT);
}

// ---------------------------------------------------------------- config

#[test]
fn defaults_parse_from_empty_toml() {
    let cfg = CueingConfig::from_toml_str_alone("", "empty").unwrap();
    assert_eq!(cfg.classical, ClassicalConfig::default());
    let cfg = CueingConfig::from_toml_str_alone("[classical]\n", "empty table").unwrap();
    let c = cfg.classical;
    assert_eq!(c.split_hz, 0.5);
    assert_eq!(c.tilt_rate_limit_deg_s, 3.0);
    assert_eq!(c.translation_gain, [0.6, 0.6, 0.5]);
    assert_eq!(c.lambda, [-PI; 3]);
    c.validate().unwrap();
    // Round trip through TOML.
    let text = toml::to_string(&c).unwrap();
    let back: ClassicalConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, c);
}

#[test]
fn partial_toml_keeps_other_defaults() {
    let cfg = CueingConfig::from_toml_str_alone(
        "[classical]\nsplit_hz = 0.3\nlambda = [-1.0, -2.0, -3.0]\nmax_tilt_deg = 15.0\n",
        "partial",
    )
    .unwrap()
    .classical;
    assert_eq!(cfg.split_hz, 0.3);
    assert_eq!(cfg.lambda, [-1.0, -2.0, -3.0]);
    assert_eq!(cfg.max_tilt_deg, Some(15.0));
    assert_eq!(cfg.tilt_accel_limit_deg_s2, 5.0);
}

#[test]
fn unknown_key_is_rejected() {
    let err = CueingConfig::from_toml_str("[classical]\nsplit_hertz = 0.5\n", "typo").unwrap_err();
    match err {
        CueingError::Parse { message, .. } => assert!(message.contains("split_hertz"), "{message}"),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

fn config_error(cfg: ClassicalConfig) -> (String, String) {
    match ClassicalWashout::new(&cfg, &Platform::default_ifv(), DT) {
        Err(CueingError::Config { field, value, .. }) => (field, value),
        Err(other) => panic!("expected a config error, got {other:?}"),
        Ok(_) => panic!("expected a config error for {cfg:?}"),
    }
}

#[test]
fn bad_values_are_rejected_with_field_named() {
    type Edit = fn(&mut ClassicalConfig);
    let cases: [(Edit, &str); 16] = [
        (|c| c.split_hz = f64::NAN, "classical.split_hz"),
        (|c| c.split_hz = 0.0, "classical.split_hz"),
        (|c| c.split_hz = 60.0, "classical.split_hz"), // above Nyquist
        (|c| c.split_order = 3, "classical.split_order"),
        (|c| c.split_zeta = -1.0, "classical.split_zeta"),
        (|c| c.lambda = [-1.0, 0.0, -1.0], "classical.lambda[1]"),
        (|c| c.lambda = [-1.0, -1.0, 0.5], "classical.lambda[2]"),
        (|c| c.lambda = [f64::NAN, -1.0, -1.0], "classical.lambda[0]"),
        (
            |c| c.translation_gain = [0.6, -0.1, 0.5],
            "classical.translation_gain[1]",
        ),
        (|c| c.tilt_gain = f64::INFINITY, "classical.tilt_gain"),
        (
            |c| c.tilt_rate_limit_deg_s = 0.0,
            "classical.tilt_rate_limit_deg_s",
        ),
        (
            |c| c.tilt_accel_limit_deg_s2 = -5.0,
            "classical.tilt_accel_limit_deg_s2",
        ),
        (|c| c.max_tilt_deg = Some(95.0), "classical.max_tilt_deg"),
        (
            |c| c.rotation_gain = [0.6, 0.6, f64::NAN],
            "classical.rotation_gain[2]",
        ),
        (
            |c| c.rotation_hp_wn = [0.0, 1.0, 1.0],
            "classical.rotation_hp_wn[0]",
        ),
        (
            |c| c.rotation_hp_zeta = [1.0, 0.0, 1.0],
            "classical.rotation_hp_zeta[1]",
        ),
    ];
    for (edit, field) in cases {
        let mut cfg = ClassicalConfig::default();
        edit(&mut cfg);
        let (got, value) = config_error(cfg);
        assert_eq!(got, field);
        assert!(!value.is_empty());
    }
    // NaN straight from a TOML file.
    let cfg = CueingConfig::from_toml_str("[classical]\nsplit_hz = nan\n", "nan").unwrap();
    assert_eq!(config_error(cfg.classical).0, "classical.split_hz");
    // A bad tick length.
    match ClassicalWashout::new(&ClassicalConfig::default(), &Platform::default_ifv(), 0.0) {
        Err(CueingError::Config { field, .. }) => assert_eq!(field, "classical.dt"),
        other => panic!("expected a dt error, got {:?}", other.err()),
    }
}

#[test]
fn built_through_the_common_interface() {
    let mut algo = washout_cueing::build(
        washout_cueing::Mode::Classical,
        &CueingConfig::default(),
        &Platform::default_ifv(),
        DT,
    )
    .unwrap();
    assert_eq!(algo.name(), "classical");
    let out = algo
        .step(&CueInput {
            now: vehicle([1.0, 0.0, 0.0], [0.0; 3]),
            dt: DT,
            preview: &[],
        })
        .unwrap();
    assert_eq!(out.status, CueStatus::Nominal);
    assert!(out.command.acceleration[0] > 0.0, "forward onset cue");
}

#[test]
fn the_whole_config_is_validated_whichever_mode_runs() {
    // The defect: `run --mode mpc` accepted a broken `[classical]` table and `--mode classical`
    // NaN MPC weights. `CueingConfig::load_str` checks every table and names the file.
    let default = include_str!("../../../problems/configs/default.toml");
    CueingConfig::load_str(default, "default.toml").unwrap();
    for (text, needles) in [
        (
            "[classical]\nsplit_zeta = -1.0\n",
            &["cfg.toml", "classical.split_zeta", "-1", "positive"][..],
        ),
        (
            "[classical]\ntilt_rate_limit_deg_s = nan\n",
            &["cfg.toml", "classical.tilt_rate_limit_deg_s", "NaN"][..],
        ),
        (
            "[classical]\ntilt_gain = 1e300\n",
            &["cfg.toml", "classical.tilt_gain` = 1e300", "at most 2"][..],
        ),
        (
            "[classical]\ntilt_gain = 2.5\n",
            &["classical.tilt_gain` = 2.5", "at most 2"][..],
        ),
        (
            "[mpc.weights]\nperceived_f = [1.0, nan, 1.0]\n",
            &["cfg.toml", "mpc.weights"][..],
        ),
        (
            "[mpc]\nhorizon_s = -2.0\n",
            &["cfg.toml", "mpc.horizon_s"][..],
        ),
    ] {
        let cfg = CueingConfig::from_toml_str(text, "cfg.toml").unwrap();
        assert!(cfg.validate().is_err(), "{text}");
        let e = CueingConfig::load_str(text, "cfg.toml").unwrap_err();
        let msg = e.to_string();
        for n in needles {
            assert!(msg.contains(n), "`{n}` missing from: {msg}");
        }
        assert!(msg.len() < 200, "compact: {msg}");
    }
    // Just inside the new bound.
    CueingConfig::load_str("[classical]\ntilt_gain = 2.0\n", "ok.toml").unwrap();
}

/// After a bumpless switch from a platform that yaws and is pitched (as the MPC leaves it),
/// the classical tilt at its rate limit must keep the *body* rates within the tilt-rate
/// threshold, roll and pitch combined: `w_x = roll' - sin(pitch) yaw'` (hand-worked,
/// [`Pose::body_rate_matrix`]). Without the coupling taken off the limit, roll' = 3 deg/s with
/// pitch 4 deg and yaw' = -1 deg/s gives w_x = 3.07 deg/s.
#[test]
fn tilt_at_its_limit_keeps_body_rates_within_the_threshold_while_yawing() {
    let cfg = CueingConfig::baseline().classical;
    let limit = cfg.tilt_rate_limit_deg_s * DEG;
    let mut cw = washout(&cfg);
    let state = PlatformMotion {
        pose: Pose {
            pitch: -4.0 * DEG,
            yaw: 3.0 * DEG,
            ..Pose::default()
        },
        velocity: Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, -DEG),
        acceleration: Vector6::zeros(),
    };
    // Sustained leftward and forward acceleration: both tilts run at their combined limit.
    let v = vehicle([1.5, 2.0, 0.0], [0.0; 3]);
    cw.reset(&state, &vehicle([1.5, 0.0, 0.0], [0.0; 3]))
        .unwrap();
    let (mut worst, mut roll_rate_max) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let c = tick(&mut cw, v).command;
        let m = c.pose.body_rate_matrix();
        let w = m * Vector3::new(c.velocity[3], c.velocity[4], c.velocity[5]);
        worst = worst.max(w.x.hypot(w.y));
        roll_rate_max = roll_rate_max.max(c.velocity[3].hypot(c.velocity[4]));
    }
    assert!(
        worst <= limit * (1.0 + 1e-9),
        "body rate {} deg/s over the limit {} deg/s",
        worst / DEG,
        limit / DEG
    );
    // The tilt still runs close to its limit (the coupling is small).
    assert!(
        roll_rate_max > 0.95 * limit,
        "combined tilt rate {}",
        roll_rate_max / DEG
    );
}

/// A switch can leave a tilt rate beyond the classical limit (here pitch' = -3.05 deg/s while
/// the vehicle does not pitch); the reset gives the excess to the rotational channel, whose
/// guard brings the body rate inside the false-rotation band at once (-3 deg/s: a step of
/// 0.05 deg/s at the switch) and keeps it there while the excess decays.
#[test]
fn a_reset_beyond_the_tilt_limit_is_brought_inside_the_band_at_once() {
    let cfg = CueingConfig::baseline().classical;
    let limit = cfg.tilt_rate_limit_deg_s * DEG;
    let mut cw = washout(&cfg);
    let state = PlatformMotion {
        pose: Pose {
            pitch: 3.0 * DEG,
            ..Pose::default()
        },
        velocity: Vector6::new(0.0, 0.0, 0.0, 0.0, -3.05 * DEG, 0.0),
        acceleration: Vector6::zeros(),
    };
    // Accelerating forward, tilt target nose up (negative pitch): the tilt keeps going.
    let v = vehicle([2.5, 0.0, 0.0], [0.0; 3]);
    cw.reset(&state, &v).unwrap();
    let first = tick(&mut cw, v).command;
    let w1 = first.pose.body_rate_matrix()
        * Vector3::new(first.velocity[3], first.velocity[4], first.velocity[5]);
    assert!((w1.y + limit).abs() < 1e-12, "{} deg/s", w1.y / DEG);
    assert_eq!(first.pose.pitch, 3.0 * DEG, "the pose continues");
    for k in 1..300 {
        let c = tick(&mut cw, v).command;
        let w =
            c.pose.body_rate_matrix() * Vector3::new(c.velocity[3], c.velocity[4], c.velocity[5]);
        assert!(
            w.y.abs() <= limit * (1.0 + 1e-12),
            "tick {k}: body pitch rate {} deg/s",
            w.y / DEG
        );
    }
}

/// The rotational channel's return against a vehicle still turning (the defect found by the
/// property test in `mpc.rs`): a yaw channel `0.1 HP(s)/s` (the baseline otherwise) after the
/// vehicle's yaw rate steps from 1.2 to 0.2 rad/s would command the step's share at once,
/// `0.1 (0.2 - 1.2) = -0.1 rad/s` (hand-worked: the high-pass passes a step whole), 5.7 deg/s
/// against the turn. Guarded, the body yaw rate never leaves the false-rotation band
/// `[-3 deg/s, w + 3 deg/s]`, the pose integrates the commanded rate while guarded, and the yaw
/// angle still washes out to zero.
#[test]
fn the_rotational_return_stays_inside_the_false_rotation_band() {
    let mut cfg = CueingConfig::baseline().classical;
    cfg.rotation_gain[2] = 0.1;
    let limit = cfg.tilt_rate_limit_deg_s * DEG;
    let mut cw = washout(&cfg);
    let mut design = washout(&ClassicalConfig {
        tilt_rate_limit_deg_s: 1e3,
        ..cfg.clone()
    });
    let wz = |k: usize| if k < 1000 { 1.2 } else { 0.2 };
    let (mut worst, mut guarded, mut design_worst) = (0.0f64, 0, 0.0f64);
    let mut prev: Option<(PlatformMotion, PlatformMotion)> = None;
    for k in 0..6000 {
        let v = vehicle([0.0; 3], [0.0, 0.0, wz(k)]);
        let c = tick(&mut cw, v).command;
        let d = tick(&mut design, v).command;
        design_worst = design_worst.max(-d.velocity[5]);
        let w =
            c.pose.body_rate_matrix() * Vector3::new(c.velocity[3], c.velocity[4], c.velocity[5]);
        let excess = washout_perception::false_rotation_rate(&w.into(), &v.angular_velocity.into());
        worst = worst.max(excess);
        if let Some((p, pd)) = prev {
            if (p.velocity[5] - pd.velocity[5]).abs() > 1e-12 {
                guarded += 1;
                // Guarded, the angle integrates the rate it commanded and its slope.
                // (To 1e-8 rad: back on the design, the angle is the design's again.)
                assert!(
                    (c.pose.yaw - p.pose.yaw - (p.velocity[5] + 0.5 * p.acceleration[5] * DT) * DT)
                        .abs()
                        < 1e-8,
                    "tick {k}"
                );
            }
        }
        prev = Some((c, d));
    }
    let last = prev.unwrap().0.pose.yaw;
    assert!((design_worst - 0.1).abs() < 2e-3, "design {design_worst}");
    assert!(
        worst <= limit * (1.0 + 1e-12),
        "false rotation {} deg/s",
        worst / DEG
    );
    assert!(guarded > 10, "the guard engaged on {guarded} ticks");
    assert!(last.abs() < 1e-3, "washed out: {last}");
}

/// A combined surge and sway step (2 m/s² each, the vehicle not rotating): tilt coordination
/// tilts in roll and pitch at once. Each axis at its 3 deg/s limit would make 4.24 deg/s about
/// the diagonal (the per-axis design, measured below); the guard keeps the combined body rate,
/// the false rotation the canals feel, at the limit, and both tilts still reach their targets.
#[test]
fn a_diagonal_cue_tilts_within_the_combined_rate() {
    let mut cfg = CueingConfig::baseline().classical;
    cfg.tilt_gain = 1.0;
    let limit = cfg.tilt_rate_limit_deg_s * DEG;
    let mut cw = washout(&cfg);
    let (mut worst, mut per_axis) = (0.0f64, 0.0f64);
    let mut last = None;
    for _ in 0..3000 {
        let v = vehicle([2.0, 2.0, 0.0], [0.0; 3]);
        let c = tick(&mut cw, v).command;
        let w =
            c.pose.body_rate_matrix() * Vector3::new(c.velocity[3], c.velocity[4], c.velocity[5]);
        worst = worst.max(w.x.hypot(w.y));
        per_axis = per_axis.max(c.velocity[3].abs().max(c.velocity[4].abs()));
        last = Some(c);
    }
    assert!(
        worst <= limit * (1.0 + 1e-9),
        "combined tilt rate {} deg/s",
        worst / DEG
    );
    assert!(worst >= 0.95 * limit, "{}", worst / DEG);
    // Each axis alone then stays well below the per-axis limit.
    assert!(per_axis < 0.8 * limit, "per axis {} deg/s", per_axis / DEG);
    let c = last.unwrap();
    // With tilt gain 1 the low-frequency share of 2 m/s² tilts towards asin(a/g) ≈ 11.8 deg on
    // both axes (sway to roll with the opposite sign).
    assert!(
        c.pose.pitch.abs() > 5.0 * DEG && c.pose.roll.abs() > 5.0 * DEG,
        "{c:?}"
    );
}
