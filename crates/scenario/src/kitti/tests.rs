//! Unit tests of the converter's pieces on synthetic input with known answers.

use std::path::Path;

use nalgebra::{Rotation3, Vector3};
use washout_kinematics::G;

use super::gravity::{remove_gravity, rest_specific_force};
use super::*;

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn gravity_of_a_hand_worked_attitude() {
    // sin roll = 0.6 (cos 0.8), sin pitch = 0.28 (cos 0.96): the up direction in the vehicle
    // frame is (-0.28, 0.6 * 0.96, 0.8 * 0.96) = (-0.28, 0.576, 0.768), a unit vector.
    let (roll, pitch) = (0.6f64.asin(), 0.28f64.asin());
    let up = [-0.28, 0.576, 0.768];
    assert!(close(
        rest_specific_force(roll, pitch),
        up.map(|u| G * u),
        1e-12
    ));
    // Standing still with that attitude the accelerometer reads G up: nothing is left.
    assert!(close(
        remove_gravity(up.map(|u| G * u), roll, pitch),
        [0.0; 3],
        1e-12
    ));
    // Accelerating by (1.5, -0.5, 0.2) m/s^2 in the vehicle's axes adds exactly that.
    let f = [G * up[0] + 1.5, G * up[1] - 0.5, G * up[2] + 0.2];
    assert!(close(
        remove_gravity(f, roll, pitch),
        [1.5, -0.5, 0.2],
        1e-12
    ));
    // The data set's signs: left side up (roll > 0) puts gravity's reaction on +y, front
    // down (pitch > 0) on -x; level, all of it on +z.
    assert!(rest_specific_force(0.1, 0.0)[1] > 0.0);
    assert!(rest_specific_force(0.0, 0.1)[0] < 0.0);
    assert!(close(rest_specific_force(0.0, 0.0), [0.0, 0.0, G], 1e-15));
}

#[test]
fn gravity_is_the_rotated_up_vector_of_the_ins_attitude() {
    // R = Rz(yaw) Ry(pitch) Rx(roll) built from rotation matrices: a positive pitch must
    // lower the nose and a positive roll raise the left side (dataformat.txt), and at rest
    // the specific force is R^T (0, 0, G) for any yaw.
    let attitudes: [(f64, f64, f64); 4] = [
        (0.05, 0.02, 1.0),
        (-0.3, 0.4, -2.5),
        (0.7, -0.6, 0.3),
        (-1.2, -1.1, 3.0),
    ];
    for (roll, pitch, yaw) in attitudes {
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), pitch)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), roll);
        let nose = r * Vector3::x();
        let left = r * Vector3::y();
        assert!(nose.z * pitch.signum() < 0.0, "pitch {pitch}: nose {nose}");
        assert!(left.z * roll.signum() > 0.0, "roll {roll}: left {left}");
        let f = r.transpose() * Vector3::new(0.0, 0.0, G);
        assert!(close(
            rest_specific_force(roll, pitch),
            [f.x, f.y, f.z],
            1e-12
        ));
    }
}

