//! Converter of the public Driver Behavior Dataset (trips of a 2011 Honda Civic recorded by a
//! phone on the windscreen) to scenario recordings `t,ax,ay,az,wx,wy,wz` in the vehicle frame.
//!
//! # Input (one trip folder)
//! * `aceleracaoLinear_terra.csv`, `giroscopio_terra.csv`: `timestamp,uptimeNanos,x,y,z`, the
//!   phone's linear acceleration (gravity removed, m/s^2) and angular velocity (rad/s) in the
//!   phone's *earth* frame (x east, y north, z up), about 51 Hz with jitter (steps 6-34 ms),
//!   the two sensors on different timestamps. `acelerometro_terra.csv` is not read: it is the
//!   linear acceleration plus `(0, 0, 9.80665)` exactly (checked on trip 17: difference
//!   within 1e-9 m/s^2), no further information.
//! * `groundTruth.csv`: `evento, inicio, fim` (event label, start and end in s since the
//!   trip start): [`EventKind`].
//! * `viagem.json`: `firstCollectionUptimeNanos`, the trip's time 0.
//!
//! # Method ([`convert`])
//! 1. **Time.** `t = (uptimeNanos - firstCollectionUptimeNanos) 1e-9` s, so that the label
//!    times line up; the wall-clock `timestamp` (whole seconds) is ignored. Rows are sorted by
//!    uptime, rows sharing an uptime are averaged (both counted in [`Diagnostics`]; the three
//!    trips have none), a step above [`MAX_SENSOR_GAP_S`] (0.5 s) is an error.
//! 2. **Resampling.** Each sensor is interpolated linearly onto `t_k = k / rate_hz` (50 Hz,
//!    the phone's own rate) from `t = 0` to the last time both sensors cover; before a
//!    sensor's first sample (0.32 s into each trip) its first value is held.
//! 3. **Low-pass.** Every channel goes through a second-order Butterworth low-pass run
//!    forward and backward (zero phase, gain `1 / (1 + (f/fc)^4)` with prewarping, -6 dB at
//!    `fc`, -24 dB per octave), `fc = 3 Hz`: driving manoeuvres and the body's pitch, roll and
//!    heave modes (1-2 Hz) pass, braking onsets keep a 0.2 s rise; the phone mount's
//!    vibration (steady driving on trip 17: 0.6-0.9 m/s^2 rms horizontal, 0.5-0.8 of it above
//!    about 3 Hz) is sensor noise to a washout and to the vestibular models and beyond what
//!    the platform renders. On trip 17
//!    cut-offs of 1.5-3 Hz gave the same heading residual (below), 5 Hz a slightly worse one
//!    and 8 Hz lost the heading (the yaw-rate noise then hides straight driving).
//! 4. **Yaw-rate bias.** The vertical (earth z) rate has a bias (trip 17: -0.0102 rad/s,
//!    4 rad over the trip). Removing it is right because the earth frame is fixed (north
//!    referenced): on trip 17's straight-line events the lateral residual of the aligned
//!    heading falls from 0.57 m/s^2 without the removal to 0.20 with it. Estimated without
//!    labels by [`yaw_rate_bias`]: the mean of the samples within 0.03 rad/s of the estimate,
//!    iterated from the median (straight driving; turns do not pull it). A fit of the bias
//!    to trip 17's labelled straight events gives -0.0114 rad/s, the same to 1e-3 rad/s.
//! 5. **Heading.** `psi(t) = psi0 + theta(t) + phi(t)`, the angle of the car's x axis from
//!    east: `theta` the integrated bias-free yaw rate; `psi0` the offset that correlates the
//!    lateral acceleration best with the yaw rate high-passed at 0.3 Hz ([`global_offset`],
//!    closed form; the high-pass because the phone's data are high-passed, see below; with
//!    the raw yaw rate the offset is 34 deg off on trip 17); `phi` a slowly varying
//!    correction tracked over the whole drive ([`local_correction`], dynamic programming):
//!    on a straight road the acceleration lies along x, in turns the lateral acceleration
//!    has the sign of the yaw rate, and the correction is a random walk (0.05 rad/sqrt(s))
//!    between 40 s windows. It absorbs the earth frame's heading errors (on trip 17 it takes
//!    plateaus of about +19 deg and -6 to -18 deg alternating with the driving direction
//!    between the U-turns: the compass-referenced frame's error depends on the car's heading)
//!    and the residual yaw-rate drift (on trip 21 the correction reaches 108 deg in the second
//!    half: a bias change the straight-driving estimate cannot tell apart from gently curved
//!    roads). No label is used: the labels are the independent check.
//! 6. **Vehicle frame.** `ax = cos psi a_e + sin psi a_n`, `ay = -sin psi a_e + cos psi a_n`,
//!    `az = a_z`; the same rotation takes the earth-frame horizontal rates to the roll and
//!    pitch rates `wx, wy` (the car's own tilt, a few degrees, is neglected); `wz` is the
//!    bias-free vertical rate.
//! 7. **Offsets.** The trip means of `ax, ay, az, wx, wy` are removed (a car that starts and
//!    ends at rest on a level road has zero mean acceleration and zero mean roll and pitch
//!    rate; a phone-frame sensor bias is constant in the vehicle frame), listed in
//!    [`Diagnostics::offsets`] and in the CSV's comment lines.
//!
//! # What the phone's data cannot give: sustained accelerations
//! The data set's earth-frame acceleration is the phone's accelerometer rotated by the phone's
//! own attitude estimate, and that estimate follows the specific force within about a second:
//! a sustained horizontal acceleration is taken for a tilt and vanishes from the horizontal
//! channels. Measured on trip 17: an aggressive braking reads -4 m/s^2 at its onset and
//! -1.3 m/s^2 one second later while the vertical channel rises by 1.1 m/s^2 (the magnitude
//! of the specific force, invariant under the rotation, says about 5 m/s^2 of deceleration);
//! the release shows as +3 m/s^2 decaying over 2-3 s; in a U-turn at 0.5 rad/s for 7 s the
//! lateral acceleration reads about 0.5 m/s^2 at the entry, then near 0. The drives are
//! therefore faithful in their onsets (the first second of every cue, the part a washout
//! renders by translation) and high-passed beyond: sustained parts of braking, acceleration
//! and cornering are missing (with a negative undershoot after the onset), and `az` carries
//! the tilt error's `|f| - G` (up to about 1 m/s^2 during hard braking). Inverting the
//! phone's filter was tried (a first-order complementary model, time constants 0.3-3 s) and
//! did not reproduce the vertical channel well enough (correlation 0.6) to be trusted.
//!
//! # Checks (figures of trip 17; `cargo run --release -p washout-scenario --example
//! # dbd_measure`)
//! * Heading, held out: each of the 12 braking and acceleration events is converted with its
//!   own samples (+-3 s) held out of the heading estimate ([`convert_holding_out`]); over the
//!   onset windows `[start - 1, start + 1]` s the rms lateral acceleration is 0.061 m/s^2
//!   against a mean longitudinal 1.27 m/s^2 (ratio 0.048, about 3 deg; 0.30 with `psi0`
//!   alone, without the local correction).
//! * Labels (tests in `crates/scenario/tests/dbd.rs`, all three trips): braking `ax < 0`,
//!   acceleration `ax > 0` over the onset window (the labels start up to 1 s after the
//!   onset, and the high-pass turns the later part of an acceleration negative); left turns
//!   `ay > 0, wz > 0`, right turns `ay < 0, wz < 0`; lane changes both signs of `ay` in the
//!   right order.
//!
//! # Parameters
//! [`Options::default`] (50 Hz, 3 Hz, bias band 0.03 rad/s, template high-pass 0.3 Hz,
//! windows +-20 s every 1 s, drift 0.05 rad/sqrt(s), noise 0.15 m/s^2) was chosen on trip 17
//! only (the training trip) with `dbd_measure`; held-out residuals within 0.047-0.054 for
//! window half widths 15-30 s and drifts 0.01-0.2. Trips 20 and 21 are validation data: they
//! were looked at only for the label sign checks. Those checks made one change: the first
//! local correction (independent windows, limited to +-45 deg) failed trip 21's acceleration
//! signs where the heading drift exceeded 45 deg, and became the tracked correction above.

