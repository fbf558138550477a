//! CSV recordings of vehicle motion: reading (with validation and resampling) and writing.
//!
//! # Format
//! ```text
//! # optional comment lines, only before the header
//! t,ax,ay,az,wx,wy,wz
//! 0.00,0.0,0.0,0.0,0.0,0.0,0.0
//! 0.02,0.1,0.0,0.0,0.0,0.0,0.01
//! ```
//! * Header exactly `t,ax,ay,az,wx,wy,wz`, those names in that order. Whitespace around a field
//!   (header or data) is ignored; nothing else is (no quoting, no other separator).
//! * Lines starting with `#` are allowed before the header only (provenance notes). A UTF-8 byte
//!   order mark and `\r\n` line ends are accepted. A final newline is optional; any other empty
//!   line is an error.
//! * SI units: `t` in s, `ax, ay, az` the vehicle's acceleration WITHOUT gravity in m/s^2,
//!   `wx, wy, wz` its angular velocity in rad/s, vehicle frame x forward, y left, z up.
//! * Sampling may be non-uniform. Times must increase strictly; the first time may be any finite
//!   value and is shifted to 0.
//!
//! # Validation (nothing is silently dropped or clamped)
//! Every row is checked; the first problem is returned as a [`ScenarioError`] naming the line
//! (1-based physical line of the file, comments and header included) and the column:
//! wrong header, missing or extra fields, a field that is not a number, NaN or infinity,
//! `|a| > ` [`MAX_ACCEL`] (50 m/s^2), `|w| > ` [`MAX_OMEGA`] (10 rad/s), a time not greater than
//! the previous one (duplicate or unsorted), a time step larger than [`MAX_GAP_S`] (1 s), fewer
//! than two data rows. Bounded work: a file larger than [`MAX_CSV_BYTES`] (512 MiB), more than
//! [`MAX_TICKS`] rows, a recording longer than [`MAX_DURATION_S`] (2 h) or one that would give
//! more than [`MAX_TICKS`] samples at the tick rate is refused (naming the file, the value and
//! the limit) before the resampled trace is allocated. A tick rate outside [`RATE_RANGE_HZ`] is
//! the caller's argument, not the file's: its error names no file.
//!
//! # Resampling
//! With `t'_i = t_i - t_0` and `T = t'_last`, the output has `n = floor(T / dt) + 1` samples at
//! `t_k = k dt` (`dt = 1 / rate_hz`; a final fraction of a tick beyond the last whole tick is not
//! represented), each linearly interpolated between the two recorded samples that bracket it:
//! `x(t_k) = x_i + (x_{i+1} - x_i) (t_k - t'_i) / (t'_{i+1} - t'_i)`.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::ScenarioError;
pub use crate::limits::RATE_RANGE_HZ;
use crate::limits::{check_ticks, rate_ok, MAX_DURATION_S};
use crate::trace::{compact, VehicleTrace, MAX_ACCEL, MAX_OMEGA, MAX_TICKS};

/// Largest CSV file read, bytes (512 MiB).
pub const MAX_CSV_BYTES: u64 = 512 << 20;

/// Largest allowed time step between two recorded samples, s.
pub const MAX_GAP_S: f64 = 1.0;

/// Column names of the CSV header, in order.
pub const HEADER: [&str; 7] = ["t", "ax", "ay", "az", "wx", "wy", "wz"];

/// Reads a CSV recording (format in the module docs) and resamples it to `rate_hz`.
///
/// # Errors
/// [`ScenarioError::Io`] when the file cannot be read, a `Csv*` variant naming line and column
/// for bad content, [`ScenarioError::Param`] for a bad `rate_hz`.
pub fn read_csv(path: &Path, rate_hz: f64) -> Result<VehicleTrace, ScenarioError> {
    let io = |source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::metadata(path).map_err(io)?.len();
    if bytes > MAX_CSV_BYTES {
        return Err(ScenarioError::CsvTooLarge {
            path: path.to_path_buf(),
            bytes,
            limit: MAX_CSV_BYTES,
        });
    }
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_csv(&text, path, rate_hz)
}

