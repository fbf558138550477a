//! Unit tests of the converter's pieces on synthetic input with known answers.

use std::f64::consts::PI;
use std::path::Path;

use super::*;

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

fn sensor_text(rows: &[(i64, [f64; 3])]) -> String {
    let mut s = String::from("timestamp,uptimeNanos,x,y,z\n");
    for (u, v) in rows {
        s.push_str(&format!(
            "14/05/2016 11:17:09,{u},{},{},{}\n",
            v[0], v[1], v[2]
        ));
    }
    s
}

#[test]
fn sensor_rows_are_sorted_merged_and_checked() {
    let path = Path::new("trip/giroscopio_terra.csv");
    let first = 1_000_000_000;
    let text = sensor_text(&[
        (1_020_000_000, [1.0, 0.0, 0.0]),
        (1_000_000_000, [0.0, 0.0, 0.0]),
        (1_040_000_000, [2.0, 0.0, 0.0]),
        (1_040_000_000, [4.0, 2.0, 0.0]),
        (1_060_000_000, [5.0, 0.0, 0.0]),
    ]);
    let s = parse_sensor(&text, path, first).unwrap();
    assert_eq!(s.t.len(), 4);
    assert!((s.t[0] - 0.0).abs() < 1e-15 && (s.t[2] - 0.04).abs() < 1e-12);
    assert_eq!(s.v[2], [3.0, 1.0, 0.0], "duplicates averaged");
    assert_eq!((s.reordered, s.merged), (1, 2));

    // A gap names the file, the line of the later sample, the times and the limit.
    let text = sensor_text(&[(1_000_000_000, [0.0; 3]), (1_700_000_000, [0.0; 3])]);
    let e = parse_sensor(&text, path, first).unwrap_err().to_string();
    assert!(
        e.contains("giroscopio_terra.csv:3") && e.contains("0.7") && e.contains("0.5 s"),
        "{e}"
    );
    // A bad number names line, column and value.
    let text = "timestamp,uptimeNanos,x,y,z\nx,1000,0.1,abc,0\n";
    let e = parse_sensor(text, path, 0).unwrap_err().to_string();
    assert!(e.contains(":2: column 4 (`y`): `abc`"), "{e}");
    let text = "timestamp,uptimeNanos,x,y,z\nx,1000,0.1,1e9,0\nx,2000,0,0,0\n";
    let e = parse_sensor(text, path, 0).unwrap_err().to_string();
    assert!(e.contains(":2: column 4") && e.contains("100"), "{e}");
    let e = parse_sensor("t,x,y,z\n", path, 0).unwrap_err().to_string();
    assert!(e.contains("header `t,x,y,z`"), "{e}");
}

#[test]
fn events_parse_and_bad_ones_are_named() {
    let path = Path::new("trip/groundTruth.csv");
    let ev = parse_events(
        "evento, inicio, fim\nfreada_agressiva,141,143.3\ncurva_esquerda_agressiva, 9.5, 12\n",
        path,
    )
    .unwrap();
    assert_eq!(ev.len(), 2);
    assert_eq!(ev[0].kind, EventKind::Braking);
    assert_eq!(ev[1].kind, EventKind::LeftTurn);
    assert_eq!((ev[1].start_s, ev[1].end_s), (9.5, 12.0));
    let e = parse_events("evento, inicio, fim\nfreio,1,2\n", path)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("groundTruth.csv:2") && e.contains("`freio`"),
        "{e}"
    );
    let e = parse_events("evento, inicio, fim\nfreada_agressiva,5,4\n", path)
        .unwrap_err()
        .to_string();
    assert!(e.contains(":2: event from 5 s to 4 s"), "{e}");
}

/// A synthetic drive: straight stretches with braking and acceleration pulses, left and
/// right turns, a lane change; vehicle-frame truth at 1 kHz resolution.
struct Drive {
    t: Vec<f64>,
    /// Vehicle-frame acceleration (ax, ay), yaw rate, roll and pitch rate.
    a: Vec<[f64; 2]>,
    r: Vec<f64>,
    rp: Vec<[f64; 2]>,
    /// True heading (x axis from east).
    psi: Vec<f64>,
}

fn smooth_pulse(t: f64, t0: f64, len: f64) -> f64 {
    if t <= t0 || t >= t0 + len {
        0.0
    } else {
        (PI * (t - t0) / len).sin().powi(2)
    }
}

