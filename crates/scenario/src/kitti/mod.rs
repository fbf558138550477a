//! Converter of the KITTI raw OXTS drives (a VW Passat B6 with an OXTS RT3003 GNSS/INS, about
//! 10 Hz) to scenario recordings `t,ax,ay,az,wx,wy,wz` in the vehicle frame.
//!
//! # Input (one drive folder, e.g. `2011_09_26_drive_0022/`)
//! * `timestamps.txt`: one time stamp a frame, local time with nanosecond digits
//!   (`2011-09-26 13:15:56.008430997`). The spacing is irregular (0.06-0.13 s in the 13 drives,
//!   mean about 0.104 s).
//! * `oxts.txt`: one frame a line, in the order of the time stamps, 30 numbers separated by
//!   spaces ([`OXTS_COLUMNS`], the data set's `dataformat.txt`). Used: `roll` (rad, positive =
//!   left side up), `pitch` (rad, positive = front down), `vf` (forward speed parallel to the
//!   earth's surface, m/s; only for [`Conversion::speed`]), `ax ay az` (specific force in the
//!   vehicle frame x front, y left, z up, m/s^2, **gravity included**: `az` about +9.8 at
//!   rest), `wx wy wz` (angular rate about the vehicle's axes, rad/s), and `posmode velmode
//!   orimode`: all three -1 ([`FILLED_MODE`]) mark a frame that the data set's
//!   synchronisation filled in where the INS packet was missing, interpolated linearly
//!   between the measured frames around it or extrapolated before the first (every value a
//!   straight line, e.g. 2011_09_30_drive_0020 starts with 12 of them). 9 of the 13 drives
//!   have such frames: single ones, and runs of 12-16 frames (1.1-1.8 s).
//!
//! # Output: the project's vehicle motion
//! The scenario CSV holds the vehicle's acceleration **without** gravity in its own axes and
//! its angular velocity (zero at rest, on any slope); the cueing side forms the specific force
//! `a + (0, 0, G)` as for a level road, as for the synthetic profiles and the phone drives
//! ([`crate::dbd`]). The rates need no conversion: the data set's axes and signs are the
//! project's (positive roll lowers the right side, positive pitch lowers the nose, positive
//! yaw turns left).
//!
//! # Method ([`convert`])
//! 1. **Time.** Each time stamp is read as a clock time to the nanosecond
//!    ([`parse_timestamp`]; the date counts, so a drive over midnight is continuous). Times
//!    must increase strictly and by at most [`MAX_GAP_S`] (1 s) a line.
//! 2. **Measured frames.** Filled-in frames are dropped: they are not measurements, and the
//!    extrapolated ones at a drive's start invent motion. `t = 0` is the first measured
//!    frame; the output ends at the last. Two consecutive measured frames more than
//!    [`GAP_STEP_S`] apart (1.5 nominal frames) are a gap, bridged by the linear interpolation
//!    of step 4 (inside a gap that is what the data set's own filling did) and listed with its
//!    length in [`Diagnostics::gaps`] and the CSV's comment lines; a gap above
//!    [`Options::max_gap_s`] (2 s) is an error.
//! 3. **Gravity.** Per measured frame, `a = f - G u(roll, pitch)` with `u = (-sin pitch,
//!    sin roll cos pitch, cos roll cos pitch)` the up direction in the vehicle frame
//!    ([`gravity`], derivation there). Checked on the data: standing still the result is 0
//!    within 0.01 m/s^2 on average, also on a slope (2011_09_30_drive_0034 stops with the
//!    nose 4.5 deg up: `ax` reads +0.77 m/s^2 with gravity, +0.003 without).
//! 4. **Resampling.** `a`, `w` and `vf` are interpolated linearly onto `t_k = k / rate_hz`
//!    (50 Hz, the rate of the phone drives).
//! 5. **Low-pass.** Every channel goes through the second-order Butterworth low-pass run
//!    forward and backward ([`crate::filter::Butterworth2`], zero phase, gain
//!    `1 / (1 + (f/fc)^4)`, -6 dB at `fc`), `fc = 5 Hz`: the source's Nyquist frequency. It
//!    removes the corners the linear interpolation puts at every frame (their images lie
//!    around 10 Hz and its multiples) and passes what the frames resolve. The linear
//!    interpolation itself attenuates as `sinc^2(f T)` (`T` about 0.1 s: -1.4 dB at 2 Hz,
//!    -3.7 dB at 3 Hz), so with the frames' own aliasing nothing above about 3-4 Hz is the
//!    vehicle's motion: driving manoeuvres and the body's pitch and roll modes (1-2 Hz) are.
//! 6. No offset is removed: the INS is calibrated (the rest residual above) and the drives do
//!    not start and end at rest.
//!
//! # Checks (tests in `crates/scenario/tests/kitti.rs`, all 13 drives)
//! * Turns (`|wz| > 0.05 rad/s`, raw `vf > 2 m/s`): the converted `a_y` follows `vf wz`, the
//!   centripetal acceleration of the INS's own speed: correlation 0.81-0.996 per drive (the
//!   lowest on 2011_09_29_drive_0071, a slow drive whose turns peak at 0.4 m/s^2; 0.99 pooled
//!   over the drives), least-squares ratio `a_y / (vf wz)` 0.98-1.05.
//! * Braking (raw `vf` falling at every measured frame, without a gap, for at least 2 s and by
//!   more than 1.5 m/s; 102 segments): the mean `a_x` is negative on every one and equals the
//!   mean rate of change of `vf` (median ratio 0.99); 2 segments are off by more than 20 %,
//!   where GNSS corrections move the speed (2011_09_30_drive_0028 near 90 and 110 s).
//! * Standstill (raw `vf` below 0.03 m/s for 1 s on either side; four drives): the converted
//!   acceleration's mean is within 0.006 m/s^2 of 0 on every axis, its largest magnitude
//!   0.04 m/s^2, on roads tilted by up to 4.5 deg.
//!
//! # Caveats
//! 10 Hz frames: nothing above about 4 Hz is real. The INS speed has a few GNSS correction
//! jumps (above), so it is compared with the accelerations over segments, never
//! differentiated frame by frame. Speed and accelerations are partly integrated from the same
//! sensors: the turn check (`a_y` against `vf wz`, a rate gyro and a speed) is the stronger one.

