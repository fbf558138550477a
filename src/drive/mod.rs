//! `washout drive`: live motion cueing at a fixed rate onto a motion base.
//!
//! The loop (default 100 Hz) runs on absolute deadlines ([`timing`]); each tick
//! 1. handles signals and at most a few control commands ([`control`]),
//! 2. takes the vehicle motion ([`input`]: a scenario replayed in real time or a live UDP
//!    stream; stale input → the vehicle at rest),
//! 3. runs the [`washout_sim::live`] pipeline (cueing → inverse kinematics → supervisor → feed-forward),
//! 4. sends the setpoint and polls the rig ([`rig_url`] selects the backend).
//!
//! Lifecycle: engage at start, holding neutral until the base reports Engaged (timeout
//! `--engage-timeout-s`); drive; at the end (duration, end of the scenario, `quit`, `park`,
//! Ctrl-C, SIGTERM or SIGHUP) the controlled stop ([`washout_sim::stop`]) returns the pose to
//! neutral inside the false-rotation band and the piston limits, then parks and waits for
//! Parked. `estop` is the emergency stop: the supervisor alone washes to neutral at the piston
//! limits (the fastest stop the actuators allow), then parks and holds.
//! A lost feedback ([`RigError::FeedbackLost`]) or a fault reported by the base ends the drive at
//! once: one error line saying why, a park request, and a non-zero exit. A second Ctrl-C parks
//! at once and exits.
//!
//! Tracing: a `tick` span per tick at debug level, state changes at info, faults at warn/error,
//! and a status line every `--status-every-s` (default 1 s) at info.
pub mod console;
pub mod control;
pub mod formats;
pub mod input;
pub mod preview_wire;
pub mod rig_url;
pub mod summary;
pub mod timing;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use washout_cueing::{CueStatus, Mode, VehicleMotion};
use washout_kinematics::Platform;
use washout_rig::{
    Actuator, Feedback, RigError, RigState, Setpoint, SupervisorConfig, TrackingConfig,
    TrackingMonitor,
};

use washout_sim::live::{Pipeline, TickOutput};
use washout_sim::preview::{PreviewChannel, PreviewConfig};
use washout_sim::{load, MotionSource};

use crate::args::FileArgs;
use crate::run::AppError;
use console::{Console, ConsoleSetup};
use control::{Answer, Command, ControlServer};
use formats::{InputFormat, InputUrl};
use input::{Input, InputConfig, InputCounters, InputKey, InputSample, Replay, UdpInput};
use rig_url::RigUrl;
use timing::{deadline_after, seconds_option, Histogram, Pacer, LATE_FRACTION, MAX_OPTION_S};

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
    /// OutSim), with an optional axis mapping query (../../docs/protocols.md, "Simulator inputs").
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
    /// `track-ticks` (ranges: ../../docs/live-operation.md, "Live driving").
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
    /// Also write the end-of-drive summary as JSON to this file (fields: `src/drive/summary.rs`).
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Operator console: serve the web page on this address (`PORT` alone: 127.0.0.1:PORT);
    /// off by default. A non-loopback address requires an access token.
    #[arg(long, value_parser = console::parse_http_addr)]
    pub http: Option<SocketAddr>,
    /// The console's access token, from this file (mode 600); default: the environment
    /// variable `WASHOUT_HTTP_TOKEN`, if set.
    #[arg(long, requires = "http")]
    pub http_token_file: Option<PathBuf>,
}

/// The options `--allow-implausible` can name.
const IMPLAUSIBLE_OPTIONS: [&str; 4] = [
    "input-timeout-ms",
    "track-error-m",
    "track-lag-ms",
    "track-ticks",
];
/// Largest plausible `--input-timeout-ms`.
const PLAUSIBLE_INPUT_TIMEOUT_MS: u64 = 1000;

