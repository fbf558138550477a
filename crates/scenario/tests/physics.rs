//! Physical consistency of the synthetic manoeuvres, checked by integrating the traces
//! independently of how they were generated.

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

mod common;

use std::path::Path;

use common::{channel, cumtrapz, planar, scenarios_dir};
use washout_scenario::{Scenario, VehicleTrace};

fn load(name: &str) -> VehicleTrace {
    Scenario::from_file(&scenarios_dir().join(name))
        .unwrap()
        .sample()
        .unwrap()
}

fn from_str(text: &str) -> VehicleTrace {
    Scenario::from_toml_str(text, Path::new("."))
        .unwrap()
        .sample()
        .unwrap()
}

#[test]
fn double_lane_change_reconstructs_the_iso_3888_1_course() {
    let tr = load("double-lane-change-80.toml");
    let v = 80.0 / 3.6;
    let ay = channel(&tr, 1);
    let wz = channel(&tr, 5);
    for k in 0..tr.len() {
        assert!((ay[k] - v * wz[k]).abs() < 1e-9, "a_y = v w_z at {k}");
        assert_eq!(tr.accel[k][0], 0.0, "constant speed");
    }
    let (x, y, psi) = planar(&vec![v; tr.len()], &wz, tr.dt);
    // The path starts at t = 1 s, i.e. 22.2 m into the run.
    let x0 = v * 1.0;
    let at = |xs: f64| -> (f64, f64) {
        let k = x.iter().position(|&xx| xx - x0 >= xs).unwrap();
        (y[k], psi[k])
    };
    let mut y_max: f64 = 0.0;
    for k in 0..tr.len() {
        let s = x[k] - x0;
        y_max = y_max.max(y[k]);
        // Gates of a 3.15 m wide vehicle: entry lane +-0.28 m, offset lane +-0.5 m, exit +-0.6 m.
        if (0.0..=15.0).contains(&s) {
            assert!(y[k].abs() < 0.28, "entry lane at {s} m: y = {}", y[k]);
        }
        if (45.0..=70.0).contains(&s) {
            assert!(
                (y[k] - 3.5).abs() < 0.5,
                "offset lane at {s} m: y = {}",
                y[k]
            );
        }
        if (95.0..=110.0).contains(&s) {
            assert!(y[k].abs() < 0.6, "exit lane at {s} m: y = {}", y[k]);
        }
    }
    assert!((y_max - 3.5).abs() < 0.03, "lateral offset {y_max}");
    let (y_mid, psi_mid) = at(57.5);
    assert!(
        (y_mid - 3.5).abs() < 0.03 && psi_mid.abs() < 1e-3,
        "{y_mid} {psi_mid}"
    );
    let (y_end, psi_end) = (y[tr.len() - 1], psi[tr.len() - 1]);
    assert!(y_end.abs() < 0.03, "back on the entry line: {y_end}");
    assert!(psi_end.abs() < 1e-3, "heading back to 0: {psi_end}");
    let peak = ay.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    assert!(peak > 4.0 && peak < 7.0, "severe but drivable: {peak}");

    // Body roll: the integrated roll angle follows 0.5 deg per m/s^2 of a_y (out of the turn)
    // and settles back to 0.
    let roll = cumtrapz(&channel(&tr, 3), tr.dt, 0.0);
    let target: Vec<f64> = ay.iter().map(|a| 0.5f64.to_radians() * a).collect();
    let dot: f64 = roll.iter().zip(&target).map(|(a, b)| a * b).sum();
    let na: f64 = roll.iter().map(|a| a * a).sum::<f64>().sqrt();
    let nb: f64 = target.iter().map(|a| a * a).sum::<f64>().sqrt();
    assert!(
        dot / (na * nb) > 0.8,
        "roll follows a_y: correlation {}",
        dot / (na * nb)
    );
    assert!(
        roll[tr.len() - 1].abs() < 0.1f64.to_radians(),
        "roll settles"
    );
}

