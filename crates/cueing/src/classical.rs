//! The paper's classical washout (placeholder until implemented).
use serde::{Deserialize, Serialize};
use washout_kinematics::Platform;

use crate::{CueInput, CueOutput, CueingAlgorithm, CueingError, PlatformMotion, VehicleMotion};

/// Classical washout parameters.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassicalConfig {}

/// The classical washout.
pub struct ClassicalWashout {
    dt: f64,
}

impl ClassicalWashout {
    /// Build for tick `dt`.
    pub fn new(_cfg: &ClassicalConfig, _platform: &Platform, dt: f64) -> Result<Self, CueingError> {
        Ok(Self { dt })
    }
}

impl CueingAlgorithm for ClassicalWashout {
    fn name(&self) -> &'static str {
        "classical"
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn reset(&mut self, _state: &PlatformMotion, _vehicle: &VehicleMotion) -> Result<(), CueingError> {
        Ok(())
    }
    fn step(&mut self, _input: &CueInput<'_>) -> Result<CueOutput, CueingError> {
        Err(CueingError::Setup("classical washout not built yet".into()))
    }
}
