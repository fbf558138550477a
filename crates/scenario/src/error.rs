//! Typed errors of scenario loading, CSV parsing and profile synthesis.
//!
//! Every message names the file, and for CSV input the line (1-based, counting every physical
//! line of the file) and the column, the offending value and the limit it breaks.

use std::path::PathBuf;

/// Errors of the scenario crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// A file or directory could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },

    /// The scenario file is not valid TOML or does not match the scenario format.
    #[error("{}: invalid scenario file: {message}", path.display())]
    Toml {
        /// The scenario file (`<embedded>` for the built-in default).
        path: PathBuf,
        /// The TOML parser's message (it names the line and the key).
        message: String,
    },

    /// A scenario parameter is out of its range or inconsistent with another one.
    #[error("{}: `{field}` = {value}: {reason}", path.display())]
    Param {
        /// The scenario file.
        path: PathBuf,
        /// Dotted key, e.g. `profile[2].segments[0].accel`.
        field: String,
        /// The value as given.
        value: String,
        /// Why it is rejected (names the limit).
        reason: String,
    },

    /// The CSV header line is not `t,ax,ay,az,wx,wy,wz`.
    #[error(
        "{}:{line}: column {column}: header field `{found}`, expected `{expected}` (header must be `t,ax,ay,az,wx,wy,wz`)",
        path.display()
    )]
    CsvHeader {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column number.
        column: usize,
        /// The field found (empty when missing).
        found: String,
        /// The field expected there (`(none)` for an extra column).
        expected: String,
    },

    /// A data row has too few or too many fields.
    #[error(
        "{}:{line}: {found} fields, expected {expected}: {detail}",
        path.display()
    )]
    CsvFieldCount {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Number of fields found.
        found: usize,
        /// Number of fields expected (7).
        expected: usize,
        /// Names the first missing column or the first extra one.
        detail: String,
    },

    /// A field is not a number.
    #[error("{}:{line}: column {column} (`{name}`): `{value}` is not a number", path.display())]
    CsvNotNumber {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column number.
        column: usize,
        /// Column name from the header.
        name: String,
        /// The field as written.
        value: String,
    },

    /// A field is NaN or infinite.
    #[error("{}:{line}: column {column} (`{name}`): `{value}` is not finite", path.display())]
    CsvNotFinite {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column number.
        column: usize,
        /// Column name from the header.
        name: String,
        /// The field as written.
        value: String,
    },

    /// A value is beyond its plausibility limit.
    #[error(
        "{}:{line}: column {column} (`{name}`): |{value}| exceeds the limit {limit} {unit}",
        path.display()
    )]
    CsvOutOfRange {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column number.
        column: usize,
        /// Column name from the header.
        name: String,
        /// The value read.
        value: f64,
        /// The limit on its magnitude.
        limit: f64,
        /// Unit of value and limit.
        unit: &'static str,
    },

    /// The time column does not increase strictly, or jumps by more than the gap limit.
    #[error(
        "{}:{line}: column 1 (`t`): t = {value} after t = {previous}: {reason}",
        path.display()
    )]
    CsvTime {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The time on this line, s.
        value: f64,
        /// The time on the previous data line, s.
        previous: f64,
        /// `not increasing`, `duplicate time` or the gap and its limit.
        reason: String,
    },

    /// Fewer than two data rows (nothing to interpolate).
    #[error("{}: {rows} data rows, at least {limit} needed", path.display())]
    CsvTooShort {
        /// The CSV file.
        path: PathBuf,
        /// Number of data rows found.
        rows: usize,
        /// Minimum number of rows (2).
        limit: usize,
    },

    /// The tick rate asked for (a caller's argument such as `--rate`) is out of range.
    #[error("tick rate {rate_hz} Hz is outside [{min}, {max}] Hz")]
    Rate {
        /// The rate given, Hz.
        rate_hz: String,
        /// Lowest accepted rate, Hz.
        min: f64,
        /// Highest accepted rate, Hz.
        max: f64,
    },

    /// The motion lasts longer than the limit.
    #[error("{}: the motion lasts {duration_s} s, longer than the {limit_s} s accepted", path.display())]
    TooLong {
        /// The scenario or CSV file.
        path: PathBuf,
        /// Its length, s.
        duration_s: String,
        /// The limit, s.
        limit_s: f64,
    },

    /// The motion has more samples at the tick rate than the limit.
    #[error(
        "{}: {duration_s} s at {rate_hz} Hz is {ticks} ticks, more than the {limit} accepted \
         (lower the rate or shorten the motion)",
        path.display()
    )]
    TooManyTicks {
        /// The scenario or CSV file.
        path: PathBuf,
        /// Samples it would need.
        ticks: String,
        /// Its length, s.
        duration_s: String,
        /// The tick rate, Hz.
        rate_hz: String,
        /// The limit.
        limit: usize,
    },

    /// A CSV file is larger than the limit.
    #[error("{}: {bytes} bytes, larger than the {limit} bytes accepted", path.display())]
    CsvTooLarge {
        /// The CSV file.
        path: PathBuf,
        /// Its size, bytes.
        bytes: u64,
        /// The limit, bytes.
        limit: u64,
    },

    /// A CSV file has more data rows than the limit.
    #[error("{}:{line}: more than {limit} data rows", path.display())]
    CsvTooManyRows {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line of the first row beyond the limit.
        line: usize,
        /// The limit.
        limit: usize,
    },

    /// A synthesized or loaded trace has a value beyond the plausibility limits.
    #[error(
        "{}: t = {t} s: `{channel}` = {value} exceeds the limit {limit} {unit}",
        path.display()
    )]
    TraceOutOfRange {
        /// The scenario or CSV file.
        path: PathBuf,
        /// Time of the sample, s.
        t: f64,
        /// Channel name (`ax` ... `wz`).
        channel: &'static str,
        /// The value.
        value: f64,
        /// The limit on its magnitude.
        limit: f64,
        /// Unit of value and limit.
        unit: &'static str,
    },
}

/// A parameter problem found while validating a profile component, before the file path is known.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ParamError {
    pub field: String,
    pub value: String,
    pub reason: String,
}

impl ParamError {
    pub(crate) fn new(
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        ParamError {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    pub(crate) fn at(self, path: &std::path::Path) -> ScenarioError {
        ScenarioError::Param {
            path: path.to_path_buf(),
            field: self.field,
            value: self.value,
            reason: self.reason,
        }
    }
}
