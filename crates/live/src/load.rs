//! Everything a run needs, resolved from files: the vehicle motion (a scenario, or a recorded
//! drive at a given rate), the platform and the controller configuration, with explicit files
//! taking precedence over the scenario's and the embedded defaults last.
use std::path::{Path, PathBuf};

use washout_cueing::{CueingConfig, CueingError};
use washout_kinematics::{Platform, PlatformError};
use washout_scenario::{read_csv, Scenario, ScenarioError, ScenarioSet, VehicleTrace};

/// Where the vehicle motion comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum MotionSource {
    /// A scenario file, or the embedded default scenario (`None`); its own `rate_hz` applies.
    Scenario(Option<PathBuf>),
    /// A recorded drive (`t,ax,ay,az,wx,wy,wz`) resampled to `rate_hz`.
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// Control rate, Hz.
        rate_hz: f64,
    },
}

impl MotionSource {
    /// A scenario file.
    pub fn scenario(path: &Path) -> Self {
        MotionSource::Scenario(Some(path.to_path_buf()))
    }
}

/// A scenario resolved to everything a run needs.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// Scenario name.
    pub name: String,
    /// The vehicle motion at the tick rate.
    pub trace: VehicleTrace,
    /// The platform.
    pub platform: Platform,
    /// The controller configuration.
    pub config: CueingConfig,
    /// Training or validation (a recording given by itself counts as training).
    pub set: ScenarioSet,
    /// Weight in fits of the MPC's prediction (the scenario's `prediction_weight`; 1 for a
    /// recording given by itself).
    pub prediction_weight: f64,
}

/// Why loading failed; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The scenario or recording.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The platform file.
    #[error(transparent)]
    Platform(#[from] PlatformError),
    /// The controller configuration.
    #[error(transparent)]
    Config(#[from] CueingError),
    /// The platform file's `[hydraulics]` table.
    #[error("{file}: [hydraulics]: {source}")]
    Hydraulics {
        /// The platform file (`<embedded ifv-hydraulic.toml>` for the default).
        file: String,
        /// The problem.
        source: washout_rig::RigError,
    },
}

/// Load the motion, platform and config, with `platform` / `config` (files) taking precedence
/// over the scenario's, and the embedded defaults ([`Platform::default_ifv`],
/// [`CueingConfig::baseline`]) last.
pub fn load(
    source: &MotionSource,
    platform: Option<&Path>,
    config: Option<&Path>,
) -> Result<Loaded, LoadError> {
    let (name, trace, sc_platform, sc_config, set, prediction_weight) = match source {
        MotionSource::Csv { path, rate_hz } => {
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "input".into());
            (
                name,
                read_csv(path, *rate_hz)?,
                None,
                None,
                ScenarioSet::Training,
                1.0,
            )
        }
        MotionSource::Scenario(file) => {
            let sc = match file {
                Some(p) => Scenario::from_file(p)?,
                None => Scenario::default_embedded(),
            };
            let trace = sc.sample()?;
            (
                sc.name.clone(),
                trace,
                sc.platform.clone(),
                sc.config.clone(),
                sc.set,
                sc.prediction_weight,
            )
        }
    };
    let platform_file = platform.map(Path::to_path_buf).or(sc_platform);
    let platform = match &platform_file {
        Some(p) => Platform::from_file(p)?,
        None => Platform::default_ifv(),
    };
    // Every table is checked at load, also the simulated rig's that only `drive --rig sim` uses.
    washout_rig::HydraulicParams::from_platform(&platform).map_err(|source| {
        LoadError::Hydraulics {
            file: platform_file
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "<embedded ifv-hydraulic.toml>".into()),
            source,
        }
    })?;
    let config = match config.map(Path::to_path_buf).or(sc_config) {
        Some(p) => CueingConfig::load(&p)?,
        None => CueingConfig::baseline(),
    };
    Ok(Loaded {
        name,
        trace,
        platform,
        config,
        set,
        prediction_weight,
    })
}
