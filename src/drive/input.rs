//! Vehicle-motion input of `washout drive`: a scenario replayed in real time, or a live UDP
//! stream from a vehicle simulator.
//!
//! # UDP packet (64 bytes, little-endian)
//!
//! | offset | type | field | unit / meaning |
//! |---|---|---|---|
//! | 0 | u32 | magic | [`MAGIC`]: the ASCII bytes `W V M 1` (0x57 0x56 0x4D 0x31) |
//! | 4 | u32 | seq | sequence number, +1 per packet (wraps at 2³²) |
//! | 8 | f64 | t | sender's simulation time, s (informational, must be finite) |
//! | 16 | f64 | ax | vehicle acceleration WITHOUT gravity, forward, m/s² |
//! | 24 | f64 | ay | … left, m/s² |
//! | 32 | f64 | az | … up, m/s² (0 at rest) |
//! | 40 | f64 | wx | angular velocity, roll rate about x (forward), rad/s |
//! | 48 | f64 | wy | pitch rate about y (left), rad/s |
//! | 56 | f64 | wz | yaw rate about z (up), rad/s |
//!
//! Vehicle frame x forward, y left, z up (as in the scenario CSV); the drive forms the specific
//! force `f = a + (0, 0, G)`. Rejected and counted ([`InputCounters`]): a datagram of any other
//! size, a wrong magic, a NaN/infinite field, `|a_i| > MAX_ACCEL` (50 m/s²) or
//! `|w_i| > MAX_OMEGA` (10 rad/s), and a sequence number that is not newer than the last
//! accepted one (`(seq − last) as i32 <= 0`: duplicates and reordered packets). While the input
//! is stale (below) any sequence number is accepted, so a restarted sender resynchronises.
//! Of several valid packets arriving within one tick the newest is used.
//!
//! # Staleness
//!
//! No accepted packet for longer than the input timeout (default 100 ms, also before the first
//! packet): the input is stale and the drive feeds the cueing algorithm the vehicle at rest
//! ([`VehicleMotion::at_rest`]), so the algorithm's own washout brings the platform smoothly back
//! to neutral and its internal state stays consistent with the platform (no jump when the
//! stream resumes). Stale ticks are counted.
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use washout_cueing::VehicleMotion;
use washout_scenario::{VehicleTrace, MAX_ACCEL, MAX_OMEGA};

use crate::run::AppError;

/// Packet magic: the bytes `W V M 1` read as a little-endian u32.
pub const MAGIC: u32 = u32::from_le_bytes(*b"WVM1");
/// Packet size, bytes.
pub const PACKET_LEN: usize = 64;

/// One decoded vehicle-motion packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionPacket {
    /// Sequence number.
    pub seq: u32,
    /// Sender time, s.
    pub t: f64,
    /// Acceleration without gravity (x forward, y left, z up), m/s².
    pub accel: [f64; 3],
    /// Angular velocity, rad/s.
    pub omega: [f64; 3],
}

/// Why a packet was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PacketError {
    /// Not exactly [`PACKET_LEN`] bytes.
    WrongSize,
    /// The magic is not [`MAGIC`].
    BadMagic,
    /// A NaN or infinite field.
    NonFinite,
    /// A component beyond [`MAX_ACCEL`] or [`MAX_OMEGA`].
    OutOfRange,
}

