//! The CSV recorder: every setpoint and feedback sample, read back exactly.

use nalgebra::Vector6;
use washout_kinematics::Platform;
use washout_rig::recorder::CSV_HEADER;
use washout_rig::{Actuator, Recorder, RigState, Setpoint, SimRig};

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("washout-rig-{}-{name}.csv", std::process::id()))
}

#[test]
fn records_every_sample_and_reads_back_exactly() {
    let p = Platform::default_ifv();
    let mut sim = SimRig::new(&p).unwrap();
    sim.force_engaged();
    let path = temp_path("sim");
    let mut rec = Recorder::new(Box::new(sim), &path).unwrap();
    assert_eq!(rec.state(), RigState::Engaged);
    let dt = 0.01;
    let mut sent = Vec::new();
    let mut got = Vec::new();
    for k in 0..50 {
        let t = k as f64 * dt;
        let sp = Setpoint {
            displacement: Vector6::from_fn(|i, _| 0.01 * (t + i as f64).sin()),
            velocity: Vector6::from_fn(|i, _| 0.01 * (t + i as f64).cos()),
        };
        rec.send(&sp).unwrap();
        got.push(rec.poll(dt).unwrap());
        sent.push(sp);
    }
    rec.flush().unwrap();
    assert_eq!(rec.rows(), 50);
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().next().unwrap(), CSV_HEADER);
    let mut r = csv::Reader::from_path(&path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let mut expect = vec!["t".to_string(), "state".to_string()];
    for prefix in ["sp_v", "sp_dv", "fb_v"] {
        for i in 1..=6 {
            expect.push(format!("{prefix}{i}"));
        }
    }
    expect.push("faults".into());
    assert_eq!(header, expect);
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 50);
    let mut t = 0.0;
    for (k, row) in rows.iter().enumerate() {
        t += dt;
        let f = |j: usize| row[j].parse::<f64>().unwrap();
        assert_eq!(f(0), t);
        assert_eq!(&row[1], "engaged");
        for i in 0..6 {
            assert_eq!(f(2 + i), sent[k].displacement[i]);
            assert_eq!(f(8 + i), sent[k].velocity[i]);
            assert_eq!(f(14 + i), got[k].displacement[i]);
        }
        assert_eq!(&row[20], "0");
    }
    let _ = std::fs::remove_file(&path);
}

#[test]
fn standalone_recorder_is_an_ideal_rig_and_logs_errors() {
    let p = Platform::default_ifv();
    let path = temp_path("ideal");
    let mut rec = Recorder::standalone(&p, &path).unwrap();
    rec.engage().unwrap();
    let sp = Setpoint::hold(Vector6::repeat(0.02));
    rec.send(&sp).unwrap();
    let fb = rec.poll(0.01).unwrap();
    assert_eq!(fb.displacement, sp.displacement);
    let pose = fb.pose.unwrap();
    assert!((p.displacements(&pose) - sp.displacement).amax() < 1e-9);
    assert!(rec.poll(f64::NAN).is_err());
    let inner = rec.into_inner().unwrap();
    assert_eq!(inner.name(), "ideal");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    assert!(lines[1].starts_with("0.01,engaged,0.02,"));
    let err: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(err[1], "error");
    assert!(err[14..20].iter().all(|v| *v == "NaN"));
    assert!(Recorder::standalone(&p, "/nonexistent-dir/x.csv")
        .unwrap_err()
        .to_string()
        .contains("/nonexistent-dir/x.csv"));
    let _ = std::fs::remove_file(&path);
}
