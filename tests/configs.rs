//! Every shipped controller configuration parses and builds both algorithms on the default
//! platform; the embedded default equals `problems/configs/default.toml`.
use std::path::Path;

use washout_cueing::BASELINE_CONFIG_TOML as DEFAULT_CONFIG_TOML;
use washout_cueing::{build, CueingConfig, Mode};
use washout_kinematics::Platform;

#[test]
fn shipped_configs_parse_and_build() {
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
        n += 1;
    }
    assert!(n >= 2, "expected the shipped configs in {}", dir.display());
    let file = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    assert_eq!(file, DEFAULT_CONFIG_TOML);
    let decay = CueingConfig::from_file(&dir.join("mpc-lateral-decay.toml")).unwrap();
    assert!(decay.mpc.reference_decay_s[0].is_infinite());
    assert_eq!(decay.mpc.reference_decay_s[1], 0.5);
    let default = CueingConfig::from_toml_str(DEFAULT_CONFIG_TOML, "default").unwrap();
    assert_eq!(decay.classical, default.classical);
    let predict = CueingConfig::from_file(&dir.join("mpc-predict.toml")).unwrap();
    assert_eq!(
        predict.mpc.reference_trend_s,
        [0.2, 0.4, 0.0, 0.0, 0.0, 0.0]
    );
    assert_eq!(predict.classical, default.classical);
    // The decay-form configs switch the default's linear predictor off.
    for name in [
        "mpc-fitted.toml",
        "mpc-lateral-decay.toml",
        "mpc-predict.toml",
    ] {
        let c = CueingConfig::from_file(&dir.join(name)).unwrap();
        assert!(c.mpc.linear_predictor().is_none(), "{name}");
    }
    assert!(default.mpc.linear_predictor().is_some());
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
    use washout_scenario::ScenarioSet;
    use washout_sim::{load, MotionSource};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = washout_scenario::library(&root.join("problems/scenarios")).unwrap();
    let (training, validation): (Vec<_>, Vec<_>) = files
        .iter()
        .map(|f| (f, load(&MotionSource::scenario(f), None, None).unwrap()))
        .partition(|(_, l)| l.set == ScenarioSet::Training);
    let training: Vec<_> = training.into_iter().map(|(_, l)| l).collect();
    assert!(training.iter().any(|l| l.name.contains("trip 17")));
    // The protocol's validation set: phone trips 20 and 21 and five KITTI drives.
    let mut names: Vec<String> = validation
        .iter()
        .map(|(f, _)| f.file_stem().unwrap().to_string_lossy().into_owned())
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
    let first = &training[0];
    let grid = washout_cueing::mpc::MpcWashout::new(&first.config.mpc, &first.platform, 0.01)
        .unwrap()
        .grid();
    let traces: Vec<_> = training.iter().map(|l| l.trace.clone()).collect();
    let fits = washout_sim::predictor::fit(&traces, &first.config.mpc, &grid);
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