#[test]
fn braking_from_60_stops_and_stays_stopped() {
    let tr = load("braking-60.toml");
    let ax = channel(&tr, 0);
    let v = cumtrapz(&ax, tr.dt, 60.0 / 3.6);
    let vmin = v.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(vmin > -1e-3, "no reversing: {vmin}");
    let k_stop = v.iter().position(|&s| s < 1e-3).expect("stops");
    // The deceleration ends at standstill (within two ticks) and nothing follows.
    let k_release = ax.iter().rposition(|&a| a != 0.0).unwrap();
    assert!(
        k_release.abs_diff(k_stop) <= 2,
        "release {k_release} vs stop {k_stop}"
    );
    assert!(ax[k_stop + 2..].iter().all(|&a| a == 0.0));
    assert!(v[tr.len() - 1].abs() < 1e-3);
    let peak = ax.iter().cloned().fold(0.0, f64::min);
    assert!((peak + 7.5).abs() < 1e-9, "7.5 m/s^2: {peak}");
    // Stopping distance: v0^2 / (2 a) = 18.5 m plus the 0.375 s onset (about 3 m).
    let dist = cumtrapz(&v, tr.dt, 0.0)[tr.len() - 1] - 2.0 * 60.0 / 3.6;
    assert!(dist > 18.5 && dist < 22.0, "stopping distance {dist}");
    // Onset jerk 20 m/s^3: from 0 to -7.5 m/s^2 in 0.375 s.
    let k_brake = ax.iter().position(|&a| a < 0.0).unwrap();
    let k_full = ax.iter().position(|&a| a <= -7.5 + 1e-9).unwrap();
    let onset = (k_full - k_brake + 1) as f64 * tr.dt;
    assert!((onset - 0.375).abs() <= 0.011, "onset {onset}");
    // Dive: 0.3 deg per m/s^2 nose down while braking, back to level at rest.
    let pitch = cumtrapz(&channel(&tr, 4), tr.dt, 0.0);
    let k = (3.8 / tr.dt) as usize;
    assert!(
        (pitch[k].to_degrees() - 2.25).abs() < 0.1,
        "dive {}",
        pitch[k].to_degrees()
    );
    assert!(pitch[tr.len() - 1].to_degrees().abs() < 0.05);
}

#[test]
fn accel_0_50_reaches_50_kmh_with_a_decaying_acceleration() {
    let tr = load("accel-0-50.toml");
    let ax = channel(&tr, 0);
    let v = cumtrapz(&ax, tr.dt, 0.0);
    assert!(
        (v[tr.len() - 1] - 50.0 / 3.6).abs() < 2e-3,
        "{}",
        v[tr.len() - 1]
    );
    let k_peak = ax
        .iter()
        .enumerate()
        .fold(0, |b, (k, &a)| if a > ax[b] { k } else { b });
    assert!((ax[k_peak] - 2.0).abs() < 1e-9);
    assert!(
        ax[k_peak..].windows(2).all(|w| w[1] <= w[0] + 1e-12),
        "decays"
    );
    let k50 = v.iter().position(|&s| s >= 50.0 / 3.6 - 0.01).unwrap();
    let t50 = tr.t[k50] - 1.0;
    assert!(t50 > 12.0 && t50 < 18.0, "0-50 km/h in {t50} s");
    // Squat: nose up (negative pitch) while accelerating.
    let pitch = cumtrapz(&channel(&tr, 4), tr.dt, 0.0);
    assert!(pitch[(3.0 / tr.dt) as usize] < -0.3f64.to_radians());
}