/// Safety options beyond their plausible range are errors naming the option, the value, the
/// range and the override, unless `--allow-implausible` names them (then a warning each).
fn check_plausible_options(
    args: &DriveArgs,
    tracking: &TrackingConfig,
    platform: &Platform,
    dt: f64,
) -> Result<(), AppError> {
    let allowed: Vec<&str> = args
        .allow_implausible
        .iter()
        .map(|a| a.trim().trim_start_matches("--"))
        .collect();
    if let Some(bad) = allowed.iter().find(|a| !IMPLAUSIBLE_OPTIONS.contains(a)) {
        return Err(format!(
            "--allow-implausible {bad}: not an option with a plausible range (one of {})",
            IMPLAUSIBLE_OPTIONS.join(", ")
        )
        .into());
    }
    let mut found: Vec<(&str, String, String, String)> = Vec::new();
    if args.input_timeout_ms > PLAUSIBLE_INPUT_TIMEOUT_MS {
        found.push((
            "input-timeout-ms",
            args.input_timeout_ms.to_string(),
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
            return Err(format!(
                "--{option} {value}: outside the plausible range {range} ({why}); if it is deliberate, add `--allow-implausible {option}`"
            )
            .into());
        }
    }
    Ok(())
}

/// Everything a drive needs, opened.
pub struct Drive {
    platform: Platform,
    pipeline: Pipeline,
    rig: Box<dyn Actuator>,
    rig_url: RigUrl,
    input: Input,
    control: Option<ControlServer>,
    console: Option<Console>,
    period: Duration,
    duration_s: Option<f64>,
    engage_timeout: Duration,
    status_every: Duration,
    signals: Arc<AtomicUsize>,
    tracking: TrackingMonitor,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum After {
    Hold,
    Exit,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Engaging {
        since: Instant,
    },
    Driving,
    Washing {
        since: Instant,
        then: After,
        fast: bool,
    },
    Parking {
        since: Instant,
        then: After,
    },
    Parked,
}

impl Phase {
    fn name(&self) -> &'static str {
        match self {
            Phase::Engaging { .. } => "engaging",
            Phase::Driving => "driving",
            Phase::Washing { .. } => "washing-out",
            Phase::Parking { .. } => "parking",
            Phase::Parked => "parked",
        }
    }
}

/// Longest wash to neutral before parking anyway (the controlled stop from the largest tilt
/// takes about 15 s).
const WASH_TIMEOUT: Duration = Duration::from_secs(60);
/// Longest wait for Parked after a park request.
const PARK_TIMEOUT: Duration = Duration::from_secs(30);
/// Wash-out counts as done within this distance (m) and speed (m/s) of neutral.
const NEUTRAL_TOL: f64 = 1e-4;

/// Figures of a drive, printed at the end.
#[derive(Debug, Clone)]
pub struct DriveStats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks while driving (cueing active).
    pub drive_ticks: u64,
    /// Ticks whose lateness exceeded `LATE_FRACTION` of the period.
    pub late: u64,
    /// Deadlines skipped (ticks more than a period late).
    pub skipped: u64,
    /// Lateness of every tick.
    pub lateness: Histogram,
    /// Cueing step time of every driving tick.
    pub solve: Histogram,
    /// Work time of every tick (wake-up to the end of the tick's processing).
    pub work: Histogram,
    /// Cueing fallbacks.
    pub fallbacks: u64,
    /// Cueing steps that failed.
    pub cue_errors: u64,
    /// Largest stroke fraction of any setpoint.
    pub max_stroke: f64,
    /// Setpoints with a displacement outside the stroke.
    pub stroke_violations: u64,
    /// Vehicle input counters.
    pub input: InputCounters,
    /// Tick rate over the last status window, Hz.
    pub last_rate_hz: f64,
    /// Lateness p99 over the last status window, µs.
    pub last_late_p99_us: u64,
    /// Cueing solve time p99 over the last status window, µs.
    pub last_solve_p99_us: u64,
    window_lateness: Histogram,
    window_solve: Histogram,
    window_ticks: u64,
    window_start: Instant,
    window_stroke: f64,
    window_clamped: u64,
    window_fallbacks: u64,
}

impl DriveStats {
    /// Empty figures, the status window starting at `now`.
    pub fn new(now: Instant) -> DriveStats {
        let range = Duration::from_millis(100);
        DriveStats {
            ticks: 0,
            drive_ticks: 0,
            late: 0,
            skipped: 0,
            lateness: Histogram::new(range),
            solve: Histogram::new(range),
            work: Histogram::new(range),
            fallbacks: 0,
            cue_errors: 0,
            max_stroke: 0.0,
            stroke_violations: 0,
            input: InputCounters::default(),
            last_rate_hz: 0.0,
            last_late_p99_us: 0,
            last_solve_p99_us: 0,
            window_lateness: Histogram::new(range),
            window_solve: Histogram::new(range),
            window_ticks: 0,
            window_start: now,
            window_stroke: 0.0,
            window_clamped: 0,
            window_fallbacks: 0,
        }
    }
}

impl DriveStats {
    /// Count a tick and its lateness.
    fn record_tick(&mut self, lateness: Duration, late_limit: Duration, skipped: u64) {
        self.ticks += 1;
        self.lateness.record(lateness);
        self.window_lateness.record(lateness);
        self.window_ticks += 1;
        if lateness > late_limit {
            self.late += 1;
        }
        self.skipped = skipped;
    }

    /// Count a driving tick's cueing step: solve time, fallback, error, supervisor clamps.
    fn record_cue(&mut self, out: &TickOutput) {
        self.drive_ticks += 1;
        self.solve.record(out.solve);
        self.window_solve.record(out.solve);
        if let CueStatus::Fallback(reason) = out.status {
            self.fallbacks += 1;
            self.window_fallbacks += 1;
            tracing::debug!(?reason, "cueing fallback");
        }
        if let Some(e) = &out.error {
            self.cue_errors += 1;
            tracing::warn!(error = %e, "cueing step failed: washing to neutral this tick, restarting the algorithm");
        }
        let f = out.flags;
        if f.stroke || f.speed || f.accel || f.braking || f.rejected || f.stale {
            self.window_clamped += 1;
        }
    }

    /// The stroke used by a setpoint (window and whole drive).
    fn record_stroke(&mut self, platform: &Platform, setpoint: &Setpoint) {
        for i in 0..washout_kinematics::LEGS {
            let f = platform.stroke_fraction(setpoint.displacement[i]);
            self.window_stroke = self.window_stroke.max(f);
            self.max_stroke = self.max_stroke.max(f);
        }
        let d = &setpoint.displacement;
        if d.iter()
            .any(|&x| !(platform.stroke_min..=platform.stroke_max).contains(&x))
        {
            self.stroke_violations += 1;
        }
    }
}

