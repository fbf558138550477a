//! `washout drive`: the command line of the live loop (`washout_live::drive`), its summary on
//! stdout and its `--summary-json` file.
use std::io::Write as _;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

use washout_cueing::Mode;
use washout_live::console::parse_http_addr;
use washout_live::formats::url::InputUrl;
use washout_live::report::DriveReport;
use washout_live::rig_url::RigUrl;
use washout_live::summary::STDOUT_WRITE_ERRORS;
use washout_live::{Drive, DriveConfig};

use crate::args::FileArgs;
use crate::error::AppError;

/// Arguments of `washout drive`.
#[derive(Debug, Clone, clap::Args)]
pub struct DriveArgs {
    /// Scenario file (TOML) replayed in real time; default: the embedded ISO 3888-1 double lane
    /// change.
    #[arg(long, conflicts_with = "udp_input")]
    pub scenario: Option<PathBuf>,
    /// Repeat the scenario from its start when it ends (otherwise the drive ends with it).
    #[arg(long = "loop", conflicts_with = "udp_input")]
    pub repeat: bool,
    /// Live vehicle motion: listen for UDP telemetry on this address: `ADDR` or `wvm1://ADDR`
    /// (our WVM1/WVM2), `beamng://ADDR` (BeamNG MotionSim), `outsim://ADDR` (Live for Speed
    /// OutSim), with an optional axis mapping query (docs/protocols.md, "Simulator inputs").
    #[arg(long)]
    pub udp_input: Option<InputUrl>,
    /// Input older than this is stale: the vehicle at rest is cued instead, ms.
    #[arg(long, default_value_t = 100)]
    pub input_timeout_ms: u64,
    /// Accept vehicle input only from this sender (address and port); default: the first
    /// valid sender until its stream goes stale.
    #[arg(long, requires = "udp_input")]
    pub input_peer: Option<SocketAddr>,
    /// Require authenticated `WVM2` input packets (HMAC-SHA-256) keyed with this file's
    /// contents (mode 600).
    #[arg(long, requires = "udp_input")]
    pub input_key: Option<PathBuf>,
    /// Tracking monitor: largest distance of a leg's feedback outside the band of its recent
    /// setpoints, m.
    #[arg(long, default_value_t = 0.015)]
    pub track_error_m: f64,
    /// Tracking monitor: the base's expected response lag (the band's window), ms.
    #[arg(long, default_value_t = 150)]
    pub track_lag_ms: u64,
    /// Tracking monitor: consecutive samples beyond the error tolerated (one more faults).
    #[arg(long, default_value_t = 2)]
    pub track_ticks: u32,
    /// Accept these safety options beyond their plausible range, deliberately (each logs a
    /// warning): a comma-separated list of `input-timeout-ms`, `track-error-m`, `track-lag-ms`,
    /// `track-ticks` (ranges: docs/live-operation.md, "Plausible safety options").
    #[arg(long, value_delimiter = ',', value_name = "OPTION,...")]
    pub allow_implausible: Vec<String>,
    /// Control rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Cueing algorithm at start (switch while running with `mode ...` on the control port).
    #[arg(long, default_value = "classical")]
    pub mode: Mode,
    /// `--platform`, `--config`.
    #[command(flatten)]
    pub files: FileArgs,
    /// Motion base: `sim`, `moog://HOST:PORT`, `record:FILE` or `record:FILE,<sim|moog://...>`
    /// (`record:` writes the CSV `t,wall_t,state,sp_v1..6,sp_dv1..6,fb_v1..6,faults`, whole rows,
    /// at least every 50 ms; docs/live-operation.md, "Recording").
    #[arg(long, default_value = "sim")]
    pub rig: RigUrl,
    /// Control interface: a line protocol on this TCP address (e.g. 127.0.0.1:7000); off by
    /// default.
    #[arg(long)]
    pub control: Option<SocketAddr>,
    /// Stop after this much driving time (from Engaged), s.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Give up when the base has not engaged after this long, s.
    #[arg(long, default_value_t = 30.0)]
    pub engage_timeout_s: f64,
    /// Interval of the status line, s.
    #[arg(long, default_value_t = 1.0)]
    pub status_every_s: f64,
    /// Also write the end-of-drive summary as JSON to this file (fields: `crates/live/src/summary.rs`).
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Operator console: serve the web page on this address (`PORT` alone: 127.0.0.1:PORT);
    /// off by default. A non-loopback address requires an access token.
    #[arg(long, value_parser = parse_http_addr)]
    pub http: Option<SocketAddr>,
    /// The console's access token, from this file (mode 600); default: the environment
    /// variable `WASHOUT_HTTP_TOKEN`, if set.
    #[arg(long, requires = "http")]
    pub http_token_file: Option<PathBuf>,
}