pub mod gravity;
mod read;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

pub use read::{
    parse_oxts, parse_timestamp, parse_timestamps, Drive, Frame, Timestamps, FILLED_MODE,
    MAX_SPEED, OXTS_COLUMNS, OXTS_FILE, TIMESTAMPS_FILE,
};

use crate::filter::{resample_uniform, Butterworth2};
use crate::limits::MAX_DURATION_S;
pub use crate::recording::MAX_GAP_S;
use crate::trace::VehicleTrace;

/// The 13 drives of the data set's folder, committed as `problems/drives/kitti-<drive>.csv`
/// with a scenario `problems/scenarios/kitti-<drive>.toml` each.
pub const DRIVES: [&str; 13] = [
    "2011_09_26_drive_0022",
    "2011_09_26_drive_0036",
    "2011_09_26_drive_0061",
    "2011_09_26_drive_0087",
    "2011_09_26_drive_0101",
    "2011_09_26_drive_0117",
    "2011_09_29_drive_0071",
    "2011_09_30_drive_0020",
    "2011_09_30_drive_0027",
    "2011_09_30_drive_0028",
    "2011_09_30_drive_0034",
    "2011_10_03_drive_0027",
    "2011_10_03_drive_0042",
];

/// A frame step longer than this is a gap (at least one frame missing at 10 Hz), s.
pub const GAP_STEP_S: f64 = 0.15;

/// Decimals of the written drives (error at most 0.5e-4 in every channel).
pub use crate::recording::DRIVE_DECIMALS as DECIMALS;

