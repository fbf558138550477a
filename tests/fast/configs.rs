//! The shipped controller configurations by their behaviour: the embedded default parses,
//! validates and runs a scenario in both modes; every file of `problems/configs/` loads, builds
//! both algorithms, and each key it sets is a known key that reaches the loaded configuration
//! with the file's value; files layer over the baseline key by key; the decay-form fit
//! reproduces from the training set.
use std::path::Path;

use washout_cueing::BASELINE_CONFIG_TOML as DEFAULT_CONFIG_TOML;
use washout_cueing::{build, CueingConfig, Mode};
use washout_kinematics::Platform;
use washout_sim::{simulate, SimOptions};

/// The embedded default, as `washout run` uses it without `--config`, parses, validates and
/// runs the default scenario in both modes inside the platform's limits with finite outputs.
#[test]
fn the_embedded_default_parses_validates_and_runs_a_scenario() {
    let cfg = CueingConfig::from_toml_str(DEFAULT_CONFIG_TOML, "default").unwrap();
    assert_eq!(cfg, CueingConfig::baseline());
    cfg.classical.validate().unwrap();
    cfg.mpc.validate().unwrap();
    let mut trace = washout_scenario::Scenario::default_embedded()
        .sample()
        .unwrap();
    // The lane change's first manoeuvre: 4 s.
    let n = (4.0 / trace.dt) as usize;
    trace.t.truncate(n);
    trace.accel.truncate(n);
    trace.omega.truncate(n);
    let platform = Platform::default_ifv();
    for mode in [Mode::Classical, Mode::Mpc] {
        let s = simulate(
            "default",
            &trace,
            &platform,
            &cfg,
            mode,
            &SimOptions::default(),
        )
        .unwrap()
        .summary;
        assert_eq!(s.non_finite_outputs, 0, "{mode}");
        assert_eq!(s.stroke_violations, 0, "{mode}");
        assert_eq!(s.pose_limit_violations, 0, "{mode}");
        assert!(s.max_stroke_fraction > 0.01, "{mode}: the platform moved");
        assert!(s.rmse_perceived_f.iter().all(|v| v.is_finite()), "{mode}");
    }
}

/// `a` and `b` are the same TOML value, numbers compared by value (a file may write `4` where
/// the configuration holds `4.0`).
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::{Array, Float, Integer};
    match (a, b) {
        (Integer(x), Float(y)) | (Float(y), Integer(x)) => *x as f64 == *y,
        (Float(x), Float(y)) => x == y || (x.is_nan() && y.is_nan()),
        (Array(x), Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_value(p, q))
        }
        _ => a == b,
    }
}

/// Every key the file's table `file` sets (dotted path `at`), with its value in the loaded
/// configuration's table `loaded`; collects the keys that are missing or differ.
fn check_keys(file: &toml::Table, loaded: &toml::Table, at: &str, bad: &mut Vec<String>) {
    for (key, value) in file {
        let path = if at.is_empty() {
            key.clone()
        } else {
            format!("{at}.{key}")
        };
        match (value, loaded.get(key)) {
            (toml::Value::Table(f), Some(toml::Value::Table(l))) => check_keys(f, l, &path, bad),
            (v, Some(l)) if same_value(v, l) => {}
            (v, l) => bad.push(format!("{path} = {v} loaded as {l:?}")),
        }
    }
}

/// Every shipped configuration loads and builds both algorithms on the default platform, and
/// each key it sets is a known key applied as written: the loaded configuration holds the
/// file's value under the same key.
#[test]
fn every_shipped_config_loads_and_each_key_it_sets_is_applied() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/configs");
    let platform = Platform::default_ifv();
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let cfg =
            CueingConfig::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for mode in [Mode::Classical, Mode::Mpc] {
            build(mode, &cfg, &platform, 0.01)
                .unwrap_or_else(|e| panic!("{} {mode}: {e}", path.display()));
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let file: toml::Table = toml::from_str(&text).unwrap();
        let loaded = toml::Table::try_from(&cfg).unwrap();
        let mut bad = Vec::new();
        check_keys(&file, &loaded, "", &mut bad);
        assert!(bad.is_empty(), "{}: {bad:#?}", path.display());
        n += 1;
    }
    assert!(n >= 2, "expected the shipped configs in {}", dir.display());
}

/// The key check can fail: a key the configuration does not have, and a value the loaded
/// configuration does not hold, are both reported.
#[test]
fn the_key_check_reports_unknown_keys_and_other_values() {
    let loaded = toml::Table::try_from(CueingConfig::baseline()).unwrap();
    let file: toml::Table = toml::from_str(
        "[mpc]
horizon = 3.0

[classical]
split_hz = 123.0
",
    )
    .unwrap();
    let mut bad = Vec::new();
    check_keys(&file, &loaded, "", &mut bad);
    bad.sort();
    assert_eq!(bad.len(), 2, "{bad:?}");
    assert!(bad[0].starts_with("classical.split_hz = 123.0"), "{bad:?}");
    assert!(
        bad[1].starts_with("mpc.horizon = 3.0 loaded as None"),
        "{bad:?}"
    );
}

