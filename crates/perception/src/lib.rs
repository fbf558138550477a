//! Human motion perception for washout: the vestibular models that turn specific force and
//! angular velocity into perceived motion, and the motion actually felt at the driver's head in
//! the cab ([`cab`]).
//!
//! The app runs two [`VestibularModel`]s side by side: one on the vehicle's motion (what the
//! driver would feel in the real vehicle) and one on the simulator's felt motion
//! ([`cab::felt_in_cab`]); the difference of their outputs is the perception error
//! ([`PerceptionTracker`] does both). The false-rotation band of the metric and of the MPC's
//! constraint is defined once in [`false_rotation`]. The MPC
//! builds its prediction model from the same continuous transfer functions
//! ([`VestibularParams::otolith_tf`], [`VestibularParams::canal_tf`]).
//!
//! # Models (per head axis; continuous, discretised exactly with a zero-order hold)
//!
//! Otoliths, specific force in → perceived specific force out:
//!
//! `H_oto(s) = K (τa s + 1) / ((τL s + 1)(τS s + 1))`, DC gain `K`.
//!
//! Semicircular canals, angular velocity in → perceived angular velocity out:
//!
//! `H_scc(s) = τL τa s² / ((τL s + 1)(τa s + 1))`, optionally times `1 / (τS s + 1)`.
//!
//! | model (`model = ...`) | otolith `K, τa, τL, τS` | canals `τL; τa; τS` |
//! |---|---|---|
//! | `telban-cardullo` (default) | 0.4, 10, 5, 0.016 s | 5.73 s; 80 s; none, or 0.005 s with `canal_neural_lag = true` |
//! | `reid-nahon` | 0.4, 13.2, 5.33, 0.66 s | roll 6.1 / pitch 5.3 / yaw 10.2 s; 30 s; 0.1 s |
//! | `young-meiry` | `1.5 (s + 0.076) / ((s + 0.19)(s + 1.5))` (= 0.4, 13.16, 5.26, 0.667 s) | Telban & Cardullo's (no canal model in the source) |
//! | `custom` | from `[custom]` | from `[custom]` |
//!
//! Sources: R. J. Telban, F. M. Cardullo, *Motion cueing algorithm development: human-centered
//! linear and nonlinear approaches*, NASA CR-2005-213747 (2005), parameters as in the public
//! MATMPC driving-simulator example (Bruschetta, Maran, Beghi 2017); L. D. Reid, M. A. Nahon,
//! *Flight simulation motion-base drive algorithms*, UTIAS reports 296/307 (1985–86), parameters as
//! in a public Chalmers Python model; L. R. Young, J. L. Meiry, *A revised dynamic otolith model*,
//! Aerospace Medicine 39 (1968). The default leaves out Telban's 5 ms canal lag (see
//! [`VestibularConfig`] for why).
//!
//! Tilt enters through gravity: the otolith input is the specific force in the head frame
//! `f = Rᵀ (a − g)`, `g = (0, 0, −G)`, so at rest `f = (0, 0, G)` and a sustained tilt or a
//! sustained acceleration is perceived at the DC gain `K`.
#![deny(missing_docs)]

pub mod cab;
mod config;
pub mod false_rotation;
mod model;
mod tracker;

pub use config::{
    CanalParams, CustomVestibular, OtolithParams, VestibularConfig, VestibularModelKind,
    VestibularParams, DEFAULT_ERROR_THRESHOLD,
};
pub use false_rotation::{false_rotation_band, false_rotation_excess, false_rotation_rate};
pub use model::{Perceived, VestibularModel};
pub use tracker::{PerceptionTracker, TrackedPerception};

/// Errors when configuring or running the perception models.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PerceptionError {
    /// A gain or time constant is zero, negative, NaN or infinite.
    #[error("vestibular parameter `{field}` must be positive and finite, got {value}")]
    InvalidParameter {
        /// Which parameter (e.g. `custom.otolith_tau_lead_s`, `custom.canal_tau_long_s[2]`).
        field: String,
        /// The value given.
        value: f64,
    },
    /// `model = "custom"` without a `[custom]` table.
    #[error("vestibular model \"custom\" needs a [custom] table with explicit time constants")]
    MissingCustom,
    /// A `[custom]` table given with a published model (it would be silently ignored).
    #[error(
        "a [custom] vestibular table is only read with model = \"custom\", but model = \"{model}\""
    )]
    UnexpectedCustom {
        /// The configured model.
        model: VestibularModelKind,
    },
    /// `canal_neural_lag` given for a model whose canal lag is fixed by its own parameters.
    #[error(
        "canal_neural_lag applies to the telban-cardullo and young-meiry canals only, not to \
         model = \"{model}\" (reid-nahon has a fixed 0.1 s lag, custom uses canal_tau_neural_s)"
    )]
    NeuralLagNotApplicable {
        /// The configured model.
        model: VestibularModelKind,
    },
    /// The sample time is not a positive finite number.
    #[error("sample time must be positive and finite, got {0} s")]
    BadSampleTime(f64),
    /// An input to the model is NaN or infinite.
    #[error("non-finite perception input {input}[{axis}] = {value}")]
    NonFiniteInput {
        /// `"f"` (specific force), `"w"` (angular velocity) or `"head"` (head point).
        input: &'static str,
        /// Axis 0..3.
        axis: usize,
        /// The value.
        value: f64,
    },
    /// Building or discretising a transfer function failed.
    #[error("vestibular transfer function: {0}")]
    Lti(#[from] washout_lti::LtiError),
}