#[test]
fn time_stamps_are_read_to_the_nanosecond_across_a_gap_and_midnight() {
    let text = "2011-09-26 23:59:59.900000000\n\
                2011-09-26 23:59:59.999999999\n\
                2011-09-27 00:00:00.5\n\
                2011-09-27 00:00:00.600000001\r\n\
                \n";
    let ts = parse_timestamps(text, Path::new("timestamps.txt")).unwrap();
    assert_eq!(ts.written[0], "2011-09-26 23:59:59.900000000");
    assert_eq!(ts.written[3], "2011-09-27 00:00:00.600000001");
    let want = [0.0, 0.099_999_999, 0.6, 0.700_000_001];
    assert_eq!(ts.t.len(), 4);
    for (got, want) in ts.t.iter().zip(want) {
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
    // The 0.5 s step is a gap, the others are not.
    let (steps, gaps) = frame_steps(&[0, 1, 2, 3], &ts.t);
    assert_eq!(
        gaps,
        vec![Gap {
            after_s: ts.t[1],
            length_s: ts.t[2] - ts.t[1],
            filled: 0,
        }]
    );
    assert!((steps[0] - 0.099_999_999).abs() < 1e-12);
    assert!((steps[1] - 0.700_000_001 / 3.0).abs() < 1e-12);
    assert!((steps[2] - 0.500_000_001).abs() < 1e-12);
    // The calendar: 2012 is a leap year, 2011 is not; 1970-01-01 is day 0.
    let day = 86_400_000_000_000i64;
    assert_eq!(parse_timestamp("1970-01-01 00:00:00").unwrap(), 0);
    assert_eq!(
        parse_timestamp("2012-03-01 00:00:00").unwrap()
            - parse_timestamp("2012-02-28 00:00:00").unwrap(),
        2 * day
    );
    assert_eq!(
        parse_timestamp("2011-03-01 00:00:00").unwrap()
            - parse_timestamp("2011-02-28 00:00:00").unwrap(),
        day
    );
    // 2011-09-26 is 15243 days after 1970-01-01.
    assert_eq!(
        parse_timestamp("2011-09-26 13:15:56.008430997").unwrap(),
        15_243 * day + (13 * 3600 + 15 * 60 + 56) * 1_000_000_000 + 8_430_997
    );
}

#[test]
fn bad_time_stamps_are_errors_naming_file_line_and_value() {
    let p = Path::new("d/timestamps.txt");
    let err = |text: &str| parse_timestamps(text, p).unwrap_err().to_string();
    // (text, what the message must contain)
    let cases = [
        (
            "2011-09-26 13:15:56.0\n2011-09-26 13:15:56,1\n",
            "d/timestamps.txt:2: time stamp `2011-09-26 13:15:56,1`",
        ),
        (
            "2011-09-26 13:15:56.0\n2011-02-30 13:15:56.1\n",
            ":2: time stamp `2011-02-30 13:15:56.1`: day 30",
        ),
        (
            "2011-09-26 13:15:56.0\n2011-09-26 24:00:00.1\n",
            ":2: time stamp `2011-09-26 24:00:00.1`: time 24:00:00 is not a clock time",
        ),
        (
            "2011-09-26 13:15:56.0\n2011-09-26 13:15:56.1234567890\n",
            ":2: time stamp `2011-09-26 13:15:56.1234567890`: fraction",
        ),
        (
            "2011-09-26 13:15:56.2\n2011-09-26 13:15:56.1\n",
            ":2: t = -0.1 s after t = 0 s: not after the previous frame",
        ),
        (
            "2011-09-26 13:15:56.2\n2011-09-26 13:15:56.2\n",
            ":2: t = 0 s after t = 0 s: not after",
        ),
        (
            "2011-09-26 13:15:56.0\n2011-09-26 13:15:56.1\n2011-09-26 13:15:57.6\n",
            ":3: t = 1.6 s after t = 0.1 s: a gap of 1.500 s exceeds the limit 1 s",
        ),
        (
            "2011-09-26 13:15:56.0\n\n2011-09-26 13:15:56.1\n",
            ":2: time stamp ``",
        ),
    ];
    for (text, want) in cases {
        let e = err(text);
        assert!(
            e.starts_with("d/timestamps.txt:") && e.contains(want),
            "{e}"
        );
    }
    let e = err("2011-09-26 13:15:56.0\n");
    assert_eq!(e, "d/timestamps.txt: 1 frames, at least 2 needed");
}

/// One measured `oxts.txt` line with the used columns set and the others plausible.
fn oxts_line(roll: f64, pitch: f64, vf: f64, f: [f64; 3], w: [f64; 3]) -> String {
    let mut v = [0.0f64; 30];
    v[0] = 49.0;
    v[1] = 8.4;
    v[2] = 112.0;
    v[3] = roll;
    v[4] = pitch;
    v[8] = vf;
    v[11..14].copy_from_slice(&f);
    v[17..20].copy_from_slice(&w);
    v[25..30].copy_from_slice(&[4.0, 9.0, 5.0, 5.0, 0.0]);
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn bad_oxts_lines_are_errors_naming_file_line_column_and_value() {
    let p = Path::new("d/oxts.txt");
    let good = oxts_line(0.0, 0.0, 1.0, [0.0, 0.0, G], [0.0; 3]);
    let err = |second: &str| {
        parse_oxts(&format!("{good}\n{second}\n"), p)
            .unwrap_err()
            .to_string()
    };
    let frames = parse_oxts(&format!("{good}\n{good}\n"), p).unwrap();
    assert_eq!(frames.len(), 2);
    assert!(!frames[0].filled);
    assert_eq!(frames[0].f, [0.0, 0.0, G]);
    assert_eq!(frames[0].vf, 1.0);
    // The data set writes its filled-in frames with posmode, velmode and orimode -1.
    let filled = good.replace(
        " 5 5 0",
        " -1.00000000000000 -1.00000000000000 -1.00000000000000",
    );
    assert!(parse_oxts(&format!("{good}\n{filled}\n"), p).unwrap()[1].filled);
    let one = good.replace(" 5 5 0", " -1 5 0");
    assert!(!parse_oxts(&format!("{good}\n{one}\n"), p).unwrap()[1].filled);
    let e = err("1 2 3");
    assert_eq!(e, "d/oxts.txt:2: 3 fields, expected 30");
    let e = err(&good.replacen("8.4", "8.4x", 1));
    assert_eq!(
        e,
        "d/oxts.txt:2: column 2 (`lon`): `8.4x` is not a finite number"
    );
    let e = err(&good.replacen("112", "NaN", 1));
    assert!(e.contains("column 3 (`alt`): `NaN`"), "{e}");
    let e = err(&oxts_line(4.0, 0.0, 1.0, [0.0, 0.0, G], [0.0; 3]));
    assert!(
        e.starts_with("d/oxts.txt:2: column 4 (`roll`): `4` exceeds the limit |3.14"),
        "{e}"
    );
    let e = err(&oxts_line(0.0, 0.0, 1.0, [0.0, 60.0, G], [0.0; 3]));
    assert_eq!(
        e,
        "d/oxts.txt:2: column 13 (`ay`): `60` exceeds the limit |50|"
    );
    let e = err(&oxts_line(0.0, 0.0, 1.0, [0.0, 0.0, G], [0.0, 0.0, -11.0]));
    assert_eq!(
        e,
        "d/oxts.txt:2: column 20 (`wz`): `-11` exceeds the limit |10|"
    );
    let e = parse_oxts(&format!("{good}\n"), p).unwrap_err().to_string();
    assert_eq!(e, "d/oxts.txt: 1 frames, at least 2 needed");
    // The two files must agree on the number of frames.
    let ts = parse_timestamps("2011-09-26 13:15:56.0\n2011-09-26 13:15:56.1\n", p).unwrap();
    let frames = parse_oxts(&format!("{good}\n{good}\n{good}\n"), p).unwrap();
    let e = Drive::from_parts(Path::new("d"), ts, frames)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "d: 2 time stamps but 3 oxts frames");
}

/// Lines of [`synthetic_drive`] the data set "filled in": five at the start, three inside.
const FILLED: [usize; 8] = [0, 1, 2, 3, 4, 150, 151, 152];

/// A drive of about 20 s at irregular times (steps 0.08-0.13 s, one 0.4 s step of the time
/// stamps at 10 s) whose vehicle-frame acceleration and rates are `a(t)`, `w(t)` (t since the
/// first line), under a slowly changing attitude; the [`FILLED`] lines are filled-in frames
/// holding values far from the motion.
fn synthetic_drive(a: impl Fn(f64) -> [f64; 3], w: impl Fn(f64) -> [f64; 3]) -> Drive {
    let mut t = vec![0.0];
    let mut k = 0usize;
    while t[t.len() - 1] < 20.0 {
        let last = t[t.len() - 1];
        let step = if (10.0..10.1).contains(&last) {
            0.4
        } else {
            0.08 + 0.05 * ((k * 7) % 11) as f64 / 10.0
        };
        t.push(last + step);
        k += 1;
    }
    let frames = t
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let (roll, pitch) = (0.05 * (0.3 * t).sin(), -0.04 + 0.002 * t);
            let g = rest_specific_force(roll, pitch);
            let acc = a(t);
            let filled = FILLED.contains(&i);
            Frame {
                roll,
                pitch,
                vf: if filled { 0.0 } else { 5.0 + 0.5 * t },
                f: if filled {
                    [3.0, -3.0, 0.0]
                } else {
                    [acc[0] + g[0], acc[1] + g[1], acc[2] + g[2]]
                },
                w: if filled { [1.0; 3] } else { w(t) },
                filled,
            }
        })
        .collect();
    let timestamps = t
        .iter()
        .map(|t| format!("2011-09-26 13:16:{:012.9}", 10.0 + t))
        .collect();
    Drive {
        dir: "synthetic".into(),
        timestamps,
        t,
        frames,
    }
}