fn drive(duration: f64, psi0: f64) -> Drive {
    let dt = 0.001;
    let n = (duration / dt) as usize;
    let mut d = Drive {
        t: vec![],
        a: vec![],
        r: vec![],
        rp: vec![],
        psi: vec![],
    };
    let mut v: f64 = 8.0;
    let mut psi = psi0;
    for k in 0..n {
        let t = k as f64 * dt;
        let cycle = t % 60.0;
        // Longitudinal: a braking pulse and an acceleration pulse per minute.
        let ax = -3.0 * smooth_pulse(cycle, 5.0, 2.0) + 2.0 * smooth_pulse(cycle, 15.0, 3.0);
        // Yaw: a left turn, a right turn, a lane change (left then right) per minute.
        let r = 0.4 * smooth_pulse(cycle, 25.0, 6.0) - 0.3 * smooth_pulse(cycle, 38.0, 5.0)
            + 0.12 * (smooth_pulse(cycle, 50.0, 1.5) - smooth_pulse(cycle, 51.5, 1.5));
        let ay = v * r;
        let roll = 0.02 * (2.0 * PI * 0.7 * t).sin();
        let pitch = -0.015 * (2.0 * PI * 1.1 * t).cos();
        d.t.push(t);
        d.a.push([ax, ay]);
        d.r.push(r);
        d.rp.push([roll, pitch]);
        d.psi.push(psi);
        v = (v + ax * dt).max(1.0);
        psi += r * dt;
    }
    d
}

/// The drive as the phone would record it: earth frame, jittered ~51 Hz on two clocks, a
/// yaw-rate bias, and an extra heading error `frame_error(t)` of the earth frame.
fn phone_trip(d: &Drive, bias: f64, frame_error: impl Fn(f64) -> f64) -> Trip {
    let mut accel = SensorSeries {
        t: vec![],
        v: vec![],
        reordered: 0,
        merged: 0,
    };
    let mut gyro = accel.clone();
    let mut k = 0usize;
    let mut i = 0usize;
    while k < d.t.len() {
        let psi = d.psi[k] + frame_error(d.t[k]);
        let [ex, ny] = rotate_to_earth(d.a[k], psi);
        accel.t.push(d.t[k] + 0.0003);
        accel.v.push([ex, ny, 0.0]);
        let [gx, gy] = rotate_to_earth(d.rp[k], psi);
        gyro.t.push(d.t[k] + 0.0007);
        gyro.v.push([gx, gy, d.r[k] + bias]);
        i += 1;
        k += 17 + (i * 7) % 9; // 17-25 ms
    }
    Trip {
        dir: "synthetic".into(),
        first_uptime_ns: 0,
        accel,
        gyro,
        events: vec![],
    }
}

fn rotate_to_earth(v: [f64; 2], psi: f64) -> [f64; 2] {
    let (s, c) = psi.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

#[test]
fn to_vehicle_inverts_the_rotation_to_earth() {
    for psi in [-2.0, -0.3, 0.0, 1.0, 3.0] {
        let e = rotate_to_earth([1.2, -0.4], psi);
        let b = to_vehicle(e[0], e[1], psi);
        assert!((b[0] - 1.2).abs() < 1e-12 && (b[1] + 0.4).abs() < 1e-12);
    }
    // Heading north (psi = 90 deg): the car's x axis is north, y (left) is west.
    let b = to_vehicle(0.0, 1.0, PI / 2.0);
    assert!((b[0] - 1.0).abs() < 1e-12 && b[1].abs() < 1e-12);
    let b = to_vehicle(-1.0, 0.0, PI / 2.0);
    assert!(b[0].abs() < 1e-12 && (b[1] - 1.0).abs() < 1e-12);
}

#[test]
fn yaw_rate_bias_ignores_turns_that_move_the_median() {
    // 70 % straight driving at the bias with noise, 30 % left turns at 0.3-0.5 rad/s.
    let bias = -0.011;
    let wz: Vec<f64> = (0..10_000)
        .map(|k| {
            let noise = 0.01 * ((k * 2654435761usize) % 1000) as f64 / 500.0 - 0.01;
            if k % 10 < 3 {
                0.3 + 0.02 * (k % 11) as f64 + bias
            } else {
                bias + noise
            }
        })
        .collect();
    let mut sorted = wz.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!(
        (median - bias).abs() > 3e-3,
        "the median is pulled: {median}"
    );
    let b = yaw_rate_bias(&wz, 0.03);
    assert!((b - bias).abs() < 3e-4, "{b}");
}

#[test]
fn a_rotated_known_motion_comes_back_in_the_vehicle_frame() {
    let psi0 = 1.9;
    let bias = -0.01;
    let d = drive(300.0, psi0);
    let trip = phone_trip(&d, bias, |_| 0.0);
    let c = convert(&trip, &Options::default()).unwrap();
    let diag = &c.diagnostics;
    assert!((diag.yaw_rate_bias - bias).abs() < 5e-4, "{diag:?}");
    // The heading (global offset plus correction) recovers the truth within 1.5 deg, and
    // the global offset alone within 5 deg.
    let tr = &c.trace;
    let mut worst = 0.0f64;
    for k in 0..tr.len() {
        let truth = d.psi[((tr.t[k] / 0.001).round() as usize).min(d.psi.len() - 1)];
        worst = worst.max(wrap(c.heading[k] - truth).abs());
    }
    assert!(
        worst < 1.5f64.to_radians(),
        "heading error {} deg",
        worst.to_degrees()
    );
    assert!(
        wrap(diag.heading_offset - psi0).abs() < 5f64.to_radians(),
        "{diag:?}"
    );
    // The channels match the truth low-passed the same way (zero phase), away from the ends.
    let lp = Butterworth2::low_pass(3.0, 50.0);
    let truth_at = |f: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let mut x: Vec<f64> = (0..tr.len())
            .map(|k| f(((tr.t[k] / 0.001).round() as usize).min(d.t.len() - 1)))
            .collect();
        lp.filtfilt(&mut x);
        x
    };
    let channels: [(usize, Vec<f64>, f64); 5] = [
        (0, truth_at(&|i| d.a[i][0]), 0.08),
        (1, truth_at(&|i| d.a[i][1]), 0.08),
        (3, truth_at(&|i| d.rp[i][0]), 2e-3),
        (4, truth_at(&|i| d.rp[i][1]), 2e-3),
        (5, truth_at(&|i| d.r[i]), 1e-3),
    ];
    for (c_idx, want, tol) in channels {
        let mean_want = want.iter().sum::<f64>() / want.len() as f64;
        let mut err = 0.0f64;
        for (k, &want_k) in want.iter().enumerate().take(tr.len() - 250).skip(250) {
            let got = tr.channels(k)[c_idx];
            // The converter removes the trip mean of every channel but wz.
            let w = if c_idx == 5 {
                want_k
            } else {
                want_k - mean_want
            };
            err = err.max((got - w).abs());
        }
        assert!(err < tol, "channel {c_idx}: max error {err}");
    }
}

