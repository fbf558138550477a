//! Reading one trip of the Driver Behavior Dataset: the sensor CSVs, the labelled events and
//! the trip's start time (file layout in the [module docs](super)).

use std::path::{Path, PathBuf};

use super::DbdError;

/// Largest accepted step between two consecutive samples of a sensor (after sorting), s. A
/// longer gap is missing data, and interpolating across it would invent motion.
pub const MAX_SENSOR_GAP_S: f64 = 0.5;

/// Plausibility limit on a sensor value (m/s^2 or rad/s); larger values are data errors.
pub const MAX_SENSOR_VALUE: f64 = 100.0;

/// Header of the sensor files.
pub const SENSOR_HEADER: [&str; 5] = ["timestamp", "uptimeNanos", "x", "y", "z"];

/// Header of `groundTruth.csv`.
pub const EVENTS_HEADER: [&str; 3] = ["evento", "inicio", "fim"];

/// File of the linear acceleration (gravity removed), earth frame.
pub const LINEAR_ACCEL_FILE: &str = "aceleracaoLinear_terra.csv";

/// File of the angular velocity, earth frame.
pub const GYRO_FILE: &str = "giroscopio_terra.csv";

/// File of the labelled events.
pub const EVENTS_FILE: &str = "groundTruth.csv";

/// File of the trip's metadata (first collection uptime).
pub const TRIP_FILE: &str = "viagem.json";

/// One sensor's samples on the trip clock, sorted by time, duplicates merged.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSeries {
    /// Sample times, s since the trip start (`(uptimeNanos - firstCollectionUptimeNanos) 1e-9`),
    /// strictly increasing.
    pub t: Vec<f64>,
    /// Earth-frame values (x east, y north, z up), m/s^2 or rad/s.
    pub v: Vec<[f64; 3]>,
    /// Rows whose uptime was below the previous row's (sorted back into place).
    pub reordered: usize,
    /// Rows that shared their uptime with another row (averaged into one sample).
    pub merged: usize,
}

/// The kind of a labelled event (`evento` in `groundTruth.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventKind {
    /// `freada_agressiva`: aggressive braking.
    Braking,
    /// `aceleracao_agressiva`: aggressive acceleration.
    Acceleration,
    /// `curva_esquerda_agressiva`: aggressive left turn.
    LeftTurn,
    /// `curva_direita_agressiva`: aggressive right turn.
    RightTurn,
    /// `troca_faixa_esquerda_agressiva`: aggressive lane change to the left.
    LaneChangeLeft,
    /// `troca_faixa_direita_agressiva`: aggressive lane change to the right.
    LaneChangeRight,
    /// `evento_nao_agressivo`: a non-aggressive event of any type.
    NonAggressive,
}

impl EventKind {
    /// The label as written in `groundTruth.csv`.
    pub fn label(self) -> &'static str {
        match self {
            EventKind::Braking => "freada_agressiva",
            EventKind::Acceleration => "aceleracao_agressiva",
            EventKind::LeftTurn => "curva_esquerda_agressiva",
            EventKind::RightTurn => "curva_direita_agressiva",
            EventKind::LaneChangeLeft => "troca_faixa_esquerda_agressiva",
            EventKind::LaneChangeRight => "troca_faixa_direita_agressiva",
            EventKind::NonAggressive => "evento_nao_agressivo",
        }
    }

    /// Every kind, in the order of [`EventKind::label`]'s match.
    pub const ALL: [EventKind; 7] = [
        EventKind::Braking,
        EventKind::Acceleration,
        EventKind::LeftTurn,
        EventKind::RightTurn,
        EventKind::LaneChangeLeft,
        EventKind::LaneChangeRight,
        EventKind::NonAggressive,
    ];

    fn from_label(label: &str) -> Option<Self> {
        EventKind::ALL.into_iter().find(|k| k.label() == label)
    }

    /// The sign of the longitudinal acceleration of a straight-line event: -1 braking, +1
    /// acceleration, `None` for the other kinds.
    pub fn longitudinal_sign(self) -> Option<f64> {
        match self {
            EventKind::Braking => Some(-1.0),
            EventKind::Acceleration => Some(1.0),
            _ => None,
        }
    }
}

/// One labelled event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// What the driver did.
    pub kind: EventKind,
    /// Start, s since the trip start (`inicio`).
    pub start_s: f64,
    /// End, s since the trip start (`fim`).
    pub end_s: f64,
}

