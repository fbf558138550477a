//! Playing a drive over UDP in real time as a vehicle simulator would (`washout send`): in
//! `WVM1`/`WVM2`, as BeamNG's MotionSim or as Live for Speed's OutSim, optionally with a
//! `WVP1`/`WVP2` preview of the next seconds, encoded by the same definitions the drive decodes
//! with ([`crate::formats`]; docs/protocols.md).
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use washout_kinematics::G;

use crate::formats::beamng::encode_beamng;
use crate::formats::key::InputKey;
use crate::formats::outsim::encode_outsim;
use crate::formats::preview_wire::encode_preview;
use crate::formats::wvm::MotionPacket;
use crate::input::Replay;
use crate::preview::PreviewMaker;
use crate::LiveError;

/// Interval of the previews a sender issues, s (20 Hz).
pub const PREVIEW_EVERY_S: f64 = 0.05;

/// The wire format of the vehicle motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendFormat {
    /// `WVM1` (`WVM2` with a key).
    Wvm1,
    /// BeamNG MotionSim `BNG1`.
    Beamng,
    /// Live for Speed OutSim (64 bytes).
    Outsim,
}

impl std::str::FromStr for SendFormat {
    type Err = String;

    /// `wvm1`, `beamng` or `outsim`.
    fn from_str(s: &str) -> Result<SendFormat, String> {
        match s {
            "wvm1" => Ok(SendFormat::Wvm1),
            "beamng" => Ok(SendFormat::Beamng),
            "outsim" => Ok(SendFormat::Outsim),
            other => Err(format!("{other}: not a format (wvm1, beamng or outsim)")),
        }
    }
}

/// What to send, where and how fast.
#[derive(Debug, Clone, Copy)]
pub struct SendConfig {
    /// The drive's input address.
    pub to: SocketAddr,
    /// The packet format.
    pub format: SendFormat,
    /// Packets per second, Hz.
    pub rate_hz: f64,
    /// The replay loops (its time stamps run on; the preview's source time wraps).
    pub repeat: bool,
    /// Stop after this long, s (`None`: the end of the drive, or never when looping).
    pub duration_s: Option<f64>,
}

/// A sender: the socket, the optional key and preview, and what it has sent.
pub struct Sender {
    cfg: SendConfig,
    socket: UdpSocket,
    key: Option<InputKey>,
    maker: Option<PreviewMaker>,
    /// One pass of the drive, s.
    pass: f64,
    /// OutSim's heading, integrated from the yaw rate, rad.
    heading: f64,
    sent: u64,
    previews: u32,
}

impl Sender {
    /// A sender of `replay`'s drive (its length sets where a looped preview wraps).
    pub fn new(
        cfg: SendConfig,
        socket: UdpSocket,
        key: Option<InputKey>,
        maker: Option<PreviewMaker>,
        replay: &Replay,
    ) -> Sender {
        Sender {
            pass: replay.duration() + 1.0 / cfg.rate_hz,
            cfg,
            socket,
            key,
            maker,
            heading: 0.0,
            sent: 0,
            previews: 0,
        }
    }

    /// Motion packets sent.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Previews sent.
    pub fn previews(&self) -> u32 {
        self.previews
    }

    /// Send the drive in real time from `start`, packet `k` at `start + k / rate`.
    pub fn play(&mut self, replay: &Replay, start: Instant) -> Result<(), LiveError> {
        let rate = self.cfg.rate_hz;
        let period = Duration::from_secs_f64(1.0 / rate);
        let every = ((PREVIEW_EVERY_S * rate).round() as u64).max(1);
        for k in 0u64.. {
            let t = k as f64 / rate;
            if self.cfg.duration_s.is_some_and(|d| t > d) {
                break;
            }
            let sample = replay.at(t);
            if sample.finished {
                break;
            }
            let m = sample.motion;
            let a = m.specific_force - Vector3::new(0.0, 0.0, G);
            self.motion(k, t, &a, &m.angular_velocity)?;
            if k % every == 0 {
                self.preview(t)?;
            }
            let next = start + period.mul_f64((k + 1) as f64);
            if let Some(wait) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        Ok(())
    }

    fn send(&self, b: &[u8]) -> Result<(), LiveError> {
        self.socket
            .send_to(b, self.cfg.to)
            .map(|_| ())
            .map_err(|e| LiveError::io(format!("cannot send to {}", self.cfg.to), e))
    }

    /// Packet `k` at time `t`: acceleration `a` (without gravity) and angular velocity `w`.
    fn motion(
        &mut self,
        k: u64,
        t: f64,
        a: &Vector3<f64>,
        w: &Vector3<f64>,
    ) -> Result<(), LiveError> {
        match self.cfg.format {
            SendFormat::Wvm1 => {
                let p = MotionPacket {
                    seq: k as u32,
                    t,
                    accel: [a.x, a.y, a.z],
                    omega: [w.x, w.y, w.z],
                };
                match &self.key {
                    Some(key) => self.send(&p.encode_authenticated(key))?,
                    None => self.send(&p.encode())?,
                }
            }
            SendFormat::Beamng => self.send(&encode_beamng(a, w))?,
            SendFormat::Outsim => {
                self.send(&encode_outsim(t, self.heading, a, w))?;
                self.heading =
                    (self.heading + w.z / self.cfg.rate_hz).rem_euclid(std::f64::consts::TAU);
            }
        }
        self.sent += 1;
        Ok(())
    }

    /// The preview at time `t`, when the sender has one.
    fn preview(&mut self, t: f64) -> Result<(), LiveError> {
        let Some(mk) = self.maker.as_mut() else {
            return Ok(());
        };
        let source_t = if self.cfg.repeat {
            t.rem_euclid(self.pass)
        } else {
            t
        };
        // OutSim time stamps are whole milliseconds: stamp the preview on the same clock.
        let t0 = if self.cfg.format == SendFormat::Outsim {
            (t * 1e3).round() * 1e-3
        } else {
            t
        };
        let frame = mk.frame(t0, source_t);
        let bytes = encode_preview(self.previews, &frame, self.key.as_ref());
        self.send(&bytes)?;
        self.previews = self.previews.wrapping_add(1);
        Ok(())
    }
}