mod heading;
mod read;
#[cfg(test)]
mod tests;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub use crate::filter::{resample_uniform, Butterworth2};
pub use heading::{
    global_offset, integrate, local_correction, to_vehicle, yaw_rate_bias, LocalSettings,
};
pub use read::{
    parse_events, parse_sensor, read_events, read_first_uptime, read_sensor, Event, EventKind,
    SensorSeries, Trip, EVENTS_FILE, GYRO_FILE, LINEAR_ACCEL_FILE, MAX_SENSOR_GAP_S,
    MAX_SENSOR_VALUE, TRIP_FILE,
};

use crate::trace::VehicleTrace;

/// Errors of reading and converting a trip.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DbdError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The header line is not the expected one.
    #[error("{}:1: header `{found}`, expected `{expected}`", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// The header found.
        found: String,
        /// The header expected.
        expected: String,
    },
    /// A row has too few or too many fields.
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
    /// A field is not a number.
    #[error("{}:{line}: column {column} (`{name}`): `{value}` is not a number", path.display())]
    NotNumber {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Column name.
        name: String,
        /// The field as written.
        value: String,
    },
    /// A sensor value is NaN, infinite or beyond the plausibility limit.
    #[error(
        "{}:{line}: column {column} (`{name}`): `{value}` is not finite or exceeds |{limit}|",
        path.display()
    )]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Column name.
        name: String,
        /// The field as written.
        value: String,
        /// The limit on its magnitude ([`MAX_SENSOR_VALUE`]).
        limit: f64,
    },
    /// Two consecutive samples (after sorting) are further apart than the gap limit.
    #[error(
        "{}:{line}: t = {t} s after t = {previous} s: gap exceeds the limit {limit} s",
        path.display()
    )]
    Gap {
        /// The file.
        path: PathBuf,
        /// 1-based line of the later sample.
        line: usize,
        /// Its trip time, s.
        t: f64,
        /// The previous sample's trip time, s.
        previous: f64,
        /// [`MAX_SENSOR_GAP_S`].
        limit: f64,
    },
    /// Fewer samples than needed.
    #[error("{}: {rows} samples, at least {limit} needed", path.display())]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Samples found.
        rows: usize,
        /// Minimum.
        limit: usize,
    },
    /// `viagem.json` is not valid JSON or lacks `firstCollectionUptimeNanos`.
    #[error("{}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message (names line and column).
        message: String,
    },
    /// An event label that is not one of the data set's seven.
    #[error("{}:{line}: column 1 (`evento`): unknown event `{value}`", path.display())]
    UnknownEvent {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The label found.
        value: String,
    },
    /// An event whose times are not `0 <= inicio < fim`.
    #[error("{}:{line}: event from {start_s} s to {end_s} s: must satisfy 0 <= inicio < fim", path.display())]
    EventTimes {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// `inicio`, s.
        start_s: f64,
        /// `fim`, s.
        end_s: f64,
    },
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
    /// The trip has no yaw motion to align the heading on.
    #[error("{}: no yaw motion: the heading cannot be estimated", path.display())]
    NoYawMotion {
        /// The trip folder.
        path: PathBuf,
    },
}

