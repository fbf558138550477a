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
    assert_eq!(
        default.mpc.reference_trend_s, [0.0; 6],
        "the default holds the reference"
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