/// The loop's state between ticks.
struct LoopState {
    phase: Phase,
    rig_state: RigState,
    signals_seen: usize,
    sample: InputSample,
    quit_now: bool,
    next_status: Instant,
}

impl Drive {
    /// Load the scenario/platform/config, build both algorithms and open the rig, the input and
    /// the control port (everything that allocates happens here).
    pub fn open(args: &DriveArgs) -> Result<Drive, AppError> {
        if !(args.rate.is_finite() && (1.0..=2000.0).contains(&args.rate)) {
            return Err(format!("--rate {} Hz: must lie in [1, 2000] Hz", args.rate).into());
        }
        if let Some(d) = args.duration_s {
            seconds_option("--duration-s", d, MAX_OPTION_S)?;
        }
        let engage_timeout =
            seconds_option("--engage-timeout-s", args.engage_timeout_s, MAX_OPTION_S)?;
        let status_every = seconds_option("--status-every-s", args.status_every_s, MAX_OPTION_S)?;
        if args.input_timeout_ms == 0 || args.input_timeout_ms > 60_000 {
            return Err(format!(
                "--input-timeout-ms {}: must lie in 1..=60000 ms",
                args.input_timeout_ms
            )
            .into());
        }
        let tracking_config = TrackingConfig {
            max_error: args.track_error_m,
            lag: Duration::from_millis(args.track_lag_ms),
            max_ticks: args.track_ticks,
        };
        let tracking = TrackingMonitor::new(tracking_config, 1.0 / args.rate)
            .map_err(|e| format!("--track-error-m / --track-lag-ms: {e}"))?;
        let key = args
            .input_key
            .as_deref()
            .map(InputKey::from_file)
            .transpose()?;
        let dt = 1.0 / args.rate;
        let mut l = load(
            &MotionSource::Scenario(args.scenario.clone()),
            args.files.platform(),
            args.files.config(),
        )?;
        check_plausible_options(args, &tracking_config, &l.platform, dt)?;
        let input = match &args.udp_input {
            Some(url) => {
                if key.is_some() && url.format != InputFormat::Wvm1 {
                    return Err(format!(
                        "--input-key with --udp-input {url}: only wvm1:// input is authenticated"
                    )
                    .into());
                }
                let mut udp = UdpInput::bind_with(
                    url.addr,
                    InputConfig {
                        timeout: Duration::from_millis(args.input_timeout_ms),
                        peer: args.input_peer,
                        key,
                        format: url.format,
                        map: url.map,
                    },
                )?;
                // The preview channel: the MPC takes a WVP1 preview when the host sends one
                // (without one its own prediction is used unchanged).
                l.config.mpc.preview = true;
                let horizon = l.config.mpc.horizon_s.max(dt);
                udp.enable_preview(
                    PreviewChannel::new(PreviewConfig::default(), dt, horizon)
                        .map_err(|e| format!("preview channel: {e}"))?,
                );
                Input::Udp(Box::new(udp))
            }
            None => Input::Replay(Replay::new(l.trace, args.repeat)?),
        };
        let pipeline = Pipeline::new(
            &l.platform,
            &l.config,
            args.mode,
            dt,
            SupervisorConfig::default(),
        )?;
        let rig = args.rig.open(&l.platform)?;
        let control = args.control.map(ControlServer::bind).transpose()?;
        let console = match args.http {
            Some(addr) => Some(Console::open(ConsoleSetup {
                addr,
                token_file: args.http_token_file.as_deref(),
                platform: &l.platform,
                config: &l.config,
                dt,
                mode: args.mode,
                input_source: if args.udp_input.is_some() {
                    "udp"
                } else {
                    "replay"
                },
            })?),
            None => None,
        };
        Ok(Drive {
            platform: l.platform,
            pipeline,
            rig,
            rig_url: args.rig.clone(),
            input,
            control,
            console,
            period: Duration::from_secs_f64(dt),
            duration_s: args.duration_s,
            engage_timeout,
            status_every,
            signals: Arc::new(AtomicUsize::new(0)),
            tracking,
        })
    }

    /// A counter the caller's signal handler increments (first: wash out, park and end;
    /// second: park at once and end).
    pub fn signal_counter(&self) -> Arc<AtomicUsize> {
        Arc::clone(&self.signals)
    }

    /// The operator console's address, when enabled.
    pub fn console_addr(&self) -> Option<SocketAddr> {
        self.console.as_ref().map(Console::local_addr)
    }

    /// The control port's address, when enabled.
    pub fn control_addr(&self) -> Option<SocketAddr> {
        self.control.as_ref().and_then(ControlServer::local_addr)
    }

    /// Run the loop to its end. Returns the figures, and an error when it ended abnormally
    /// (feedback lost, fault, engage/park timeout, double interrupt).
    pub fn run(&mut self) -> (DriveStats, Result<(), AppError>) {
        let start = Instant::now();
        let mut stats = DriveStats::new(start);
        let result = self.run_loop(start, &mut stats);
        stats.input = self.input.counters();
        (stats, result)
    }

