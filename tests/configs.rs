//! Every shipped controller configuration parses and builds both algorithms on the default
//! platform; the embedded default equals `problems/configs/default.toml`.
use std::path::Path;

use washout::run::DEFAULT_CONFIG_TOML;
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
}