/// One trip as read from its folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Trip {
    /// The trip folder.
    pub dir: PathBuf,
    /// `firstCollectionUptimeNanos` of `viagem.json`: trip time 0, ns of phone uptime.
    pub first_uptime_ns: i64,
    /// Linear acceleration (gravity removed), earth frame, m/s^2.
    pub accel: SensorSeries,
    /// Angular velocity, earth frame, rad/s.
    pub gyro: SensorSeries,
    /// The labelled events, in file order.
    pub events: Vec<Event>,
}

impl Trip {
    /// Reads the trip folder `dir` (e.g. `.../driver-behavior-dataset/17`).
    ///
    /// # Errors
    /// A [`DbdError`] naming the file (and for CSV content the line and column), the value and
    /// the limit: unreadable files, wrong headers, non-numbers, values beyond
    /// [`MAX_SENSOR_VALUE`], gaps beyond [`MAX_SENSOR_GAP_S`], unknown event labels, an event
    /// that ends before it starts, a `viagem.json` without `firstCollectionUptimeNanos`.
    pub fn read(dir: &Path) -> Result<Trip, DbdError> {
        let first_uptime_ns = read_first_uptime(&dir.join(TRIP_FILE))?;
        let accel = read_sensor(&dir.join(LINEAR_ACCEL_FILE), first_uptime_ns)?;
        let gyro = read_sensor(&dir.join(GYRO_FILE), first_uptime_ns)?;
        let events = read_events(&dir.join(EVENTS_FILE))?;
        Ok(Trip {
            dir: dir.to_path_buf(),
            first_uptime_ns,
            accel,
            gyro,
            events,
        })
    }
}