/// Parses CSV text as [`read_csv`] does; `path` is only used in error messages.
///
/// # Errors
/// As [`read_csv`], without the I/O case.
pub fn parse_csv(text: &str, path: &Path, rate_hz: f64) -> Result<VehicleTrace, ScenarioError> {
    if !rate_ok(rate_hz) {
        return Err(ScenarioError::Rate {
            rate_hz: compact(rate_hz),
            min: RATE_RANGE_HZ.0,
            max: RATE_RANGE_HZ.1,
        });
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines: Vec<&str> = text.split('\n').collect();
    if lines.last() == Some(&"") {
        lines.pop();
    }
    let lines = lines.into_iter().map(|l| l.strip_suffix('\r').unwrap_or(l));

    let mut header_seen = false;
    let mut times: Vec<f64> = Vec::new();
    let mut values: Vec<[f64; 6]> = Vec::new();
    let mut last_line = 0;
    for (index, line) in lines.enumerate() {
        let lineno = index + 1;
        last_line = lineno;
        if !header_seen {
            if line.trim_start().starts_with('#') {
                continue;
            }
            check_header(line, path, lineno)?;
            header_seen = true;
            continue;
        }
        let row = parse_row(line, path, lineno)?;
        check_time(&times, row[0], path, lineno)?;
        if times.len() == MAX_TICKS {
            return Err(ScenarioError::CsvTooManyRows {
                path: path.to_path_buf(),
                line: lineno,
                limit: MAX_TICKS,
            });
        }
        if let Some(&first) = times.first() {
            if row[0] - first > MAX_DURATION_S {
                return Err(ScenarioError::TooLong {
                    path: path.to_path_buf(),
                    duration_s: compact(row[0] - first),
                    limit_s: MAX_DURATION_S,
                });
            }
        }
        times.push(row[0]);
        values.push([row[1], row[2], row[3], row[4], row[5], row[6]]);
    }
    if !header_seen {
        return Err(ScenarioError::CsvHeader {
            path: path.to_path_buf(),
            line: last_line + 1,
            column: 1,
            found: String::new(),
            expected: HEADER[0].to_string(),
        });
    }
    if times.len() < 2 {
        return Err(ScenarioError::CsvTooShort {
            path: path.to_path_buf(),
            rows: times.len(),
            limit: 2,
        });
    }
    check_ticks(times[times.len() - 1] - times[0], rate_hz, path)?;
    Ok(resample(&times, &values, 1.0 / rate_hz))
}

/// One data line: seven finite numbers within the input limits.
fn parse_row(line: &str, path: &Path, lineno: usize) -> Result<[f64; 7], ScenarioError> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != HEADER.len() {
        let detail = if fields.len() < HEADER.len() {
            format!(
                "missing column {} (`{}`)",
                fields.len() + 1,
                HEADER[fields.len()]
            )
        } else {
            format!(
                "extra column {} (`{}`) after `wz`",
                HEADER.len() + 1,
                fields[HEADER.len()]
            )
        };
        return Err(ScenarioError::CsvFieldCount {
            path: path.to_path_buf(),
            line: lineno,
            found: fields.len(),
            expected: HEADER.len(),
            detail,
        });
    }
    let mut row = [0.0; 7];
    for (c, field) in fields.iter().enumerate() {
        row[c] = parse_field(field, c, path, lineno)?;
    }
    Ok(row)
}

/// Column `c` of a data line: a finite number, within the acceleration or rate limit.
fn parse_field(field: &str, c: usize, path: &Path, lineno: usize) -> Result<f64, ScenarioError> {
    let v: f64 = field.parse().map_err(|_| ScenarioError::CsvNotNumber {
        path: path.to_path_buf(),
        line: lineno,
        column: c + 1,
        name: HEADER[c].to_string(),
        value: field.to_string(),
    })?;
    if !v.is_finite() {
        return Err(ScenarioError::CsvNotFinite {
            path: path.to_path_buf(),
            line: lineno,
            column: c + 1,
            name: HEADER[c].to_string(),
            value: field.to_string(),
        });
    }
    if c > 0 {
        let (limit, unit) = if c <= 3 {
            (MAX_ACCEL, "m/s^2")
        } else {
            (MAX_OMEGA, "rad/s")
        };
        if v.abs() > limit {
            return Err(ScenarioError::CsvOutOfRange {
                path: path.to_path_buf(),
                line: lineno,
                column: c + 1,
                name: HEADER[c].to_string(),
                value: v,
                limit,
                unit,
            });
        }
    }
    Ok(v)
}

/// The time `t` of a data line after the previous ones: increasing, no larger gap than
/// `MAX_GAP_S`.
fn check_time(times: &[f64], t: f64, path: &Path, lineno: usize) -> Result<(), ScenarioError> {
    let Some(&previous) = times.last() else {
        return Ok(());
    };
    let reason = if t == previous {
        Some("duplicate time".to_string())
    } else if t < previous {
        Some("not increasing (times must be sorted)".to_string())
    } else if t - previous > MAX_GAP_S {
        Some(format!(
            "gap of {} s exceeds the limit {} s",
            t - previous,
            MAX_GAP_S
        ))
    } else {
        None
    };
    match reason {
        Some(reason) => Err(ScenarioError::CsvTime {
            path: path.to_path_buf(),
            line: lineno,
            value: t,
            previous,
            reason,
        }),
        None => Ok(()),
    }
}

