//! The errors of the live loop: setting a drive up (configuration, files, sockets) and the
//! ways a running drive ends abnormally. Every message names the option, file or value it
//! concerns and the limit it broke; options are named as `washout drive` spells them.
use std::time::Duration;

use washout_cueing::CueingError;
use washout_perception::PerceptionError;
use washout_rig::{Faults, RigError, RigState, TrackingFault};

use crate::load::LoadError;
use crate::pipeline::PipelineError;
use crate::preview::PreviewConfigError;

/// Errors of the live loop.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// Loading the scenario, platform or configuration.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// Building the tick pipeline.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// A cueing algorithm (starting or restarting it).
    #[error(transparent)]
    Cueing(#[from] CueingError),
    /// The motion base or its link.
    #[error(transparent)]
    Rig(#[from] RigError),
    /// Connecting to a motion base over its link.
    #[error("motion base {addr}: {source}")]
    Link {
        /// `HOST:PORT` of the base.
        addr: String,
        /// Cause.
        source: RigError,
    },
    /// A setting outside its accepted range.
    #[error("{option} {value}: {limit}")]
    Setting {
        /// The option (`--rate`, `--duration-s`, ...).
        option: &'static str,
        /// The value given, with its unit where the option has one.
        value: String,
        /// What it must be.
        limit: String,
    },
    /// A time that the clock cannot represent.
    #[error("{what}: {after:?} from now is beyond the clock's range")]
    ClockRange {
        /// The option it comes from.
        what: &'static str,
        /// How far ahead.
        after: Duration,
    },
    /// A safety option beyond its plausible range, not named in `--allow-implausible`.
    #[error(
        "--{option} {value}: outside the plausible range {range} ({why}); if it is deliberate, add `--allow-implausible {option}`"
    )]
    Implausible {
        /// The option, without the leading `--`.
        option: &'static str,
        /// The value given.
        value: String,
        /// The plausible range.
        range: String,
        /// Why values beyond it are dangerous.
        why: String,
    },
    /// A name in `--allow-implausible` that is not an option with a plausible range.
    #[error("--allow-implausible {name}: not an option with a plausible range (one of {known})")]
    NotImplausible {
        /// The name given.
        name: String,
        /// The names accepted, comma-separated.
        known: String,
    },
    /// `--input-key` with a format that cannot be authenticated.
    #[error("--input-key with --udp-input {url}: only wvm1:// input is authenticated")]
    KeyNeedsWvm {
        /// The `--udp-input` URL.
        url: String,
    },
    /// A key or token file (or the token's environment variable).
    #[error(transparent)]
    Secret(#[from] SecretError),
    /// The tracking monitor's settings.
    #[error("--track-error-m / --track-lag-ms: {0}")]
    Tracking(RigError),
    /// The preview channel's settings.
    #[error("preview channel: {0}")]
    Preview(#[from] PreviewConfigError),
    /// A scenario without samples to replay.
    #[error("the scenario has no samples")]
    EmptyScenario,
    /// The control port's work bounds.
    #[error("control port limits must be positive: {0}")]
    ControlLimits(String),
    /// The operator console asked to serve beyond loopback without a token.
    #[error(
        "--http {addr}: serving beyond loopback requires an access token (--http-token-file FILE or {env})"
    )]
    ConsoleNeedsToken {
        /// The address asked for.
        addr: std::net::SocketAddr,
        /// The token's environment variable.
        env: &'static str,
    },
    /// The operator console's perception model.
    #[error("console perception model: {0}")]
    ConsolePerception(#[from] PerceptionError),
    /// A socket, a thread or a child process.
    #[error("{context}: {source}")]
    Io {
        /// What was attempted, on what.
        context: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A running drive ended abnormally.
    #[error(transparent)]
    Drive(#[from] DriveFailure),
}

impl LiveError {
    /// An I/O error with what was attempted.
    pub fn io(context: impl Into<String>, source: std::io::Error) -> LiveError {
        LiveError::Io {
            context: context.into(),
            source,
        }
    }

    /// A setting outside its range.
    pub fn setting(
        option: &'static str,
        value: impl std::fmt::Display,
        limit: impl Into<String>,
    ) -> LiveError {
        LiveError::Setting {
            option,
            value: value.to_string(),
            limit: limit.into(),
        }
    }
}

/// How a running drive ended abnormally (after parking the base as well as it could).
#[derive(Debug, thiserror::Error)]
pub enum DriveFailure {
    /// A second interrupt: parked at once.
    #[error("interrupted twice: parked at once without washing out")]
    InterruptedTwice,
    /// The base stopped answering.
    #[error("motion base feedback lost: {0}")]
    FeedbackLost(RigError),
    /// The base answered engaged (or engaging, parking) before this drive engaged it.
    #[error(
        "refusing the motion base at {rig}: it answered {state} before this drive asked it to engage, so another host is using it; nothing was sent that moves it (stop the other host's drive or wait until the base has parked, then start again)"
    )]
    InUse {
        /// The `--rig` URL.
        rig: String,
        /// The state it answered.
        state: RigState,
    },
    /// Any other error of the base or its link.
    #[error("motion base error: {0}")]
    Base(RigError),
    /// The base reported a fault.
    #[error("motion base fault {faults} (state {state}): stopped")]
    Fault {
        /// The fault bits.
        faults: Faults,
        /// Its state.
        state: RigState,
    },
    /// The base's feedback left the band of its setpoints.
    #[error("the motion base does not follow its setpoints: {0}")]
    NotFollowing(TrackingFault),
    /// No base ever answered.
    #[error(
        "no base answered at {rig} within {} s (nothing listening there, or a base serving another host, which ignores this one)",
        timeout.as_secs_f64()
    )]
    NoAnswer {
        /// The `--rig` URL.
        rig: String,
        /// `--engage-timeout-s`.
        timeout: Duration,
    },
    /// The base answered but did not engage.
    #[error("the motion base did not engage within {:.0} s (state {state})", timeout.as_secs_f64())]
    NotEngaged {
        /// `--engage-timeout-s`.
        timeout: Duration,
        /// Its state then.
        state: RigState,
    },
    /// The base left Engaged while driving or washing out.
    #[error("the motion base left the engaged state on its own (now {0})")]
    LeftEngaged(RigState),
    /// The base did not reach Parked.
    #[error("the motion base did not park within {:.0} s (state {state})", timeout.as_secs_f64())]
    NotParked {
        /// The park timeout.
        timeout: Duration,
        /// Its state then.
        state: RigState,
    },
}

