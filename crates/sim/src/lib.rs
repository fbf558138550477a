//! Evaluation of washout algorithms, everything a library user composes without the CLI:
//! * [`load`](mod@load): a scenario or recorded drive with its platform and controller configuration
//!   (defined in `washout-live`, which the live loop shares, and re-exported here);
//! * [`closed_loop`]: the offline closed loop (cueing algorithm → true inverse kinematics →
//!   motion felt in the cab → perceived motion of vehicle and simulator) and its
//!   [`record::TickRecord`] time series;
//! * [`metrics`]: the figures of merit of a run ([`metrics::Summary`]);
//! * [`compare`]: cueing modes over a scenario library, on a few threads ([`parallel`]);
//! * [`bound`]: the clairvoyant lower bound of a vehicle motion prepared for
//!   [`washout_cueing::bound`].
//!
//! The offline closed loop replays a host's preview through the live loop's preview channel
//! ([`washout_live::preview`]).
#![deny(missing_docs)]

pub mod bound;
pub mod closed_loop;
pub mod compare;
pub mod metrics;
pub mod parallel;
pub mod predictor;
pub mod record;

pub use closed_loop::{simulate, SimError, SimOptions, SimResult};
pub use metrics::Summary;
pub use record::TickRecord;
pub use washout_live::load;
pub use washout_live::load::{LoadError, Loaded, MotionSource};

/// `error` prefixed with the file it concerns, unless its message already starts with it.
pub fn in_file(file: &std::path::Path, error: &dyn std::fmt::Display) -> String {
    let msg = error.to_string();
    let name = file.display().to_string();
    if msg.starts_with(&name) {
        msg
    } else {
        format!("{name}: {msg}")
    }
}
