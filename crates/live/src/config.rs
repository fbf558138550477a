//! The settings of a drive ([`DriveConfig`]) and their checks: hard limits first, then the
//! plausible ranges of the safety options (docs/live-operation.md, "Plausible safety
//! options"). Each setting is named in errors and warnings as its `washout drive` option.
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use washout_cueing::Mode;
use washout_kinematics::Platform;
use washout_rig::{TrackingConfig, TrackingMonitor};

use crate::error::LiveError;
use crate::formats::url::InputUrl;
use crate::rig_url::RigUrl;
use crate::timing::{seconds_option, MAX_OPTION_S};

/// Everything a drive is set up from (the options of `washout drive`, in SI units where they
/// have one; the defaults are the command's).
#[derive(Debug, Clone, PartialEq)]
pub struct DriveConfig {
    /// Scenario replayed in real time; `None`: the embedded ISO 3888-1 double lane change.
    pub scenario: Option<PathBuf>,
    /// Repeat the scenario from its start when it ends.
    pub repeat: bool,
    /// Live vehicle motion over UDP instead of the scenario.
    pub udp_input: Option<InputUrl>,
    /// UDP input older than this is stale, ms (1..=60000).
    pub input_timeout_ms: u64,
    /// Accept vehicle input only from this sender.
    pub input_peer: Option<SocketAddr>,
    /// Key file of authenticated `WVM2` input.
    pub input_key: Option<PathBuf>,
    /// Tracking monitor: largest feedback error outside the setpoint band, m.
    pub track_error_m: f64,
    /// Tracking monitor: the base's expected lag, ms.
    pub track_lag_ms: u64,
    /// Tracking monitor: consecutive samples beyond the error tolerated.
    pub track_ticks: u32,
    /// Safety options accepted beyond their plausible range (names of
    /// [`IMPLAUSIBLE_OPTIONS`], with or without the leading `--`).
    pub allow_implausible: Vec<String>,
    /// Control rate, Hz (1..=2000).
    pub rate_hz: f64,
    /// Cueing algorithm at start.
    pub mode: Mode,
    /// Platform file; `None`: the scenario's, else the embedded IFV base.
    pub platform: Option<PathBuf>,
    /// Controller configuration; `None`: the scenario's, else the embedded default.
    pub config: Option<PathBuf>,
    /// The motion base.
    pub rig: RigUrl,
    /// TCP address of the control port.
    pub control: Option<SocketAddr>,
    /// Stop after this much driving time, s.
    pub duration_s: Option<f64>,
    /// Give up when the base has not engaged after this long, s.
    pub engage_timeout_s: f64,
    /// Interval of the status log line, s.
    pub status_every_s: f64,
    /// Address of the operator console.
    pub http: Option<SocketAddr>,
    /// The console's token file; `None`: the environment variable, if set.
    pub http_token_file: Option<PathBuf>,
}

impl Default for DriveConfig {
    fn default() -> Self {
        DriveConfig {
            scenario: None,
            repeat: false,
            udp_input: None,
            input_timeout_ms: 100,
            input_peer: None,
            input_key: None,
            track_error_m: 0.015,
            track_lag_ms: 150,
            track_ticks: 2,
            allow_implausible: Vec::new(),
            rate_hz: 100.0,
            mode: Mode::Classical,
            platform: None,
            config: None,
            rig: RigUrl::Sim,
            control: None,
            duration_s: None,
            engage_timeout_s: 30.0,
            status_every_s: 1.0,
            http: None,
            http_token_file: None,
        }
    }
}

/// The options `--allow-implausible` can name.
pub const IMPLAUSIBLE_OPTIONS: [&str; 4] = [
    "input-timeout-ms",
    "track-error-m",
    "track-lag-ms",
    "track-ticks",
];
/// Largest plausible `--input-timeout-ms`.
const PLAUSIBLE_INPUT_TIMEOUT_MS: u64 = 1000;

/// The settings within their hard limits, as the loop uses them.
#[derive(Debug)]
pub(crate) struct Limits {
    /// The tick, s.
    pub dt: f64,
    pub engage_timeout: Duration,
    pub status_every: Duration,
    pub tracking: TrackingConfig,
    pub monitor: TrackingMonitor,
}