/// A secret read from a file or the environment: an input key or the console's token.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: {problem}")]
pub struct SecretError {
    /// Where it comes from (`--input-key FILE`, `--http-token-file FILE`, the variable's name).
    pub origin: String,
    /// What is wrong with it.
    pub problem: SecretProblem,
}

/// What is wrong with a secret.
#[derive(Debug, thiserror::Error)]
pub enum SecretProblem {
    /// It cannot be read.
    #[error("{0}")]
    Read(std::io::Error),
    /// The variable is not Unicode.
    #[error("{0}")]
    Var(std::env::VarError),
    /// The file is too long.
    #[error("{len} bytes, longer than the {max} bytes accepted")]
    TooLong {
        /// Its length, bytes.
        len: u64,
        /// The longest accepted.
        max: usize,
    },
    /// The file can be read by others (Unix).
    #[error("readable by group or others (mode {mode:o}); `chmod 600` it")]
    Readable {
        /// Its permission bits.
        mode: u32,
    },
    /// A key too short.
    #[error("the key is {len} bytes long: at least {min} are needed")]
    ShortKey {
        /// Its length, bytes.
        len: usize,
        /// The shortest accepted.
        min: usize,
    },
    /// A token too short or with characters other than printable ASCII.
    #[error(
        "the token must be at least {min} printable ASCII characters without spaces (got {got} characters)"
    )]
    BadToken {
        /// The shortest accepted, characters.
        min: usize,
        /// Its length, characters.
        got: usize,
    },
}