#[test]
fn step_and_ramp_have_the_stated_shape() {
    let tr = load("accel-step.toml");
    for k in 0..tr.len() {
        let want = if tr.t[k] >= 1.0 - 1e-9 { 1.0 } else { 0.0 };
        assert_eq!(tr.accel[k][0], want, "t = {}", tr.t[k]);
    }
    let tr = load("accel-ramp.toml");
    let v = cumtrapz(&channel(&tr, 0), tr.dt, 0.0);
    assert!((v[tr.len() - 1] - 14.0).abs() < 1e-9, "{}", v[tr.len() - 1]);
    let at = |t: f64| tr.accel[(t / tr.dt).round() as usize][0];
    assert!((at(2.0) - 1.0).abs() < 1e-9 && (at(5.0) - 2.0).abs() < 1e-12);
    assert!((at(9.0) - 1.0).abs() < 1e-9 && at(12.0).abs() < 1e-12);
}

#[test]
fn slalom_passes_beside_every_cone_alternately() {
    let tr = load("slalom.toml");
    let v = 30.0 / 3.6;
    let wz = channel(&tr, 5);
    for k in 0..tr.len() {
        assert!((tr.accel[k][1] - v * wz[k]).abs() < 1e-9);
    }
    let (x, y, psi) = planar(&vec![v; tr.len()], &wz, tr.dt);
    let x0 = v * 1.0 + 10.0;
    for cone in 0..8 {
        let xc = x0 + 18.0 * (cone as f64 + 1.0);
        let k = x.iter().position(|&xx| xx >= xc).unwrap();
        let side = if cone % 2 == 0 { 1.0 } else { -1.0 };
        assert!(
            (y[k] - 1.8 * side).abs() < 0.05,
            "cone {cone}: y = {}",
            y[k]
        );
        assert!(
            psi[k].abs() < 0.01,
            "parallel beside cone {cone}: {}",
            psi[k]
        );
    }
    assert!(y[tr.len() - 1].abs() < 0.02 && psi[tr.len() - 1].abs() < 1e-3);
}

#[test]
fn turn_has_the_stated_angle_and_centripetal_acceleration() {
    let tr = from_str(
        r#"
name = "turn"
description = "90 deg left, R 40 m, 10 m clothoids, 10 m/s"
duration_s = 20.0
[[profile]]
kind = "path"
speed = 10.0
roll_gain_deg_per_ms2 = 0.5
sections = [ { type = "straight", length = 10.0 },
             { type = "turn", angle_deg = 90.0, radius = 40.0, transition = 10.0 } ]
"#,
    );
    let psi = cumtrapz(&channel(&tr, 5), tr.dt, 0.0);
    assert!(
        (psi[tr.len() - 1].to_degrees() - 90.0).abs() < 0.05,
        "{}",
        psi[tr.len() - 1].to_degrees()
    );
    let ay = channel(&tr, 1);
    let peak = ay.iter().cloned().fold(0.0, f64::max);
    assert!((peak - 100.0 / 40.0).abs() < 1e-9, "v^2/R: {peak}");
    // In the middle of the arc (t = 4 s: 40 m, arc from 20 m to 72.8 m) roll has settled to
    // 0.5 deg per m/s^2 x 2.5 m/s^2, positive (the right side lowered in a left turn).
    let roll = cumtrapz(&channel(&tr, 3), tr.dt, 0.0);
    let k = (6.0 / tr.dt) as usize;
    assert!(
        (roll[k].to_degrees() - 1.25).abs() < 0.01,
        "{}",
        roll[k].to_degrees()
    );
}