/// Errors of reading and converting a drive.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KittiError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A time stamp that is not `YYYY-MM-DD HH:MM:SS.fffffffff`.
    #[error("{}:{line}: time stamp `{value}`: {reason}", path.display())]
    Timestamp {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The line as written (trimmed).
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A time not after the previous one, or too long after it.
    #[error("{}:{line}: t = {t} s after t = {previous} s: {reason}", path.display())]
    Step {
        /// The file.
        path: PathBuf,
        /// 1-based line of the later frame.
        line: usize,
        /// Its time since the first frame, s.
        t: f64,
        /// The previous frame's, s.
        previous: f64,
        /// `not after the previous frame`, or the gap and the limit [`MAX_GAP_S`].
        reason: String,
    },
    /// A line has too few or too many fields.
    #[error("{}:{line}: {found} fields, expected {expected}", path.display())]
    FieldCount {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Fields found.
        found: usize,
        /// Fields expected.
        expected: usize,
    },
    /// A field is not a finite number.
    #[error("{}:{line}: column {column} (`{name}`): `{value}` is not a finite number", path.display())]
    NotNumber {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Column name ([`OXTS_COLUMNS`]).
        name: &'static str,
        /// The field as written.
        value: String,
    },
    /// A used value beyond its plausibility limit.
    #[error(
        "{}:{line}: column {column} (`{name}`): `{value}` exceeds the limit |{limit}|",
        path.display()
    )]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Column name ([`OXTS_COLUMNS`]).
        name: &'static str,
        /// The field as written.
        value: String,
        /// The limit on its magnitude (rad, m/s, m/s^2 or rad/s).
        limit: f64,
    },
    /// Two measured frames further apart than [`Options::max_gap_s`].
    #[error(
        "{}:{line}: {length_s:.3} s since the previous measured frame (t = {after_s:.3} s): the gap exceeds the limit {limit} s",
        path.display()
    )]
    Gap {
        /// `oxts.txt`.
        path: PathBuf,
        /// 1-based line of the measured frame after the gap.
        line: usize,
        /// Time of the measured frame before it, s since the first measured frame.
        after_s: f64,
        /// Length of the gap, s.
        length_s: f64,
        /// [`Options::max_gap_s`].
        limit: f64,
    },
    /// Fewer measured frames than needed.
    #[error("{}: {measured} measured frames (the others filled in by the data set), at least {limit} needed", path.display())]
    NotMeasured {
        /// `oxts.txt`.
        path: PathBuf,
        /// Frames not filled in.
        measured: usize,
        /// Minimum.
        limit: usize,
    },
    /// Fewer frames than needed.
    #[error("{}: {frames} frames, at least {limit} needed", path.display())]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Frames found.
        frames: usize,
        /// Minimum.
        limit: usize,
    },
    /// `timestamps.txt` and `oxts.txt` hold different numbers of frames.
    #[error("{}: {timestamps} time stamps but {frames} oxts frames", dir.display())]
    FrameCount {
        /// The drive folder.
        dir: PathBuf,
        /// Lines of `timestamps.txt`.
        timestamps: usize,
        /// Lines of `oxts.txt`.
        frames: usize,
    },
    /// The drive lasts longer than a scenario may.
    #[error("{}: the drive lasts {duration_s} s, longer than the {limit_s} s accepted", dir.display())]
    TooLong {
        /// The drive folder.
        dir: PathBuf,
        /// Its length, s.
        duration_s: f64,
        /// [`MAX_DURATION_S`].
        limit_s: f64,
    },
    /// The converted motion breaks a trace limit (names the folder, time, channel and value).
    #[error(transparent)]
    Trace(#[from] crate::ScenarioError),
    /// A conversion option is out of its range.
    #[error("option `{name}` = {value}: {reason}")]
    Option {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is rejected (names the limit).
        reason: String,
    },
}

/// Conversion settings; [`Options::default`] is what the committed drives use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Output rate, Hz (50, as the phone drives).
    pub rate_hz: f64,
    /// Cut-off of the zero-phase low-pass, Hz (the -6 dB point of the forward-backward
    /// second-order Butterworth; 5, the source's Nyquist frequency).
    pub cutoff_hz: f64,
    /// Longest gap between two measured frames that is bridged by interpolation, s (2; the
    /// 13 drives' longest is 1.76 s).
    pub max_gap_s: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rate_hz: 50.0,
            cutoff_hz: 5.0,
            max_gap_s: 2.0,
        }
    }
}

impl Options {
    fn check(&self) -> Result<(), KittiError> {
        let bad = |name, value, reason: String| {
            Err(KittiError::Option {
                name,
                value,
                reason,
            })
        };
        if !(self.rate_hz.is_finite() && (1.0..=1000.0).contains(&self.rate_hz)) {
            return bad("rate_hz", self.rate_hz, "must be in [1, 1000] Hz".into());
        }
        let nyquist = 0.5 * self.rate_hz;
        if !(self.cutoff_hz.is_finite() && self.cutoff_hz > 0.0 && self.cutoff_hz < nyquist) {
            let reason = format!("must be in (0, {nyquist}) Hz (Nyquist)");
            return bad("cutoff_hz", self.cutoff_hz, reason);
        }
        if !(self.max_gap_s.is_finite() && self.max_gap_s >= GAP_STEP_S) {
            let reason = format!("must be at least {GAP_STEP_S} s");
            return bad("max_gap_s", self.max_gap_s, reason);
        }
        Ok(())
    }
}

