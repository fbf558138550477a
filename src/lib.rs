//! The washout application: the offline run, metrics, plots and the command-line entry points.
pub mod bench;
pub mod bound_cmd;
pub mod compare;
pub mod convert_cmd;
pub mod drive;
pub mod emulator_cmd;
pub mod metrics;
pub mod plot;
pub mod run;
pub mod sim;
pub mod tune;
