//! The washout application: argument parsing, printing, files and plots over the library crates
//! (the offline loop, metrics and comparisons are in `washout-sim`).
pub mod args;
pub mod bench;
pub mod bound_cmd;
pub mod compare;
pub mod convert_cmd;
pub mod drive;
pub mod emulator_cmd;
pub mod error;
#[cfg(test)]
mod fuzz;
pub mod plot;
pub mod predictor_cmd;
pub mod report;
pub mod run;
pub mod send;
pub mod soak;
pub mod tune;