/// Conversion settings; [`Options::default`] is what the committed drives use (chosen on
/// trip 17 only, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Output rate, Hz (50: the phone's own rate is about 51 Hz).
    pub rate_hz: f64,
    /// Cut-off of the zero-phase low-pass, Hz (the -6 dB point of the forward-backward
    /// second-order Butterworth).
    pub cutoff_hz: f64,
    /// Half width of the band around the yaw-rate bias inside which samples count as
    /// straight driving, rad/s.
    pub bias_band: f64,
    /// Cut-off of the high-pass on the yaw rate used as the lateral-acceleration template,
    /// Hz (the phone's attitude filter high-passes the accelerations, so the template is
    /// high-passed too).
    pub template_highpass_hz: f64,
    /// Local heading correction; `None` keeps the global offset alone.
    pub local: Option<LocalSettings>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rate_hz: 50.0,
            cutoff_hz: 3.0,
            bias_band: 0.03,
            template_highpass_hz: 0.3,
            local: Some(LocalSettings {
                half_window_s: 20.0,
                step_s: 1.0,
                drift: 0.05,
                noise: 0.15,
            }),
        }
    }
}

impl Options {
    fn check(&self) -> Result<(), DbdError> {
        let bad = |name, value, reason: &str| {
            Err(DbdError::Option {
                name,
                value,
                reason: reason.to_string(),
            })
        };
        if !(self.rate_hz.is_finite() && (1.0..=1000.0).contains(&self.rate_hz)) {
            return bad("rate_hz", self.rate_hz, "must be in [1, 1000] Hz");
        }
        let nyquist = 0.5 * self.rate_hz;
        for (name, v) in [
            ("cutoff_hz", self.cutoff_hz),
            ("template_highpass_hz", self.template_highpass_hz),
        ] {
            if !(v.is_finite() && v > 0.0 && v < nyquist) {
                return bad(name, v, &format!("must be in (0, {nyquist}) Hz (Nyquist)"));
            }
        }
        if !(self.bias_band.is_finite() && self.bias_band > 0.0 && self.bias_band <= 1.0) {
            return bad("bias_band", self.bias_band, "must be in (0, 1] rad/s");
        }
        if let Some(l) = self.local {
            if !(l.half_window_s.is_finite() && l.half_window_s > 0.0) {
                return bad("local.half_window_s", l.half_window_s, "must be > 0 s");
            }
            if !(l.step_s.is_finite() && l.step_s > 0.0 && l.step_s <= l.half_window_s) {
                return bad("local.step_s", l.step_s, "must be in (0, half_window_s]");
            }
            if !(l.drift.is_finite() && l.drift > 0.0) {
                return bad("local.drift", l.drift, "must be > 0 rad/sqrt(s)");
            }
            if !(l.noise.is_finite() && l.noise > 0.0) {
                return bad("local.noise", l.noise, "must be > 0 m/s^2");
            }
        }
        Ok(())
    }
}