fn read_text(path: &Path) -> Result<String, DbdError> {
    std::fs::read_to_string(path).map_err(|source| DbdError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// `firstCollectionUptimeNanos` of `viagem.json`.
pub fn read_first_uptime(path: &Path) -> Result<i64, DbdError> {
    #[derive(serde::Deserialize)]
    #[serde(rename_all = "camelCase")]
    struct Viagem {
        first_collection_uptime_nanos: i64,
    }
    let text = read_text(path)?;
    let v: Viagem = serde_json::from_str(&text).map_err(|e| DbdError::Json {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(v.first_collection_uptime_nanos)
}

/// Data lines of a CSV text with their 1-based line numbers, after a header checked against
/// `header` (fields compared after trimming; a UTF-8 BOM and `\r\n` accepted; empty lines
/// skipped only at the end).
fn csv_lines<'a>(
    text: &'a str,
    path: &Path,
    header: &[&str],
) -> Result<Vec<(usize, &'a str)>, DbdError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .enumerate()
        .map(|(i, l)| (i + 1, l));
    let (_, first) = lines.next().unwrap_or((1, ""));
    let found: Vec<&str> = first.split(',').map(str::trim).collect();
    if found != header {
        return Err(DbdError::Header {
            path: path.to_path_buf(),
            found: first.to_string(),
            expected: header.join(","),
        });
    }
    let mut rows: Vec<(usize, &str)> = lines.collect();
    while rows.last().is_some_and(|(_, l)| l.trim().is_empty()) {
        rows.pop();
    }
    Ok(rows)
}

fn fields<'a>(
    line: &'a str,
    lineno: usize,
    path: &Path,
    n: usize,
) -> Result<Vec<&'a str>, DbdError> {
    let f: Vec<&str> = line.split(',').map(str::trim).collect();
    if f.len() != n {
        return Err(DbdError::FieldCount {
            path: path.to_path_buf(),
            line: lineno,
            found: f.len(),
            expected: n,
        });
    }
    Ok(f)
}

fn number<T: std::str::FromStr>(
    field: &str,
    path: &Path,
    line: usize,
    column: usize,
    name: &str,
) -> Result<T, DbdError> {
    field.parse().map_err(|_| DbdError::NotNumber {
        path: path.to_path_buf(),
        line,
        column,
        name: name.to_string(),
        value: field.to_string(),
    })
}

/// Reads one sensor file (`timestamp,uptimeNanos,x,y,z`) onto the trip clock.
///
/// The wall-clock `timestamp` column is ignored (whole seconds only); time is `uptimeNanos`.
/// Rows are sorted stably by uptime (a row earlier than its predecessor counts in
/// [`SensorSeries::reordered`]); rows sharing an uptime are averaged into one sample
/// ([`SensorSeries::merged`]).
pub fn read_sensor(path: &Path, first_uptime_ns: i64) -> Result<SensorSeries, DbdError> {
    let text = read_text(path)?;
    parse_sensor(&text, path, first_uptime_ns)
}

/// Parses sensor CSV text as [`read_sensor`] does; `path` names the file in errors.
pub fn parse_sensor(
    text: &str,
    path: &Path,
    first_uptime_ns: i64,
) -> Result<SensorSeries, DbdError> {
    let rows = csv_lines(text, path, &SENSOR_HEADER)?;
    // (uptime, line, values)
    let mut samples: Vec<(i64, usize, [f64; 3])> = Vec::with_capacity(rows.len());
    let mut reordered = 0;
    for (lineno, line) in rows {
        let f = fields(line, lineno, path, SENSOR_HEADER.len())?;
        let uptime: i64 = number(f[1], path, lineno, 2, SENSOR_HEADER[1])?;
        let mut v = [0.0; 3];
        for c in 0..3 {
            let x: f64 = number(f[c + 2], path, lineno, c + 3, SENSOR_HEADER[c + 2])?;
            if !x.is_finite() || x.abs() > MAX_SENSOR_VALUE {
                return Err(DbdError::OutOfRange {
                    path: path.to_path_buf(),
                    line: lineno,
                    column: c + 3,
                    name: SENSOR_HEADER[c + 2].to_string(),
                    value: f[c + 2].to_string(),
                    limit: MAX_SENSOR_VALUE,
                });
            }
            v[c] = x;
        }
        if samples.last().is_some_and(|s| uptime < s.0) {
            reordered += 1;
        }
        samples.push((uptime, lineno, v));
    }
    samples.sort_by_key(|s| s.0);
    let mut t = Vec::with_capacity(samples.len());
    let mut v: Vec<[f64; 3]> = Vec::with_capacity(samples.len());
    let mut merged = 0;
    let mut i = 0;
    while i < samples.len() {
        let mut j = i + 1;
        while j < samples.len() && samples[j].0 == samples[i].0 {
            j += 1;
        }
        let count = (j - i) as f64;
        let mut mean = [0.0; 3];
        for s in &samples[i..j] {
            for (m, v) in mean.iter_mut().zip(s.2) {
                *m += v / count;
            }
        }
        if j - i > 1 {
            merged += j - i;
        }
        let time = (samples[i].0 - first_uptime_ns) as f64 * 1e-9;
        if let Some(&previous) = t.last() {
            let gap: f64 = time - previous;
            if gap > MAX_SENSOR_GAP_S {
                return Err(DbdError::Gap {
                    path: path.to_path_buf(),
                    line: samples[i].1,
                    t: time,
                    previous,
                    limit: MAX_SENSOR_GAP_S,
                });
            }
        }
        t.push(time);
        v.push(mean);
        i = j;
    }
    if t.len() < 2 {
        return Err(DbdError::TooShort {
            path: path.to_path_buf(),
            rows: t.len(),
            limit: 2,
        });
    }
    Ok(SensorSeries {
        t,
        v,
        reordered,
        merged,
    })
}

/// Reads `groundTruth.csv` (`evento, inicio, fim`).
pub fn read_events(path: &Path) -> Result<Vec<Event>, DbdError> {
    let text = read_text(path)?;
    parse_events(&text, path)
}

/// Parses `groundTruth.csv` text as [`read_events`] does.
pub fn parse_events(text: &str, path: &Path) -> Result<Vec<Event>, DbdError> {
    let mut events = Vec::new();
    for (lineno, line) in csv_lines(text, path, &EVENTS_HEADER)? {
        let f = fields(line, lineno, path, EVENTS_HEADER.len())?;
        let kind = EventKind::from_label(f[0]).ok_or_else(|| DbdError::UnknownEvent {
            path: path.to_path_buf(),
            line: lineno,
            value: f[0].to_string(),
        })?;
        let start_s: f64 = number(f[1], path, lineno, 2, EVENTS_HEADER[1])?;
        let end_s: f64 = number(f[2], path, lineno, 3, EVENTS_HEADER[2])?;
        if !(start_s.is_finite() && end_s.is_finite() && start_s >= 0.0 && end_s > start_s) {
            return Err(DbdError::EventTimes {
                path: path.to_path_buf(),
                line: lineno,
                start_s,
                end_s,
            });
        }
        events.push(Event {
            kind,
            start_s,
            end_s,
        });
    }
    Ok(events)
}