impl MotionPacket {
    /// Encode into the 64-byte wire format.
    pub fn encode(&self) -> [u8; PACKET_LEN] {
        let mut b = [0u8; PACKET_LEN];
        b[0..4].copy_from_slice(&MAGIC.to_le_bytes());
        b[4..8].copy_from_slice(&self.seq.to_le_bytes());
        let vals = [
            self.t,
            self.accel[0],
            self.accel[1],
            self.accel[2],
            self.omega[0],
            self.omega[1],
            self.omega[2],
        ];
        for (i, v) in vals.iter().enumerate() {
            b[8 + 8 * i..16 + 8 * i].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// Decode and validate (size, magic, finite values, plausibility ranges).
    pub fn decode(bytes: &[u8]) -> Result<MotionPacket, PacketError> {
        if bytes.len() != PACKET_LEN {
            return Err(PacketError::WrongSize);
        }
        let u32_at =
            |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        if u32_at(0) != MAGIC {
            return Err(PacketError::BadMagic);
        }
        let mut v = [0.0f64; 7];
        for (i, x) in v.iter_mut().enumerate() {
            let o = 8 + 8 * i;
            let mut w = [0u8; 8];
            w.copy_from_slice(&bytes[o..o + 8]);
            *x = f64::from_le_bytes(w);
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(PacketError::NonFinite);
        }
        if v[1..4].iter().any(|a| a.abs() > MAX_ACCEL)
            || v[4..7].iter().any(|w| w.abs() > MAX_OMEGA)
        {
            return Err(PacketError::OutOfRange);
        }
        Ok(MotionPacket {
            seq: u32_at(4),
            t: v[0],
            accel: [v[1], v[2], v[3]],
            omega: [v[4], v[5], v[6]],
        })
    }

    /// The vehicle motion it carries.
    pub fn motion(&self) -> VehicleMotion {
        VehicleMotion::from_acceleration(Vector3::from(self.accel), Vector3::from(self.omega))
    }
}

/// Counters of the vehicle input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputCounters {
    /// Packets accepted.
    pub accepted: u64,
    /// Rejected: wrong size.
    pub wrong_size: u64,
    /// Rejected: wrong magic.
    pub bad_magic: u64,
    /// Rejected: NaN or infinite field.
    pub non_finite: u64,
    /// Rejected: value beyond the plausibility range.
    pub out_of_range: u64,
    /// Rejected: sequence number not newer than the last accepted one.
    pub out_of_order: u64,
    /// Ticks on which the input was stale (the vehicle at rest was used).
    pub stale_ticks: u64,
}

impl InputCounters {
    /// All rejected packets.
    pub fn rejected(&self) -> u64 {
        self.wrong_size + self.bad_magic + self.non_finite + self.out_of_range + self.out_of_order
    }
}

/// What the input gives for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputSample {
    /// The vehicle motion to cue (the vehicle at rest when stale).
    pub motion: VehicleMotion,
    /// True when no valid input arrived within the timeout.
    pub stale: bool,
    /// True when a scenario replay has reached its end (and does not loop).
    pub finished: bool,
}

/// A scenario replayed in real time: the sample at drive time `t` by linear interpolation.
#[derive(Debug, Clone)]
pub struct Replay {
    trace: VehicleTrace,
    looped: bool,
}

impl Replay {
    /// Replay `trace`; `looped` repeats it from the start after its end.
    pub fn new(trace: VehicleTrace, looped: bool) -> Result<Replay, AppError> {
        if trace.is_empty() || !(trace.dt.is_finite() && trace.dt > 0.0) {
            return Err("the scenario has no samples".into());
        }
        Ok(Replay { trace, looped })
    }

    /// Duration of one pass, s.
    pub fn duration(&self) -> f64 {
        (self.trace.len() - 1) as f64 * self.trace.dt
    }

    /// The sample at drive time `t` (s, from the start of the replay).
    pub fn at(&self, t: f64) -> InputSample {
        let n = self.trace.len();
        let d = self.duration();
        let (t, finished) = if self.looped && d > 0.0 {
            (t.rem_euclid(d + self.trace.dt), false)
        } else {
            (t, t > d)
        };
        let x = (t / self.trace.dt).max(0.0);
        let i = (x.floor() as usize).min(n - 1);
        let j = (i + 1).min(n - 1);
        let w = (x - i as f64).clamp(0.0, 1.0);
        let lerp = |a: &[f64; 3], b: &[f64; 3]| {
            Vector3::new(
                a[0] + w * (b[0] - a[0]),
                a[1] + w * (b[1] - a[1]),
                a[2] + w * (b[2] - a[2]),
            )
        };
        let motion = if finished {
            VehicleMotion::at_rest()
        } else {
            VehicleMotion::from_acceleration(
                lerp(&self.trace.accel[i], &self.trace.accel[j]),
                lerp(&self.trace.omega[i], &self.trace.omega[j]),
            )
        };
        InputSample {
            motion,
            stale: false,
            finished,
        }
    }
}