    fn run_loop(&mut self, start: Instant, stats: &mut DriveStats) -> Result<(), AppError> {
        let dt = self.period.as_secs_f64();
        let late_limit = self.period.mul_f64(LATE_FRACTION);
        let mut pacer = Pacer::new(start, self.period);
        self.rig.engage()?;
        tracing::info!(rig = %self.rig_url, mode = %self.pipeline.mode(), rate_hz = 1.0 / dt, "engaging the motion base");
        let mut st = LoopState {
            phase: Phase::Engaging { since: start },
            rig_state: self.rig.state(),
            signals_seen: 0,
            sample: InputSample {
                motion: VehicleMotion::at_rest(),
                stale: false,
                finished: false,
            },
            quit_now: false,
            next_status: deadline_after(start, self.status_every, "--status-every-s")?,
        };
        loop {
            let lateness = pacer.wait();
            let now = Instant::now();
            let _span = tracing::debug_span!("tick", k = stats.ticks).entered();
            stats.record_tick(lateness, late_limit, pacer.skipped());
            self.handle_signals(&mut st, now)?;
            self.handle_commands(&mut st, now, stats);
            if st.quit_now {
                return Ok(());
            }
            let setpoint = self.phase_setpoint(&mut st, now, stats)?;
            stats.record_stroke(&self.platform, &setpoint);
            let fb = self.exchange(&setpoint)?;
            self.check_tracking(&st, &setpoint, &fb)?;
            if self.follow_rig(&mut st, &fb, now)? {
                return Ok(());
            }
            if let Some(c) = self.console.as_mut() {
                c.publish(&console::TickView {
                    phase: st.phase.name(),
                    rig: fb.state,
                    mode: self.pipeline.mode(),
                    elapsed: now.saturating_duration_since(start),
                    drive_s: stats.drive_ticks as f64 * dt,
                    driving: st.phase == Phase::Driving,
                    setpoint: &setpoint,
                    feedback: &fb,
                    vehicle: &st.sample.motion,
                    input_stale: st.sample.stale,
                    command: self.pipeline.last_command(),
                    stats,
                    supervisor: self.pipeline.supervisor().counters(),
                    input: self.input.counters(),
                    link: self.rig.link_counters(),
                });
            }
            stats.work.record(now.elapsed());
            if now >= st.next_status {
                st.next_status += self.status_every;
                self.status_line(stats, now, st.phase);
            }
        }
    }

    /// Signals: the first washes out, parks and ends; the second parks at once (an error).
    fn handle_signals(&mut self, st: &mut LoopState, now: Instant) -> Result<(), AppError> {
        let signals = self.signals.load(Ordering::Relaxed);
        if signals == st.signals_seen {
            return Ok(());
        }
        st.signals_seen = signals;
        if signals >= 2 {
            tracing::error!("interrupted twice: parking at once and stopping");
            self.emergency_park(Duration::from_secs(1));
            return Err("interrupted twice: parked at once without washing out".into());
        }
        tracing::warn!("interrupted: washing out, parking and stopping");
        st.phase = self.request_end(st.phase, now, After::Exit, &mut st.quit_now);
        Ok(())
    }

    /// Control commands: a few per tick at most.
    fn handle_commands(&mut self, st: &mut LoopState, now: Instant, stats: &DriveStats) {
        let mut ans = Answer::default();
        for _ in 0..4 {
            let Some(cmd) = self.control.as_mut().and_then(ControlServer::poll) else {
                break;
            };
            st.phase = self.command(cmd, st.phase, now, stats, &mut st.quit_now, &mut ans);
            if let Some(ctl) = self.control.as_mut() {
                ctl.answer(&ans);
            }
        }
        // The operator console's commands take the same path (one per tick at most).
        if let Some((cmd, id)) = self.console.as_mut().and_then(Console::poll_command) {
            st.phase = self.command(cmd, st.phase, now, stats, &mut st.quit_now, &mut ans);
            if let Some(c) = self.console.as_mut() {
                c.answer(id, &ans);
            }
        }
    }

    /// This tick's setpoint for the phase: the cueing pipeline while driving, neutral otherwise
    /// (the phase moves on when the drive ends or the wash-out reaches neutral).
    fn phase_setpoint(
        &mut self,
        st: &mut LoopState,
        now: Instant,
        stats: &mut DriveStats,
    ) -> Result<Setpoint, AppError> {
        let dt = self.period.as_secs_f64();
        let drive_t = stats.drive_ticks as f64 * dt;
        match st.phase {
            Phase::Driving => {
                st.sample = self.input.sample(drive_t, now);
                let done =
                    st.sample.finished || self.duration_s.is_some_and(|d| drive_t >= d - 0.5 * dt);
                if done {
                    tracing::info!(
                        driving_s = drive_t,
                        "drive finished: washing out to neutral"
                    );
                    st.phase = Phase::Washing {
                        since: now,
                        then: After::Exit,
                        fast: false,
                    };
                    self.pipeline.begin_stop();
                    return Ok(self.pipeline.stop_step());
                }
                let tick = self.input.preview_tick(now, &st.sample.motion);
                let out =
                    self.pipeline
                        .step_previewed(&st.sample.motion, tick.preview, tick.weight);
                stats.record_cue(&out);
                Ok(out.setpoint)
            }
            Phase::Washing { since, then, fast } => {
                let sp = if fast {
                    self.pipeline.hold_neutral()
                } else {
                    self.pipeline.stop_step()
                };
                if self.pipeline.at_neutral(NEUTRAL_TOL) || now - since > WASH_TIMEOUT {
                    tracing::info!("at neutral: parking");
                    self.rig.park()?;
                    st.phase = Phase::Parking { since: now, then };
                }
                Ok(sp)
            }
            Phase::Engaging { .. } | Phase::Parking { .. } | Phase::Parked => {
                // Keep the input drained and its staleness current.
                st.sample = self.input.sample(0.0, now);
                Ok(self.pipeline.hold_neutral())
            }
        }
    }

