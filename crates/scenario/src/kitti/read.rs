//! Reading one KITTI drive folder: the frame times of `timestamps.txt` and the INS frames of
//! `oxts.txt` (layout in the [module docs](super)).

use std::path::{Path, PathBuf};

use super::KittiError;
use crate::recording::MAX_GAP_S;
use crate::trace::{MAX_ACCEL, MAX_OMEGA};

/// File of the frame times, one a line.
pub const TIMESTAMPS_FILE: &str = "timestamps.txt";

/// File of the INS frames, one a line, in the order of [`TIMESTAMPS_FILE`].
pub const OXTS_FILE: &str = "oxts.txt";

/// The 30 space-separated columns of an `oxts.txt` line (`dataformat.txt` of the data set).
pub const OXTS_COLUMNS: [&str; 30] = [
    "lat",
    "lon",
    "alt",
    "roll",
    "pitch",
    "yaw",
    "vn",
    "ve",
    "vf",
    "vl",
    "vu",
    "ax",
    "ay",
    "az",
    "af",
    "al",
    "au",
    "wx",
    "wy",
    "wz",
    "wf",
    "wl",
    "wu",
    "pos_accuracy",
    "vel_accuracy",
    "navstat",
    "numsats",
    "posmode",
    "velmode",
    "orimode",
];

/// The value of `posmode`, `velmode` and `orimode` in a frame the data set filled in.
pub const FILLED_MODE: f64 = -1.0;

/// Plausibility limit on the forward speed `vf`, m/s.
pub const MAX_SPEED: f64 = 100.0;

/// 0-based columns of [`OXTS_COLUMNS`] that the converter uses, with their limit on the
/// magnitude (rad, m/s, m/s^2, rad/s). Every other column need only be a finite number.
const USED: [(usize, f64); 9] = [
    (3, std::f64::consts::PI),
    (4, std::f64::consts::FRAC_PI_2),
    (8, MAX_SPEED),
    (11, MAX_ACCEL),
    (12, MAX_ACCEL),
    (13, MAX_ACCEL),
    (17, MAX_OMEGA),
    (18, MAX_OMEGA),
    (19, MAX_OMEGA),
];

/// One INS frame: the columns the converter uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Roll, rad (0 level, positive = left side up).
    pub roll: f64,
    /// Pitch, rad (0 level, positive = front down).
    pub pitch: f64,
    /// Forward speed parallel to the earth's surface, m/s.
    pub vf: f64,
    /// Specific force `ax ay az` in the vehicle frame (x front, y left, z up), gravity
    /// included (`az` about +9.8 at rest), m/s^2.
    pub f: [f64; 3],
    /// Angular rate `wx wy wz` about the vehicle's axes, rad/s.
    pub w: [f64; 3],
    /// `posmode`, `velmode` and `orimode` are all -1: a frame the data set's synchronisation
    /// filled in (interpolated between, or extrapolated beyond, the measured frames), not a
    /// measurement.
    pub filled: bool,
}

/// The frame times of a drive.
#[derive(Debug, Clone, PartialEq)]
pub struct Timestamps {
    /// The time stamps as written (local time, trimmed).
    pub written: Vec<String>,
    /// Seconds since the first frame (exact to the nanosecond digits), strictly increasing,
    /// no step above [`MAX_GAP_S`].
    pub t: Vec<f64>,
}

/// One drive as read from its folder: every line of the two files, filled frames included.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    /// The drive folder.
    pub dir: PathBuf,
    /// The time stamps as written (local time), one per frame.
    pub timestamps: Vec<String>,
    /// Frame times, s since the first line's.
    pub t: Vec<f64>,
    /// The frames, one per time.
    pub frames: Vec<Frame>,
}

impl Drive {
    /// Reads the drive folder `dir` (e.g. `.../kitti-oxts/2011_09_26_drive_0022`).
    ///
    /// # Errors
    /// A [`KittiError`] naming the file (and for content the line and column), the value and
    /// the limit: unreadable files, malformed or non-increasing time stamps, a step above
    /// [`MAX_GAP_S`], a line without 30 numbers, a used value beyond its limit, fewer than two
    /// frames, the two files holding different numbers of frames.
    pub fn read(dir: &Path) -> Result<Drive, KittiError> {
        let ts_path = dir.join(TIMESTAMPS_FILE);
        let oxts_path = dir.join(OXTS_FILE);
        let ts = parse_timestamps(&read_text(&ts_path)?, &ts_path)?;
        let frames = parse_oxts(&read_text(&oxts_path)?, &oxts_path)?;
        Drive::from_parts(dir, ts, frames)
    }

