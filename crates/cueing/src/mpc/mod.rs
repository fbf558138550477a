//! The paper's MPC washout (placeholder until implemented).
use serde::{Deserialize, Serialize};
use washout_kinematics::Platform;

use crate::{CueInput, CueOutput, CueingAlgorithm, CueingError, PlatformMotion, VehicleMotion};

/// MPC parameters.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {}

/// The MPC washout.
pub struct MpcWashout {
    dt: f64,
}

impl MpcWashout {
    /// Build for tick `dt`.
    pub fn new(_cfg: &MpcConfig, _platform: &Platform, dt: f64) -> Result<Self, CueingError> {
        Ok(Self { dt })
    }
}

impl CueingAlgorithm for MpcWashout {
    fn name(&self) -> &'static str {
        "mpc"
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn reset(&mut self, _state: &PlatformMotion, _vehicle: &VehicleMotion) -> Result<(), CueingError> {
        Ok(())
    }
    fn step(&mut self, _input: &CueInput<'_>) -> Result<CueOutput, CueingError> {
        Err(CueingError::Setup("mpc washout not built yet".into()))
    }
}