/// A live UDP stream of [`MotionPacket`]s (see the module documentation).
#[derive(Debug)]
pub struct UdpInput {
    socket: UdpSocket,
    timeout: Duration,
    last: Option<(Instant, u32, VehicleMotion)>,
    counters: InputCounters,
    was_stale: bool,
}

impl UdpInput {
    /// Bind `addr` (non-blocking).
    pub fn bind(addr: SocketAddr, timeout: Duration) -> Result<UdpInput, AppError> {
        let socket = UdpSocket::bind(addr)
            .map_err(|e| format!("cannot bind the vehicle input socket {addr}: {e}"))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| format!("vehicle input socket: {e}"))?;
        Ok(UdpInput {
            socket,
            timeout,
            last: None,
            counters: InputCounters::default(),
            was_stale: true,
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Counters so far.
    pub fn counters(&self) -> InputCounters {
        self.counters
    }

    /// Drain the socket (never blocks) and give this tick's motion at time `now`.
    pub fn poll(&mut self, now: Instant) -> InputSample {
        let mut buf = [0u8; 128];
        for _ in 0..1024 {
            match self.socket.recv_from(&mut buf) {
                Ok((n, _from)) => self.accept(&buf[..n], now),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(_) => {}
            }
        }
        let fresh = self
            .last
            .filter(|(t, _, _)| now.saturating_duration_since(*t) <= self.timeout);
        let stale = fresh.is_none();
        if stale != self.was_stale {
            if stale {
                tracing::warn!(timeout = ?self.timeout, "vehicle input stale: washing out to neutral");
            } else {
                tracing::info!("vehicle input live");
            }
            self.was_stale = stale;
        }
        if stale {
            self.counters.stale_ticks += 1;
        }
        InputSample {
            motion: fresh.map_or_else(VehicleMotion::at_rest, |(_, _, m)| m),
            stale,
            finished: false,
        }
    }

    fn accept(&mut self, bytes: &[u8], now: Instant) {
        let c = &mut self.counters;
        let p = match MotionPacket::decode(bytes) {
            Ok(p) => p,
            Err(PacketError::WrongSize) => return c.wrong_size += 1,
            Err(PacketError::BadMagic) => return c.bad_magic += 1,
            Err(PacketError::NonFinite) => return c.non_finite += 1,
            Err(PacketError::OutOfRange) => return c.out_of_range += 1,
        };
        let live = self
            .last
            .filter(|(t, _, _)| now.saturating_duration_since(*t) <= self.timeout);
        if let Some((_, last_seq, _)) = live {
            if (p.seq.wrapping_sub(last_seq) as i32) <= 0 {
                return c.out_of_order += 1;
            }
        }
        c.accepted += 1;
        self.last = Some((now, p.seq, p.motion()));
    }
}

/// The input of a drive.
#[derive(Debug)]
pub enum Input {
    /// Scenario replay.
    Replay(Replay),
    /// Live UDP stream.
    Udp(UdpInput),
}

impl Input {
    /// This tick's sample: drive time `t` (s) for a replay, wall-clock `now` for UDP.
    pub fn sample(&mut self, t: f64, now: Instant) -> InputSample {
        match self {
            Input::Replay(r) => r.at(t),
            Input::Udp(u) => u.poll(now),
        }
    }

    /// Input counters (all zero for a replay).
    pub fn counters(&self) -> InputCounters {
        match self {
            Input::Replay(_) => InputCounters::default(),
            Input::Udp(u) => u.counters(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packet(seq: u32) -> MotionPacket {
        MotionPacket {
            seq,
            t: 1.5,
            accel: [1.0, -2.0, 0.25],
            omega: [0.1, -0.2, 0.3],
        }
    }

    #[test]
    fn packet_layout_is_little_endian_at_the_documented_offsets() {
        let b = packet(7).encode();
        assert_eq!(&b[0..4], b"WVM1");
        assert_eq!(&b[4..8], &[7, 0, 0, 0]);
        assert_eq!(&b[8..16], &1.5f64.to_le_bytes());
        assert_eq!(&b[24..32], &(-2.0f64).to_le_bytes());
        assert_eq!(&b[56..64], &0.3f64.to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Ok(packet(7)));
        let m = packet(7).motion();
        assert_eq!(m.specific_force.z, 0.25 + washout_kinematics::G);
    }

    #[test]
    fn bad_packets_are_rejected() {
        let good = packet(1).encode();
        assert_eq!(
            MotionPacket::decode(&good[..63]),
            Err(PacketError::WrongSize)
        );
        let mut long = [0u8; 65];
        long[..64].copy_from_slice(&good);
        assert_eq!(MotionPacket::decode(&long), Err(PacketError::WrongSize));
        let mut b = good;
        b[0] = b'X';
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::BadMagic));
        let mut b = good;
        b[16..24].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::NonFinite));
        let mut b = good;
        b[48..56].copy_from_slice(&10.5f64.to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::OutOfRange));
        let mut b = good;
        b[32..40].copy_from_slice(&(-50.5f64).to_le_bytes());
        assert_eq!(MotionPacket::decode(&b), Err(PacketError::OutOfRange));
    }

