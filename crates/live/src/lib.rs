//! The live loop of washout: everything `washout drive` runs between the files and the motion
//! base, without argument parsing or printing.
//!
//! * the tick: [`pipeline`] (cueing → pose guard → inverse kinematics → supervisor →
//!   feed-forward, independent of timing and I/O), with the controlled stop ([`stop`]), the
//!   pose guard ([`guard`]) and the preview channel ([`preview`]: the host's prediction of the
//!   vehicle's motion, its staleness, time alignment, consistency check and blending);
//! * the drive: [`drive`] (engage → drive → wash out → park, set up from a [`DriveConfig`]),
//!   its pacing and timing statistics ([`timing`], [`stats`]), the control port ([`control`]),
//!   the operator console ([`console`]), the motion base ([`rig_url`]) and the end-of-drive
//!   figures ([`report`], [`summary`]);
//! * the vehicle input: [`input`] (a replayed scenario or a UDP stream) in the wire
//!   [`formats`] (one module per format, decoder and encoder side by side);
//! * [`load`](mod@load): a scenario or recorded drive with its platform and controller configuration;
//! * [`log`](mod@log): the process's log writer, which never blocks or panics on a slow or broken
//!   stderr;
//! * [`send`]: playing a drive over UDP in real time as a vehicle simulator would;
//! * [`soak`]: the live loop's reliability suite, driving the `washout` binary's own commands;
//! * [`error`]: the typed errors ([`LiveError`]).
#![deny(missing_docs)]

pub mod config;
pub mod console;
pub mod control;
pub mod drive;
pub mod error;
pub mod formats;
pub mod guard;
pub mod input;
pub mod load;
pub mod log;
pub mod pipeline;
pub mod preview;
pub mod report;
pub mod rig_url;
mod secret;
pub mod send;
pub mod soak;
pub mod stats;
pub mod stop;
pub mod summary;
pub mod timing;

pub use config::DriveConfig;
pub use drive::Drive;
pub use error::{DriveFailure, LiveError};
pub use load::{load, LoadError, Loaded, MotionSource};
