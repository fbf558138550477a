//! Scenario files: what the vehicle does, at which rate, on which platform, with which
//! controller configuration. The format is described in the crate docs.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{ParamError, ScenarioError};
use crate::limits::{check_rate, check_ticks, MAX_DURATION_S};
use crate::profile::{synthesize, Component};
use crate::recording::read_csv;
use crate::trace::VehicleTrace;

/// TOML text of the built-in default scenario (ISO 3888-1 double lane change at 80 km/h).
pub const DEFAULT_SCENARIO_TOML: &str =
    include_str!("../../../problems/scenarios/double-lane-change-80.toml");

/// Default tick rate, Hz.
pub const DEFAULT_RATE_HZ: f64 = 100.0;

/// Where the motion of a scenario comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// A CSV recording (path resolved against the scenario file's directory).
    Csv(PathBuf),
    /// Synthetic profile components, summed.
    Profile(Vec<Component>),
}

/// Which side of the evaluation protocol a scenario is on (problems/scenarios/README.md, "Real drives and the protocol"): every tuning
/// choice is made on the training set; the validation set is only reported on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ScenarioSet {
    /// Used for tuning and choices (the default).
    #[default]
    Training,
    /// Never used for any tuning choice; reported on.
    Validation,
}

impl std::fmt::Display for ScenarioSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ScenarioSet::Training => "training",
            ScenarioSet::Validation => "validation",
        })
    }
}

/// A parsed scenario. Paths are resolved against the scenario file's directory; the platform
/// and controller config files are not read here.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What the scenario represents.
    pub description: String,
    /// The scenario file (`<embedded>` or `<string>` when not read from a file); used in errors.
    pub source: PathBuf,
    /// Platform file; `None` means the default platform.
    pub platform: Option<PathBuf>,
    /// Controller configuration file; `None` means the controller's defaults.
    pub config: Option<PathBuf>,
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Duration, s: required for a synthetic profile; for a CSV recording `None` means the
    /// recording's length and a value truncates it (longer than the recording is an error).
    pub duration_s: Option<f64>,
    /// The vehicle motion.
    pub motion: Motion,
    /// Training or validation (key `set`, default training).
    pub set: ScenarioSet,
    /// Weight of this drive's samples in fits of the MPC's reference prediction (key
    /// `prediction_weight`, in [0, 1], default 1). A recording whose accelerations were
    /// high-passed by its source (a phone's attitude filter) is no evidence of how long an
    /// acceleration lasts and sets 0.
    pub prediction_weight: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    description: String,
    #[serde(default)]
    platform: Option<String>,
    #[serde(default)]
    config: Option<String>,
    #[serde(default)]
    rate_hz: Option<f64>,
    #[serde(default)]
    duration_s: Option<f64>,
    #[serde(default)]
    csv: Option<String>,
    #[serde(default)]
    profile: Option<Vec<Component>>,
    #[serde(default)]
    set: ScenarioSet,
    #[serde(default)]
    prediction_weight: Option<f64>,
}