/// A constant-speed `corner` as its file states it: `a_y = v^2 / R` and `w_z = v / R` held for
/// `hold_s`, reached along clothoids of `transition` m (a linear ramp of `transition / v` s),
/// the heading turned by `(v hold_s + transition) / R`, and `a_y = v w_z` at every sample.
fn check_corner(file: &str, speed_kmh: f64, radius: f64, hold_s: f64, transition: f64) {
    let tr = load(file);
    let v = speed_kmh / 3.6;
    let (ay, wz) = (channel(&tr, 1), channel(&tr, 5));
    for k in 0..tr.len() {
        assert!((ay[k] - v * wz[k]).abs() < 1e-9, "{file} sample {k}");
    }
    let held: Vec<usize> = (0..tr.len())
        .filter(|&k| (ay[k] - v * v / radius).abs() < 1e-9)
        .collect();
    let span = (held[held.len() - 1] - held[0]) as f64 * tr.dt;
    assert_eq!(
        held.len(),
        held[held.len() - 1] - held[0] + 1,
        "{file}: one hold"
    );
    assert!(
        (span - hold_s).abs() <= 1.5 * tr.dt,
        "{file}: held {span} s"
    );
    assert!(held.iter().all(|&k| (wz[k] - v / radius).abs() < 1e-12));
    // The entry ramp: from the first sample off zero to the hold in transition / v, linear.
    let start = ay.iter().position(|a| a.abs() > 0.0).unwrap();
    let ramp = (held[0] - start) as f64 * tr.dt;
    assert!(
        (ramp - transition / v).abs() <= 1.5 * tr.dt,
        "{file}: ramp {ramp} s"
    );
    let mid = start + (held[0] - start) / 2;
    let want = v * v / radius * ((mid - start) as f64 + 0.5) * tr.dt / (transition / v);
    assert!(
        (ay[mid] - want).abs() < 0.02 * (v * v / radius).abs(),
        "{file}: {} vs {want}",
        ay[mid]
    );
    let psi = cumtrapz(&wz, tr.dt, 0.0);
    let turned = psi[tr.len() - 1];
    let want = (v * hold_s + transition) / radius;
    assert!(
        (turned - want).abs() < 2e-3,
        "{file}: heading {turned} vs {want}"
    );
    // Straight before and after.
    assert!(ay[0] == 0.0 && ay[tr.len() - 1] == 0.0, "{file}");
}

#[test]
fn corners_hold_their_centripetal_acceleration_for_the_stated_time() {
    // 50 m right at 50 km/h for 10 s: a_y = -3.86 m/s^2; 500 m left at 110 km/h for 20 s:
    // a_y = 1.87 m/s^2.
    check_corner("corner-r50-50.toml", 50.0, -50.0, 10.0, 25.0);
    check_corner("highway-curve-r500-110.toml", 110.0, 500.0, 20.0, 150.0);
    // Body roll out of the corner: 0.5 deg per m/s^2, right side up in a right-hand corner.
    let tr = load("corner-r50-50.toml");
    let roll = cumtrapz(&channel(&tr, 3), tr.dt, 0.0);
    let k = (8.0 / tr.dt) as usize;
    let want = -0.5 * (50.0f64 / 3.6).powi(2) / 50.0;
    assert!(
        (roll[k].to_degrees() - want).abs() < 0.01,
        "{}",
        roll[k].to_degrees()
    );
}

#[test]
fn roundabout_circles_at_its_speed_and_turns_back() {
    let tr = load("roundabout-r20-28.toml");
    let (ax, ay, wz) = (channel(&tr, 0), channel(&tr, 1), channel(&tr, 5));
    let v = cumtrapz(&ax, tr.dt, 50.0 / 3.6);
    // a_y = v w_z with the speed integrated from a_x.
    for k in 0..tr.len() {
        assert!(
            (ay[k] - v[k] * wz[k]).abs() < 1e-3,
            "sample {k}: {} vs {}",
            ay[k],
            v[k] * wz[k]
        );
    }
    // 28 km/h round the 20 m circle: v^2 / R = 3.02 m/s^2 on 270 deg * 20 m - 8 m = 86.2 m
    // of arc (11.1 s), no surge meanwhile.
    let vc = 28.0 / 3.6;
    let circle: Vec<usize> = (0..tr.len())
        .filter(|&k| (ay[k] - vc * vc / 20.0).abs() < 1e-6)
        .collect();
    let span = circle.len() as f64 * tr.dt;
    let want = (1.5 * std::f64::consts::PI * 20.0 - 8.0) / vc;
    assert!(
        (span - want).abs() < 2.0 * tr.dt,
        "circle {span} s vs {want}"
    );
    assert!(circle
        .iter()
        .all(|&k| ax[k] == 0.0 && (v[k] - vc).abs() < 1e-3));
    // The deflections to the right on 25 m.
    let right = ay.iter().cloned().fold(0.0, f64::min);
    assert!((right + vc * vc / 25.0).abs() < 1e-6, "{right}");
    // Net heading change: -45 + 270 - 45 deg; 50 km/h again at the end.
    let psi = cumtrapz(&wz, tr.dt, 0.0);
    assert!(
        (psi[tr.len() - 1] - std::f64::consts::PI).abs() < 2e-3,
        "{}",
        psi[tr.len() - 1]
    );
    assert!((v[tr.len() - 1] - 50.0 / 3.6).abs() < 1e-6);
    // Braking and acceleration stay off the curves: no sample has both a_x and a_y.
    assert!((0..tr.len()).all(|k| ax[k] == 0.0 || ay[k] == 0.0));
}