fn check_header(line: &str, path: &Path, lineno: usize) -> Result<(), ScenarioError> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    for c in 0..fields.len().max(HEADER.len()) {
        let found = fields.get(c).copied().unwrap_or("");
        let expected = HEADER.get(c).copied().unwrap_or("(none)");
        if found != expected {
            return Err(ScenarioError::CsvHeader {
                path: path.to_path_buf(),
                line: lineno,
                column: c + 1,
                found: found.to_string(),
                expected: expected.to_string(),
            });
        }
    }
    Ok(())
}

/// Linear interpolation of the recorded samples onto `t_k = k dt` (times shifted to start at 0).
fn resample(times: &[f64], values: &[[f64; 6]], dt: f64) -> VehicleTrace {
    let t0 = times[0];
    let rel: Vec<f64> = times.iter().map(|t| t - t0).collect();
    let total = rel[rel.len() - 1];
    let n = (total / dt + 1e-9).floor() as usize + 1;
    let mut trace = VehicleTrace::zeros(dt, n);
    let mut i = 0;
    for k in 0..n {
        let tk = trace.t[k];
        while i + 2 < rel.len() && rel[i + 1] < tk {
            i += 1;
        }
        let (ta, tb) = (rel[i], rel[i + 1]);
        let s = ((tk - ta) / (tb - ta)).clamp(0.0, 1.0);
        let (a, b) = (values[i], values[i + 1]);
        for c in 0..3 {
            // (1 - s) a + s b is exact at both ends (s = 0 gives a, s = 1 gives b).
            trace.accel[k][c] = (1.0 - s) * a[c] + s * b[c];
            trace.omega[k][c] = (1.0 - s) * a[c + 3] + s * b[c + 3];
        }
    }
    trace
}

/// Formats a trace as CSV text (header then one row per sample). `decimals = None` writes the
/// shortest representation that reads back to the same `f64` (exact round trip); `Some(d)` writes
/// `d` digits after the decimal point (smaller files, error at most `0.5 * 10^-d`).
pub fn to_csv_string(trace: &VehicleTrace, decimals: Option<usize>) -> String {
    let mut out = String::with_capacity(trace.len() * 64 + 32);
    out.push_str(&HEADER.join(","));
    out.push('\n');
    for k in 0..trace.len() {
        let mut fields = Vec::with_capacity(7);
        fields.push(trace.t[k]);
        fields.extend_from_slice(&trace.channels(k));
        for (c, v) in fields.iter().enumerate() {
            if c > 0 {
                out.push(',');
            }
            // Writing to a String cannot fail.
            let _ = match decimals {
                None => write!(out, "{v}"),
                Some(d) => write!(out, "{v:.d$}"),
            };
        }
        out.push('\n');
    }
    out
}

/// Writes a trace as a CSV recording readable by [`read_csv`] (exact round trip, see
/// [`to_csv_string`] with `None`).
///
/// # Errors
/// [`ScenarioError::Io`] when the file cannot be written.
pub fn write_csv(path: &Path, trace: &VehicleTrace) -> Result<(), ScenarioError> {
    write_csv_with(path, trace, None, &[])
}

/// Writes a trace as CSV with `decimals` digits (see [`to_csv_string`]) and `comments` written as
/// `# ` lines before the header.
///
/// # Errors
/// [`ScenarioError::Io`] when the file cannot be written.
pub fn write_csv_with(
    path: &Path,
    trace: &VehicleTrace,
    decimals: Option<usize>,
    comments: &[&str],
) -> Result<(), ScenarioError> {
    let text = to_csv_with_comments(trace, decimals, comments);
    std::fs::write(path, text).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// [`to_csv_string`] preceded by `comments`, each written as one `# ` line before the header.
pub fn to_csv_with_comments<S: AsRef<str>>(
    trace: &VehicleTrace,
    decimals: Option<usize>,
    comments: &[S],
) -> String {
    let mut text = String::new();
    for c in comments {
        text.push_str("# ");
        text.push_str(c.as_ref());
        text.push('\n');
    }
    text.push_str(&to_csv_string(trace, decimals));
    text
}

/// Decimals of the drives the real-drive converters write (error at most 0.5e-4 in every
/// channel).
pub const DRIVE_DECIMALS: usize = 4;

/// Writes a drive converted from the data-set folder `dir` to `out`: the lines `provenance`
/// makes from the folder's name as `# ` comments, then the trace with [`DRIVE_DECIMALS`].
pub(crate) fn write_converted(
    dir: &Path,
    out: &Path,
    trace: &VehicleTrace,
    provenance: impl FnOnce(&str) -> Vec<String>,
) -> std::io::Result<()> {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    let text = to_csv_with_comments(trace, Some(DRIVE_DECIMALS), &provenance(&name));
    std::fs::write(out, text)
}