impl Scenario {
    /// Reads and parses a scenario file.
    ///
    /// # Errors
    /// [`ScenarioError::Io`], [`ScenarioError::Toml`] or [`ScenarioError::Param`].
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::parse(&text, base, path)
    }

    /// Parses scenario TOML; relative paths in it are resolved against `base_dir`.
    ///
    /// # Errors
    /// [`ScenarioError::Toml`] or [`ScenarioError::Param`] (path `<string>`).
    pub fn from_toml_str(text: &str, base_dir: &Path) -> Result<Self, ScenarioError> {
        Self::parse(text, base_dir, Path::new("<string>"))
    }

    /// The built-in default: [`DEFAULT_SCENARIO_TOML`], the ISO 3888-1 double lane change at
    /// 80 km/h (synthetic, default platform).
    ///
    /// # Panics
    /// Never: the embedded text is checked by the crate's tests.
    pub fn default_embedded() -> Self {
        let base = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../problems/scenarios"
        ));
        Self::parse(DEFAULT_SCENARIO_TOML, base, Path::new("<embedded>"))
            .expect("the embedded default scenario parses (tested)")
    }

    fn parse(text: &str, base_dir: &Path, source: &Path) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError::Toml {
            path: source.to_path_buf(),
            message: e.to_string(),
        })?;
        let err = |e: ParamError| e.at(source);
        let rate_hz = raw.rate_hz.unwrap_or(DEFAULT_RATE_HZ);
        check_rate(rate_hz).map_err(err)?;
        if let Some(d) = raw.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
                return Err(err(ParamError::new(
                    "duration_s",
                    d,
                    format!("must be in (0, {MAX_DURATION_S}] s"),
                )));
            }
        }
        let prediction_weight = raw.prediction_weight.unwrap_or(1.0);
        if !(0.0..=1.0).contains(&prediction_weight) {
            return Err(err(ParamError::new(
                "prediction_weight",
                prediction_weight,
                "must be in [0, 1]",
            )));
        }
        let resolve = |p: &str| base_dir.join(p);
        let motion = match (raw.csv, raw.profile) {
            (Some(csv), None) => Motion::Csv(resolve(&csv)),
            (None, Some(profile)) => {
                if profile.is_empty() {
                    return Err(err(ParamError::new(
                        "profile",
                        "[]",
                        "needs at least one component",
                    )));
                }
                if raw.duration_s.is_none() {
                    return Err(err(ParamError::new(
                        "duration_s",
                        "(missing)",
                        "required for a synthetic profile",
                    )));
                }
                Motion::Profile(profile)
            }
            (Some(csv), Some(_)) => {
                return Err(err(ParamError::new(
                    "csv",
                    csv,
                    "give either `csv` or `[[profile]]`, not both",
                )))
            }
            (None, None) => {
                return Err(err(ParamError::new(
                    "csv",
                    "(missing)",
                    "the motion is missing: give `csv = \"...\"` or `[[profile]]` components",
                )))
            }
        };
        Ok(Scenario {
            name: raw.name,
            description: raw.description,
            source: source.to_path_buf(),
            platform: raw.platform.as_deref().map(resolve),
            config: raw.config.as_deref().map(resolve),
            rate_hz,
            duration_s: raw.duration_s,
            set: raw.set,
            prediction_weight,
            motion,
        })
    }

    /// Tick length, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Samples the vehicle motion at the tick rate: `t_k = k dt` for
    /// `k = 0 ..= floor(duration_s / dt)`.
    ///
    /// # Errors
    /// [`ScenarioError::Param`] for a bad profile parameter (named by its dotted key),
    /// the CSV errors of [`read_csv`], [`ScenarioError::TraceOutOfRange`] when the summed profile
    /// exceeds the plausibility limits.
    pub fn sample(&self) -> Result<VehicleTrace, ScenarioError> {
        // The fields are public: re-check what parsing checked.
        check_rate(self.rate_hz).map_err(|e| e.at(&self.source))?;
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
                return Err(ParamError::new(
                    "duration_s",
                    d,
                    format!("must be in (0, {MAX_DURATION_S}] s"),
                )
                .at(&self.source));
            }
        }
        let dt = self.dt();
        let ticks = |d: f64| (d / dt + 1e-9).floor() as usize + 1;
        if let Some(d) = self.duration_s {
            check_ticks(d, self.rate_hz, &self.source)?;
        }
        let trace = match &self.motion {
            Motion::Profile(components) => {
                let d = self.duration_s.ok_or_else(|| {
                    ParamError::new(
                        "duration_s",
                        "(missing)",
                        "required for a synthetic profile",
                    )
                    .at(&self.source)
                })?;
                synthesize(components, dt, ticks(d)).map_err(|e| e.at(&self.source))?
            }
            Motion::Csv(path) => {
                let mut trace = read_csv(path, self.rate_hz)?;
                if let Some(d) = self.duration_s {
                    let n = ticks(d);
                    if n > trace.len() {
                        return Err(ParamError::new(
                            "duration_s",
                            d,
                            format!(
                                "longer than the recording {} ({} s)",
                                path.display(),
                                trace.duration()
                            ),
                        )
                        .at(&self.source));
                    }
                    trace.truncate(n);
                }
                trace
            }
        };
        trace.check_limits(&self.source)?;
        Ok(trace)
    }
}

/// The scenario files (`*.toml`) of `dir`, sorted by path.
///
/// # Errors
/// [`ScenarioError::Io`] when the directory cannot be read.
pub fn library(dir: &Path) -> Result<Vec<PathBuf>, ScenarioError> {
    let io = |source| ScenarioError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.is_file() && path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}