    #[test]
    fn udp_input_orders_counts_and_goes_stale() {
        let timeout = Duration::from_millis(100);
        let mut input = UdpInput::bind("127.0.0.1:0".parse().unwrap(), timeout).unwrap();
        let to = input.local_addr().unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let t0 = Instant::now();
        // Nothing yet: stale, at rest.
        let s = input.poll(t0);
        assert!(s.stale);
        assert_eq!(s.motion, VehicleMotion::at_rest());
        for seq in [10u32, 11, 11, 9, 12] {
            tx.send_to(&packet(seq).encode(), to).unwrap();
        }
        tx.send_to(&[0u8; 12], to).unwrap();
        // Loopback delivery is quick but not instantaneous: poll until everything arrived.
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut s = input.poll(t0);
        while input.counters().accepted + input.counters().rejected() < 6
            && Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(1));
            s = input.poll(t0);
        }
        let c = input.counters();
        assert_eq!(c.accepted, 3, "{c:?}"); // 10, 11, 12
        assert_eq!(c.out_of_order, 2, "{c:?}"); // the duplicate 11 and the late 9
        assert_eq!(c.wrong_size, 1, "{c:?}");
        assert!(!s.stale);
        assert_eq!(s.motion, packet(12).motion());
        // 150 ms later without packets: stale, at rest; then an old sequence number resyncs.
        let later = t0 + Duration::from_millis(150);
        let s = input.poll(later);
        assert!(s.stale);
        assert_eq!(s.motion, VehicleMotion::at_rest());
        input.accept(&packet(3).encode(), later);
        assert_eq!(input.counters().accepted, 4);
        assert!(!input.poll(later).stale);
    }

    #[test]
    fn replay_interpolates_and_ends_or_loops() {
        let mut tr = VehicleTrace::zeros(0.1, 3);
        tr.accel[1] = [1.0, 0.0, 0.0];
        tr.accel[2] = [3.0, 0.0, 0.0];
        let r = Replay::new(tr.clone(), false).unwrap();
        let ax = |s: InputSample| s.motion.specific_force.x;
        assert!((ax(r.at(0.05)) - 0.5).abs() < 1e-12);
        assert!((ax(r.at(0.15)) - 2.0).abs() < 1e-12);
        assert!(!r.at(0.2).finished);
        assert!(r.at(0.21).finished);
        assert_eq!(r.at(0.21).motion, VehicleMotion::at_rest());
        let l = Replay::new(tr, true).unwrap();
        // Period 0.3 s: t = 0.35 is t = 0.05 of the second pass.
        assert!((ax(l.at(0.35)) - 0.5).abs() < 1e-9);
        assert!(!l.at(10.0).finished);
    }
}
