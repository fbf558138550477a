//! The scenario library: every file loads and samples to plausible values, the embedded default
//! is the lane-change file, and the mixed-drive recording matches its generator.

mod common;

use common::{drives_dir, scenarios_dir};
use washout_scenario::{library, read_csv, Motion, Scenario, DEFAULT_SCENARIO_TOML};

const REQUIRED: [&str; 11] = [
    "accel-0-50.toml",
    "accel-step.toml",
    "braking-60.toml",
    "double-lane-change-80.toml",
    "mixed-drive.toml",
    "multisine.toml",
    "offroad-heave.toml",
    "real-dbd-17.toml",
    "real-dbd-20.toml",
    "real-dbd-21.toml",
    "slalom.toml",
];

#[test]
fn library_lists_the_toml_files_sorted() {
    let files = library(&scenarios_dir()).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted);
    for r in REQUIRED {
        assert!(names.iter().any(|n| n == r), "{r} missing from {names:?}");
    }
    assert!(names.iter().all(|n| n.ends_with(".toml")), "{names:?}");
    assert!(library(&scenarios_dir().join("does-not-exist")).is_err());
}

#[test]
fn every_scenario_loads_and_samples_plausibly() {
    let mut csv_seen = false;
    for path in library(&scenarios_dir()).unwrap() {
        let sc = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            !sc.name.is_empty() && !sc.description.is_empty(),
            "{path:?}"
        );
        assert_eq!(sc.rate_hz, 100.0, "{path:?}");
        if let Motion::Csv(csv) = &sc.motion {
            csv_seen = true;
            assert!(csv.exists(), "{csv:?}");
        }
        let tr = sc.sample().unwrap_or_else(|e| panic!("{e}"));
        assert!(tr.len() >= 500, "{path:?}: {} samples", tr.len());
        assert!((tr.dt - 0.01).abs() < 1e-15);
        let mut peak = [0.0f64; 6];
        for k in 0..tr.len() {
            assert!((tr.t[k] - k as f64 * tr.dt).abs() < 1e-9);
            for (c, v) in tr.channels(k).into_iter().enumerate() {
                assert!(v.is_finite(), "{path:?} sample {k}");
                peak[c] = peak[c].max(v.abs());
            }
        }
        // A ground vehicle: horizontal accelerations within 1 g, vertical (bumps) within
        // 1.5 g, angular rates within 60 deg/s.
        assert!(peak[0] <= 9.81 && peak[1] <= 9.81, "{path:?}: {peak:?}");
        assert!(peak[2] <= 15.0, "{path:?}: {peak:?}");
        assert!(peak[3..].iter().all(|&w| w <= 1.05), "{path:?}: {peak:?}");
        assert!(
            peak.iter().any(|&p| p > 0.5),
            "{path:?}: nothing happens: {peak:?}"
        );
    }
    assert!(csv_seen, "no scenario exercises the CSV path");
}

#[test]
fn embedded_default_is_the_lane_change_file() {
    let file = scenarios_dir().join("double-lane-change-80.toml");
    assert_eq!(
        std::fs::read_to_string(&file).unwrap(),
        DEFAULT_SCENARIO_TOML
    );
    let a = Scenario::default_embedded();
    let b = Scenario::from_file(&file).unwrap();
    assert_eq!(a.motion, b.motion);
    assert_eq!(a.platform, None);
    assert_eq!(a.sample().unwrap(), b.sample().unwrap());
}

#[test]
fn mixed_drive_csv_matches_its_generator() {
    let source = Scenario::from_file(&drives_dir().join("mixed-drive.source.toml")).unwrap();
    assert_eq!(source.rate_hz, 50.0);
    let want = source.sample().unwrap();
    let got = read_csv(&drives_dir().join("mixed-drive.csv"), 50.0).unwrap();
    assert_eq!(
        got.len(),
        want.len(),
        "regenerate with the generate_mixed_drive example"
    );
    for k in 0..got.len() {
        for (a, b) in got.channels(k).iter().zip(want.channels(k)) {
            assert!(
                (a - b).abs() <= 0.5e-4 + 1e-9,
                "sample {k}: csv {a} vs source {b}"
            );
        }
    }
    // Played through the scenario at 100 Hz: twice the samples, the recording's length.
    let sc = Scenario::from_file(&scenarios_dir().join("mixed-drive.toml")).unwrap();
    let tr = sc.sample().unwrap();
    assert_eq!(tr.len(), 2 * got.len() - 1);
    assert!((tr.duration() - 220.0).abs() < 1e-9);
    assert!(tr.duration() >= 180.0, "several minutes");
}
