//! Linear time-invariant systems for washout: transfer functions, state-space models and their
//! exact zero-order-hold discretisation.
//!
//! Every filter of the pipeline (washout filters, vestibular models, the MPC's prediction model) is
//! a continuous LTI system written down as in the literature and discretised here *exactly* for a
//! piecewise-constant input: `Ad = exp(A dt)`, `Bd = ∫0^dt exp(A s) ds B`, computed together as the
//! exponential of the augmented matrix `[[A, B], [0, 0]] dt` (Van Loan). No forward Euler anywhere.
//!
//! Stepping a discretised system ([`DiscreteSiso::step`]) touches only memory allocated when it was
//! built, so it can run in the control loop.
#![deny(missing_docs)]

mod discrete;
mod state_space;
mod transfer_function;

pub use discrete::{DiscreteSiso, DiscreteStateSpace};
pub use nalgebra::Complex;
pub use state_space::StateSpace;
pub use transfer_function::TransferFunction;

/// Errors when building or discretising an LTI system.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LtiError {
    /// The denominator polynomial is empty or its leading coefficient is zero.
    #[error("transfer function denominator {0:?} has a zero leading coefficient or is empty")]
    BadDenominator(Vec<f64>),
    /// More zeros than poles: the system is not proper and has no state-space realisation.
    #[error("transfer function is improper: numerator degree {num} > denominator degree {den}")]
    Improper {
        /// Numerator degree.
        num: usize,
        /// Denominator degree.
        den: usize,
    },
    /// A coefficient or matrix entry is NaN or infinite.
    #[error("non-finite coefficient in {0}")]
    NonFinite(&'static str),
    /// Matrix dimensions do not agree.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// The sample time is not a positive finite number.
    #[error("sample time must be positive and finite, got {0} s")]
    BadSampleTime(f64),
    /// `I - Ad` is singular (a pole at s = 0): no finite steady state exists for a constant input.
    #[error("system has an integrator (pole at s = 0): no steady state for a constant input")]
    NoSteadyState,
}