impl DriveConfig {
    /// Check the hard limits of the settings (nothing opened yet).
    pub(crate) fn check_limits(&self) -> Result<Limits, LiveError> {
        if !(self.rate_hz.is_finite() && (1.0..=2000.0).contains(&self.rate_hz)) {
            return Err(LiveError::setting(
                "--rate",
                format_args!("{} Hz", self.rate_hz),
                "must lie in [1, 2000] Hz",
            ));
        }
        if let Some(d) = self.duration_s {
            seconds_option("--duration-s", d, MAX_OPTION_S)?;
        }
        let engage_timeout =
            seconds_option("--engage-timeout-s", self.engage_timeout_s, MAX_OPTION_S)?;
        let status_every = seconds_option("--status-every-s", self.status_every_s, MAX_OPTION_S)?;
        if self.input_timeout_ms == 0 || self.input_timeout_ms > 60_000 {
            return Err(LiveError::setting(
                "--input-timeout-ms",
                self.input_timeout_ms,
                "must lie in 1..=60000 ms",
            ));
        }
        let tracking = TrackingConfig {
            max_error: self.track_error_m,
            lag: Duration::from_millis(self.track_lag_ms),
            max_ticks: self.track_ticks,
        };
        let monitor =
            TrackingMonitor::new(tracking, 1.0 / self.rate_hz).map_err(LiveError::Tracking)?;
        Ok(Limits {
            dt: 1.0 / self.rate_hz,
            engage_timeout,
            status_every,
            tracking,
            monitor,
        })
    }

    /// Safety options beyond their plausible range are errors naming the option, the value,
    /// the range and the override, unless `allow_implausible` names them (then a warning each).
    pub(crate) fn check_plausible(
        &self,
        tracking: &TrackingConfig,
        platform: &Platform,
        dt: f64,
    ) -> Result<(), LiveError> {
        let allowed: Vec<&str> = self
            .allow_implausible
            .iter()
            .map(|a| a.trim().trim_start_matches("--"))
            .collect();
        if let Some(bad) = allowed.iter().find(|a| !IMPLAUSIBLE_OPTIONS.contains(a)) {
            return Err(LiveError::NotImplausible {
                name: bad.to_string(),
                known: IMPLAUSIBLE_OPTIONS.join(", "),
            });
        }
        let mut found: Vec<(&'static str, String, String, String)> = Vec::new();
        if self.input_timeout_ms > PLAUSIBLE_INPUT_TIMEOUT_MS {
            found.push((
                "input-timeout-ms",
                self.input_timeout_ms.to_string(),
                format!("1..={PLAUSIBLE_INPUT_TIMEOUT_MS} ms"),
                "the last cue is held this long after the sender stops; beyond a second the occupant feels a cue of a vehicle that is gone".to_string(),
            ));
        }
        for i in tracking.implausible(platform.stroke_min, platform.stroke_max, dt) {
            let option = match i.setting {
                "max_error" => "track-error-m",
                "lag" => "track-lag-ms",
                _ => "track-ticks",
            };
            found.push((option, i.value, i.range, i.why));
        }
        for (option, value, range, why) in found {
            if allowed.contains(&option) {
                tracing::warn!(
                    option = format_args!("--{option}"),
                    value = %value,
                    plausible = %range,
                    "IMPLAUSIBLE safety option accepted deliberately (--allow-implausible): {why}"
                );
            } else {
                return Err(LiveError::Implausible {
                    option,
                    value,
                    range,
                    why,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits_error(cfg: DriveConfig) -> String {
        cfg.check_limits().unwrap_err().to_string()
    }

    #[test]
    fn settings_beyond_their_limits_name_the_option_the_value_and_the_limit() {
        let e = limits_error(DriveConfig {
            rate_hz: 5000.0,
            ..DriveConfig::default()
        });
        assert_eq!(e, "--rate 5000 Hz: must lie in [1, 2000] Hz");
        let e = limits_error(DriveConfig {
            input_timeout_ms: 0,
            ..DriveConfig::default()
        });
        assert_eq!(e, "--input-timeout-ms 0: must lie in 1..=60000 ms");
        let e = limits_error(DriveConfig {
            engage_timeout_s: f64::NAN,
            ..DriveConfig::default()
        });
        assert!(e.starts_with("--engage-timeout-s NaN: "), "{e}");
        assert!(DriveConfig::default().check_limits().is_ok());
    }

    #[test]
    fn implausible_options_are_refused_unless_named() {
        let platform = Platform::default_ifv();
        let cfg = DriveConfig {
            input_timeout_ms: 5000,
            ..DriveConfig::default()
        };
        let limits = cfg.check_limits().unwrap();
        let e = cfg
            .check_plausible(&limits.tracking, &platform, limits.dt)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("--input-timeout-ms 5000: outside the plausible range 1..=1000 ms ("),
            "{e}"
        );
        assert!(
            e.ends_with("add `--allow-implausible input-timeout-ms`"),
            "{e}"
        );
        let allowed = DriveConfig {
            allow_implausible: vec!["--input-timeout-ms".into()],
            ..cfg.clone()
        };
        assert!(allowed
            .check_plausible(&limits.tracking, &platform, limits.dt)
            .is_ok());
        let unknown = DriveConfig {
            allow_implausible: vec!["rate".into()],
            ..cfg
        };
        let e = unknown
            .check_plausible(&limits.tracking, &platform, limits.dt)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "--allow-implausible rate: not an option with a plausible range (one of input-timeout-ms, track-error-m, track-lag-ms, track-ticks)"
        );
    }
}