/// Clarabel's own time limit must stay off: its solve time includes the data-update timers
/// accumulated over every tick, so any finite limit would turn every solve of a long run into
/// MaxTime (the wall-clock budget of the MPC is the limit instead). The exported QP carries the
/// settings; Clarabel writes an infinite limit as f64::MAX.
#[test]
fn mpc_solver_has_no_clarabel_time_limit() {
    use washout_cueing::{CueInput, VehicleMotion};
    let platform = Platform::default_ifv();
    let cfg = CueingConfig::from_toml_str(DEFAULT_CONFIG_TOML, "default").unwrap();
    let mut alg = build(Mode::Mpc, &cfg, &platform, 0.01).unwrap();
    let _ = alg
        .step(&CueInput {
            now: VehicleMotion::at_rest(),
            dt: 0.01,
            preview: &[],
        })
        .unwrap();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("configs-test");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("qp-{}.json", std::process::id()));
    assert!(alg.export_problem(&path).unwrap());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let limit = json["settings"]["time_limit"].as_f64().unwrap();
    assert!(limit > 1e300, "Clarabel time_limit = {limit} s");
}

/// A config file layers over the embedded baseline key by key: a file without `[classical]`
/// runs the tuned baseline (not the paper's values), a file setting one key changes that key
/// only, nested tables merge, and unknown keys are still errors naming the key.
#[test]
fn config_files_layer_over_the_baseline() {
    let baseline = CueingConfig::baseline();
    let paper = CueingConfig::paper();
    assert_ne!(baseline.classical, paper.classical, "the baseline is tuned");

    let only_mpc = CueingConfig::from_toml_str("[mpc]\nhorizon_s = 3.0\n", "only-mpc").unwrap();
    assert_eq!(only_mpc.classical, baseline.classical);
    assert_eq!(only_mpc.perception, baseline.perception);
    assert_eq!(only_mpc.mpc.horizon_s, 3.0);
    let mut expected = baseline.mpc.clone();
    expected.horizon_s = 3.0;
    assert_eq!(only_mpc.mpc, expected);

    let one_key = CueingConfig::from_toml_str("[classical]\nsplit_hz = 0.7\n", "one").unwrap();
    let mut expected = baseline.classical.clone();
    expected.split_hz = 0.7;
    assert_eq!(one_key.classical, expected);

    let nested =
        CueingConfig::from_toml_str("[mpc.weights]\nperceived_f = [7.0, 7.0, 1.0]\n", "nested")
            .unwrap();
    let mut expected = baseline.mpc.weights.clone();
    expected.perceived_f = [7.0, 7.0, 1.0];
    assert_eq!(nested.mpc.weights, expected);

    assert_eq!(CueingConfig::from_toml_str("", "empty").unwrap(), baseline);
    let e = CueingConfig::from_toml_str("[mpc]\nhorizon = 3.0\n", "typo.toml").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("typo.toml") && msg.contains("horizon"),
        "{msg}"
    );
    // On its own, a file keeps the published values.
    let alone = CueingConfig::from_toml_str_alone("[mpc]\nhorizon_s = 3.0\n", "alone").unwrap();
    assert_eq!(alone.classical, paper.classical);
}

/// `problems/configs/mpc-fitted.toml` is what `washout tune --predictor` fits on the training
/// set (the library without the validation drives), and the fit predicts the training motion
/// better than holding the reference on every channel that moves.
#[test]
fn fitted_predictor_config_reproduces_from_the_training_set() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sets = washout_sim::training::library_sets(&root.join("problems/scenarios")).unwrap();
    assert!(sets.training.iter().any(|l| l.name.contains("trip 17")));
    // The protocol's validation set: phone trips 20 and 21 and five KITTI drives.
    let mut names: Vec<String> = sets
        .validation_files
        .iter()
        .map(|f| washout_sim::compare::stem(f))
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "kitti-2011_09_26_drive_0117",
            "kitti-2011_09_29_drive_0071",
            "kitti-2011_09_30_drive_0027",
            "kitti-2011_09_30_drive_0034",
            "kitti-2011_10_03_drive_0042",
            "real-dbd-20",
            "real-dbd-21",
        ]
    );
    let fits = washout_sim::predictor_fit::fit_decay_training(&sets.training).unwrap();
    let committed =
        CueingConfig::from_file(&root.join("problems/configs/mpc-fitted.toml")).unwrap();
    for (c, f) in fits.iter().enumerate() {
        assert_eq!(
            f.decay_s, committed.mpc.reference_decay_s[c],
            "channel {c}: {f:?}"
        );
        assert_eq!(
            f.trend_s, committed.mpc.reference_trend_s[c],
            "channel {c}: {f:?}"
        );
        assert!(f.error < f.hold_error, "channel {c}: {f:?}");
    }
}