impl From<&DriveArgs> for DriveConfig {
    fn from(a: &DriveArgs) -> DriveConfig {
        DriveConfig {
            scenario: a.scenario.clone(),
            repeat: a.repeat,
            udp_input: a.udp_input.clone(),
            input_timeout_ms: a.input_timeout_ms,
            input_peer: a.input_peer,
            input_key: a.input_key.clone(),
            track_error_m: a.track_error_m,
            track_lag_ms: a.track_lag_ms,
            track_ticks: a.track_ticks,
            allow_implausible: a.allow_implausible.clone(),
            rate_hz: a.rate,
            mode: a.mode,
            platform: a.files.platform.clone(),
            config: a.files.config.clone(),
            rig: a.rig.clone(),
            control: a.control,
            duration_s: a.duration_s,
            engage_timeout_s: a.engage_timeout_s,
            status_every_s: a.status_every_s,
            http: a.http,
            http_token_file: a.http_token_file.clone(),
        }
    }
}

/// Print the end-of-drive summary to stdout. A line stdout refuses (a closed pipe) is counted
/// in [`STDOUT_WRITE_ERRORS`], never a panic.
fn print_summary(report: &DriveReport) {
    let mut out = std::io::stdout().lock();
    for line in report.to_string().lines() {
        if writeln!(out, "{line}").is_err() {
            STDOUT_WRITE_ERRORS.fetch_add(1, Ordering::Relaxed);
        }
    }
    if out.flush().is_err() {
        STDOUT_WRITE_ERRORS.fetch_add(1, Ordering::Relaxed);
    }
}

/// `washout drive`.
pub fn main(args: DriveArgs) -> Result<(), AppError> {
    let mut drive = Drive::open(&DriveConfig::from(&args))?;
    let signals = drive.signal_counter();
    ctrlc::set_handler(move || {
        signals.fetch_add(1, Ordering::Relaxed);
    })
    .map_err(|e| format!("cannot install the Ctrl-C/SIGTERM handler: {e}"))?;
    if let Some(addr) = drive.control_addr() {
        tracing::info!(%addr, "control port listening");
    }
    if let Some(addr) = drive.console_addr() {
        tracing::info!(url = %format_args!("http://{addr}/"), "operator console listening");
    }
    let (stats, result) = drive.run();
    let report = drive.report(&stats);
    print_summary(&report);
    let reason = result.as_ref().err().map(ToString::to_string);
    drive.finish_console(reason.as_deref());
    if let Some(path) = &args.summary_json {
        let text = serde_json::to_string_pretty(&report.summary())
            .map_err(|e| format!("cannot encode the drive summary: {e}"))?;
        std::fs::write(path, text + "\n")
            .map_err(|e| format!("cannot write the drive summary {}: {e}", path.display()))?;
    }
    Ok(result?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        drive: DriveArgs,
    }

    #[test]
    fn the_command_line_defaults_are_the_library_defaults() {
        let cli = Cli::try_parse_from(["drive"]).unwrap();
        assert_eq!(DriveConfig::from(&cli.drive), DriveConfig::default());
    }
}
