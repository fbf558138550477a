//! The clairvoyant lower bound against cases whose optimum is known by hand.
use nalgebra::{Vector3, Vector6};
use washout_cueing::bound::{solve_bound, BoundAxis, BoundError, BoundInput, BoundLimits};
use washout_kinematics::{Pose, G};
use washout_lti::TransferFunction;
use washout_perception::{cab::felt_in_cab, VestibularConfig};

const DT: f64 = 0.01;

fn limits(rate: f64) -> BoundLimits {
    BoundLimits {
        position: [-0.3, 0.3],
        tilt: [-0.4, 0.4],
        rate_limit: rate,
        accel_limit: None,
    }
}

fn telban_otolith() -> TransferFunction {
    VestibularConfig::default().params().unwrap().otolith_tf(0)
}

/// The RMSE of the greedy tilt ramp against a step `F` seen directly (identity otolith). The
/// tilt rate starts at 0 and may jump (no acceleration limit), the tilt is its exact integral
/// (trapezoid per tick), so the largest tilt at tick k is `s dt (k - 1/2)` for k >= 1: the
/// greedy ramp `θ_k = min(s dt (k - 1/2), F / g)` is pointwise the best any tilt with rate <= s
/// can do, and itself feasible, hence the optimum.
fn ramp_rmse(f: f64, slope: f64, n: usize) -> f64 {
    let sq: f64 = (0..n)
        .map(|k| {
            let reach = if k == 0 {
                0.0
            } else {
                slope * DT * (k as f64 - 0.5)
            };
            (f - G * reach).max(0.0).powi(2)
        })
        .sum();
    (sq / n as f64).sqrt()
}

#[test]
fn tilt_only_step_equals_the_greedy_ramp() {
    let n = 300;
    let f = 1.5; // needs 8.8° of tilt, reached at 3°/s after 2.9 s
    let reference = vec![f; n];
    let zero = vec![0.0; n];
    let rate = 3f64.to_radians();
    let mut lim = limits(rate);
    lim.position = [-1e-7, 1e-7]; // no room for translation
    for axis in [BoundAxis::X, BoundAxis::Y] {
        let input = BoundInput {
            dt: DT,
            reference: &reference,
            vehicle_rate: &zero,
            rest_until: 0,
            head_height: 0.0,
        };
        let sol = solve_bound(axis, &input, &lim, &TransferFunction::gain(1.0)).unwrap();
        let expected = ramp_rmse(f, rate, n);
        assert!(
            (sol.rmse - expected).abs() < 1e-4 * expected,
            "{axis:?}: bound {} vs greedy ramp {expected}",
            sol.rmse
        );
        // The tilt has the sign that makes the felt force positive.
        let last = *sol.tilt.last().unwrap();
        assert!(
            (axis.felt(0.0, 0.0, last, 0.0) - f).abs() < 1e-2,
            "{axis:?}: final tilt {last} rad"
        );
    }
}

#[test]
fn the_rate_band_follows_the_vehicle_rotation() {
    // The vehicle rolls at 2°/s: the platform may roll at 2 + 3 = 5°/s.
    let n = 300;
    let f = 1.5;
    let reference = vec![f; n];
    let vehicle = vec![2f64.to_radians(); n];
    let mut lim = limits(3f64.to_radians());
    lim.position = [-1e-7, 1e-7];
    let input = BoundInput {
        dt: DT,
        reference: &reference,
        vehicle_rate: &vehicle,
        rest_until: 0,
        head_height: 0.0,
    };
    let sol = solve_bound(BoundAxis::Y, &input, &lim, &TransferFunction::gain(1.0)).unwrap();
    let expected = ramp_rmse(f, 5f64.to_radians(), n);
    assert!(
        (sol.rmse - expected).abs() < 1e-4 * expected,
        "bound {} vs ramp at 5°/s {expected}",
        sol.rmse
    );
    // Against the vehicle's rotation only the threshold itself is free: 3°/s.
    let opposite = vec![-f; n];
    let input = BoundInput {
        reference: &opposite,
        ..input
    };
    let sol = solve_bound(BoundAxis::Y, &input, &lim, &TransferFunction::gain(1.0)).unwrap();
    let expected = ramp_rmse(f, 3f64.to_radians(), n);
    assert!(
        (sol.rmse - expected).abs() < 1e-4 * expected,
        "bound {} vs ramp at 3°/s {expected}",
        sol.rmse
    );
}

/// Accelerations of a motion that starts and ends at rest and stays within ±0.3 m: one period
/// of `A sin(ω t)` and one of `-A sin(ω t)`.
fn reachable(n_period: usize, amp: f64) -> Vec<f64> {
    let w = 2.0 * std::f64::consts::PI / (n_period as f64 * DT);
    (0..2 * n_period)
        .map(|k| {
            let s = amp * (w * (k % n_period) as f64 * DT).sin();
            if k < n_period {
                s
            } else {
                -s
            }
        })
        .collect()
}

#[test]
fn a_reachable_translation_has_zero_bound_and_rest_until_costs() {
    // 1 s periods at 1 m/s²: displacement peak A T / ω = 0.16 m.
    let mut reference = vec![0.0; 50];
    reference.extend(reachable(100, 1.0));
    reference.extend(vec![0.0; 50]);
    let n = reference.len();
    let zero = vec![0.0; n];
    for tf in [TransferFunction::gain(1.0), telban_otolith()] {
        for axis in [BoundAxis::X, BoundAxis::Y, BoundAxis::Z] {
            let mut input = BoundInput {
                dt: DT,
                reference: &reference,
                vehicle_rate: &zero,
                rest_until: 50,
                head_height: 1.0,
            };
            let sol = solve_bound(axis, &input, &limits(3f64.to_radians()), &tf).unwrap();
            assert!(sol.rmse < 1e-4, "{axis:?}: bound {} m/s²", sol.rmse);
            assert!(sol.position.iter().all(|p| p.abs() <= 0.3 + 1e-6));
            // Held still for 10 more ticks after the motion starts, it cannot be exact.
            input.rest_until = 60;
            let late = solve_bound(axis, &input, &limits(3f64.to_radians()), &tf).unwrap();
            assert!(late.rmse > 1e-3, "{axis:?}: late start {} m/s²", late.rmse);
        }
    }
}

