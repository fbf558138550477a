//! The washout application: the offline run, metrics, plots and the command-line entry points.
pub mod run;