/// What the converter estimated and removed.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Yaw-rate bias removed (earth z), rad/s.
    pub yaw_rate_bias: f64,
    /// Fraction of samples inside the straight-driving band of the bias estimate.
    pub straight_fraction: f64,
    /// Heading of the car's x axis from east at t = 0 (global offset), rad.
    pub heading_offset: f64,
    /// RMS of the local correction, rad.
    pub correction_rms: f64,
    /// Largest magnitude of the local correction, rad.
    pub correction_max: f64,
    /// Means removed from `ax ay az wx wy` (vehicle frame), m/s^2 and rad/s.
    pub offsets: [f64; 5],
    /// Rows sorted back into place: accelerometer, gyroscope.
    pub reordered: [usize; 2],
    /// Rows merged because they shared an uptime: accelerometer, gyroscope.
    pub merged: [usize; 2],
}

/// A converted trip.
#[derive(Debug, Clone, PartialEq)]
pub struct Conversion {
    /// The drive in the vehicle frame at `rate_hz`, t = 0 at the trip start.
    pub trace: VehicleTrace,
    /// The heading used per sample (car x axis from east), rad.
    pub heading: Vec<f64>,
    /// What was estimated and removed.
    pub diagnostics: Diagnostics,
}

/// Reads the trip in `dir` and converts it.
///
/// # Errors
/// As [`Trip::read`] and [`convert`].
pub fn convert_dir(dir: &Path, options: &Options) -> Result<(Trip, Conversion), DbdError> {
    let trip = Trip::read(dir)?;
    let conversion = convert(&trip, options)?;
    Ok((trip, conversion))
}

fn column(x: &[[f64; 3]], c: usize) -> Vec<f64> {
    x.iter().map(|v| v[c]).collect()
}

fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