#[test]
fn a_synthetic_drive_converts_to_its_motion_without_the_filled_frames() {
    // Linear functions of time pass linear interpolation exactly and a zero-phase filter of
    // unit DC gain unchanged (its impulse response is symmetric), away from the ends.
    let a = |t: f64| [0.5 - 0.05 * t, 0.1 * t, -0.2 + 0.01 * t];
    let w = |t: f64| [0.001 * t, -0.02, 0.3 - 0.01 * t];
    let drive = synthetic_drive(a, w);
    let c = convert(&drive, &Options::default()).unwrap();
    let d = &c.diagnostics;
    assert_eq!(d.frames, drive.t.len());
    assert_eq!(d.filled, FILLED.len());
    // t = 0 is the first measured frame, line 5.
    let t0 = drive.t[5];
    assert_eq!(d.first_timestamp, drive.timestamps[5]);
    assert_eq!(d.dropped_s, [t0, 0.0]);
    assert!((d.duration_s - (drive.t[drive.t.len() - 1] - t0)).abs() < 1e-12);
    // Two gaps: the time stamps' own 0.4 s step, and the three filled lines.
    assert_eq!(d.gaps.len(), 2, "{:?}", d.gaps);
    assert!((d.gaps[0].length_s - 0.4).abs() < 1e-9);
    assert!((10.0..10.1).contains(&(d.gaps[0].after_s + t0)));
    assert_eq!(d.gaps[0].filled, 0);
    assert!((d.gaps[1].after_s - (drive.t[149] - t0)).abs() < 1e-12);
    assert!((d.gaps[1].length_s - (drive.t[153] - drive.t[149])).abs() < 1e-12);
    assert_eq!(d.gaps[1].filled, 3);
    assert_eq!(d.step_s[2], d.gaps[0].length_s.max(d.gaps[1].length_s));
    assert!(d.step_s[0] >= 0.08 - 1e-12);
    let tr = &c.trace;
    assert!((tr.dt - 0.02).abs() < 1e-15);
    assert_eq!(tr.len(), (d.duration_s / 0.02 + 1e-9).floor() as usize + 1);
    let mut worst = 0.0f64;
    for k in 100..tr.len() - 100 {
        let t = tr.t[k] + t0;
        let (want_a, want_w) = (a(t), w(t));
        for c in 0..3 {
            worst = worst.max((tr.accel[k][c] - want_a[c]).abs());
            worst = worst.max((tr.omega[k][c] - want_w[c]).abs());
        }
        worst = worst.max((c.speed[k] - (5.0 + 0.5 * t)).abs());
    }
    // Gravity is removed at the frames, where the attitude is known: nothing of it is left.
    assert!(worst < 1e-9, "worst {worst}");
}

