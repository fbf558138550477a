//! `washout convert-kitti` end to end: the built binary on a hand-made drive folder (a car at
//! rest on a slope, then accelerating), on bad input, and on a real drive against the
//! committed file when the raw data is beside the repository.
use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{tmp, EXE};
use washout_kinematics::G;
use washout_scenario::read_csv;

fn convert(data: &Path, drive: &str, out: &Path) -> Output {
    Command::new(EXE)
        .args(["convert-kitti", "--data"])
        .arg(data)
        .args(["--drive", drive, "--out"])
        .arg(out)
        .output()
        .expect("the washout binary runs")
}

/// One `oxts.txt` line in the order of the data set's `dataformat.txt` (lat lon alt roll pitch
/// yaw vn ve vf vl vu ax ay az af al au wx wy wz wf wl wu pos_accuracy vel_accuracy navstat
/// numsats posmode velmode orimode), measured (modes not -1).
fn oxts_line(roll: f64, pitch: f64, vf: f64, f: [f64; 3], w: [f64; 3]) -> String {
    format!(
        "49.0 8.4 112.0 {roll} {pitch} 0 0 0 {vf} 0 0 {} {} {} 0 0 0 {} {} {} 0 0 0 0.1 0.05 4 9 5 5 0",
        f[0], f[1], f[2], w[0], w[1], w[2]
    )
}

/// A drive folder `root/drive`: 8 s at about 10 Hz (steps 0.09-0.11 s), at rest for 4 s on a
/// road with 3 deg of roll and the nose 5 deg up, then accelerating at 1.5 m/s^2 forward
/// while turning at 0.1 rad/s. Returns the folder holding it.
fn hand_made_drive(root: &Path, drive: &str) -> PathBuf {
    let dir = root.join(drive);
    std::fs::create_dir_all(&dir).unwrap();
    let (roll, pitch) = (3f64.to_radians(), -5f64.to_radians());
    // Gravity's reaction in the vehicle frame, worked by hand: (-G sin pitch,
    // G sin roll cos pitch, G cos roll cos pitch).
    let g = [
        -G * pitch.sin(),
        G * roll.sin() * pitch.cos(),
        G * roll.cos() * pitch.cos(),
    ];
    let (mut ts, mut ox) = (String::new(), String::new());
    let mut t = 0.0;
    for k in 0..80 {
        let moving = t >= 4.0;
        let (vf, ax, wz) = if moving {
            (1.5 * (t - 4.0), 1.5, 0.1)
        } else {
            (0.0, 0.0, 0.0)
        };
        // a_y = v wz while turning.
        let f = [g[0] + ax, g[1] + vf * wz, g[2]];
        let ns = (t * 1e9f64).round() as i64;
        ts.push_str(&format!(
            "2011-09-26 13:15:{:02}.{:09}\n",
            10 + ns / 1_000_000_000,
            ns % 1_000_000_000
        ));
        ox.push_str(&oxts_line(roll, pitch, vf, f, [0.0, 0.0, wz]));
        ox.push('\n');
        t += 0.1 + 0.01 * [-1.0, 0.0, 1.0][k % 3];
    }
    std::fs::write(dir.join("timestamps.txt"), ts).unwrap();
    std::fs::write(dir.join("oxts.txt"), ox).unwrap();
    root.to_path_buf()
}

#[test]
fn a_hand_made_drive_converts_to_its_motion_without_gravity() {
    let root = tmp("convert-kitti", "hand");
    let data = hand_made_drive(&root, "d1");
    let out = root.join("d1.csv");
    let o = convert(&data, "d1", &out);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("wrote") && stdout.contains("80 frames"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# KITTI raw data, drive d1"), "{text}");
    let tr = read_csv(&out, 50.0).unwrap();
    assert!((tr.dt - 0.02).abs() < 1e-12);
    for k in 0..tr.len() {
        let t = tr.t[k];
        let a = tr.accel[k];
        if t < 3.0 {
            // At rest on the slope: nothing left of gravity.
            assert!(a.iter().all(|x| x.abs() < 1e-3), "t {t}: {a:?}");
        } else if t > 5.0 && t < tr.duration() - 1.0 {
            assert!((a[0] - 1.5).abs() < 1e-3, "t {t}: {a:?}");
            assert!(a[2].abs() < 1e-3, "t {t}: {a:?}");
            // The lateral acceleration ramps with the speed, v wz = 0.15 (t - 4).
            assert!((a[1] - 0.15 * (t - 4.0)).abs() < 2e-3, "t {t}: {a:?}");
            assert!((tr.omega[k][2] - 0.1).abs() < 1e-3, "t {t}");
        }
    }
}

#[test]
fn bad_input_exits_with_a_message_naming_file_line_and_value() {
    let root = tmp("convert-kitti", "bad");
    let data = hand_made_drive(&root, "d2");
    let oxts = data.join("d2/oxts.txt");
    let text = std::fs::read_to_string(&oxts).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[6] = lines[6].replacen("8.4", "8,4", 1);
    std::fs::write(&oxts, lines.join("\n")).unwrap();
    let out = root.join("d2.csv");
    let o = convert(&data, "d2", &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("d2/oxts.txt:7: column 2 (`lon`): `8,4` is not a finite number"),
        "{stderr}"
    );
    assert!(!out.exists());
    let o = convert(&data, "no-such-drive", &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no-such-drive/timestamps.txt"), "{stderr}");
}

#[test]
fn a_real_drive_converts_to_the_committed_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = root.join("../shared/data/kitti-oxts");
    if !data.is_dir() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set and the KITTI drives are missing at {}",
            data.display()
        );
        println!(
            "skipped: no KITTI OXTS drives at {} (the raw data is not in the repository)",
            data.display()
        );
        return;
    }
    let drive = "2011_09_26_drive_0022";
    let out = tmp("convert-kitti", "real.csv");
    let o = convert(&data, drive, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let committed = root.join(format!("problems/drives/kitti-{drive}.csv"));
    let comments = |p: &Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| l.starts_with('#'))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(comments(&out), comments(&committed));
    let (got, want) = (
        read_csv(&out, 50.0).unwrap(),
        read_csv(&committed, 50.0).unwrap(),
    );
    assert_eq!(got.len(), want.len());
    for k in 0..got.len() {
        for (a, b) in got.channels(k).iter().zip(want.channels(k)) {
            assert!((a - b).abs() <= 1e-4 + 1e-9, "sample {k}: {a} vs {b}");
        }
    }
}
