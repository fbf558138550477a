//! The crate's error type.

use std::time::Duration;

use crate::protocol::ProtocolError;
use crate::RigState;

/// Everything that can go wrong between the cueing loop and the motion base.
///
/// Messages name the value and the limit involved. Errors are cheap to build on the tick path
/// (no allocation) except [`RigError::Io`] and [`RigError::Config`], which only arise at start-up
/// or on an operating-system failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// A configuration value (e.g. a `[hydraulics]` key of the platform file) is invalid.
    #[error("rig config `{key}` = {value}: {reason}")]
    Config {
        /// Dotted key, e.g. `hydraulics.valve_bandwidth_hz`.
        key: String,
        /// The offending value as written.
        value: String,
        /// Why it is rejected (names the limit).
        reason: String,
    },
    /// A setpoint contains NaN or infinity.
    #[error("setpoint of leg {leg} is not finite ({value})")]
    NonFiniteSetpoint {
        /// Leg, 1-based.
        leg: usize,
        /// The value given.
        value: f64,
    },
    /// A setpoint lies outside the cylinder stroke. A real base latches `CMD_RANGE_ERR` and faults.
    #[error("setpoint of leg {leg} = {value:.4} m is outside the stroke [{min:.4}, {max:.4}] m")]
    CommandRange {
        /// Leg, 1-based.
        leg: usize,
        /// Displacement asked for, m.
        value: f64,
        /// Smallest allowed displacement, m.
        min: f64,
        /// Largest allowed displacement, m.
        max: f64,
    },
    /// A time step is not a positive finite number (or exceeds the allowed maximum).
    #[error("time step {dt} s is invalid: must be finite, >= 0 and <= {max} s")]
    BadTimeStep {
        /// The step given, s.
        dt: f64,
        /// The largest step accepted, s.
        max: f64,
    },
    /// A lifecycle request is not possible in the current state.
    #[error("cannot {request} while the rig is {state}")]
    InvalidTransition {
        /// What was asked (`engage`, `park`, `reset`).
        request: &'static str,
        /// The state the rig is in.
        state: RigState,
    },
    /// No feedback from the base for longer than the link's timeout: the link is dead.
    #[error("no feedback from the motion base for {elapsed:?} (timeout {timeout:?})")]
    FeedbackLost {
        /// Time since the last valid response (or since the first command if none arrived).
        elapsed: Duration,
        /// The configured timeout.
        timeout: Duration,
    },
    /// A wire frame could not be decoded.
    #[error("protocol: {0}")]
    Protocol(#[from] ProtocolError),
    /// An operating-system I/O failure (socket, file).
    #[error("{context}: {message}")]
    Io {
        /// What was being done (e.g. `bind 127.0.0.1:0`).
        context: String,
        /// The operating system's message.
        message: String,
    },
}

impl RigError {
    /// Build a [`RigError::Config`].
    pub(crate) fn config(
        key: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> RigError {
        RigError::Config {
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// Build a [`RigError::Io`].
    pub(crate) fn io(context: impl Into<String>, e: &std::io::Error) -> RigError {
        RigError::Io {
            context: context.into(),
            message: e.to_string(),
        }
    }
}