/// Converts a trip (method in the module docs).
///
/// # Errors
/// [`DbdError::Option`] for a bad option, [`DbdError::NoYawMotion`] when the heading cannot be
/// estimated.
pub fn convert(trip: &Trip, options: &Options) -> Result<Conversion, DbdError> {
    convert_holding_out(trip, options, &[])
}

/// As [`convert`], but the samples inside the intervals `held_out` (trip time, s) take no part
/// in the heading estimate (global offset and local correction): the heading there is what the
/// rest of the drive says. For validating the heading on labelled events that did not shape it.
///
/// # Errors
/// As [`convert`].
pub fn convert_holding_out(
    trip: &Trip,
    options: &Options,
    held_out: &[(f64, f64)],
) -> Result<Conversion, DbdError> {
    options.check()?;
    let dt = 1.0 / options.rate_hz;
    let n = sample_count(trip, dt)?;
    let (a, w) = filtered_channels(trip, options, dt, n);
    let yaw = Yaw::estimate(&w[2], options, dt);
    let horizontal: Vec<[f64; 2]> = (0..n).map(|k| [a[0][k], a[1][k]]).collect();
    let weight = held_out_weight(n, dt, held_out);
    let psi0 = global_offset(&horizontal, &yaw.theta, &yaw.template, &weight).ok_or_else(|| {
        DbdError::NoYawMotion {
            path: trip.dir.clone(),
        }
    })?;
    let mut heading: Vec<f64> = yaw.theta.iter().map(|th| psi0 + th).collect();
    let (correction_rms, correction_max) = match &options.local {
        Some(local) => apply_local_correction(
            &mut heading,
            &horizontal,
            &yaw,
            &weight,
            options.bias_band,
            dt,
            local,
        ),
        None => (0.0, 0.0),
    };
    let mut trace = vehicle_trace(&a, &w, &yaw.wz, &heading, dt);
    let offsets = remove_means(&mut trace);
    Ok(Conversion {
        trace,
        heading,
        diagnostics: Diagnostics {
            yaw_rate_bias: yaw.bias,
            straight_fraction: yaw.straight as f64 / n as f64,
            heading_offset: psi0,
            correction_rms,
            correction_max,
            offsets,
            reordered: [trip.accel.reordered, trip.gyro.reordered],
            merged: [trip.accel.merged, trip.gyro.merged],
        },
    })
}

/// Number of output samples `t_k = k dt` up to the last time both sensors cover; a trip
/// shorter than two samples is [`DbdError::TooShort`].
fn sample_count(trip: &Trip, dt: f64) -> Result<usize, DbdError> {
    let t_end = trip.accel.t[trip.accel.t.len() - 1].min(trip.gyro.t[trip.gyro.t.len() - 1]);
    if t_end <= dt {
        return Err(DbdError::TooShort {
            path: trip.dir.clone(),
            rows: 1,
            limit: 2,
        });
    }
    Ok((t_end / dt + 1e-9).floor() as usize + 1)
}

/// Earth-frame acceleration and angular velocity, per channel (east, north, up), resampled to
/// `n` samples every `dt` and low-passed forward and backward (method steps 2 and 3).
fn filtered_channels(
    trip: &Trip,
    options: &Options,
    dt: f64,
    n: usize,
) -> ([Vec<f64>; 3], [Vec<f64>; 3]) {
    let acc = resample_uniform(&trip.accel.t, &trip.accel.v, dt, n);
    let gyr = resample_uniform(&trip.gyro.t, &trip.gyro.v, dt, n);
    let lp = Butterworth2::low_pass(options.cutoff_hz, options.rate_hz);
    let mut a = [column(&acc, 0), column(&acc, 1), column(&acc, 2)];
    let mut w = [column(&gyr, 0), column(&gyr, 1), column(&gyr, 2)];
    for x in a.iter_mut().chain(w.iter_mut()) {
        lp.filtfilt(x);
    }
    (a, w)
}