#[test]
fn gaps_beyond_the_limit_and_drives_without_measurements_are_errors() {
    let mut drive = synthetic_drive(|_| [0.0; 3], |_| [0.0; 3]);
    drive.dir = "d".into();
    // Lines 150-152 filled: a gap of about 0.4 s from line 149 to line 153 (1-based 154).
    let e = |d: &Drive, o: Options| convert(d, &o).unwrap_err().to_string();
    let msg = e(
        &drive,
        Options {
            max_gap_s: 0.39,
            ..Options::default()
        },
    );
    assert!(msg.starts_with("d/oxts.txt:"), "{msg}");
    assert!(msg.contains("exceeds the limit 0.39 s"), "{msg}");
    let last = drive.frames.len() - 1;
    for f in &mut drive.frames[..last] {
        f.filled = true;
    }
    assert_eq!(
        e(&drive, Options::default()),
        "d/oxts.txt: 1 measured frames (the others filled in by the data set), at least 2 needed"
    );
}

#[test]
fn the_low_pass_keeps_slow_motion_and_removes_the_interpolation_corners() {
    // A 1 Hz lateral sine sampled at 10 Hz: after conversion its amplitude is the product of
    // the linear interpolation's sinc^2 and the filter's gain (both close to 1 at 1 Hz), and
    // the 50 Hz output has no step-to-step corners: its second difference is that of a sine.
    let f0 = 1.0;
    let sine = move |t: f64| [0.0, 2.0 * (2.0 * std::f64::consts::PI * f0 * t).sin(), 0.0];
    let mut drive = synthetic_drive(sine, |_| [0.0; 3]);
    // Regular 0.1 s frames for a clean spectrum.
    let n = drive.t.len();
    drive.t = (0..n).map(|k| k as f64 * 0.1).collect();
    for (k, fr) in drive.frames.iter_mut().enumerate() {
        let g = rest_specific_force(fr.roll, fr.pitch);
        fr.f = [g[0], g[1] + sine(k as f64 * 0.1)[1], g[2]];
        fr.filled = false;
    }
    let c = convert(&drive, &Options::default()).unwrap();
    let ay: Vec<f64> = c.trace.accel.iter().map(|a| a[1]).collect();
    let mid = &ay[200..ay.len() - 200];
    let peak = mid.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let x = std::f64::consts::PI * f0 * 0.1;
    let sinc2 = (x.sin() / x).powi(2);
    let gain = Butterworth2::power_gain(5.0, 50.0, f0);
    assert!((peak - 2.0 * sinc2 * gain).abs() < 0.02, "peak {peak}");
    let dt = 0.02;
    let w2 = (2.0 * std::f64::consts::PI * f0).powi(2);
    let curvature = mid
        .windows(3)
        .map(|s| ((s[0] - 2.0 * s[1] + s[2]) / (dt * dt)).abs())
        .fold(0.0f64, f64::max);
    // A sine's |x''| is at most w^2 A; the unfiltered interpolation's corners would reach
    // A w^2 T / dt at every frame (the slope changes by A w^2 T there), 5 times that.
    assert!(curvature < 1.2 * w2 * 2.0, "max |a_y''| {curvature}");
}