    /// Send the setpoint and poll the feedback; lost feedback or a base fault parks and ends.
    fn exchange(&mut self, setpoint: &Setpoint) -> Result<Feedback, AppError> {
        let dt = self.period.as_secs_f64();
        let fb = match self.rig.send(setpoint).and_then(|_| self.rig.poll(dt)) {
            Ok(fb) => fb,
            Err(e @ RigError::FeedbackLost { .. }) => {
                tracing::error!(error = %e, "motion base feedback lost: requesting park and stopping");
                // The link is already silent for its timeout: repeat the PARK briefly.
                self.emergency_park(Duration::from_millis(150));
                return Err(format!("motion base feedback lost: {e}").into());
            }
            Err(RigError::InvalidTransition { request, state })
                if request == washout_rig::moog_link::TAKE_OVER =>
            {
                // Another host drives this base: send it nothing (no park either).
                tracing::error!(rig = %self.rig_url, %state, "the motion base is in use by another host: refusing it");
                return Err(format!(
                    "refusing the motion base at {}: it answered {state} before this drive asked it to engage, so another host is using it; nothing was sent that moves it (stop the other host's drive or wait until the base has parked, then start again)",
                    self.rig_url
                )
                .into());
            }
            Err(e) => {
                tracing::error!(error = %e, "motion base error: requesting park and stopping");
                self.emergency_park(Duration::from_secs(1));
                return Err(format!("motion base error: {e}").into());
            }
        };
        if fb.state == RigState::Fault || !fb.faults.is_empty() {
            tracing::error!(faults = %fb.faults, state = %fb.state, "motion base fault: the base parks itself; stopping");
            self.emergency_park(Duration::from_secs(1));
            return Err(format!(
                "motion base fault {} (state {}): stopped",
                fb.faults, fb.state
            )
            .into());
        }
        Ok(fb)
    }

    /// While driving an engaged base: does its feedback follow the setpoints? A base moved
    /// elsewhere (by another host, a runaway) parks and ends the drive.
    fn check_tracking(
        &mut self,
        st: &LoopState,
        setpoint: &Setpoint,
        fb: &Feedback,
    ) -> Result<(), AppError> {
        if !matches!(st.phase, Phase::Driving | Phase::Washing { .. })
            || fb.state != RigState::Engaged
        {
            return Ok(());
        }
        let sample = fb.fresh.then_some(&fb.displacement);
        if let Err(f) = self.tracking.update(&setpoint.displacement, sample) {
            tracing::error!(fault = %f, "the motion base does not follow its setpoints: parking and stopping");
            self.emergency_park(Duration::from_secs(1));
            return Err(format!("the motion base does not follow its setpoints: {f}").into());
        }
        Ok(())
    }

    /// Phase changes driven by the rig's state; `Ok(true)` when the drive is over.
    fn follow_rig(
        &mut self,
        st: &mut LoopState,
        fb: &Feedback,
        now: Instant,
    ) -> Result<bool, AppError> {
        if fb.state != st.rig_state {
            tracing::info!(from = %st.rig_state, to = %fb.state, "rig state");
            st.rig_state = fb.state;
        }
        match st.phase {
            Phase::Engaging { since } => {
                if fb.state == RigState::Engaged {
                    self.pipeline.start(&st.sample.motion)?;
                    self.tracking.reset();
                    tracing::info!(mode = %self.pipeline.mode(), "engaged: driving");
                    st.phase = Phase::Driving;
                } else if now - since > self.engage_timeout && self.never_answered() {
                    return Err(format!(
                        "no base answered at {} within {} s (nothing listening there, or a base serving another host, which ignores this one)",
                        self.rig_url,
                        self.engage_timeout.as_secs_f64()
                    )
                    .into());
                } else if now - since > self.engage_timeout {
                    self.emergency_park(Duration::from_secs(1));
                    return Err(format!(
                        "the motion base did not engage within {:.0} s (state {})",
                        self.engage_timeout.as_secs_f64(),
                        fb.state
                    )
                    .into());
                }
            }
            Phase::Driving | Phase::Washing { .. } if fb.state != RigState::Engaged => {
                tracing::error!(state = %fb.state, "the motion base left the engaged state on its own: stopping");
                self.emergency_park(Duration::from_secs(1));
                return Err(format!(
                    "the motion base left the engaged state on its own (now {})",
                    fb.state
                )
                .into());
            }
            Phase::Parking { then, .. } if self.never_answered() => {
                tracing::warn!(rig = %self.rig_url, "no base ever answered: nothing to park");
                match then {
                    After::Exit => return Ok(true),
                    After::Hold => st.phase = Phase::Parked,
                }
            }
            Phase::Parking { since, then } => {
                if fb.state == RigState::Parked {
                    tracing::info!("parked");
                    match then {
                        After::Exit => return Ok(true),
                        After::Hold => st.phase = Phase::Parked,
                    }
                } else if now - since > PARK_TIMEOUT {
                    return Err(format!(
                        "the motion base did not park within {:.0} s (state {})",
                        PARK_TIMEOUT.as_secs_f64(),
                        fb.state
                    )
                    .into());
                }
            }
            _ => {}
        }
        Ok(false)
    }

