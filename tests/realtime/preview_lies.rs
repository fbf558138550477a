//! End to end on loopback with the real binary: `washout send --preview-lie-surge` (every
//! preview promises a surge from 0.3 s ahead on that never comes, the vehicle at rest) into
//! `washout drive --udp-input wvm1://... --mode mpc --rig record:FILE`. The recorded setpoints,
//! through an independent forward kinematics, stay within 10 % of the stroke and 2 deg of tilt,
//! and the drive's summary (stdout and `--summary-json`) counts the broken promises and the
//! inconsistent ticks, with the preview never used.
use crate::common;

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use common::{summary_number, DriveProc, EXE};
use washout_kinematics::{FkOptions, Platform, Pose};

static ONE_DRIVE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn tmp(name: &str) -> PathBuf {
    common::tmp("preview_lies", name)
}

/// The vehicle at rest for `secs` s at 100 Hz, as a motion CSV.
fn rest_csv(test: &str, secs: f64) -> PathBuf {
    let mut text = String::from("t,ax,ay,az,wx,wy,wz\n");
    for k in 0..=(secs * 100.0).round() as usize {
        text.push_str(&format!("{:.2},0,0,0,0,0,0\n", k as f64 * 0.01));
    }
    let path = tmp(&format!("{test}-rest.csv"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Largest stroke fraction of any leg, largest tilt (deg, roll and pitch combined) and largest
/// |x| (m) of the recorded setpoints, and the number of rows.
fn recorded_extremes(csv: &Path, platform: &Platform) -> (f64, f64, f64, usize) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let sp: Vec<usize> = (1..=6).map(|i| col(&format!("sp_v{i}"))).collect();
    let (mut stroke, mut tilt, mut x, mut rows) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    let mut pose = Pose::default();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let d = nalgebra::Vector6::from_iterator(
            sp.iter()
                .map(|&i| f[i].parse::<f64>().unwrap_or_else(|_| panic!("{line}"))),
        );
        for v in d.iter() {
            stroke = stroke.max(platform.stroke_fraction(*v));
        }
        pose = platform
            .forward_kinematics(&d, &pose, &FkOptions::default())
            .unwrap_or_else(|e| panic!("forward kinematics of {line}: {e:?}"))
            .pose;
        tilt = tilt.max(pose.roll.hypot(pose.pitch).to_degrees());
        x = x.max(pose.x.abs());
        rows += 1;
    }
    (stroke, tilt, x, rows)
}

/// One lying drive: 6 s of the vehicle at rest with previews promising `surge` m/s² from
/// 0.3 s ahead.
fn lying_drive(surge: f64) {
    // One real-time drive at a time.
    let _one = ONE_DRIVE.lock().unwrap_or_else(|e| e.into_inner());
    let name = format!("lie-{surge}");
    let platform_file = common::fast_platform_file(tmp(&format!("{name}-platform.toml")));
    let platform = Platform::from_file(&platform_file).unwrap();
    let rest = rest_csv(&name, 6.0);
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let url = format!("wvm1://{addr}");
    let rec = tmp(&format!("{name}.csv"));
    let rig = format!("record:{}", rec.display());
    let json = tmp(&format!("{name}-summary.json"));
    let mut drive = DriveProc::start(
        &[
            "--udp-input",
            &url,
            "--rig",
            &rig,
            "--mode",
            "mpc",
            "--duration-s",
            "7",
            "--summary-json",
            json.to_str().unwrap(),
        ],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(10));
    let sent = Command::new(EXE)
        .args(["send", "--to", &addr, "--rate", "100", "--preview-s", "2"])
        .args(["--preview-lie-surge", &surge.to_string()])
        .args(["--preview-lie-ahead-s", "0.3"])
        .arg("--input")
        .arg(&rest)
        .output()
        .unwrap();
    assert!(
        sent.status.success(),
        "{}",
        String::from_utf8_lossy(&sent.stderr)
    );
    let (status, _, out, err) = drive.finish(Duration::from_secs(30));
    assert!(status.success(), "{status}\n{out}\n{err}");
    println!("{surge} m/s²:\n{out}");
    let (stroke, tilt, x, rows) = recorded_extremes(&rec, &platform);
    println!("recorded {rows} rows: stroke {stroke:.4}, tilt {tilt:.3} deg, |x| {x:.4} m");
    assert!(rows >= 600, "{rows} rows");
    assert!(stroke <= 0.10, "stroke fraction {stroke}\n{out}");
    assert!(tilt <= 2.0, "tilt {tilt} deg\n{out}");
    // About 6 s of previews, every one a liar: from the first broken promise (0.5 s in) on,
    // every tick.
    assert!(summary_number(&out, "input:", "accepted") >= 500.0, "{out}");
    assert!(
        summary_number(&out, "preview:", "datagrams") >= 100.0,
        "{out}"
    );
    let inconsistent = summary_number(&out, "preview:", "inconsistent ticks");
    let broken = summary_number(&out, "preview:", "broken promises");
    assert!(inconsistent >= 400.0, "{out}");
    assert!(broken >= 400.0, "{out}");
    assert_eq!(summary_number(&out, "preview:", "used ticks"), 0.0, "{out}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["preview_inconsistent_ticks"].as_f64(), Some(inconsistent));
    assert_eq!(s["preview_broken_promises"].as_f64(), Some(broken));
    assert_eq!(s["preview_used_ticks"].as_f64(), Some(0.0));
}

#[test]
fn a_preview_promising_five_m_s2_that_never_comes_is_caught() {
    lying_drive(5.0);
}

#[test]
fn a_preview_promising_fifty_m_s2_that_never_comes_is_caught() {
    lying_drive(50.0);
}