#[test]
fn long_gentle_braking_goes_from_100_to_40_kmh_at_its_rate() {
    let tr = load("braking-100-40.toml");
    let ax = channel(&tr, 0);
    let v = cumtrapz(&ax, tr.dt, 100.0 / 3.6);
    assert!(
        (v[tr.len() - 1] - 40.0 / 3.6).abs() < 1e-6,
        "{}",
        v[tr.len() - 1] * 3.6
    );
    let peak = ax.iter().cloned().fold(0.0, f64::min);
    assert!((peak + 1.5).abs() < 1e-12, "{peak}");
    // Jerk at most 1 m/s^3; held at 1.5 m/s^2 for (dv - a^2 / jerk) / a = 9.61 s.
    let jerk = ax
        .windows(2)
        .map(|w| (w[1] - w[0]).abs() / tr.dt)
        .fold(0.0, f64::max);
    assert!(jerk <= 1.0 + 1e-9, "jerk {jerk}");
    let held = ax.iter().filter(|a| (**a + 1.5).abs() < 1e-9).count() as f64 * tr.dt;
    let want = (60.0 / 3.6 - 1.5 * 1.5 / 1.0) / 1.5;
    assert!((held - want).abs() <= 1.5 * tr.dt, "held {held} vs {want}");
    // Dive of 0.3 deg per m/s^2 during the hold, level again at the end.
    let pitch = cumtrapz(&channel(&tr, 4), tr.dt, 0.0);
    let k = (8.0 / tr.dt) as usize;
    assert!(
        (pitch[k].to_degrees() - 0.45).abs() < 0.01,
        "{}",
        pitch[k].to_degrees()
    );
    assert!(pitch[tr.len() - 1].to_degrees().abs() < 0.01);
}

#[test]
fn rough_ground_energy_is_in_its_band() {
    let tr = from_str(
        r#"
name = "rough"
description = "rough ground only"
duration_s = 40.0
[[profile]]
kind = "rough_ground"
rms = 1.5
seed = 3
fade_s = 1.0
"#,
    );
    let az = channel(&tr, 2);
    let n = az.len();
    // Full-amplitude part (after the 1 s fades) has the stated RMS.
    let inner = &az[(1.0 / tr.dt) as usize + 1..n - (1.0 / tr.dt) as usize - 1];
    let rms = (inner.iter().map(|a| a * a).sum::<f64>() / inner.len() as f64).sqrt();
    assert!((rms - 1.5).abs() < 0.01, "rms {rms}");
    // One-sided DFT energy in 0.9-5.1 Hz against the total (Parseval: sum |X_k|^2 = N sum x^2).
    let total: f64 = az.iter().map(|a| a * a).sum::<f64>() * n as f64;
    let df = 1.0 / (n as f64 * tr.dt);
    let mut band = 0.0;
    let mut k = (0.9 / df).ceil() as usize;
    while (k as f64) * df <= 5.1 {
        let (mut re, mut im) = (0.0, 0.0);
        for (j, a) in az.iter().enumerate() {
            let ph = -2.0 * std::f64::consts::PI * (k * j % n) as f64 / n as f64;
            re += a * ph.cos();
            im += a * ph.sin();
        }
        band += 2.0 * (re * re + im * im);
        k += 1;
    }
    assert!(band / total > 0.95, "fraction in 1-5 Hz: {}", band / total);
    // Deterministic: the same seed gives the same road, another seed another one.
    let again = from_str(
        "name = \"r\"\ndescription = \"d\"\nduration_s = 40.0\n[[profile]]\nkind = \"rough_ground\"\nrms = 1.5\nseed = 3\n",
    );
    assert_eq!(channel(&again, 2), az);
    let other = from_str(
        "name = \"r\"\ndescription = \"d\"\nduration_s = 40.0\n[[profile]]\nkind = \"rough_ground\"\nrms = 1.5\nseed = 4\n",
    );
    assert_ne!(channel(&other, 2), az);
}

