//! Scenarios for the washout controller: the vehicle motion to be cued, sampled at the tick
//! rate as a [`VehicleTrace`], from a synthetic profile or a CSV recording.
//!
//! # Vehicle frame and units
//! x forward, y left, z up. Accelerations (`ax ay az`) are the vehicle's acceleration WITHOUT
//! gravity, m/s^2 (zero at rest); angular velocities (`wx wy wz`) rad/s (roll, pitch, yaw rate:
//! positive roll lowers the right side, positive pitch lowers the nose, positive yaw turns left).
//! The cueing side forms the specific force `f = a + (0, 0, G)`.
//!
//! # Scenario file (TOML)
//! ```toml
//! name = "ISO 3888-1 double lane change, 80 km/h"   # required
//! description = "..."                              # required
//! platform = "../platforms/ifv-hydraulic.toml"     # optional, relative to this file;
//!                                                  # absent = the default platform
//! config = "../configs/classical.toml"             # optional controller config, relative
//! rate_hz = 100                                    # optional, default 100, [1, 10000]
//! set = "validation"                               # optional: "training" (default) or
//!                                                  # "validation" (never used for tuning)
//! duration_s = 9.0                                 # required for [[profile]], at most
//!                                                  # 7200 (2 h) and 10^7 ticks; for csv
//!                                                  # optional (absent = the recording's length)
//! # the motion: EITHER a recording ...
//! csv = "../drives/mixed-drive.csv"                # relative to this file, see `recording`
//! # ... OR synthetic components, summed:
//! [[profile]]
//! kind = "path"
//! speed_kmh = 80
//! # ...
//! ```
//! Unknown keys are errors. This crate resolves `platform` and `config` to paths but does not
//! read them.
//!
//! # Profile kinds (all parameters SI unless the key says `_deg`, `_kmh` or `_hz`)
//! * `step` — `axis`, `amplitude`, `start_s` (0), `ramp_s` (0), `end_s` (none): see
//!   [`profile::signal::Step`].
//! * `ramp` — `axis`, `start_s`, `end_s`, `from` (0), `to`, `until_s`: [`profile::signal::Ramp`].
//! * `sine` — `axis`, `amplitude`, `frequency_hz`, `phase_deg` (0), `start_s`, `end_s`,
//!   `fade_s`: [`profile::signal::Sine`].
//! * `multisine` — per-axis tables `ax = { frequencies_hz, amplitudes, phases_deg }` (and `ay az
//!   wx wy wz`), `start_s`, `end_s`, `fade_s`: [`profile::signal::Multisine`].
//! * `speed_profile` — `initial_speed[_kmh]`, `[[profile.segments]]` with `at_s`,
//!   `to_speed[_kmh]`, `accel`, `jerk`, `release_jerk`, `taper = "hold" | "linear"`; optional
//!   pitch `pitch_gain_deg_per_ms2`, `pitch_natural_hz`, `pitch_damping`: [`profile::speed`].
//! * `path` — `speed[_kmh]` or `follow_speed_profile = true`, `start_s`, `[[profile.sections]]`
//!   of `type = "straight" | "offset" | "slalom" | "turn" | "corner"`; optional roll
//!   `roll_gain_deg_per_ms2`, `roll_natural_hz`, `roll_damping`: [`profile::path`].
//! * `rough_ground` — `rms`, `band_hz`, `tones`, `seed`, `start_s`, `end_s`, `fade_s`,
//!   `wheelbase` + `speed[_kmh]`, `track_width`, `roll_ratio`: [`profile::ground`].
//! * `bump` — `at_s`, `height`, `duration_s`, `wheelbase` + `speed[_kmh]`: [`profile::ground`].
//!
//! Profile parameters are validated when the scenario is sampled ([`Scenario::sample`]); every
//! rejection is a [`ScenarioError::Param`] naming the dotted key (`profile[1].segments[0].accel`),
//! the value and the limit. The summed trace must stay within |a| <= 50 m/s^2 and
//! |w| <= 10 rad/s.
//!
//! # CSV recordings
//! `t,ax,ay,az,wx,wy,wz`, SI units, non-uniform sampling allowed, linearly resampled to the tick
//! rate; strict validation with line and column in every error: see [`recording`]. The real
//! drives of the library are converted from public data sets by [`dbd`] (a phone's sensors)
//! and [`kitti`] (a GNSS/INS), both through [`filter`] (resampling, zero-phase low-pass).
//!
//! # Limits on the work a file can ask for
//! A motion lasts at most [`MAX_DURATION_S`] (2 h) and has at most [`MAX_TICKS`] (10^7) samples
//! at the tick rate; a CSV file is at most [`recording::MAX_CSV_BYTES`] (512 MiB). Beyond that
//! the file is refused with an error naming it, the value and the limit, before the trace is
//! allocated.
//!
//! # Example
//! ```
//! use washout_scenario::Scenario;
//! let scenario = Scenario::default_embedded();
//! let trace = scenario.sample().unwrap();
//! assert_eq!(trace.dt, 0.01);
//! // At 80 km/h the lateral acceleration is v times the yaw rate.
//! let v = 80.0 / 3.6;
//! for k in 0..trace.len() {
//!     assert!((trace.accel[k][1] - v * trace.omega[k][2]).abs() < 1e-9);
//! }
//! ```
#![deny(missing_docs)]

pub mod dbd;
mod error;
pub mod filter;
pub mod kitti;
mod limits;
pub mod profile;
pub mod recording;
mod scenario;
mod trace;

pub use error::ScenarioError;
pub use limits::MAX_DURATION_S;
pub use profile::{Axis, Component};
pub use recording::{parse_csv, read_csv, to_csv_string, write_csv, write_csv_with};
pub use scenario::{
    library, Motion, Scenario, ScenarioSet, DEFAULT_RATE_HZ, DEFAULT_SCENARIO_TOML,
};
pub use trace::{VehicleTrace, CHANNELS, MAX_ACCEL, MAX_OMEGA, MAX_TICKS};