    /// A drive from its parsed files; `dir` names the folder in errors.
    ///
    /// # Errors
    /// [`KittiError::FrameCount`] when the files hold different numbers of frames.
    pub fn from_parts(dir: &Path, ts: Timestamps, frames: Vec<Frame>) -> Result<Drive, KittiError> {
        if ts.t.len() != frames.len() {
            return Err(KittiError::FrameCount {
                dir: dir.to_path_buf(),
                timestamps: ts.t.len(),
                frames: frames.len(),
            });
        }
        Ok(Drive {
            dir: dir.to_path_buf(),
            timestamps: ts.written,
            t: ts.t,
            frames,
        })
    }

    /// The measured frames (those not [`Frame::filled`]) with their 0-based line index and
    /// their time since the first measured frame, s: the time base of the conversion.
    pub fn measured(&self) -> Vec<(usize, f64, Frame)> {
        let first = self.frames.iter().position(|f| !f.filled);
        let t0 = first.map(|i| self.t[i]).unwrap_or(0.0);
        (0..self.frames.len())
            .filter(|&i| !self.frames[i].filled)
            .map(|i| (i, self.t[i] - t0, self.frames[i]))
            .collect()
    }
}

fn read_text(path: &Path) -> Result<String, KittiError> {
    std::fs::read_to_string(path).map_err(|source| KittiError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The data lines of `text` with their 1-based line numbers: `\r\n` accepted, empty lines
/// skipped only at the end. An empty line inside is returned (and rejected by its parser).
fn data_lines(text: &str) -> Vec<(usize, &str)> {
    let mut rows: Vec<(usize, &str)> = text
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .collect();
    while rows.last().is_some_and(|(_, l)| l.trim().is_empty()) {
        rows.pop();
    }
    rows
}

/// Days from 1970-01-01 to the civil date `y-m-d` (proleptic Gregorian calendar).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn days_in_month(y: i64, m: i64) -> i64 {
    match m {
        4 | 6 | 9 | 11 => 30,
        2 if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        2 => 28,
        _ => 31,
    }
}

/// Nanoseconds since 1970-01-01 00:00:00 of a time stamp `YYYY-MM-DD HH:MM:SS[.f]` (1 to 9
/// fraction digits), read as a clock without time zone; `Err` says what is wrong.
pub fn parse_timestamp(s: &str) -> Result<i64, String> {
    let (date, time) = s
        .split_once(' ')
        .ok_or("expected `YYYY-MM-DD HH:MM:SS.fffffffff`")?;
    let int = |part: &str, what: &str, digits: usize| -> Result<i64, String> {
        if part.len() != digits || !part.bytes().all(|b| b.is_ascii_digit()) {
            return Err(format!("{what} `{part}` is not {digits} digits"));
        }
        part.parse::<i64>().map_err(|e| format!("{what}: {e}"))
    };
    let d: Vec<&str> = date.split('-').collect();
    let [y, mo, da] = d[..] else {
        return Err(format!("date `{date}` is not YYYY-MM-DD"));
    };
    let (y, mo, da) = (int(y, "year", 4)?, int(mo, "month", 2)?, int(da, "day", 2)?);
    if !(1..=12).contains(&mo) {
        return Err(format!("month {mo} is not in 1..=12"));
    }
    if !(1..=days_in_month(y, mo)).contains(&da) {
        return Err(format!("day {da} is not in month {y}-{mo:02}"));
    }
    let (hms, frac) = time.split_once('.').unwrap_or((time, ""));
    let h: Vec<&str> = hms.split(':').collect();
    let [hh, mi, ss] = h[..] else {
        return Err(format!("time `{time}` is not HH:MM:SS"));
    };
    let (hh, mi, ss) = (
        int(hh, "hour", 2)?,
        int(mi, "minute", 2)?,
        int(ss, "second", 2)?,
    );
    if hh > 23 || mi > 59 || ss > 59 {
        return Err(format!("time {hh:02}:{mi:02}:{ss:02} is not a clock time"));
    }
    let ns = if time.contains('.') {
        if frac.is_empty() || frac.len() > 9 || !frac.bytes().all(|b| b.is_ascii_digit()) {
            return Err(format!("fraction `{frac}` is not 1 to 9 digits"));
        }
        frac.parse::<i64>().map_err(|e| format!("fraction: {e}"))?
            * 10i64.pow(9 - frac.len() as u32)
    } else {
        0
    };
    let seconds = days_from_civil(y, mo, da) * 86_400 + hh * 3_600 + mi * 60 + ss;
    Ok(seconds * 1_000_000_000 + ns)
}

/// Parses `timestamps.txt` text; `path` names the file in errors.
///
/// # Errors
/// [`KittiError::Timestamp`] for a malformed line, [`KittiError::Step`] for a time not above
/// the previous one or more than [`MAX_GAP_S`] after it, [`KittiError::TooShort`] below two
/// frames.
pub fn parse_timestamps(text: &str, path: &Path) -> Result<Timestamps, KittiError> {
    let mut first: Option<i64> = None;
    let mut t: Vec<f64> = Vec::new();
    let mut written = Vec::new();
    for (line, raw) in data_lines(text) {
        let s = raw.trim();
        let ns = parse_timestamp(s).map_err(|reason| KittiError::Timestamp {
            path: path.to_path_buf(),
            line,
            value: s.to_string(),
            reason,
        })?;
        let t0 = *first.get_or_insert(ns);
        let now = (ns - t0) as f64 * 1e-9;
        if let Some(&previous) = t.last() {
            let reason = if now <= previous {
                Some("not after the previous frame".to_string())
            } else if now - previous > MAX_GAP_S {
                Some(format!(
                    "a gap of {:.3} s exceeds the limit {MAX_GAP_S} s",
                    now - previous
                ))
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(KittiError::Step {
                    path: path.to_path_buf(),
                    line,
                    t: now,
                    previous,
                    reason,
                });
            }
        }
        t.push(now);
        written.push(s.to_string());
    }
    if t.len() < 2 {
        return Err(KittiError::TooShort {
            path: path.to_path_buf(),
            frames: t.len(),
            limit: 2,
        });
    }
    Ok(Timestamps { written, t })
}

/// Parses `oxts.txt` text (30 numbers a line, separated by white space); `path` names the file
/// in errors.
///
/// # Errors
/// [`KittiError::FieldCount`], [`KittiError::NotNumber`] (also for NaN and infinities),
/// [`KittiError::OutOfRange`] for a used column beyond its limit (`roll` pi, `pitch` pi/2,
/// `vf` [`MAX_SPEED`], `ax ay az` [`MAX_ACCEL`], `wx wy wz` [`MAX_OMEGA`]),
/// [`KittiError::TooShort`] below two frames.
pub fn parse_oxts(text: &str, path: &Path) -> Result<Vec<Frame>, KittiError> {
    let mut frames = Vec::new();
    for (line, raw) in data_lines(text) {
        let fields: Vec<&str> = raw.split_whitespace().collect();
        if fields.len() != OXTS_COLUMNS.len() {
            return Err(KittiError::FieldCount {
                path: path.to_path_buf(),
                line,
                found: fields.len(),
                expected: OXTS_COLUMNS.len(),
            });
        }
        let mut v = [0.0f64; 30];
        for (c, (x, field)) in v.iter_mut().zip(&fields).enumerate() {
            *x = field
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| KittiError::NotNumber {
                    path: path.to_path_buf(),
                    line,
                    column: c + 1,
                    name: OXTS_COLUMNS[c],
                    value: field.to_string(),
                })?;
        }
        for (c, limit) in USED {
            if v[c].abs() > limit {
                return Err(KittiError::OutOfRange {
                    path: path.to_path_buf(),
                    line,
                    column: c + 1,
                    name: OXTS_COLUMNS[c],
                    value: fields[c].to_string(),
                    limit,
                });
            }
        }
        frames.push(Frame {
            roll: v[3],
            pitch: v[4],
            vf: v[8],
            f: [v[11], v[12], v[13]],
            w: [v[17], v[18], v[19]],
            filled: v[27..30].iter().all(|&m| m == FILLED_MODE),
        });
    }
    if frames.len() < 2 {
        return Err(KittiError::TooShort {
            path: path.to_path_buf(),
            frames: frames.len(),
            limit: 2,
        });
    }
    Ok(frames)
}