#[test]
fn a_smaller_box_or_an_acceleration_limit_never_lowers_the_bound() {
    let n = 400;
    let reference: Vec<f64> = (0..n)
        .map(|k| if (100..250).contains(&k) { -4.0 } else { 0.0 })
        .collect();
    let zero = vec![0.0; n];
    let input = BoundInput {
        dt: DT,
        reference: &reference,
        vehicle_rate: &zero,
        rest_until: 100,
        head_height: 1.0,
    };
    let tf = telban_otolith();
    let free = solve_bound(BoundAxis::X, &input, &limits(3f64.to_radians()), &tf).unwrap();
    let mut tight = limits(3f64.to_radians());
    tight.accel_limit = Some(5f64.to_radians());
    let acc = solve_bound(BoundAxis::X, &input, &tight, &tf).unwrap();
    tight.position = [-0.1, 0.1];
    let small = solve_bound(BoundAxis::X, &input, &tight, &tf).unwrap();
    assert!(
        free.rmse > 0.1,
        "a 4 m/s² step cannot be cued exactly: {}",
        free.rmse
    );
    assert!(acc.rmse >= free.rmse - 1e-6, "{} < {}", acc.rmse, free.rmse);
    assert!(
        small.rmse > acc.rmse + 1e-3,
        "{} vs {}",
        small.rmse,
        acc.rmse
    );
    // The primal trajectory's RMSE and the reported bound agree to solver precision.
    for s in [&free, &acc, &small] {
        assert!((s.rmse - s.rmse_primal).abs() < 1e-4 * s.rmse_primal.max(1e-3));
    }
}

#[test]
fn the_linear_felt_force_matches_the_cab_kinematics_for_small_motions() {
    let head = Vector3::new(0.0, 0.0, 1.0);
    let (a, alpha, tilt) = (0.7, 0.3, 0.002);
    for (axis, ti, fi) in [
        (BoundAxis::X, 4, 0),
        (BoundAxis::Y, 3, 1),
        (BoundAxis::Z, 3, 2),
    ] {
        let mut pose = Pose::NEUTRAL;
        let mut acc = Vector6::zeros();
        acc[fi] = a;
        if axis != BoundAxis::Z {
            acc[ti] = alpha;
            let mut arr = pose.to_array();
            arr[ti] = tilt;
            pose = Pose::from_array(arr);
        }
        let felt = felt_in_cab(&head, &pose, &Vector6::zeros(), &acc);
        let rest = if axis == BoundAxis::Z { G } else { 0.0 };
        let model = if axis == BoundAxis::Z {
            axis.felt(a, 0.0, 0.0, 1.0)
        } else {
            axis.felt(a, alpha, tilt, 1.0)
        };
        assert!(
            (felt.f[fi] - rest - model).abs() < 5e-3,
            "{axis:?}: cab {} vs model {model}",
            felt.f[fi] - rest
        );
    }
}

#[test]
fn bad_input_and_limits_are_refused_by_name() {
    let r = vec![1.0; 10];
    let z = vec![0.0; 10];
    let tf = TransferFunction::gain(1.0);
    let ok = |reference: &'static [f64]| BoundInput {
        dt: DT,
        reference,
        vehicle_rate: &[],
        rest_until: 0,
        head_height: 1.0,
    };
    let e = solve_bound(BoundAxis::X, &ok(&[]), &limits(0.05), &tf).unwrap_err();
    assert!(matches!(e, BoundError::Input(_)), "{e}");
    let input = BoundInput {
        dt: DT,
        reference: &r,
        vehicle_rate: &z[..5],
        rest_until: 0,
        head_height: 1.0,
    };
    let e = solve_bound(BoundAxis::X, &input, &limits(0.05), &tf).unwrap_err();
    assert!(e.to_string().contains("10 reference samples but 5"), "{e}");
    let mut bad = r.clone();
    bad[3] = f64::NAN;
    let input = BoundInput {
        reference: &bad,
        vehicle_rate: &z,
        ..input
    };
    let e = solve_bound(BoundAxis::Y, &input, &limits(0.05), &tf).unwrap_err();
    assert!(e.to_string().contains("tick 3"), "{e}");
    let input = BoundInput {
        reference: &r,
        ..input
    };
    let mut lim = limits(0.05);
    lim.position = [0.1, 0.3];
    let e = solve_bound(BoundAxis::Z, &input, &lim, &tf).unwrap_err();
    assert!(e.to_string().contains("`position` = [0.1, 0.3]"), "{e}");
    let mut lim = limits(-1.0);
    lim.accel_limit = Some(f64::NAN);
    let e = solve_bound(BoundAxis::X, &input, &lim, &tf).unwrap_err();
    assert!(e.to_string().contains("rate_limit"), "{e}");
    lim.rate_limit = 0.05;
    let e = solve_bound(BoundAxis::X, &input, &lim, &tf).unwrap_err();
    assert!(e.to_string().contains("accel_limit"), "{e}");
}
