//! `washout send`: play a drive in real time over UDP as a vehicle simulator would, in our
//! `WVM1` format, as BeamNG's MotionSim or as Live for Speed's OutSim (docs/live-operation.md, "`washout
//! send`"), optionally with a `WVP1` preview of the next seconds, so a rig can be tried end to
//! end without a simulator. The encoders here are the inverse of the default mappings of
//! [`crate::drive::formats`].
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use washout_kinematics::G;
use washout_sim::closed_loop::PREVIEW_EVERY_S;
use washout_sim::preview::PreviewMaker;
use washout_sim::{load, MotionSource};

use crate::drive::formats::{outsim_rotation, BEAMNG_LEN, BEAMNG_MAGIC, OUTSIM_LEN};
use crate::drive::input::{InputKey, MotionPacket, Replay};
use crate::drive::preview_wire::encode_preview;
use crate::drive::timing::{seconds_option, MAX_OPTION_S};
use crate::run::AppError;

/// The wire format `washout send` speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SendFormat {
    /// Our `WVM1` (`WVM2` with `--input-key`).
    Wvm1,
    /// BeamNG MotionSim `BNG1`.
    Beamng,
    /// Live for Speed OutSim (64 bytes).
    Outsim,
}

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
    /// Packet format.
    #[arg(long, value_enum, default_value = "wvm1")]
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

/// BeamNG MotionSim packet for acceleration `a` (without gravity, our frame) and rates `w`:
/// the inverse of the default mapping (`accX = ay`, `accY = −ax`, `accZ = az`, rates as they
/// are), up vector +z, other fields zero.
pub fn encode_beamng(a: &Vector3<f64>, w: &Vector3<f64>) -> [u8; BEAMNG_LEN] {
    let mut f = [0.0f32; 21];
    f[6] = a.y as f32;
    f[7] = -a.x as f32;
    f[8] = a.z as f32;
    f[11] = 1.0;
    f[15] = w.x as f32;
    f[16] = w.y as f32;
    f[17] = w.z as f32;
    let mut b = [0u8; BEAMNG_LEN];
    b[0..4].copy_from_slice(&BEAMNG_MAGIC);
    for (i, v) in f.iter().enumerate() {
        b[4 + 4 * i..8 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    b
}

/// Live for Speed OutSim packet at time `t` (s) with heading `heading` (rad, level road):
/// acceleration and angular velocity rotated from our vehicle frame into LFS's car frame
/// (X right = −y, Y forward = x, Z up) and then into its world frame.
pub fn encode_outsim(t: f64, heading: f64, a: &Vector3<f64>, w: &Vector3<f64>) -> [u8; OUTSIM_LEN] {
    let r = outsim_rotation(heading, 0.0, 0.0);
    let car = |v: &Vector3<f64>| Vector3::new(-v.y, v.x, v.z);
    let (aw, ww) = (r * car(a), r * car(w));
    let mut b = [0u8; OUTSIM_LEN];
    let ms = (t * 1e3).round().clamp(0.0, u32::MAX as f64) as u32;
    b[0..4].copy_from_slice(&ms.to_le_bytes());
    let floats = [
        ww.x, ww.y, ww.z, heading, 0.0, 0.0, aw.x, aw.y, aw.z, 0.0, 0.0, 0.0,
    ];
    for (i, v) in floats.iter().enumerate() {
        b[4 + 4 * i..8 + 4 * i].copy_from_slice(&(*v as f32).to_le_bytes());
    }
    b
}

/// `washout send`.
pub fn main(args: SendArgs) -> Result<(), AppError> {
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
    let l = load(&source, None, None)?;
    let trace = l.trace;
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
    let replay = Replay::new(trace, args.repeat)?;
    let pass = replay.duration() + 1.0 / args.rate;
    let socket = UdpSocket::bind(args.bind)
        .map_err(|e| format!("cannot bind the sending socket {}: {e}", args.bind))?;
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let every = ((PREVIEW_EVERY_S * args.rate).round() as u64).max(1);
    let start = Instant::now();
    let (mut heading, mut sent, mut previews) = (0.0f64, 0u64, 0u32);
    tracing::info!(to = %args.to, format = ?args.format, rate_hz = args.rate, preview_s = ?args.preview_s, "sending");
    for k in 0u64.. {
        let t = k as f64 / args.rate;
        if args.duration_s.is_some_and(|d| t > d) {
            break;
        }
        let sample = replay.at(t);
        if sample.finished {
            break;
        }
        let m = sample.motion;
        let a = m.specific_force - Vector3::new(0.0, 0.0, G);
        let w = m.angular_velocity;
        let seq = k as u32;
        let send = |b: &[u8]| {
            socket
                .send_to(b, args.to)
                .map_err(|e| format!("cannot send to {}: {e}", args.to))
        };
        match args.format {
            SendFormat::Wvm1 => {
                let p = MotionPacket {
                    seq,
                    t,
                    accel: [a.x, a.y, a.z],
                    omega: [w.x, w.y, w.z],
                };
                match &key {
                    Some(k) => send(&p.encode_authenticated(k))?,
                    None => send(&p.encode())?,
                };
            }
            SendFormat::Beamng => {
                send(&encode_beamng(&a, &w))?;
            }
            SendFormat::Outsim => {
                send(&encode_outsim(t, heading, &a, &w))?;
                heading = (heading + w.z / args.rate).rem_euclid(std::f64::consts::TAU);
            }
        }
        sent += 1;
        if let Some(mk) = maker.as_mut().filter(|_| k % every == 0) {
            let source_t = if args.repeat { t.rem_euclid(pass) } else { t };
            // OutSim time stamps are whole milliseconds: stamp the preview on the same clock.
            let t0 = if args.format == SendFormat::Outsim {
                (t * 1e3).round() * 1e-3
            } else {
                t
            };
            let frame = mk.frame(t0, source_t);
            send(&encode_preview(previews, &frame, key.as_ref()))?;
            previews = previews.wrapping_add(1);
        }
        let next = start + period.mul_f64((k + 1) as f64);
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    println!(
        "sent {sent} packets and {previews} previews to {} in {:.2} s",
        args.to,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::formats::{decode_beamng, decode_outsim, InputFormat};

    /// The encoders invert the decoders' default mappings (the decoders themselves are tested
    /// on hand-built packets in `drive::formats`).
    #[test]
    fn encoders_round_trip_through_the_decoders() {
        let a = Vector3::new(-3.0, 1.5, 0.25);
        let w = Vector3::new(0.1, -0.05, 0.3);
        let close = |x: [f64; 3], y: &Vector3<f64>| (0..3).all(|i| (x[i] - y[i]).abs() < 1e-5);
        let raw = decode_beamng(&encode_beamng(&a, &w)).unwrap();
        let (ra, rw) = InputFormat::BeamNg.default_map().apply(&raw.channels);
        assert!(close(ra, &a) && close(rw, &w), "{ra:?} {rw:?}");
        for heading in [0.0, 1.0, 4.0] {
            let raw = decode_outsim(&encode_outsim(12.345, heading, &a, &w)).unwrap();
            let (ra, rw) = InputFormat::OutSim.default_map().apply(&raw.channels);
            assert!(close(ra, &a) && close(rw, &w), "{heading}: {ra:?} {rw:?}");
            assert_eq!(raw.seq, Some(12345));
        }
    }
}