/// What the vertical (earth z) rate gives: bias, integrated heading change and the
/// high-passed template (method steps 4 and 5).
struct Yaw {
    /// Yaw-rate bias, rad/s.
    bias: f64,
    /// Number of samples within the straight-driving band of the bias.
    straight: usize,
    /// Integrated bias-free yaw rate, rad, 0 at the first sample.
    theta: Vec<f64>,
    /// Bias-free yaw rate, rad/s.
    wz: Vec<f64>,
    /// `wz` high-passed at `template_highpass_hz`, rad/s.
    template: Vec<f64>,
}

impl Yaw {
    /// Estimates the bias of the low-passed vertical rate `wz_raw` (rad/s, every `dt`) and
    /// derives the rest from it.
    fn estimate(wz_raw: &[f64], options: &Options, dt: f64) -> Yaw {
        let bias = yaw_rate_bias(wz_raw, options.bias_band);
        let straight = wz_raw
            .iter()
            .filter(|&&x| (x - bias).abs() <= options.bias_band)
            .count();
        let theta = integrate(wz_raw, bias, dt);
        let wz: Vec<f64> = wz_raw.iter().map(|x| x - bias).collect();
        let mut slow = wz.clone();
        Butterworth2::low_pass(options.template_highpass_hz, options.rate_hz).filtfilt(&mut slow);
        let template: Vec<f64> = wz.iter().zip(&slow).map(|(x, s)| x - s).collect();
        Yaw {
            bias,
            straight,
            theta,
            wz,
            template,
        }
    }
}

/// Weight of each of the `n` samples (every `dt`) in the heading estimate: 0 inside one of
/// the `held_out` intervals (trip time, s, ends included), 1 elsewhere.
fn held_out_weight(n: usize, dt: f64, held_out: &[(f64, f64)]) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            if held_out.iter().any(|&(a, b)| t >= a && t <= b) {
                0.0
            } else {
                1.0
            }
        })
        .collect()
}

/// Adds the [`local_correction`] to `heading` (rad, per sample) and returns its RMS and
/// largest magnitude, rad.
fn apply_local_correction(
    heading: &mut [f64],
    horizontal: &[[f64; 2]],
    yaw: &Yaw,
    weight: &[f64],
    bias_band: f64,
    dt: f64,
    local: &LocalSettings,
) -> (f64, f64) {
    let n = heading.len();
    let body: Vec<[f64; 2]> = (0..n)
        .map(|k| to_vehicle(horizontal[k][0], horizontal[k][1], heading[k]))
        .collect();
    let straight_w = straight_weight(&yaw.wz, weight, bias_band, dt);
    let phi = local_correction(&body, &straight_w, &yaw.template, weight, dt, local);
    let correction_rms = (phi.iter().map(|p| p * p).sum::<f64>() / n as f64).sqrt();
    let correction_max = phi.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    for (h, p) in heading.iter_mut().zip(&phi) {
        *h += p;
    }
    (correction_rms, correction_max)
}

/// Straight-driving weight: `weight`, set to 0 within +-1 s of every sample whose bias-free
/// yaw rate `wz` lies outside `bias_band`.
fn straight_weight(wz: &[f64], weight: &[f64], bias_band: f64, dt: f64) -> Vec<f64> {
    let n = wz.len();
    let reach = (1.0 / dt).round() as usize;
    let turning: Vec<usize> = (0..n).filter(|&k| wz[k].abs() > bias_band).collect();
    let mut straight_w = weight.to_vec();
    for &k in &turning {
        for g in &mut straight_w[k.saturating_sub(reach)..(k + reach + 1).min(n)] {
            *g = 0.0;
        }
    }
    straight_w
}

/// The drive in the vehicle frame of `heading` (method step 6): earth-frame horizontal
/// acceleration and rates turned by the heading, `az` as is, `wz` the bias-free yaw rate.
fn vehicle_trace(
    a: &[Vec<f64>; 3],
    w: &[Vec<f64>; 3],
    wz: &[f64],
    heading: &[f64],
    dt: f64,
) -> VehicleTrace {
    let n = heading.len();
    let mut trace = VehicleTrace::zeros(dt, n);
    for k in 0..n {
        let [ax, ay] = to_vehicle(a[0][k], a[1][k], heading[k]);
        let [wx, wy] = to_vehicle(w[0][k], w[1][k], heading[k]);
        trace.accel[k] = [ax, ay, a[2][k]];
        trace.omega[k] = [wx, wy, wz[k]];
    }
    trace
}