#[test]
fn the_local_correction_follows_a_frame_error_that_changes_with_time() {
    // The earth frame's heading is off by +12 deg in the first half and -15 deg in the
    // second (as a compass-referenced frame is after the car turns round).
    let d = drive(400.0, 0.4);
    let error = |t: f64| {
        if t < 200.0 {
            12f64.to_radians()
        } else {
            -15f64.to_radians()
        }
    };
    let trip = phone_trip(&d, 0.0, error);
    let c = convert(&trip, &Options::default()).unwrap();
    let tr = &c.trace;
    for (from, to) in [(40.0, 170.0), (240.0, 370.0)] {
        let mut worst = 0.0f64;
        for k in 0..tr.len() {
            if tr.t[k] < from || tr.t[k] > to {
                continue;
            }
            let i = ((tr.t[k] / 0.001).round() as usize).min(d.psi.len() - 1);
            worst = worst.max(wrap(c.heading[k] - d.psi[i] - error(tr.t[k])).abs());
        }
        assert!(
            worst < 3f64.to_radians(),
            "{from}-{to} s: {} deg",
            worst.to_degrees()
        );
    }
    // Without the local correction one offset cannot fit both halves.
    let g = convert(
        &trip,
        &Options {
            local: None,
            ..Options::default()
        },
    )
    .unwrap();
    let k = tr.len() / 4;
    let k2 = 3 * tr.len() / 4;
    let e1 = wrap(g.heading[k] - d.psi[(tr.t[k] / 0.001) as usize] - error(tr.t[k]));
    let e2 = wrap(g.heading[k2] - d.psi[(tr.t[k2] / 0.001) as usize] - error(tr.t[k2]));
    assert!(e1.abs().max(e2.abs()) > 10f64.to_radians(), "{e1} {e2}");
}

#[test]
fn held_out_samples_do_not_shape_the_heading() {
    // Corrupt the acceleration inside one interval: held out, the heading there is what the
    // rest of the drive says.
    let d = drive(240.0, -0.7);
    let mut trip = phone_trip(&d, 0.0, |_| 0.0);
    for (t, v) in trip.accel.t.iter().zip(trip.accel.v.iter_mut()) {
        if (100.0..130.0).contains(t) {
            v[0] += 2.0; // a constant "eastward" acceleration no car could have
        }
    }
    let o = Options::default();
    let held = convert_holding_out(&trip, &o, &[(97.0, 133.0)]).unwrap();
    let k = (115.0 * o.rate_hz) as usize;
    let truth = d.psi[(115.0 / 0.001) as usize];
    assert!(wrap(held.heading[k] - truth).abs() < 2f64.to_radians());
}

#[test]
fn options_out_of_range_are_named() {
    let d = drive(60.0, 0.0);
    let trip = phone_trip(&d, 0.0, |_| 0.0);
    let e = convert(
        &trip,
        &Options {
            cutoff_hz: 30.0,
            ..Options::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("cutoff_hz") && e.contains("30") && e.contains("25"),
        "{e}"
    );
    // No yaw motion at all: the heading cannot be estimated.
    let mut still = trip.clone();
    for v in &mut still.gyro.v {
        v[2] = 0.0;
    }
    let e = convert(&still, &Options::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no yaw motion"), "{e}");
}

#[test]
fn window_mean_averages_the_samples_inside() {
    let mut tr = VehicleTrace::zeros(0.5, 5);
    for k in 0..5 {
        tr.accel[k][0] = k as f64;
        tr.omega[k][2] = -(k as f64);
    }
    let m = window_mean(&tr, 0.5, 1.5).unwrap();
    assert_eq!((m[0], m[5]), (2.0, -2.0));
    assert!(window_mean(&tr, 10.0, 11.0).is_none());
}