#[test]
fn bad_options_are_refused_with_their_range() {
    let drive = synthetic_drive(|_| [0.0; 3], |_| [0.0; 3]);
    let e = |o: Options| convert(&drive, &o).unwrap_err().to_string();
    assert_eq!(
        e(Options {
            rate_hz: 0.5,
            ..Options::default()
        }),
        "option `rate_hz` = 0.5: must be in [1, 1000] Hz"
    );
    assert_eq!(
        e(Options {
            cutoff_hz: 25.0,
            ..Options::default()
        }),
        "option `cutoff_hz` = 25: must be in (0, 25) Hz (Nyquist)"
    );
}

#[test]
fn provenance_names_the_source_licence_and_the_gaps() {
    let drive = synthetic_drive(|_| [0.0; 3], |_| [0.0; 3]);
    let c = convert(&drive, &Options::default()).unwrap();
    let lines = provenance("2011_09_26_drive_0022", &Options::default(), &c.diagnostics);
    let text = lines.join("\n");
    assert!(text.contains("drive 2011_09_26_drive_0022"), "{text}");
    assert!(text.contains("CC BY-NC-SA 3.0"), "{text}");
    assert!(
        text.contains(&format!("{} local time", drive.timestamps[5])),
        "{text}"
    );
    assert!(
        text.contains("8 of them filled in by the data set"),
        "{text}"
    );
    assert!(
        text.contains("2 gaps (steps above 0.15 s) bridged linearly: 0.40 s at "),
        "{text}"
    );
    assert!(lines.iter().all(|l| !l.contains('\n')));
}
