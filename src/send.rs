//! `washout send`: play a drive in real time over UDP as a vehicle simulator would, in our
//! `WVM1` format, as BeamNG's MotionSim or as Live for Speed's OutSim (docs/live-operation.md, "`washout
//! send`"), optionally with a `WVP1` preview of the next seconds, so a rig can be tried end to
//! end without a simulator. The packets are encoded by the same definitions the drive decodes
//! with ([`washout_live::formats`]).
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::Instant;

use washout_live::formats::key::InputKey;
use washout_live::input::Replay;
use washout_live::preview::PreviewMaker;
use washout_live::send::{SendConfig, SendFormat, Sender};
use washout_live::timing::{seconds_option, MAX_OPTION_S};
use washout_sim::{load, MotionSource};

use crate::run::AppError;

/// Arguments of `washout send`.
#[derive(Debug, Clone, clap::Args)]
pub struct SendArgs {
    /// Scenario file (TOML) to play; default: the embedded ISO 3888-1 double lane change.
    #[arg(long, conflicts_with = "input")]
    pub scenario: Option<PathBuf>,
    /// A recorded drive in CSV (`t,ax,ay,az,wx,wy,wz`) at `--rate`.
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// Where to send (the drive's `--udp-input` address).
    #[arg(long)]
    pub to: SocketAddr,
    /// Local address to send from.
    #[arg(long, default_value = "0.0.0.0:0")]
    pub bind: SocketAddr,
    /// Packet format: wvm1, beamng or outsim.
    #[arg(long, default_value = "wvm1")]
    pub format: SendFormat,
    /// Also send a `WVP1` preview of the next S seconds every 50 ms (not with beamng).
    #[arg(long)]
    pub preview_s: Option<f64>,
    /// `--preview-shift-s`, `--preview-scale`.
    #[command(flatten)]
    pub wrong: crate::args::WrongPreviewArgs,
    /// For tests of the drive's defences: make every preview lie, adding M m/s² (in [-50, 50])
    /// to the surge of every sample from `--preview-lie-ahead-s` ahead on, a motion the drive
    /// never delivers.
    #[arg(long, value_name = "M_S2", requires = "preview_s")]
    pub preview_lie_surge: Option<f64>,
    /// Where the lie of `--preview-lie-surge` starts, s ahead of each preview's start.
    #[arg(long, value_name = "S", default_value_t = 0.3)]
    pub preview_lie_ahead_s: f64,
    /// Packets per second (and the rate of `--input`), Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Start again from the beginning at the end (the sender's time runs on).
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Stop after this long, s (default: the end of the drive, or never with `--loop`).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Key file for authenticated `WVM2`/`WVP2` packets (wvm1 only).
    #[arg(long)]
    pub input_key: Option<PathBuf>,
}

/// `washout send`.
pub fn main(args: SendArgs) -> Result<(), AppError> {
    check(&args)?;
    let key = args
        .input_key
        .as_deref()
        .map(InputKey::from_file)
        .transpose()?;
    let source = match &args.input {
        Some(path) => MotionSource::Csv {
            path: path.clone(),
            rate_hz: args.rate,
        },
        None => MotionSource::Scenario(args.scenario.clone()),
    };
    let trace = load(&source, None, None)?.trace;
    let maker = preview_maker(&args, &trace)?;
    let replay = Replay::new(trace, args.repeat)?;
    let socket = UdpSocket::bind(args.bind)
        .map_err(|e| format!("cannot bind the sending socket {}: {e}", args.bind))?;
    let start = Instant::now();
    tracing::info!(to = %args.to, format = ?args.format, rate_hz = args.rate, preview_s = ?args.preview_s, "sending");
    let cfg = SendConfig {
        to: args.to,
        format: args.format,
        rate_hz: args.rate,
        repeat: args.repeat,
        duration_s: args.duration_s,
    };
    let mut sender = Sender::new(cfg, socket, key, maker, &replay);
    sender.play(&replay, start)?;
    println!(
        "sent {} packets and {} previews to {} in {:.2} s",
        sender.sent(),
        sender.previews(),
        args.to,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The options' limits and combinations.
fn check(args: &SendArgs) -> Result<(), AppError> {
    if !(args.rate.is_finite() && (1.0..=2000.0).contains(&args.rate)) {
        return Err(format!("--rate {} Hz: must lie in [1, 2000] Hz", args.rate).into());
    }
    if let Some(d) = args.duration_s {
        seconds_option("--duration-s", d, MAX_OPTION_S)?;
    }
    if args.format == SendFormat::Beamng && args.preview_s.is_some() {
        return Err("--preview-s with --format beamng: BeamNG packets carry no time stamp to align a preview with".into());
    }
    if args.format != SendFormat::Wvm1 && args.input_key.is_some() {
        return Err("--input-key: only the wvm1 format is authenticated".into());
    }
    Ok(())
}

/// The preview of `--preview-s` (and its deliberate errors) over `trace`.
fn preview_maker(
    args: &SendArgs,
    trace: &washout_scenario::VehicleTrace,
) -> Result<Option<PreviewMaker>, AppError> {
    let mut maker = args
        .preview_s
        .map(|s| {
            PreviewMaker::new(
                trace.clone(),
                s,
                args.wrong.preview_shift_s,
                args.wrong.preview_scale,
            )
        })
        .transpose()
        .map_err(|e| format!("--preview-s: {e}"))?;
    if let Some(surge) = args.preview_lie_surge {
        maker = maker
            .map(|m| m.with_lie(args.preview_lie_ahead_s, surge))
            .transpose()
            .map_err(|e| format!("--preview-lie-surge / --preview-lie-ahead-s: {e}"))?;
    }
    Ok(maker)
}
