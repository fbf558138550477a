//! The error of an invalid `[mpc]` value, shared by the configuration and the predictor.
use crate::CueingError;

/// [`CueingError::Config`] for the key `mpc.{field}` with `value`: `reason`.
pub(crate) fn cfg_err(field: &str, value: impl std::fmt::Debug, reason: &str) -> CueingError {
    CueingError::Config {
        field: format!("mpc.{field}"),
        value: format!("{value:?}"),
        reason: reason.into(),
    }
}