    /// A link to a base that has not answered yet (never true of the in-process rigs).
    fn never_answered(&self) -> bool {
        self.rig
            .link_counters()
            .is_some_and(|l| l.responses_ok == 0)
    }

    /// Stop as well as possible after a failure: ask for a park and repeat it every period
    /// until the base reports parking (or faulted, or parked), for at most `limit`
    /// ([`Actuator::park_confirmed`]), so one lost PARK datagram does not leave the base to its
    /// own watchdog.
    fn emergency_park(&mut self, limit: Duration) {
        let hold = self.pipeline.hold_neutral();
        let state = self.rig.park_confirmed(&hold, self.period, limit);
        tracing::info!(%state, "park requested after a failure");
    }

    /// Move towards the end (or a park) from `phase`.
    fn request_end(
        &mut self,
        phase: Phase,
        now: Instant,
        then: After,
        quit_now: &mut bool,
    ) -> Phase {
        self.request_stop(phase, now, then, false, quit_now)
    }

    /// Move towards the end (or a park) from `phase`, by the controlled stop or (`fast`) the
    /// emergency stop; an emergency stop overrides a controlled one under way.
    fn request_stop(
        &mut self,
        phase: Phase,
        now: Instant,
        then: After,
        fast: bool,
        quit_now: &mut bool,
    ) -> Phase {
        match phase {
            Phase::Driving => {
                if !fast {
                    self.pipeline.begin_stop();
                }
                Phase::Washing {
                    since: now,
                    then,
                    fast,
                }
            }
            Phase::Washing {
                since,
                then: t,
                fast: f,
            } => Phase::Washing {
                since,
                then: if then == After::Exit { After::Exit } else { t },
                fast: f || fast,
            },
            Phase::Engaging { .. } => {
                let _ = self.rig.park();
                Phase::Parking { since: now, then }
            }
            Phase::Parking { since, then: t } => Phase::Parking {
                since,
                then: if then == After::Exit { After::Exit } else { t },
            },
            Phase::Parked => {
                if then == After::Exit {
                    *quit_now = true;
                }
                Phase::Parked
            }
        }
    }

    fn command(
        &mut self,
        cmd: Command,
        phase: Phase,
        now: Instant,
        stats: &DriveStats,
        quit_now: &mut bool,
        ans: &mut Answer,
    ) -> Phase {
        match cmd {
            Command::Mode(m) => match self.pipeline.switch(m) {
                Ok(true) => {
                    tracing::info!(mode = %m, "cueing switched (bumpless)");
                    ans.set(true, format_args!("mode {m}"));
                }
                Ok(false) => ans.set(true, format_args!("mode {m} (already active)")),
                Err(e) => {
                    tracing::warn!(mode = %m, error = %e, "mode switch refused");
                    ans.set(false, format_args!("cannot switch to {m}: {e}"));
                }
            },
            Command::Status => {
                let c = self.pipeline.supervisor().counters();
                let inp = self.input.counters();
                let link = self.rig.link_counters().unwrap_or_default();
                ans.set(
                    true,
                    format_args!(
                        "state={} rig={} mode={} t={:.2} ticks={} late={} late_p99_us={} fallbacks={} clamps={} rejected_inputs={} stale_ticks={} switches={} link_foreign={} link_lost={}",
                        phase.name(),
                        self.rig.state(),
                        self.pipeline.mode(),
                        stats.drive_ticks as f64 * self.period.as_secs_f64(),
                        stats.ticks,
                        stats.late,
                        stats.lateness.quantile(0.99).as_micros(),
                        stats.fallbacks,
                        c.stroke_clamped + c.speed_clamped + c.accel_clamped + c.braking_clamped,
                        inp.rejected(),
                        inp.stale_ticks,
                        self.pipeline.switches(),
                        link.wrong_peer,
                        link.lost()
                    ),
                );
            }
            Command::Park => match phase {
                Phase::Driving | Phase::Engaging { .. } => {
                    tracing::info!("park requested");
                    ans.set(true, format_args!("parking"));
                    let mut q = false;
                    return self.request_end(phase, now, After::Hold, &mut q);
                }
                Phase::Parked => ans.set(true, format_args!("parked already")),
                _ => ans.set(true, format_args!("parking")),
            },
            Command::Engage => match phase {
                Phase::Parked => match self.rig.engage() {
                    Ok(()) => {
                        tracing::info!("engage requested");
                        ans.set(true, format_args!("engaging"));
                        return Phase::Engaging { since: now };
                    }
                    Err(e) => ans.set(false, format_args!("cannot engage: {e}")),
                },
                Phase::Driving | Phase::Engaging { .. } => {
                    ans.set(true, format_args!("engaged already"))
                }
                _ => ans.set(
                    false,
                    format_args!("busy {}: engage once parked", phase.name()),
                ),
            },
            Command::Quit => {
                tracing::info!("quit requested");
                ans.set(true, format_args!("quitting"));
                return self.request_end(phase, now, After::Exit, quit_now);
            }
            Command::Estop => {
                tracing::warn!("emergency stop requested: fastest return to neutral, then park");
                ans.set(true, format_args!("emergency stop: parking"));
                let mut q = false;
                return self.request_stop(phase, now, After::Hold, true, &mut q);
            }
        }
        phase
    }