#[test]
fn bump_displacement_and_pitch_integrate_back() {
    // Front crosses an 8 cm bump in 0.5 s at 5 m/s; rear 3.8 m (0.76 s) later.
    let tr = from_str(
        r#"
name = "bump"
description = "one bump"
duration_s = 3.0
[[profile]]
kind = "bump"
at_s = 0.5
height = 0.08
duration_s = 0.5
wheelbase = 3.8
speed = 5.0
"#,
    );
    let vz = cumtrapz(&channel(&tr, 2), tr.dt, 0.0);
    let z = cumtrapz(&vz, tr.dt, 0.0);
    // Heave is the mean of front and rear: half the bump height while only one is on it.
    let zmax = z.iter().cloned().fold(0.0, f64::max);
    assert!((zmax - 0.04).abs() < 1e-3, "heave {zmax}");
    assert!(z[tr.len() - 1].abs() < 1e-4 && vz[tr.len() - 1].abs() < 1e-4);
    // Pitch (rear - front) / L: nose up (negative) first, then nose down.
    let th = cumtrapz(&channel(&tr, 4), tr.dt, 0.0);
    let (lo, hi) = th
        .iter()
        .fold((0.0f64, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    assert!(
        (lo + 0.08 / 3.8).abs() < 5e-4 && (hi - 0.08 / 3.8).abs() < 5e-4,
        "{lo} {hi}"
    );
    let k_lo = th.iter().position(|&t| t == lo).unwrap();
    let k_hi = th.iter().position(|&t| t == hi).unwrap();
    assert!(k_lo < k_hi);
    assert!(th[tr.len() - 1].abs() < 1e-4);
}

#[test]
fn mixed_drive_is_consistent() {
    let source = common::drives_dir().join("mixed-drive.source.toml");
    let tr = Scenario::from_file(&source).unwrap().sample().unwrap();
    let v = cumtrapz(&channel(&tr, 0), tr.dt, 0.0);
    let ay = channel(&tr, 1);
    let wz = channel(&tr, 5);
    assert!(v.iter().all(|&s| s > -1e-3), "never reverses");
    assert!(v[tr.len() - 1].abs() < 1e-3, "ends stopped");
    let vmax = v.iter().cloned().fold(0.0, f64::max);
    assert!((vmax - 60.0 / 3.6).abs() < 0.01, "{vmax}");
    for k in 0..tr.len() {
        assert!(
            (ay[k] - v[k] * wz[k]).abs() < 5e-3,
            "a_y = v w_z at t = {}",
            tr.t[k]
        );
    }
    // Total heading change of the path: -90 + 60 - 90 + 45 = -75 deg.
    let psi = cumtrapz(&wz, tr.dt, 0.0);
    assert!(
        (psi[tr.len() - 1].to_degrees() + 75.0).abs() < 0.5,
        "{}",
        psi[tr.len() - 1].to_degrees()
    );
}