/// Removes the means of `ax ay az wx wy` from the trace (method step 7) and returns them.
fn remove_means(trace: &mut VehicleTrace) -> [f64; 5] {
    let n = trace.len();
    let mut offsets = [0.0; 5];
    for (c, o) in offsets.iter_mut().enumerate() {
        let x: Vec<f64> = (0..n).map(|k| trace.channels(k)[c]).collect();
        *o = mean(&x);
    }
    for (a, w) in trace.accel.iter_mut().zip(trace.omega.iter_mut()) {
        for (v, o) in a.iter_mut().zip(&offsets[..3]) {
            *v -= o;
        }
        for (v, o) in w.iter_mut().zip(&offsets[3..]) {
            *v -= o;
        }
    }
    offsets
}

/// Mean of the six channels `[ax, ay, az, wx, wy, wz]` over the samples with
/// `from_s <= t <= to_s` (`None` when no sample lies there).
pub fn window_mean(trace: &VehicleTrace, from_s: f64, to_s: f64) -> Option<[f64; 6]> {
    let mut sum = [0.0; 6];
    let mut count = 0usize;
    for k in 0..trace.len() {
        if trace.t[k] >= from_s - 1e-9 && trace.t[k] <= to_s + 1e-9 {
            for (s, v) in sum.iter_mut().zip(trace.channels(k)) {
                *s += v;
            }
            count += 1;
        }
    }
    (count > 0).then(|| sum.map(|s| s / count as f64))
}

/// Reads the trip folder `dir`, converts it and writes the drive to `out` as a scenario CSV
/// (4 decimals, the provenance lines of [`provenance`] as comments). Returns the conversion.
///
/// # Errors
/// As [`convert_dir`]; [`DbdError::Io`] when `out` cannot be written.
pub fn write_drive(dir: &Path, out: &Path, options: &Options) -> Result<Conversion, DbdError> {
    let (_, conversion) = convert_dir(dir, options)?;
    crate::recording::write_converted(dir, out, &conversion.trace, |name| {
        provenance(name, options, &conversion.diagnostics)
    })
    .map_err(|source| DbdError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    Ok(conversion)
}

/// Decimals of the written drives (error at most 0.5e-4 in every channel).
pub use crate::recording::DRIVE_DECIMALS as DECIMALS;

/// The provenance lines written before the CSV header of a converted trip.
pub fn provenance(trip_name: &str, options: &Options, d: &Diagnostics) -> Vec<String> {
    let mut lines = vec![
        format!(
            "Driver Behavior Dataset (jair-jr/driverBehaviorDataset), trip {trip_name}: 2011 Honda Civic, phone on the windscreen."
        ),
        "Converted by washout_scenario::dbd (cargo run --release -- convert-dbd); see problems/drives/real-dbd.SOURCE.md.".to_string(),
        "Vehicle frame x forward, y left, z up; a without gravity m/s^2, w rad/s; t = 0 at firstCollectionUptimeNanos.".to_string(),
    ];
    let mut s = String::new();
    let _ = write!(
        s,
        "rate {} Hz, zero-phase low-pass {} Hz; yaw-rate bias {:.5} rad/s; heading at t=0 {:.2} deg from east; local correction rms {:.2} deg, max {:.2} deg",
        options.rate_hz,
        options.cutoff_hz,
        d.yaw_rate_bias,
        d.heading_offset.to_degrees(),
        d.correction_rms.to_degrees(),
        d.correction_max.to_degrees()
    );
    lines.push(s);
    lines.push(format!(
        "means removed: ax {:.4} ay {:.4} az {:.4} m/s^2, wx {:.5} wy {:.5} rad/s",
        d.offsets[0], d.offsets[1], d.offsets[2], d.offsets[3], d.offsets[4]
    ));
    lines
}