    fn status_line(&self, stats: &mut DriveStats, now: Instant, phase: Phase) {
        let elapsed = now
            .saturating_duration_since(stats.window_start)
            .as_secs_f64();
        let c = self.pipeline.supervisor().counters();
        let inp = self.input.counters();
        let link = self.rig.link_counters().unwrap_or_default();
        tracing::info!(
            phase = phase.name(),
            rig = %self.rig.state(),
            mode = %self.pipeline.mode(),
            rate_hz = format_args!("{:.1}", stats.window_ticks as f64 / elapsed.max(1e-9)),
            late_p99_us = stats.window_lateness.quantile(0.99).as_micros() as u64,
            late_total = stats.late,
            solve_p99_us = stats.window_solve.quantile(0.99).as_micros() as u64,
            solve_max_us = stats.window_solve.max().as_micros() as u64,
            fallbacks = stats.window_fallbacks,
            stroke_pct = format_args!("{:.0}", 100.0 * stats.window_stroke),
            clamped_ticks = stats.window_clamped,
            rejected_inputs = inp.rejected() + c.rejected_non_finite + c.rejected_out_of_range,
            input_foreign = inp.foreign,
            input_seq_gaps = inp.seq_gaps,
            stale_ticks = inp.stale_ticks,
            link_foreign = link.wrong_peer,
            link_malformed = link.malformed(),
            link_lost = link.lost(),
            track_err_mm = format_args!("{:.1}", 1e3 * self.tracking.worst_error()),
            "status"
        );
        stats.last_rate_hz = stats.window_ticks as f64 / elapsed.max(1e-9);
        stats.last_late_p99_us = stats.window_lateness.quantile(0.99).as_micros() as u64;
        stats.last_solve_p99_us = stats.window_solve.quantile(0.99).as_micros() as u64;
        stats.window_lateness.clear();
        stats.window_solve.clear();
        stats.window_ticks = 0;
        stats.window_start = now;
        stats.window_stroke = 0.0;
        stats.window_clamped = 0;
        stats.window_fallbacks = 0;
    }