/// Two consecutive measured frames more than [`GAP_STEP_S`] apart, bridged by linear
/// interpolation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Time of the measured frame before the gap, s since the first measured frame.
    pub after_s: f64,
    /// Length of the gap, s.
    pub length_s: f64,
    /// Frames in it that the data set filled in (dropped).
    pub filled: usize,
}

/// What the converter found in the frames and their times.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Number of frames read.
    pub frames: usize,
    /// Frames the data set filled in ([`Frame::filled`]), dropped.
    pub filled: usize,
    /// The time stamp of the first measured frame as written (local time; `t = 0`).
    pub first_timestamp: String,
    /// Filled frames dropped before the first and after the last measured frame, s.
    pub dropped_s: [f64; 2],
    /// Time from the first to the last measured frame, s.
    pub duration_s: f64,
    /// Shortest, mean and longest step between measured frames, s.
    pub step_s: [f64; 3],
    /// The steps longer than [`GAP_STEP_S`], in time order.
    pub gaps: Vec<Gap>,
}

/// A converted drive.
#[derive(Debug, Clone, PartialEq)]
pub struct Conversion {
    /// The drive in the vehicle frame at `rate_hz`, t = 0 at the first frame.
    pub trace: VehicleTrace,
    /// The INS's forward speed `vf` on the same samples, resampled and low-passed as the
    /// trace, m/s (not written to the CSV).
    pub speed: Vec<f64>,
    /// What was found in the frame times.
    pub diagnostics: Diagnostics,
}

/// The frame-time figures of [`Diagnostics`] for frames at the line indices `line` and times
/// `t` (at least two): shortest, mean and longest step, and the gaps with the number of lines
/// skipped in each.
fn frame_steps(line: &[usize], t: &[f64]) -> ([f64; 3], Vec<Gap>) {
    let steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let min = steps.iter().copied().fold(f64::INFINITY, f64::min);
    let max = steps.iter().copied().fold(0.0, f64::max);
    let mean = (t[t.len() - 1] - t[0]) / steps.len() as f64;
    let gaps = (0..steps.len())
        .filter(|&k| steps[k] > GAP_STEP_S)
        .map(|k| Gap {
            after_s: t[k],
            length_s: steps[k],
            filled: line[k + 1] - line[k] - 1,
        })
        .collect();
    ([min, mean, max], gaps)
}

/// Converts a drive (method in the module docs).
///
/// # Errors
/// [`KittiError::Option`] for a bad option, [`KittiError::NotMeasured`] below two measured
/// frames, [`KittiError::Gap`] for a gap beyond [`Options::max_gap_s`],
/// [`KittiError::TooLong`] beyond [`MAX_DURATION_S`], [`KittiError::Trace`] when a converted
/// value breaks a trace limit.
pub fn convert(drive: &Drive, options: &Options) -> Result<Conversion, KittiError> {
    options.check()?;
    let measured = drive.measured();
    let oxts = drive.dir.join(OXTS_FILE);
    if measured.len() < 2 {
        return Err(KittiError::NotMeasured {
            path: oxts,
            measured: measured.len(),
            limit: 2,
        });
    }
    let line: Vec<usize> = measured.iter().map(|m| m.0).collect();
    let t: Vec<f64> = measured.iter().map(|m| m.1).collect();
    let (step_s, gaps) = frame_steps(&line, &t);
    if let Some(k) = (1..t.len()).find(|&k| t[k] - t[k - 1] > options.max_gap_s) {
        return Err(KittiError::Gap {
            path: oxts,
            line: line[k] + 1,
            after_s: t[k - 1],
            length_s: t[k] - t[k - 1],
            limit: options.max_gap_s,
        });
    }
    let duration_s = t[t.len() - 1];
    if duration_s > MAX_DURATION_S {
        return Err(KittiError::TooLong {
            dir: drive.dir.clone(),
            duration_s,
            limit_s: MAX_DURATION_S,
        });
    }
    let dt = 1.0 / options.rate_hz;
    let n = (duration_s / dt + 1e-9).floor() as usize + 1;
    // Per frame: a (gravity removed), w, vf.
    let rows: Vec<[f64; 7]> = measured
        .iter()
        .map(|(_, _, fr)| {
            let a = gravity::remove_gravity(fr.f, fr.roll, fr.pitch);
            [a[0], a[1], a[2], fr.w[0], fr.w[1], fr.w[2], fr.vf]
        })
        .collect();
    let grid = resample_uniform(&t, &rows, dt, n);
    let lp = Butterworth2::low_pass(options.cutoff_hz, options.rate_hz);
    let channels: Vec<Vec<f64>> = (0..7)
        .map(|c| {
            let mut x: Vec<f64> = grid.iter().map(|r| r[c]).collect();
            lp.filtfilt(&mut x);
            x
        })
        .collect();
    let mut trace = VehicleTrace::zeros(dt, n);
    for (k, (a, w)) in trace.accel.iter_mut().zip(&mut trace.omega).enumerate() {
        *a = [channels[0][k], channels[1][k], channels[2][k]];
        *w = [channels[3][k], channels[4][k], channels[5][k]];
    }
    trace.check_limits(&drive.dir)?;
    let (first, last) = (line[0], line[line.len() - 1]);
    Ok(Conversion {
        trace,
        speed: channels[6].clone(),
        diagnostics: Diagnostics {
            frames: drive.frames.len(),
            filled: drive.frames.len() - measured.len(),
            first_timestamp: drive.timestamps[first].clone(),
            dropped_s: [drive.t[first], drive.t[drive.t.len() - 1] - drive.t[last]],
            duration_s,
            step_s,
            gaps,
        },
    })
}