    /// Print the end-of-drive summary to stdout. A line stdout refuses (a closed pipe) is
    /// counted in [`summary::STDOUT_WRITE_ERRORS`], never a panic.
    pub fn print_summary(&self, s: &DriveStats) {
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        // `println!` in this function: a `writeln!` to the locked stdout that counts a refused
        // line instead of panicking.
        macro_rules! println {
            ($($arg:tt)*) => {
                if writeln!(out, $($arg)*).is_err() {
                    summary::STDOUT_WRITE_ERRORS.fetch_add(1, Ordering::Relaxed);
                }
            };
        }
        let us = |d: Duration| d.as_micros();
        let c = self.pipeline.supervisor().counters();
        let i = s.input;
        println!(
            "drive summary: {} ticks at {:.0} Hz ({:.2} s driving) · rig {} ({}) · final mode {} · mode switches {}",
            s.ticks,
            1.0 / self.period.as_secs_f64(),
            s.drive_ticks as f64 * self.period.as_secs_f64(),
            self.rig.name(),
            self.rig.state(),
            self.pipeline.mode(),
            self.pipeline.switches()
        );
        println!(
            "timing: lateness p50 {} µs · p99 {} µs · max {} µs · late ticks {} (> {} µs) · skipped {}",
            us(s.lateness.quantile(0.5)),
            us(s.lateness.quantile(0.99)),
            us(s.lateness.max()),
            s.late,
            us(self.period.mul_f64(LATE_FRACTION)),
            s.skipped
        );
        println!(
            "tick work: p50 {} µs · p99 {} µs · max {} µs",
            us(s.work.quantile(0.5)),
            us(s.work.quantile(0.99)),
            us(s.work.max())
        );
        println!(
            "cueing: solve p50 {} µs · p99 {} µs · max {} µs · fallbacks {} · errors {} · max false rotation {:.2} deg/s",
            us(s.solve.quantile(0.5)),
            us(s.solve.quantile(0.99)),
            us(s.solve.max()),
            s.fallbacks,
            s.cue_errors,
            self.pipeline.max_false_rate().to_degrees()
        );
        println!(
            "supervisor: clamped ticks stroke {} · speed {} · accel {} · braking {} · rejected {} · max stroke used {:.0} % · setpoints outside the stroke {}",
            c.stroke_clamped,
            c.speed_clamped,
            c.accel_clamped,
            c.braking_clamped,
            c.rejected_non_finite + c.rejected_out_of_range,
            100.0 * s.max_stroke,
            s.stroke_violations
        );
        println!(
            "input: accepted {} · rejected {} (size {}, magic {}, non-finite {}, range {}, order {}, jump {}, foreign {}, unauthenticated {}, bad tag {}) · sequence gaps {} · bindings {} · stale ticks {}",
            i.accepted,
            i.rejected(),
            i.wrong_size,
            i.bad_magic,
            i.non_finite,
            i.out_of_range,
            i.out_of_order,
            i.seq_jump,
            i.foreign,
            i.unauthenticated,
            i.bad_tag,
            i.seq_gaps,
            i.bindings,
            i.stale_ticks
        );
        if let Some(p) = self.input.preview_counters() {
            println!(
                "preview: datagrams {} · refused {} · used ticks {} · stale ticks {} · inconsistent ticks {} · broken promises {} of {} · limited ticks {}",
                i.previews,
                i.preview_rejected,
                p.used_ticks,
                p.stale_ticks,
                p.inconsistent_ticks,
                p.broken_promises,
                p.promises_checked,
                p.limited_ticks
            );
        }
        if let Some(l) = self.rig.link_counters() {
            println!(
                "link: frames sent {} · responses {} · lost {} · foreign {} · malformed {} · send errors {} · feedback lost {}",
                l.frames_sent,
                l.responses_ok,
                l.lost(),
                l.wrong_peer,
                l.malformed(),
                l.send_errors,
                l.feedback_lost
            );
        }
        println!(
            "tracking: largest feedback error outside the setpoint band {:.1} mm (limit {:.1} mm)",
            1e3 * self.tracking.worst_error(),
            1e3 * self.tracking.config().max_error
        );
        if let Some(c) = self.console.as_ref().map(Console::counters) {
            let n = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
            println!(
                "console: connections {} · event streams {} · frames {} · dropped clients {} · refused {} · commands {} · snapshots skipped {}",
                n(&c.connections),
                n(&c.streams),
                n(&c.frames),
                n(&c.dropped),
                n(&c.refused),
                n(&c.commands),
                n(&c.skipped_publish)
            );
        }
        if let Some(c) = self.control.as_ref().map(ControlServer::counters) {
            println!(
                "control: clients {} · commands {} · bad lines {} · refused busy {} · idle drops {}",
                c.clients, c.commands, c.bad_lines, c.refused_busy, c.idle_drops
            );
        }
        println!("logging: log write errors {}", summary::log_write_errors());
        if out.flush().is_err() {
            summary::STDOUT_WRITE_ERRORS.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl Drive {
    /// The end-of-drive figures as data (`--summary-json`).
    pub fn summary(&self, s: &DriveStats) -> summary::DriveSummary {
        let us = |d: Duration| d.as_micros() as u64;
        let c = self.pipeline.supervisor().counters();
        let i = s.input;
        let l = self.rig.link_counters().unwrap_or_default();
        let pv = self.input.preview_counters().unwrap_or_default();
        let k = self
            .control
            .as_ref()
            .map(ControlServer::counters)
            .unwrap_or_default();
        summary::DriveSummary {
            ticks: s.ticks,
            drive_ticks: s.drive_ticks,
            rate_hz: 1.0 / self.period.as_secs_f64(),
            final_mode: self.pipeline.mode().to_string(),
            mode_switches: self.pipeline.switches(),
            lateness_p50_us: us(s.lateness.quantile(0.5)),
            lateness_p99_us: us(s.lateness.quantile(0.99)),
            lateness_max_us: us(s.lateness.max()),
            late_threshold_us: us(self.period.mul_f64(LATE_FRACTION)),
            late_ticks: s.late,
            skipped: s.skipped,
            solve_p50_us: us(s.solve.quantile(0.5)),
            solve_p99_us: us(s.solve.quantile(0.99)),
            solve_max_us: us(s.solve.max()),
            fallbacks: s.fallbacks,
            cue_errors: s.cue_errors,
            max_stroke: s.max_stroke,
            stroke_violations: s.stroke_violations,
            max_false_rate_deg_s: self.pipeline.max_false_rate().to_degrees(),
            clamped_stroke: c.stroke_clamped,
            clamped_speed: c.speed_clamped,
            clamped_accel: c.accel_clamped,
            clamped_braking: c.braking_clamped,
            rejected_commands: c.rejected_non_finite + c.rejected_out_of_range,
            input_accepted: i.accepted,
            input_rejected: i.rejected(),
            input_foreign: i.foreign,
            input_seq_gaps: i.seq_gaps,
            input_bindings: i.bindings,
            input_stale_ticks: i.stale_ticks,
            preview_used_ticks: pv.used_ticks,
            preview_inconsistent_ticks: pv.inconsistent_ticks,
            preview_promises_checked: pv.promises_checked,
            preview_broken_promises: pv.broken_promises,
            preview_limited_ticks: pv.limited_ticks,
            link_frames_sent: l.frames_sent,
            link_responses: l.responses_ok,
            link_lost: l.lost(),
            link_foreign: l.wrong_peer,
            link_malformed: l.malformed(),
            link_feedback_lost: l.feedback_lost,
            tracking_worst_m: self.tracking.worst_error(),
            control_clients: k.clients,
            control_commands: k.commands,
            control_bad_lines: k.bad_lines,
            control_refused_busy: k.refused_busy,
            control_idle_drops: k.idle_drops,
            log_write_errors: summary::log_write_errors(),
            stdout_write_errors: summary::stdout_write_errors(),
        }
    }
}

/// `washout drive`.
pub fn main(args: DriveArgs) -> Result<(), AppError> {
    let mut drive = Drive::open(&args)?;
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
    drive.print_summary(&stats);
    if let Some(c) = drive.console.as_mut() {
        let reason = result.as_ref().err().map(ToString::to_string);
        c.finish(reason.as_deref());
    }
    if let Some(path) = &args.summary_json {
        let text = serde_json::to_string_pretty(&drive.summary(&stats))
            .map_err(|e| format!("cannot encode the drive summary: {e}"))?;
        std::fs::write(path, text + "\n")
            .map_err(|e| format!("cannot write the drive summary {}: {e}", path.display()))?;
    }
    result
}