/// Reads the drive in `dir` and converts it.
///
/// # Errors
/// As [`Drive::read`] and [`convert`].
pub fn convert_dir(dir: &Path, options: &Options) -> Result<(Drive, Conversion), KittiError> {
    let drive = Drive::read(dir)?;
    let conversion = convert(&drive, options)?;
    Ok((drive, conversion))
}

/// Reads the drive folder `dir`, converts it and writes the drive to `out` as a scenario CSV
/// ([`DECIMALS`] decimals, the provenance lines of [`provenance`] as comments). Returns the
/// conversion.
///
/// # Errors
/// As [`convert_dir`]; [`KittiError::Io`] when `out` cannot be written.
pub fn write_drive(dir: &Path, out: &Path, options: &Options) -> Result<Conversion, KittiError> {
    let (_, conversion) = convert_dir(dir, options)?;
    crate::recording::write_converted(dir, out, &conversion.trace, |name| {
        provenance(name, options, &conversion.diagnostics)
    })
    .map_err(|source| KittiError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    Ok(conversion)
}

/// The provenance lines written before the CSV header of a converted drive.
pub fn provenance(drive_name: &str, options: &Options, d: &Diagnostics) -> Vec<String> {
    let gaps = if d.gaps.is_empty() {
        format!("no gap (step above {GAP_STEP_S} s)")
    } else {
        let list: Vec<String> = d
            .gaps
            .iter()
            .map(|g| format!("{:.2} s at {:.2} s", g.length_s, g.after_s))
            .collect();
        format!(
            "{} gaps (steps above {GAP_STEP_S} s) bridged linearly: {}",
            d.gaps.len(),
            list.join(", ")
        )
    };
    vec![
        format!(
            "KITTI raw data, drive {drive_name} (VW Passat B6, OXTS RT3003 GNSS/INS): Geiger, Lenz, Stiller, Urtasun, IJRR 2013; licence CC BY-NC-SA 3.0."
        ),
        "Converted by washout_scenario::kitti (cargo run --release -- convert-kitti); see problems/drives/kitti.SOURCE.md.".to_string(),
        format!(
            "Vehicle frame x forward, y left, z up; a without gravity (removed with the INS's roll and pitch) m/s^2, w rad/s; t = 0 at the first measured frame, {} local time.",
            d.first_timestamp
        ),
        format!(
            "{} frames, {} of them filled in by the data set (posmode, velmode, orimode -1) and dropped: {:.2} s before the first measured frame, {:.2} s after the last.",
            d.frames, d.filled, d.dropped_s[0], d.dropped_s[1]
        ),
        format!(
            "Measured frames over {:.3} s, steps {:.3}-{:.3} s (mean {:.4} s); {gaps}.",
            d.duration_s, d.step_s[0], d.step_s[2], d.step_s[1]
        ),
        format!(
            "rate {} Hz, linear interpolation, zero-phase low-pass {} Hz (second-order Butterworth forward and backward).",
            options.rate_hz, options.cutoff_hz
        ),
    ]
}
